/*
 * Directional derivatives, the Model Exchange functions and the Co-Simulation step.
 * Part of the unit core, included by unit_core.c in this order (compiled alone: empty);
 * see unit_core.c for what each unit supplies.
 */
#ifdef UNIT_CORE_HOST /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * Directional derivatives from the generated forward derivatives
 * ------------------------------------------------------------------------------------- */

static UnitStatus directional_derivative(Instance *inst, const char *f,
                                         const unsigned int unknowns[], size_t n_unknowns,
                                         const unsigned int knowns[], size_t n_knowns,
                                         const double seed[], size_t n_seed,
                                         double sensitivity[], size_t n_sensitivity) {
#if !UNIT_HAS_DERIVATIVES
    (void)unknowns, (void)n_unknowns, (void)knowns, (void)n_knowns, (void)seed, (void)n_seed;
    (void)sensitivity, (void)n_sensitivity;
    return fail(inst, f, "this unit was built without derivative code "
                "(providesDirectionalDerivative is false); build it with derivatives");
#else
    if ((n_unknowns > 0 && (!unknowns || !sensitivity)) || (n_knowns > 0 && (!knowns || !seed))) {
        return fail(inst, f, "a reference or value array is NULL");
    }
    if (count_values(inst, f, knowns, n_knowns, n_seed) != UNIT_OK ||
        count_values(inst, f, unknowns, n_unknowns, n_sensitivity) != UNIT_OK) {
        return UNIT_ERROR;
    }
    /* Knowns: time, states, inputs and parameters (all of them, as InitialUnknowns
     * declares), exactly, from CasADi's forward derivatives. The solver.* parameters are
     * knowns too; the equations do not read them, so their seeds contribute nothing. */
    double seed_t = 0.0;
    for (int i = 0; i < UNIT_NX; i++) inst->seed_x[i] = 0.0;
    for (int i = 0; i < UNIT_NU; i++) inst->seed_u[i] = 0.0;
    for (int i = 0; i < UNIT_NP; i++) inst->seed_p[i] = 0.0;
    size_t j = 0;
    for (size_t k = 0; k < n_knowns; k++) {
        const size_t size = variable_size(knowns[k]);
        for (size_t e = 0; e < size; e++, j++) {
            int i;
            const unsigned int vr = knowns[k] + (unsigned int)e;
            const RealKind kind = real_kind(vr, &i);
            if (!isfinite(seed[j])) return fail(inst, f, "seed %g is not finite", seed[j]);
            switch (kind) {
                case REAL_TIME: seed_t += seed[j]; break;
                case REAL_STATE: inst->seed_x[i] += seed[j]; break;
                case REAL_INPUT: inst->seed_u[i] += seed[j]; break;
                case REAL_PARAMETER: inst->seed_p[i] += seed[j]; break;
                case REAL_SOLVER_STEP:
                case REAL_SOLVER_RTOL:
                case REAL_SOLVER_ATOL: break;
                default:
                    return fail(inst, f, "known value reference %u is not a known (the knowns "
                                "are time, states, inputs and parameters)", vr);
            }
        }
    }
    UnitStatus status = worst(update_derivatives(inst, f), update_outputs(inst, f));
    if (status > UNIT_WARNING) return status;
    if (evaluate_ode_forward(inst, inst->s.time, inst->s.x, inst->xdot, &seed_t, inst->seed_x,
                             inst->seed_u, inst->seed_p, inst->dxdot) != 0 ||
        evaluate_outputs_forward(inst, &seed_t, inst->seed_x, inst->seed_u, inst->seed_p,
                                 inst->dy) != 0) {
        log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "%s: evaluation failed", f);
        return UNIT_DISCARD;
    }
    j = 0;
    for (size_t k = 0; k < n_unknowns; k++) {
        const size_t size = variable_size(unknowns[k]);
        for (size_t e = 0; e < size; e++, j++) {
            int i;
            const unsigned int vr = unknowns[k] + (unsigned int)e;
            switch (real_kind(vr, &i)) {
                case REAL_DERIVATIVE: sensitivity[j] = inst->dxdot[i]; break;
                case REAL_OUTPUT: sensitivity[j] = inst->dy[i]; break;
                case REAL_STATE: sensitivity[j] = inst->seed_x[i]; break;
                default:
                    return fail(inst, f, "unknown value reference %u is not a derivative, "
                                "state or output", vr);
            }
            if (!isfinite(sensitivity[j])) {
                log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "%s: the derivative of "
                            "value reference %u is not finite (seeds too large?)", f, vr);
                status = worst(status, UNIT_DISCARD);
            }
        }
    }
    return status;
#endif
}

/* ---------------------------------------------------------------------------------------
 * Model Exchange
 * ------------------------------------------------------------------------------------- */

static UnitStatus set_time(Instance *inst, const char *f, double time) {
    if (!isfinite(time)) return fail(inst, f, "time %g is not finite", time);
    inst->s.time = time;
    invalidate(inst);
    return UNIT_OK;
}

static UnitStatus check_state_count(Instance *inst, const char *f, size_t nx, const void *array,
                                    const char *array_name) {
    if (nx != (size_t)UNIT_NX) {
        return fail(inst, f, "nx = %lu, the unit has %d continuous states", (unsigned long)nx,
                    UNIT_NX);
    }
    if (nx > 0 && !array) return fail(inst, f, "%s is NULL", array_name);
    return UNIT_OK;
}

static UnitStatus set_continuous_states(Instance *inst, const char *f, const double x[],
                                        size_t nx) {
    if (check_state_count(inst, f, nx, x, "x") != UNIT_OK) return UNIT_ERROR;
    const int bad = first_nonfinite(x, (int)nx);
    if (bad >= 0) {
        return fail(inst, f, "value %g for state %s is not finite", x[bad], unit_state_names[bad]);
    }
    for (size_t i = 0; i < nx; i++) inst->s.x[i] = x[i];
    invalidate(inst);
    return UNIT_OK;
}

static UnitStatus get_derivatives(Instance *inst, const char *f, double derivatives[],
                                  size_t nx) {
    if (check_state_count(inst, f, nx, derivatives, "derivatives") != UNIT_OK) return UNIT_ERROR;
    const UnitStatus status = update_derivatives(inst, f);
    for (size_t i = 0; i < nx; i++) derivatives[i] = inst->xdot[i];
    return status;
}

static UnitStatus get_continuous_states(Instance *inst, const char *f, double x[], size_t nx) {
    if (check_state_count(inst, f, nx, x, "x") != UNIT_OK) return UNIT_ERROR;
    for (size_t i = 0; i < nx; i++) x[i] = inst->s.x[i];
    return UNIT_OK;
}

static UnitStatus get_nominals(Instance *inst, const char *f, double nominals[], size_t nx) {
    if (check_state_count(inst, f, nx, nominals, "x_nominal") != UNIT_OK) return UNIT_ERROR;
    for (size_t i = 0; i < nx; i++) nominals[i] = unit_state_nominal[i];
    return UNIT_OK;
}

static UnitStatus no_event_indicators(Instance *inst, const char *f, size_t ni) {
    if (ni != 0) {
        return fail(inst, f, "ni = %lu, the unit has no event indicators", (unsigned long)ni);
    }
    return UNIT_OK;
}

/* ---------------------------------------------------------------------------------------
 * Co-Simulation
 * ------------------------------------------------------------------------------------- */

static void add_to_totals(SolverTotals *totals, const OdeReport *report) {
    totals->steps += report->steps;
    totals->rejected_steps += report->rejected_steps;
    totals->rhs_evaluations += report->rhs_evaluations;
    totals->jacobian_evaluations += report->jacobian_evaluations;
    totals->factorizations += report->factorizations;
}

/* One communication step from t0 to t0 + h. A step that fails is rolled back to t0 and
 * returns UNIT_DISCARD, with the instance in ``failed_phase``. */
static UnitStatus do_step(Instance *inst, const char *f, double t0, double h, int failed_phase) {
    if (!isfinite(h) || !(h > 0.0)) {
        return fail(inst, f, "communicationStepSize = %g must be > 0", h);
    }
    if (!isfinite(t0) || fabs(t0 - inst->s.time) > TIME_TOLERANCE(inst->s.time)) {
        return fail(inst, f, "currentCommunicationPoint = %.17g differs from the unit's time "
                    "%.17g", t0, inst->s.time);
    }
    const double t1 = t0 + h;
    if (!(t1 > t0)) {
        return fail(inst, f, "communicationStepSize = %g is too small to advance time %.17g",
                    h, t0);
    }

    OdeProblem problem;
    problem.n = UNIT_NX;
    problem.context = inst;
    problem.rhs = solver_rhs;
    problem.jacobian = solver_jacobian;
    problem.nominal = unit_state_nominal;
    problem.second_order = UNIT_SECOND_ORDER;
    OdeSettings settings;
    settings.method = inst->s.solver_method;
    settings.substeps = inst->s.solver_substeps;
    settings.max_steps = inst->s.solver_max_steps;
    settings.max_step = inst->s.solver_step;
    settings.rtol = inst->s.solver_rtol;
    settings.atol = inst->s.solver_atol;
    /* Steps may pass the communication point only when nothing outside the unit changed
     * the right-hand side since the last step; the solver then keeps what it computed
     * beyond it. Without reuse it restarts at every communication point. */
    const int course = estimate_slopes(inst);
    if (course == 2) note_rhs_change(inst); /* a jump: a fresh start */
    if (course == 1) note_input_change(inst);
    settings.pass_end = inst->s.solver_reuse && !inst->s.rhs_changed;
    settings.t_limit = inst->s.stop_time;
    if (!inst->s.solver_reuse) ode_memory_restart(&inst->s.ode_memory);

    OdeReport report;
    const OdeMemory memory_backup = inst->s.ode_memory;
    memcpy(inst->x_backup, inst->s.x, sizeof(inst->x_backup));
    const OdeStatus result =
        ode_integrate(&problem, &settings, &inst->s.ode_memory, inst->s.ode_data,
                      inst->s.ode_ints, t0, t1, inst->s.x, inst->ode_work, &report);
    add_to_totals(&inst->totals, &report);
    if (result != ODE_SUCCESS) {
        /* roll back to the start of the step; the solver's arrays are not trusted */
        memcpy(inst->s.x, inst->x_backup, sizeof(inst->x_backup));
        inst->s.ode_memory = memory_backup;
        ode_memory_restart(&inst->s.ode_memory);
        inst->s.time = t0;
        inst->s.phase = failed_phase;
        inst->s.last_step_status = UNIT_DISCARD;
        invalidate(inst);
        log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD,
                    "%s: step from t = %.17g to %.17g failed, state rolled back to t = %.17g: "
                    "%s", f, t0, t1, t0, report.message);
        return UNIT_DISCARD;
    }
    memcpy(inst->s.u_previous, inst->s.u, sizeof(inst->s.u_previous));
    inst->s.h_previous = h;
    advance_inputs(inst, h);
    inst->s.time = t1;
    inst->s.last_step_status = UNIT_OK;
    inst->s.rhs_changed = 0;
    invalidate(inst);
    log_message(inst, UNIT_OK, LOG_SOLVER,
                "%s: t = %.17g, h = %g, method %d: %ld steps, %ld rejected, %ld f, %ld J, "
                "%ld LU", f, t1, h, settings.method, report.steps, report.rejected_steps,
                report.rhs_evaluations, report.jacobian_evaluations, report.factorizations);
    return UNIT_OK;
}

#endif /* UNIT_CORE_HOST */
