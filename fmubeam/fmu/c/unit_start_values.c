/*
 * Start values read from the unit's resources/start_values.txt at instantiation.
 * Part of the unit core, included by unit_core.c in this order (compiled alone: empty);
 * see unit_core.c for what each unit supplies.
 */
#ifdef UNIT_CORE_HOST /* compiled alone: nothing */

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

#endif /* UNIT_CORE_HOST */
