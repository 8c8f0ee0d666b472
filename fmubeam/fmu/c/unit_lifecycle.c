/*
 * An instance's life: debug logging, creation and destruction, initialization,
 * termination and reset.
 * Part of the unit core, included by unit_core.c in this order (compiled alone: empty);
 * see unit_core.c for what each unit supplies.
 */
#ifdef UNIT_CORE_HOST /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * Debug logging
 * ------------------------------------------------------------------------------------- */

static UnitStatus set_debug_logging(Instance *inst, const char *f, int logging_on,
                                    size_t n_categories, const char *const categories[]) {
    if (n_categories > 0 && !categories) return fail(inst, f, "categories is NULL");
    for (size_t k = 0; k < n_categories; k++) {
        int found = -1;
        for (int j = 0; j < LOG_CATEGORY_COUNT; j++) {
            if (categories[k] && strcmp(categories[k], log_category_names[j]) == 0) found = j;
        }
        if (found < 0) {
            return fail(inst, f, "unknown log category '%s'",
                        categories[k] ? categories[k] : "(null)");
        }
    }
    /* no categories: all of them; otherwise only the listed ones */
    inst->logging_on = logging_on ? 1 : 0;
    for (int j = 0; j < LOG_CATEGORY_COUNT; j++) {
        int listed = n_categories == 0;
        for (size_t k = 0; k < n_categories; k++) {
            if (strcmp(categories[k], log_category_names[j]) == 0) listed = 1;
        }
        if (listed) inst->log_enabled[j] = inst->logging_on;
    }
    return UNIT_OK;
}

/* ---------------------------------------------------------------------------------------
 * Creation and destruction
 * ------------------------------------------------------------------------------------- */

static void set_start_values(UnitState *s) {
    memset(s, 0, sizeof(*s));
    for (int i = 0; i < UNIT_NX; i++) s->x[i] = unit_state_start[i];
    for (int i = 0; i < UNIT_NU; i++) s->u[i] = unit_input_start[i];
    for (int i = 0; i < UNIT_NP; i++) s->p[i] = unit_parameter_start[i];
    s->solver_step = UNIT_SOLVER_STEP_START;
    s->solver_rtol = UNIT_SOLVER_RTOL_START;
    s->solver_atol = UNIT_SOLVER_ATOL_START;
    s->solver_method = UNIT_SOLVER_METHOD_START;
    s->solver_substeps = UNIT_SOLVER_SUBSTEPS_START;
    s->solver_max_steps = UNIT_SOLVER_MAX_STEPS_START;
    s->solver_reuse = UNIT_SOLVER_REUSE_START;
    s->stop_time = INFINITY;
    s->last_step_status = UNIT_OK;
}

static void free_instance(Instance *inst) {
    const HostCallbacks host = inst->host;
    UNIT_CONCAT(UNIT_ODE, _release)(inst->mem_ode);
    UNIT_CONCAT(UNIT_OUT, _release)(inst->mem_out);
    UNIT_CONCAT(UNIT_ODE, _decref)();
    UNIT_CONCAT(UNIT_OUT, _decref)();
#if UNIT_HAS_DERIVATIVES
    UNIT_CONCAT(UNIT_ODE_FWD, _release)(inst->mem_ode_fwd);
    UNIT_CONCAT(UNIT_OUT_FWD, _release)(inst->mem_out_fwd);
    UNIT_CONCAT(UNIT_ODE_FWD, _decref)();
    UNIT_CONCAT(UNIT_OUT_FWD, _decref)();
#endif
    if (inst->ode_work) host_free(&host, inst->ode_work);
    if (inst->instance_name) host_free(&host, inst->instance_name);
    host_free(&host, inst);
}

static int apply_start_file(Instance *inst, const char *f, const char *folder);

/* A new instance, or NULL after a message saying why. ``token`` must be the unit's GUID
 * (FMI 2.0) or instantiation token (FMI 3.0), ``token_name`` what the standard calls it;
 * ``resource_folder`` (a file path, or NULL) may hold start values (start_values.txt). */
static Instance *create_instance(const HostCallbacks *host, const char *f,
                                 const char *instance_name, const char *token,
                                 const char *token_name, int type, int logging_on,
                                 const char *resource_folder) {
    char message[512];
    if (!instance_name || !instance_name[0]) {
        snprintf(message, sizeof(message), "%s: instanceName must be a non-empty string", f);
        host_log(host, instance_name, UNIT_ERROR, "logStatusError", message);
        return NULL;
    }
    if (!token || strcmp(token, UNIT_GUID) != 0) {
        snprintf(message, sizeof(message), "%s: wrong %s %s; this unit (%s) has %s %s", f,
                 token_name, token ? token : "(null)", UNIT_MODEL_IDENTIFIER, token_name,
                 UNIT_GUID);
        host_log(host, instance_name, UNIT_ERROR, "logStatusError", message);
        return NULL;
    }
    snprintf(message, sizeof(message), "%s: out of memory", f);
    Instance *inst = (Instance *)host_calloc(host, 1, sizeof(Instance));
    if (!inst) {
        host_log(host, instance_name, UNIT_ERROR, "logStatusError", message);
        return NULL;
    }
    memset(inst, 0, sizeof(*inst));
    inst->host = *host;
    inst->type = type;
    inst->logging_on = logging_on ? 1 : 0;
    for (int j = 0; j < LOG_CATEGORY_COUNT; j++) inst->log_enabled[j] = inst->logging_on;
    inst->instance_name = (char *)host_calloc(host, strlen(instance_name) + 1, 1);
    inst->ode_work = (double *)host_calloc(host, ode_work_size(UNIT_NX), sizeof(double));
    UNIT_CONCAT(UNIT_ODE, _incref)();
    UNIT_CONCAT(UNIT_OUT, _incref)();
    inst->mem_ode = UNIT_CONCAT(UNIT_ODE, _checkout)();
    inst->mem_out = UNIT_CONCAT(UNIT_OUT, _checkout)();
#if UNIT_HAS_DERIVATIVES
    UNIT_CONCAT(UNIT_ODE_FWD, _incref)();
    UNIT_CONCAT(UNIT_OUT_FWD, _incref)();
    inst->mem_ode_fwd = UNIT_CONCAT(UNIT_ODE_FWD, _checkout)();
    inst->mem_out_fwd = UNIT_CONCAT(UNIT_OUT_FWD, _checkout)();
#endif
    if (!inst->instance_name || !inst->ode_work) {
        host_log(host, instance_name, UNIT_ERROR, "logStatusError", message);
        free_instance(inst);
        return NULL;
    }
    strcpy(inst->instance_name, instance_name);
    set_start_values(&inst->s);
    inst->s.phase = PHASE_INSTANTIATED;
    inst->s.fmu_type = type;
    if (apply_start_file(inst, f, resource_folder) != 0) {
        free_instance(inst);
        return NULL;
    }
    reset_solver(inst);
    inst->initial = inst->s;
    log_message(inst, UNIT_OK, LOG_CALLS, "%s: %s as %s", f, UNIT_MODEL_IDENTIFIER,
                type == UNIT_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
    return inst;
}

/* ---------------------------------------------------------------------------------------
 * Initialization, termination, reset
 * ------------------------------------------------------------------------------------- */

static UnitStatus setup_experiment(Instance *inst, const char *f, int tolerance_defined,
                                   double tolerance, double start_time, int stop_time_defined,
                                   double stop_time) {
    if (!isfinite(start_time)) return fail(inst, f, "startTime %g is not finite", start_time);
    if (stop_time_defined && !(stop_time >= start_time)) {
        return fail(inst, f, "stopTime %g is not a time after startTime %g", stop_time,
                    start_time);
    }
    if (tolerance_defined) {
        if (!UNIT_SOLVER_RTOL_OK(tolerance)) {
            return fail(inst, f, "tolerance %g is not a relative tolerance: " UNIT_SOLVER_RTOL_RULE,
                        tolerance);
        }
        inst->s.solver_rtol = tolerance; /* overrides the start value of solver.rtol */
    }
    inst->s.time = start_time;
    /* the solver's steps end there, they never go beyond */
    inst->s.stop_time = stop_time_defined ? stop_time : INFINITY;
    invalidate(inst);
    return UNIT_OK;
}

/* Co-Simulation goes on in step mode, Model Exchange in event mode. */
static UnitStatus exit_initialization(Instance *inst) {
    inst->s.phase = inst->type == UNIT_CO_SIMULATION ? PHASE_STEP_COMPLETE : PHASE_EVENT_MODE;
    reset_solver(inst);
    invalidate(inst);
    return UNIT_OK;
}

static UnitStatus terminate_instance(Instance *inst, const char *f) {
    const SolverTotals *n = &inst->totals;
    log_message(inst, UNIT_OK, LOG_SOLVER,
                "%s: solver totals since the start: %ld steps, %ld rejected, %ld f, %ld J, "
                "%ld LU", f, n->steps, n->rejected_steps, n->rhs_evaluations,
                n->jacobian_evaluations, n->factorizations);
    inst->s.phase = PHASE_TERMINATED;
    return UNIT_OK;
}

static UnitStatus reset_instance(Instance *inst) {
    inst->s = inst->initial;
    memset(&inst->totals, 0, sizeof(inst->totals));
    invalidate(inst);
    return UNIT_OK;
}

#endif /* UNIT_CORE_HOST */
