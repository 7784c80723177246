/*
 * The FMI logic both layers share (see fmu_common.h): every check, every
 * message and every state change is written once, so that the FMI 2.0 and
 * FMI 3.0 binaries refuse the same calls for the same reasons and step with
 * the same arithmetic (model.c).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_common.h"

/* --------------------------------------------------------------- logging */

void fmu_log(const FmuInstance *inst, int status, const char *category, const char *fmt, ...) {
    char text[512];
    va_list ap;
    if (!inst || !inst->emit) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    inst->emit(inst, status, category, text);
}

void fmu_trace(const FmuInstance *inst, const char *what) {
    if (inst->logging_on && inst->log_events) fmu_log(inst, FMU_OK, "logEvents", "%s", what);
}

const char *fmu_state_name(const FmuInstance *inst, int fsm) {
    switch (fsm) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INITIALIZATION: return "InitializationMode";
    case ST_EVENT: return "EventMode";
    case ST_CONTINUOUS: return "ContinuousTimeMode";
    case ST_STEP_COMPLETE: return inst->step_state_name;
    case ST_TERMINATED: return "Terminated";
    case ST_ERROR: return "Error";
    default: return "unknown";
    }
}

int fmu_fail(FmuInstance *inst) {
    inst->s.fsm = ST_ERROR;
    return FMU_ERROR;
}

/* A call in a state that does not allow it is refused without leaving the
 * current state: the instance is still consistent, only the caller erred. */
int fmu_allowed(const FmuInstance *inst, const char *function, int mask) {
    if (inst->s.fsm & mask) return 1;
    FMU_LOG_ERROR(inst, "%s is not allowed in state %s", function,
                  fmu_state_name(inst, inst->s.fsm));
    return 0;
}

/* ------------------------------------------------------------ life cycle */

int fmu_set_debug_logging(FmuInstance *inst, const char *function, int logging_on,
                          size_t n_categories, const char *const categories[]) {
    size_t i;
    FMU_CHECK_ARRAY(inst, function, categories, n_categories);
    inst->logging_on = logging_on;
    inst->log_events = n_categories == 0;
    for (i = 0; i < n_categories; i++) {
        if (!categories[i]) continue;
        if (strcmp(categories[i], "logEvents") == 0 || strcmp(categories[i], "logAll") == 0) {
            inst->log_events = 1;
        } else if (strcmp(categories[i], "logStatusError") != 0) {
            FMU_LOG_ERROR(inst, "%s: unknown log category \"%s\"", function, categories[i]);
            return FMU_ERROR;
        }
    }
    return FMU_OK;
}

int fmu_setup_instance(FmuInstance *inst, const char *name, int is_cs, int logging_on) {
    const size_t length = strlen(name) + 1;
    char *copy = (char *)inst->allocate(length, 1);
    if (!copy) return 0;
    memcpy(copy, name, length);
    inst->name = copy;
    inst->is_cs = is_cs;
    inst->logging_on = logging_on;
    inst->log_events = logging_on;   /* all categories until SetDebugLogging narrows them */
    model_set_defaults(&inst->s.model);
    inst->s.fsm = ST_INSTANTIATED;
    fmu_trace(inst, "instantiated");
    return 1;
}

void fmu_free_instance(FmuInstance *inst) {
    void (*release)(void *) = inst->release;
    release((void *)inst->name);
    release(inst);
}

int fmu_set_start_time(FmuInstance *inst, const char *function, double start_time) {
    if (!isfinite(start_time)) {
        FMU_LOG_ERROR(inst, "%s: start time %g is not finite", function, start_time);
        return FMU_ERROR;
    }
    inst->s.model.time = start_time;
    return FMU_OK;
}

int fmu_enter_initialization(FmuInstance *inst, const char *function) {
    FMU_CHECK_STATE(inst, function, ST_INSTANTIATED);
    inst->s.fsm = ST_INITIALIZATION;
    fmu_trace(inst, "entered initialization mode");
    return FMU_OK;
}

static int state_is_finite(const double x[N_STATES]) {
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(x[i])) return 0;
    return 1;
}

int fmu_exit_initialization(FmuInstance *inst, const char *function) {
    const char *bad;
    FMU_CHECK_STATE(inst, function, ST_INITIALIZATION);
    /* Values are checked when set; this catches a state restored from bytes. */
    bad = model_check_parameters(&inst->s.model);
    if (bad) {
        FMU_LOG_ERROR(inst, "%s: parameter %s is invalid", function, bad);
        return fmu_fail(inst);
    }
    if (!state_is_finite(inst->s.model.x)) {
        FMU_LOG_ERROR(inst, "%s: the initial state is not finite", function);
        return fmu_fail(inst);
    }
    inst->s.fsm = inst->is_cs ? ST_STEP_COMPLETE : ST_EVENT;
    fmu_trace(inst, "exited initialization mode");
    return FMU_OK;
}

int fmu_terminate(FmuInstance *inst, const char *function) {
    FMU_CHECK_STATE(inst, function, ST_RUNNING);
    inst->s.fsm = ST_TERMINATED;
    fmu_trace(inst, "terminated");
    return FMU_OK;
}

int fmu_reset(FmuInstance *inst, const char *function) {
    FMU_CHECK_STATE(inst, function, ALLOW_RESET);
    model_set_defaults(&inst->s.model);
    inst->s.fsm = ST_INSTANTIATED;
    fmu_trace(inst, "reset");
    return FMU_OK;
}

/* ------------------------------------------------------ variable access */

static double *real_slot(ModelData *m, unsigned int vr) {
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
    case VR_B1: return &m->b[0];
    case VR_B2: return &m->b[1];
    case VR_CF1: return &m->cf[0];
    case VR_CF2: return &m->cf[1];
    default: return NULL;
    }
}

static const char *real_name(unsigned int vr) {
    static const char *const names[] = {
        "time", "q1", "q2", "dq1", "dq2", "der(q1)", "der(q2)", "der(dq1)", "der(dq2)",
        "tau1", "tau2", "tau1_dist", "tau2_dist", "m1", "m2", "L1", "L2", "J1", "J2",
        "max_step", "passive_joint", "b1", "b2", "cf1", "cf2"};
    return vr <= VR_LAST ? names[vr] : "?";
}

/* Friction coefficients may be 0; the other Real parameters must be > 0. */
static int is_friction(unsigned int vr) { return vr >= VR_B1 && vr <= VR_CF2; }

static void current_derivatives(const ModelData *m, double dx[N_STATES]) {
    double applied[2];
    model_applied_torque(m, applied);
    model_derivatives(m, m->x, applied, dx);
}

int fmu_get_real(FmuInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                 double value[]) {
    double dx[N_STATES];
    int have_dx = 0;
    size_t i;
    FMU_CHECK_STATE(inst, function, ALLOW_GET);
    FMU_CHECK_ARRAY(inst, function, vr, nvr);
    FMU_CHECK_ARRAY(inst, function, value, nvr);
    for (i = 0; i < nvr; i++) {
        const double *slot = real_slot(&inst->s.model, vr[i]);
        if (slot) {
            value[i] = *slot;
        } else if (vr[i] >= VR_DER_Q1 && vr[i] <= VR_DER_DQ2) {
            if (!have_dx) current_derivatives(&inst->s.model, dx);
            have_dx = 1;
            value[i] = dx[vr[i] - VR_DER_Q1];
        } else if (vr[i] == 0 && inst->has_time_variable) {
            value[i] = inst->s.model.time;
        } else {
            FMU_LOG_ERROR(inst, "%s: no Real variable has value reference %u", function, vr[i]);
            return FMU_ERROR;
        }
    }
    return FMU_OK;
}

int fmu_set_real(FmuInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                 const double value[]) {
    size_t i;
    FMU_CHECK_STATE(inst, function, ALLOW_SET_INPUT);
    FMU_CHECK_ARRAY(inst, function, vr, nvr);
    FMU_CHECK_ARRAY(inst, function, value, nvr);
    /* Check the whole call first, so that a refused call changes nothing. */
    for (i = 0; i < nvr; i++) {
        const unsigned int r = vr[i];
        const int is_input = r >= VR_TAU1 && r <= VR_TAU2_DIST;
        const int is_positive_parameter = r >= VR_M1 && r <= VR_MAX_STEP;
        if (!real_slot(&inst->s.model, r)) {
            FMU_LOG_ERROR(inst, "%s: value reference %u is not a settable Real variable",
                          function, r);
            return FMU_ERROR;
        }
        if (!is_input && !(inst->s.fsm & ALLOW_SET_START)) {
            FMU_LOG_ERROR(inst, "%s: %s can only be set before initialization ends (state %s)",
                          function, real_name(r), fmu_state_name(inst, inst->s.fsm));
            return FMU_ERROR;
        }
        if (!isfinite(value[i])) {
            FMU_LOG_ERROR(inst, "%s: %s = %g is not finite", function, real_name(r), value[i]);
            return FMU_ERROR;
        }
        if (is_positive_parameter && !(value[i] > 0.0)) {
            FMU_LOG_ERROR(inst, "%s: parameter %s must be > 0, got %g", function, real_name(r),
                          value[i]);
            return FMU_ERROR;
        }
        if (is_friction(r) && !(value[i] >= 0.0)) {
            FMU_LOG_ERROR(inst, "%s: parameter %s must be >= 0, got %g", function,
                          real_name(r), value[i]);
            return FMU_ERROR;
        }
    }
    for (i = 0; i < nvr; i++) *real_slot(&inst->s.model, vr[i]) = value[i];
    return FMU_OK;
}

/* passive_joint is the only integer variable. */
static int is_integer_variable(const FmuInstance *inst, const char *function, const char *type,
                               unsigned int vr) {
    if (vr == VR_PASSIVE_JOINT) return 1;
    FMU_LOG_ERROR(inst, "%s: no %s variable has value reference %u", function, type, vr);
    return 0;
}

int fmu_get_integer(FmuInstance *inst, const char *function, const char *type,
                    const unsigned int vr[], size_t nvr, int value[]) {
    size_t i;
    FMU_CHECK_STATE(inst, function, ALLOW_GET);
    FMU_CHECK_ARRAY(inst, function, vr, nvr);
    FMU_CHECK_ARRAY(inst, function, value, nvr);
    for (i = 0; i < nvr; i++) {
        if (!is_integer_variable(inst, function, type, vr[i])) return FMU_ERROR;
        value[i] = inst->s.model.passive_joint;
    }
    return FMU_OK;
}

int fmu_set_integer(FmuInstance *inst, const char *function, const char *type,
                    const unsigned int vr[], size_t nvr, const int value[]) {
    size_t i;
    FMU_CHECK_STATE(inst, function, ALLOW_SET_START);
    FMU_CHECK_ARRAY(inst, function, vr, nvr);
    FMU_CHECK_ARRAY(inst, function, value, nvr);
    for (i = 0; i < nvr; i++) {
        if (!is_integer_variable(inst, function, type, vr[i])) return FMU_ERROR;
        if (value[i] < 0 || value[i] > 2) {
            FMU_LOG_ERROR(inst, "%s: passive_joint must be 0 (fully actuated), "
                          "1 (Acrobot) or 2 (Pendubot), got %d", function, value[i]);
            return FMU_ERROR;
        }
    }
    for (i = 0; i < nvr; i++) inst->s.model.passive_joint = value[i];
    return FMU_OK;
}

int fmu_no_variables(FmuInstance *inst, const char *function, const char *type, size_t nvr,
                     const unsigned int vr[]) {
    if (nvr == 0) return FMU_OK;
    FMU_CHECK_ARRAY(inst, function, vr, nvr);
    FMU_LOG_ERROR(inst, "%s: the model has no %s variables (value reference %u)", function,
                  type, vr[0]);
    return FMU_ERROR;
}

/* ------------------------------------------------------------ FMU state */

/* An FMU state as handed out by GetFMUstate: tagged so that a foreign or
 * freed pointer is caught instead of copied. */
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
    SER_B1, SER_B2, SER_CF1, SER_CF2,
    SER_COUNT
};
#define SERIALIZED_SIZE (sizeof(unsigned long long) + SER_COUNT * sizeof(double))

static FMUState *checked_state(const FmuInstance *inst, const char *function, void *state) {
    FMUState *s = (FMUState *)state;
    if (!s || s->tag != SNAPSHOT_TAG) {
        FMU_LOG_ERROR(inst, "%s: not an FMU state of this model", function);
        return NULL;
    }
    return s;
}

/* A restored snapshot must be one this instance could have reached. */
static const char *snapshot_problem(const FmuInstance *inst, const Snapshot *s) {
    const int fsm_allowed = ST_INSTANTIATED | ST_INITIALIZATION | ST_TERMINATED |
        (inst->is_cs ? ST_STEP_COMPLETE : (ST_EVENT | ST_CONTINUOUS));
    const char *bad = model_check_parameters(&s->model);
    if (bad) return bad;
    if (!state_is_finite(s->model.x) || !isfinite(s->model.time)) return "state or time";
    if (!isfinite(s->model.tau[0]) || !isfinite(s->model.tau[1]) ||
        !isfinite(s->model.tau_dist[0]) || !isfinite(s->model.tau_dist[1]))
        return "inputs";
    if (!(s->fsm & fsm_allowed)) return "instance state";
    return NULL;
}

/* The state *state names if there is one (to overwrite, FMI 2.0 2.1.8, FMI 3.0
 * 2.2.6.3), else a new one. */
static FMUState *state_to_fill(FmuInstance *inst, const char *function, void *existing) {
    FMUState *s;
    if (existing) return checked_state(inst, function, existing);
    s = (FMUState *)inst->allocate(1, sizeof(FMUState));
    if (!s) {
        FMU_LOG_ERROR(inst, "%s: out of memory", function);
        return NULL;
    }
    s->tag = SNAPSHOT_TAG;
    return s;
}

int fmu_get_state(FmuInstance *inst, const char *function, void **state) {
    FMUState *s;
    FMU_CHECK_STATE(inst, function, ST_ANY_BUT_ERROR);
    FMU_CHECK_ARRAY(inst, function, state, 1);
    s = state_to_fill(inst, function, *state);
    if (!s) return FMU_ERROR;
    s->s = inst->s;
    *state = s;
    return FMU_OK;
}

int fmu_set_state(FmuInstance *inst, const char *function, void *state) {
    const FMUState *s;
    const char *problem;
    FMU_CHECK_STATE(inst, function, ALLOW_FMU_STATE);
    s = checked_state(inst, function, state);
    if (!s) return FMU_ERROR;
    problem = snapshot_problem(inst, &s->s);
    if (problem) {
        FMU_LOG_ERROR(inst, "%s: the FMU state has an invalid %s", function, problem);
        return FMU_ERROR;
    }
    inst->s = s->s;
    return FMU_OK;
}

int fmu_free_state(FmuInstance *inst, const char *function, void **state) {
    FMUState *s;
    if (!state || !*state) return FMU_OK;
    s = checked_state(inst, function, *state);
    if (!s) return FMU_ERROR;
    s->tag = 0;     /* a second free of the same pointer is then caught */
    inst->release(s);
    *state = NULL;
    return FMU_OK;
}

int fmu_serialized_size(FmuInstance *inst, const char *function, void *state, size_t *size) {
    if (!checked_state(inst, function, state)) return FMU_ERROR;
    FMU_CHECK_ARRAY(inst, function, size, 1);
    *size = SERIALIZED_SIZE;
    return FMU_OK;
}

int fmu_serialize(FmuInstance *inst, const char *function, void *state, void *bytes,
                  size_t size) {
    const FMUState *s;
    const ModelData *m;
    double values[SER_COUNT];
    const unsigned long long tag = SNAPSHOT_TAG;
    s = checked_state(inst, function, state);
    if (!s) return FMU_ERROR;
    FMU_CHECK_ARRAY(inst, function, bytes, 1);
    if (size < SERIALIZED_SIZE) {
        FMU_LOG_ERROR(inst, "%s: buffer of %lu bytes, %lu needed", function,
                      (unsigned long)size, (unsigned long)SERIALIZED_SIZE);
        return FMU_ERROR;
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
    values[SER_B1] = m->b[0];
    values[SER_B2] = m->b[1];
    values[SER_CF1] = m->cf[0];
    values[SER_CF2] = m->cf[1];
    memcpy(bytes, &tag, sizeof tag);
    memcpy((unsigned char *)bytes + sizeof tag, values, sizeof values);
    return FMU_OK;
}

int fmu_deserialize(FmuInstance *inst, const char *function, const void *bytes, size_t size,
                    void **state) {
    double values[SER_COUNT];
    unsigned long long tag;
    Snapshot snap;
    ModelData *m = &snap.model;
    const char *problem;
    FMUState *s;
    FMU_CHECK_STATE(inst, function, ST_ANY);
    FMU_CHECK_ARRAY(inst, function, bytes, 1);
    FMU_CHECK_ARRAY(inst, function, state, 1);
    /* The tag first, so that bytes that are no state of this model are told so
     * whatever their size; then the size. */
    if (size >= sizeof tag) {
        memcpy(&tag, bytes, sizeof tag);
        if (tag != SNAPSHOT_TAG) {
            FMU_LOG_ERROR(inst, "%s: the bytes are not a state of this model", function);
            return FMU_ERROR;
        }
    }
    if (size != SERIALIZED_SIZE) {
        FMU_LOG_ERROR(inst, "%s: %lu bytes, a serialized state has %lu", function,
                      (unsigned long)size, (unsigned long)SERIALIZED_SIZE);
        return FMU_ERROR;
    }
    memcpy(values, (const unsigned char *)bytes + sizeof tag, sizeof values);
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
    m->b[0] = values[SER_B1];
    m->b[1] = values[SER_B2];
    m->cf[0] = values[SER_CF1];
    m->cf[1] = values[SER_CF2];
    snap.fsm = values[SER_FSM] >= 0.0 && values[SER_FSM] <= (double)ST_ERROR
        ? (int)values[SER_FSM] : 0;
    problem = snapshot_problem(inst, &snap);
    if (problem) {
        FMU_LOG_ERROR(inst, "%s: the serialized state has an invalid %s", function, problem);
        return FMU_ERROR;
    }
    s = state_to_fill(inst, function, *state);
    if (!s) return FMU_ERROR;
    s->s = snap;
    *state = s;
    return FMU_OK;
}

/* ------------------------------------------- Co-Simulation, Model Exchange */

int fmu_do_step(FmuInstance *inst, const char *function, double t, double h) {
    ModelData *m = &inst->s.model;
    double x_end[N_STATES];
    long n;
    int i;
    FMU_CHECK_CS(inst, function);
    FMU_CHECK_STATE(inst, function, ST_STEP_COMPLETE);
    if (!(h > 0.0) || !isfinite(h)) {
        FMU_LOG_ERROR(inst, "%s: communication step size must be finite and > 0, got %g",
                      function, h);
        return FMU_ERROR;
    }
    /* The FMU keeps its own time; a master that lost track of it is told so. */
    if (!isfinite(t) || fabs(t - m->time) > 1e-9 * (1.0 + fabs(m->time))) {
        FMU_LOG_ERROR(inst, "%s: communication point %.17g, but the FMU is at t = %.17g",
                      function, t, m->time);
        return FMU_ERROR;
    }
    n = model_substeps(h, m->max_step);
    if (n == 0) {
        FMU_LOG_ERROR(inst, "%s: step %g needs more than %.0f RK4 substeps of max_step %g",
                      function, h, SUBSTEP_LIMIT, m->max_step);
        return FMU_ERROR;
    }
    model_rk4(m, h, n, x_end);
    if (!state_is_finite(x_end)) {
        FMU_LOG_ERROR(inst, "%s: the state diverged (not finite) in the step from t = %g",
                      function, t);
        return fmu_fail(inst);
    }
    for (i = 0; i < N_STATES; i++) m->x[i] = x_end[i];
    m->time = t + h;
    return FMU_OK;
}

int fmu_set_time(FmuInstance *inst, const char *function, double time) {
    FMU_CHECK_ME(inst, function);
    FMU_CHECK_STATE(inst, function, ST_EVENT | ST_CONTINUOUS);
    if (!isfinite(time)) {
        FMU_LOG_ERROR(inst, "%s: time %g is not finite", function, time);
        return FMU_ERROR;
    }
    inst->s.model.time = time;
    return FMU_OK;
}

int fmu_set_states(FmuInstance *inst, const char *function, const double x[], size_t nx) {
    int i;
    FMU_CHECK_ME(inst, function);
    FMU_CHECK_STATE(inst, function, ST_EVENT | ST_CONTINUOUS);
    FMU_CHECK_NX(inst, function, nx, N_STATES);
    FMU_CHECK_ARRAY(inst, function, x, nx);
    if (!state_is_finite(x)) {
        FMU_LOG_ERROR(inst, "%s: state (%g, %g, %g, %g) is not finite", function,
                      x[0], x[1], x[2], x[3]);
        return FMU_ERROR;
    }
    for (i = 0; i < N_STATES; i++) inst->s.model.x[i] = x[i];
    return FMU_OK;
}

int fmu_get_states(FmuInstance *inst, const char *function, double x[], size_t nx) {
    int i;
    FMU_CHECK_ME(inst, function);
    FMU_CHECK_STATE(inst, function, ALLOW_GET);
    FMU_CHECK_NX(inst, function, nx, N_STATES);
    FMU_CHECK_ARRAY(inst, function, x, nx);
    for (i = 0; i < N_STATES; i++) x[i] = inst->s.model.x[i];
    return FMU_OK;
}

int fmu_get_derivatives(FmuInstance *inst, const char *function, double dx[], size_t nx) {
    FMU_CHECK_ME(inst, function);
    FMU_CHECK_STATE(inst, function, ALLOW_GET);
    FMU_CHECK_NX(inst, function, nx, N_STATES);
    FMU_CHECK_ARRAY(inst, function, dx, nx);
    current_derivatives(&inst->s.model, dx);
    if (!state_is_finite(dx)) {
        FMU_LOG_ERROR(inst, "%s: the derivatives are not finite at t = %g", function,
                      inst->s.model.time);
        return FMU_ERROR;
    }
    return FMU_OK;
}

int fmu_get_nominals(FmuInstance *inst, const char *function, double nominals[], size_t nx) {
    int i;
    FMU_CHECK_ME(inst, function);
    FMU_CHECK_STATE(inst, function, ALLOW_GET | ST_INSTANTIATED);
    FMU_CHECK_NX(inst, function, nx, N_STATES);
    FMU_CHECK_ARRAY(inst, function, nominals, nx);
    for (i = 0; i < N_STATES; i++) nominals[i] = 1.0;    /* rad and rad/s: order 1 */
    return FMU_OK;
}
