/* The shared FMI 2.0 layer of every acrobot-cosim FMU: Co-Simulation and Model Exchange.
 *
 * One file for all models, in the style of the Modelica Association's Reference-FMUs: the model
 * describes itself through MODEL_INFO (model.h) and this layer does the FMI bookkeeping, the
 * argument checks, the error reporting and a fixed-step RK4 integrator (inputs held constant
 * over the step, as in any fixed-step co-simulation master). Every fmi2DoStep of h splits into
 * n = ceil(h / max_internal_step) equal RK4 sub-steps: the step size, not the count, is what
 * bounds the integration error, so a master may choose a long communication step without
 * silently losing accuracy. As Model Exchange it hands states and derivatives to the
 * importer's solver; the models have no events.
 *
 * Errors never crash and never let NaN spread: non-finite inputs, parameters outside their
 * Modelica min/max and non-finite results return fmi2Error with a log message that names the
 * variable, and the instance then refuses further steps.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* More sub-steps than this in one fmi2DoStep is a mistake (max_internal_step far too small for
 * the communication step: 1e8 RK4 sub-steps of the Acrobot take about half a minute), and
 * the count must fit an int. */
#define MAX_SUBSTEPS 100000000.0
/* h / max_internal_step may exceed an integer by rounding (h = 0.002 arrives as
 * 0.0020000000000000018 when a master computes it as t_next - t); a relative excess below
 * this does not add a sub-step, so h = 2 ms with 0.5 ms gives exactly 4. */
#define SUBSTEP_ROUNDING 1e-9

typedef enum { S_INSTANTIATED, S_INIT, S_STEP, S_TERMINATED, S_ERROR } State;

typedef struct {
    char *name;
    fmi2CallbackFunctions cb;
    fmi2Boolean logging_on;
    State state;                  /* S_STEP: initialized (step mode, or event/continuous-time mode in ME) */
    int model_exchange;
    double time;
    int params_dirty;
    int values_dirty;             /* inputs or states changed since the algebraics were computed */
    double *v;                    /* all Real variables, indexed by value reference */
    double *x0, *k1, *k2, *k3, *k4, *xt;
    const double **arg;           /* CasADi uses arg/res beyond its inputs as scratch space */
    double **res;
    double *w;
    casadi_int_t *iw;
} Instance;

typedef struct {
    double time;
    State state;
    double v[]; /* copy of Instance.v */
} Snapshot;

#define M MODEL_INFO
#define N_REAL (M.n_free + M.n_calc + M.n_x + M.n_u + M.n_z + M.n_x + 1)
#define OFF_CALC (M.n_free)
#define OFF_X (M.n_free + M.n_calc)
#define OFF_U (OFF_X + M.n_x)
#define OFF_Z (OFF_U + M.n_u)
#define OFF_DX (OFF_Z + M.n_z)
#define VR_MAX_STEP (OFF_DX + M.n_x) /* the integrator's parameter, last: see model.h */

/* The message goes out already formatted, with '%' doubled: many masters (fmpy among them)
 * print the logger's message argument without reading variadic arguments. */
static void log_msg(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024], esc[2048];
    size_t i, j = 0;
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (status == fmi2OK && !c->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    for (i = 0; buf[i] && j < sizeof esc - 2; i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = 0;
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, esc);
}

static fmi2Status fail(Instance *c, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_msg(c, fmi2Error, "logStatusError", "%s", buf);
    return fmi2Error;
}

static const char *var_name(fmi2ValueReference vr) { return M.variables[vr].name; }

static int call(Instance *c, casadi_fn f, const double *a0, const double *a1, const double *a2, double *r0) {
    c->arg[0] = a0; c->arg[1] = a1; c->arg[2] = a2;
    c->res[0] = r0;
    return f(c->arg, c->res, c->iw, c->w, 0);
}

/* Calculated parameters follow the free ones; recompute them whenever a free one changed. */
static fmi2Status update_parameters(Instance *c, const char *when) {
    int i;
    for (i = 0; i <= M.n_free; i++) {
        int vr = i < M.n_free ? i : VR_MAX_STEP;
        double p = c->v[vr];
        if (!isfinite(p)) return fail(c, "%s: parameter %s = %g is not finite", when, var_name(vr), p);
        if (p < M.variables[vr].min || p > M.variables[vr].max)
            return fail(c, "%s: parameter %s = %g is outside its range [%g, %g] (Modelica min/max); "
                        "set a physical value", when, var_name(vr), p, M.variables[vr].min, M.variables[vr].max);
    }
    if (M.n_calc && call(c, M.calc_params, c->v, NULL, NULL, c->v + OFF_CALC))
        return fail(c, "%s: evaluating calculated parameters failed", when);
    for (i = OFF_CALC; i < OFF_X; i++) {
        if (!isfinite(c->v[i]) || c->v[i] < M.variables[i].min || c->v[i] > M.variables[i].max)
            return fail(c, "%s: calculated parameter %s = %g is outside its range [%g, %g]", when,
                        var_name(i), c->v[i], M.variables[i].min, M.variables[i].max);
    }
    c->params_dirty = 0;
    return fmi2OK;
}

/* Algebraic variables (outputs such as the momenta and the energy) and the state derivatives,
 * from states and inputs. */
static fmi2Status update_algebraics(Instance *c, const char *when) {
    int i;
    if (call(c, M.alg, c->v + OFF_X, c->v + OFF_U, c->v, c->v + OFF_Z))
        return fail(c, "%s: evaluating the algebraic equations failed", when);
    if (M.n_x && call(c, M.ode, c->v + OFF_X, c->v + OFF_U, c->v, c->v + OFF_DX))
        return fail(c, "%s: evaluating the derivatives failed", when);
    c->values_dirty = 0;
    for (i = OFF_X; i < N_REAL; i++) {
        if (!isfinite(c->v[i]))
            return fail(c, "%s at t = %.9g: %s became %g; the model left its valid region "
                        "(check parameters and inputs)", when, c->time, var_name(i), c->v[i]);
    }
    return fmi2OK;
}

static fmi2Status ode(Instance *c, const double *x, double *dx) {
    if (call(c, M.ode, x, c->v + OFF_U, c->v, dx)) return fail(c, "evaluating the derivatives failed");
    return fmi2OK;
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
    casadi_int_t n_arg = 3, n_res = 1, sz_iw = 0, sz_w = 0, a, r, iw, w;
    int i, nx = M.n_x > 0 ? M.n_x : 1;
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
    {
        const char *n = instanceName ? instanceName : M.model_name;
        c->name = (char *)malloc(strlen(n) + 1);
        if (c->name) memcpy(c->name, n, strlen(n) + 1);
    }
    c->cb = *functions;
    c->logging_on = loggingOn;
    c->model_exchange = fmuType == fmi2ModelExchange;
    for (i = 0; i < 4; i++) {
        M.work[i](&a, &r, &iw, &w);
        if (a > n_arg) n_arg = a;
        if (r > n_res) n_res = r;
        if (iw > sz_iw) sz_iw = iw;
        if (w > sz_w) sz_w = w;
    }
    c->v = (double *)calloc((size_t)N_REAL + 1, sizeof(double));
    c->x0 = (double *)calloc((size_t)nx * 6, sizeof(double));
    c->w = (double *)calloc((size_t)sz_w + 1, sizeof(double));
    c->iw = (casadi_int_t *)calloc((size_t)sz_iw + 1, sizeof(casadi_int_t));
    c->arg = (const double **)calloc((size_t)n_arg, sizeof(double *));
    c->res = (double **)calloc((size_t)n_res, sizeof(double *));
    if (!c->name || !c->v || !c->x0 || !c->w || !c->iw || !c->arg || !c->res) {
        fmi2FreeInstance(c);
        return NULL;
    }
    c->k1 = c->x0 + nx; c->k2 = c->k1 + nx; c->k3 = c->k2 + nx; c->k4 = c->k3 + nx; c->xt = c->k4 + nx;
    memcpy(c->v, M.start, sizeof(double) * (size_t)N_REAL);
    c->params_dirty = 1;
    c->state = S_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return;
    free(c->name); free(c->v); free(c->x0); free(c->w); free(c->iw); free((void *)c->arg); free(c->res);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (c->state != S_INSTANTIATED) return fail(c, "fmi2SetupExperiment is allowed only after fmi2Instantiate");
    c->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (c->state != S_INSTANTIATED) return fail(c, "fmi2EnterInitializationMode called twice");
    c->state = S_INIT;
    return fmi2OK;
}

/* Parameters, initial equations and algebraic variables from the values set so far. Run when
 * initialization mode ends and on every fmi2GetReal inside it, so that a master reading the
 * outputs during initialization (to initialize the components connected to them) sees
 * consistent values, e.g. the plant's momenta. */
static fmi2Status initial_values(Instance *c) {
    int i;
    if (update_parameters(c, "initialization") != fmi2OK) return fmi2Error;
    for (i = OFF_X; i < OFF_Z; i++) {
        if (!isfinite(c->v[i])) return fail(c, "initialization: %s = %g is not finite", var_name(i), c->v[i]);
    }
    if (M.n_x) {
        memcpy(c->xt, c->v + OFF_X, sizeof(double) * (size_t)M.n_x);
        if (call(c, M.init, c->xt, c->v + OFF_U, c->v, c->v + OFF_X))
            return fail(c, "initialization: solving the initial equations failed");
    }
    return update_algebraics(c, "initialization");
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    int i;
    if (!c) return fmi2Error;
    if (c->state != S_INIT) return fail(c, "fmi2ExitInitializationMode called outside initialization mode");
    if (initial_values(c) != fmi2OK) { c->state = S_ERROR; return fmi2Error; }
    if (M.n_x && ode(c, c->v + OFF_X, c->k1) == fmi2OK) {
        for (i = 0; i < M.n_x; i++) {
            if (!isfinite(c->k1[i])) {
                c->state = S_ERROR;
                return fail(c, "initialization: der(%s) = %g is not finite; the parameters make the model "
                            "singular (e.g. a zero inertia)", var_name(OFF_X + i), c->k1[i]);
            }
        }
    }
    c->state = S_STEP;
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
    memcpy(c->v, M.start, sizeof(double) * (size_t)N_REAL);
    c->time = 0;
    c->params_dirty = 1;
    c->state = S_INSTANTIATED;
    return fmi2OK;
}

/* ---------------------------------------------------------------- getters and setters */

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (!c) return fmi2Error;
    if (nvr && (!vr || !value)) return fail(c, "fmi2GetReal: NULL argument");
    if (c->state == S_INIT) {
        if (initial_values(c) != fmi2OK) return fmi2Error;
    } else if (c->state == S_STEP && (c->params_dirty || c->values_dirty)) {
        if ((c->params_dirty && update_parameters(c, "fmi2GetReal") != fmi2OK) ||
            update_algebraics(c, "fmi2GetReal") != fmi2OK) {
            c->state = S_ERROR;
            return fmi2Error;
        }
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi2ValueReference)N_REAL) return fail(c, "fmi2GetReal: unknown value reference %u", vr[i]);
        value[i] = c->v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t i;
    int inputs_changed = 0;
    if (!c) return fmi2Error;
    if (nvr && (!vr || !value)) return fail(c, "fmi2SetReal: NULL argument");
    if (c->state == S_ERROR || c->state == S_TERMINATED) return fail(c, "fmi2SetReal: the instance is in an error or terminated state");
    for (i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= (fmi2ValueReference)N_REAL) return fail(c, "fmi2SetReal: unknown value reference %u", r);
        if (!isfinite(value[i]))
            return fail(c, "fmi2SetReal at t = %.9g: %s = %g is not finite; the value was rejected", c->time,
                        var_name(r), value[i]);
        if ((int)r < OFF_CALC || (int)r == VR_MAX_STEP) {
            c->params_dirty = 1;
        } else if ((int)r < OFF_X) {
            return fail(c, "fmi2SetReal: %s is a calculated parameter; set the parameters it is bound to", var_name(r));
        } else if ((int)r < OFF_U) {
            if (c->state == S_STEP)
                return fail(c, "fmi2SetReal: the state %s can be set only before fmi2ExitInitializationMode", var_name(r));
            if (M.calculated_states[r - OFF_X])
                return fail(c, "fmi2SetReal: %s is computed by initial equations and cannot be set", var_name(r));
        } else if ((int)r < OFF_Z) {
            inputs_changed = 1;
        } else {
            return fail(c, "fmi2SetReal: %s is a calculated variable and cannot be set", var_name(r));
        }
        c->v[r] = value[i];
    }
    /* Outputs with direct feedthrough (e.g. the servo torque) reflect new inputs at the next read. */
    if (inputs_changed) c->values_dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)comp, "fmi2GetInteger: this model has no Integer variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)comp, "fmi2SetInteger: this model has no Integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)comp, "fmi2GetBoolean: this model has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)comp, "fmi2SetBoolean: this model has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)comp, "fmi2GetString: this model has no String variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)comp, "fmi2SetString: this model has no String variables") : fmi2OK;
}

/* ---------------------------------------------------------------- FMU state (for Poincare maps, finite differences) */

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    Snapshot *s;
    if (!c || !FMUstate) return fmi2Error;
    s = (Snapshot *)(*FMUstate ? *FMUstate : malloc(sizeof(Snapshot) + sizeof(double) * (size_t)N_REAL));
    if (!s) return fail(c, "fmi2GetFMUstate: out of memory");
    s->time = c->time; s->state = c->state;
    memcpy(s->v, c->v, sizeof(double) * (size_t)N_REAL);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = (Instance *)comp;
    Snapshot *s = (Snapshot *)FMUstate;
    if (!c || !s) return fmi2Error;
    c->time = s->time; c->state = s->state;
    memcpy(c->v, s->v, sizeof(double) * (size_t)N_REAL);
    c->params_dirty = 0;
    c->values_dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    (void)comp;
    if (FMUstate) { free(*FMUstate); *FMUstate = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    (void)comp; (void)FMUstate;
    *size = sizeof(Snapshot) + sizeof(double) * (size_t)N_REAL;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte data[], size_t size) {
    size_t need = sizeof(Snapshot) + sizeof(double) * (size_t)N_REAL;
    if (size < need) return fail((Instance *)comp, "fmi2SerializeFMUstate: buffer of %zu bytes, need %zu", size, need);
    memcpy(data, FMUstate, need);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte data[], size_t size, fmi2FMUstate *FMUstate) {
    size_t need = sizeof(Snapshot) + sizeof(double) * (size_t)N_REAL;
    if (size != need) return fail((Instance *)comp, "fmi2DeSerializeFMUstate: %zu bytes, expected %zu", size, need);
    *FMUstate = malloc(need);
    if (!*FMUstate) return fail((Instance *)comp, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(*FMUstate, data, need);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return fail((Instance *)comp, "fmi2GetDirectionalDerivative is not provided (providesDirectionalDerivative=false)");
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)comp, "fmi2SetRealInputDerivatives: inputs are held constant over a step (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)comp, "fmi2GetRealOutputDerivatives is not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    double dt, ratio;
    double *x;
    int s, i, substeps, n = M.n_x;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->model_exchange) return fail(c, "fmi2DoStep: this instance is Model Exchange; instantiate it as fmi2CoSimulation");
    if (c->state != S_STEP)
        return fail(c, c->state == S_ERROR ? "fmi2DoStep: the instance failed earlier and cannot step"
                                           : "fmi2DoStep: call fmi2ExitInitializationMode first");
    if (!(h > 0) || !isfinite(h)) return fail(c, "fmi2DoStep: communication step %g must be positive and finite", h);
    if (fabs(t - c->time) > 1e-9 * (1.0 + fabs(t)))
        return fail(c, "fmi2DoStep: currentCommunicationPoint %.12g differs from the FMU time %.12g", t, c->time);
    if (c->params_dirty && update_parameters(c, "fmi2DoStep") != fmi2OK) { c->state = S_ERROR; return fmi2Error; }
    ratio = h / c->v[VR_MAX_STEP];
    if (ratio > MAX_SUBSTEPS)
        return fail(c, "fmi2DoStep: a communication step of %g s with max_internal_step = %g s needs %.3g RK4 "
                    "sub-steps, more than %.0f; raise max_internal_step", h, c->v[VR_MAX_STEP], ceil(ratio), MAX_SUBSTEPS);
    substeps = (int)ceil(ratio * (1.0 - SUBSTEP_ROUNDING));
    if (substeps < 1) substeps = 1;
    x = c->v + OFF_X;
    dt = h / substeps;
    for (s = 0; s < substeps && n; s++) {
        /* classical RK4 with the inputs held */
        if (ode(c, x, c->k1)) goto error;
        for (i = 0; i < n; i++) c->xt[i] = x[i] + 0.5 * dt * c->k1[i];
        if (ode(c, c->xt, c->k2)) goto error;
        for (i = 0; i < n; i++) c->xt[i] = x[i] + 0.5 * dt * c->k2[i];
        if (ode(c, c->xt, c->k3)) goto error;
        for (i = 0; i < n; i++) c->xt[i] = x[i] + dt * c->k3[i];
        if (ode(c, c->xt, c->k4)) goto error;
        for (i = 0; i < n; i++) x[i] += dt / 6.0 * (c->k1[i] + 2.0 * c->k2[i] + 2.0 * c->k3[i] + c->k4[i]);
    }
    c->time = t + h;
    if (update_algebraics(c, "fmi2DoStep") != fmi2OK) goto error;
    return fmi2OK;
error:
    c->state = S_ERROR;
    return fmi2Error;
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
    if (s == fmi2LastSuccessfulTime) { *value = c->time; return fmi2OK; }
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

/* ---------------------------------------------------------------- model exchange (no events) */

static fmi2Status me_ready(Instance *c, const char *fn) {
    if (!c) return fmi2Error;
    if (!c->model_exchange) return fail(c, "%s: this instance is Co-Simulation; instantiate it as fmi2ModelExchange", fn);
    if (c->state != S_STEP) return fail(c, "%s: call fmi2ExitInitializationMode first (state %d)", fn, (int)c->state);
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component comp) { return me_ready((Instance *)comp, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *e) {
    if (me_ready((Instance *)comp, "fmi2NewDiscreteStates") != fmi2OK) return fmi2Error;
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = fmi2False;
    e->nextEventTimeDefined = fmi2False;
    e->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp) { return me_ready((Instance *)comp, "fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (me_ready((Instance *)comp, "fmi2CompletedIntegratorStep") != fmi2OK) return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real t) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (!c->model_exchange) return fail(c, "fmi2SetTime: this instance is Co-Simulation");
    c->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t n) {
    Instance *c = (Instance *)comp;
    size_t i;
    if (me_ready(c, "fmi2SetContinuousStates") != fmi2OK) return fmi2Error;
    if (n != (size_t)M.n_x) return fail(c, "fmi2SetContinuousStates: %zu states given, the model has %d", n, M.n_x);
    for (i = 0; i < n; i++) {
        if (!isfinite(x[i]))
            return fail(c, "fmi2SetContinuousStates at t = %.9g: %s = %g is not finite", c->time, var_name(OFF_X + i), x[i]);
    }
    memcpy(c->v + OFF_X, x, sizeof(double) * n);
    c->values_dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t n) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    if (n != (size_t)M.n_x) return fail(c, "fmi2GetContinuousStates: %zu states asked, the model has %d", n, M.n_x);
    memcpy(x, c->v + OFF_X, sizeof(double) * n);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real dx[], size_t n) {
    Instance *c = (Instance *)comp;
    if (me_ready(c, "fmi2GetDerivatives") != fmi2OK) return fmi2Error;
    if (n != (size_t)M.n_x) return fail(c, "fmi2GetDerivatives: %zu derivatives asked, the model has %d", n, M.n_x);
    if (c->params_dirty || c->values_dirty) {
        if ((c->params_dirty && update_parameters(c, "fmi2GetDerivatives") != fmi2OK) ||
            update_algebraics(c, "fmi2GetDerivatives") != fmi2OK) {
            c->state = S_ERROR;
            return fmi2Error;
        }
    }
    memcpy(dx, c->v + OFF_DX, sizeof(double) * n);
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real e[], size_t n) {
    (void)e;
    return n ? fail((Instance *)comp, "fmi2GetEventIndicators: the model has no event indicators") : fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x[], size_t n) {
    size_t i;
    (void)comp;
    for (i = 0; i < n; i++) x[i] = 1.0;
    return fmi2OK;
}
