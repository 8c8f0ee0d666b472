/*
 * The FMU state: get, set, free, serialize and deserialize, each checked before use.
 * Part of the unit core, included by unit_core.c in this order (compiled alone: empty);
 * see unit_core.c for what each unit supplies.
 */
#ifdef UNIT_CORE_HOST /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * FMU state: get, set, serialize
 * ------------------------------------------------------------------------------------- */

static void fill_saved_state(const Instance *inst, SavedState *saved) {
    memset(saved, 0, sizeof(*saved));
    memcpy(saved->magic, STATE_MAGIC, sizeof(STATE_MAGIC));
    saved->format_version = STATE_FORMAT_VERSION;
    saved->state_size = (unsigned int)sizeof(UnitState);
    strncpy(saved->guid, UNIT_GUID, sizeof(saved->guid) - 1);
    memcpy(&saved->state, &inst->s, sizeof(UnitState));
}

/* Phases an instance of each interface type can be saved in. */
#define SAVABLE_PHASES_CS                                                                    \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_STEP_COMPLETE | PHASE_STEP_FAILED | \
     PHASE_STEP_CANCELED | PHASE_TERMINATED | PHASE_ERROR)
#define SAVABLE_PHASES_ME                                                                    \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE |                     \
     PHASE_CONTINUOUS_TIME_MODE | PHASE_TERMINATED | PHASE_ERROR)

static int flags_all(const int *v, int n) {
    for (int i = 0; i < n; i++) {
        if (v[i] != 0 && v[i] != 1) return 0;
    }
    return 1;
}

static int finite_all(const double *v, int n) {
    return first_nonfinite(v, n) < 0;
}

static int within_all(const double *v, const double *low, const double *high,
                      const int *exclusive, int n) {
    for (int i = 0; i < n; i++) {
        if (!within(v[i], low[i], high[i], exclusive[i])) return 0;
    }
    return 1;
}

/* Why the content of a saved state (header already checked) is not a state this unit can
 * reach, or NULL if it is: a damaged or forged serialized state is refused, not run. */
static const char *state_content_problem(Instance *inst, const UnitState *s) {
    const int savable = s->fmu_type == UNIT_CO_SIMULATION ? SAVABLE_PHASES_CS : SAVABLE_PHASES_ME;
    const int phase_is_one_bit = s->phase > 0 && (s->phase & (s->phase - 1)) == 0;
    if (!phase_is_one_bit || !(s->phase & savable)) {
        return "the FMU state is damaged: unknown phase";
    }
    if (!isfinite(s->time) || !finite_all(s->x, UNIT_NX) || !finite_all(s->u, UNIT_NU) ||
        !finite_all(s->u_der[0], UNIT_NU) || !finite_all(s->u_der[1], UNIT_NU) ||
        !finite_all(s->u_previous, UNIT_NU) ||
        !finite_all(s->u_slope, UNIT_NU) || !finite_all(s->u_implied, UNIT_NU) ||
        !finite_and_non_negative(s->h_previous) ||
        !finite_all(s->p, UNIT_NP)) {
        return "the FMU state is damaged: time, a state, an input or a parameter is not finite";
    }
    if (!within_all(s->u, unit_input_min, unit_input_max, unit_input_min_exclusive, UNIT_NU) ||
        !within_all(s->p, unit_parameter_min, unit_parameter_max, unit_parameter_min_exclusive,
                    UNIT_NP)) {
        return "the FMU state is damaged: an input or a parameter is outside its declared range";
    }
    if (!flags_all(s->p_set, UNIT_NP)) {
        return "the FMU state is damaged: a parameter's set flag is neither 0 nor 1";
    }
    for (int i = 0; i < UNIT_NU; i++) {
        if (s->u_der_set[i] < 0 || s->u_der_set[i] > 3) {
            return "the FMU state is damaged: an input derivative's set flags are not 0 to 3";
        }
        if (s->u_follows[i] != 0 && s->u_follows[i] != 1) {
            return "the FMU state is damaged: an input's course flag is neither 0 nor 1";
        }
    }
    if (!UNIT_SOLVER_STEP_OK(s->solver_step) || !UNIT_SOLVER_RTOL_OK(s->solver_rtol) ||
        !UNIT_SOLVER_ATOL_OK(s->solver_atol) || !UNIT_SOLVER_METHOD_OK(s->solver_method) ||
        !UNIT_SOLVER_SUBSTEPS_OK(s->solver_substeps) ||
        !UNIT_SOLVER_MAX_STEPS_OK(s->solver_max_steps) ||
        !UNIT_SOLVER_REUSE_OK(s->solver_reuse) || s->last_step_status < UNIT_OK ||
        s->last_step_status > UNIT_FATAL + 1 || (s->rhs_changed != 0 && s->rhs_changed != 1) ||
        isnan(s->stop_time)) {
        return "the FMU state is damaged: a solver setting is out of range";
    }
    const char *memory = ode_memory_problem(UNIT_NX, UNIT_SECOND_ORDER, &s->ode_memory,
                                            s->ode_data, s->ode_ints);
    if (memory) {
        snprintf(inst->problem, sizeof(inst->problem), "the FMU state is damaged: %s", memory);
        return inst->problem;
    }
    return NULL;
}

/* Why a saved state cannot be used by this instance, or NULL if it can. */
static const char *saved_state_problem(Instance *inst, const SavedState *saved) {
    if (memcmp(saved->magic, STATE_MAGIC, sizeof(STATE_MAGIC)) != 0) {
        return "the data is not an FMU state of an fmubeam unit";
    }
    if (saved->format_version != STATE_FORMAT_VERSION) {
        return "the FMU state was written by another version of the unit wrapper";
    }
    if (saved->state_size != sizeof(UnitState) ||
        strncmp(saved->guid, UNIT_GUID, sizeof(saved->guid)) != 0) {
        return "the FMU state belongs to another unit (GUID mismatch)";
    }
    if (saved->state.fmu_type != inst->type) {
        return "the FMU state was taken from an instance of the other interface type "
               "(Co-Simulation / Model Exchange)";
    }
    return state_content_problem(inst, &saved->state);
}

static UnitStatus get_state(Instance *inst, const char *f, void **state) {
    if (!state) return fail(inst, f, "FMUstate is NULL");
    SavedState *saved = (SavedState *)*state;
    if (saved && saved_state_problem(inst, saved)) {
        return fail(inst, f, "cannot overwrite *FMUstate: %s", saved_state_problem(inst, saved));
    }
    if (!saved) {
        saved = (SavedState *)host_calloc(&inst->host, 1, sizeof(SavedState));
        if (!saved) return fail(inst, f, "out of memory");
    }
    fill_saved_state(inst, saved);
    *state = saved;
    return UNIT_OK;
}

static UnitStatus set_state(Instance *inst, const char *f, const void *state) {
    const SavedState *saved = (const SavedState *)state;
    if (!saved) return fail(inst, f, "FMUstate is NULL");
    const char *problem = saved_state_problem(inst, saved);
    if (problem) return fail(inst, f, "%s", problem);
    memcpy(&inst->s, &saved->state, sizeof(UnitState));
    invalidate(inst);
    return UNIT_OK;
}

static UnitStatus free_state(Instance *inst, const char *f, void **state) {
    if (!state) return fail(inst, f, "FMUstate is NULL");
    if (*state) host_free(&inst->host, *state);
    *state = NULL;
    return UNIT_OK;
}

static UnitStatus serialized_state_size(Instance *inst, const char *f, const void *state,
                                        size_t *size) {
    if (!state || !size) return fail(inst, f, "FMUstate or size is NULL");
    const char *problem = saved_state_problem(inst, (const SavedState *)state);
    if (problem) return fail(inst, f, "%s", problem);
    *size = sizeof(SavedState);
    return UNIT_OK;
}

static UnitStatus serialize_state(Instance *inst, const char *f, const void *state,
                                  unsigned char serialized[], size_t size) {
    if (!state || !serialized) return fail(inst, f, "FMUstate or serializedState is NULL");
    const char *problem = saved_state_problem(inst, (const SavedState *)state);
    if (problem) return fail(inst, f, "%s", problem);
    if (size < sizeof(SavedState)) {
        return fail(inst, f, "buffer of %lu bytes is too small (%lu needed)", (unsigned long)size,
                    (unsigned long)sizeof(SavedState));
    }
    memcpy(serialized, state, sizeof(SavedState));
    return UNIT_OK;
}

static UnitStatus deserialize_state(Instance *inst, const char *f,
                                    const unsigned char serialized[], size_t size,
                                    void **state) {
    if (!serialized || !state) return fail(inst, f, "serializedState or FMUstate is NULL");
    if (size != sizeof(SavedState)) {
        return fail(inst, f, "%lu bytes given, a state of this unit has %lu: it belongs to "
                    "another unit or version", (unsigned long)size,
                    (unsigned long)sizeof(SavedState));
    }
    SavedState *saved = (SavedState *)*state;
    /* memory to reuse must be a state of this unit: anything else may be smaller */
    if (saved && saved_state_problem(inst, saved)) {
        return fail(inst, f, "cannot overwrite *FMUstate: %s", saved_state_problem(inst, saved));
    }
    /* the bytes are checked in an aligned copy on the heap (a state holds n x n matrices) */
    SavedState *candidate = (SavedState *)host_calloc(&inst->host, 1, sizeof(SavedState));
    if (!candidate) return fail(inst, f, "out of memory");
    memcpy(candidate, serialized, sizeof(SavedState));
    const char *problem = saved_state_problem(inst, candidate);
    if (problem) {
        host_free(&inst->host, candidate);
        return fail(inst, f, "%s", problem);
    }
    if (saved) {
        memcpy(saved, candidate, sizeof(SavedState));
        host_free(&inst->host, candidate);
    } else {
        saved = candidate;
    }
    *state = saved;
    return UNIT_OK;
}

#endif /* UNIT_CORE_HOST */
