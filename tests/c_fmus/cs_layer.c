/* The FMI 2.0 layer of the hand-written test FMUs: state machine, argument and causality checks,
 * typed getters and setters, logging, the resource location, Co-Simulation's fmi2DoStep (Model
 * Exchange's functions are in me_layer.c). The model (MODEL, in <Model>/model.c) only
 * computes. See cs_layer.h for why these FMUs exist.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cs_layer.h"

#define M MODEL

/* Formatted here, '%' doubled: importers such as fmpy print the message without formatting. */
static void log_status(Instance *c, fmi2Status status, const char *category, const char *fmt, va_list ap) {
    char buf[1024], esc[2048];
    size_t i, j = 0;
    if (!c || !c->cb.logger) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    for (i = 0; buf[i] && j < sizeof esc - 2; i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = 0;
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, esc);
}

void log_error(Instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_status(c, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

static fmi2Status fail(Instance *c, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    log_status(c, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
    return fmi2Error;
}

static char *copy_string(const char *s) {
    char *r = (char *)malloc(strlen(s) + 1);
    if (r) memcpy(r, s, strlen(s) + 1);
    return r;
}

static int hex(char ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* "file:///tmp/a%20b/resources" (or file:/..., file://localhost/...) -> "/tmp/a b/resources".
 * NULL if the location is not a local file URI. */
static char *uri_to_path(const char *uri) {
    const char *p;
    char *out, *o;
    if (!uri || strncmp(uri, "file:", 5) != 0) return NULL;
    p = uri + 5;
    if (strncmp(p, "//localhost/", 12) == 0) p += 11;
    else if (strncmp(p, "///", 3) == 0) p += 2;
    else if (strncmp(p, "//", 2) == 0) return NULL; /* a remote host */
    out = o = (char *)malloc(strlen(p) + 1);
    if (!out) return NULL;
    while (*p) {
        if (p[0] == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            *o++ = (char)(hex(p[1]) * 16 + hex(p[2]));
            p += 3;
        } else {
            *o++ = *p++;
        }
    }
    *o = 0;
    return out;
}

static void set_starts(Instance *c) {
    int k;
    for (k = 0; k < M.n_real; k++) c->r[k] = M.real_start[k];
    for (k = 0; k < M.n_integer; k++) c->i[k] = M.integer_start[k];
    for (k = 0; k < M.n_boolean; k++) c->b[k] = M.boolean_start[k];
    memset(c->x, 0, sizeof c->x);
    for (k = 0; k < M.n_string; k++) {
        free(c->s[k]);
        c->s[k] = copy_string(M.string_start[k]);
    }
}

/* ---------------------------------------------------------------- common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    Instance *c = (Instance *)comp;
    (void)n; (void)cats;
    if (!c) return fmi2Error;
    c->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    char *resources;
    int failed;
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->model = &M;
    c->cb = *functions;
    c->logging_on = loggingOn;
    c->name = copy_string(instanceName ? instanceName : M.identifier);
    if (!c->name) { free(c); return NULL; }
    if ((fmuType == fmi2CoSimulation && !M.step) || (fmuType == fmi2ModelExchange && !M.me) ||
        (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)) {
        log_error(c, "%s has no %s interface (fmi2Instantiate was asked for type %d)", M.identifier,
                  fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange", (int)fmuType);
        fmi2FreeInstance(c);
        return NULL;
    }
    c->model_exchange = fmuType == fmi2ModelExchange;
    if (!guid || strcmp(guid, M.guid) != 0) {
        log_error(c, "GUID %s does not match this binary's %s", guid ? guid : "(null)", M.guid);
        fmi2FreeInstance(c);
        return NULL;
    }
    set_starts(c);
    resources = uri_to_path(resourceLocation);
    failed = M.instantiate ? M.instantiate(c, resources) : 0;
    free(resources);
    if (failed) {
        fmi2FreeInstance(c);
        return NULL;
    }
    c->state = S_INSTANTIATED;
    M.calculate(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    int k;
    if (!c) return;
    for (k = 0; k < MAX_VARS; k++) free(c->s[k]);
    free(c->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (c->state != S_INSTANTIATED) return fail(c, "fmi2SetupExperiment is allowed only after fmi2Instantiate");
    c->time = startTime;
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->state != S_INSTANTIATED) return fail(c, "fmi2EnterInitializationMode called twice");
    c->state = S_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->state != S_INIT) return fail(c, "fmi2ExitInitializationMode called outside initialization mode");
    if (M.initialize(c) != fmi2OK) {
        c->state = S_ERROR;
        return fmi2Error;
    }
    M.calculate(c);
    c->state = c->model_exchange ? S_EVENT : S_STEP; /* Model Exchange: event mode follows */
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    c->state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    set_starts(c);
    c->time = 0.0;
    c->state = S_INSTANTIATED;
    M.calculate(c);
    return fmi2OK;
}

/* ---------------------------------------------------------------- getters and setters */

static fmi2Status check_vrs(Instance *c, const char *fn, const fmi2ValueReference vr[], size_t nvr, const void *value, int n) {
    size_t k;
    if (!c) return fmi2Error;
    if (nvr && (!vr || !value)) return fail(c, "%s: NULL argument", fn);
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= (fmi2ValueReference)n) return fail(c, "%s: no variable with value reference %u (this type has %d)", fn, vr[k], n);
    }
    return fmi2OK;
}

/* FMI 2.0 Table 2 (p. 19), simplified to this layer's variables: outputs and calculated
 * parameters are never set; fixed parameters only before fmi2ExitInitializationMode. */
static fmi2Status check_settable(Instance *c, const char *fn, const VarInfo *info) {
    if (c->state == S_ERROR || c->state == S_TERMINATED)
        return fail(c, "%s: the instance is in an error or terminated state", fn);
    if (info->causality == OUTPUT || info->causality == CALCULATED_PARAMETER)
        return fail(c, "%s: %s is calculated by the FMU and cannot be set", fn, info->name);
    if (((info->causality == PARAMETER && !info->tunable) || info->causality == STATE) &&
        (c->state == S_STEP || c->state == S_EVENT || c->state == S_CONT))
        return fail(c, "%s: %s is a %s; set it before fmi2ExitInitializationMode", fn, info->name,
                    info->causality == STATE ? "state (its start value)" : "fixed parameter");
    if (info->causality == DISCRETE_INPUT && c->state == S_CONT)
        return fail(c, "%s: %s is a discrete input: set it in event mode (FMI 2.0, 3.2.1), not in continuous-time mode",
                    fn, info->name);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2GetReal", vr, nvr, value, M.n_real) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = c->r[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2GetInteger", vr, nvr, value, M.n_integer) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = c->i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2GetBoolean", vr, nvr, value, M.n_boolean) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = c->b[vr[k]] ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2GetString", vr, nvr, value, M.n_string) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) value[k] = c->s[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2SetReal", vr, nvr, value, M.n_real) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (check_settable(c, "fmi2SetReal", &M.reals[vr[k]]) != fmi2OK) return fmi2Error;
        if (!isfinite(value[k])) return fail(c, "fmi2SetReal: %s = %g is not finite", M.reals[vr[k]].name, value[k]);
        c->r[vr[k]] = value[k];
    }
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2SetInteger", vr, nvr, value, M.n_integer) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (check_settable(c, "fmi2SetInteger", &M.integers[vr[k]]) != fmi2OK) return fmi2Error;
        c->i[vr[k]] = value[k];
    }
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2SetBoolean", vr, nvr, value, M.n_boolean) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        if (check_settable(c, "fmi2SetBoolean", &M.booleans[vr[k]]) != fmi2OK) return fmi2Error;
        c->b[vr[k]] = value[k] != fmi2False;
    }
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (check_vrs(c, "fmi2SetString", vr, nvr, value, M.n_string) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) {
        char *copy;
        if (check_settable(c, "fmi2SetString", &M.strings[vr[k]]) != fmi2OK) return fmi2Error;
        if (!value[k]) return fail(c, "fmi2SetString: %s: NULL string", M.strings[vr[k]].name);
        copy = copy_string(value[k]);
        if (!copy) return fail(c, "fmi2SetString: out of memory");
        free(c->s[vr[k]]);
        c->s[vr[k]] = copy;
    }
    M.calculate(c);
    return fmi2OK;
}

/* ---------------------------------------------------------------- not provided (declared false in the XML) */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    (void)s;
    return fail((Instance *)comp, "fmi2GetFMUstate: not provided (canGetAndSetFMUstate=false)");
}
fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate s) {
    (void)s;
    return fail((Instance *)comp, "fmi2SetFMUstate: not provided (canGetAndSetFMUstate=false)");
}
fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *s) {
    (void)s;
    return fail((Instance *)comp, "fmi2FreeFMUstate: not provided (canGetAndSetFMUstate=false)");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate s, size_t *size) {
    (void)s; (void)size;
    return fail((Instance *)comp, "fmi2SerializedFMUstateSize: not provided (canSerializeFMUstate=false)");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate s, fmi2Byte data[], size_t size) {
    (void)s; (void)data; (void)size;
    return fail((Instance *)comp, "fmi2SerializeFMUstate: not provided (canSerializeFMUstate=false)");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte data[], size_t size, fmi2FMUstate *s) {
    (void)data; (void)size; (void)s;
    return fail((Instance *)comp, "fmi2DeSerializeFMUstate: not provided (canSerializeFMUstate=false)");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]) {
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return fail((Instance *)comp, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)comp, "fmi2SetRealInputDerivatives: not provided (canInterpolateInputs=false)");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)comp, "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->model_exchange) return fail(c, "fmi2DoStep: this instance is Model Exchange");
    if (c->state != S_STEP)
        return fail(c, c->state == S_ERROR ? "fmi2DoStep: the instance failed earlier and cannot step"
                                           : "fmi2DoStep: call fmi2ExitInitializationMode first");
    if (!(h > 0) || !isfinite(h)) return fail(c, "fmi2DoStep: communication step %g must be positive and finite", h);
    if (fabs(t - c->time) > 1e-9 * (1.0 + fabs(t)))
        return fail(c, "fmi2DoStep: currentCommunicationPoint %.12g differs from the FMU time %.12g", t, c->time);
    if (M.step(c, t, h) != fmi2OK) {
        c->state = S_ERROR;
        return fmi2Error;
    }
    c->time = t + h;
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    return fail((Instance *)comp, "fmi2CancelStep: fmi2DoStep is synchronous, there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return fail((Instance *)comp, "fmi2GetStatus: fmi2DoStep is synchronous and never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value) { *value = c->time; return fmi2OK; }
    return fail(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is provided");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return fail((Instance *)comp, "fmi2GetIntegerStatus: no integer status is provided");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    return fail((Instance *)comp, "fmi2GetBooleanStatus: no boolean status is provided");
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return fail((Instance *)comp, "fmi2GetStringStatus: no string status is provided");
}
