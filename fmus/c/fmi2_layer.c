/* The FMI 2.0 layer of every acrobot-cosim FMU: Co-Simulation and Model Exchange.
 *
 * One file for all models, in the style of the Modelica Association's Reference-FMUs: the model
 * describes itself through MODEL_INFO (model.h), core.c does the computing (checks, equations,
 * the RK4 integrator of fmi2DoStep) and this layer the FMI 2.0 bookkeeping: calling
 * conventions, the logger and the order of calls. As Model Exchange it hands states and
 * derivatives to the importer's solver; the models have no events.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "core.h"

typedef struct {
    Core core; /* first, so that a Core* is an Instance* */
    fmi2CallbackFunctions cb;
} Instance;

/* The message goes out already formatted, with '%' doubled: many masters (fmpy among them)
 * print the logger's message argument without reading variadic arguments. */
static void emit(Core *core, int is_error, const char *category, const char *message) {
    Instance *c = (Instance *)core;
    char esc[2048];
    size_t i, j = 0;
    if (!c->cb.logger) return;
    if (!is_error && !core->logging_on) return;
    for (i = 0; message[i] && j < sizeof esc - 2; i++) {
        if (message[i] == '%') esc[j++] = '%';
        esc[j++] = message[i];
    }
    esc[j] = 0;
    c->cb.logger(c->cb.componentEnvironment, core->name, is_error ? fmi2Error : fmi2OK, category, esc);
}

static fmi2Status status(int failed) { return failed ? fmi2Error : fmi2OK; }

#define CORE(comp) (&((Instance *)(comp))->core)

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    if (!comp) return fmi2Error;
    CORE(comp)->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    char msg[256];
    (void)resourceLocation; (void)visible;
    if (!functions || !functions->logger) return NULL;
    if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange) {
        snprintf(msg, sizeof msg, "%s: unknown fmuType %d", M.model_name, (int)fmuType);
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", msg);
        return NULL;
    }
    if (!guid || strcmp(guid, M.guid) != 0) {
        snprintf(msg, sizeof msg, "GUID mismatch: expected %s; the modelDescription.xml belongs to another build", M.guid);
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", msg);
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    if (core_open(&c->core, instanceName, "fmi2", emit, loggingOn, fmuType == fmi2ModelExchange)) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    if (!comp) return;
    core_close(CORE(comp));
    free(comp);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Core *c = CORE(comp);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!comp) return fmi2Error;
    if (c->state != S_INSTANTIATED) return status(core_fail(c, "fmi2SetupExperiment is allowed only after fmi2Instantiate"));
    c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Core *c = CORE(comp);
    if (!comp) return fmi2Error;
    if (c->state != S_INSTANTIATED) return status(core_fail(c, "fmi2EnterInitializationMode called twice"));
    c->state = S_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Core *c = CORE(comp);
    if (!comp) return fmi2Error;
    if (c->state != S_INIT) return status(core_fail(c, "fmi2ExitInitializationMode called outside initialization mode"));
    return status(core_exit_initialization(c));
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    if (!comp) return fmi2Error;
    CORE(comp)->state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    if (!comp) return fmi2Error;
    core_reset(CORE(comp));
    return fmi2OK;
}

/* ---------------------------------------------------------------- getters and setters */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    if (!comp) return fmi2Error;
    return status(core_get(CORE(comp), vr, nvr, value, "fmi2GetReal"));
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    if (!comp) return fmi2Error;
    return status(core_set(CORE(comp), vr, nvr, value, "fmi2SetReal"));
}

#define NO_VARIABLES(fn, type, kind)                                                                 \
    fmi2Status fn(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, type value[]) {     \
        (void)vr; (void)value;                                                                       \
        if (!comp) return fmi2Error;                                                                 \
        return nvr ? status(core_fail(CORE(comp), #fn ": this model has no " kind " variables")) : fmi2OK; \
    }
NO_VARIABLES(fmi2GetInteger, fmi2Integer, "Integer")
NO_VARIABLES(fmi2SetInteger, const fmi2Integer, "Integer")
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean, "Boolean")
NO_VARIABLES(fmi2SetBoolean, const fmi2Boolean, "Boolean")
NO_VARIABLES(fmi2GetString, fmi2String, "String")
NO_VARIABLES(fmi2SetString, const fmi2String, "String")

/* ---------------------------------------------------------------- FMU state (for Poincare maps, finite differences) */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    void *s;
    if (!comp || !FMUstate) return fmi2Error;
    s = *FMUstate ? *FMUstate : malloc(core_snapshot_size());
    if (!s) return status(core_fail(CORE(comp), "fmi2GetFMUstate: out of memory"));
    core_snapshot_save(CORE(comp), s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    if (!comp || !FMUstate) return fmi2Error;
    core_snapshot_restore(CORE(comp), FMUstate);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    (void)comp;
    if (FMUstate) { free(*FMUstate); *FMUstate = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    (void)comp; (void)FMUstate;
    *size = core_snapshot_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte data[], size_t size) {
    size_t need = core_snapshot_size();
    if (size < need) return status(core_fail(CORE(comp), "fmi2SerializeFMUstate: buffer of %zu bytes, need %zu", size, need));
    memcpy(data, FMUstate, need);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte data[], size_t size, fmi2FMUstate *FMUstate) {
    size_t need = core_snapshot_size();
    if (size != need) return status(core_fail(CORE(comp), "fmi2DeSerializeFMUstate: %zu bytes, expected %zu", size, need));
    *FMUstate = malloc(need);
    if (!*FMUstate) return status(core_fail(CORE(comp), "fmi2DeSerializeFMUstate: out of memory"));
    memcpy(*FMUstate, data, need);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return status(core_fail(CORE(comp), "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative=false)"));
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return status(core_fail(CORE(comp), "fmi2SetRealInputDerivatives: inputs are held constant over a step (canInterpolateInputs=false)"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return status(core_fail(CORE(comp), "fmi2GetRealOutputDerivatives is not provided (maxOutputDerivativeOrder=0)"));
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Core *c = CORE(comp);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!comp) return fmi2Error;
    if (c->model_exchange) return status(core_fail(c, "fmi2DoStep: this instance is Model Exchange; instantiate it as fmi2CoSimulation"));
    return status(core_do_step(c, t, h, "fmi2DoStep"));
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    return status(core_fail(CORE(comp), "fmi2CancelStep: fmi2DoStep is synchronous, there is nothing to cancel"));
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return status(core_fail(CORE(comp), "fmi2GetStatus: fmi2DoStep is synchronous and never returns fmi2Pending"));
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    if (!comp) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *value = CORE(comp)->time; return fmi2OK; }
    return status(core_fail(CORE(comp), "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided"));
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return status(core_fail(CORE(comp), "fmi2GetIntegerStatus: no integer status is provided"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return status(core_fail(CORE(comp), "fmi2GetBooleanStatus: no boolean status is provided"));
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return status(core_fail(CORE(comp), "fmi2GetStringStatus: no string status is provided"));
}

/* ---------------------------------------------------------------- model exchange (no events) */

static int me_ready(Core *c, const char *fn) {
    if (!c) return 1;
    if (!c->model_exchange) return core_fail(c, "%s: this instance is Co-Simulation; instantiate it as fmi2ModelExchange", fn);
    if (c->state != S_STEP) return core_fail(c, "%s: call fmi2ExitInitializationMode first (state %d)", fn, (int)c->state);
    return 0;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) { return status(me_ready(CORE(comp), "fmi2EnterEventMode")); }

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *e) {
    if (me_ready(CORE(comp), "fmi2NewDiscreteStates")) return fmi2Error;
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = fmi2False;
    e->nextEventTimeDefined = fmi2False;
    e->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) { return status(me_ready(CORE(comp), "fmi2EnterContinuousTimeMode")); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (me_ready(CORE(comp), "fmi2CompletedIntegratorStep")) return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) {
    Core *c = CORE(comp);
    if (!comp) return fmi2Error;
    if (!c->model_exchange) return status(core_fail(c, "fmi2SetTime: this instance is Co-Simulation"));
    c->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t n) {
    if (me_ready(CORE(comp), "fmi2SetContinuousStates")) return fmi2Error;
    return status(core_set_states(CORE(comp), x, n, "fmi2SetContinuousStates"));
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t n) {
    if (!comp) return fmi2Error;
    return status(core_get_states(CORE(comp), x, n, "fmi2GetContinuousStates"));
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t n) {
    if (me_ready(CORE(comp), "fmi2GetDerivatives")) return fmi2Error;
    return status(core_get_derivatives(CORE(comp), dx, n, "fmi2GetDerivatives"));
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real e[], size_t n) {
    (void)e;
    return n ? status(core_fail(CORE(comp), "fmi2GetEventIndicators: the model has no event indicators")) : fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x[], size_t n) {
    size_t i;
    (void)comp;
    for (i = 0; i < n; i++) x[i] = 1.0;
    return fmi2OK;
}
