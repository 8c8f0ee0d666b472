/*
 * The explicit methods: RK4 with a fixed step and Dormand-Prince 5(4) with its dense output.
 * Part of the ODE solvers, included by ode_solvers.c in this order (compiled alone: empty);
 * see ode_solvers.c for the memory, the helpers and the entry points.
 */
#ifdef ODE_SOLVERS_PARTS /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * RK4, fixed step
 * ------------------------------------------------------------------------------------- */

static OdeStatus integrate_rk4(const OdeProblem *problem, const OdeSettings *settings,
                               double t_start, double t_end, double *x, double *work,
                               OdeReport *report) {
    const int n = problem->n;
    double *k1 = work, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n, *stage = k4 + n;
    const double interval = t_end - t_start;
    double steps = settings->substeps;
    if (settings->max_step > 0.0) {
        const double needed = ceil(interval / settings->max_step * (1.0 - 1e-12));
        if (needed > steps) steps = needed;
    }
    if (steps > settings->max_steps) {
        set_message(report, "RK4 needs %.0f steps for this communication step, more than "
                    "solver.max_steps = %d", steps, settings->max_steps);
        return ODE_FAILURE;
    }
    const long count = (long)steps;
    const double h_nominal = interval / (double)count;
    for (long k = 0; k < count; k++) {
        const double t = t_start + (double)k * h_nominal;
        const double t_next = (k + 1 == count) ? t_end : t_start + (double)(k + 1) * h_nominal;
        const double h = t_next - t;
        int failed = evaluate_rhs(problem, report, t, x, k1);
        for (int i = 0; i < n && !failed; i++) stage[i] = x[i] + 0.5 * h * k1[i];
        failed = failed || evaluate_rhs(problem, report, t + 0.5 * h, stage, k2);
        for (int i = 0; i < n && !failed; i++) stage[i] = x[i] + 0.5 * h * k2[i];
        failed = failed || evaluate_rhs(problem, report, t + 0.5 * h, stage, k3);
        for (int i = 0; i < n && !failed; i++) stage[i] = x[i] + h * k3[i];
        failed = failed || evaluate_rhs(problem, report, t_next, stage, k4);
        if (failed) {
            set_message(report, "RK4: the right-hand side is not finite at t = %.17g "
                        "(the step %.3g is probably too large for this system)", t, h);
            return ODE_FAILURE;
        }
        for (int i = 0; i < n; i++) {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        report->steps++;
        if (check_state(problem, report, t_next, x) != 0) return ODE_FAILURE;
    }
    return ODE_SUCCESS;
}

/* ---------------------------------------------------------------------------------------
 * Dormand-Prince 5(4), adaptive, local extrapolation, FSAL, dense output of order 4
 * ------------------------------------------------------------------------------------- */

/* Dense output: y(t + s h) = y + h sum_k (sum_j k_j P[j][k]) s^(k+1), the continuous
 * extension of Dormand & Prince's pair (Shampine 1986), with the values SciPy's RK45 uses. */
static const double DOPRI5_P[7][4] = {
    {1.0, -8048581381.0 / 2820520608.0, 8663915743.0 / 2820520608.0,
     -12715105075.0 / 11282082432.0},
    {0.0, 0.0, 0.0, 0.0},
    {0.0, 131558114200.0 / 32700410799.0, -68118460800.0 / 10900136933.0,
     87487479700.0 / 32700410799.0},
    {0.0, -1754552775.0 / 470086768.0, 14199869525.0 / 1410260304.0,
     -10690763975.0 / 1880347072.0},
    {0.0, 127303824393.0 / 49829197408.0, -318862633887.0 / 49829197408.0,
     701980252875.0 / 199316789632.0},
    {0.0, -282668133.0 / 205662961.0, 2019193451.0 / 616988883.0,
     -1453857185.0 / 822651844.0},
    {0.0, 40617522.0 / 29380423.0, -110615467.0 / 29380423.0, 69997945.0 / 29380423.0}};

static OdeStatus integrate_dopri5(const OdeProblem *problem, const OdeSettings *settings,
                                  OdeMemory *memory, const MemoryArrays *a, double t_start,
                                  double t_end, double *x, double *work, OdeReport *report) {
    static const double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
    static const double a21 = 1.0 / 5;
    static const double a31 = 3.0 / 40, a32 = 9.0 / 40;
    static const double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
    static const double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561,
                        a54 = -212.0 / 729;
    static const double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247,
                        a64 = 49.0 / 176, a65 = -5103.0 / 18656;
    static const double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192,
                        b5 = -2187.0 / 6784, b6 = 11.0 / 84;
    static const double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920,
                        e5 = -17253.0 / 339200, e6 = 22.0 / 525, e7 = -1.0 / 40;
    const int n = problem->n;
    double *y = a->y, *k1 = a->f; /* k1 = f(t, y): first stage, kept (FSAL) */
    double *k2 = work, *k3 = k2 + n, *k4 = k3 + n, *k5 = k4 + n, *k6 = k5 + n, *k7 = k6 + n,
           *stage = k7 + n, *x_new = stage + n, *error = x_new + n, *scale = error + n;
    const double interval = t_end - t_start;
    const double h_max = settings->max_step > 0.0 ? settings->max_step
                         : settings->pass_end     ? INFINITY
                                                  : interval;
    const double target = settings->pass_end ? fmax(settings->t_limit, t_end) : t_end;
    long attempts = 0;
    int last_rejected = 0;

    if (resume_or_start(problem, memory, a, ODE_METHOD_DOPRI5, t_start, x, report) != 0) {
        return ODE_FAILURE;
    }
    double h = memory->h_next;
    if (!(h > 0.0)) {
        h = initial_step(problem, settings, report, memory->t, y, k1, interval, 5, stage, k2,
                         scale);
    }
    while (memory->t < t_end) {
        const double t = memory->t;
        if (h > h_max) h = h_max;
        if (h < smallest_step(t)) {
            set_message(report, "DOPRI5: step size %.3g too small at t = %.17g", h, t);
            return ODE_FAILURE;
        }
        if (attempts >= settings->max_steps) {
            set_message(report, "DOPRI5: more than solver.max_steps = %d steps in one "
                        "communication step (t = %.17g)", settings->max_steps, t);
            return ODE_FAILURE;
        }
        attempts++;
        const double h_wanted = h;
        int clamped = 0;
        if (t + h >= target) {
            h = target - t;
            clamped = 1;
        }
        const double t_new = clamped ? target : t + h;

        int failed = 0;
        for (int i = 0; i < n; i++) stage[i] = y[i] + h * a21 * k1[i];
        failed = evaluate_rhs(problem, report, t + c2 * h, stage, k2);
        for (int i = 0; i < n && !failed; i++) stage[i] = y[i] + h * (a31 * k1[i] + a32 * k2[i]);
        failed = failed || evaluate_rhs(problem, report, t + c3 * h, stage, k3);
        for (int i = 0; i < n && !failed; i++) {
            stage[i] = y[i] + h * (a41 * k1[i] + a42 * k2[i] + a43 * k3[i]);
        }
        failed = failed || evaluate_rhs(problem, report, t + c4 * h, stage, k4);
        for (int i = 0; i < n && !failed; i++) {
            stage[i] = y[i] + h * (a51 * k1[i] + a52 * k2[i] + a53 * k3[i] + a54 * k4[i]);
        }
        failed = failed || evaluate_rhs(problem, report, t + c5 * h, stage, k5);
        for (int i = 0; i < n && !failed; i++) {
            stage[i] = y[i] + h * (a61 * k1[i] + a62 * k2[i] + a63 * k3[i] + a64 * k4[i] +
                                   a65 * k5[i]);
        }
        failed = failed || evaluate_rhs(problem, report, t_new, stage, k6);
        for (int i = 0; i < n && !failed; i++) {
            x_new[i] = y[i] + h * (b1 * k1[i] + b3 * k3[i] + b4 * k4[i] + b5 * k5[i] + b6 * k6[i]);
        }
        failed = failed || evaluate_rhs(problem, report, t_new, x_new, k7);

        double error_norm = INFINITY;
        if (!failed) {
            for (int i = 0; i < n; i++) {
                error[i] = h * (e1 * k1[i] + e3 * k3[i] + e4 * k4[i] + e5 * k5[i] + e6 * k6[i] +
                                e7 * k7[i]);
            }
            error_scale(problem, settings, y, x_new, scale);
            error_norm = rms_norm(n, n, error, scale);
        }
        if (!(error_norm <= 1.0)) { /* also catches NaN and failed stages */
            report->rejected_steps++;
            const double factor =
                isfinite(error_norm) ? fmax(0.2, 0.9 / fifth_root(error_norm)) : 0.2;
            h *= factor;
            last_rejected = 1;
            continue;
        }
        double factor =
            error_norm == 0.0 ? 5.0 : fmin(5.0, fmax(0.2, 0.9 / fifth_root(error_norm)));
        if (last_rejected && factor > 1.0) factor = 1.0;
        double h_next = h * factor;
        if (clamped && h_next < h_wanted) h_next = h_wanted;

        /* dense output of this step, then the step itself */
        const double *k[7] = {k1, k2, k3, k4, k5, k6, k7};
        for (int j = 0; j < 4; j++) {
            for (int i = 0; i < n; i++) {
                double sum = 0.0;
                for (int s = 0; s < 7; s++) sum += k[s][i] * DOPRI5_P[s][j];
                a->q[j * n + i] = sum;
            }
        }
        memcpy(a->y_old, y, (size_t)n * sizeof(double));
        memory->t_dense = t;
        memory->h_dense = h;
        memory->dense = 1;
        memcpy(y, x_new, (size_t)n * sizeof(double));
        memcpy(k1, k7, (size_t)n * sizeof(double));
        memory->t = t_new;
        h = h_next;
        last_rejected = 0;
        report->steps++;
        if (check_state(problem, report, t_new, y) != 0) return ODE_FAILURE;
    }
    memory->h_next = h;
    dense_value(memory, a, n, 4, memory->h_dense, t_end, x);
    return check_state(problem, report, t_end, x) != 0 ? ODE_FAILURE : ODE_SUCCESS;
}

#endif /* ODE_SOLVERS_PARTS */
