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

/* The start values a unit carries, in its resources folder (unit_start_values.c). */
#define START_VALUES_FILE "start_values.txt"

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

/* The parts of the core, in the order they build on each other. */
#include "unit_equations.c"
#include "unit_lifecycle.c"
#include "unit_values.c"
#include "unit_start_values.c"
#include "unit_state.c"
#include "unit_stepping.c"

#endif /* UNIT_CORE_HOST */
