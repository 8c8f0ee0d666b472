/*
 * ODE solvers used inside a communication step (fmi2DoStep, fmi3DoStep).
 *
 * Generic: they know nothing about FMI or about a particular model. A problem is
 * der(x) = f(t, x) given by callbacks; the caller keeps inputs and parameters in the
 * callback context.
 *
 * What a solver carries from one call to the next (the solution it has reached, which may
 * lie beyond the caller's time, the dense output of its last step, the Jacobian and its
 * factorisations, the step-size history) lives in memory the caller owns and stores with
 * the unit's state: an OdeMemory struct of scalars and two plain arrays of
 * ODE_MEMORY_DOUBLES(n) doubles and ODE_MEMORY_INTS(n) ints. Saving and restoring those
 * three restores the solver exactly, so a simulation replays bit for bit.
 *
 * The unit's core (unit_core.c, included by each FMI wrapper) includes ode_solvers.c into
 * the wrapper's translation unit: every function here is static, so no solver symbol
 * leaves the unit's library and two units' sources can be linked into one program.
 */
#ifndef ODE_SOLVERS_H
#define ODE_SOLVERS_H

#include <stddef.h>

/* ODE_METHOD_RK4 (classical Runge-Kutta, fixed step), ODE_METHOD_DOPRI5 (Dormand-Prince
 * 5(4), adaptive, explicit, dense output), ODE_METHOD_RADAU5 (Radau IIA order 5, adaptive,
 * implicit, L-stable, dense output): their numbers are generated with each unit from
 * fmubeam.fmu.solver. */
#include "solver_methods.h"

/* der(x) at (t, x); returns 0 on success. */
typedef int (*OdeRhsFunction)(void *context, double t, const double *x, double *xdot);

/* Column-major n x n Jacobian d(xdot)/dx at (t, x), xdot = f(t, x); returns 0 on success. */
typedef int (*OdeJacobianFunction)(void *context, double t, const double *x, const double *xdot,
                                   double *jacobian);

typedef struct {
    int n;                        /* number of states */
    void *context;                /* passed to the callbacks */
    OdeRhsFunction rhs;
    OdeJacobianFunction jacobian; /* needed by ODE_METHOD_RADAU5 only */
    const double *nominal;        /* state nominals: absolute tolerance of x[i] is atol*nominal[i] */
    /* k > 0: x = (q, v) with n = 2 k and der(q) = v exactly, so that Radau5 factors k x k
     * matrices instead of n x n; 0: no such structure */
    int second_order;
} OdeProblem;

typedef struct {
    int method;      /* ODE_METHOD_* */
    int substeps;    /* RK4: steps per call (at least) */
    int max_steps;   /* attempted steps per call, all methods */
    double max_step; /* largest step; 0 means no limit (RK4: no limit beyond substeps) */
    double rtol;     /* relative tolerance of the adaptive methods */
    double atol;     /* absolute tolerance, scaled by the state nominals */
    /* Adaptive methods: 1 lets steps pass t_end (the result at t_end is then interpolated
     * from the dense output of the step that covers it, and the solver keeps the solution
     * it reached for the next call); 0 ends the last step exactly at t_end and limits
     * steps to the interval when max_step is 0. */
    int pass_end;
    double t_limit;  /* steps never pass max(t_limit, t_end) (the stop time); INFINITY: none */
} OdeSettings;

/* Persistent arrays of a problem with n states (sizes usable in constant expressions). */
#define ODE_MEMORY_DOUBLES(n) (4 * (n) * (n) + 7 * (n))
#define ODE_MEMORY_INTS(n) (2 * (n))

/* The scalars of what a solver carries from one call to the next (plain data). */
typedef struct {
    int method;            /* ODE_METHOD_* that wrote this memory; another one starts afresh */
    int solution;          /* 1: the arrays hold the solution y(t) and f(t, y) reached so far */
    int dense;             /* 1: the dense output of the last step, [t_dense, t], is held */
    int jacobian;          /* Radau5: 0 none, 1 held, 2 evaluated at the current (t, y) */
    int factorized;        /* Radau5: LU factors for the step h_factorized and that Jacobian */
    int keep;              /* 1: the next start keeps the Jacobian, factors and predictor */
    int rhs_pending;       /* Radau5: 1 while f(t, y) of the solution held is not yet evaluated */
    double t;              /* time of the solution held */
    double t_dense;        /* start of the last step */
    double h_dense;        /* its length */
    double h_factorized;   /* step the LU factors were computed for */
    double h_next;         /* proposed next step; 0 means "choose one" */
    double h_previous;     /* last accepted step (Radau step-size predictor); 0 means none */
    double error_previous; /* error norm of that step; 0 means none */
    double newton_rate;    /* Radau5: Newton's last rate as rate / (1 - rate); 0 means none */
} OdeMemory;

/* What happened during one call; message says why a call failed. */
typedef struct {
    long steps;
    long rejected_steps;
    long rhs_evaluations;
    long jacobian_evaluations;
    long factorizations;
    char message[256];
} OdeReport;

typedef enum { ODE_SUCCESS = 0, ODE_FAILURE = 1 } OdeStatus;

/* Work arrays (scratch, nothing kept between calls) for a problem with n states. */
static size_t ode_work_size(int n); /* number of doubles */

/* Forget everything: the next call starts from the caller's state and chooses a step. */
static void ode_memory_reset(OdeMemory *memory);

/*
 * The right-hand side changed (an input or a parameter) or the caller's state is to be
 * used: the next call starts from the caller's x at t_start, with a new Jacobian and new
 * factorisations and without a predictor; the step-size history is kept.
 */
static void ode_memory_restart(OdeMemory *memory);

/*
 * The right-hand side changed smoothly (an input that follows its course): the next call
 * starts from the caller's x at t_start and evaluates f there, but keeps the Jacobian (as
 * an old one: Radau5 renews it when Newton converges slowly), its factorisations, the
 * predictor and the step-size history. The solver's own tests (Newton's rate, the error
 * estimate) decide whether they still fit; a change they reject costs a few steps.
 */
static void ode_memory_continue(OdeMemory *memory);

/* Why memory (e.g. read from a serialized state) cannot be used, or NULL if it can
 * (second_order as in OdeProblem). */
static const char *ode_memory_problem(int n, int second_order, const OdeMemory *memory,
                                      const double *data, const int *ints);

/*
 * Advance from t_start to t_end; x (in/out) is the state at t_start on entry and at t_end
 * on return. If memory holds a solution that the caller's state at t_start came from, the
 * solver continues from it (x on entry is then not read). On failure, report->message says
 * why and x holds an undefined value: the caller restores its own copy and resets memory.
 */
static OdeStatus ode_integrate(const OdeProblem *problem, const OdeSettings *settings,
                               OdeMemory *memory, double *data, int *ints, double t_start,
                               double t_end, double *x, double *work, OdeReport *report);

#endif /* ODE_SOLVERS_H */
