/*
 * A small FMI 2.0 master for memory checking: loads a unit's shared library with dlopen and
 * drives it through Co-Simulation and Model Exchange, legal calls and failing ones, FMU
 * state save/restore/serialization, reset and free. Run under valgrind memcheck.
 *
 *   unit_driver LIBRARY GUID N_STATES N_REALS
 *
 * N_REALS: value references 0 .. N_REALS-1 are the unit's Real variables.
 * Exit code 0 when every call that must succeed did and every call that must fail did.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2DoStepTYPE *do_step;
    fmi2GetFMUstateTYPE *get_state;
    fmi2SetFMUstateTYPE *set_state;
    fmi2FreeFMUstateTYPE *free_state;
    fmi2SerializedFMUstateSizeTYPE *serialized_size;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2EnterContinuousTimeModeTYPE *enter_continuous_time;
    fmi2SetTimeTYPE *set_time;
    fmi2GetDerivativesTYPE *get_derivatives;
    fmi2GetDirectionalDerivativeTYPE *directional_derivative;
} Api;

static int failures = 0;

static void logger(fmi2ComponentEnvironment environment, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)environment;
    (void)name;
    (void)status;
    (void)category;
    (void)message;
}

static void expect(int condition, const char *what) {
    if (!condition) {
        fprintf(stderr, "unit_driver: unexpected result: %s\n", what);
        failures++;
    }
}

static void *symbol(void *library, const char *name) {
    void *found = dlsym(library, name);
    if (!found) {
        fprintf(stderr, "unit_driver: %s is missing\n", name);
        exit(2);
    }
    return found;
}

static void run_co_simulation(const Api *api, const char *guid, int n_reals) {
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference *vr = malloc(sizeof(fmi2ValueReference) * (size_t)n_reals);
    fmi2Real *values = malloc(sizeof(fmi2Real) * (size_t)n_reals);
    for (int i = 0; i < n_reals; i++) vr[i] = (fmi2ValueReference)i;

    fmi2Component c = api->instantiate("cs", fmi2CoSimulation, guid, "", &callbacks, 0, 0);
    expect(c != NULL, "fmi2Instantiate (Co-Simulation)");
    if (!c) return;
    expect(api->setup_experiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK, "fmi2SetupExperiment");
    expect(api->enter_initialization(c) == fmi2OK, "fmi2EnterInitializationMode");
    expect(api->exit_initialization(c) == fmi2OK, "fmi2ExitInitializationMode");
    double t = 0.0;
    for (int k = 0; k < 5; k++, t += 0.05) {
        expect(api->do_step(c, t, 0.05, fmi2True) == fmi2OK, "fmi2DoStep");
        expect(api->get_real(c, vr, (size_t)n_reals, values) <= fmi2Warning, "fmi2GetReal");
    }

    /* FMU state: get, serialize, deserialize, restore, free */
    fmi2FMUstate state = NULL, copy = NULL;
    size_t size = 0;
    expect(api->get_state(c, &state) == fmi2OK, "fmi2GetFMUstate");
    expect(api->serialized_size(c, state, &size) == fmi2OK, "fmi2SerializedFMUstateSize");
    fmi2Byte *bytes = malloc(size);
    expect(api->serialize(c, state, bytes, size) == fmi2OK, "fmi2SerializeFMUstate");
    expect(api->deserialize(c, bytes, size, &copy) == fmi2OK, "fmi2DeSerializeFMUstate");
    expect(api->do_step(c, t, 0.05, fmi2True) == fmi2OK, "fmi2DoStep after saving");
    expect(api->set_state(c, copy) == fmi2OK, "fmi2SetFMUstate");
    expect(api->deserialize(c, bytes, size - 1, &copy) == fmi2Error, "short state refused");
    expect(api->reset(c) == fmi2OK, "fmi2Reset from the error phase");
    bytes[80] ^= 0x7f; /* damage the phase of the saved state */
    expect(api->deserialize(c, bytes, size, &copy) == fmi2Error, "damaged state refused");
    expect(api->reset(c) == fmi2OK, "fmi2Reset");
    expect(api->free_state(c, &state) == fmi2OK, "fmi2FreeFMUstate");
    expect(api->free_state(c, &copy) == fmi2OK, "fmi2FreeFMUstate (copy)");
    free(bytes);

    /* failures: wrong communication point, NaN step, unknown value reference */
    expect(api->do_step(c, 0.0, 0.1, fmi2True) == fmi2Error, "fmi2DoStep before initialization");
    expect(api->reset(c) == fmi2OK, "fmi2Reset");
    expect(api->setup_experiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK, "fmi2SetupExperiment");
    expect(api->enter_initialization(c) == fmi2OK, "fmi2EnterInitializationMode");
    expect(api->exit_initialization(c) == fmi2OK, "fmi2ExitInitializationMode");
    const fmi2ValueReference unknown = 99999;
    expect(api->get_real(c, &unknown, 1, values) == fmi2Error, "unknown value reference");
    expect(api->terminate(c) == fmi2Error, "fmi2Terminate in the error phase");
    api->free_instance(c);
    free(vr);
    free(values);
}

static void run_model_exchange(const Api *api, const char *guid, int n_states) {
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Real *dx = malloc(sizeof(fmi2Real) * (size_t)(n_states > 0 ? n_states : 1));
    fmi2Component c = api->instantiate("me", fmi2ModelExchange, guid, "", &callbacks, 0, 0);
    expect(c != NULL, "fmi2Instantiate (Model Exchange)");
    if (!c) return;
    expect(api->setup_experiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK, "fmi2SetupExperiment");
    expect(api->enter_initialization(c) == fmi2OK, "fmi2EnterInitializationMode");
    expect(api->exit_initialization(c) == fmi2OK, "fmi2ExitInitializationMode");
    expect(api->enter_continuous_time(c) == fmi2OK, "fmi2EnterContinuousTimeMode");
    expect(api->set_time(c, 0.1) == fmi2OK, "fmi2SetTime");
    expect(api->get_derivatives(c, dx, (size_t)n_states) == fmi2OK, "fmi2GetDerivatives");
    if (n_states > 0) {
        const fmi2ValueReference state0 = 1, derivative0 = (fmi2ValueReference)(1 + n_states);
        const fmi2Real seed = 1.0;
        fmi2Real result = 0.0;
        expect(api->directional_derivative(c, &derivative0, 1, &state0, 1, &seed, &result) <=
                   fmi2Warning,
               "fmi2GetDirectionalDerivative");
    }
    expect(api->get_derivatives(c, dx, (size_t)n_states + 1) == fmi2Error, "wrong nx refused");
    api->free_instance(c);
    free(dx);
}

int main(int argc, char **argv) {
    if (argc != 5) {
        fprintf(stderr, "usage: unit_driver LIBRARY GUID N_STATES N_REALS\n");
        return 2;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "unit_driver: %s\n", dlerror());
        return 2;
    }
    Api api;
    *(void **)&api.instantiate = symbol(library, "fmi2Instantiate");
    *(void **)&api.free_instance = symbol(library, "fmi2FreeInstance");
    *(void **)&api.setup_experiment = symbol(library, "fmi2SetupExperiment");
    *(void **)&api.enter_initialization = symbol(library, "fmi2EnterInitializationMode");
    *(void **)&api.exit_initialization = symbol(library, "fmi2ExitInitializationMode");
    *(void **)&api.terminate = symbol(library, "fmi2Terminate");
    *(void **)&api.reset = symbol(library, "fmi2Reset");
    *(void **)&api.get_real = symbol(library, "fmi2GetReal");
    *(void **)&api.set_real = symbol(library, "fmi2SetReal");
    *(void **)&api.do_step = symbol(library, "fmi2DoStep");
    *(void **)&api.get_state = symbol(library, "fmi2GetFMUstate");
    *(void **)&api.set_state = symbol(library, "fmi2SetFMUstate");
    *(void **)&api.free_state = symbol(library, "fmi2FreeFMUstate");
    *(void **)&api.serialized_size = symbol(library, "fmi2SerializedFMUstateSize");
    *(void **)&api.serialize = symbol(library, "fmi2SerializeFMUstate");
    *(void **)&api.deserialize = symbol(library, "fmi2DeSerializeFMUstate");
    *(void **)&api.enter_continuous_time = symbol(library, "fmi2EnterContinuousTimeMode");
    *(void **)&api.set_time = symbol(library, "fmi2SetTime");
    *(void **)&api.get_derivatives = symbol(library, "fmi2GetDerivatives");
    *(void **)&api.directional_derivative = symbol(library, "fmi2GetDirectionalDerivative");

    const int n_states = atoi(argv[3]), n_reals = atoi(argv[4]);
    for (int round = 0; round < 3; round++) {
        run_co_simulation(&api, argv[2], n_reals);
        run_model_exchange(&api, argv[2], n_states);
    }
    dlclose(library);
    if (failures) fprintf(stderr, "unit_driver: %d unexpected results\n", failures);
    return failures ? 1 : 0;
}
