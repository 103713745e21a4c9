/* The FMI 1.0 Model Exchange functions of the hand-written test FMUs, beside cs1_layer.c (which
 * has the common functions: getters, setters, logging): instantiation, fmiInitialize with the
 * initial event iteration, states, derivatives, event indicators, fmiEventUpdate and step
 * events. FMI 1.0 has no modes: every call is allowed once initialized. The model's part is its
 * MEModel1 (cs1_layer.h). The FMI 1.0 sibling of me_layer.c. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi1Functions.h"

#include "cs1_layer.h"

#define PASTE2(a, b) a##_##b
#define PASTE(a, b) PASTE2(a, b)
#define FMI1(name) PASTE(MODEL_IDENTIFIER, name)
#define EXPORT __attribute__((visibility("default")))
#define M MODEL1
#define ME (*MODEL1.me)
#define MAX_ITERATIONS 100

static fmi1Status running(Instance1 *c, const char *fn) {
    if (!c) return fmi1Error;
    if (c->state == S_RUNNING) return fmi1OK;
    logf1(c, fmi1Error, "%s: call fmiInitialize first", fn);
    return fmi1Error;
}

static fmi1Status check_n(Instance1 *c, const char *fn, size_t n, int expected, const void *p) {
    if (n == (size_t)expected && (!n || p)) return fmi1OK;
    logf1(c, fmi1Error, "%s: %zu values (the model has %d), or a NULL argument", fn, n, expected);
    return fmi1Error;
}

/* The event iteration to convergence (intermediateResults = false), into eventInfo. */
static fmi1Status event_iteration(Instance1 *c, fmi1EventInfo *info) {
    int changed = 0, terminate = 0, need = 1;
    for (int k = 0; need && k < MAX_ITERATIONS; k++) {
        need = 0;
        ME.event_update(c, &need, &changed, &terminate);
        M.calculate(c);
    }
    info->iterationConverged = need ? fmi1False : fmi1True;
    info->stateValueReferencesChanged = fmi1False;
    info->stateValuesChanged = changed ? fmi1True : fmi1False;
    info->terminateSimulation = terminate ? fmi1True : fmi1False;
    info->upcomingTimeEvent = isfinite(c->next_event_time) ? fmi1True : fmi1False;
    info->nextEventTime = info->upcomingTimeEvent ? c->next_event_time : 0.0;
    return fmi1OK;
}

EXPORT const char *FMI1(fmiGetModelTypesPlatform)(void) { return "standard32"; }

EXPORT fmi1Component FMI1(fmiInstantiateModel)(fmi1String instanceName, fmi1String GUID, fmi1CallbackFunctions functions,
                                               fmi1Boolean loggingOn) {
    Instance1 *c;
    (void)loggingOn;
    c = instantiate1(instanceName, GUID, NULL, functions);
    if (c) c->next_event_time = INFINITY;
    return c;
}

EXPORT void FMI1(fmiFreeModelInstance)(fmi1Component comp) {
    Instance1 *c = (Instance1 *)comp;
    if (!c) return;
    for (int k = 0; k < M.n_string; k++) free(c->s[k]);
    free(c->name);
    free(c);
}

EXPORT fmi1Status FMI1(fmiInitialize)(fmi1Component comp, fmi1Boolean toleranceControlled, fmi1Real relativeTolerance,
                                      fmi1EventInfo *eventInfo) {
    Instance1 *c = (Instance1 *)comp;
    (void)toleranceControlled; (void)relativeTolerance;
    if (!c || c->state != S_INSTANTIATED || !eventInfo) return fmi1Error;
    c->state = S_RUNNING;
    M.calculate(c);
    return event_iteration(c, eventInfo);
}

EXPORT fmi1Status FMI1(fmiEventUpdate)(fmi1Component comp, fmi1Boolean intermediateResults, fmi1EventInfo *eventInfo) {
    Instance1 *c = (Instance1 *)comp;
    (void)intermediateResults;
    if (running(c, "fmiEventUpdate") != fmi1OK || !eventInfo) return fmi1Error;
    return event_iteration(c, eventInfo);
}

EXPORT fmi1Status FMI1(fmiCompletedIntegratorStep)(fmi1Component comp, fmi1Boolean *callEventUpdate) {
    Instance1 *c = (Instance1 *)comp;
    if (running(c, "fmiCompletedIntegratorStep") != fmi1OK || !callEventUpdate) return fmi1Error;
    *callEventUpdate = ME.step_event && ME.step_event(c) ? fmi1True : fmi1False;
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiSetTime)(fmi1Component comp, fmi1Real t) {
    Instance1 *c = (Instance1 *)comp;
    if (!c) return fmi1Error;
    c->time = t;
    if (c->state == S_RUNNING) M.calculate(c);
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiSetContinuousStates)(fmi1Component comp, const fmi1Real x[], size_t nx) {
    Instance1 *c = (Instance1 *)comp;
    if (running(c, "fmiSetContinuousStates") != fmi1OK) return fmi1Error;
    if (check_n(c, "fmiSetContinuousStates", nx, ME.n_states, x) != fmi1OK) return fmi1Error;
    for (int k = 0; k < ME.n_states; k++) {
        if (!isfinite(x[k])) {
            logf1(c, fmi1Error, "fmiSetContinuousStates: state %d = %g is not finite", k, x[k]);
            return fmi1Error;
        }
        c->r[ME.state_vr[k]] = x[k];
    }
    M.calculate(c);
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiGetContinuousStates)(fmi1Component comp, fmi1Real x[], size_t nx) {
    Instance1 *c = (Instance1 *)comp;
    if (running(c, "fmiGetContinuousStates") != fmi1OK) return fmi1Error;
    if (check_n(c, "fmiGetContinuousStates", nx, ME.n_states, x) != fmi1OK) return fmi1Error;
    for (int k = 0; k < ME.n_states; k++) x[k] = c->r[ME.state_vr[k]];
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiGetDerivatives)(fmi1Component comp, fmi1Real dx[], size_t nx) {
    Instance1 *c = (Instance1 *)comp;
    if (running(c, "fmiGetDerivatives") != fmi1OK) return fmi1Error;
    if (check_n(c, "fmiGetDerivatives", nx, ME.n_states, dx) != fmi1OK) return fmi1Error;
    for (int k = 0; k < ME.n_states; k++) dx[k] = c->r[ME.derivative_vr[k]];
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiGetEventIndicators)(fmi1Component comp, fmi1Real z[], size_t ni) {
    Instance1 *c = (Instance1 *)comp;
    if (running(c, "fmiGetEventIndicators") != fmi1OK) return fmi1Error;
    if (check_n(c, "fmiGetEventIndicators", ni, ME.n_event_indicators, z) != fmi1OK) return fmi1Error;
    if (ni) ME.event_indicators(c, z);
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiGetNominalContinuousStates)(fmi1Component comp, fmi1Real x[], size_t nx) {
    Instance1 *c = (Instance1 *)comp;
    if (check_n(c, "fmiGetNominalContinuousStates", nx, ME.n_states, x) != fmi1OK) return fmi1Error;
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiGetStateValueReferences)(fmi1Component comp, fmi1ValueReference vrx[], size_t nx) {
    Instance1 *c = (Instance1 *)comp;
    if (check_n(c, "fmiGetStateValueReferences", nx, ME.n_states, vrx) != fmi1OK) return fmi1Error;
    for (size_t k = 0; k < nx; k++) vrx[k] = (fmi1ValueReference)ME.state_vr[k];
    return fmi1OK;
}

EXPORT fmi1Status FMI1(fmiTerminate)(fmi1Component comp) {
    Instance1 *c = (Instance1 *)comp;
    if (!c) return fmi1Error;
    c->state = S_TERMINATED;
    return fmi1OK;
}
