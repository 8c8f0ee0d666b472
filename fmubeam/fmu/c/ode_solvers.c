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
    memory->rhs_pending = 0;
    memory->newton_rate = 0.0;
}

static void ode_memory_continue(OdeMemory *memory) {
    if (!memory->solution && !memory->keep) return; /* restarted already: nothing to keep */
    memory->solution = 0;
    memory->rhs_pending = 0;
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
    if (continues_from_memory(memory, method, t_start)) {
        if (!memory->rhs_pending) return 0;
        memory->rhs_pending = 0; /* the last call deferred f at the solution it reached */
        if (evaluate_rhs(problem, report, memory->t, a->y, a->f) == 0) return 0;
        memory->solution = 0;
        set_message(report, "Radau5: the right-hand side is not finite at t = %.17g",
                    memory->t);
        return 1;
    }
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

static const char *ode_memory_problem(int n, int second_order, const OdeMemory *m,
                                      const double *data, const int *ints) {
    const size_t nn = (size_t)n * (size_t)n;
    const MemoryArrays a = memory_arrays(n, (double *)data, (int *)ints);
    if (m->method < ODE_METHOD_RK4 || m->method > ODE_METHOD_RADAU5 ||
        (m->solution != 0 && m->solution != 1) || (m->dense != 0 && m->dense != 1) ||
        m->jacobian < 0 || m->jacobian > 2 || (m->factorized != 0 && m->factorized != 1) ||
        (m->keep != 0 && m->keep != 1) || (m->rhs_pending != 0 && m->rhs_pending != 1)) {
        return "a flag of the solver memory is out of range";
    }
    if (!isfinite(m->t) || !isfinite(m->t_dense) || !finite_and_non_negative(m->h_dense) ||
        !finite_and_non_negative(m->h_factorized) || !finite_and_non_negative(m->h_next) ||
        !finite_and_non_negative(m->h_previous) || !finite_and_non_negative(m->error_previous) ||
        !finite_and_non_negative(m->newton_rate)) {
        return "the solver's step-size history is not valid";
    }
    if (m->solution &&
        !(all_finite((size_t)n, a.y) && (m->rhs_pending || all_finite((size_t)n, a.f)))) {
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
        const int size = second_order > 0 ? second_order : n; /* of the factored matrices */
        for (int k = 0; k < n; k++) { /* the pivots beyond size are never written: zero */
            const int low = k < size ? k : 0, high = k < size ? size - 1 : 0;
            if (a.pivot_real[k] < low || a.pivot_real[k] > high || a.pivot_complex[k] < low ||
                a.pivot_complex[k] > high) {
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

/* The methods. */
#define ODE_SOLVERS_PARTS
#include "ode_explicit.c"
#include "ode_radau5.c"

/* ---------------------------------------------------------------------------------------
 * Entry points
 * ------------------------------------------------------------------------------------- */

static size_t ode_work_size(int n) {
    return 24 * (size_t)(n > 0 ? n : 1) + 16;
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
    if (problem->second_order < 0 || (problem->second_order > 0 &&
                                      2 * problem->second_order != problem->n)) {
        set_message(report, "second_order = %d does not halve %d states",
                    problem->second_order, problem->n);
        return ODE_FAILURE;
    }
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
