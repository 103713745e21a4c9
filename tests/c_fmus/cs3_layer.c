/* The FMI 3.0 Co-Simulation layer of the hand-written test FMUs: state machine, argument and
 * causality checks, typed getters and setters for every FMI 3.0 type (arrays included), Event
 * Mode, logging, the resource path. The model (MODEL3, in <Model>/model.c) only computes. See
 * cs_layer.h for why these FMUs exist and cs3_layer.h for the variable table.
 *
 * Scheduled Execution, clocks, FMU state and derivatives are not offered: those functions exist
 * (fmpy binds every FMI 3.0 function when it loads a library) and return fmi3Error with a log
 * line naming them.  Model Exchange likewise, unless the model is built with me3_layer.c
 * (TEST_FMU_ME3 defined), which then has the Model Exchange functions.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cs3_layer.h"

#define M MODEL3

static void vlog(Instance3 *c, fmi3Status status, const char *fmt, va_list ap) {
    char buf[1024];
    if (!c || !c->logger) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    c->logger(c->env, status, status > fmi3Warning ? "logStatusError" : "logEvents", buf);
}

void log3(Instance3 *c, fmi3Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, status, fmt, ap);
    va_end(ap);
}

static fmi3Status fail(Instance3 *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(c, fmi3Error, fmt, ap);
    va_end(ap);
    return fmi3Error;
}

static char *copy_string(const char *s) {
    char *r = (char *)malloc(strlen(s) + 1);
    if (r) memcpy(r, s, strlen(s) + 1);
    return r;
}

static int hexval(char ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

size_t elems3(const Instance3 *c, int vr) {
    const Var3 *v = &M.vars[vr];
    size_t n = 1;
    for (int k = 0; k < v->ndims; k++) n *= v->dim[k] ? (size_t)v->dim[k] : (size_t)c->v[v->dim_vr[k]][0].u;
    return n;
}

static void set_start(Instance3 *c) {
    for (int vr = 0; vr < M.n_vars; vr++) {
        const Var3 *v = &M.vars[vr];
        if (!v->name) continue;
        for (int j = 0; j < MAX_ELEMS; j++) {
            Value *x = &c->v[vr][j];
            switch (v->type) {
            case T_FLOAT32: case T_FLOAT64: x->f = v->start; break;
            case T_INT8: case T_INT16: case T_INT32: case T_INT64: x->i = (int64_t)v->start; break;
            case T_UINT8: case T_UINT16: case T_UINT32: case T_UINT64: x->u = (uint64_t)v->start; break;
            case T_BOOLEAN: x->b = v->start != 0; break;
            default: break;
            }
        }
        if (v->type == T_STRING) {
            free(c->str[vr]);
            c->str[vr] = copy_string(v->start_text ? v->start_text : "");
        }
        if (v->type == T_BINARY) {
            const char *h = v->start_text ? v->start_text : "";
            size_t n = strlen(h) / 2;
            free(c->bin[vr]);
            c->bin[vr] = (unsigned char *)malloc(n ? n : 1);
            for (size_t j = 0; j < n; j++) c->bin[vr][j] = (unsigned char)(hexval(h[2 * j]) * 16 + hexval(h[2 * j + 1]));
            c->bin_size[vr] = n;
        }
    }
    memset(c->x, 0, sizeof c->x);
    c->event_pending = 0;
    c->next_event_time = INFINITY;
}

/* --------------------------------------------------------------------- life cycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)instance; (void)loggingOn; (void)nCategories; (void)categories;
    return fmi3OK;
}

Instance3 *instantiate3(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                        fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage, int event_mode_used,
                        int model_exchange) {
    Instance3 tmp = {0};
    Instance3 *c;
    tmp.env = instanceEnvironment;
    tmp.logger = logMessage;
    if (!instantiationToken || strcmp(instantiationToken, M.token) != 0) {
        fail(&tmp, "instantiationToken '%s' does not match the model's '%s'", instantiationToken ? instantiationToken : "(null)",
             M.token);
        return NULL;
    }
    c = (Instance3 *)calloc(1, sizeof *c);
    if (!c) return NULL;
    *c = tmp;
    c->name = copy_string(instanceName ? instanceName : "");
    c->event_mode_used = event_mode_used;
    c->model_exchange = model_exchange;
    c->state = S_INSTANTIATED;
    set_start(c);
    if (M.instantiate && M.instantiate(c, resourcePath)) {
        fmi3FreeInstance(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)visible; (void)loggingOn; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return instantiate3(instanceName, instantiationToken, resourcePath, instanceEnvironment, logMessage, eventModeUsed, 0);
}

#ifndef TEST_FMU_ME3
fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    Instance3 tmp = {0};
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    tmp.env = instanceEnvironment;
    tmp.logger = logMessage;
    fail(&tmp, "this FMU offers Co-Simulation only");
    return NULL;
}
#endif

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    Instance3 tmp = {0};
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    tmp.env = instanceEnvironment;
    tmp.logger = logMessage;
    fail(&tmp, "this FMU offers Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    if (!c) return;
    for (int vr = 0; vr < MAX_VARS3; vr++) {
        free(c->str[vr]);
        free(c->bin[vr]);
    }
    free(c->name);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance3 *c = (Instance3 *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (c->state != S_INSTANTIATED) return fail(c, "fmi3EnterInitializationMode: not in the instantiated state");
    c->time = startTime;
    c->state = S_INIT;
    M.calculate(c); /* calculated parameters are readable in Initialization Mode */
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    if (c->state != S_INIT) return fail(c, "fmi3ExitInitializationMode: not in Initialization Mode");
    if (M.initialize) M.initialize(c);
    M.calculate(c);
    c->state = c->event_mode_used || c->model_exchange ? S_EVENT : S_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    if (c->model_exchange) {
        if (c->state != S_CONT) return fail(c, "fmi3EnterEventMode: not in Continuous-Time Mode");
        c->state = S_EVENT;
        return fmi3OK;
    }
    if (!c->event_mode_used) return fail(c, "fmi3EnterEventMode: the instance was created with eventModeUsed = false");
    if (c->state != S_STEP) return fail(c, "fmi3EnterEventMode: not in Step Mode");
    c->state = S_EVENT;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    Instance3 *c = (Instance3 *)instance;
    if (c->state != S_EVENT) return fail(c, "fmi3UpdateDiscreteStates: not in Event Mode");
    if (c->model_exchange) {
        int need = 0, changed = 0, terminate = 0;
        M.me->event_update(c, &need, &changed, &terminate);
        M.calculate(c);
        *discreteStatesNeedUpdate = need ? fmi3True : fmi3False;
        *terminateSimulation = terminate ? fmi3True : fmi3False;
        *nominalsOfContinuousStatesChanged = fmi3False;
        *valuesOfContinuousStatesChanged = changed ? fmi3True : fmi3False;
        *nextEventTimeDefined = isfinite(c->next_event_time) ? fmi3True : fmi3False;
        *nextEventTime = c->next_event_time;
        return fmi3OK;
    }
    if (c->event_pending) {
        M.update(c);
        c->event_pending = 0;
        M.calculate(c);
    }
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = isfinite(c->next_event_time) ? fmi3True : fmi3False;
    *nextEventTime = c->next_event_time;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    if (c->state != S_EVENT) return fail(c, "fmi3EnterStepMode: not in Event Mode");
    c->state = S_STEP;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance3 *c = (Instance3 *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->time;
    if (c->state != S_STEP) return fail(c, "fmi3DoStep: not in Step Mode");
    if (communicationStepSize <= 0) return fail(c, "fmi3DoStep: step size %g <= 0", communicationStepSize);
    if (fabs(currentCommunicationPoint - c->time) > 1e-9 * (1 + fabs(c->time)))
        return fail(c, "fmi3DoStep: communication point %.17g, but the FMU is at %.17g", currentCommunicationPoint, c->time);
    const int stepped = M.step(c, currentCommunicationPoint, communicationStepSize);
    if (stepped == STEP_FAIL) return fmi3Error;
    if (stepped == STEP_TERMINATE) {
        *terminateSimulation = fmi3True;
        return fmi3OK;
    }
    if (stepped) {
        c->event_pending = 1;
        if (c->event_mode_used) {
            *eventHandlingNeeded = fmi3True;
        } else { /* no Event Mode: the FMU handles its event itself, at the end of the step */
            M.update(c);
            c->event_pending = 0;
        }
    }
    c->time = currentCommunicationPoint + communicationStepSize;
    *lastSuccessfulTime = c->time;
    M.calculate(c);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    c->state = S_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    set_start(c);
    c->time = 0;
    c->state = S_INSTANTIATED;
    return fmi3OK;
}

/* --------------------------------------------------------------------- values */

/* The variable vr as type t, or NULL after logging why not (unknown vr, other type, a set of
 * what cannot be set in this state). */
static const Var3 *lookup(Instance3 *c, fmi3ValueReference vr, Type t, int set, const char *fn) {
    const Var3 *v;
    if ((int)vr >= M.n_vars || !M.vars[vr].name) {
        fail(c, "%s: unknown value reference %u", fn, vr);
        return NULL;
    }
    v = &M.vars[vr];
    if (v->type != t) {
        fail(c, "%s: value reference %u ('%s') has another type", fn, vr, v->name);
        return NULL;
    }
    if (set) {
        int ok = v->causality == C_INPUT
                 || ((v->causality == C_PARAMETER) && (c->state == S_INSTANTIATED || c->state == S_INIT))
                 || (v->causality == C_STRUCTURAL && c->state == S_INSTANTIATED);
        if (!ok) {
            fail(c, "%s: '%s' cannot be set in this state", fn, v->name);
            return NULL;
        }
    }
    return v;
}


#define ACCESSORS(Name, CType, T, FIELD)                                                                                    \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, CType values[],              \
                             size_t nValues) {                                                                              \
        Instance3 *c = (Instance3 *)instance;                                                                               \
        size_t k = 0;                                                                                                       \
        for (size_t i = 0; i < nvr; i++) {                                                                                  \
            size_t n;                                                                                                       \
            if (!lookup(c, vr[i], T, 0, "fmi3Get" #Name)) return fmi3Error;                                                 \
            n = elems3(c, (int)vr[i]);                                                                                      \
            if (k + n > nValues) return fail(c, "fmi3Get" #Name ": nValues %zu is too small", nValues);                  \
            for (size_t j = 0; j < n; j++) values[k++] = (CType)c->v[vr[i]][j].FIELD;                                       \
        }                                                                                                                   \
        return k == nValues ? fmi3OK : fail(c, "fmi3Get" #Name ": nValues %zu, but the variables hold %zu", nValues, k);  \
    }                                                                                                                       \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const CType values[],        \
                             size_t nValues) {                                                                              \
        Instance3 *c = (Instance3 *)instance;                                                                               \
        size_t k = 0;                                                                                                       \
        for (size_t i = 0; i < nvr; i++) {                                                                                  \
            size_t n;                                                                                                       \
            if (!lookup(c, vr[i], T, 1, "fmi3Set" #Name)) return fmi3Error;                                                 \
            n = elems3(c, (int)vr[i]);                                                                                      \
            if (k + n > nValues) return fail(c, "fmi3Set" #Name ": nValues %zu is too small", nValues);                  \
            for (size_t j = 0; j < n; j++) c->v[vr[i]][j].FIELD = values[k++];                                              \
        }                                                                                                                   \
        if (k != nValues) return fail(c, "fmi3Set" #Name ": nValues %zu, but the variables hold %zu", nValues, k);        \
        if (c->state == S_STEP || c->state == S_EVENT || c->state == S_INIT || c->state == S_CONT) M.calculate(c);          \
        return fmi3OK;                                                                                                      \
    }

ACCESSORS(Float32, fmi3Float32, T_FLOAT32, f)
ACCESSORS(Float64, fmi3Float64, T_FLOAT64, f)
ACCESSORS(Int8, fmi3Int8, T_INT8, i)
ACCESSORS(UInt8, fmi3UInt8, T_UINT8, u)
ACCESSORS(Int16, fmi3Int16, T_INT16, i)
ACCESSORS(UInt16, fmi3UInt16, T_UINT16, u)
ACCESSORS(Int32, fmi3Int32, T_INT32, i)
ACCESSORS(UInt32, fmi3UInt32, T_UINT32, u)
ACCESSORS(Int64, fmi3Int64, T_INT64, i)
ACCESSORS(UInt64, fmi3UInt64, T_UINT64, u)
ACCESSORS(Boolean, fmi3Boolean, T_BOOLEAN, b)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[], size_t nValues) {
    Instance3 *c = (Instance3 *)instance;
    if (nvr != nValues) return fail(c, "fmi3GetString: nValues %zu != %zu", nValues, nvr);
    for (size_t i = 0; i < nvr; i++) {
        if (!lookup(c, vr[i], T_STRING, 0, "fmi3GetString")) return fmi3Error;
        values[i] = c->str[vr[i]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nValues) {
    Instance3 *c = (Instance3 *)instance;
    if (nvr != nValues) return fail(c, "fmi3SetString: nValues %zu != %zu", nValues, nvr);
    for (size_t i = 0; i < nvr; i++) {
        if (!lookup(c, vr[i], T_STRING, 1, "fmi3SetString")) return fmi3Error;
        free(c->str[vr[i]]);
        c->str[vr[i]] = copy_string(values[i] ? values[i] : "");
    }
    if (c->state == S_STEP || c->state == S_EVENT || c->state == S_INIT) M.calculate(c);
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    Instance3 *c = (Instance3 *)instance;
    if (nvr != nValues) return fail(c, "fmi3GetBinary: nValues %zu != %zu", nValues, nvr);
    for (size_t i = 0; i < nvr; i++) {
        if (!lookup(c, vr[i], T_BINARY, 0, "fmi3GetBinary")) return fmi3Error;
        values[i] = c->bin[vr[i]];
        valueSizes[i] = c->bin_size[vr[i]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    Instance3 *c = (Instance3 *)instance;
    if (nvr != nValues) return fail(c, "fmi3SetBinary: nValues %zu != %zu", nValues, nvr);
    for (size_t i = 0; i < nvr; i++) {
        if (!lookup(c, vr[i], T_BINARY, 1, "fmi3SetBinary")) return fmi3Error;
        free(c->bin[vr[i]]);
        c->bin[vr[i]] = (unsigned char *)malloc(valueSizes[i] ? valueSizes[i] : 1);
        if (valueSizes[i]) memcpy(c->bin[vr[i]], values[i], valueSizes[i]);
        c->bin_size[vr[i]] = valueSizes[i];
    }
    if (c->state == S_STEP || c->state == S_EVENT || c->state == S_INIT) M.calculate(c);
    return fmi3OK;
}

/* --------------------------------------------------------------------- what these FMUs do not offer */

#define NOT_OFFERED(what) return fail((Instance3 *)instance, "%s is not offered by this FMU", what)

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values; NOT_OFFERED("fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values; NOT_OFFERED("fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n; NOT_OFFERED("fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t e[], fmi3ValueReference ind[],
                                       size_t ei[], fmi3DependencyKind k[], size_t n) {
    (void)dependent; (void)e; (void)ind; (void)ei; (void)k; (void)n; NOT_OFFERED("fmi3GetVariableDependencies");
}
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)s; NOT_OFFERED("fmi3GetFMUState"); }
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) { (void)s; NOT_OFFERED("fmi3SetFMUState"); }
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) { (void)s; NOT_OFFERED("fmi3FreeFMUState"); }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *size) {
    (void)s; (void)size; NOT_OFFERED("fmi3SerializedFMUStateSize");
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte b[], size_t size) {
    (void)s; (void)b; (void)size; NOT_OFFERED("fmi3SerializeFMUState");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t size, fmi3FMUState *s) {
    (void)s; (void)b; (void)size; NOT_OFFERED("fmi3DeserializeFMUState");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[],
                                        size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    NOT_OFFERED("fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[],
                                    size_t nk, const fmi3Float64 seed[], size_t ns, fmi3Float64 sens[], size_t nsens) {
    (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    NOT_OFFERED("fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { NOT_OFFERED("fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { NOT_OFFERED("fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 iv[],
                                  fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)iv; (void)q; NOT_OFFERED("fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[],
                                   fmi3UInt64 r[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)c; (void)r; (void)q; NOT_OFFERED("fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]) {
    (void)vr; (void)n; (void)s; NOT_OFFERED("fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, fmi3UInt64 c[], fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; NOT_OFFERED("fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 iv[]) {
    (void)vr; (void)n; (void)iv; NOT_OFFERED("fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[],
                                   const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; NOT_OFFERED("fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[]) {
    (void)vr; (void)n; (void)s; NOT_OFFERED("fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 c[],
                                const fmi3UInt64 r[]) {
    (void)vr; (void)n; (void)c; (void)r; NOT_OFFERED("fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { NOT_OFFERED("fmi3EvaluateDiscreteStates"); }
#ifndef TEST_FMU_ME3
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { NOT_OFFERED("fmi3EnterContinuousTimeMode"); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSet, fmi3Boolean *enter, fmi3Boolean *term) {
    (void)noSet; (void)enter; (void)term; NOT_OFFERED("fmi3CompletedIntegratorStep");
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)time; NOT_OFFERED("fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    (void)x; (void)n; NOT_OFFERED("fmi3SetContinuousStates");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 d[], size_t n) {
    (void)d; (void)n; NOT_OFFERED("fmi3GetContinuousStateDerivatives");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) {
    (void)z; (void)n; NOT_OFFERED("fmi3GetEventIndicators");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; NOT_OFFERED("fmi3GetContinuousStates");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; NOT_OFFERED("fmi3GetNominalsOfContinuousStates");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) { (void)n; NOT_OFFERED("fmi3GetNumberOfEventIndicators"); }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) { (void)n; NOT_OFFERED("fmi3GetNumberOfContinuousStates"); }
#endif
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t n) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)n; NOT_OFFERED("fmi3GetOutputDerivatives");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime; NOT_OFFERED("fmi3ActivateModelPartition (Scheduled Execution)");
}
