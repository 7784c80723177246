/*
 * FMI 2.0 layer of the PlanarTwoLink FMU: one binary for Model Exchange and
 * Co-Simulation. Everything physical lives in model.c; this file holds the
 * instance, the FMI state machine, variable access, FMU states and logging.
 *
 * Every function checks that it is called in a state where the standard
 * allows it, and every value it accepts: a wrong call returns fmi2Error with
 * a message through the logger and never touches memory it was not given.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* ---------------------------------------------------------------- states */

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_EVENT = 1 << 2,              /* ME */
    ST_CONTINUOUS = 1 << 3,         /* ME */
    ST_STEP_COMPLETE = 1 << 4,      /* CS */
    ST_TERMINATED = 1 << 5,
    ST_ERROR = 1 << 6
} InstanceState;

#define ST_RUNNING (ST_EVENT | ST_CONTINUOUS | ST_STEP_COMPLETE)
#define ST_ANY_BUT_ERROR (ST_INSTANTIATED | ST_INITIALIZATION | ST_RUNNING | ST_TERMINATED)
#define ST_ANY (ST_ANY_BUT_ERROR | ST_ERROR)

/* Where each call is allowed (FMI 2.0.4, sections 3.2.3 and 4.2.4). */
#define ALLOW_SETUP ST_INSTANTIATED
#define ALLOW_GET (ST_INITIALIZATION | ST_RUNNING | ST_TERMINATED | ST_ERROR)
#define ALLOW_SET_START (ST_INSTANTIATED | ST_INITIALIZATION)
#define ALLOW_SET_INPUT (ST_INSTANTIATED | ST_INITIALIZATION | ST_RUNNING)
#define ALLOW_FMU_STATE ST_ANY
#define ALLOW_RESET ST_ANY

typedef struct {
    ModelData model;
    int fsm;                        /* an InstanceState */
} Snapshot;

typedef struct {
    Snapshot s;
    fmi2Type type;
    char *name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on;
    fmi2Boolean log_events;         /* category logEvents: trace of the state machine */
} Instance;

/* An FMU state as handed out by fmi2GetFMUstate: tagged so that a foreign
 * or freed pointer is caught instead of copied. */
#define SNAPSHOT_TAG 0x70746c756d535431ULL   /* "ptlumST1" */
typedef struct {
    unsigned long long tag;
    Snapshot s;
} FMUState;

/* Serialised layout: tag, then these doubles (host byte order; FMI asks only
 * that the same FMU on the same platform reads them back). */
enum {
    SER_M1, SER_M2, SER_L1, SER_L2, SER_J1, SER_J2, SER_MAX_STEP, SER_PASSIVE_JOINT,
    SER_TAU1, SER_TAU2, SER_TAU1_DIST, SER_TAU2_DIST,
    SER_Q1, SER_Q2, SER_DQ1, SER_DQ2, SER_TIME, SER_FSM,
    SER_COUNT
};
#define SERIALIZED_SIZE (sizeof(unsigned long long) + SER_COUNT * sizeof(double))

/* --------------------------------------------------------------- logging */

static void log_message(const Instance *inst, fmi2Status status, const char *category,
                        const char *fmt, ...) {
    char text[512], escaped[2 * sizeof text];
    size_t i, j;
    va_list ap;
    if (!inst || !inst->cb.logger) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    /* The logger's message is a format string. Passing the text as a "%s"
     * argument would lose it for importers whose logger cannot read variadic
     * arguments (Python's ctypes); escaping '%' instead gives a format string
     * without arguments that both kinds of logger read correctly. */
    for (i = 0, j = 0; text[i]; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, escaped);
}

#define LOG_ERROR(inst, ...) log_message((inst), fmi2Error, "logStatusError", __VA_ARGS__)

static void trace(const Instance *inst, const char *what) {
    if (inst->logging_on && inst->log_events) log_message(inst, fmi2OK, "logEvents", "%s", what);
}

static const char *state_name(int fsm) {
    switch (fsm) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INITIALIZATION: return "InitializationMode";
    case ST_EVENT: return "EventMode";
    case ST_CONTINUOUS: return "ContinuousTimeMode";
    case ST_STEP_COMPLETE: return "StepComplete";
    case ST_TERMINATED: return "Terminated";
    case ST_ERROR: return "Error";
    default: return "unknown";
    }
}

/* fmi2Error, and the instance can only be reset, restored or freed. */
static fmi2Status fail(Instance *inst) {
    inst->s.fsm = ST_ERROR;
    return fmi2Error;
}

/* A call in a state that does not allow it is refused without leaving the
 * current state: the instance is still consistent, only the caller erred. */
static int allowed(const Instance *inst, const char *function, int mask) {
    if (inst->s.fsm & mask) return 1;
    LOG_ERROR(inst, "%s is not allowed in state %s", function, state_name(inst->s.fsm));
    return 0;
}

#define CHECK_INSTANCE(c) \
    do { if (!(c)) return fmi2Error; } while (0)
#define CHECK_STATE(inst, fn, mask) \
    do { if (!allowed((inst), (fn), (mask))) return fmi2Error; } while (0)
#define CHECK_ARRAY(inst, fn, ptr, n) \
    do { if ((n) > 0 && !(ptr)) { \
        LOG_ERROR((inst), "%s: NULL array for %lu values", (fn), (unsigned long)(n)); \
        return fmi2Error; } } while (0)

/* ------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetDebugLogging", categories, nCategories);
    inst->logging_on = loggingOn;
    inst->log_events = nCategories == 0;
    for (i = 0; i < nCategories; i++) {
        if (!categories[i]) continue;
        if (strcmp(categories[i], "logEvents") == 0 || strcmp(categories[i], "logAll") == 0) {
            inst->log_events = fmi2True;
        } else if (strcmp(categories[i], "logStatusError") != 0) {
            LOG_ERROR(inst, "fmi2SetDebugLogging: unknown log category \"%s\"", categories[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    Instance probe;                 /* only to log before an instance exists */
    size_t length;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    if (functions) probe.cb = *functions;
    probe.name = (char *)(instanceName ? instanceName : "?");
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        LOG_ERROR(&probe, "fmi2Instantiate: the callbacks allocateMemory and freeMemory are required");
        return NULL;
    }
    if (!instanceName || !instanceName[0]) {
        LOG_ERROR(&probe, "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        LOG_ERROR(&probe, "fmi2Instantiate: GUID %s does not match this binary's %s",
                  fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        LOG_ERROR(&probe, "fmi2Instantiate: unknown FMU type %d", (int)fmuType);
        return NULL;
    }
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    length = strlen(instanceName) + 1;
    if (inst) inst->name = (char *)functions->allocateMemory(length, 1);
    if (!inst || !inst->name) {
        if (inst) functions->freeMemory(inst);
        LOG_ERROR(&probe, "fmi2Instantiate: out of memory");
        return NULL;
    }
    memcpy(inst->name, instanceName, length);
    inst->cb = *functions;
    inst->type = fmuType;
    inst->logging_on = loggingOn;
    inst->log_events = loggingOn;     /* all categories until fmi2SetDebugLogging narrows them */
    model_set_defaults(&inst->s.model);
    inst->s.fsm = ST_INSTANTIATED;
    trace(inst, "instantiated");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    fmi2CallbackFreeMemory release;
    if (!inst) return;
    release = inst->cb.freeMemory;
    release(inst->name);
    release(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined;
    (void)tolerance;            /* the RK4 step is max_step, not a tolerance */
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2SetupExperiment", ALLOW_SETUP);
    if (!isfinite(startTime)) {
        LOG_ERROR(inst, "fmi2SetupExperiment: start time %g is not finite", startTime);
        return fmi2Error;
    }
    inst->s.model.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2EnterInitializationMode", ST_INSTANTIATED);
    inst->s.fsm = ST_INITIALIZATION;
    trace(inst, "entered initialization mode");
    return fmi2OK;
}

static int state_is_finite(const double x[N_STATES]) {
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    const char *bad;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2ExitInitializationMode", ST_INITIALIZATION);
    /* Values are checked when set; this catches a state restored from bytes. */
    bad = model_check_parameters(&inst->s.model);
    if (bad) {
        LOG_ERROR(inst, "fmi2ExitInitializationMode: parameter %s is invalid", bad);
        return fail(inst);
    }
    if (!state_is_finite(inst->s.model.x)) {
        LOG_ERROR(inst, "fmi2ExitInitializationMode: the initial state is not finite");
        return fail(inst);
    }
    inst->s.fsm = inst->type == fmi2CoSimulation ? ST_STEP_COMPLETE : ST_EVENT;
    trace(inst, "exited initialization mode");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2Terminate", ST_RUNNING);
    inst->s.fsm = ST_TERMINATED;
    trace(inst, "terminated");
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2Reset", ALLOW_RESET);
    model_set_defaults(&inst->s.model);
    inst->s.fsm = ST_INSTANTIATED;
    trace(inst, "reset");
    return fmi2OK;
}

/* ------------------------------------------------------ variable access */

static double *real_slot(ModelData *m, fmi2ValueReference vr) {
    switch (vr) {
    case VR_Q1: return &m->x[0];
    case VR_Q2: return &m->x[1];
    case VR_DQ1: return &m->x[2];
    case VR_DQ2: return &m->x[3];
    case VR_TAU1: return &m->tau[0];
    case VR_TAU2: return &m->tau[1];
    case VR_TAU1_DIST: return &m->tau_dist[0];
    case VR_TAU2_DIST: return &m->tau_dist[1];
    case VR_M1: return &m->m1;
    case VR_M2: return &m->m2;
    case VR_L1: return &m->L1;
    case VR_L2: return &m->L2;
    case VR_J1: return &m->J1;
    case VR_J2: return &m->J2;
    case VR_MAX_STEP: return &m->max_step;
    default: return NULL;
    }
}

static const char *real_name(fmi2ValueReference vr) {
    static const char *const names[] = {
        "", "q1", "q2", "dq1", "dq2", "der(q1)", "der(q2)", "der(dq1)", "der(dq2)",
        "tau1", "tau2", "tau1_dist", "tau2_dist", "m1", "m2", "L1", "L2", "J1", "J2",
        "max_step"};
    return vr >= VR_REAL_FIRST && vr <= VR_REAL_LAST ? names[vr] : "?";
}

static void current_derivatives(const ModelData *m, double dx[N_STATES]) {
    double applied[2];
    model_applied_torque(m, applied);
    model_derivatives(m, m->x, applied, dx);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    double dx[N_STATES];
    int have_dx = 0;
    size_t i;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2GetReal", ALLOW_GET);
    CHECK_ARRAY(inst, "fmi2GetReal", vr, nvr);
    CHECK_ARRAY(inst, "fmi2GetReal", value, nvr);
    for (i = 0; i < nvr; i++) {
        const double *slot = real_slot(&inst->s.model, vr[i]);
        if (slot) {
            value[i] = *slot;
        } else if (vr[i] >= VR_DER_Q1 && vr[i] <= VR_DER_DQ2) {
            if (!have_dx) current_derivatives(&inst->s.model, dx);
            have_dx = 1;
            value[i] = dx[vr[i] - VR_DER_Q1];
        } else {
            LOG_ERROR(inst, "fmi2GetReal: no Real variable has value reference %u", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2SetReal", ALLOW_SET_INPUT);
    CHECK_ARRAY(inst, "fmi2SetReal", vr, nvr);
    CHECK_ARRAY(inst, "fmi2SetReal", value, nvr);
    /* Check the whole call first, so that a refused call changes nothing. */
    for (i = 0; i < nvr; i++) {
        const fmi2ValueReference r = vr[i];
        const int is_input = r >= VR_TAU1 && r <= VR_TAU2_DIST;
        const int is_parameter = r >= VR_M1 && r <= VR_MAX_STEP;
        if (!real_slot(&inst->s.model, r)) {
            LOG_ERROR(inst, "fmi2SetReal: value reference %u is not a settable Real variable", r);
            return fmi2Error;
        }
        if (!is_input && !(inst->s.fsm & ALLOW_SET_START)) {
            LOG_ERROR(inst, "fmi2SetReal: %s can only be set before initialization ends "
                      "(state %s)", real_name(r), state_name(inst->s.fsm));
            return fmi2Error;
        }
        if (!isfinite(value[i])) {
            LOG_ERROR(inst, "fmi2SetReal: %s = %g is not finite", real_name(r), value[i]);
            return fmi2Error;
        }
        if (is_parameter && !(value[i] > 0.0)) {
            LOG_ERROR(inst, "fmi2SetReal: parameter %s must be > 0, got %g", real_name(r),
                      value[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) *real_slot(&inst->s.model, vr[i]) = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2GetInteger", ALLOW_GET);
    CHECK_ARRAY(inst, "fmi2GetInteger", vr, nvr);
    CHECK_ARRAY(inst, "fmi2GetInteger", value, nvr);
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_PASSIVE_JOINT) {
            LOG_ERROR(inst, "fmi2GetInteger: no Integer variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = inst->s.model.passive_joint;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *inst = (Instance *)c;
    size_t i;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2SetInteger", ALLOW_SET_START);
    CHECK_ARRAY(inst, "fmi2SetInteger", vr, nvr);
    CHECK_ARRAY(inst, "fmi2SetInteger", value, nvr);
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_PASSIVE_JOINT) {
            LOG_ERROR(inst, "fmi2SetInteger: no Integer variable has value reference %u", vr[i]);
            return fmi2Error;
        }
        if (value[i] < 0 || value[i] > 2) {
            LOG_ERROR(inst, "fmi2SetInteger: passive_joint must be 0 (fully actuated), "
                      "1 (Acrobot) or 2 (Pendubot), got %d", (int)value[i]);
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) inst->s.model.passive_joint = value[i];
    return fmi2OK;
}

/* The model has no Boolean or String variables: only empty calls succeed. */
static fmi2Status no_variables(Instance *inst, const char *function, const char *type,
                               size_t nvr, const fmi2ValueReference vr[]) {
    if (nvr == 0) return fmi2OK;
    CHECK_ARRAY(inst, function, vr, nvr);
    LOG_ERROR(inst, "%s: the model has no %s variables (value reference %u)", function, type,
              vr[0]);
    return fmi2Error;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2GetBoolean", ALLOW_GET);
    return no_variables(inst, "fmi2GetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2SetBoolean", ALLOW_SET_INPUT);
    return no_variables(inst, "fmi2SetBoolean", "Boolean", nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2GetString", ALLOW_GET);
    return no_variables(inst, "fmi2GetString", "String", nvr, vr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2SetString", ALLOW_SET_INPUT);
    return no_variables(inst, "fmi2SetString", "String", nvr, vr);
}

/* ------------------------------------------------------------ FMU state */

static FMUState *checked_state(Instance *inst, const char *function, fmi2FMUstate state) {
    FMUState *s = (FMUState *)state;
    if (!s || s->tag != SNAPSHOT_TAG) {
        LOG_ERROR(inst, "%s: not an FMU state of this model", function);
        return NULL;
    }
    return s;
}

/* A restored snapshot must be one this instance could have reached. */
static const char *snapshot_problem(const Instance *inst, const Snapshot *s) {
    const int fsm_allowed = ST_INSTANTIATED | ST_INITIALIZATION | ST_TERMINATED |
        (inst->type == fmi2CoSimulation ? ST_STEP_COMPLETE : (ST_EVENT | ST_CONTINUOUS));
    const char *bad = model_check_parameters(&s->model);
    if (bad) return bad;
    if (!state_is_finite(s->model.x) || !isfinite(s->model.time)) return "state or time";
    if (!isfinite(s->model.tau[0]) || !isfinite(s->model.tau[1]) ||
        !isfinite(s->model.tau_dist[0]) || !isfinite(s->model.tau_dist[1]))
        return "inputs";
    if (!(s->fsm & fsm_allowed)) return "instance state";
    return NULL;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    FMUState *s;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2GetFMUstate", ST_ANY_BUT_ERROR);
    CHECK_ARRAY(inst, "fmi2GetFMUstate", FMUstate, 1);
    /* A non-NULL *FMUstate is a state to overwrite (FMI 2.0, 2.1.8). */
    if (*FMUstate) {
        s = checked_state(inst, "fmi2GetFMUstate", *FMUstate);
        if (!s) return fmi2Error;
    } else {
        s = (FMUState *)inst->cb.allocateMemory(1, sizeof(FMUState));
        if (!s) {
            LOG_ERROR(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
        s->tag = SNAPSHOT_TAG;
    }
    s->s = inst->s;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    const FMUState *s;
    const char *problem;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2SetFMUstate", ALLOW_FMU_STATE);
    s = checked_state(inst, "fmi2SetFMUstate", FMUstate);
    if (!s) return fmi2Error;
    problem = snapshot_problem(inst, &s->s);
    if (problem) {
        LOG_ERROR(inst, "fmi2SetFMUstate: the FMU state has an invalid %s", problem);
        return fmi2Error;
    }
    inst->s = s->s;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    FMUState *s;
    CHECK_INSTANCE(inst);
    if (!FMUstate || !*FMUstate) return fmi2OK;
    s = checked_state(inst, "fmi2FreeFMUstate", *FMUstate);
    if (!s) return fmi2Error;
    s->tag = 0;     /* a second free of the same pointer is then caught */
    inst->cb.freeMemory(s);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    if (!checked_state(inst, "fmi2SerializedFMUstateSize", FMUstate)) return fmi2Error;
    CHECK_ARRAY(inst, "fmi2SerializedFMUstateSize", size, 1);
    *size = SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    Instance *inst = (Instance *)c;
    const FMUState *s;
    const ModelData *m;
    double values[SER_COUNT];
    const unsigned long long tag = SNAPSHOT_TAG;
    CHECK_INSTANCE(inst);
    s = checked_state(inst, "fmi2SerializeFMUstate", FMUstate);
    if (!s) return fmi2Error;
    CHECK_ARRAY(inst, "fmi2SerializeFMUstate", serializedState, 1);
    if (size < SERIALIZED_SIZE) {
        LOG_ERROR(inst, "fmi2SerializeFMUstate: buffer of %lu bytes, %lu needed",
                  (unsigned long)size, (unsigned long)SERIALIZED_SIZE);
        return fmi2Error;
    }
    m = &s->s.model;
    values[SER_M1] = m->m1;
    values[SER_M2] = m->m2;
    values[SER_L1] = m->L1;
    values[SER_L2] = m->L2;
    values[SER_J1] = m->J1;
    values[SER_J2] = m->J2;
    values[SER_MAX_STEP] = m->max_step;
    values[SER_PASSIVE_JOINT] = (double)m->passive_joint;
    values[SER_TAU1] = m->tau[0];
    values[SER_TAU2] = m->tau[1];
    values[SER_TAU1_DIST] = m->tau_dist[0];
    values[SER_TAU2_DIST] = m->tau_dist[1];
    values[SER_Q1] = m->x[0];
    values[SER_Q2] = m->x[1];
    values[SER_DQ1] = m->x[2];
    values[SER_DQ2] = m->x[3];
    values[SER_TIME] = m->time;
    values[SER_FSM] = (double)s->s.fsm;
    memcpy(serializedState, &tag, sizeof tag);
    memcpy(serializedState + sizeof tag, values, sizeof values);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    double values[SER_COUNT];
    unsigned long long tag;
    Snapshot snap;
    ModelData *m = &snap.model;
    const char *problem;
    FMUState *s;
    CHECK_INSTANCE(inst);
    CHECK_STATE(inst, "fmi2DeSerializeFMUstate", ST_ANY);
    CHECK_ARRAY(inst, "fmi2DeSerializeFMUstate", serializedState, 1);
    CHECK_ARRAY(inst, "fmi2DeSerializeFMUstate", FMUstate, 1);
    if (size != SERIALIZED_SIZE) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: %lu bytes, a serialized state has %lu",
                  (unsigned long)size, (unsigned long)SERIALIZED_SIZE);
        return fmi2Error;
    }
    memcpy(&tag, serializedState, sizeof tag);
    if (tag != SNAPSHOT_TAG) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: the bytes are not a state of this model");
        return fmi2Error;
    }
    memcpy(values, serializedState + sizeof tag, sizeof values);
    memset(&snap, 0, sizeof snap);
    m->m1 = values[SER_M1];
    m->m2 = values[SER_M2];
    m->L1 = values[SER_L1];
    m->L2 = values[SER_L2];
    m->J1 = values[SER_J1];
    m->J2 = values[SER_J2];
    m->max_step = values[SER_MAX_STEP];
    m->passive_joint = values[SER_PASSIVE_JOINT] >= 0.0 && values[SER_PASSIVE_JOINT] <= 2.0
        ? (int)values[SER_PASSIVE_JOINT] : -1;
    m->tau[0] = values[SER_TAU1];
    m->tau[1] = values[SER_TAU2];
    m->tau_dist[0] = values[SER_TAU1_DIST];
    m->tau_dist[1] = values[SER_TAU2_DIST];
    m->x[0] = values[SER_Q1];
    m->x[1] = values[SER_Q2];
    m->x[2] = values[SER_DQ1];
    m->x[3] = values[SER_DQ2];
    m->time = values[SER_TIME];
    snap.fsm = values[SER_FSM] >= 0.0 && values[SER_FSM] <= (double)ST_ERROR
        ? (int)values[SER_FSM] : 0;
    problem = snapshot_problem(inst, &snap);
    if (problem) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: the serialized state has an invalid %s",
                  problem);
        return fmi2Error;
    }
    if (*FMUstate) {
        s = checked_state(inst, "fmi2DeSerializeFMUstate", *FMUstate);
        if (!s) return fmi2Error;
    } else {
        s = (FMUState *)inst->cb.allocateMemory(1, sizeof(FMUState));
        if (!s) {
            LOG_ERROR(inst, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
        s->tag = SNAPSHOT_TAG;
    }
    s->s = snap;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    Instance *inst = (Instance *)c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown;
    (void)dvKnown; (void)dvUnknown;
    CHECK_INSTANCE(inst);
    LOG_ERROR(inst, "fmi2GetDirectionalDerivative is not supported "
              "(providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ------------------------------------------------------- Model Exchange */

#define CHECK_ME(inst, fn) \
    do { if ((inst)->type != fmi2ModelExchange) { \
        LOG_ERROR((inst), "%s is a Model Exchange function; this instance is Co-Simulation", (fn)); \
        return fmi2Error; } } while (0)
#define CHECK_CS(inst, fn) \
    do { if ((inst)->type != fmi2CoSimulation) { \
        LOG_ERROR((inst), "%s is a Co-Simulation function; this instance is Model Exchange", (fn)); \
        return fmi2Error; } } while (0)
#define CHECK_NX(inst, fn, n, expected) \
    do { if ((n) != (expected)) { \
        LOG_ERROR((inst), "%s: %lu values, the model has %d", (fn), (unsigned long)(n), (expected)); \
        return fmi2Error; } } while (0)

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2EnterEventMode");
    CHECK_STATE(inst, "fmi2EnterEventMode", ST_EVENT | ST_CONTINUOUS);
    inst->s.fsm = ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2NewDiscreteStates");
    CHECK_STATE(inst, "fmi2NewDiscreteStates", ST_EVENT);
    CHECK_ARRAY(inst, "fmi2NewDiscreteStates", eventInfo, 1);
    /* No discrete states, no events: the model is smooth. */
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    eventInfo->nextEventTimeDefined = fmi2False;
    eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2EnterContinuousTimeMode");
    CHECK_STATE(inst, "fmi2EnterContinuousTimeMode", ST_EVENT);
    inst->s.fsm = ST_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    Instance *inst = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2CompletedIntegratorStep");
    CHECK_STATE(inst, "fmi2CompletedIntegratorStep", ST_CONTINUOUS);
    CHECK_ARRAY(inst, "fmi2CompletedIntegratorStep", enterEventMode, 1);
    CHECK_ARRAY(inst, "fmi2CompletedIntegratorStep", terminateSimulation, 1);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2SetTime");
    CHECK_STATE(inst, "fmi2SetTime", ST_EVENT | ST_CONTINUOUS);
    if (!isfinite(time)) {
        LOG_ERROR(inst, "fmi2SetTime: time %g is not finite", time);
        return fmi2Error;
    }
    inst->s.model.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *inst = (Instance *)c;
    int i;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2SetContinuousStates");
    CHECK_STATE(inst, "fmi2SetContinuousStates", ST_EVENT | ST_CONTINUOUS);
    CHECK_NX(inst, "fmi2SetContinuousStates", nx, N_STATES);
    CHECK_ARRAY(inst, "fmi2SetContinuousStates", x, nx);
    if (!state_is_finite(x)) {
        LOG_ERROR(inst, "fmi2SetContinuousStates: state (%g, %g, %g, %g) is not finite",
                  x[0], x[1], x[2], x[3]);
        return fmi2Error;
    }
    for (i = 0; i < N_STATES; i++) inst->s.model.x[i] = x[i];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2GetDerivatives");
    CHECK_STATE(inst, "fmi2GetDerivatives", ALLOW_GET);
    CHECK_NX(inst, "fmi2GetDerivatives", nx, N_STATES);
    CHECK_ARRAY(inst, "fmi2GetDerivatives", derivatives, nx);
    current_derivatives(&inst->s.model, derivatives);
    if (!state_is_finite(derivatives)) {
        LOG_ERROR(inst, "fmi2GetDerivatives: the derivatives are not finite at t = %g",
                  inst->s.model.time);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    Instance *inst = (Instance *)c;
    (void)eventIndicators;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2GetEventIndicators");
    CHECK_STATE(inst, "fmi2GetEventIndicators", ALLOW_GET);
    CHECK_NX(inst, "fmi2GetEventIndicators", ni, N_EVENT_INDICATORS);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *inst = (Instance *)c;
    int i;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2GetContinuousStates");
    CHECK_STATE(inst, "fmi2GetContinuousStates", ALLOW_GET);
    CHECK_NX(inst, "fmi2GetContinuousStates", nx, N_STATES);
    CHECK_ARRAY(inst, "fmi2GetContinuousStates", x, nx);
    for (i = 0; i < N_STATES; i++) x[i] = inst->s.model.x[i];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    Instance *inst = (Instance *)c;
    int i;
    CHECK_INSTANCE(inst);
    CHECK_ME(inst, "fmi2GetNominalsOfContinuousStates");
    CHECK_STATE(inst, "fmi2GetNominalsOfContinuousStates", ALLOW_GET | ST_INSTANTIATED);
    CHECK_NX(inst, "fmi2GetNominalsOfContinuousStates", nx, N_STATES);
    CHECK_ARRAY(inst, "fmi2GetNominalsOfContinuousStates", x_nominal, nx);
    for (i = 0; i < N_STATES; i++) x_nominal[i] = 1.0;    /* rad and rad/s: order 1 */
    return fmi2OK;
}

/* -------------------------------------------------------- Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK_INSTANCE(inst);
    LOG_ERROR(inst, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs=false: "
              "inputs are held over a step)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    Instance *inst = (Instance *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK_INSTANCE(inst);
    LOG_ERROR(inst, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = (Instance *)c;
    ModelData *m;
    double x_end[N_STATES];
    long n;
    int i;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(inst);
    CHECK_CS(inst, "fmi2DoStep");
    CHECK_STATE(inst, "fmi2DoStep", ST_STEP_COMPLETE);
    m = &inst->s.model;
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        LOG_ERROR(inst, "fmi2DoStep: communication step size must be finite and > 0, got %g",
                  communicationStepSize);
        return fmi2Error;
    }
    /* The FMU keeps its own time; a master that lost track of it is told so. */
    if (!isfinite(currentCommunicationPoint) ||
        fabs(currentCommunicationPoint - m->time) > 1e-9 * (1.0 + fabs(m->time))) {
        LOG_ERROR(inst, "fmi2DoStep: communication point %.17g, but the FMU is at t = %.17g",
                  currentCommunicationPoint, m->time);
        return fmi2Error;
    }
    n = model_substeps(communicationStepSize, m->max_step);
    if (n == 0) {
        LOG_ERROR(inst, "fmi2DoStep: step %g needs more than %.0f RK4 substeps of max_step %g",
                  communicationStepSize, SUBSTEP_LIMIT, m->max_step);
        return fmi2Error;
    }
    model_rk4(m, communicationStepSize, n, x_end);
    if (!state_is_finite(x_end)) {
        LOG_ERROR(inst, "fmi2DoStep: the state diverged (not finite) in the step from t = %g",
                  currentCommunicationPoint);
        return fail(inst);
    }
    for (i = 0; i < N_STATES; i++) m->x[i] = x_end[i];
    m->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    LOG_ERROR(inst, "fmi2CancelStep is not supported (canRunAsynchronuously=false)");
    return fmi2Error;
}

/* Status kinds this FMU does not track return fmi2Discard, as FMI 2.0
 * (section 4.2.3) asks; the only pending-capable call does not exist. */
static fmi2Status status_not_available(Instance *inst, const char *function, fmi2StatusKind s) {
    LOG_ERROR(inst, "%s: status kind %d is not available (steps never run asynchronously)",
              function, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_CS(inst, "fmi2GetStatus");
    return status_not_available(inst, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_CS(inst, "fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return status_not_available(inst, "fmi2GetRealStatus", s);
    CHECK_STATE(inst, "fmi2GetRealStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR);
    CHECK_ARRAY(inst, "fmi2GetRealStatus", value, 1);
    *value = inst->s.model.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_CS(inst, "fmi2GetIntegerStatus");
    return status_not_available(inst, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = (Instance *)c;
    CHECK_INSTANCE(inst);
    CHECK_CS(inst, "fmi2GetBooleanStatus");
    if (s != fmi2Terminated) return status_not_available(inst, "fmi2GetBooleanStatus", s);
    CHECK_STATE(inst, "fmi2GetBooleanStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR);
    CHECK_ARRAY(inst, "fmi2GetBooleanStatus", value, 1);
    *value = fmi2False;     /* the model never asks to stop */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    Instance *inst = (Instance *)c;
    (void)value;
    CHECK_INSTANCE(inst);
    CHECK_CS(inst, "fmi2GetStringStatus");
    return status_not_available(inst, "fmi2GetStringStatus", s);
}
