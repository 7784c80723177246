/*
 * FMI 2.0 layer of the PlanarTwoLink FMU: one binary for Model Exchange and
 * Co-Simulation. Everything physical lives in model.c and the FMI logic both
 * versions share (state machine, checks, variable access, FMU states, the
 * step) in fmu_common.c; this file holds what FMI 2.0 spells its own way:
 * the function signatures, instantiation with memory callbacks, the variadic
 * logger, event info and the Co-Simulation status functions.
 *
 * Every function checks that it is called in a state where the standard
 * allows it, and every value it accepts: a wrong call returns fmi2Error with
 * a message through the logger and never touches memory it was not given.
 */
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_common.h"

typedef struct {
    FmuInstance core;               /* first: a FmuInstance * is an Instance * */
    fmi2CallbackFunctions cb;
} Instance;

/* --------------------------------------------------------------- logging */

static void emit(const FmuInstance *core, int status, const char *category, const char *text) {
    const Instance *inst = (const Instance *)core;
    char escaped[2 * 512];
    size_t i, j;
    if (!inst->cb.logger) return;
    /* The logger's message is a format string. Passing the text as a "%s"
     * argument would lose it for importers whose logger cannot read variadic
     * arguments (Python's ctypes); escaping '%' instead gives a format string
     * without arguments that both kinds of logger read correctly. */
    for (i = 0, j = 0; text[i] && j < sizeof escaped - 2; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->cb.logger(inst->cb.componentEnvironment, core->name, (fmi2Status)status, category,
                    escaped);
}

#define CORE(c) (&((Instance *)(c))->core)
#define CHECK_INSTANCE(c) \
    do { if (!(c)) return fmi2Error; } while (0)

/* ------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_set_debug_logging(CORE(c), "fmi2SetDebugLogging", loggingOn,
                                             nCategories, categories);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    Instance probe;                 /* only to log before an instance exists */
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    if (functions) probe.cb = *functions;
    probe.core.emit = emit;
    probe.core.name = instanceName ? instanceName : "?";
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        FMU_LOG_ERROR(&probe.core, "fmi2Instantiate: the callbacks allocateMemory and "
                      "freeMemory are required");
        return NULL;
    }
    if (!instanceName || !instanceName[0]) {
        FMU_LOG_ERROR(&probe.core, "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        FMU_LOG_ERROR(&probe.core, "fmi2Instantiate: GUID %s does not match this binary's %s",
                      fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        FMU_LOG_ERROR(&probe.core, "fmi2Instantiate: unknown FMU type %d", (int)fmuType);
        return NULL;
    }
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (inst) {
        *inst = probe;
        inst->core.step_state_name = "StepComplete";
        inst->core.allocate = functions->allocateMemory;
        inst->core.release = functions->freeMemory;
    }
    if (!inst || !fmu_setup_instance(&inst->core, instanceName, fmuType == fmi2CoSimulation,
                                     loggingOn)) {
        if (inst) functions->freeMemory(inst);
        FMU_LOG_ERROR(&probe.core, "fmi2Instantiate: out of memory");
        return NULL;
    }
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) fmu_free_instance(CORE(c));
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;            /* the RK4 step is max_step, not a tolerance */
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK_INSTANCE(c);
    FMU_CHECK_STATE(CORE(c), "fmi2SetupExperiment", ALLOW_SETUP);
    return (fmi2Status)fmu_set_start_time(CORE(c), "fmi2SetupExperiment", startTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_enter_initialization(CORE(c), "fmi2EnterInitializationMode");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_exit_initialization(CORE(c), "fmi2ExitInitializationMode");
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_terminate(CORE(c), "fmi2Terminate");
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_reset(CORE(c), "fmi2Reset");
}

/* ------------------------------------------------------ variable access */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_get_real(CORE(c), "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_set_real(CORE(c), "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_get_integer(CORE(c), "fmi2GetInteger", "Integer", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_set_integer(CORE(c), "fmi2SetInteger", "Integer", vr, nvr, value);
}

/* The model has no Boolean or String variables: only empty calls succeed. */
static fmi2Status no_variables(fmi2Component c, const char *function, int allowed,
                               const char *type, size_t nvr, const fmi2ValueReference vr[]) {
    CHECK_INSTANCE(c);
    FMU_CHECK_STATE(CORE(c), function, allowed);
    return (fmi2Status)fmu_no_variables(CORE(c), function, type, nvr, vr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)value;
    return no_variables(c, "fmi2GetBoolean", ALLOW_GET, "Boolean", nvr, vr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)value;
    return no_variables(c, "fmi2SetBoolean", ALLOW_SET_INPUT, "Boolean", nvr, vr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)value;
    return no_variables(c, "fmi2GetString", ALLOW_GET, "String", nvr, vr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)value;
    return no_variables(c, "fmi2SetString", ALLOW_SET_INPUT, "String", nvr, vr);
}

/* ------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_get_state(CORE(c), "fmi2GetFMUstate", FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_set_state(CORE(c), "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_free_state(CORE(c), "fmi2FreeFMUstate", FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_serialized_size(CORE(c), "fmi2SerializedFMUstateSize", FMUstate,
                                           size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_serialize(CORE(c), "fmi2SerializeFMUstate", FMUstate,
                                     serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_deserialize(CORE(c), "fmi2DeSerializeFMUstate", serializedState,
                                       size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown;
    (void)dvKnown; (void)dvUnknown;
    CHECK_INSTANCE(c);
    FMU_LOG_ERROR(CORE(c), "fmi2GetDirectionalDerivative is not supported "
                  "(providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ------------------------------------------------------- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi2EnterEventMode");
    FMU_CHECK_STATE(CORE(c), "fmi2EnterEventMode", ST_EVENT | ST_CONTINUOUS);
    CORE(c)->s.fsm = ST_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi2NewDiscreteStates");
    FMU_CHECK_STATE(CORE(c), "fmi2NewDiscreteStates", ST_EVENT);
    FMU_CHECK_ARRAY(CORE(c), "fmi2NewDiscreteStates", eventInfo, 1);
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
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi2EnterContinuousTimeMode");
    FMU_CHECK_STATE(CORE(c), "fmi2EnterContinuousTimeMode", ST_EVENT);
    CORE(c)->s.fsm = ST_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi2CompletedIntegratorStep");
    FMU_CHECK_STATE(CORE(c), "fmi2CompletedIntegratorStep", ST_CONTINUOUS);
    FMU_CHECK_ARRAY(CORE(c), "fmi2CompletedIntegratorStep", enterEventMode, 1);
    FMU_CHECK_ARRAY(CORE(c), "fmi2CompletedIntegratorStep", terminateSimulation, 1);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_set_time(CORE(c), "fmi2SetTime", time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_set_states(CORE(c), "fmi2SetContinuousStates", x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_get_derivatives(CORE(c), "fmi2GetDerivatives", derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi2GetEventIndicators");
    FMU_CHECK_STATE(CORE(c), "fmi2GetEventIndicators", ALLOW_GET);
    FMU_CHECK_NX(CORE(c), "fmi2GetEventIndicators", ni, N_EVENT_INDICATORS);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_get_states(CORE(c), "fmi2GetContinuousStates", x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_get_nominals(CORE(c), "fmi2GetNominalsOfContinuousStates",
                                        x_nominal, nx);
}

/* -------------------------------------------------------- Co-Simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK_INSTANCE(c);
    FMU_LOG_ERROR(CORE(c), "fmi2SetRealInputDerivatives is not supported "
                  "(canInterpolateInputs=false: inputs are held over a step)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK_INSTANCE(c);
    FMU_LOG_ERROR(CORE(c), "fmi2GetRealOutputDerivatives is not supported "
                  "(maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c);
    return (fmi2Status)fmu_do_step(CORE(c), "fmi2DoStep", currentCommunicationPoint,
                                   communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK_INSTANCE(c);
    FMU_LOG_ERROR(CORE(c), "fmi2CancelStep is not supported (canRunAsynchronuously=false)");
    return fmi2Error;
}

/* Status kinds this FMU does not track return fmi2Discard, as FMI 2.0
 * (section 4.2.3) asks; the only pending-capable call does not exist. */
static fmi2Status status_not_available(fmi2Component c, const char *function, fmi2StatusKind s) {
    CHECK_INSTANCE(c);
    FMU_CHECK_CS(CORE(c), function);
    FMU_LOG_ERROR(CORE(c), "%s: status kind %d is not available (steps never run "
                  "asynchronously)", function, (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)value;
    return status_not_available(c, "fmi2GetStatus", s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!c || s != fmi2LastSuccessfulTime) return status_not_available(c, "fmi2GetRealStatus", s);
    FMU_CHECK_CS(CORE(c), "fmi2GetRealStatus");
    FMU_CHECK_STATE(CORE(c), "fmi2GetRealStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR);
    FMU_CHECK_ARRAY(CORE(c), "fmi2GetRealStatus", value, 1);
    *value = CORE(c)->s.model.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return status_not_available(c, "fmi2GetIntegerStatus", s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!c || s != fmi2Terminated) return status_not_available(c, "fmi2GetBooleanStatus", s);
    FMU_CHECK_CS(CORE(c), "fmi2GetBooleanStatus");
    FMU_CHECK_STATE(CORE(c), "fmi2GetBooleanStatus", ST_STEP_COMPLETE | ST_TERMINATED | ST_ERROR);
    FMU_CHECK_ARRAY(CORE(c), "fmi2GetBooleanStatus", value, 1);
    *value = fmi2False;     /* the model never asks to stop */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return status_not_available(c, "fmi2GetStringStatus", s);
}
