/*
 * The generated equations of the unit: one call of a generated function, the checked
 * evaluations of derivatives and outputs, and the callbacks the ODE solvers call.
 * Part of the unit core, included by unit_core.c in this order (compiled alone: empty);
 * see unit_core.c for what each unit supplies.
 */
#ifdef UNIT_CORE_HOST /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * Model equations (CasADi)
 * ------------------------------------------------------------------------------------- */

/* A generated function: (arg, res, iw, w, mem) as CasADi writes it. */
typedef int (*GeneratedFunction)(const casadi_real **arg, casadi_real **res, casadi_int *iw,
                                 casadi_real *w, int mem);

/* One call of a generated function of (t, x, u, p) followed by ``n_extra`` more arguments
 * (a forward derivative's nominal result and seeds; a NULL seed is zero). */
static int call_generated(Instance *inst, GeneratedFunction function, int memory,
                          const double *t, const double *x, const double *const *extra,
                          int n_extra, double *result) {
    const casadi_real *arg[UNIT_ALLOC(UNIT_SZ_ARG)];
    casadi_real *res[UNIT_ALLOC(UNIT_SZ_RES)];
    arg[0] = t;
    arg[1] = x;
    arg[2] = inputs_at(inst, *t);
    arg[3] = inst->s.p;
    for (int k = 0; k < n_extra; k++) arg[4 + k] = extra[k];
    res[0] = result;
    return function(arg, res, inst->casadi_iw, inst->casadi_w, memory);
}

static int evaluate_ode(Instance *inst, double t, const double *x, double *xdot) {
    return call_generated(inst, UNIT_ODE, inst->mem_ode, &t, x, NULL, 0, xdot);
}

static int evaluate_outputs(Instance *inst, double t, const double *x, double *y) {
    return call_generated(inst, UNIT_OUT, inst->mem_out, &t, x, NULL, 0, y);
}

#if UNIT_HAS_DERIVATIVES
/* Forward derivative of xdot along (dt, dx, du, dp) at (t, x); xdot is the nominal value. */
static int evaluate_ode_forward(Instance *inst, double t, const double *x, const double *xdot,
                                const double *dt, const double *dx, const double *du,
                                const double *dp, double *dxdot) {
    const double *const extra[5] = {xdot, dt, dx, du, dp};
    return call_generated(inst, UNIT_ODE_FWD, inst->mem_ode_fwd, &t, x, extra, 5, dxdot);
}

/* Forward derivative of y at the instance's time and state. */
static int evaluate_outputs_forward(Instance *inst, const double *dt, const double *dx,
                                    const double *du, const double *dp, double *dy) {
    const double *const extra[5] = {inst->y, dt, dx, du, dp};
    return call_generated(inst, UNIT_OUT_FWD, inst->mem_out_fwd, &inst->s.time, inst->s.x, extra,
                          5, dy);
}
#endif

/* Index of the first entry of v[0..n) that is not finite, or -1 when all are. */
static int first_nonfinite(const double *v, int n) {
    for (int i = 0; i < n; i++) {
        if (!isfinite(v[i])) return i;
    }
    return -1;
}

/*
 * The status of an evaluation of the generated code into v[0..n): Discard with a logged
 * message if it failed (``what`` was evaluated) or left a value that is not finite (named
 * prefix + names[i] + suffix).
 */
static UnitStatus checked_evaluation(Instance *inst, const char *function, int failed,
                                     const char *what, const double *v, int n,
                                     const char *const names[], const char *prefix,
                                     const char *suffix) {
    if (failed) {
        log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD,
                    "%s: evaluating the %s failed at t = %.17g", function, what, inst->s.time);
        return UNIT_DISCARD;
    }
    const int bad = first_nonfinite(v, n);
    if (bad >= 0) {
        log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "%s: %s%s%s is not finite at t = %.17g",
                    function, prefix, names[bad], suffix, inst->s.time);
        return UNIT_DISCARD;
    }
    return UNIT_OK;
}

static UnitStatus update_derivatives(Instance *inst, const char *function) {
    if (inst->derivatives_valid) return UNIT_OK;
    const int failed = evaluate_ode(inst, inst->s.time, inst->s.x, inst->xdot) != 0;
    const UnitStatus status = checked_evaluation(inst, function, failed, "state derivatives",
                                                 inst->xdot, UNIT_NX, unit_state_names, "der(",
                                                 ")");
    inst->derivatives_valid = status == UNIT_OK;
    return status;
}

static UnitStatus update_outputs(Instance *inst, const char *function) {
    if (inst->outputs_valid) return UNIT_OK;
    const int failed = evaluate_outputs(inst, inst->s.time, inst->s.x, inst->y) != 0;
    const UnitStatus status = checked_evaluation(inst, function, failed, "outputs", inst->y,
                                                 UNIT_NY, unit_output_names, "output ", "");
    inst->outputs_valid = status == UNIT_OK;
    return status;
}

/* Callbacks of the ODE solvers: inputs and parameters are held by the instance. */
static int solver_rhs(void *context, double t, const double *x, double *xdot) {
    return evaluate_ode((Instance *)context, t, x, xdot);
}

#if UNIT_HAS_DERIVATIVES
/* The Jacobian d xdot / dx (column major), one forward sweep per column. */
static int solver_jacobian(void *context, double t, const double *x, const double *xdot,
                           double *jacobian) {
    Instance *inst = (Instance *)context;
    for (int j = 0; j < UNIT_NX; j++) inst->seed_x[j] = 0.0;
    for (int j = 0; j < UNIT_NX; j++) {
        inst->seed_x[j] = 1.0;
        const int status = evaluate_ode_forward(inst, t, x, xdot, NULL, inst->seed_x, NULL,
                                                NULL, jacobian + (size_t)j * UNIT_NX);
        inst->seed_x[j] = 0.0;
        if (status != 0) return status;
    }
    return 0;
}
#else
/* The Jacobian d xdot / dx (column major) by forward differences: the columns of one
 * colour share no row of the sparsity pattern, so one right-hand side gives them all.
 * Steps sqrt(eps) times max(|x_j|, nominal_j), as Radau5's Jacobians usually are (a
 * Newton matrix, not a result: its error changes the convergence rate, not the answer). */
static int solver_jacobian(void *context, double t, const double *x, const double *xdot,
                           double *jacobian) {
    Instance *inst = (Instance *)context;
    double *shifted = inst->seed_x, *step = inst->x_step;
    for (size_t k = 0; k < (size_t)UNIT_NX * UNIT_NX; k++) jacobian[k] = 0.0;
    for (int j = 0; j < UNIT_NX; j++) shifted[j] = x[j];
    for (int c = 0; c < UNIT_JAC_COLORS; c++) {
        for (int k = unit_jac_color_start[c]; k < unit_jac_color_start[c + 1]; k++) {
            const int j = unit_jac_color_columns[k];
            const double scale = fabs(x[j]) > unit_state_nominal[j] ? fabs(x[j])
                                                                     : unit_state_nominal[j];
            shifted[j] = x[j] + 1.4901161193847656e-08 * scale;
            step[j] = shifted[j] - x[j]; /* the step as represented */
        }
        const int status = evaluate_ode(inst, t, shifted, inst->dxdot);
        if (status != 0) return status;
        for (int k = unit_jac_color_start[c]; k < unit_jac_color_start[c + 1]; k++) {
            const int j = unit_jac_color_columns[k];
            for (int r = unit_jac_colptr[j]; r < unit_jac_colptr[j + 1]; r++) {
                const int i = unit_jac_rows[r];
                jacobian[(size_t)j * UNIT_NX + i] = (inst->dxdot[i] - xdot[i]) / step[j];
            }
            shifted[j] = x[j];
        }
    }
    return 0;
}
#endif

#endif /* UNIT_CORE_HOST */
