/*
 * libFuzzer harness for the two readers of a unit that take bytes from outside:
 * resources/start_values.txt (read at instantiation) and a serialized FMU state
 * (fmi2DeSerializeFMUstate / fmi3DeserializeFMUState). Built with
 *
 *   clang -g -O1 -fsanitize=fuzzer,address,undefined -DFUZZ_FMI_VERSION=2|3 \
 *         -I<FMI headers> -I<unit sources> fuzz_unit.c model_equations.c -lm
 *
 * against the sources of a built unit (tests/robustness_helpers/libfuzzer.py does it). The
 * wrapper is included here, so the harness knows the unit's sizes and variable names.
 *
 * The first byte of an input chooses the reader:
 *   0  start values: the rest is written as start_values.txt; instantiate, initialize,
 *      read every Real, free (a bad file must make the instantiation return NULL).
 *   1  state patches: the rest is a list of patches, each 5 bytes (a 4-byte offset and one
 *      byte XORed there), applied to a valid serialized state of the unit (Radau IIA after
 *      three steps, so its LU factors, pivots and dense output are set); the result is
 *      deserialized and, if accepted, set and stepped once (at most FUZZ_MAX_STEPS solver
 *      steps).
 *   2  special numbers: the rest is a list of 3-byte patches (a 2-byte index of an 8-byte
 *      slot, one byte choosing NaN, +-inf, +-0, 5e-324, 1e308, -1, 2^31 ...) written over
 *      the valid state; then as 1.
 *   3  raw bytes: the rest is deserialized as is (wrong sizes, forged headers).
 * Anything the unit refuses must be refused with an error status, never a crash or a
 * sanitizer report.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#if FUZZ_FMI_VERSION == 3
#include "fmi3_unit.c"
#else
#include "fmi2_unit.c"
#endif

/* read every value reference up to this (unknown ones are refused, cheaply) */
#define FUZZ_VALUE_REFERENCES 160u

static char folder[256];     /* holds start_values.txt */
static char location[300];   /* the folder as FMI 2.0 (a file URI) or 3.0 (a path) wants */
static unsigned char *valid; /* a valid serialized state */
static size_t valid_size;

static void fuzz_abort(const char *what) {
    fprintf(stderr, "fuzz_unit: %s\n", what);
    abort();
}

/* A restored state may carry any solver settings in range, e.g. rtol = 1e-300 with Radau
 * IIA, which make one step run to solver.max_steps (100 000 by default) solver steps:
 * bounded, but seconds under the sanitizers. The step after a restore is there to run the
 * restored solver memory, so its work is capped at 200 solver steps here. */
#define FUZZ_MAX_STEPS 200
static void bound_step_work(void *unit);

#if FUZZ_FMI_VERSION == 3
typedef fmi3Instance Unit;

static void quiet_logger(fmi3InstanceEnvironment environment, fmi3Status status,
                         fmi3String category, fmi3String message) {
    (void)environment, (void)status, (void)category, (void)message;
}

static Unit instantiate(const char *resources) {
    return fmi3InstantiateCoSimulation("fuzz", UNIT_GUID, resources, fmi3False, fmi3False,
                                       fmi3False, fmi3False, NULL, 0, NULL, quiet_logger, NULL);
}

static int initialize(Unit unit) {
    return fmi3EnterInitializationMode(unit, fmi3False, 0.0, 0.0, fmi3True, 10.0) == fmi3OK &&
           fmi3ExitInitializationMode(unit) == fmi3OK;
}

static int set_int(Unit unit, unsigned int vr, int whole) {
    const fmi3Int32 value = whole;
    return fmi3SetInt32(unit, &vr, 1, &value, 1) == fmi3OK;
}

static int step(Unit unit, double h) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return fmi3DoStep(unit, ((Instance *)unit)->s.time, h, fmi3False, &event, &terminate,
                      &early, &last);
}

static void read_reals(Unit unit) {
    double value;
    for (unsigned int vr = 0; vr < FUZZ_VALUE_REFERENCES; vr++) {
        fmi3GetFloat64(unit, &vr, 1, &value, 1);
    }
}

static int get_serialized(Unit unit, unsigned char **bytes, size_t *size) {
    fmi3FMUState state = NULL;
    if (fmi3GetFMUState(unit, &state) != fmi3OK) return 0;
    if (fmi3SerializedFMUStateSize(unit, state, size) != fmi3OK) return 0;
    *bytes = (unsigned char *)malloc(*size);
    const int ok = fmi3SerializeFMUState(unit, state, *bytes, *size) == fmi3OK;
    fmi3FreeFMUState(unit, &state);
    return ok;
}

static void restore_and_step(Unit unit, const unsigned char *bytes, size_t size) {
    fmi3FMUState state = NULL;
    if (fmi3DeserializeFMUState(unit, bytes, size, &state) != fmi3OK) return;
    if (fmi3SetFMUState(unit, state) == fmi3OK) {
        bound_step_work(unit);
        step(unit, 0.01);
        read_reals(unit);
    }
    fmi3FreeFMUState(unit, &state);
}

static void free_unit(Unit unit) { fmi3FreeInstance(unit); }
#else
typedef fmi2Component Unit;

static void quiet_logger(fmi2ComponentEnvironment environment, fmi2String name,
                         fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)environment, (void)name, (void)status, (void)category, (void)message;
}

static const fmi2CallbackFunctions callbacks = {quiet_logger, calloc, free, NULL, NULL};

static Unit instantiate(const char *resources) {
    return fmi2Instantiate("fuzz", fmi2CoSimulation, UNIT_GUID, resources, &callbacks,
                           fmi2False, fmi2False);
}

static int initialize(Unit unit) {
    return fmi2SetupExperiment(unit, fmi2False, 0.0, 0.0, fmi2True, 10.0) == fmi2OK &&
           fmi2EnterInitializationMode(unit) == fmi2OK &&
           fmi2ExitInitializationMode(unit) == fmi2OK;
}

static int set_int(Unit unit, unsigned int vr, int whole) {
    const fmi2Integer value = whole;
    return fmi2SetInteger(unit, &vr, 1, &value) == fmi2OK;
}

static int step(Unit unit, double h) {
    return fmi2DoStep(unit, ((Instance *)unit)->s.time, h, fmi2True);
}

static void read_reals(Unit unit) {
    double value;
    for (unsigned int vr = 0; vr < FUZZ_VALUE_REFERENCES; vr++) {
        fmi2GetReal(unit, &vr, 1, &value);
    }
}

static int get_serialized(Unit unit, unsigned char **bytes, size_t *size) {
    fmi2FMUstate state = NULL;
    if (fmi2GetFMUstate(unit, &state) != fmi2OK) return 0;
    if (fmi2SerializedFMUstateSize(unit, state, size) != fmi2OK) return 0;
    *bytes = (unsigned char *)malloc(*size);
    const int ok = fmi2SerializeFMUstate(unit, state, (fmi2Byte *)*bytes, *size) == fmi2OK;
    fmi2FreeFMUstate(unit, &state);
    return ok;
}

static void restore_and_step(Unit unit, const unsigned char *bytes, size_t size) {
    fmi2FMUstate state = NULL;
    if (fmi2DeSerializeFMUstate(unit, (const fmi2Byte *)bytes, size, &state) != fmi2OK) return;
    if (fmi2SetFMUstate(unit, state) == fmi2OK) {
        bound_step_work(unit);
        step(unit, 0.01);
        read_reals(unit);
    }
    fmi2FreeFMUstate(unit, &state);
}

static void free_unit(Unit unit) { fmi2FreeInstance(unit); }
#endif

static void bound_step_work(void *unit) {
    unsigned int vr;
    int integer;
    if (settable_variable("solver.max_steps", &vr, &integer)) {
        set_int((Unit)unit, vr, FUZZ_MAX_STEPS);
    }
}

/* A valid serialized state: Radau IIA after three steps of a started unit. */
static void make_valid_state(void) {
    unsigned int vr;
    int integer;
    Unit unit = instantiate(NULL);
    if (!unit) fuzz_abort("the unit does not instantiate");
    if (!settable_variable("solver.method", &vr, &integer) || !set_int(unit, vr, 2)) {
        fuzz_abort("cannot choose Radau IIA");
    }
    if (!initialize(unit)) fuzz_abort("the unit does not initialize");
    for (int k = 0; k < 3; k++) {
        if (step(unit, 0.05) != 0) fuzz_abort("a step of the valid run failed");
    }
    if (!get_serialized(unit, &valid, &valid_size)) fuzz_abort("cannot serialize the state");
    free_unit(unit);
}

/* The temporary folder goes when the fuzzer exits. */
static void remove_folder(void) {
    char path[300];
    snprintf(path, sizeof(path), "%s/%s", folder, START_VALUES_FILE);
    unlink(path);
    rmdir(folder);
}

int LLVMFuzzerInitialize(int *argc, char ***argv) {
    (void)argc, (void)argv;
    snprintf(folder, sizeof(folder), "/tmp/fmubeam-fuzz-XXXXXX");
    if (!mkdtemp(folder)) fuzz_abort("cannot make a temporary folder");
    atexit(remove_folder);
#if FUZZ_FMI_VERSION == 3
    snprintf(location, sizeof(location), "%s/", folder);
#else
    snprintf(location, sizeof(location), "file://%s", folder);
#endif
    make_valid_state();
    return 0;
}

static void fuzz_start_values(const uint8_t *data, size_t size) {
    char path[300];
    snprintf(path, sizeof(path), "%s/%s", folder, START_VALUES_FILE);
    FILE *file = fopen(path, "wb");
    if (!file) fuzz_abort("cannot write start_values.txt");
    fwrite(data, 1, size, file);
    fclose(file);
    Unit unit = instantiate(location);
    if (!unit) return; /* refused with a message: what must happen to a bad file */
    if (initialize(unit)) read_reals(unit);
    free_unit(unit);
}

static const double specials[] = {
    0.0 / 0.0, 1.0 / 0.0, -1.0 / 0.0, 0.0,        -0.0,       5e-324, 1e308, -1e308,
    -1.0,      1.0,       2147483648.0, -2147483649.0, 1e-300, 4.0,   2.0,   3.0};

static void fuzz_state(const uint8_t *data, size_t size, int mode) {
    unsigned char *bytes = (unsigned char *)malloc(valid_size);
    memcpy(bytes, valid, valid_size);
    if (mode == 1) {
        for (size_t k = 0; k + 5 <= size; k += 5) {
            uint32_t offset;
            memcpy(&offset, data + k, 4);
            bytes[offset % valid_size] ^= data[k + 4];
        }
    } else {
        const size_t slots = valid_size / 8;
        for (size_t k = 0; k + 3 <= size; k += 3) {
            const size_t slot = (size_t)(data[k] | (data[k + 1] << 8)) % slots;
            const double value = specials[data[k + 2] % (sizeof(specials) / sizeof(double))];
            memcpy(bytes + 8 * slot, &value, 8);
        }
    }
    Unit unit = instantiate(NULL);
    if (!unit) fuzz_abort("the unit does not instantiate");
    if (initialize(unit)) restore_and_step(unit, bytes, valid_size);
    free_unit(unit);
    free(bytes);
}

static void fuzz_raw_state(const uint8_t *data, size_t size) {
    unsigned char *bytes = (unsigned char *)malloc(size ? size : 1);
    memcpy(bytes, data, size);
    Unit unit = instantiate(NULL);
    if (!unit) fuzz_abort("the unit does not instantiate");
    if (initialize(unit)) restore_and_step(unit, bytes, size);
    free_unit(unit);
    free(bytes);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size == 0) return 0;
    switch (data[0] % 4) {
        case 0: fuzz_start_values(data + 1, size - 1); break;
        case 1: fuzz_state(data + 1, size - 1, 1); break;
        case 2: fuzz_state(data + 1, size - 1, 2); break;
        default: fuzz_raw_state(data + 1, size - 1); break;
    }
    return 0;
}
