/* The FMI 3.0 Model Exchange functions of the hand-written test FMUs, beside cs3_layer.c (built
 * with TEST_FMU_ME3, which leaves these out there): Continuous-Time Mode, states, derivatives,
 * event indicators and step events; the event iteration is cs3_layer.c's fmi3UpdateDiscreteStates,
 * which calls the model's MEModel3 (cs3_layer.h). The FMI 3.0 sibling of me_layer.c. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>

#include "cs3_layer.h"

#define M MODEL3
#define ME (*MODEL3.me)

static fmi3Status me3_fail(Instance3 *c, const char *fn, const char *what) {
    log3(c, fmi3Error, "%s: %s", fn, what);
    return fmi3Error;
}

/* A Model Exchange instance after fmi3ExitInitializationMode, in a mode the function allows. */
static fmi3Status me3_in(Instance3 *c, const char *fn, int event_ok, int continuous_ok) {
    if (!c) return fmi3Error;
    if (!c->model_exchange) return me3_fail(c, fn, "this instance is Co-Simulation");
    if ((c->state == S_EVENT && event_ok) || (c->state == S_CONT && continuous_ok)) return fmi3OK;
    if (c->state == S_EVENT) return me3_fail(c, fn, "not allowed in Event Mode (call fmi3EnterContinuousTimeMode)");
    if (c->state == S_CONT) return me3_fail(c, fn, "not allowed in Continuous-Time Mode (call fmi3EnterEventMode)");
    return me3_fail(c, fn, "call fmi3ExitInitializationMode first");
}

static fmi3Status check_n(Instance3 *c, const char *fn, size_t n, int expected, const void *p) {
    if (n != (size_t)expected) {
        log3(c, fmi3Error, "%s: %zu values, the model has %d", fn, n, expected);
        return fmi3Error;
    }
    return n && !p ? me3_fail(c, fn, "NULL argument") : fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)visible; (void)loggingOn;
    return instantiate3(instanceName, instantiationToken, resourcePath, instanceEnvironment, logMessage, 0, 1);
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    Instance3 *c = (Instance3 *)instance;
    if (me3_in(c, "fmi3EnterContinuousTimeMode", 1, 0) != fmi3OK) return fmi3Error;
    c->state = S_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    Instance3 *c = (Instance3 *)instance;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (me3_in(c, "fmi3CompletedIntegratorStep", 0, 1) != fmi3OK) return fmi3Error;
    if (!enterEventMode || !terminateSimulation) return me3_fail(c, "fmi3CompletedIntegratorStep", "NULL argument");
    *enterEventMode = ME.step_event && ME.step_event(c) ? fmi3True : fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    Instance3 *c = (Instance3 *)instance;
    if (me3_in(c, "fmi3SetTime", 1, 1) != fmi3OK) return fmi3Error;
    if (!isfinite(time)) return me3_fail(c, "fmi3SetTime", "time is not finite");
    c->time = time;
    M.calculate(c);
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    Instance3 *c = (Instance3 *)instance;
    if (me3_in(c, "fmi3SetContinuousStates", 0, 1) != fmi3OK) return fmi3Error;
    if (check_n(c, "fmi3SetContinuousStates", n, ME.n_states, x) != fmi3OK) return fmi3Error;
    for (int k = 0; k < ME.n_states; k++) {
        if (!isfinite(x[k])) return me3_fail(c, "fmi3SetContinuousStates", "a state is not finite");
        c->v[ME.state_vr[k]][0].f = x[k];
    }
    M.calculate(c);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    Instance3 *c = (Instance3 *)instance;
    if (me3_in(c, "fmi3GetContinuousStates", 1, 1) != fmi3OK) return fmi3Error;
    if (check_n(c, "fmi3GetContinuousStates", n, ME.n_states, x) != fmi3OK) return fmi3Error;
    for (int k = 0; k < ME.n_states; k++) x[k] = c->v[ME.state_vr[k]][0].f;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t n) {
    Instance3 *c = (Instance3 *)instance;
    if (me3_in(c, "fmi3GetContinuousStateDerivatives", 1, 1) != fmi3OK) return fmi3Error;
    if (check_n(c, "fmi3GetContinuousStateDerivatives", n, ME.n_states, dx) != fmi3OK) return fmi3Error;
    for (int k = 0; k < ME.n_states; k++) dx[k] = c->v[ME.derivative_vr[k]][0].f;
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) {
    Instance3 *c = (Instance3 *)instance;
    if (me3_in(c, "fmi3GetEventIndicators", 1, 1) != fmi3OK) return fmi3Error;
    if (check_n(c, "fmi3GetEventIndicators", n, ME.n_event_indicators, z) != fmi3OK) return fmi3Error;
    if (n) ME.event_indicators(c, z);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    Instance3 *c = (Instance3 *)instance;
    if (!c) return fmi3Error;
    if (check_n(c, "fmi3GetNominalsOfContinuousStates", n, ME.n_states, x) != fmi3OK) return fmi3Error;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)instance;
    *n = (size_t)ME.n_event_indicators;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)instance;
    *n = (size_t)ME.n_states;
    return fmi3OK;
}
