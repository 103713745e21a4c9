/* The FMI 1.0 Co-Simulation (stand-alone) layer of the hand-written test FMUs, in one file: the
 * model (<Model>/model.c) fills the MODEL1 table and computes; this layer does the rest.
 *
 * FMI 1.0 function names carry the model identifier ("<id>_fmiDoStep"): the build passes it as
 * MODEL_IDENTIFIER. The types and function types come from fmpy's fmi1Functions.h (the Modelica
 * Association's combined FMI 1.0 header); the function declarations, which FMI 1.0's own
 * fmiFunctions.h makes with the prefix macro, are written here. Value references are per type,
 * as in FMI 1.0 and 2.0.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi1Functions.h"

#include "cs1_layer.h"

#define PASTE2(a, b) a##_##b
#define PASTE(a, b) PASTE2(a, b)
#define FMI1(name) PASTE(MODEL_IDENTIFIER, name)
#define EXPORT __attribute__((visibility("default")))

#define M MODEL1

void logf1(Instance1 *c, fmi1Status status, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!c || !c->cb.logger) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c, c->name, status, status > fmi1Warning ? "error" : "info", "%s", buf);
}

static char *copy_string(const char *s) {
    char *r = (char *)malloc(strlen(s) + 1);
    if (r) memcpy(r, s, strlen(s) + 1);
    return r;
}

/* "file:///tmp/x" (or file:/tmp/x, file://localhost/tmp/x) -> "/tmp/x"; spaces are not decoded. */
static const char *uri_path(const char *uri) {
    if (!uri || strncmp(uri, "file:", 5) != 0) return NULL;
    uri += 5;
    if (strncmp(uri, "//localhost/", 12) == 0) return uri + 11;
    if (strncmp(uri, "///", 3) == 0) return uri + 2;
    return uri[0] == '/' && uri[1] != '/' ? uri : NULL;
}

EXPORT const char *FMI1(fmiGetTypesPlatform)(void) { return "standard32"; }
EXPORT const char *FMI1(fmiGetVersion)(void) { return "1.0"; }

Instance1 *instantiate1(fmi1String instanceName, fmi1String fmuGUID, const char *dir, fmi1CallbackFunctions functions) {
    Instance1 *c = (Instance1 *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = functions;
    c->name = copy_string(instanceName ? instanceName : "");
    if (!fmuGUID || strcmp(fmuGUID, M.guid) != 0) {
        logf1(c, fmi1Error, "GUID '%s' does not match the model's '%s'", fmuGUID ? fmuGUID : "(null)", M.guid);
        free(c->name);
        free(c);
        return NULL;
    }
    memcpy(c->r, M.real_start, sizeof(double) * (size_t)M.n_real);
    memcpy(c->i, M.integer_start, sizeof(int) * (size_t)M.n_integer);
    memcpy(c->b, M.boolean_start, sizeof(int) * (size_t)M.n_boolean);
    for (int k = 0; k < M.n_string; k++) c->s[k] = copy_string(M.string_start[k]);
    if (M.instantiate && M.instantiate(c, dir)) {
        logf1(c, fmi1Error, "instantiation failed (FMU folder %s)", dir ? dir : "(none)");
        for (int k = 0; k < M.n_string; k++) free(c->s[k]);
        free(c->name);
        free(c);
        return NULL;
    }
    c->state = S_INSTANTIATED;
    return c;
}

EXPORT fmi1Component FMI1(fmiInstantiateSlave)(fmi1String instanceName, fmi1String fmuGUID, fmi1String fmuLocation,
                                               fmi1String mimeType, fmi1Real timeout, fmi1Boolean visible,
                                               fmi1Boolean interactive, fmi1CallbackFunctions functions,
                                               fmi1Boolean loggingOn) {
    (void)mimeType; (void)timeout; (void)visible; (void)interactive; (void)loggingOn;
    return instantiate1(instanceName, fmuGUID, uri_path(fmuLocation), functions);
}

EXPORT fmi1Status FMI1(fmiInitializeSlave)(fmi1Component comp, fmi1Real tStart, fmi1Boolean StopTimeDefined, fmi1Real tStop) {
    Instance1 *c = (Instance1 *)comp;
    (void)StopTimeDefined; (void)tStop;
    if (c->state != S_INSTANTIATED) return fmi1Error;
    c->time = tStart;
    c->state = S_RUNNING;
    M.calculate(c);
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiDoStep)(fmi1Component comp, fmi1Real t, fmi1Real h, fmi1Boolean newStep) {
    Instance1 *c = (Instance1 *)comp;
    (void)newStep;
    if (c->state != S_RUNNING) {
        logf1(c, fmi1Error, "fmiDoStep before fmiInitializeSlave");
        return fmi1Error;
    }
    if (h <= 0) {
        logf1(c, fmi1Error, "fmiDoStep: step %g <= 0", h);
        return fmi1Error;
    }
    M.step(c, t, h);
    c->time = t + h;
    M.calculate(c);
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiTerminateSlave)(fmi1Component comp) {
    ((Instance1 *)comp)->state = S_TERMINATED;
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiResetSlave)(fmi1Component comp) {
    Instance1 *c = (Instance1 *)comp;
    memcpy(c->r, M.real_start, sizeof(double) * (size_t)M.n_real);
    memcpy(c->i, M.integer_start, sizeof(int) * (size_t)M.n_integer);
    memcpy(c->b, M.boolean_start, sizeof(int) * (size_t)M.n_boolean);
    for (int k = 0; k < M.n_string; k++) {
        free(c->s[k]);
        c->s[k] = copy_string(M.string_start[k]);
    }
    memset(c->x, 0, sizeof c->x);
    c->time = 0;
    c->state = S_INSTANTIATED;
    return fmi1OK;
}

EXPORT void FMI1(fmiFreeSlaveInstance)(fmi1Component comp) {
    Instance1 *c = (Instance1 *)comp;
    if (!c) return;
    for (int k = 0; k < M.n_string; k++) free(c->s[k]);
    free(c->name);
    free(c);
}

EXPORT fmi1Status FMI1(fmiSetDebugLogging)(fmi1Component comp, fmi1Boolean loggingOn) {
    (void)comp; (void)loggingOn;
    return fmi1OK;
}

static int bad_vr(Instance1 *c, fmi1ValueReference vr, int n, const char *fn) {
    if ((int)vr < n) return 0;
    logf1(c, fmi1Error, "%s: unknown value reference %u", fn, vr);
    return 1;
}

/* Parameters only before initialization; inputs always. */
static int not_settable(Instance1 *c, const Causality1 *causality, fmi1ValueReference vr, const char *fn) {
    if (causality[vr] == IN1 || (causality[vr] == PAR1 && c->state == S_INSTANTIATED)) return 0;
    logf1(c, fmi1Error, "%s: value reference %u cannot be set now", fn, vr);
    return 1;
}

#define NUMERIC(Name, CType, arr, n, caus, conv)                                                                           \
    EXPORT fmi1Status FMI1(fmiGet##Name)(fmi1Component comp, const fmi1ValueReference vr[], size_t nvr, CType value[]) {  \
        Instance1 *c = (Instance1 *)comp;                                                                                  \
        for (size_t k = 0; k < nvr; k++) {                                                                                 \
            if (bad_vr(c, vr[k], M.n, "fmiGet" #Name)) return fmi1Error;                                                   \
            value[k] = (CType)c->arr[vr[k]];                                                                               \
        }                                                                                                                  \
        return fmi1OK;                                                                                                     \
    }                                                                                                                      \
    EXPORT fmi1Status FMI1(fmiSet##Name)(fmi1Component comp, const fmi1ValueReference vr[], size_t nvr,                   \
                                         const CType value[]) {                                                            \
        Instance1 *c = (Instance1 *)comp;                                                                                  \
        for (size_t k = 0; k < nvr; k++) {                                                                                 \
            if (bad_vr(c, vr[k], M.n, "fmiSet" #Name) || not_settable(c, M.caus, vr[k], "fmiSet" #Name)) return fmi1Error; \
            c->arr[vr[k]] = conv(value[k]);                                                                                \
        }                                                                                                                  \
        if (c->state == S_RUNNING) M.calculate(c);                                                                         \
        return fmi1OK;                                                                                                     \
    }

#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) != 0)
NUMERIC(Real, fmi1Real, r, n_real, real_causality, AS_IS)
NUMERIC(Integer, fmi1Integer, i, n_integer, integer_causality, AS_IS)
NUMERIC(Boolean, fmi1Boolean, b, n_boolean, boolean_causality, AS_BOOL)

EXPORT fmi1Status FMI1(fmiGetString)(fmi1Component comp, const fmi1ValueReference vr[], size_t nvr, fmi1String value[]) {
    Instance1 *c = (Instance1 *)comp;
    for (size_t k = 0; k < nvr; k++) {
        if (bad_vr(c, vr[k], M.n_string, "fmiGetString")) return fmi1Error;
        value[k] = c->s[vr[k]];
    }
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiSetString)(fmi1Component comp, const fmi1ValueReference vr[], size_t nvr, const fmi1String value[]) {
    Instance1 *c = (Instance1 *)comp;
    for (size_t k = 0; k < nvr; k++) {
        if (bad_vr(c, vr[k], M.n_string, "fmiSetString") || not_settable(c, M.string_causality, vr[k], "fmiSetString"))
            return fmi1Error;
        free(c->s[vr[k]]);
        c->s[vr[k]] = copy_string(value[k] ? value[k] : "");
    }
    if (c->state == S_RUNNING) M.calculate(c);
    return fmi1OK;
}

/* Not offered (input/output derivatives, asynchronous steps): fmpy binds them, so they exist. */
EXPORT fmi1Status FMI1(fmiSetRealInputDerivatives)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                   const fmi1Integer order[], const fmi1Real value[]) {
    (void)c; (void)vr; (void)nvr; (void)order; (void)value;
    return fmi1Error;
}
EXPORT fmi1Status FMI1(fmiGetRealOutputDerivatives)(fmi1Component c, const fmi1ValueReference vr[], size_t nvr,
                                                    const fmi1Integer order[], fmi1Real value[]) {
    (void)c; (void)vr; (void)nvr; (void)order; (void)value;
    return fmi1Error;
}
EXPORT fmi1Status FMI1(fmiCancelStep)(fmi1Component c) { (void)c; return fmi1Error; }
EXPORT fmi1Status FMI1(fmiGetStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Status *value) {
    (void)c; (void)s; *value = fmi1OK; return fmi1Discard;
}
EXPORT fmi1Status FMI1(fmiGetRealStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Real *value) {
    (void)s; *value = ((Instance1 *)c)->time; return s == fmi1LastSuccessfulTime ? fmi1OK : fmi1Discard;
}
EXPORT fmi1Status FMI1(fmiGetIntegerStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Integer *value) {
    (void)c; (void)s; *value = 0; return fmi1Discard;
}
EXPORT fmi1Status FMI1(fmiGetBooleanStatus)(fmi1Component c, const fmi1StatusKind s, fmi1Boolean *value) {
    (void)c; (void)s; *value = fmi1False; return fmi1Discard;
}
EXPORT fmi1Status FMI1(fmiGetStringStatus)(fmi1Component c, const fmi1StatusKind s, fmi1String *value) {
    (void)c; (void)s; *value = ""; return fmi1Discard;
}
