/*
 * The instance of a unit whose equations are an explicit ODE der(x) = f(t, x, u, p),
 * y = g(t, x, u, p), independent of the FMI version: its data, the variables by value
 * reference, the generated equations, the solvers, the FMU state and the operations every
 * FMI function reduces to. The FMI 2.0 wrapper (fmi2_unit.c) and the FMI 3.0 wrapper
 * (fmi3_unit.c) include this file and add only what their standard defines: the function
 * names and signatures, which phases accept which call, the callbacks.
 *
 * This file knows nothing about a particular model. Each unit supplies:
 *   unit_config.h      sizes, value references, start values and names (generated), which
 *                      includes
 *   model_equations.h  the CasADi-generated functions f, g and, when the unit is built
 *                      with derivatives (UNIT_HAS_DERIVATIVES), their forward derivatives.
 *                      Without them Radau5 takes its Jacobian by finite differences, one
 *                      right-hand side per colour of the Jacobian's sparsity pattern, and
 *                      the directional derivatives (FMI 2 and 3) are not provided.
 *
 * Value references (all unique; a value reference names one scalar):
 *   UNIT_VR_TIME                     time (independent)
 *   UNIT_VR_STATE0 + i               state x[i]
 *   UNIT_VR_DERIVATIVE0 + i          der(x[i])
 *   UNIT_VR_INPUT0 + i               input u[i]
 *   UNIT_VR_PARAMETER0 + i           parameter p[i]
 *   UNIT_VR_OUTPUT0 + i              output y[i]
 *   UNIT_VR_SOLVER_*                 the solver.* parameters (Real and Integer)
 * An FMI 3.0 array variable is named by the value reference of its first element; its
 * elements are the scalars that follow (variable_size gives how many).
 *
 * The including wrapper defines, before including this file, UNIT_CORE_HOST and the type
 * HostCallbacks (what the importer gave at instantiation), and implements
 *   static void host_log(const HostCallbacks *host, const char *instance_name, int status,
 *                        const char *category, const char *message);
 *   static void *host_calloc(const HostCallbacks *host, size_t count, size_t size);
 *   static void host_free(const HostCallbacks *host, void *memory);
 *   static size_t variable_size(unsigned int vr);  (scalars of the variable vr names;
 *                                                   0 if vr names no variable's start)
 *
 * Every wrapper function checks its phase first (BEGIN): a call in the wrong phase logs a
 * message, puts the instance in the error phase and returns an error. The instance holds
 * all its data; there is no global mutable state. The solvers (ode_solvers.c) are included
 * here, so they are static, and the generated functions are hidden by model_equations.c
 * itself: only the wrapper's FMI functions are exported. Compiled on its own (as a build
 * tool that compiles every .c file does), this file is empty.
 */
#ifndef UNIT_CORE_HOST
typedef int unit_core_is_included_by_a_wrapper; /* compiled alone: nothing */
#else
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ode_solvers.c"
#include "unit_config.h"

#define UNIT_CONCAT_(a, b) a##b
#define UNIT_CONCAT(a, b) UNIT_CONCAT_(a, b)
#define UNIT_ALLOC(n) ((n) > 0 ? (n) : 1)

/* Status codes: the same numbers as fmi2Status and fmi3Status (plain ints, so that either
 * wrapper returns them as its own status type). */
typedef int UnitStatus;
#define UNIT_OK 0
#define UNIT_WARNING 1
#define UNIT_DISCARD 2
#define UNIT_ERROR 3
#define UNIT_FATAL 4

/* Interface types: the same numbers as fmi2Type (saved states record them). */
#define UNIT_MODEL_EXCHANGE 0
#define UNIT_CO_SIMULATION 1

/* Format of a saved FMU state (in memory and serialized). */
#define STATE_MAGIC "FMUBEAM"
#define STATE_FORMAT_VERSION 4u

/* Tolerance on currentCommunicationPoint against the unit's time. */
#define TIME_TOLERANCE(t) (1e-9 * (fabs(t) > 1.0 ? fabs(t) : 1.0))

static void host_log(const HostCallbacks *host, const char *instance_name, int status,
                     const char *category, const char *message);
static void *host_calloc(const HostCallbacks *host, size_t count, size_t size);
static void host_free(const HostCallbacks *host, void *memory);
static size_t variable_size(unsigned int vr);

/* ---------------------------------------------------------------------------------------
 * Phases of the state machine (FMI 3.0's Step Mode is PHASE_STEP_COMPLETE)
 * ------------------------------------------------------------------------------------- */

typedef enum {
    PHASE_INSTANTIATED = 1 << 0,
    PHASE_INITIALIZATION_MODE = 1 << 1,
    PHASE_EVENT_MODE = 1 << 2,
    PHASE_CONTINUOUS_TIME_MODE = 1 << 3,
    PHASE_STEP_COMPLETE = 1 << 4,
    PHASE_STEP_IN_PROGRESS = 1 << 5,
    PHASE_STEP_FAILED = 1 << 6,
    PHASE_STEP_CANCELED = 1 << 7,
    PHASE_TERMINATED = 1 << 8,
    PHASE_ERROR = 1 << 9
} Phase;

#define MASK_ANY_BUT_FATAL                                                                   \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE |                     \
     PHASE_CONTINUOUS_TIME_MODE | PHASE_STEP_COMPLETE | PHASE_STEP_IN_PROGRESS |             \
     PHASE_STEP_FAILED | PHASE_STEP_CANCELED | PHASE_TERMINATED | PHASE_ERROR)

/* ---------------------------------------------------------------------------------------
 * Log categories (the same list is declared in modelDescription.xml)
 * ------------------------------------------------------------------------------------- */

typedef enum {
    LOG_STATUS_WARNING,
    LOG_STATUS_DISCARD,
    LOG_STATUS_ERROR,
    LOG_STATUS_FATAL,
    LOG_CALLS,
    LOG_SOLVER,
    LOG_CATEGORY_COUNT
} LogCategory;

static const char *const log_category_names[LOG_CATEGORY_COUNT] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError",
    "logStatusFatal",   "logCalls",         "logSolver"};

/* ---------------------------------------------------------------------------------------
 * The instance
 * ------------------------------------------------------------------------------------- */

/* Everything that defines where a simulation stands: plain data, copied by get/set FMU
 * state and written byte for byte by serialization. */
typedef struct {
    int phase;
    int fmu_type;
    double time;
    double x[UNIT_ALLOC(UNIT_NX)];
    double u[UNIT_ALLOC(UNIT_NU)];
    /* first and second time derivatives of the inputs set by the importer (FMI 2.0
     * fmi2SetRealInputDerivatives), and which of them it set (bit 1: first, bit 2: second) */
    double u_der[2][UNIT_ALLOC(UNIT_NU)];
    int u_der_set[UNIT_ALLOC(UNIT_NU)];
    /* a rate and its derivative input (hub.omega, hub.alpha) without importer derivatives:
     * the inputs at the previous communication point, that step's length (0: none), the
     * derivative input's slope over this step, the slope the pair implied at the previous
     * point (used or not), and whether the rate follows its derivative over this step (1)
     * or is held (0) */
    double u_previous[UNIT_ALLOC(UNIT_NU)];
    double h_previous;
    double u_slope[UNIT_ALLOC(UNIT_NU)];
    double u_implied[UNIT_ALLOC(UNIT_NU)];
    int u_follows[UNIT_ALLOC(UNIT_NU)];
    double p[UNIT_ALLOC(UNIT_NP)];
    int p_set[UNIT_ALLOC(UNIT_NP)]; /* set by the importer (a follower then keeps its value) */
    double solver_step;
    double solver_rtol;
    double solver_atol;
    int solver_method;
    int solver_substeps;
    int solver_max_steps;
    int last_step_status;
    int solver_reuse;
    int rhs_changed;  /* an input or parameter changed since the last step */
    double stop_time; /* from the experiment's setup; INFINITY if none */
    /* the solver's memory: solution reached (maybe beyond time), dense output, Jacobian,
     * LU factors, step-size history */
    OdeMemory ode_memory;
    double ode_data[UNIT_ALLOC(ODE_MEMORY_DOUBLES(UNIT_NX))];
    int ode_ints[UNIT_ALLOC(ODE_MEMORY_INTS(UNIT_NX))];
} UnitState;

typedef struct {
    char magic[8];
    unsigned int format_version;
    unsigned int state_size;
    char guid[64];
    UnitState state;
} SavedState;

typedef struct {
    long steps, rejected_steps, rhs_evaluations, jacobian_evaluations, factorizations;
} SolverTotals;

typedef struct {
    UnitState s;
    UnitState initial; /* the state right after instantiation, restored by reset */
    int type;          /* UNIT_MODEL_EXCHANGE or UNIT_CO_SIMULATION */
    char *instance_name;
    HostCallbacks host;
    int logging_on;
    int log_enabled[LOG_CATEGORY_COUNT];

    /* caches of values computed from the state */
    int derivatives_valid;
    int outputs_valid;
    double xdot[UNIT_ALLOC(UNIT_NX)];
    double y[UNIT_ALLOC(UNIT_NY)];

    /* scratch */
    double x_backup[UNIT_ALLOC(UNIT_NX)];
    double seed_x[UNIT_ALLOC(UNIT_NX)];
    double x_step[UNIT_ALLOC(UNIT_NX)];
    double seed_u[UNIT_ALLOC(UNIT_NU)];
    double u_now[UNIT_ALLOC(UNIT_NU)]; /* the inputs on their course at the time evaluated */
    double seed_p[UNIT_ALLOC(UNIT_NP)];
    double dxdot[UNIT_ALLOC(UNIT_NX)];
    double dy[UNIT_ALLOC(UNIT_NY)];
    double *ode_work;
    SolverTotals totals; /* since instantiation or the last reset (not part of the state) */
    char problem[256];   /* text of the last problem found in a saved state */

    /* CasADi work arrays and memory handles */
    casadi_int casadi_iw[UNIT_ALLOC(UNIT_SZ_IW)];
    casadi_real casadi_w[UNIT_ALLOC(UNIT_SZ_W)];
    int mem_ode, mem_out;
#if UNIT_HAS_DERIVATIVES
    int mem_ode_fwd, mem_out_fwd;
#endif
} Instance;

/* ---------------------------------------------------------------------------------------
 * Logging
 * ------------------------------------------------------------------------------------- */

static void log_message(const Instance *inst, UnitStatus status, LogCategory category,
                        const char *format, ...) {
    char message[1024];
    va_list args;
    /* warnings and errors always reach the logger; debug categories only when enabled */
    if (category >= LOG_CALLS && !(inst->logging_on && inst->log_enabled[category])) return;
    va_start(args, format);
    vsnprintf(message, sizeof(message), format, args);
    va_end(args);
    host_log(&inst->host, inst->instance_name, status, log_category_names[category], message);
}

/* Log an error, enter the error phase and return UNIT_ERROR. */
static UnitStatus fail(Instance *inst, const char *function, const char *format, ...) {
    char message[1024];
    int used;
    va_list args;
    used = snprintf(message, sizeof(message), "%s: ", function);
    va_start(args, format);
    vsnprintf(message + used, sizeof(message) - (size_t)used, format, args);
    va_end(args);
    inst->s.phase = PHASE_ERROR;
    host_log(&inst->host, inst->instance_name, UNIT_ERROR, log_category_names[LOG_STATUS_ERROR],
             message);
    return UNIT_ERROR;
}

static const char *phase_name(int phase) {
    switch (phase) {
        case PHASE_INSTANTIATED: return "instantiated";
        case PHASE_INITIALIZATION_MODE: return "initialization mode";
        case PHASE_EVENT_MODE: return "event mode";
        case PHASE_CONTINUOUS_TIME_MODE: return "continuous-time mode";
        case PHASE_STEP_COMPLETE: return "step complete";
        case PHASE_STEP_IN_PROGRESS: return "step in progress";
        case PHASE_STEP_FAILED: return "step failed";
        case PHASE_STEP_CANCELED: return "step canceled";
        case PHASE_TERMINATED: return "terminated";
        case PHASE_ERROR: return "error";
        default: return "unknown";
    }
}

/* The start of every function of an instance: the instance, its phase, the call log. */
#define BEGIN(handle, function, mask)                                                        \
    Instance *inst = (Instance *)(handle);                                                   \
    if (!inst) return UNIT_ERROR;                                                            \
    if (!(inst->s.phase & (mask))) {                                                         \
        return fail(inst, function, "illegal call sequence: not allowed in phase '%s'",     \
                    phase_name(inst->s.phase));                                              \
    }                                                                                        \
    log_message(inst, UNIT_OK, LOG_CALLS, "%s", function)

static UnitStatus worst(UnitStatus a, UnitStatus b) {
    return a > b ? a : b;
}

/* ---------------------------------------------------------------------------------------
 * Variables
 * ------------------------------------------------------------------------------------- */

typedef enum {
    REAL_TIME,
    REAL_STATE,
    REAL_DERIVATIVE,
    REAL_INPUT,
    REAL_PARAMETER,
    REAL_OUTPUT,
    REAL_SOLVER_STEP,
    REAL_SOLVER_RTOL,
    REAL_SOLVER_ATOL,
    REAL_UNKNOWN
} RealKind;

static RealKind real_kind(unsigned int vr, int *index) {
    *index = 0;
    if (vr == UNIT_VR_TIME) return REAL_TIME;
    if (vr == UNIT_VR_SOLVER_STEP) return REAL_SOLVER_STEP;
    if (vr == UNIT_VR_SOLVER_RTOL) return REAL_SOLVER_RTOL;
    if (vr == UNIT_VR_SOLVER_ATOL) return REAL_SOLVER_ATOL;
    if (vr >= UNIT_VR_STATE0 && vr < UNIT_VR_STATE0 + UNIT_NX) {
        *index = (int)(vr - UNIT_VR_STATE0);
        return REAL_STATE;
    }
    if (vr >= UNIT_VR_DERIVATIVE0 && vr < UNIT_VR_DERIVATIVE0 + UNIT_NX) {
        *index = (int)(vr - UNIT_VR_DERIVATIVE0);
        return REAL_DERIVATIVE;
    }
    if (vr >= UNIT_VR_INPUT0 && vr < UNIT_VR_INPUT0 + UNIT_NU) {
        *index = (int)(vr - UNIT_VR_INPUT0);
        return REAL_INPUT;
    }
    if (vr >= UNIT_VR_PARAMETER0 && vr < UNIT_VR_PARAMETER0 + UNIT_NP) {
        *index = (int)(vr - UNIT_VR_PARAMETER0);
        return REAL_PARAMETER;
    }
    if (vr >= UNIT_VR_OUTPUT0 && vr < UNIT_VR_OUTPUT0 + UNIT_NY) {
        *index = (int)(vr - UNIT_VR_OUTPUT0);
        return REAL_OUTPUT;
    }
    return REAL_UNKNOWN;
}

static const char *real_name(RealKind kind, int index) {
    switch (kind) {
        case REAL_TIME: return "time";
        case REAL_STATE: return unit_state_names[index];
        case REAL_DERIVATIVE: return unit_state_names[index]; /* der() of it */
        case REAL_INPUT: return unit_input_names[index];
        case REAL_PARAMETER: return unit_parameter_names[index];
        case REAL_OUTPUT: return unit_output_names[index];
        case REAL_SOLVER_STEP: return "solver.step";
        case REAL_SOLVER_RTOL: return "solver.rtol";
        case REAL_SOLVER_ATOL: return "solver.atol";
        default: return "(unknown)";
    }
}

static void invalidate(Instance *inst) {
    inst->derivatives_valid = 0;
    inst->outputs_valid = 0;
}

/* The solver forgets everything (a new start, another method). */
static void reset_solver(Instance *inst) {
    ode_memory_reset(&inst->s.ode_memory);
    memset(inst->s.ode_data, 0, sizeof(inst->s.ode_data));
    memset(inst->s.ode_ints, 0, sizeof(inst->s.ode_ints));
    inst->s.rhs_changed = 0;
}

/* The right-hand side changed (an input or a parameter): the solver goes on from the state
 * at the current time with a new Jacobian and no predictor, and the next step ends at the
 * communication point. */
static void note_rhs_change(Instance *inst) {
    ode_memory_restart(&inst->s.ode_memory);
    inst->s.rhs_changed = 1;
}

/* An input changed: in Co-Simulation the solver goes on with its step size, Jacobian and
 * predictor (ode_memory_continue), since a signal sampled at communication points changes
 * there by what its course predicts plus a little; its own tests judge whether they still
 * fit. The next step ends at the communication point. */
static void note_input_change(Instance *inst) {
    ode_memory_continue(&inst->s.ode_memory);
    inst->s.rhs_changed = 1;
}

/* Bitwise comparison: any change of a value the equations read counts. */
static int same_value(double a, double b) {
    return memcmp(&a, &b, sizeof(double)) == 0;
}

/* ---------------------------------------------------------------------------------------
 * The course of the inputs over a communication step
 * ------------------------------------------------------------------------------------- */

/*
 * First and second time derivatives of input i at the unit's time (the communication
 * point): those the importer set (FMI 2.0 input derivatives) and otherwise, for a rate
 * whose derivative is an input too (unit_input_derivative: hub.alpha of hub.omega) and
 * that follows it over this step (u_follows, see estimate_slopes), that input as its first
 * derivative and the derivative input's slope as its second; the derivative input itself
 * changes at its slope (u_slope). Other inputs are held. Only Co-Simulation steps: in
 * Model Exchange the importer sets the inputs at each time it evaluates.
 */
static void input_course(const Instance *inst, int i, double *d1, double *d2) {
    const int set = inst->s.u_der_set[i], derivative = unit_input_derivative[i];
    const double slope = inst->s.u_slope[i];
    if (derivative >= 0 && !(set & 1) && inst->s.u_follows[i]) {
        *d1 = inst->s.u[derivative];
        *d2 = (inst->s.u_der_set[derivative] & 1) ? inst->s.u_der[0][derivative]
                                                  : inst->s.u_slope[derivative];
        return;
    }
    *d1 = (set & 1) ? inst->s.u_der[0][i] : slope;
    *d2 = (set & 2) ? inst->s.u_der[1][i] : 0.0;
}

/*
 * At the start of a communication step: the slope of each derivative input whose rate is
 * an input too and for which the importer gave no derivatives, from the cubic that matches
 * the rate and its derivative at the previous and this communication point (the rate's
 * second derivative at this point: exact for cubics, so the derivative input's error over
 * a step is third order in the step). That is what the two inputs say about their own
 * course. A pair is smooth over the previous step when the rate's change agrees with the
 * trapezoidal integral of its derivative to within a quarter of the larger of the rate's
 * change and h times the derivative's (a sampled smooth signal: third order against
 * first; a jump of the derivative: half of h times the jump; a rate held while its
 * derivative is not zero: all of it). A pair that is not smooth is held over the step as
 * set. The derivative input follows its slope only where the slope the pair implied at
 * the previous point predicted its value at this one to within a quarter of its change
 * (a sampled smooth signal: second order against first; samples of a signal that a
 * coupling computes from this unit's own outputs, which extrapolate badly, are held).
 * Over the first step (no previous point yet) both are held too: a pair that starts with
 * a derivative α0 not zero is off by α0 h^2 / 2 in the rate's integral (the importer's
 * input derivatives avoid that). Returns 2 if any pair jumped (the solver starts afresh),
 * 1 if a course changed otherwise (the solver's steps must not pass the communication
 * point), 0 if no course changed.
 */
static int estimate_slopes(Instance *inst) {
    int result = 0;
    const double h = inst->s.h_previous;
    const double *u = inst->s.u, *before = inst->s.u_previous;
    for (int i = 0; i < UNIT_NU; i++) {
        const int j = unit_input_derivative[i];
        if (j < 0) continue;
        const double slope_before = inst->s.u_slope[j];
        const int follows_before = inst->s.u_follows[i];
        inst->s.u_slope[j] = 0.0;
        inst->s.u_follows[i] = 0;
        if (inst->s.u_der_set[i] || inst->s.u_der_set[j] || !(h > 0.0)) {
            if (follows_before || slope_before != 0.0) result = result > 1 ? result : 1;
            inst->s.u_implied[j] = 0.0;
            continue;
        }
        const double mismatch = fabs(u[i] - before[i] - 0.5 * h * (before[j] + u[j]));
        const double rounding = 8.0 * DBL_EPSILON *
                                (fabs(u[i]) + fabs(before[i]) + h * (fabs(u[j]) + fabs(before[j])));
        const double change = fmax(h * fabs(u[j] - before[j]), fabs(u[i] - before[i]));
        if (mismatch > 0.25 * change + rounding) {
            result = 2;
            inst->s.u_implied[j] = 0.0;
            continue;
        }
        const double implied = (6.0 * (before[i] - u[i]) / h + 2.0 * before[j] + 4.0 * u[j]) / h;
        const double predicted = before[j] + h * inst->s.u_implied[j];
        const double rounding_j = 8.0 * DBL_EPSILON * (fabs(u[j]) + fabs(before[j]));
        if (fabs(u[j] - predicted) <= 0.25 * fabs(u[j] - before[j]) + rounding_j) {
            inst->s.u_slope[j] = implied;
        }
        inst->s.u_implied[j] = implied;
        inst->s.u_follows[i] = 1;
        if (!follows_before || !same_value(inst->s.u_slope[j], slope_before)) {
            result = result > 1 ? result : 1;
        }
    }
    return result;
}

/* The inputs at time t on their course from the communication point (Taylor polynomial of
 * second order); Model Exchange and the communication point itself: the inputs as set. */
static const double *inputs_at(Instance *inst, double t) {
    const double tau = t - inst->s.time;
    if (inst->type != UNIT_CO_SIMULATION || tau == 0.0) return inst->s.u;
    for (int i = 0; i < UNIT_NU; i++) {
        double d1, d2;
        input_course(inst, i, &d1, &d2);
        inst->u_now[i] = inst->s.u[i] + tau * (d1 + 0.5 * tau * d2);
    }
    return inst->u_now;
}

/* After a step of length h: the inputs and the derivatives the importer set move along
 * their course to the new communication point, so an input the importer does not set again
 * goes on as it was (and one set again to its predicted value changes nothing). */
static void advance_inputs(Instance *inst, double h) {
    double moved[UNIT_ALLOC(UNIT_NU)];
    for (int i = 0; i < UNIT_NU; i++) {
        double d1, d2;
        input_course(inst, i, &d1, &d2);
        moved[i] = inst->s.u[i] + h * (d1 + 0.5 * h * d2);
        if ((inst->s.u_der_set[i] & 3) == 3) inst->s.u_der[0][i] += h * inst->s.u_der[1][i];
    }
    for (int i = 0; i < UNIT_NU; i++) inst->s.u[i] = moved[i];
}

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

/* ---------------------------------------------------------------------------------------
 * Start values from the unit's resources
 *
 * A unit copy may carry <resources>/start_values.txt, one "name = value" per line ('#'
 * starts a comment line; names are the scalar names, q.v[1] for an element of an FMI 3.0
 * array): start values that replace the built-in ones at instantiation, so that every
 * importer starts the unit where its modelDescription.xml says, without setting anything.
 * Each value goes through the setters' range checks. No file: the built-in start values. A
 * malformed file: the instantiation fails with a message naming the file and the line.
 * ------------------------------------------------------------------------------------- */

#define START_VALUES_FILE "start_values.txt"
#define START_VALUES_LINE 1024

/* Value reference and type (1: Integer) of a scalar that takes a start value. */
static int settable_variable(const char *name, unsigned int *vr, int *integer) {
    static const struct {
        const char *name;
        unsigned int vr;
        int integer;
    } solver[] = {{"solver.step", UNIT_VR_SOLVER_STEP, 0},
                  {"solver.rtol", UNIT_VR_SOLVER_RTOL, 0},
                  {"solver.atol", UNIT_VR_SOLVER_ATOL, 0},
                  {"solver.method", UNIT_VR_SOLVER_METHOD, 1},
                  {"solver.substeps", UNIT_VR_SOLVER_SUBSTEPS, 1},
                  {"solver.max_steps", UNIT_VR_SOLVER_MAX_STEPS, 1},
                  {"solver.reuse", UNIT_VR_SOLVER_REUSE, 1}};
    *integer = 0;
    for (int i = 0; i < UNIT_NX; i++) {
        if (strcmp(name, unit_state_names[i]) == 0) {
            *vr = UNIT_VR_STATE0 + (unsigned int)i;
            return 1;
        }
    }
    for (int i = 0; i < UNIT_NU; i++) {
        if (strcmp(name, unit_input_names[i]) == 0) {
            *vr = UNIT_VR_INPUT0 + (unsigned int)i;
            return 1;
        }
    }
    for (int i = 0; i < UNIT_NP; i++) {
        if (strcmp(name, unit_parameter_names[i]) == 0) {
            *vr = UNIT_VR_PARAMETER0 + (unsigned int)i;
            return 1;
        }
    }
    for (size_t i = 0; i < sizeof(solver) / sizeof(solver[0]); i++) {
        if (strcmp(name, solver[i].name) == 0) {
            *vr = solver[i].vr;
            *integer = solver[i].integer;
            return 1;
        }
    }
    return 0;
}

/* Apply one line: 0 if it is blank, a comment or applied; otherwise 1 with the reason in
 * ``why`` (names cut at 200 characters, so that every reason fits). ``f`` names the
 * instantiating function in the setters' messages. */
static int apply_start_line(Instance *inst, const char *f, char *line, char *why,
                            size_t size) {
    char *p = line, *name, *end;
    unsigned int vr;
    int integer;
    double value;
    while (*p == ' ' || *p == '\t') p++;
    if (*p == '\0' || *p == '\n' || *p == '\r' || *p == '#') return 0;
    name = p;
    while (*p && *p != ' ' && *p != '\t' && *p != '=' && *p != '\n' && *p != '\r') p++;
    end = p;
    while (*p == ' ' || *p == '\t') p++;
    if (*p != '=' || end == name) {
        snprintf(why, size, "expected 'name = value'");
        return 1;
    }
    *end = '\0';
    p++;
    errno = 0;
    value = strtod(p, &end);
    if (end == p || errno == ERANGE || !isfinite(value)) {
        snprintf(why, size, "the value of %.200s is not a finite number", name);
        return 1;
    }
    while (*end == ' ' || *end == '\t' || *end == '\n' || *end == '\r') end++;
    if (*end != '\0') {
        snprintf(why, size, "unexpected text after the value of %.200s", name);
        return 1;
    }
    if (!settable_variable(name, &vr, &integer)) {
        snprintf(why, size,
                 "%.200s is not a state, input, parameter or solver setting of unit %.200s", name,
                 UNIT_MODEL_IDENTIFIER);
        return 1;
    }
    if (integer) {
        if (value != floor(value) || fabs(value) > 2147483647.0) {
            snprintf(why, size, "%.200s is an Integer, not %.17g", name, value);
            return 1;
        }
        const int whole = (int)value;
        if (set_integers(inst, f, &vr, 1, &whole, 1) != UNIT_OK) {
            snprintf(why, size, "%.200s = %d was refused (see the message before)", name, whole);
            return 1;
        }
    } else if (set_real(inst, f, vr, value, f) != UNIT_OK) {
        snprintf(why, size, "%.200s = %.17g was refused (see the message before)", name, value);
        return 1;
    }
    return 0;
}

/* Read <folder>/start_values.txt if there is one; 0 on success (or no file). */
static int apply_start_file(Instance *inst, const char *f, const char *folder) {
    char path[4200], line[START_VALUES_LINE], why[512], message[4800];
    int number = 0, failed = 0;
    FILE *file;
    if (!folder || !folder[0]) return 0;
    const size_t length = strlen(folder);
    const int separated = folder[length - 1] == '/' || folder[length - 1] == '\\';
    if (length + sizeof(START_VALUES_FILE) + 1 > sizeof(path)) return 0;
    snprintf(path, sizeof(path), "%s%s%s", folder, separated ? "" : "/", START_VALUES_FILE);
    file = fopen(path, "r");
    if (!file) {
        if (errno == ENOENT || errno == ENOTDIR) return 0;
        snprintf(message, sizeof(message), "%s: cannot read %s: %s", f, path, strerror(errno));
        host_log(&inst->host, inst->instance_name, UNIT_ERROR, "logStatusError", message);
        return 1;
    }
    while (!failed && fgets(line, sizeof(line), file)) {
        number++;
        if (!strchr(line, '\n') && !feof(file)) {
            snprintf(why, sizeof(why), "longer than %d characters", START_VALUES_LINE - 2);
            failed = 1;
        } else {
            failed = apply_start_line(inst, f, line, why, sizeof(why));
        }
    }
    if (!failed && ferror(file)) {
        snprintf(why, sizeof(why), "read error");
        failed = 1;
    }
    fclose(file);
    if (failed) {
        snprintf(message, sizeof(message), "%s: %s, line %d: %s", f, path, number, why);
        host_log(&inst->host, inst->instance_name, UNIT_ERROR, "logStatusError", message);
    }
    return failed;
}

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
    const char *memory = ode_memory_problem(UNIT_NX, &s->ode_memory, s->ode_data, s->ode_ints);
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
