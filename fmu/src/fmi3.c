/*
 * FMI 3.0 layer of the PlanarTwoLink FMU: one binary for Model Exchange and
 * Co-Simulation over the same model (model.c) and the same FMI logic
 * (fmu_common.c) as the FMI 2.0 layer, so both refuse the same calls with the
 * same messages and the Co-Simulation steps are bit for bit those of FMI 2.0.
 *
 * What FMI 3.0 changes, and this file therefore holds: instantiation per
 * interface type (no memory callbacks: calloc/free), the logger without a
 * format string, the independent variable time (value reference 0),
 * Float64/Int32 access with an nValues count, fmi3UpdateDiscreteStates,
 * fmi3DoStep's output flags, and the functions of features the model does
 * not have (clocks, configuration mode, Scheduled Execution, event mode in
 * Co-Simulation), which refuse with fmi3Error and a message.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_common.h"

typedef struct {
    FmuInstance core;               /* first: a FmuInstance * is an Instance * */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Instance;

/* fmi3Int32 and int are one type on every platform this FMU is built for
 * (ILP32, LP64, LLP64): the shared Int32 code reads the importer's array as is. */
typedef char int32_is_int[sizeof(fmi3Int32) == sizeof(int) ? 1 : -1];

/* --------------------------------------------------------------- logging */

static void emit(const FmuInstance *core, int status, const char *category, const char *text) {
    const Instance *inst = (const Instance *)core;
    /* FMI 3.0's message is plain text, not a format string: passed as it is. */
    if (inst->log_message)
        inst->log_message(inst->environment, (fmi3Status)status, category, text);
}

#define CORE(c) (&((Instance *)(c))->core)
#define CHECK_INSTANCE(c) \
    do { if (!(c)) return fmi3Error; } while (0)
/* Every variable is a scalar: as many values as value references. */
#define CHECK_NVALUES(c, fn, nvr, nValues) \
    do { if ((nValues) != (nvr)) { \
        FMU_LOG_ERROR(CORE(c), "%s: %lu values for %lu scalar variables", (fn), \
                      (unsigned long)(nValues), (unsigned long)(nvr)); \
        return fmi3Error; } } while (0)

static void *allocate(size_t count, size_t size) { return calloc(count, size); }

static fmi3Status refuse(fmi3Instance c, const char *function, const char *why) {
    CHECK_INSTANCE(c);
    FMU_LOG_ERROR(CORE(c), "%s is not supported (%s)", function, why);
    return fmi3Error;
}

/* ------------------------------------------------------ common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_set_debug_logging(CORE(c), "fmi3SetDebugLogging", loggingOn,
                                             nCategories, categories);
}

static Instance *instantiate(const char *function, fmi3String instanceName,
                             fmi3String instantiationToken, int is_cs, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment environment,
                             fmi3LogMessageCallback logMessage) {
    Instance *inst;
    Instance probe;                 /* only to log before an instance exists */
    memset(&probe, 0, sizeof probe);
    probe.environment = environment;
    probe.log_message = logMessage;
    probe.core.emit = emit;
    probe.core.name = instanceName ? instanceName : "?";
    probe.core.step_state_name = "StepMode";
    probe.core.has_time_variable = 1;
    probe.core.allocate = allocate;
    probe.core.release = free;
    if (!instanceName || !instanceName[0]) {
        FMU_LOG_ERROR(&probe.core, "%s: missing instance name", function);
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, MODEL_INSTANTIATION_TOKEN) != 0) {
        FMU_LOG_ERROR(&probe.core, "%s: instantiation token %s does not match this binary's %s",
                      function, instantiationToken ? instantiationToken : "(null)",
                      MODEL_INSTANTIATION_TOKEN);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (inst) *inst = probe;
    if (!inst || !fmu_setup_instance(&inst->core, instanceName, is_cs, loggingOn)) {
        free(inst);
        FMU_LOG_ERROR(&probe.core, "%s: out of memory", function);
        return NULL;
    }
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", instanceName, instantiationToken, 0,
                       loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;       /* a step never returns early: nothing to allow */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;       /* no intermediate update points */
    inst = instantiate("fmi3InstantiateCoSimulation", instanceName, instantiationToken, 1,
                       loggingOn, instanceEnvironment, logMessage);
    if (inst && (eventModeUsed || nRequiredIntermediateVariables > 0)) {
        FMU_LOG_ERROR(&inst->core, "fmi3InstantiateCoSimulation: %s",
                      eventModeUsed ? "eventModeUsed needs hasEventMode, which is false"
                                    : "the model has no intermediate variables");
        fmu_free_instance(&inst->core);
        return NULL;
    }
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    Instance probe;
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    memset(&probe, 0, sizeof probe);
    probe.environment = instanceEnvironment;
    probe.log_message = logMessage;
    probe.core.emit = emit;
    probe.core.name = instanceName ? instanceName : "?";
    FMU_LOG_ERROR(&probe.core, "fmi3InstantiateScheduledExecution is not supported "
                  "(the FMU offers Model Exchange and Co-Simulation)");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (c) fmu_free_instance(CORE(c));
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;            /* the RK4 step is max_step, not a tolerance */
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK_INSTANCE(c);
    FMU_CHECK_STATE(CORE(c), "fmi3EnterInitializationMode", ST_INSTANTIATED);
    if (fmu_set_start_time(CORE(c), "fmi3EnterInitializationMode", startTime) != FMU_OK)
        return fmi3Error;
    return (fmi3Status)fmu_enter_initialization(CORE(c), "fmi3EnterInitializationMode");
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_exit_initialization(CORE(c), "fmi3ExitInitializationMode");
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi3EnterEventMode");
    FMU_CHECK_STATE(CORE(c), "fmi3EnterEventMode", ST_EVENT | ST_CONTINUOUS);
    CORE(c)->s.fsm = ST_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_terminate(CORE(c), "fmi3Terminate");
}

fmi3Status fmi3Reset(fmi3Instance c) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_reset(CORE(c), "fmi3Reset");
}

/* ------------------------------------------------------ variable access */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    CHECK_INSTANCE(c);
    CHECK_NVALUES(c, "fmi3GetFloat64", nvr, nValues);
    return (fmi3Status)fmu_get_real(CORE(c), "fmi3GetFloat64", vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    CHECK_INSTANCE(c);
    CHECK_NVALUES(c, "fmi3SetFloat64", nvr, nValues);
    return (fmi3Status)fmu_set_real(CORE(c), "fmi3SetFloat64", vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    CHECK_INSTANCE(c);
    CHECK_NVALUES(c, "fmi3GetInt32", nvr, nValues);
    return (fmi3Status)fmu_get_integer(CORE(c), "fmi3GetInt32", "Int32", vr, nvr,
                                       (int *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    CHECK_INSTANCE(c);
    CHECK_NVALUES(c, "fmi3SetInt32", nvr, nValues);
    return (fmi3Status)fmu_set_integer(CORE(c), "fmi3SetInt32", "Int32", vr, nvr,
                                       (const int *)values);
}

/* The types the model has no variables of: only empty calls succeed. */
static fmi3Status no_variables(fmi3Instance c, const char *function, int allowed,
                               const char *type, size_t nvr, const fmi3ValueReference vr[]) {
    CHECK_INSTANCE(c);
    FMU_CHECK_STATE(CORE(c), function, allowed);
    return (fmi3Status)fmu_no_variables(CORE(c), function, type, nvr, vr);
}

#define NO_VARIABLES(Type, CType) \
    fmi3Status fmi3Get##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             CType values[], size_t nValues) { \
        (void)values; (void)nValues; \
        return no_variables(c, "fmi3Get" #Type, ALLOW_GET, #Type, nvr, vr); \
    } \
    fmi3Status fmi3Set##Type(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             const CType values[], size_t nValues) { \
        (void)values; (void)nValues; \
        return no_variables(c, "fmi3Set" #Type, ALLOW_SET_INPUT, #Type, nvr, vr); \
    }

NO_VARIABLES(Float32, fmi3Float32)
NO_VARIABLES(Int8, fmi3Int8)
NO_VARIABLES(UInt8, fmi3UInt8)
NO_VARIABLES(Int16, fmi3Int16)
NO_VARIABLES(UInt16, fmi3UInt16)
NO_VARIABLES(UInt32, fmi3UInt32)
NO_VARIABLES(Int64, fmi3Int64)
NO_VARIABLES(UInt64, fmi3UInt64)
NO_VARIABLES(Boolean, fmi3Boolean)
NO_VARIABLES(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(c, "fmi3GetBinary", ALLOW_GET, "Binary", nvr, vr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variables(c, "fmi3SetBinary", ALLOW_SET_INPUT, "Binary", nvr, vr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)values;
    return no_variables(c, "fmi3GetClock", ALLOW_GET, "Clock", nvr, vr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    return no_variables(c, "fmi3SetClock", ALLOW_SET_INPUT, "Clock", nvr, vr);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return refuse(c, "fmi3GetNumberOfVariableDependencies",
                  "the dependencies are in the model description");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return refuse(c, "fmi3GetVariableDependencies",
                  "the dependencies are in the model description");
}

/* ------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_get_state(CORE(c), "fmi3GetFMUState", FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_set_state(CORE(c), "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_free_state(CORE(c), "fmi3FreeFMUState", FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_serialized_size(CORE(c), "fmi3SerializedFMUStateSize", FMUState,
                                           size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_serialize(CORE(c), "fmi3SerializeFMUState", FMUState,
                                     serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_deserialize(CORE(c), "fmi3DeserializeFMUState", serializedState,
                                       size, FMUState);
}

/* -------------------------------------------------- partial derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refuse(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives=false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refuse(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives=false");
}

/* ----------------------------------- configuration mode and clocks: none */

#define NO_TUNABLE_STRUCTURE "the model has no structural parameters"
#define NO_CLOCKS "the model has no clocks"

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return refuse(c, "fmi3EnterConfigurationMode", NO_TUNABLE_STRUCTURE);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return refuse(c, "fmi3ExitConfigurationMode", NO_TUNABLE_STRUCTURE);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return refuse(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return refuse(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return refuse(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    return refuse(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return refuse(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return refuse(c, "fmi3ActivateModelPartition", "the FMU offers no Scheduled Execution");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    CHECK_INSTANCE(c);
    FMU_CHECK_STATE(CORE(c), "fmi3EvaluateDiscreteStates", ST_INITIALIZATION | ST_EVENT);
    return fmi3OK;      /* no discrete states: nothing to evaluate */
}

/* ------------------------------------------------------- Model Exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi3UpdateDiscreteStates");
    FMU_CHECK_STATE(CORE(c), "fmi3UpdateDiscreteStates", ST_EVENT);
    /* No discrete states, no events: the model is smooth. The standard lets
     * the importer pass NULL for flags it ignores. */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi3EnterContinuousTimeMode");
    FMU_CHECK_STATE(CORE(c), "fmi3EnterContinuousTimeMode", ST_EVENT);
    CORE(c)->s.fsm = ST_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi3CompletedIntegratorStep");
    FMU_CHECK_STATE(CORE(c), "fmi3CompletedIntegratorStep", ST_CONTINUOUS);
    FMU_CHECK_ARRAY(CORE(c), "fmi3CompletedIntegratorStep", enterEventMode, 1);
    FMU_CHECK_ARRAY(CORE(c), "fmi3CompletedIntegratorStep", terminateSimulation, 1);
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_set_time(CORE(c), "fmi3SetTime", time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_set_states(CORE(c), "fmi3SetContinuousStates", x, nx);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_get_derivatives(CORE(c), "fmi3GetContinuousStateDerivatives",
                                           derivatives, nx);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t ni) {
    (void)eventIndicators;
    CHECK_INSTANCE(c);
    FMU_CHECK_ME(CORE(c), "fmi3GetEventIndicators");
    FMU_CHECK_STATE(CORE(c), "fmi3GetEventIndicators", ALLOW_GET);
    FMU_CHECK_NX(CORE(c), "fmi3GetEventIndicators", ni, N_EVENT_INDICATORS);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_get_states(CORE(c), "fmi3GetContinuousStates", x, nx);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
    CHECK_INSTANCE(c);
    return (fmi3Status)fmu_get_nominals(CORE(c), "fmi3GetNominalsOfContinuousStates",
                                        nominals, nx);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ARRAY(CORE(c), "fmi3GetNumberOfEventIndicators", nEventIndicators, 1);
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    CHECK_INSTANCE(c);
    FMU_CHECK_ARRAY(CORE(c), "fmi3GetNumberOfContinuousStates", nContinuousStates, 1);
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* -------------------------------------------------------- Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    CHECK_INSTANCE(c);
    FMU_CHECK_CS(CORE(c), "fmi3EnterStepMode");
    /* Without event mode a Co-Simulation instance is in step mode from the
     * end of initialization on: there is no mode to leave. */
    FMU_CHECK_STATE(CORE(c), "fmi3EnterStepMode", ST_EVENT);
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return refuse(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder=0");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_INSTANCE(c);
    FMU_CHECK_ARRAY(CORE(c), "fmi3DoStep", eventHandlingNeeded, 1);
    FMU_CHECK_ARRAY(CORE(c), "fmi3DoStep", terminateSimulation, 1);
    FMU_CHECK_ARRAY(CORE(c), "fmi3DoStep", earlyReturn, 1);
    FMU_CHECK_ARRAY(CORE(c), "fmi3DoStep", lastSuccessfulTime, 1);
    status = fmu_do_step(CORE(c), "fmi3DoStep", currentCommunicationPoint,
                         communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = CORE(c)->s.model.time;    /* unchanged when the step failed */
    return (fmi3Status)status;
}
