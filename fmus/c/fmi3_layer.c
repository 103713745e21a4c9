/* The FMI 3.0 layer of every acrobot-cosim FMU: Co-Simulation and Model Exchange.
 *
 * The FMI 3.0 twin of fmi2_layer.c, on the same core.c: the same variables, checks, equations and
 * RK4 integrator, so the FMI 3.0 FMU of a model steps bit for bit like its FMI 2.0 FMU. This file
 * only speaks FMI 3.0: Float64 getters and setters with their nValues, the independent variable
 * `time` (the value reference after the last Real), the instantiation token, and the FMI 3.0
 * state machine. Co-Simulation offers Event Mode (hasEventMode) but the models have no events,
 * so it never asks for event handling; Model Exchange has no event indicators. Scheduled
 * Execution, clocks, structural parameters and directional derivatives are refused by name.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "core.h"

#define VR_TIME ((fmi3ValueReference)N_REAL)

typedef enum { MODE_EVENT, MODE_CONTINUOUS, MODE_STEP } Mode; /* the sub-mode while core.state == S_STEP */

typedef struct {
    Core core; /* first, so that a Core* is an Instance* */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    int event_mode_used;
    Mode mode;
} Instance;

static void emit(Core *core, int is_error, const char *category, const char *message) {
    Instance *c = (Instance *)core;
    if (!c->log) return;
    if (!is_error && !core->logging_on) return;
    c->log(c->env, is_error ? fmi3Error : fmi3OK, category, message);
}

static fmi3Status status(int failed) { return failed ? fmi3Error : fmi3OK; }

#define INST(instance) ((Instance *)(instance))
#define CORE(instance) (&INST(instance)->core)

static const char *mode_name(const Instance *c) {
    switch (c->core.state) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INIT: return "Initialization Mode";
    case S_TERMINATED: return "Terminated";
    case S_ERROR: return "an error state";
    default: break;
    }
    return c->mode == MODE_EVENT ? "Event Mode" : c->mode == MODE_CONTINUOUS ? "Continuous-Time Mode" : "Step Mode";
}

/* The instance is initialized, of the right interface type, and in the given sub-mode (-1: any). */
static int ready(Instance *c, int model_exchange, int mode, const char *fn) {
    const char *want = mode == MODE_EVENT ? "Event Mode" : mode == MODE_CONTINUOUS ? "Continuous-Time Mode" : "Step Mode";
    if (!c) return 1;
    if (model_exchange >= 0 && c->core.model_exchange != model_exchange)
        return core_fail(&c->core, "%s: this instance is %s; it is a %s function", fn,
                         c->core.model_exchange ? "Model Exchange" : "Co-Simulation",
                         model_exchange ? "Model Exchange" : "Co-Simulation");
    if (c->core.state == S_ERROR) return core_fail(&c->core, "%s: the instance failed earlier", fn);
    if (c->core.state != S_STEP || (mode >= 0 && c->mode != (Mode)mode))
        return core_fail(&c->core, "%s: not allowed in %s%s%s", fn, mode_name(c), mode >= 0 ? "; call it in " : "",
                         mode >= 0 ? want : "");
    return 0;
}

/* ---------------------------------------------------------------- common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    (void)nCategories; (void)categories;
    if (!instance) return fmi3Error;
    CORE(instance)->logging_on = loggingOn;
    return fmi3OK;
}

static Instance *instantiate(fmi3String instanceName, fmi3String token, fmi3Boolean loggingOn, int model_exchange,
                             fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage) {
    Instance *c;
    if (!token || strcmp(token, M.guid) != 0) {
        if (logMessage)
            logMessage(env, fmi3Error, "logStatusError", "instantiationToken mismatch: the modelDescription.xml belongs to another build");
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->env = env;
    c->log = logMessage;
    if (core_open(&c->core, instanceName, "fmi3", emit, loggingOn, model_exchange)) {
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, 1, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *c;
    /* providesIntermediateUpdate and mightReturnEarlyFromDoStep are false: nothing to call back. */
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    c = instantiate(instanceName, instantiationToken, loggingOn, 0, instanceEnvironment, logMessage);
    if (c) c->event_mode_used = eventModeUsed;
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "Scheduled Execution is not offered (the FMU has no clocks); instantiate it as Co-Simulation or Model Exchange");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    core_close(CORE(instance));
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Core *c = CORE(instance);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!instance) return fmi3Error;
    if (c->state != S_INSTANTIATED)
        return status(core_fail(c, "fmi3EnterInitializationMode: not allowed in %s; call it once after instantiation",
                                mode_name(INST(instance))));
    c->time = startTime;
    c->state = S_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = INST(instance);
    if (!instance) return fmi3Error;
    if (c->core.state != S_INIT)
        return status(core_fail(&c->core, "fmi3ExitInitializationMode called outside initialization mode"));
    if (core_exit_initialization(&c->core)) return fmi3Error;
    /* FMI 3.0: Model Exchange continues in Event Mode, Co-Simulation in Step Mode unless the
     * importer asked for Event Mode at instantiation. */
    c->mode = c->core.model_exchange || c->event_mode_used ? MODE_EVENT : MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    Instance *c = INST(instance);
    if (!instance) return fmi3Error;
    if (!c->core.model_exchange && !c->event_mode_used)
        return status(core_fail(&c->core, "fmi3EnterEventMode: this Co-Simulation instance was instantiated with "
                                "eventModeUsed = false"));
    if (ready(c, -1, c->core.model_exchange ? MODE_CONTINUOUS : MODE_STEP, "fmi3EnterEventMode")) return fmi3Error;
    c->mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    CORE(instance)->state = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    core_reset(CORE(instance));
    return fmi3OK;
}

/* ---------------------------------------------------------------- getters and setters */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    Core *c = CORE(instance);
    size_t i;
    if (!instance) return fmi3Error;
    if (nValues != nValueReferences)
        return status(core_fail(c, "fmi3GetFloat64: %zu values for %zu value references; every variable is a scalar",
                                nValues, nValueReferences));
    if (nValueReferences && (!valueReferences || !values)) return status(core_fail(c, "fmi3GetFloat64: NULL argument"));
    if (core_get(c, NULL, 0, NULL, "fmi3GetFloat64")) return fmi3Error; /* brings the values up to date */
    for (i = 0; i < nValueReferences; i++) {
        fmi3ValueReference vr = valueReferences[i];
        if (vr == VR_TIME) values[i] = c->time;
        else if (vr < VR_TIME) {
            if (CORE_IS_DERIVATIVE(vr) && core_derivatives(c, "fmi3GetFloat64")) return fmi3Error;
            values[i] = c->v[vr];
        } else return status(core_fail(c, "fmi3GetFloat64: unknown value reference %u", vr));
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    Core *c = CORE(instance);
    size_t i;
    if (!instance) return fmi3Error;
    if (nValues != nValueReferences)
        return status(core_fail(c, "fmi3SetFloat64: %zu values for %zu value references; every variable is a scalar",
                                nValues, nValueReferences));
    for (i = 0; i < nValueReferences && valueReferences; i++) {
        if (valueReferences[i] == VR_TIME)
            return status(core_fail(c, "fmi3SetFloat64: time is the independent variable; the importer sets it with "
                                    "fmi3EnterInitializationMode (startTime), fmi3DoStep or fmi3SetTime"));
    }
    return status(core_set(c, valueReferences, nValueReferences, values, "fmi3SetFloat64"));
}

/* Only Float64 variables exist; any other type's value reference is a mistake, an empty call is fine. */
#define NO_VARIABLES(fn, type, kind)                                                                          \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                  type values[], size_t nValues) {                                                            \
        (void)valueReferences; (void)values; (void)nValues;                                                   \
        if (!instance) return fmi3Error;                                                                      \
        return nValueReferences ? status(core_fail(CORE(instance), #fn ": this model has no " kind            \
                                                   " variables (all its variables are Float64)")) : fmi3OK;  \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, "Float32")
NO_VARIABLES(fmi3SetFloat32, const fmi3Float32, "Float32")
NO_VARIABLES(fmi3GetInt8, fmi3Int8, "Int8")
NO_VARIABLES(fmi3SetInt8, const fmi3Int8, "Int8")
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, "UInt8")
NO_VARIABLES(fmi3SetUInt8, const fmi3UInt8, "UInt8")
NO_VARIABLES(fmi3GetInt16, fmi3Int16, "Int16")
NO_VARIABLES(fmi3SetInt16, const fmi3Int16, "Int16")
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, "UInt16")
NO_VARIABLES(fmi3SetUInt16, const fmi3UInt16, "UInt16")
NO_VARIABLES(fmi3GetInt32, fmi3Int32, "Int32")
NO_VARIABLES(fmi3SetInt32, const fmi3Int32, "Int32")
NO_VARIABLES(fmi3GetUInt32, fmi3UInt32, "UInt32")
NO_VARIABLES(fmi3SetUInt32, const fmi3UInt32, "UInt32")
NO_VARIABLES(fmi3GetInt64, fmi3Int64, "Int64")
NO_VARIABLES(fmi3SetInt64, const fmi3Int64, "Int64")
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, "UInt64")
NO_VARIABLES(fmi3SetUInt64, const fmi3UInt64, "UInt64")
NO_VARIABLES(fmi3GetBoolean, fmi3Boolean, "Boolean")
NO_VARIABLES(fmi3SetBoolean, const fmi3Boolean, "Boolean")
NO_VARIABLES(fmi3GetString, fmi3String, "String")
NO_VARIABLES(fmi3SetString, const fmi3String, "String")

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (!instance) return fmi3Error;
    return nValueReferences ? status(core_fail(CORE(instance), "fmi3GetBinary: this model has no Binary variables")) : fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (!instance) return fmi3Error;
    return nValueReferences ? status(core_fail(CORE(instance), "fmi3SetBinary: this model has no Binary variables")) : fmi3OK;
}

static fmi3Status no_clocks(fmi3Instance instance, const char *fn) {
    return status(core_fail(CORE(instance), "%s: the model has no clocks (Scheduled Execution and clocked "
                            "variables are not offered)", fn));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    return no_clocks(instance, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)valueReferences; (void)nValueReferences; (void)values;
    return no_clocks(instance, "fmi3SetClock");
}

/* ---------------------------------------------------------------- dependencies, FMU state, derivatives */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return status(core_fail(CORE(instance), "fmi3GetNumberOfVariableDependencies is not provided; the dependencies "
                            "are in ModelStructure of modelDescription.xml"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return status(core_fail(CORE(instance), "fmi3GetVariableDependencies is not provided; the dependencies "
                            "are in ModelStructure of modelDescription.xml"));
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    void *s;
    if (!instance || !FMUState) return fmi3Error;
    s = *FMUState ? *FMUState : malloc(core_snapshot_size());
    if (!s) return status(core_fail(CORE(instance), "fmi3GetFMUState: out of memory"));
    core_snapshot_save(CORE(instance), s);
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    if (!instance || !FMUState) return fmi3Error;
    core_snapshot_restore(CORE(instance), FMUState);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    (void)instance;
    if (FMUState) { free(*FMUState); *FMUState = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)instance; (void)FMUState;
    *size = core_snapshot_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    size_t need = core_snapshot_size();
    if (size < need) return status(core_fail(CORE(instance), "fmi3SerializeFMUState: buffer of %zu bytes, need %zu", size, need));
    memcpy(serializedState, FMUState, need);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState) {
    size_t need = core_snapshot_size();
    if (size != need) return status(core_fail(CORE(instance), "fmi3DeserializeFMUState: %zu bytes, expected %zu", size, need));
    *FMUState = malloc(need);
    if (!*FMUState) return status(core_fail(CORE(instance), "fmi3DeserializeFMUState: out of memory"));
    memcpy(*FMUState, serializedState, need);
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return status(core_fail(CORE(instance), "fmi3GetDirectionalDerivative is not provided (providesDirectionalDerivatives=false)"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return status(core_fail(CORE(instance), "fmi3GetAdjointDerivative is not provided (providesAdjointDerivatives=false)"));
}

/* ---------------------------------------------------------------- configuration mode, clocks (not offered) */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return status(core_fail(CORE(instance), "fmi3EnterConfigurationMode: the model has no structural parameters"));
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    return status(core_fail(CORE(instance), "fmi3ExitConfigurationMode: the model has no structural parameters"));
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return no_clocks(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return no_clocks(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return no_clocks(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return no_clocks(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                  const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return no_clocks(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return no_clocks(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return no_clocks(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return no_clocks(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return no_clocks(instance, "fmi3ActivateModelPartition");
}

/* ---------------------------------------------------------------- event mode (ME, and CS with eventModeUsed) */

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    /* No discrete states: there is nothing to evaluate (providesEvaluateDiscreteStates=false). */
    return status(ready(INST(instance), -1, -1, "fmi3EvaluateDiscreteStates"));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    if (ready(INST(instance), -1, MODE_EVENT, "fmi3UpdateDiscreteStates")) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---------------------------------------------------------------- model exchange (no event indicators) */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    if (ready(INST(instance), 1, MODE_EVENT, "fmi3EnterContinuousTimeMode")) return fmi3Error;
    INST(instance)->mode = MODE_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (ready(INST(instance), 1, MODE_CONTINUOUS, "fmi3CompletedIntegratorStep")) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    if (ready(INST(instance), 1, -1, "fmi3SetTime")) return fmi3Error;
    CORE(instance)->time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    if (ready(INST(instance), 1, -1, "fmi3SetContinuousStates")) return fmi3Error;
    return status(core_set_states(CORE(instance), continuousStates, nContinuousStates, "fmi3SetContinuousStates"));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) {
    /* FMI 3.0 allows it in Initialization Mode too: the derivatives at the start values. */
    if (!(instance && CORE(instance)->state == S_INIT && CORE(instance)->model_exchange) &&
        ready(INST(instance), 1, -1, "fmi3GetContinuousStateDerivatives"))
        return fmi3Error;
    return status(core_get_derivatives(CORE(instance), derivatives, nContinuousStates, "fmi3GetContinuousStateDerivatives"));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    if (!instance) return fmi3Error;
    return nEventIndicators ? status(core_fail(CORE(instance), "fmi3GetEventIndicators: the model has no event indicators")) : fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    if (!instance) return fmi3Error;
    return status(core_get_states(CORE(instance), continuousStates, nContinuousStates, "fmi3GetContinuousStates"));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    size_t i;
    if (!instance) return fmi3Error;
    if (nContinuousStates != (size_t)M.n_x)
        return status(core_fail(CORE(instance), "fmi3GetNominalsOfContinuousStates: %zu states asked, the model has %d",
                                nContinuousStates, M.n_x));
    for (i = 0; i < nContinuousStates; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (!instance || !nEventIndicators) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (!instance || !nContinuousStates) return fmi3Error;
    *nContinuousStates = (size_t)M.n_x;
    return fmi3OK;
}

/* ---------------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    if (ready(INST(instance), 0, MODE_EVENT, "fmi3EnterStepMode")) return fmi3Error;
    INST(instance)->mode = MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return status(core_fail(CORE(instance), "fmi3GetOutputDerivatives is not provided (maxOutputDerivativeOrder=0)"));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *c = INST(instance);
    int failed;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!instance) return fmi3Error;
    if (c->core.model_exchange)
        return status(core_fail(&c->core, "fmi3DoStep: this instance is Model Exchange; instantiate it with "
                                "fmi3InstantiateCoSimulation"));
    if (c->core.state == S_STEP && c->mode != MODE_STEP)
        return status(core_fail(&c->core, "fmi3DoStep: not allowed in %s; call fmi3EnterStepMode first", mode_name(c)));
    failed = core_do_step(&c->core, currentCommunicationPoint, communicationStepSize, "fmi3DoStep");
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = c->core.time;
    return status(failed);
}
