/* The FMI 2.0 Model Exchange functions of the hand-written test FMUs, beside cs_layer.c (which
 * has the common functions and fmi2DoStep): the event/continuous-time state machine, states,
 * derivatives, event indicators, the event iteration and step events. The model's part is its
 * MEModel (me_layer.h). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "me_layer.h"

#define M MODEL
#define ME (*MODEL.me)

static fmi2Status me_fail(Instance *c, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_error(c, "%s", buf);
    return fmi2Error;
}

/* An ME instance after fmi2ExitInitializationMode, in one of the modes the function allows. */
static fmi2Status me_in(Instance *c, const char *fn, int event_ok, int continuous_ok) {
    if (!c) return fmi2Error;
    if (!c->model_exchange) return me_fail(c, "%s: this instance is Co-Simulation", fn);
    if ((c->state == S_EVENT && event_ok) || (c->state == S_CONT && continuous_ok)) return fmi2OK;
    if (c->state == S_EVENT) return me_fail(c, "%s is not allowed in event mode (call fmi2EnterContinuousTimeMode)", fn);
    if (c->state == S_CONT) return me_fail(c, "%s is not allowed in continuous-time mode (call fmi2EnterEventMode)", fn);
    return me_fail(c, "%s: call fmi2ExitInitializationMode first (state %d)", fn, c->state);
}

static fmi2Status check_n(Instance *c, const char *fn, size_t n, int expected, const void *p) {
    if (n != (size_t)expected) return me_fail(c, "%s: %zu values, the model has %d", fn, n, expected);
    if (n && !p) return me_fail(c, "%s: NULL argument", fn);
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (me_in(c, "fmi2EnterEventMode", 1, 1) != fmi2OK) return fmi2Error;
    c->state = S_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info) {
    Instance *c = (Instance *)comp;
    if (me_in(c, "fmi2NewDiscreteStates", 1, 0) != fmi2OK) return fmi2Error;
    if (!info) return me_fail(c, "fmi2NewDiscreteStates: NULL eventInfo");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    ME.event_update(c, info);
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (me_in(c, "fmi2EnterContinuousTimeMode", 1, 0) != fmi2OK) return fmi2Error;
    c->state = S_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    Instance *c = (Instance *)comp;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (me_in(c, "fmi2CompletedIntegratorStep", 0, 1) != fmi2OK) return fmi2Error;
    if (!enterEventMode || !terminateSimulation) return me_fail(c, "fmi2CompletedIntegratorStep: NULL argument");
    *enterEventMode = ME.step_event && ME.step_event(c) ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) {
    Instance *c = (Instance *)comp;
    if (me_in(c, "fmi2SetTime", 1, 1) != fmi2OK) return fmi2Error;
    if (!isfinite(t)) return me_fail(c, "fmi2SetTime: time %g is not finite", t);
    c->time = t;
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t n) {
    Instance *c = (Instance *)comp;
    int k;
    if (me_in(c, "fmi2SetContinuousStates", 0, 1) != fmi2OK) return fmi2Error;
    if (check_n(c, "fmi2SetContinuousStates", n, ME.n_states, x) != fmi2OK) return fmi2Error;
    for (k = 0; k < ME.n_states; k++) {
        if (!isfinite(x[k])) return me_fail(c, "fmi2SetContinuousStates: state %d = %g is not finite", k, x[k]);
        c->r[ME.state_vr[k]] = x[k];
    }
    M.calculate(c);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t n) {
    Instance *c = (Instance *)comp;
    int k;
    if (me_in(c, "fmi2GetContinuousStates", 1, 1) != fmi2OK) return fmi2Error;
    if (check_n(c, "fmi2GetContinuousStates", n, ME.n_states, x) != fmi2OK) return fmi2Error;
    for (k = 0; k < ME.n_states; k++) x[k] = c->r[ME.state_vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t n) {
    Instance *c = (Instance *)comp;
    int k;
    if (me_in(c, "fmi2GetDerivatives", 1, 1) != fmi2OK) return fmi2Error;
    if (check_n(c, "fmi2GetDerivatives", n, ME.n_states, dx) != fmi2OK) return fmi2Error;
    for (k = 0; k < ME.n_states; k++) dx[k] = c->r[ME.derivative_vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real z[], size_t n) {
    Instance *c = (Instance *)comp;
    if (me_in(c, "fmi2GetEventIndicators", 1, 1) != fmi2OK) return fmi2Error;
    if (check_n(c, "fmi2GetEventIndicators", n, ME.n_event_indicators, z) != fmi2OK) return fmi2Error;
    if (n) ME.event_indicators(c, z);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x[], size_t n) {
    Instance *c = (Instance *)comp;
    size_t k;
    if (!c) return fmi2Error;
    if (check_n(c, "fmi2GetNominalsOfContinuousStates", n, ME.n_states, x) != fmi2OK) return fmi2Error;
    for (k = 0; k < n; k++) x[k] = 1.0;
    return fmi2OK;
}
