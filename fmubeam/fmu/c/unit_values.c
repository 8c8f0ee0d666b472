/*
 * Getting and setting variable values by value reference, with the range and phase
 * checks of modelDescription.xml.
 * Part of the unit core, included by unit_core.c in this order (compiled alone: empty);
 * see unit_core.c for what each unit supplies.
 */
#ifdef UNIT_CORE_HOST /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * Getting and setting variable values
 * ------------------------------------------------------------------------------------- */

/* The scalars the value references vr[0..nvr) name, in order: index[k] is the first of
 * vr[k]'s values in the caller's array. Checks that they are nvalues values in all. */
static UnitStatus count_values(Instance *inst, const char *f, const unsigned int vr[],
                               size_t nvr, size_t nvalues) {
    size_t total = 0;
    for (size_t k = 0; k < nvr; k++) {
        const size_t size = variable_size(vr[k]);
        if (size == 0) return fail(inst, f, "unknown value reference %u", vr[k]);
        total += size;
    }
    if (total != nvalues) {
        return fail(inst, f, "nValues = %lu, but the %lu value references name %lu values",
                    (unsigned long)nvalues, (unsigned long)nvr, (unsigned long)total);
    }
    return UNIT_OK;
}

static UnitStatus get_real(Instance *inst, const char *f, unsigned int vr, double *value) {
    int i;
    switch (real_kind(vr, &i)) {
        case REAL_TIME: *value = inst->s.time; return UNIT_OK;
        case REAL_STATE: *value = inst->s.x[i]; return UNIT_OK;
        case REAL_DERIVATIVE: {
            const UnitStatus status = update_derivatives(inst, f);
            *value = inst->xdot[i];
            return status;
        }
        case REAL_INPUT: *value = inst->s.u[i]; return UNIT_OK;
        case REAL_PARAMETER: *value = inst->s.p[i]; return UNIT_OK;
        case REAL_OUTPUT: {
            const UnitStatus status = update_outputs(inst, f);
            *value = inst->y[i];
            return status;
        }
        case REAL_SOLVER_STEP: *value = inst->s.solver_step; return UNIT_OK;
        case REAL_SOLVER_RTOL: *value = inst->s.solver_rtol; return UNIT_OK;
        case REAL_SOLVER_ATOL: *value = inst->s.solver_atol; return UNIT_OK;
        default: return fail(inst, f, "unknown value reference %u of a Real", vr);
    }
}

static UnitStatus get_reals(Instance *inst, const char *f, const unsigned int vr[], size_t nvr,
                            double value[], size_t nvalues) {
    UnitStatus status = UNIT_OK;
    if (nvr > 0 && (!vr || !value)) return fail(inst, f, "vr or value is NULL");
    if (count_values(inst, f, vr, nvr, nvalues) != UNIT_OK) return UNIT_ERROR;
    size_t j = 0;
    for (size_t k = 0; k < nvr; k++) {
        const size_t size = variable_size(vr[k]);
        for (size_t e = 0; e < size; e++, j++) {
            status = worst(status, get_real(inst, f, vr[k] + (unsigned int)e, &value[j]));
            if (status > UNIT_DISCARD) return status;
        }
    }
    return status;
}

/* May a tunable parameter change now? (Not while integrating in continuous-time mode.) */
static int tunable_settable(const Instance *inst) {
    return inst->s.phase != PHASE_CONTINUOUS_TIME_MODE;
}

static int before_initialization_end(const Instance *inst) {
    return inst->s.phase == PHASE_INSTANTIATED || inst->s.phase == PHASE_INITIALIZATION_MODE;
}

/* Is v within the min and max declared in modelDescription.xml? With exclusive, v must be
 * greater than the min (a length, a stiffness: zero makes the equations meaningless). */
static int within(double v, double low, double high, int exclusive) {
    return (exclusive ? v > low : v >= low) && v <= high;
}

static UnitStatus out_of_range(Instance *inst, const char *function, const char *name, double v,
                               double low, double high, int exclusive) {
    if (exclusive) {
        return fail(inst, function, "value %g for %s is outside its declared range (%g, %g]: "
                    "%s must be greater than %g", v, name, low, high, name, low);
    }
    return fail(inst, function, "value %g for %s is outside its declared range [%g, %g]", v,
                name, low, high);
}

static UnitStatus set_real(Instance *inst, const char *f, unsigned int vr, double v,
                           const char *set_states) {
    int i;
    const RealKind kind = real_kind(vr, &i);
    if (kind == REAL_UNKNOWN) return fail(inst, f, "unknown value reference %u of a Real", vr);
    if (!isfinite(v)) {
        return fail(inst, f, "value %g for %s (value reference %u) is not finite", v,
                    real_name(kind, i), vr);
    }
    switch (kind) {
        case REAL_TIME:
            return fail(inst, f, "time is set when the experiment is set up or by SetTime");
        case REAL_STATE:
            if (!before_initialization_end(inst)) {
                return fail(inst, f,
                            "state %s can only be set before the end of initialization "
                            "(Model Exchange: use %s)", unit_state_names[i], set_states);
            }
            inst->s.x[i] = v;
            return UNIT_OK;
        case REAL_DERIVATIVE:
            return fail(inst, f, "der(%s) is calculated and cannot be set", unit_state_names[i]);
        case REAL_OUTPUT:
            return fail(inst, f, "output %s is calculated and cannot be set",
                        unit_output_names[i]);
        case REAL_INPUT:
            if (!within(v, unit_input_min[i], unit_input_max[i], unit_input_min_exclusive[i])) {
                return out_of_range(inst, f, unit_input_names[i], v, unit_input_min[i],
                                    unit_input_max[i], unit_input_min_exclusive[i]);
            }
            if (!same_value(v, inst->s.u[i])) note_input_change(inst);
            inst->s.u[i] = v;
            return UNIT_OK;
        case REAL_PARAMETER:
            if (!within(v, unit_parameter_min[i], unit_parameter_max[i],
                        unit_parameter_min_exclusive[i])) {
                return out_of_range(inst, f, unit_parameter_names[i], v, unit_parameter_min[i],
                                    unit_parameter_max[i], unit_parameter_min_exclusive[i]);
            }
            if (unit_parameter_fixed[i] && !before_initialization_end(inst)) {
                return fail(inst, f, "parameter %s is fixed: it can only be set before the end "
                            "of initialization", unit_parameter_names[i]);
            }
            if (!unit_parameter_fixed[i] && !tunable_settable(inst)) {
                return fail(inst, f, "tunable parameter %s can only change in event mode, not "
                            "in continuous-time mode", unit_parameter_names[i]);
            }
            if (!same_value(v, inst->s.p[i])) note_rhs_change(inst);
            inst->s.p[i] = v;
            inst->s.p_set[i] = 1;
            /* parameters that take this one's value until they are set themselves */
            for (int j = 0; j < UNIT_NP; j++) {
                if (unit_parameter_follows[j] != i || inst->s.p_set[j]) continue;
                if (!same_value(v, inst->s.p[j])) note_rhs_change(inst);
                inst->s.p[j] = v;
            }
            return UNIT_OK;
        default: break;
    }
    /* the solver settings */
    if (!tunable_settable(inst)) {
        return fail(inst, f, "solver parameters cannot change in continuous-time mode");
    }
    if (kind == REAL_SOLVER_STEP && !UNIT_SOLVER_STEP_OK(v)) {
        return fail(inst, f, "solver.step must be " UNIT_SOLVER_STEP_RULE ", not %g", v);
    }
    if (kind == REAL_SOLVER_RTOL && !UNIT_SOLVER_RTOL_OK(v)) {
        return fail(inst, f, "solver.rtol must be " UNIT_SOLVER_RTOL_RULE ", not %g", v);
    }
    if (kind == REAL_SOLVER_ATOL && !UNIT_SOLVER_ATOL_OK(v)) {
        return fail(inst, f, "solver.atol must be " UNIT_SOLVER_ATOL_RULE ", not %g", v);
    }
    double *setting = kind == REAL_SOLVER_STEP   ? &inst->s.solver_step
                      : kind == REAL_SOLVER_RTOL ? &inst->s.solver_rtol
                                                 : &inst->s.solver_atol;
    /* the solver goes on from this communication point with the new setting */
    if (!same_value(v, *setting)) ode_memory_restart(&inst->s.ode_memory);
    *setting = v;
    return UNIT_OK;
}

/* ``set_states`` names the function that sets states in continuous-time mode. */
static UnitStatus set_reals(Instance *inst, const char *f, const unsigned int vr[], size_t nvr,
                            const double value[], size_t nvalues, const char *set_states) {
    if (nvr > 0 && (!vr || !value)) return fail(inst, f, "vr or value is NULL");
    if (count_values(inst, f, vr, nvr, nvalues) != UNIT_OK) return UNIT_ERROR;
    size_t j = 0;
    for (size_t k = 0; k < nvr; k++) {
        const size_t size = variable_size(vr[k]);
        for (size_t e = 0; e < size; e++, j++) {
            if (set_real(inst, f, vr[k] + (unsigned int)e, value[j], set_states) != UNIT_OK) {
                invalidate(inst);
                return UNIT_ERROR;
            }
        }
    }
    invalidate(inst);
    return UNIT_OK;
}

static UnitStatus get_integers(Instance *inst, const char *f, const unsigned int vr[],
                               size_t nvr, int value[], size_t nvalues) {
    if (nvr > 0 && (!vr || !value)) return fail(inst, f, "vr or value is NULL");
    if (nvalues != nvr) {
        return fail(inst, f, "nValues = %lu, but the %lu value references name %lu values",
                    (unsigned long)nvalues, (unsigned long)nvr, (unsigned long)nvr);
    }
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] == UNIT_VR_SOLVER_METHOD) {
            value[k] = inst->s.solver_method;
        } else if (vr[k] == UNIT_VR_SOLVER_SUBSTEPS) {
            value[k] = inst->s.solver_substeps;
        } else if (vr[k] == UNIT_VR_SOLVER_MAX_STEPS) {
            value[k] = inst->s.solver_max_steps;
        } else if (vr[k] == UNIT_VR_SOLVER_REUSE) {
            value[k] = inst->s.solver_reuse;
        } else {
            return fail(inst, f, "unknown value reference %u of an Integer", vr[k]);
        }
    }
    return UNIT_OK;
}

static UnitStatus set_integers(Instance *inst, const char *f, const unsigned int vr[],
                               size_t nvr, const int value[], size_t nvalues) {
    if (nvr > 0 && (!vr || !value)) return fail(inst, f, "vr or value is NULL");
    if (nvalues != nvr) {
        return fail(inst, f, "nValues = %lu, but the %lu value references name %lu values",
                    (unsigned long)nvalues, (unsigned long)nvr, (unsigned long)nvr);
    }
    for (size_t k = 0; k < nvr; k++) {
        const int v = value[k];
        if (vr[k] == UNIT_VR_SOLVER_METHOD) {
            if (!UNIT_SOLVER_METHOD_OK(v)) {
                return fail(inst, f, "solver.method must be one of " ODE_METHOD_CHOICES
                            ", not %d", v);
            }
            if (v != inst->s.solver_method) ode_memory_reset(&inst->s.ode_memory);
            inst->s.solver_method = v;
        } else if (vr[k] == UNIT_VR_SOLVER_SUBSTEPS) {
            if (!UNIT_SOLVER_SUBSTEPS_OK(v)) {
                return fail(inst, f, "solver.substeps must be " UNIT_SOLVER_SUBSTEPS_RULE
                            ", not %d", v);
            }
            inst->s.solver_substeps = v;
        } else if (vr[k] == UNIT_VR_SOLVER_MAX_STEPS) {
            if (!UNIT_SOLVER_MAX_STEPS_OK(v)) {
                return fail(inst, f, "solver.max_steps must be " UNIT_SOLVER_MAX_STEPS_RULE
                            ", not %d", v);
            }
            inst->s.solver_max_steps = v;
        } else if (vr[k] == UNIT_VR_SOLVER_REUSE) {
            if (!UNIT_SOLVER_REUSE_OK(v)) {
                return fail(inst, f, "solver.reuse must be " UNIT_SOLVER_REUSE_RULE
                            " (0: restart the solver at every communication point, 1: keep its "
                            "work), not %d", v);
            }
            if (v != inst->s.solver_reuse) ode_memory_restart(&inst->s.ode_memory);
            inst->s.solver_reuse = v;
        } else {
            return fail(inst, f, "unknown value reference %u of an Integer", vr[k]);
        }
    }
    return UNIT_OK;
}

/* A type the unit has no variables of: every value reference is unknown. */
static UnitStatus no_variables_of_type(Instance *inst, const char *function, const char *type,
                                       const unsigned int vr[], size_t nvr) {
    if (nvr == 0) return UNIT_OK;
    return fail(inst, function, "unknown value reference %u (the unit has no %s variables)",
                vr ? vr[0] : 0u, type);
}

#endif /* UNIT_CORE_HOST */
