/*
 * ODE solvers used inside a communication step: RK4 (fixed step), Dormand-Prince 5(4) (adaptive,
 * explicit, with its order-4 dense output) and Radau IIA order 5 (adaptive, implicit,
 * L-stable; simplified Newton on a Jacobian from the caller, step-size control after
 * Hairer & Wanner, as in SciPy's Radau; dense output from the collocation polynomial).
 *
 * The adaptive methods keep their work from one call to the next in the caller's memory
 * (see ode_solvers.h): the solution reached, the last step's dense output (Radau5 also
 * starts Newton from it), the Jacobian and its LU factors, the step-size history. Radau5
 * re-evaluates the Jacobian only when Newton converges slowly (or fails with an old one)
 * and refactorises only when the step or the Jacobian changes. With settings->pass_end,
 * steps go past t_end and the value at t_end is interpolated; the next call goes on from
 * where the solver stands. There is no static mutable state.
 *
 * No libm function whose glibc symbol version is newer than 2.2.5 is called (pow, exp,
 * log and hypot have newer ones), so that a unit loads on old distributions.
 */
#include "ode_solvers.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* A state component whose magnitude exceeds this many nominals has diverged. */
#define DIVERGENCE_LIMIT 1e100

/* ---------------------------------------------------------------------------------------
 * Helpers
 * ------------------------------------------------------------------------------------- */

static void set_message(OdeReport *report, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(report->message, sizeof(report->message), format, args);
    va_end(args);
}

static int all_finite(size_t n, const double *v) {
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

/* x^k for an integer k >= 0. */
static double power(double x, int k) {
    double result = 1.0;
    for (int i = 0; i < k; i++) result *= x;
    return result;
}

/* x^(1/5) for x >= 0: Newton's method on y^5 = x from a linear start on the mantissa
 * (6 iterations reach the rounding level). */
static double fifth_root(double x) {
    if (!(x > 0.0) || !isfinite(x)) return x > 0.0 ? x : 0.0;
    int e;
    const double m = frexp(x, &e); /* x = m 2^e, 0.5 <= m < 1 */
    int q = e / 5, r = e % 5;
    if (r < 0) {
        r += 5;
        q -= 1;
    }
    const double a = ldexp(m, r); /* x = a 2^(5q), 0.5 <= a < 16 */
    double y = 0.87 + 0.058 * a;
    for (int k = 0; k < 6; k++) y = 0.8 * y + 0.2 * a / (y * y * y * y);
    return ldexp(y, q);
}

/* x^(1/(order + 1)) for the orders used here (3 and 5), x >= 0. */
static double order_root(double x, int order) {
    return order == 3 ? sqrt(sqrt(x)) : cbrt(sqrt(x));
}

/* Root mean square of v[i] / scale[i % n] over count entries. */
static double rms_norm(int count, int n, const double *v, const double *scale) {
    double sum = 0.0;
    if (count == 0) return 0.0;
    for (int i = 0; i < count; i++) {
        const double r = v[i] / scale[i % n];
        sum += r * r;
    }
    return sqrt(sum / count);
}

/* Evaluate der(x); returns 0 if the evaluation succeeded and is finite. */
static int evaluate_rhs(const OdeProblem *problem, OdeReport *report, double t, const double *x,
                        double *xdot) {
    report->rhs_evaluations++;
    if (problem->rhs(problem->context, t, x, xdot) != 0) return 1;
    return all_finite((size_t)problem->n, xdot) ? 0 : 1;
}

/* Check a state for non-finite or diverged components; returns 0 if it is usable. */
static int check_state(const OdeProblem *problem, OdeReport *report, double t, const double *x) {
    for (int i = 0; i < problem->n; i++) {
        if (!isfinite(x[i])) {
            set_message(report, "state %d is not finite at t = %.17g", i, t);
            return 1;
        }
        if (fabs(x[i]) > DIVERGENCE_LIMIT * problem->nominal[i]) {
            set_message(report, "state %d diverged (|x| = %.3g) at t = %.17g", i, fabs(x[i]), t);
            return 1;
        }
    }
    return 0;
}

static void error_scale(const OdeProblem *problem, const OdeSettings *settings, const double *x,
                        const double *x_new, double *scale) {
    for (int i = 0; i < problem->n; i++) {
        double magnitude = fabs(x[i]);
        if (x_new && fabs(x_new[i]) > magnitude) magnitude = fabs(x_new[i]);
        scale[i] = settings->atol * problem->nominal[i] + settings->rtol * magnitude;
    }
}

static double smallest_step(double t) {
    return 10.0 * fabs(nextafter(t, INFINITY) - t);
}

/*
 * Initial step after Hairer, Norsett & Wanner (II.4): a step whose error estimate for a
 * method of the given order is about the tolerance. Uses x1 and f1 as scratch.
 */
static double initial_step(const OdeProblem *problem, const OdeSettings *settings,
                           OdeReport *report, double t0, const double *x0, const double *f0,
                           double interval, int order, double *x1, double *f1, double *scale) {
    const int n = problem->n;
    error_scale(problem, settings, x0, NULL, scale);
    const double d0 = rms_norm(n, n, x0, scale);
    const double d1 = rms_norm(n, n, f0, scale);
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (h0 > interval) h0 = interval;
    for (int i = 0; i < n; i++) x1[i] = x0[i] + h0 * f0[i];
    if (evaluate_rhs(problem, report, t0 + h0, x1, f1) != 0) return h0 * 1e-3;
    for (int i = 0; i < n; i++) f1[i] -= f0[i];
    const double d2 = rms_norm(n, n, f1, scale) / h0;
    const double dmax = d1 > d2 ? d1 : d2;
    const double h1 = dmax <= 1e-15 ? fmax(1e-6, h0 * 1e-3) : order_root(0.01 / dmax, order);
    double h = fmin(100.0 * h0, h1);
    if (h > interval) h = interval;
    return h;
}

/* ---------------------------------------------------------------------------------------
 * Memory kept between calls
 * ------------------------------------------------------------------------------------- */

/* Where the persistent arrays lie in the caller's memory (the layout of ODE_MEMORY_*). */
typedef struct {
    double *y;                             /* n: solution at memory->t */
    double *f;                             /* n: f(t, y) */
    double *y_old;                         /* n: solution at the start of the last step */
    double *q;                             /* 4n: dense-output coefficients of that step */
    double *jacobian;                      /* n x n (Radau5) */
    double *lu_real;                       /* n x n (Radau5) */
    double *lu_complex_re, *lu_complex_im; /* n x n each (Radau5) */
    int *pivot_real, *pivot_complex;       /* n each (Radau5) */
} MemoryArrays;

static MemoryArrays memory_arrays(int n, double *data, int *ints) {
    const size_t nn = (size_t)n * (size_t)n;
    MemoryArrays a;
    a.y = data;
    a.f = a.y + n;
    a.y_old = a.f + n;
    a.q = a.y_old + n;
    a.jacobian = a.q + 4 * n;
    a.lu_real = a.jacobian + nn;
    a.lu_complex_re = a.lu_real + nn;
    a.lu_complex_im = a.lu_complex_re + nn;
    a.pivot_real = ints;
    a.pivot_complex = ints + n;
    return a;
}

static void ode_memory_reset(OdeMemory *memory) {
    memset(memory, 0, sizeof(*memory));
}

static void ode_memory_restart(OdeMemory *memory) {
    memory->solution = 0;
    memory->dense = 0;
    memory->jacobian = 0;
    memory->factorized = 0;
    memory->keep = 0;
}

static void ode_memory_continue(OdeMemory *memory) {
    if (!memory->solution && !memory->keep) return; /* restarted already: nothing to keep */
    memory->solution = 0;
    if (memory->jacobian == 2) memory->jacobian = 1;
    memory->keep = 1;
}

/* Does the memory hold the solution the caller's state at t_start came from? */
static int continues_from_memory(const OdeMemory *memory, int method, double t_start) {
    if (!memory->solution || memory->method != method) return 0;
    if (t_start == memory->t) return 1;
    return memory->dense && t_start >= memory->t_dense && t_start < memory->t;
}

/*
 * Go on from the solution held if the caller's state at t_start came from it; otherwise
 * start from the caller's x (keeping only the step-size history of the same method) and
 * evaluate f there. Returns 0 on success.
 */
static int resume_or_start(const OdeProblem *problem, OdeMemory *memory, const MemoryArrays *a,
                           int method, double t_start, const double *x, OdeReport *report) {
    if (continues_from_memory(memory, method, t_start)) return 0;
    if (memory->method != method) ode_memory_reset(memory);
    if (memory->keep) {
        /* a smooth change: the predictor stays where it is still an extrapolation */
        if (memory->dense && !(memory->t_dense < t_start)) memory->dense = 0;
        memory->keep = 0;
    } else {
        ode_memory_restart(memory);
    }
    memory->method = method;
    memory->solution = 1;
    memory->t = t_start;
    memcpy(a->y, x, (size_t)problem->n * sizeof(double));
    if (evaluate_rhs(problem, report, t_start, a->y, a->f) == 0) return 0;
    memory->solution = 0;
    set_message(report, "%s: the right-hand side is not finite at t = %.17g",
                method == ODE_METHOD_RADAU5 ? "Radau5" : "DOPRI5", t_start);
    return 1;
}

/*
 * x at t_end: the solution held, or the dense output of the last step, which covers t_end:
 * y_old + scale * sum_k q_k s^(k+1) with s = (t_end - t_dense) / h_dense and scale = h_dense
 * (DOPRI5) or 1 (Radau5).
 */
static void dense_value(const OdeMemory *memory, const MemoryArrays *a, int n, int terms,
                        double scale, double t_end, double *x) {
    if (t_end == memory->t || !memory->dense) {
        memcpy(x, a->y, (size_t)n * sizeof(double));
        return;
    }
    const double s = (t_end - memory->t_dense) / memory->h_dense;
    for (int i = 0; i < n; i++) {
        double sum = 0.0, s_power = s;
        for (int k = 0; k < terms; k++) {
            sum += a->q[k * n + i] * s_power;
            s_power *= s;
        }
        x[i] = a->y_old[i] + scale * sum;
    }
}

static int finite_and_non_negative(double v) {
    return isfinite(v) && v >= 0.0;
}

static const char *ode_memory_problem(int n, const OdeMemory *m, const double *data,
                                      const int *ints) {
    const size_t nn = (size_t)n * (size_t)n;
    const MemoryArrays a = memory_arrays(n, (double *)data, (int *)ints);
    if (m->method < ODE_METHOD_RK4 || m->method > ODE_METHOD_RADAU5 ||
        (m->solution != 0 && m->solution != 1) || (m->dense != 0 && m->dense != 1) ||
        m->jacobian < 0 || m->jacobian > 2 || (m->factorized != 0 && m->factorized != 1) ||
        (m->keep != 0 && m->keep != 1)) {
        return "a flag of the solver memory is out of range";
    }
    if (!isfinite(m->t) || !isfinite(m->t_dense) || !finite_and_non_negative(m->h_dense) ||
        !finite_and_non_negative(m->h_factorized) || !finite_and_non_negative(m->h_next) ||
        !finite_and_non_negative(m->h_previous) || !finite_and_non_negative(m->error_previous)) {
        return "the solver's step-size history is not valid";
    }
    if (m->solution && !(all_finite((size_t)n, a.y) && all_finite((size_t)n, a.f))) {
        return "the solver's solution is not finite";
    }
    if (m->dense && !(m->h_dense > 0.0 && m->t_dense < m->t && all_finite((size_t)n, a.y_old) &&
                      all_finite(4 * (size_t)n, a.q))) {
        return "the solver's dense output is not valid";
    }
    if (m->jacobian && !all_finite(nn, a.jacobian)) return "the solver's Jacobian is not finite";
    if (m->factorized) {
        if (!(m->h_factorized > 0.0) || !all_finite(3 * nn, a.lu_real)) {
            return "the solver's LU factors are not valid";
        }
        for (int k = 0; k < n; k++) {
            if (a.pivot_real[k] < k || a.pivot_real[k] >= n || a.pivot_complex[k] < k ||
                a.pivot_complex[k] >= n) {
                return "a pivot of the solver's LU factors is out of range";
            }
        }
    }
    return NULL;
}

/* ---------------------------------------------------------------------------------------
 * Dense LU decomposition with partial pivoting, column-major, real and complex
 * (the complex matrix is held as separate real and imaginary parts).
 * ------------------------------------------------------------------------------------- */

static int lu_factor_real(int n, double *a, int *pivot) {
    for (int k = 0; k < n; k++) {
        int p = k;
        double largest = fabs(a[k + k * n]);
        for (int i = k + 1; i < n; i++) {
            if (fabs(a[i + k * n]) > largest) {
                largest = fabs(a[i + k * n]);
                p = i;
            }
        }
        pivot[k] = p;
        if (largest == 0.0 || !isfinite(largest)) return 1;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                const double swap = a[k + j * n];
                a[k + j * n] = a[p + j * n];
                a[p + j * n] = swap;
            }
        }
        const double inverse = 1.0 / a[k + k * n];
        for (int i = k + 1; i < n; i++) a[i + k * n] *= inverse;
        for (int j = k + 1; j < n; j++) {
            const double akj = a[k + j * n];
            if (akj == 0.0) continue;
            for (int i = k + 1; i < n; i++) a[i + j * n] -= a[i + k * n] * akj;
        }
    }
    return 0;
}

static void lu_solve_real(int n, const double *lu, const int *pivot, double *b) {
    for (int k = 0; k < n; k++) {
        if (pivot[k] != k) {
            const double swap = b[k];
            b[k] = b[pivot[k]];
            b[pivot[k]] = swap;
        }
    }
    for (int j = 0; j < n; j++) {
        for (int i = j + 1; i < n; i++) b[i] -= lu[i + j * n] * b[j];
    }
    for (int j = n - 1; j >= 0; j--) {
        b[j] /= lu[j + j * n];
        for (int i = 0; i < j; i++) b[i] -= lu[i + j * n] * b[j];
    }
}

/* Pivots are chosen by |re| + |im| (as LAPACK's izamax does): no hypot, whose current
 * glibc symbol version would raise the glibc the unit needs, and no overflow. */
static int lu_factor_complex(int n, double *re, double *im, int *pivot) {
    for (int k = 0; k < n; k++) {
        int p = k;
        double largest = fabs(re[k + k * n]) + fabs(im[k + k * n]);
        for (int i = k + 1; i < n; i++) {
            const double magnitude = fabs(re[i + k * n]) + fabs(im[i + k * n]);
            if (magnitude > largest) {
                largest = magnitude;
                p = i;
            }
        }
        pivot[k] = p;
        if (largest == 0.0 || !isfinite(largest)) return 1;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                double swap = re[k + j * n];
                re[k + j * n] = re[p + j * n];
                re[p + j * n] = swap;
                swap = im[k + j * n];
                im[k + j * n] = im[p + j * n];
                im[p + j * n] = swap;
            }
        }
        /* 1 / pivot */
        const double pr = re[k + k * n], pi = im[k + k * n];
        const double d = pr * pr + pi * pi;
        const double inv_re = pr / d, inv_im = -pi / d;
        for (int i = k + 1; i < n; i++) {
            const double ar = re[i + k * n], ai = im[i + k * n];
            re[i + k * n] = ar * inv_re - ai * inv_im;
            im[i + k * n] = ar * inv_im + ai * inv_re;
        }
        for (int j = k + 1; j < n; j++) {
            const double br = re[k + j * n], bi = im[k + j * n];
            if (br == 0.0 && bi == 0.0) continue;
            for (int i = k + 1; i < n; i++) {
                const double lr = re[i + k * n], li = im[i + k * n];
                re[i + j * n] -= lr * br - li * bi;
                im[i + j * n] -= lr * bi + li * br;
            }
        }
    }
    return 0;
}

static void lu_solve_complex(int n, const double *re, const double *im, const int *pivot,
                             double *b_re, double *b_im) {
    for (int k = 0; k < n; k++) {
        const int p = pivot[k];
        if (p != k) {
            double swap = b_re[k];
            b_re[k] = b_re[p];
            b_re[p] = swap;
            swap = b_im[k];
            b_im[k] = b_im[p];
            b_im[p] = swap;
        }
    }
    for (int j = 0; j < n; j++) {
        const double xr = b_re[j], xi = b_im[j];
        for (int i = j + 1; i < n; i++) {
            const double lr = re[i + j * n], li = im[i + j * n];
            b_re[i] -= lr * xr - li * xi;
            b_im[i] -= lr * xi + li * xr;
        }
    }
    for (int j = n - 1; j >= 0; j--) {
        /* b[j] /= u[j][j] (Smith's division) */
        const double ur = re[j + j * n], ui = im[j + j * n];
        const double ar = b_re[j], ai = b_im[j];
        double xr, xi;
        if (fabs(ur) >= fabs(ui)) {
            const double r = ui / ur, d = ur + ui * r;
            xr = (ar + ai * r) / d;
            xi = (ai - ar * r) / d;
        } else {
            const double r = ur / ui, d = ui + ur * r;
            xr = (ar * r + ai) / d;
            xi = (ai * r - ar) / d;
        }
        b_re[j] = xr;
        b_im[j] = xi;
        for (int i = 0; i < j; i++) {
            const double lr = re[i + j * n], li = im[i + j * n];
            b_re[i] -= lr * xr - li * xi;
            b_im[i] -= lr * xi + li * xr;
        }
    }
}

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
    /* kept between calls (in the caller's memory) */
    double *jacobian;                      /* n x n */
    double *lu_real;                       /* n x n */
    double *lu_complex_re, *lu_complex_im; /* n x n each */
    int *pivot_real, *pivot_complex;
    /* scratch */
    double *z, *w, *f_stage, *dw;  /* 3 x n each, stage-major */
    double *z_predicted;           /* 3 x n */
    double *y_new, *scale, *error, *stage, *ze, *b_re, *b_im; /* n each */
} RadauWork;

static void radau_layout(int n, const MemoryArrays *a, double *work, RadauWork *rw) {
    double *next = work;
    rw->n = n;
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
    rw->b_im = next;
}

/* Factor (mu_real/h) I - J and (mu_complex/h) I - J; returns 0 on success. */
static int radau_factor(const RadauTableau *tab, RadauWork *rw, double h, OdeReport *report) {
    const int n = rw->n;
    const size_t nn = (size_t)n * (size_t)n;
    report->factorizations++;
    for (size_t k = 0; k < nn; k++) {
        rw->lu_real[k] = -rw->jacobian[k];
        rw->lu_complex_re[k] = -rw->jacobian[k];
        rw->lu_complex_im[k] = 0.0;
    }
    for (int i = 0; i < n; i++) {
        rw->lu_real[i + i * n] += tab->mu_real / h;
        rw->lu_complex_re[i + i * n] += tab->mu_re / h;
        rw->lu_complex_im[i + i * n] += tab->mu_im / h;
    }
    if (lu_factor_real(n, rw->lu_real, rw->pivot_real) != 0) return 1;
    return lu_factor_complex(n, rw->lu_complex_re, rw->lu_complex_im, rw->pivot_complex);
}

/*
 * Simplified Newton iteration on the collocation system in the eigenbasis of A
 * (SciPy's solve_collocation_system). z enters as the predictor and leaves as the solution.
 */
static int radau_newton(const OdeProblem *problem, const RadauTableau *tab, RadauWork *rw,
                        OdeReport *report, double t, const double *y, double h, double tol,
                        int *iterations, double *rate_out) {
    const int n = rw->n;
    const double m_real = tab->mu_real / h;
    const double m_re = tab->mu_re / h, m_im = tab->mu_im / h;
    double *z = rw->z, *w = rw->w, *f = rw->f_stage, *dw = rw->dw;
    double dw_norm_old = -1.0, rate = -1.0;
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
        lu_solve_real(n, rw->lu_real, rw->pivot_real, rw->error);
        lu_solve_complex(n, rw->lu_complex_re, rw->lu_complex_im, rw->pivot_complex, rw->b_re,
                         rw->b_im);
        memcpy(dw, rw->error, (size_t)n * sizeof(double));
        memcpy(dw + n, rw->b_re, (size_t)n * sizeof(double));
        memcpy(dw + 2 * n, rw->b_im, (size_t)n * sizeof(double));

        const double dw_norm = rms_norm(3 * n, n, dw, rw->scale);
        if (!isfinite(dw_norm)) break;
        if (dw_norm_old >= 0.0) rate = dw_norm / dw_norm_old;
        if (rate >= 0.0 &&
            (rate >= 1.0 ||
             power(rate, RADAU_NEWTON_MAXITER - k) / (1.0 - rate) * dw_norm > tol)) {
            break;
        }
        for (int i = 0; i < 3 * n; i++) w[i] += dw[i];
        for (int s = 0; s < 3; s++) {
            for (int i = 0; i < n; i++) {
                z[s * n + i] = tab->t[s][0] * w[i] + tab->t[s][1] * w[n + i] +
                               tab->t[s][2] * w[2 * n + i];
            }
        }
        if (dw_norm == 0.0 || (rate >= 0.0 && rate / (1.0 - rate) * dw_norm < tol)) {
            converged = 1;
            break;
        }
        dw_norm_old = dw_norm;
    }
    *iterations = k < RADAU_NEWTON_MAXITER ? k + 1 : RADAU_NEWTON_MAXITER;
    *rate_out = rate;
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
    radau_layout(n, a, work, &rw);
    const double interval = t_end - t_start;
    const double h_max = settings->max_step > 0.0 ? settings->max_step
                         : settings->pass_end     ? INFINITY
                                                  : interval;
    const double target = settings->pass_end ? fmax(settings->t_limit, t_end) : t_end;
    const double newton_tol =
        fmax(10.0 * DBL_EPSILON / settings->rtol, fmin(0.03, sqrt(settings->rtol)));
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
                                         &iterations, &rate);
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
            lu_solve_real(n, rw.lu_real, rw.pivot_real, rw.error);
            error_scale(problem, settings, y, rw.y_new, rw.scale);
            error_norm = rms_norm(n, n, rw.error, rw.scale);
            safety = 0.9 * (2 * RADAU_NEWTON_MAXITER + 1) / (2 * RADAU_NEWTON_MAXITER + iterations);
            if (rejected && error_norm > 1.0) {
                for (int i = 0; i < n; i++) rw.stage[i] = y[i] + rw.error[i];
                if (evaluate_rhs(problem, report, t, rw.stage, rw.error) == 0) {
                    for (int i = 0; i < n; i++) rw.error[i] += rw.ze[i];
                    lu_solve_real(n, rw.lu_real, rw.pivot_real, rw.error);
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
        if (evaluate_rhs(problem, report, t_new, y, f) != 0) {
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

/* ---------------------------------------------------------------------------------------
 * Entry points
 * ------------------------------------------------------------------------------------- */

static size_t ode_work_size(int n) {
    return 22 * (size_t)(n > 0 ? n : 1) + 16;
}

static OdeStatus ode_integrate(const OdeProblem *problem, const OdeSettings *settings,
                               OdeMemory *memory, double *data, int *ints, double t_start,
                               double t_end, double *x, double *work, OdeReport *report) {
    memset(report, 0, sizeof(*report));
    if (!(t_end > t_start)) {
        set_message(report, "the end time %.17g is not after the start time %.17g", t_end,
                    t_start);
        return ODE_FAILURE;
    }
    if (problem->n == 0) return ODE_SUCCESS;
    const MemoryArrays arrays = memory_arrays(problem->n, data, ints);
    switch (settings->method) {
        case ODE_METHOD_RK4:
            ode_memory_reset(memory); /* keeps nothing */
            return integrate_rk4(problem, settings, t_start, t_end, x, work, report);
        case ODE_METHOD_DOPRI5:
            return integrate_dopri5(problem, settings, memory, &arrays, t_start, t_end, x, work,
                                    report);
        case ODE_METHOD_RADAU5:
            if (!problem->jacobian) {
                set_message(report, "Radau5 needs a Jacobian");
                return ODE_FAILURE;
            }
            return integrate_radau5(problem, settings, memory, &arrays, t_start, t_end, x, work,
                                    report);
        default:
            set_message(report, "unknown solver method %d", settings->method);
            return ODE_FAILURE;
    }
}
