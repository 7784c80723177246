/*
 * What the FMI 2.0 layer (fmi2.c) and the FMI 3.0 layer (fmi3.c) share: the
 * instance state machine, variable access, FMU states, the Co-Simulation step
 * and the Model Exchange state vector, with their checks and error messages.
 * Each layer keeps only what its standard spells differently (function
 * signatures, instantiation, the logger's signature, status enums).
 *
 * Status values are the FMI ones, equal in both versions (OK 0 ... Error 3);
 * every function that names a call in a message takes that call's name, so the
 * messages read "fmi2SetReal: ..." or "fmi3SetFloat64: ..." as the caller used.
 */
#ifndef PTLUM_FMU_COMMON_H
#define PTLUM_FMU_COMMON_H

#include <stddef.h>

#include "model.h"

/* Plain ints, so that a layer's functions return them as its own status enum. */
#define FMU_OK 0
#define FMU_WARNING 1
#define FMU_DISCARD 2
#define FMU_ERROR 3

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INITIALIZATION = 1 << 1,
    ST_EVENT = 1 << 2,              /* ME */
    ST_CONTINUOUS = 1 << 3,         /* ME */
    ST_STEP_COMPLETE = 1 << 4,      /* CS: StepComplete (FMI 2), StepMode (FMI 3) */
    ST_TERMINATED = 1 << 5,
    ST_ERROR = 1 << 6
} InstanceState;

#define ST_RUNNING (ST_EVENT | ST_CONTINUOUS | ST_STEP_COMPLETE)
#define ST_ANY_BUT_ERROR (ST_INSTANTIATED | ST_INITIALIZATION | ST_RUNNING | ST_TERMINATED)
#define ST_ANY (ST_ANY_BUT_ERROR | ST_ERROR)

/* Where each call is allowed (FMI 2.0.4 sections 3.2.3 and 4.2.4; FMI 3.0
 * section 3.2 agrees for the modes this model has). */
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

typedef struct FmuInstance FmuInstance;

/* Hands a finished message to the importer's logger (the layer knows its signature). */
typedef void (*FmuEmit)(const FmuInstance *inst, int status, const char *category,
                        const char *text);

/* The version-independent part of an instance; each layer's instance starts with it. */
struct FmuInstance {
    Snapshot s;
    int is_cs;                      /* Co-Simulation, else Model Exchange */
    int has_time_variable;          /* FMI 3: value reference 0 is the independent time */
    const char *step_state_name;    /* how the standard names ST_STEP_COMPLETE */
    const char *name;
    int logging_on;
    int log_events;                 /* category logEvents: trace of the state machine */
    FmuEmit emit;
    void *(*allocate)(size_t count, size_t size);
    void (*release)(void *memory);
};

/* ------------------------------------------------------------- logging */

void fmu_log(const FmuInstance *inst, int status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
#define FMU_LOG_ERROR(inst, ...) fmu_log((inst), FMU_ERROR, "logStatusError", __VA_ARGS__)
void fmu_trace(const FmuInstance *inst, const char *what);
const char *fmu_state_name(const FmuInstance *inst, int fsm);
/* FMU_ERROR, and the instance can only be reset, restored or freed. */
int fmu_fail(FmuInstance *inst);
/* 1 when the current state is in mask, else 0 with a message; the state stays. */
int fmu_allowed(const FmuInstance *inst, const char *function, int mask);

#define FMU_CHECK_STATE(inst, fn, mask) \
    do { if (!fmu_allowed((inst), (fn), (mask))) return FMU_ERROR; } while (0)
#define FMU_CHECK_ARRAY(inst, fn, ptr, n) \
    do { if ((n) > 0 && !(ptr)) { \
        FMU_LOG_ERROR((inst), "%s: NULL array for %lu values", (fn), (unsigned long)(n)); \
        return FMU_ERROR; } } while (0)
#define FMU_CHECK_ME(inst, fn) \
    do { if ((inst)->is_cs) { \
        FMU_LOG_ERROR((inst), "%s is a Model Exchange function; this instance is Co-Simulation", (fn)); \
        return FMU_ERROR; } } while (0)
#define FMU_CHECK_CS(inst, fn) \
    do { if (!(inst)->is_cs) { \
        FMU_LOG_ERROR((inst), "%s is a Co-Simulation function; this instance is Model Exchange", (fn)); \
        return FMU_ERROR; } } while (0)
#define FMU_CHECK_NX(inst, fn, n, expected) \
    do { if ((n) != (expected)) { \
        FMU_LOG_ERROR((inst), "%s: %lu values, the model has %d", (fn), (unsigned long)(n), (expected)); \
        return FMU_ERROR; } } while (0)

/* ----------------------------------------------------- life cycle */

int fmu_set_debug_logging(FmuInstance *inst, const char *function, int logging_on,
                          size_t n_categories, const char *const categories[]);
/* Copies name with inst->allocate; 0 when out of memory. Sets defaults and the state. */
int fmu_setup_instance(FmuInstance *inst, const char *name, int is_cs, int logging_on);
void fmu_free_instance(FmuInstance *inst);
int fmu_set_start_time(FmuInstance *inst, const char *function, double start_time);
int fmu_enter_initialization(FmuInstance *inst, const char *function);
int fmu_exit_initialization(FmuInstance *inst, const char *function);
int fmu_terminate(FmuInstance *inst, const char *function);
int fmu_reset(FmuInstance *inst, const char *function);

/* ------------------------------------------------- variable access */

int fmu_get_real(FmuInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                 double value[]);
int fmu_set_real(FmuInstance *inst, const char *function, const unsigned int vr[], size_t nvr,
                 const double value[]);
/* type: "Integer" (FMI 2) or "Int32" (FMI 3), for the messages. */
int fmu_get_integer(FmuInstance *inst, const char *function, const char *type,
                    const unsigned int vr[], size_t nvr, int value[]);
int fmu_set_integer(FmuInstance *inst, const char *function, const char *type,
                    const unsigned int vr[], size_t nvr, const int value[]);
/* A type the model has no variables of: only empty calls succeed. */
int fmu_no_variables(FmuInstance *inst, const char *function, const char *type, size_t nvr,
                     const unsigned int vr[]);

/* --------------------------------------------------------- FMU state */

int fmu_get_state(FmuInstance *inst, const char *function, void **state);
int fmu_set_state(FmuInstance *inst, const char *function, void *state);
int fmu_free_state(FmuInstance *inst, const char *function, void **state);
int fmu_serialized_size(FmuInstance *inst, const char *function, void *state, size_t *size);
int fmu_serialize(FmuInstance *inst, const char *function, void *state, void *bytes,
                  size_t size);
int fmu_deserialize(FmuInstance *inst, const char *function, const void *bytes, size_t size,
                    void **state);

/* ------------------------------------------- Co-Simulation, Model Exchange */

/* One communication step of n RK4 substeps (model_substeps, model_rk4). */
int fmu_do_step(FmuInstance *inst, const char *function, double t, double h);
int fmu_set_time(FmuInstance *inst, const char *function, double time);
int fmu_set_states(FmuInstance *inst, const char *function, const double x[], size_t nx);
int fmu_get_states(FmuInstance *inst, const char *function, double x[], size_t nx);
int fmu_get_derivatives(FmuInstance *inst, const char *function, double dx[], size_t nx);
int fmu_get_nominals(FmuInstance *inst, const char *function, double nominals[], size_t nx);

#endif
