/*
 * Generic FMI 2.0 implementation (Co-Simulation and Model Exchange in one binary) for a
 * unit whose equations are an explicit ODE der(x) = f(t, x, u, p), y = g(t, x, u, p).
 *
 * What is common to the FMI versions (the instance, the equations, the solvers, the FMU
 * state) is unit_core.c, included here; this file adds the FMI 2.0 functions, which phases
 * accept each of them (like the Reference FMUs: a call in the wrong phase logs a message,
 * puts the instance in the error phase and returns fmi2Error) and the importer's callbacks
 * (memory and a printf-style logger). Every value reference names one scalar.
 *
 * This file and the generated model_equations.c are the unit's two translation units:
 * unit_core.c and the solvers it includes (ode_solvers.c) are included here, so they are
 * static. Only the fmi2* functions are exported, whatever the compiler flags; the library
 * needs the C math library (-lm).
 */
#include "fmi2Functions.h"

/* What the importer gave at instantiation: memory and logging. */
typedef struct {
    fmi2CallbackFunctions functions;
} HostCallbacks;

#define UNIT_CORE_HOST
#include "unit_core.c"

/* ---------------------------------------------------------------------------------------
 * The phases each function accepts
 * ------------------------------------------------------------------------------------- */

#define MASK_fmi2SetDebugLogging MASK_ANY_BUT_FATAL
#define MASK_fmi2SetupExperiment PHASE_INSTANTIATED
#define MASK_fmi2EnterInitializationMode PHASE_INSTANTIATED
#define MASK_fmi2ExitInitializationMode PHASE_INITIALIZATION_MODE
#define MASK_fmi2Terminate                                                                   \
    (PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE | PHASE_STEP_COMPLETE | PHASE_STEP_FAILED)
#define MASK_fmi2Reset                                                                       \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE |                     \
     PHASE_CONTINUOUS_TIME_MODE | PHASE_STEP_COMPLETE | PHASE_STEP_FAILED |                  \
     PHASE_STEP_CANCELED | PHASE_TERMINATED | PHASE_ERROR)
#define MASK_fmi2GetReal                                                                     \
    (PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE |             \
     PHASE_STEP_COMPLETE | PHASE_STEP_FAILED | PHASE_STEP_CANCELED | PHASE_TERMINATED |      \
     PHASE_ERROR)
#define MASK_fmi2SetReal                                                                     \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE |                     \
     PHASE_CONTINUOUS_TIME_MODE | PHASE_STEP_COMPLETE)
#define MASK_fmi2SetInteger                                                                  \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE | PHASE_STEP_COMPLETE)
#define MASK_fmi2FMUstate MASK_fmi2Reset
#define MASK_fmi2GetDirectionalDerivative MASK_fmi2GetReal
/* Model Exchange */
#define MASK_fmi2EnterEventMode (PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE)
#define MASK_fmi2NewDiscreteStates PHASE_EVENT_MODE
#define MASK_fmi2EnterContinuousTimeMode PHASE_EVENT_MODE
#define MASK_fmi2CompletedIntegratorStep PHASE_CONTINUOUS_TIME_MODE
#define MASK_fmi2SetTime (PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE)
#define MASK_fmi2SetContinuousStates PHASE_CONTINUOUS_TIME_MODE
#define MASK_fmi2GetEventIndicators                                                          \
    (PHASE_INITIALIZATION_MODE | PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE |             \
     PHASE_TERMINATED | PHASE_ERROR)
#define MASK_fmi2GetContinuousStates MASK_fmi2GetEventIndicators
#define MASK_fmi2GetDerivatives                                                              \
    (PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE | PHASE_TERMINATED | PHASE_ERROR)
#define MASK_fmi2GetNominalsOfContinuousStates                                               \
    (PHASE_INSTANTIATED | PHASE_EVENT_MODE | PHASE_CONTINUOUS_TIME_MODE | PHASE_TERMINATED | \
     PHASE_ERROR)
/* Co-Simulation */
#define MASK_fmi2SetRealInputDerivatives                                                     \
    (PHASE_INSTANTIATED | PHASE_INITIALIZATION_MODE | PHASE_STEP_COMPLETE)
#define MASK_fmi2GetRealOutputDerivatives                                                    \
    (PHASE_STEP_COMPLETE | PHASE_STEP_FAILED | PHASE_STEP_CANCELED | PHASE_TERMINATED |      \
     PHASE_ERROR)
#define MASK_fmi2DoStep PHASE_STEP_COMPLETE
#define MASK_fmi2CancelStep PHASE_STEP_IN_PROGRESS
#define MASK_fmi2GetStatus                                                                   \
    (PHASE_STEP_COMPLETE | PHASE_STEP_IN_PROGRESS | PHASE_STEP_FAILED | PHASE_TERMINATED)

/* ---------------------------------------------------------------------------------------
 * The importer's callbacks
 * ------------------------------------------------------------------------------------- */

/* The logger takes a printf format: '%' is escaped. */
static void host_log(const HostCallbacks *host, const char *instance_name, int status,
                     const char *category, const char *message) {
    char escaped[2048];
    size_t k = 0;
    if (!host->functions.logger) return;
    for (const char *c = message; *c && k + 2 < sizeof(escaped); c++) {
        if (*c == '%') escaped[k++] = '%';
        escaped[k++] = *c;
    }
    escaped[k] = '\0';
    host->functions.logger(host->functions.componentEnvironment,
                           instance_name ? instance_name : "", (fmi2Status)status, category,
                           escaped);
}

static void *host_calloc(const HostCallbacks *host, size_t count, size_t size) {
    return host->functions.allocateMemory(count, size);
}

static void host_free(const HostCallbacks *host, void *memory) {
    host->functions.freeMemory(memory);
}

/* Every value reference names one scalar. */
static size_t variable_size(unsigned int vr) {
    (void)vr;
    return 1;
}

/* ---------------------------------------------------------------------------------------
 * Inquire platform and version, logging
 * ------------------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) {
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void) {
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    BEGIN(c, "fmi2SetDebugLogging", MASK_fmi2SetDebugLogging);
    return set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn, nCategories, categories);
}

/* ---------------------------------------------------------------------------------------
 * Creation and destruction
 * ------------------------------------------------------------------------------------- */

/* The file path of a "file:" URI (percent-decoded); 0 if it is no file URI or too long.
 * FMI 2.0 gives the resources as a URI; the core reads start values from a folder. */
static int file_uri_path(const char *uri, char *path, size_t size) {
    const char *p;
    size_t k = 0;
    if (strncmp(uri, "file://", 7) == 0) {
        p = uri + 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(uri, "file:/", 6) == 0) {
        p = uri + 5;
    } else {
        return 0;
    }
    if (*p != '/') return 0; /* a host other than localhost */
    if (p[1] && p[2] == ':') p++; /* file:///C:/... is the Windows path C:/... */
    for (; *p; p++) {
        char c = *p;
        if (c == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], '\0'};
            char *end;
            c = (char)strtol(hex, &end, 16);
            if (*end != '\0') return 0;
            p += 2;
        }
        if (k + 1 >= size) return 0;
        path[k++] = c;
    }
    path[k] = '\0';
    return 1;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    HostCallbacks host;
    char folder[4096];
    (void)visible;
    if (!functions) return NULL;
    host.functions = *functions;
    if (!functions->allocateMemory || !functions->freeMemory) {
        host_log(&host, instanceName, UNIT_ERROR, "logStatusError",
                 "fmi2Instantiate: the callbacks allocateMemory and freeMemory are required");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        host_log(&host, instanceName, UNIT_ERROR, "logStatusError",
                 "fmi2Instantiate: fmuType must be fmi2ModelExchange or fmi2CoSimulation");
        return NULL;
    }
    /* the resources as a file URI; start values are read only from a local folder */
    const int local = fmuResourceLocation &&
                      file_uri_path(fmuResourceLocation, folder, sizeof(folder));
    return create_instance(&host, "fmi2Instantiate", instanceName, fmuGUID, "GUID",
                           fmuType == fmi2CoSimulation ? UNIT_CO_SIMULATION
                                                       : UNIT_MODEL_EXCHANGE,
                           loggingOn, local ? folder : NULL);
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    log_message(inst, UNIT_OK, LOG_CALLS, "fmi2FreeInstance");
    free_instance(inst);
}

/* ---------------------------------------------------------------------------------------
 * Initialization, termination, reset
 * ------------------------------------------------------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    BEGIN(c, "fmi2SetupExperiment", MASK_fmi2SetupExperiment);
    return setup_experiment(inst, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime,
                            stopTimeDefined, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(c, "fmi2EnterInitializationMode", MASK_fmi2EnterInitializationMode);
    inst->s.phase = PHASE_INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN(c, "fmi2ExitInitializationMode", MASK_fmi2ExitInitializationMode);
    return exit_initialization(inst);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN(c, "fmi2Terminate", MASK_fmi2Terminate);
    return terminate_instance(inst, "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(c, "fmi2Reset", MASK_fmi2Reset);
    return reset_instance(inst);
}

/* ---------------------------------------------------------------------------------------
 * Getting and setting variable values
 * ------------------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    BEGIN(c, "fmi2GetReal", MASK_fmi2GetReal);
    return get_reals(inst, "fmi2GetReal", vr, nvr, value, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    BEGIN(c, "fmi2SetReal", MASK_fmi2SetReal);
    return set_reals(inst, "fmi2SetReal", vr, nvr, value, nvr, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    BEGIN(c, "fmi2GetInteger", MASK_fmi2GetReal);
    return get_integers(inst, "fmi2GetInteger", vr, nvr, value, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    BEGIN(c, "fmi2SetInteger", MASK_fmi2SetInteger);
    return set_integers(inst, "fmi2SetInteger", vr, nvr, value, nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    BEGIN(c, "fmi2GetBoolean", MASK_fmi2GetReal);
    (void)value;
    return no_variables_of_type(inst, "fmi2GetBoolean", "Boolean", vr, nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    BEGIN(c, "fmi2SetBoolean", MASK_fmi2SetInteger);
    (void)value;
    return no_variables_of_type(inst, "fmi2SetBoolean", "Boolean", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    BEGIN(c, "fmi2GetString", MASK_fmi2GetReal);
    (void)value;
    return no_variables_of_type(inst, "fmi2GetString", "String", vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    BEGIN(c, "fmi2SetString", MASK_fmi2SetInteger);
    (void)value;
    return no_variables_of_type(inst, "fmi2SetString", "String", vr, nvr);
}

/* ---------------------------------------------------------------------------------------
 * FMU state: get, set, serialize
 * ------------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN(c, "fmi2GetFMUstate", MASK_fmi2FMUstate);
    return get_state(inst, "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    BEGIN(c, "fmi2SetFMUstate", MASK_fmi2FMUstate);
    return set_state(inst, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    BEGIN(c, "fmi2FreeFMUstate", MASK_fmi2FMUstate);
    return free_state(inst, "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN(c, "fmi2SerializedFMUstateSize", MASK_fmi2FMUstate);
    return serialized_state_size(inst, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serialized[],
                                 size_t size) {
    BEGIN(c, "fmi2SerializeFMUstate", MASK_fmi2FMUstate);
    return serialize_state(inst, "fmi2SerializeFMUstate", FMUstate,
                           (unsigned char *)serialized, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    BEGIN(c, "fmi2DeSerializeFMUstate", MASK_fmi2FMUstate);
    return deserialize_state(inst, "fmi2DeSerializeFMUstate", (const unsigned char *)serialized,
                             size, FMUstate);
}

/* ---------------------------------------------------------------------------------------
 * Directional derivatives from the generated forward derivatives
 * ------------------------------------------------------------------------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    BEGIN(c, "fmi2GetDirectionalDerivative", MASK_fmi2GetDirectionalDerivative);
    return directional_derivative(inst, "fmi2GetDirectionalDerivative", vUnknown_ref, nUnknown,
                                  vKnown_ref, nKnown, dvKnown, nKnown, dvUnknown, nUnknown);
}

/* ---------------------------------------------------------------------------------------
 * Model Exchange
 * ------------------------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    BEGIN(c, "fmi2EnterEventMode", MASK_fmi2EnterEventMode);
    inst->s.phase = PHASE_EVENT_MODE;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    BEGIN(c, "fmi2NewDiscreteStates", MASK_fmi2NewDiscreteStates);
    if (!eventInfo) return fail(inst, "fmi2NewDiscreteStates", "eventInfo is NULL");
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    BEGIN(c, "fmi2EnterContinuousTimeMode", MASK_fmi2EnterContinuousTimeMode);
    inst->s.phase = PHASE_CONTINUOUS_TIME_MODE;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    BEGIN(c, "fmi2CompletedIntegratorStep", MASK_fmi2CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        return fail(inst, "fmi2CompletedIntegratorStep", "a result pointer is NULL");
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    BEGIN(c, "fmi2SetTime", MASK_fmi2SetTime);
    return set_time(inst, "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    BEGIN(c, "fmi2SetContinuousStates", MASK_fmi2SetContinuousStates);
    return set_continuous_states(inst, "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    BEGIN(c, "fmi2GetDerivatives", MASK_fmi2GetDerivatives);
    return get_derivatives(inst, "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    BEGIN(c, "fmi2GetEventIndicators", MASK_fmi2GetEventIndicators);
    (void)eventIndicators;
    return no_event_indicators(inst, "fmi2GetEventIndicators", ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    BEGIN(c, "fmi2GetContinuousStates", MASK_fmi2GetContinuousStates);
    return get_continuous_states(inst, "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    BEGIN(c, "fmi2GetNominalsOfContinuousStates", MASK_fmi2GetNominalsOfContinuousStates);
    return get_nominals(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
}

/* ---------------------------------------------------------------------------------------
 * Co-Simulation
 * ------------------------------------------------------------------------------------- */

/* Time derivatives (order 1 or 2) of inputs, from the communication point on (FMI 2.0
 * fmi2SetRealInputDerivatives); they hold until set again and move along with the step. */
static UnitStatus set_input_derivatives(Instance *inst, const char *f, const unsigned int vr[],
                                        size_t nvr, const int order[], const double value[]) {
    if (inst->type != UNIT_CO_SIMULATION) {
        return fail(inst, f, "input derivatives are for Co-Simulation; in Model Exchange the "
                    "importer sets the inputs at each time it evaluates");
    }
    if (nvr > 0 && (!vr || !order || !value)) return fail(inst, f, "vr, order or value is NULL");
    for (size_t k = 0; k < nvr; k++) {
        int i;
        if (real_kind(vr[k], &i) != REAL_INPUT) {
            return fail(inst, f, "value reference %u is not an input (inputs are %u to %u)",
                        vr[k], UNIT_VR_INPUT0, UNIT_VR_INPUT0 + UNIT_NU - 1);
        }
        if (order[k] != 1 && order[k] != 2) {
            return fail(inst, f, "order %d of the derivative of %s: allowed are 1 and 2",
                        order[k], unit_input_names[i]);
        }
        if (!isfinite(value[k])) {
            return fail(inst, f, "derivative of order %d of %s is not finite", order[k],
                        unit_input_names[i]);
        }
    }
    for (size_t k = 0; k < nvr; k++) {
        int i;
        real_kind(vr[k], &i);
        const int bit = order[k];
        double *slot = &inst->s.u_der[order[k] - 1][i];
        if (!same_value(value[k], *slot) || !(inst->s.u_der_set[i] & bit)) {
            note_input_change(inst);
        }
        *slot = value[k];
        inst->s.u_der_set[i] |= bit;
    }
    return UNIT_OK;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    BEGIN(c, "fmi2SetRealInputDerivatives", MASK_fmi2SetRealInputDerivatives);
    return set_input_derivatives(inst, "fmi2SetRealInputDerivatives", vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    BEGIN(c, "fmi2GetRealOutputDerivatives", MASK_fmi2GetRealOutputDerivatives);
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    return fail(inst, "fmi2GetRealOutputDerivatives",
                "not supported (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    BEGIN(c, "fmi2DoStep", MASK_fmi2DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    return do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize,
                   PHASE_STEP_FAILED);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    BEGIN(c, "fmi2CancelStep", MASK_fmi2CancelStep);
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN(c, "fmi2GetStatus", MASK_fmi2GetStatus);
    if (!value) return fail(inst, "fmi2GetStatus", "value is NULL");
    if (s == fmi2DoStepStatus) {
        *value = (fmi2Status)inst->s.last_step_status;
        return fmi2OK;
    }
    log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "fmi2GetStatus: status kind %d is not "
                "provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN(c, "fmi2GetRealStatus", MASK_fmi2GetStatus);
    if (!value) return fail(inst, "fmi2GetRealStatus", "value is NULL");
    if (s == fmi2LastSuccessfulTime) {
        *value = inst->s.time;
        return fmi2OK;
    }
    log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "fmi2GetRealStatus: status kind %d is "
                "not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN(c, "fmi2GetIntegerStatus", MASK_fmi2GetStatus);
    (void)value;
    log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "fmi2GetIntegerStatus: status kind %d "
                "is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN(c, "fmi2GetBooleanStatus", MASK_fmi2GetStatus);
    if (!value) return fail(inst, "fmi2GetBooleanStatus", "value is NULL");
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "fmi2GetBooleanStatus: status kind %d "
                "is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN(c, "fmi2GetStringStatus", MASK_fmi2GetStatus);
    (void)value;
    log_message(inst, UNIT_DISCARD, LOG_STATUS_DISCARD, "fmi2GetStringStatus: status kind %d "
                "is not provided", (int)s);
    return fmi2Discard;
}
