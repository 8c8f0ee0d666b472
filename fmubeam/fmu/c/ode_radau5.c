/*
 * Radau IIA of order 5 (three stages): simplified Newton, step-size control, dense output.
 * Part of the ODE solvers, included by ode_solvers.c in this order (compiled alone: empty);
 * see ode_solvers.c for the memory, the helpers and the entry points.
 */
#ifdef ODE_SOLVERS_PARTS /* compiled alone: nothing */

/* ---------------------------------------------------------------------------------------
 * Radau IIA, order 5, three stages
 * ------------------------------------------------------------------------------------- */

#define RADAU_NEWTON_MAXITER 6
/* A new Jacobian after a step whose Newton iteration needed more than two iterations and
 * converged slower than this rate. Hairer & Wanner's RADAU5 uses 0.001 by default and
 * advises 0.1 when Jacobians are costly, as here (n forward sweeps). Measured on Wu &
 * Haug's spin-up at rtol 1e-8 (C loop): nonlinear 4 + 4 took 72 ms with 0.001, 45 ms with
 * 0.01, 32 ms with 0.1 at the same accuracy; kane 4 + 1 2.5 ms and 2.8 ms. */
#define RADAU_JACOBIAN_RATE 0.1
/* Newton stops when its remaining error is below this fraction of the error the step may
 * make (norms scaled by atol + rtol |y|, as the error test's). Hairer & Wanner advise a
 * fraction between 0.01 and 0.1 (their RADAU5 stops at min(0.03, sqrt(r)) in the scale of
 * its internal r = 0.1 rtol^(2/3), that is at 0.1^1.5 = 0.032 in this scale for every
 * rtol below 1e-4); SciPy's Radau stops at min(0.03, sqrt(rtol)) in this scale, 100 times
 * tighter than 0.01 at rtol 1e-8, which costs one or two iterations (three right-hand
 * sides each) per step for errors far below the step's. Measured on Kane's spin-up
 * (exact 4 + 3, rtol = atol = 1e-8, 20 s): 7007 right-hand sides with SciPy's rule, 4315
 * with 0.01, 4232 with 0.03; tip.v 8.4e-9, 9.2e-9 and 8.1e-9 m from rtol 1e-12; the
 * angular momentum of a free hub over 200 s at rtol 1e-6 (kane 2 + 1) drifts by 3.1e-9,
 * 2.3e-9 and 1.9e-8 of itself: 0.01 keeps the invariants as SciPy's rule did. */
#define RADAU_NEWTON_TOL 0.01
#define RADAU_MIN_FACTOR 0.2
#define RADAU_MAX_FACTOR 10.0

typedef struct {
    double c[3];     /* nodes */
    double e[3];     /* error estimator */
    double mu_real;  /* real eigenvalue of inv(A) */
    double mu_re;    /* complex eigenvalue of inv(A): mu_re + i mu_im */
    double mu_im;
    double t[3][3];  /* eigenvectors: A = T diag T^-1 */
    double ti[3][3]; /* T^-1 */
    double p[3][3];  /* dense output */
} RadauTableau;

static const RadauTableau *radau_tableau(void) {
    static const RadauTableau tableau = {
        {0.15505102572168222, 0.6449489742783178, 1.0},
        {-10.048809399827414, 1.382142733160748, -1.0 / 3.0},
        3.637834252744496,
        2.6810828736277523,
        -3.050430199247411,
        {{0.09443876248897524, -0.14125529502095421, 0.03002919410514742},
         {0.25021312296533332, 0.20412935229379994, -0.38294211275726192},
         {1.0, 1.0, 0.0}},
        {{4.17871859155190428, 0.32768282076106237, 0.52337644549944951},
         {-4.17871859155190428, -0.32768282076106237, 0.47662355450055044},
         {0.50287263494578682, -2.57192694985560522, 0.59603920482822492}},
        {{10.048809399827414, -25.62959144707664, 15.580782047249224},
         {-1.382142733160748, 10.296258113743303, -8.914115380582556},
         {1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0}},
    };
    return &tableau;
}

typedef struct {
    int n;
    int half;    /* OdeProblem.second_order: x = (q, v), q' = v, half = n / 2; 0: none */
    double h_lu; /* the step of the factors */
    /* kept between calls (in the caller's memory) */
    double *jacobian;                      /* n x n */
    double *lu_real;                       /* n x n */
    double *lu_complex_re, *lu_complex_im; /* n x n each */
    int *pivot_real, *pivot_complex;
    /* scratch */
    double *z, *w, *f_stage, *dw;  /* 3 x n each, stage-major */
    double *z_predicted;           /* 3 x n */
    double *y_new, *scale, *error, *stage, *ze, *b_re, *b_im; /* n each */
    double *half_re, *half_im;                                /* n each */
} RadauWork;

static void radau_layout(const OdeProblem *problem, const MemoryArrays *a, double *work,
                         RadauWork *rw) {
    const int n = problem->n;
    double *next = work;
    rw->n = n;
    rw->half = problem->second_order;
    rw->jacobian = a->jacobian;
    rw->lu_real = a->lu_real;
    rw->lu_complex_re = a->lu_complex_re;
    rw->lu_complex_im = a->lu_complex_im;
    rw->pivot_real = a->pivot_real;
    rw->pivot_complex = a->pivot_complex;
    rw->z = next; next += 3 * n;
    rw->w = next; next += 3 * n;
    rw->f_stage = next; next += 3 * n;
    rw->dw = next; next += 3 * n;
    rw->z_predicted = next; next += 3 * n;
    rw->y_new = next; next += n;
    rw->scale = next; next += n;
    rw->error = next; next += n;
    rw->stage = next; next += n;
    rw->ze = next; next += n;
    rw->b_re = next; next += n;
    rw->b_im = next; next += n;
    rw->half_re = next; next += n;
    rw->half_im = next;
}

/*
 * Factor (mu_real/h) I - J and (mu_complex/h) I - J; returns 0 on success. With x = (q, v)
 * and q' = v (rw->half = k > 0), J = [0 I; A B] and (g I - J) [a; b] = [r1; r2] is
 * b = g a - r1 with (g^2 I - g B - A) a = r2 + (g I - B) r1: the k x k matrices
 * g^2 I - g B - A are factored instead (eight times fewer operations than 2k x 2k).
 */
static int radau_factor(const RadauTableau *tab, RadauWork *rw, double h, OdeReport *report) {
    const int n = rw->n, k = rw->half;
    const int m = k > 0 ? k : n;
    const double g = tab->mu_real / h, gr = tab->mu_re / h, gi = tab->mu_im / h;
    report->factorizations++;
    rw->h_lu = h;
    for (int j = 0; j < m; j++) {
        for (int i = 0; i < m; i++) {
            const size_t to = (size_t)i + (size_t)j * (size_t)m;
            if (k > 0) { /* -A - g B and -A - (gr + i gi) B */
                const double a = rw->jacobian[(size_t)(k + i) + (size_t)j * n];
                const double b = rw->jacobian[(size_t)(k + i) + (size_t)(k + j) * n];
                rw->lu_real[to] = -a - g * b;
                rw->lu_complex_re[to] = -a - gr * b;
                rw->lu_complex_im[to] = -gi * b;
            } else {
                rw->lu_real[to] = -rw->jacobian[to];
                rw->lu_complex_re[to] = -rw->jacobian[to];
                rw->lu_complex_im[to] = 0.0;
            }
        }
        const size_t diagonal = (size_t)j * (size_t)(m + 1);
        rw->lu_real[diagonal] += k > 0 ? g * g : g;
        rw->lu_complex_re[diagonal] += k > 0 ? gr * gr - gi * gi : gr;
        rw->lu_complex_im[diagonal] += k > 0 ? 2.0 * gr * gi : gi;
    }
    if (lu_factor_real(m, rw->lu_real, rw->pivot_real) != 0) return 1;
    return lu_factor_complex(m, rw->lu_complex_re, rw->lu_complex_im, rw->pivot_complex);
}

/* B r1 (the rows k.. and columns k.. of the Jacobian) into out. */
static void radau_times_b(const RadauWork *rw, const double *r1, double *out) {
    const int n = rw->n, k = rw->half;
    for (int i = 0; i < k; i++) out[i] = 0.0;
    for (int j = 0; j < k; j++) {
        const double *column = rw->jacobian + (size_t)(k + j) * n + k;
        for (int i = 0; i < k; i++) out[i] += column[i] * r1[j];
    }
}

/* b := ((mu_real/h) I - J)^-1 b with the factors of radau_factor. */
static void radau_solve_real(const RadauTableau *tab, RadauWork *rw, double *b) {
    const int k = rw->half;
    if (k == 0) {
        lu_solve_real(rw->n, rw->lu_real, rw->pivot_real, b);
        return;
    }
    const double g = tab->mu_real / rw->h_lu;
    double *r1 = b, *r2 = b + k, *bv = rw->half_re;
    radau_times_b(rw, r1, bv);
    for (int i = 0; i < k; i++) r2[i] += g * r1[i] - bv[i];
    lu_solve_real(k, rw->lu_real, rw->pivot_real, r2); /* a, in r2 */
    for (int i = 0; i < k; i++) {
        const double a = r2[i];
        r2[i] = g * a - r1[i];
        r1[i] = a;
    }
}

/* (re + i im) := ((mu_complex/h) I - J)^-1 (re + i im) with the factors of radau_factor. */
static void radau_solve_complex(const RadauTableau *tab, RadauWork *rw, double *re, double *im) {
    const int k = rw->half;
    if (k == 0) {
        lu_solve_complex(rw->n, rw->lu_complex_re, rw->lu_complex_im, rw->pivot_complex, re, im);
        return;
    }
    const double gr = tab->mu_re / rw->h_lu, gi = tab->mu_im / rw->h_lu;
    double *r1r = re, *r1i = im, *r2r = re + k, *r2i = im + k;
    radau_times_b(rw, r1r, rw->half_re);
    radau_times_b(rw, r1i, rw->half_im);
    for (int i = 0; i < k; i++) {
        r2r[i] += gr * r1r[i] - gi * r1i[i] - rw->half_re[i];
        r2i[i] += gr * r1i[i] + gi * r1r[i] - rw->half_im[i];
    }
    lu_solve_complex(k, rw->lu_complex_re, rw->lu_complex_im, rw->pivot_complex, r2r, r2i);
    for (int i = 0; i < k; i++) {
        const double ar = r2r[i], ai = r2i[i];
        r2r[i] = gr * ar - gi * ai - r1r[i];
        r2i[i] = gr * ai + gi * ar - r1i[i];
        r1r[i] = ar;
        r1i[i] = ai;
    }
}

/*
 * Simplified Newton iteration on the collocation system in the eigenbasis of A
 * (SciPy's solve_collocation_system). z enters as the predictor and leaves as the solution.
 * The iteration has converged when the increment, times rate / (1 - rate), is below tol;
 * as in Hairer & Wanner's RADAU5, the first iteration (no rate of its own yet) uses the
 * last converged iteration's factor ``*carried`` (0: none, then 1) raised to the power
 * 0.8, so that a step whose predictor is as good as the last one's costs one iteration
 * instead of two. *carried leaves as this iteration's factor if it converged.
 */
static int radau_newton(const OdeProblem *problem, const RadauTableau *tab, RadauWork *rw,
                        OdeReport *report, double t, const double *y, double h, double tol,
                        int *iterations, double *rate_out, double *carried) {
    const int n = rw->n;
    const double m_real = tab->mu_real / h;
    const double m_re = tab->mu_re / h, m_im = tab->mu_im / h;
    double *z = rw->z, *w = rw->w, *f = rw->f_stage, *dw = rw->dw;
    double dw_norm_old = -1.0, rate = -1.0;
    /* x^0.8 = (x^(1/5))^4, without pow (see the header of ode_solvers.c) */
    const double root = fifth_root(*carried > 0.0 ? fmax(*carried, DBL_EPSILON) : 1.0);
    double factor = root * root * root * root;
    int converged = 0, k;

    for (int s = 0; s < 3; s++) {
        for (int i = 0; i < n; i++) {
            w[s * n + i] = tab->ti[s][0] * z[i] + tab->ti[s][1] * z[n + i] +
                           tab->ti[s][2] * z[2 * n + i];
        }
    }
    for (k = 0; k < RADAU_NEWTON_MAXITER; k++) {
        int failed = 0;
        for (int s = 0; s < 3 && !failed; s++) {
            for (int i = 0; i < n; i++) rw->stage[i] = y[i] + z[s * n + i];
            failed = evaluate_rhs(problem, report, t + tab->c[s] * h, rw->stage, f + s * n);
        }
        if (failed) break;
        for (int i = 0; i < n; i++) {
            const double f0 = f[i], f1 = f[n + i], f2 = f[2 * n + i];
            rw->error[i] = tab->ti[0][0] * f0 + tab->ti[0][1] * f1 + tab->ti[0][2] * f2 -
                           m_real * w[i];
            /* f . (TI[1] + i TI[2]) - (m_re + i m_im) (w1 + i w2) */
            const double w1 = w[n + i], w2 = w[2 * n + i];
            rw->b_re[i] = tab->ti[1][0] * f0 + tab->ti[1][1] * f1 + tab->ti[1][2] * f2 -
                          (m_re * w1 - m_im * w2);
            rw->b_im[i] = tab->ti[2][0] * f0 + tab->ti[2][1] * f1 + tab->ti[2][2] * f2 -
                          (m_re * w2 + m_im * w1);
        }
        radau_solve_real(tab, rw, rw->error);
        radau_solve_complex(tab, rw, rw->b_re, rw->b_im);
        memcpy(dw, rw->error, (size_t)n * sizeof(double));
        memcpy(dw + n, rw->b_re, (size_t)n * sizeof(double));
        memcpy(dw + 2 * n, rw->b_im, (size_t)n * sizeof(double));

        const double dw_norm = rms_norm(3 * n, n, dw, rw->scale);
        if (!isfinite(dw_norm)) break;
        if (dw_norm_old >= 0.0) {
            rate = dw_norm / dw_norm_old;
            if (rate >= 1.0 ||
                power(rate, RADAU_NEWTON_MAXITER - k) / (1.0 - rate) * dw_norm > tol) {
                break;
            }
            factor = rate / (1.0 - rate);
        }
        for (int i = 0; i < 3 * n; i++) w[i] += dw[i];
        for (int s = 0; s < 3; s++) {
            for (int i = 0; i < n; i++) {
                z[s * n + i] = tab->t[s][0] * w[i] + tab->t[s][1] * w[n + i] +
                               tab->t[s][2] * w[2 * n + i];
            }
        }
        if (dw_norm == 0.0 || factor * dw_norm < tol) {
            converged = 1;
            break;
        }
        dw_norm_old = dw_norm;
    }
    *iterations = k < RADAU_NEWTON_MAXITER ? k + 1 : RADAU_NEWTON_MAXITER;
    *rate_out = rate;
    if (converged) *carried = factor;
    return converged;
}

static double radau_predict_factor(double h, double h_old, double error_norm,
                                   double error_norm_old) {
    double multiplier = 1.0;
    if (error_norm_old > 0.0 && h_old > 0.0 && error_norm > 0.0) {
        multiplier = h / h_old * sqrt(sqrt(error_norm_old / error_norm));
    }
    if (error_norm == 0.0) return RADAU_MAX_FACTOR;
    return fmin(1.0, multiplier) / sqrt(sqrt(error_norm));
}

static int radau_jacobian(const OdeProblem *problem, RadauWork *rw, OdeReport *report, double t,
                          const double *y, const double *f) {
    report->jacobian_evaluations++;
    if (problem->jacobian(problem->context, t, y, f, rw->jacobian) != 0) return 1;
    return all_finite((size_t)rw->n * (size_t)rw->n, rw->jacobian) ? 0 : 1;
}

static OdeStatus integrate_radau5(const OdeProblem *problem, const OdeSettings *settings,
                                  OdeMemory *memory, const MemoryArrays *a, double t_start,
                                  double t_end, double *x, double *work, OdeReport *report) {
    const RadauTableau *tab = radau_tableau();
    const int n = problem->n;
    double *y = a->y, *f = a->f;
    RadauWork rw;
    radau_layout(problem, a, work, &rw);
    rw.h_lu = memory->h_factorized;
    const double interval = t_end - t_start;
    const double h_max = settings->max_step > 0.0 ? settings->max_step
                         : settings->pass_end     ? INFINITY
                                                  : interval;
    const double target = settings->pass_end ? fmax(settings->t_limit, t_end) : t_end;
    const double newton_tol = fmax(10.0 * DBL_EPSILON / settings->rtol, RADAU_NEWTON_TOL);
    long attempts = 0;

    if (resume_or_start(problem, memory, a, ODE_METHOD_RADAU5, t_start, x, report) != 0) {
        return ODE_FAILURE;
    }
    if (memory->jacobian == 0) {
        if (radau_jacobian(problem, &rw, report, memory->t, y, f) != 0) {
            set_message(report, "Radau5: the Jacobian is not finite at t = %.17g", memory->t);
            return ODE_FAILURE;
        }
        memory->jacobian = 2;
        memory->factorized = 0;
    }
    double h = memory->h_next;
    double h_old = memory->h_previous;
    double error_norm_old = memory->error_previous;
    if (!(h > 0.0)) {
        h = initial_step(problem, settings, report, memory->t, y, f, interval, 3, rw.y_new,
                         rw.error, rw.scale);
        h_old = 0.0;
        error_norm_old = 0.0;
    }
    double h_wanted = h;
    int clamped = 0;

    while (memory->t < t_end) {
        const double t = memory->t;
        if (h > h_max) {
            h = h_max;
            h_old = 0.0;
            error_norm_old = 0.0;
        } else if (h < smallest_step(t)) {
            h = smallest_step(t);
            h_old = 0.0;
            error_norm_old = 0.0;
        }
        int rejected = 0, accepted = 0, iterations = 0;
        double rate = -1.0, error_norm = 0.0, safety = 0.9, t_new = t;
        while (!accepted) {
            if (h < smallest_step(t)) {
                set_message(report, "Radau5: step size %.3g too small at t = %.17g "
                            "(Newton iteration or error test keeps failing)", h, t);
                return ODE_FAILURE;
            }
            if (attempts >= settings->max_steps) {
                set_message(report, "Radau5: more than solver.max_steps = %d steps in one "
                            "communication step (t = %.17g)", settings->max_steps, t);
                return ODE_FAILURE;
            }
            attempts++;
            h_wanted = h;
            t_new = t + h;
            clamped = 0;
            if (t_new >= target) { /* land exactly on the target */
                t_new = target;
                clamped = 1;
            }
            h = t_new - t;

            /* Newton starts from the previous step's collocation polynomial */
            for (int s = 0; s < 3; s++) {
                const double xi = memory->dense ? (t + h * tab->c[s] - memory->t_dense) /
                                                      memory->h_dense
                                                : 0.0;
                for (int i = 0; i < n; i++) {
                    rw.z[s * n + i] = memory->dense
                                          ? a->y_old[i] + a->q[i] * xi + a->q[n + i] * xi * xi +
                                                a->q[2 * n + i] * xi * xi * xi - y[i]
                                          : 0.0;
                }
            }
            error_scale(problem, settings, y, NULL, rw.scale);

            int converged = 0;
            for (;;) {
                /* a step cut to land on a communication point differs from the last
                 * one by rounding only: its factors serve Newton as well */
                if (!(memory->factorized && fabs(memory->h_factorized - h) <= 1e-9 * h)) {
                    memory->factorized = 0;
                    if (radau_factor(tab, &rw, h, report) != 0) break;
                    memory->factorized = 1;
                    memory->h_factorized = h;
                }
                memcpy(rw.z_predicted, rw.z, (size_t)(3 * n) * sizeof(double));
                converged = radau_newton(problem, tab, &rw, report, t, y, h, newton_tol,
                                         &iterations, &rate, &memory->newton_rate);
                if (converged || memory->jacobian == 2) break;
                /* slow with an old Jacobian: a new one at (t, y), the same step again */
                if (radau_jacobian(problem, &rw, report, t, y, f) != 0) {
                    memory->jacobian = 0;
                    memory->factorized = 0;
                    set_message(report, "Radau5: the Jacobian is not finite at t = %.17g", t);
                    return ODE_FAILURE;
                }
                memory->jacobian = 2;
                memory->factorized = 0;
                memcpy(rw.z, rw.z_predicted, (size_t)(3 * n) * sizeof(double));
            }
            if (!converged) {
                report->rejected_steps++;
                h *= 0.5;
                continue;
            }

            for (int i = 0; i < n; i++) {
                rw.y_new[i] = y[i] + rw.z[2 * n + i];
                rw.ze[i] = (tab->e[0] * rw.z[i] + tab->e[1] * rw.z[n + i] +
                            tab->e[2] * rw.z[2 * n + i]) / h;
                rw.error[i] = f[i] + rw.ze[i];
            }
            radau_solve_real(tab, &rw, rw.error);
            error_scale(problem, settings, y, rw.y_new, rw.scale);
            error_norm = rms_norm(n, n, rw.error, rw.scale);
            safety = 0.9 * (2 * RADAU_NEWTON_MAXITER + 1) / (2 * RADAU_NEWTON_MAXITER + iterations);
            if (rejected && error_norm > 1.0) {
                for (int i = 0; i < n; i++) rw.stage[i] = y[i] + rw.error[i];
                if (evaluate_rhs(problem, report, t, rw.stage, rw.error) == 0) {
                    for (int i = 0; i < n; i++) rw.error[i] += rw.ze[i];
                    radau_solve_real(tab, &rw, rw.error);
                    error_norm = rms_norm(n, n, rw.error, rw.scale);
                } else {
                    error_norm = INFINITY;
                }
            }
            if (!(error_norm <= 1.0)) {
                const double factor =
                    isfinite(error_norm)
                        ? radau_predict_factor(h, h_old, error_norm, error_norm_old)
                        : RADAU_MIN_FACTOR;
                h *= fmax(RADAU_MIN_FACTOR, safety * factor);
                rejected = 1;
                report->rejected_steps++;
            } else {
                accepted = 1;
            }
        }

        /* the next step keeps h (and the factorisations) unless it may grow by 20 % */
        const int recompute_jacobian = iterations > 2 && rate > RADAU_JACOBIAN_RATE;
        double factor = radau_predict_factor(h, h_old, error_norm, error_norm_old);
        factor = fmin(RADAU_MAX_FACTOR, safety * factor);
        if (!recompute_jacobian && factor < 1.2) factor = 1.0;

        /* dense output of this step: Q = Z^T P, y(t + s h) = y + Q (s, s^2, s^3) */
        for (int i = 0; i < n; i++) {
            for (int k = 0; k < 3; k++) {
                a->q[k * n + i] = rw.z[i] * tab->p[0][k] + rw.z[n + i] * tab->p[1][k] +
                                  rw.z[2 * n + i] * tab->p[2][k];
            }
        }
        memcpy(a->y_old, y, (size_t)n * sizeof(double));
        memory->t_dense = t;
        memory->h_dense = h;
        memory->dense = 1;

        memcpy(y, rw.y_new, (size_t)n * sizeof(double));
        memory->t = t_new;
        report->steps++;
        if (check_state(problem, report, t_new, y) != 0) return ODE_FAILURE;
        /* f at the solution reached waits for the next step when this call ends here: a
         * caller who changes the right-hand side first (an input) needs it anew anyway */
        memory->rhs_pending = t_new >= t_end && !recompute_jacobian;
        if (!memory->rhs_pending && evaluate_rhs(problem, report, t_new, y, f) != 0) {
            set_message(report, "Radau5: the right-hand side is not finite at t = %.17g", t_new);
            return ODE_FAILURE;
        }
        if (recompute_jacobian) {
            if (radau_jacobian(problem, &rw, report, t_new, y, f) != 0) {
                set_message(report, "Radau5: the Jacobian is not finite at t = %.17g", t_new);
                return ODE_FAILURE;
            }
            memory->jacobian = 2;
            memory->factorized = 0;
        } else {
            memory->jacobian = 1;
        }
        h_old = h;
        error_norm_old = error_norm;
        h = h * factor;
    }
    /* A step cut short to land on the target says little about the step the solution allows. */
    memory->h_next = (clamped && h < h_wanted) ? h_wanted : h;
    memory->h_previous = h_old;
    memory->error_previous = error_norm_old;
    dense_value(memory, a, n, 3, 1.0, t_end, x);
    return check_state(problem, report, t_end, x) != 0 ? ODE_FAILURE : ODE_SUCCESS;
}

#endif /* ODE_SOLVERS_PARTS */
