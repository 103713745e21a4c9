/* The FMI-version-neutral half of every acrobot-cosim FMU (see core.h): one fixed-step
 * Runge-Kutta integrator (inputs held constant over the step, as in any fixed-step co-simulation
 * master), where every communication step of h splits into n = ceil(h / max_internal_step) equal
 * sub-steps, so the step size, not the count, bounds the integration error and a master may
 * choose a long communication step without silently losing accuracy.  integrator_order picks
 * the method: 4, the classical RK4 (the default), or 6, Butcher's 7-stage method, which on the
 * Acrobot is ten times as accurate at a 2 ms sub-step as RK4 at 0.5 ms, with 7 evaluations of the
 * derivatives a 2 ms step instead of 16 (benchmarks/bench_accuracy.py).
 *
 * Errors never crash and never let NaN spread: non-finite inputs, parameters outside their
 * Modelica min/max and non-finite results are refused with a log message that names the
 * variable, and the instance then refuses further steps.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

/* More sub-steps than this in one step is a mistake (max_internal_step far too small for
 * the communication step: 1e8 RK4 sub-steps of the Acrobot take about half a minute), and
 * the count must fit an int. */
#define MAX_SUBSTEPS 100000000.0
/* h / max_internal_step may exceed an integer by rounding (h = 0.002 arrives as
 * 0.0020000000000000018 when a master computes it as t_next - t); a relative excess below
 * this does not add a sub-step, so h = 2 ms with 0.5 ms gives exactly 4. */
#define SUBSTEP_ROUNDING 1e-9

typedef struct {
    double time;
    CoreState state;
    double v[]; /* copy of Core.v */
} Snapshot;

int core_fail(Core *c, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!c) return 1;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (c->emit) c->emit(c, 1, "logStatusError", buf);
    return 1;
}

static const char *var_name(unsigned int vr) { return M.variables[vr].name; }

static int call(Core *c, casadi_fn f, const double *a0, const double *a1, const double *a2, double *r0) {
    c->arg[0] = a0; c->arg[1] = a1; c->arg[2] = a2;
    c->res[0] = r0;
    return f(c->arg, c->res, c->iw, c->w, 0);
}

/* The derivatives at state x: the generated ode reads the hoisted parameter terms as its fourth
 * input (set here each call: the other functions may use arg[3] as scratch). */
static int call_ode(Core *c, const double *x, double *dx) {
    c->arg[0] = x; c->arg[1] = c->v + OFF_U; c->arg[2] = c->v; c->arg[3] = c->pp;
    c->res[0] = dx;
    return M.ode(c->arg, c->res, c->iw, c->w, 0);
}

static int update_hoisted(Core *c) {
    return M.n_pp ? call(c, M.ode_params, c->v, NULL, NULL, c->pp) : 0;
}

int core_open(Core *c, const char *instance_name, const char *api, core_emit_fn emit, int logging_on, int model_exchange) {
    casadi_int_t n_arg = 4, n_res = 1, sz_iw = 0, sz_w = 0, a, r, iw, w;
    int i, nx = M.n_x > 0 ? M.n_x : 1;
    const char *n = instance_name ? instance_name : M.model_name;
    memset(c, 0, sizeof *c);
    c->api = api;
    c->emit = emit;
    c->logging_on = logging_on;
    c->model_exchange = model_exchange;
    c->name = (char *)malloc(strlen(n) + 1);
    if (c->name) memcpy(c->name, n, strlen(n) + 1);
    for (i = 0; i < 5; i++) {
        M.work[i](&a, &r, &iw, &w);
        if (a > n_arg) n_arg = a;
        if (r > n_res) n_res = r;
        if (iw > sz_iw) sz_iw = iw;
        if (w > sz_w) sz_w = w;
    }
    c->v = (double *)calloc((size_t)N_REAL + 1, sizeof(double));
    c->x0 = (double *)calloc((size_t)nx * (RK_MAX_STAGES + 2), sizeof(double));
    c->pp = (double *)calloc((size_t)M.n_pp + 1, sizeof(double));
    c->w = (double *)calloc((size_t)sz_w + 1, sizeof(double));
    c->iw = (casadi_int_t *)calloc((size_t)sz_iw + 1, sizeof(casadi_int_t));
    c->arg = (const double **)calloc((size_t)n_arg, sizeof(double *));
    c->res = (double **)calloc((size_t)n_res, sizeof(double *));
    if (!c->name || !c->v || !c->x0 || !c->pp || !c->w || !c->iw || !c->arg || !c->res) {
        core_close(c);
        return 1;
    }
    for (i = 0; i < RK_MAX_STAGES; i++) c->k[i] = c->x0 + nx * (i + 1);
    c->xt = c->x0 + nx * (RK_MAX_STAGES + 1);
    core_reset(c);
    return 0;
}

void core_close(Core *c) {
    free(c->name); free(c->v); free(c->x0); free(c->pp); free(c->w); free(c->iw); free((void *)c->arg); free(c->res);
    memset(c, 0, sizeof *c);
}

void core_reset(Core *c) {
    memcpy(c->v, M.start, sizeof(double) * (size_t)N_REAL);
    c->time = 0;
    c->params_dirty = 1;
    c->values_dirty = 0;
    c->derivs_dirty = 1;
    c->state = S_INSTANTIATED;
}

/* Calculated parameters follow the free ones; recompute them whenever a free one changed. */
static int update_parameters(Core *c, const char *when) {
    int i;
    for (i = 0; i <= M.n_free + 1; i++) {
        int vr = i < M.n_free ? i : i == M.n_free ? VR_MAX_STEP : VR_ORDER;
        double p = c->v[vr];
        if (!isfinite(p)) return core_fail(c, "%s: parameter %s = %g is not finite", when, var_name(vr), p);
        if (p < M.variables[vr].min || p > M.variables[vr].max)
            return core_fail(c, "%s: parameter %s = %g is outside its range [%g, %g] (Modelica min/max); "
                             "set a physical value", when, var_name(vr), p, M.variables[vr].min, M.variables[vr].max);
    }
    if (c->v[VR_ORDER] != 4.0 && c->v[VR_ORDER] != 6.0)
        return core_fail(c, "%s: integrator_order = %g; set 4 (RK4) or 6 (Butcher's 6th-order method)", when, c->v[VR_ORDER]);
    if (M.n_calc && call(c, M.calc_params, c->v, NULL, NULL, c->v + OFF_CALC))
        return core_fail(c, "%s: evaluating calculated parameters failed", when);
    for (i = OFF_CALC; i < OFF_X; i++) {
        if (!isfinite(c->v[i]) || c->v[i] < M.variables[i].min || c->v[i] > M.variables[i].max)
            return core_fail(c, "%s: calculated parameter %s = %g is outside its range [%g, %g]", when,
                             var_name(i), c->v[i], M.variables[i].min, M.variables[i].max);
    }
    if (update_hoisted(c)) return core_fail(c, "%s: evaluating the parameter terms of the derivatives failed", when);
    c->params_dirty = 0;
    return 0;
}

/* A non-finite variable in v[from, to) is named and refused. */
static int check_finite(Core *c, int from, int to, const char *when) {
    int i;
    for (i = from; i < to; i++) {
        if (!isfinite(c->v[i]))
            return core_fail(c, "%s at t = %.9g: %s became %g; the model left its valid region "
                             "(check parameters and inputs)", when, c->time, var_name(i), c->v[i]);
    }
    return 0;
}

int core_derivatives(Core *c, const char *fn) {
    int failed = 0;
    if (!c->derivs_dirty) return 0;
    if (M.n_x && call_ode(c, c->v + OFF_X, c->v + OFF_DX))
        failed = core_fail(c, "%s: evaluating the derivatives failed", fn);
    else
        failed = check_finite(c, OFF_DX, OFF_DX + M.n_x, fn);
    if (failed) {
        if (c->state == S_STEP) c->state = S_ERROR;
        return 1;
    }
    c->derivs_dirty = 0;
    return 0;
}

/* Algebraic variables (outputs such as the momenta and the energy) from states and inputs; the
 * derivatives too when `derivatives` is set, else on demand (core_derivatives): after a step or a
 * set, only a read of a der(x) variable or Model Exchange needs them. Skipping them saves one model
 * evaluation per step and one per feedthrough read: a 2 ms step of the Acrobot evaluates it 16
 * times, not 17, and a feedthrough FMU read twice a tick saves two. */
static int update_algebraics(Core *c, const char *when, int derivatives) {
    if (call(c, M.alg, c->v + OFF_X, c->v + OFF_U, c->v, c->v + OFF_Z))
        return core_fail(c, "%s: evaluating the algebraic equations failed", when);
    c->values_dirty = 0;
    c->derivs_dirty = 1;
    if (check_finite(c, OFF_X, OFF_DX, when)) return 1;
    return derivatives ? core_derivatives(c, when) : 0;
}

static int ode(Core *c, const double *x, double *dx) {
    if (call_ode(c, x, dx)) return core_fail(c, "evaluating the derivatives failed");
    return 0;
}

/* Parameters, initial equations and algebraic variables from the values set so far. Run when
 * initialization mode ends and on every read inside it, so that a master reading the outputs
 * during initialization (to initialize the components connected to them) sees consistent
 * values, e.g. the plant's momenta. */
int core_initial_values(Core *c) {
    int i;
    if (update_parameters(c, "initialization")) return 1;
    for (i = OFF_X; i < OFF_Z; i++) {
        if (!isfinite(c->v[i])) return core_fail(c, "initialization: %s = %g is not finite", var_name(i), c->v[i]);
    }
    if (M.n_x) {
        memcpy(c->xt, c->v + OFF_X, sizeof(double) * (size_t)M.n_x);
        if (call(c, M.init, c->xt, c->v + OFF_U, c->v, c->v + OFF_X))
            return core_fail(c, "initialization: solving the initial equations failed");
    }
    return update_algebraics(c, "initialization", 1);
}

/* core_initial_values has computed and checked the derivatives (a singular model, e.g. a zero
 * inertia, fails there naming the variable that is not finite). */
int core_exit_initialization(Core *c) {
    if (core_initial_values(c)) { c->state = S_ERROR; return 1; }
    c->state = S_STEP;
    return 0;
}

/* Bring parameters and algebraics up to date after a set; a failure ends the instance. */
int core_refresh(Core *c, const char *fn) {
    if (!c->params_dirty && !c->values_dirty) return 0;
    if ((c->params_dirty && update_parameters(c, fn)) || update_algebraics(c, fn, 0)) {
        c->state = S_ERROR;
        return 1;
    }
    return 0;
}

int core_get(Core *c, const unsigned int vr[], size_t nvr, double value[], const char *fn) {
    size_t i;
    if (nvr && (!vr || !value)) return core_fail(c, "%s: NULL argument", fn);
    if (c->state == S_INIT) {
        if (core_initial_values(c)) return 1;
    } else if (c->state == S_STEP && core_refresh(c, fn)) {
        return 1;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= (unsigned int)N_REAL) return core_fail(c, "%s: unknown value reference %u", fn, vr[i]);
        if (CORE_IS_DERIVATIVE(vr[i]) && core_derivatives(c, fn)) return 1;
        value[i] = c->v[vr[i]];
    }
    return 0;
}

int core_set(Core *c, const unsigned int vr[], size_t nvr, const double value[], const char *fn) {
    size_t i;
    int inputs_changed = 0;
    if (nvr && (!vr || !value)) return core_fail(c, "%s: NULL argument", fn);
    if (c->state == S_ERROR || c->state == S_TERMINATED) return core_fail(c, "%s: the instance is in an error or terminated state", fn);
    for (i = 0; i < nvr; i++) {
        unsigned int r = vr[i];
        if (r >= (unsigned int)N_REAL) return core_fail(c, "%s: unknown value reference %u", fn, r);
        if (!isfinite(value[i]))
            return core_fail(c, "%s at t = %.9g: %s = %g is not finite; the value was rejected", fn, c->time,
                             var_name(r), value[i]);
        if ((int)r < OFF_CALC || (int)r >= VR_MAX_STEP) {
            c->params_dirty = 1;
        } else if ((int)r < OFF_X) {
            return core_fail(c, "%s: %s is a calculated parameter; set the parameters it is bound to", fn, var_name(r));
        } else if ((int)r < OFF_U) {
            if (c->state == S_STEP)
                return core_fail(c, "%s: the state %s can be set only before %sExitInitializationMode", fn, var_name(r), c->api);
            if (M.calculated_states[r - OFF_X])
                return core_fail(c, "%s: %s is computed by initial equations and cannot be set", fn, var_name(r));
        } else if ((int)r < OFF_Z) {
            inputs_changed = 1;
        } else {
            return core_fail(c, "%s: %s is a calculated variable and cannot be set", fn, var_name(r));
        }
        c->v[r] = value[i];
    }
    /* Outputs with direct feedthrough (e.g. the servo torque) reflect new inputs at the next read. */
    if (inputs_changed) c->values_dirty = 1;
    return 0;
}

/* One classical RK4 sub-step of dt with the inputs held. */
static int rk4(Core *c, double *x, double dt) {
    double **k = c->k;
    int i, n = M.n_x;
    if (ode(c, x, k[0])) return 1;
    for (i = 0; i < n; i++) c->xt[i] = x[i] + 0.5 * dt * k[0][i];
    if (ode(c, c->xt, k[1])) return 1;
    for (i = 0; i < n; i++) c->xt[i] = x[i] + 0.5 * dt * k[1][i];
    if (ode(c, c->xt, k[2])) return 1;
    for (i = 0; i < n; i++) c->xt[i] = x[i] + dt * k[2][i];
    if (ode(c, c->xt, k[3])) return 1;
    for (i = 0; i < n; i++) x[i] += dt / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
    return 0;
}

/* One sub-step of dt of Butcher's 7-stage, 6th-order method with the inputs held (J. C. Butcher,
 * "On Runge-Kutta processes of high order", J. Austral. Math. Soc. 4, 1964: the rational
 * coefficients below, zeros left out), written out stage by stage so that each line can be read
 * against the printed tableau (a loop over the tableau cost the same: 0.81 against 0.80 us a Fig. 5
 * step, measured). Each weight is a quotient of constants the compiler folds, so a stage costs
 * products, not divisions (the bench chain at RK6 1.536 against 1.592 us a tick, measured). The
 * order is checked in tests/test_fmu_fidelity.py. */
static int rk6(Core *c, double *x, double dt) {
    double *k0 = c->k[0], *k1 = c->k[1], *k2 = c->k[2], *k3 = c->k[3], *k4 = c->k[4], *k5 = c->k[5], *k6 = c->k[6];
    double *xt = c->xt;
    int i, n = M.n_x;
    if (ode(c, x, k0)) return 1;
    for (i = 0; i < n; i++) xt[i] = x[i] + dt * (1.0 / 3.0 * k0[i]);
    if (ode(c, xt, k1)) return 1;
    for (i = 0; i < n; i++) xt[i] = x[i] + dt * (2.0 / 3.0 * k1[i]);
    if (ode(c, xt, k2)) return 1;
    for (i = 0; i < n; i++) xt[i] = x[i] + dt * (1.0 / 12.0 * k0[i] + 1.0 / 3.0 * k1[i] - 1.0 / 12.0 * k2[i]);
    if (ode(c, xt, k3)) return 1;
    for (i = 0; i < n; i++) xt[i] = x[i] + dt * (-1.0 / 16.0 * k0[i] + 9.0 / 8.0 * k1[i] - 3.0 / 16.0 * k2[i] - 3.0 / 8.0 * k3[i]);
    if (ode(c, xt, k4)) return 1;
    for (i = 0; i < n; i++) xt[i] = x[i] + dt * (9.0 / 8.0 * k1[i] - 3.0 / 8.0 * k2[i] - 3.0 / 4.0 * k3[i] + 0.5 * k4[i]);
    if (ode(c, xt, k5)) return 1;
    for (i = 0; i < n; i++)
        xt[i] = x[i] + dt * (9.0 / 44.0 * k0[i] - 9.0 / 11.0 * k1[i] + 63.0 / 44.0 * k2[i] + 18.0 / 11.0 * k3[i]
                             - 16.0 / 11.0 * k5[i]);
    if (ode(c, xt, k6)) return 1;
    for (i = 0; i < n; i++)
        x[i] += dt * (11.0 / 120.0 * (k0[i] + k6[i]) + 27.0 / 40.0 * (k2[i] + k3[i]) - 4.0 / 15.0 * (k4[i] + k5[i]));
    return 0;
}

int core_do_step(Core *c, double t, double h, const char *fn) {
    double dt, ratio;
    double *x;
    int s, substeps, n = M.n_x;
    if (c->state != S_STEP)
        return core_fail(c, c->state == S_ERROR ? "%s: the instance failed earlier and cannot step"
                                                : "%s: call %sExitInitializationMode first", fn, c->api);
    if (!(h > 0) || !isfinite(h)) return core_fail(c, "%s: communication step %g must be positive and finite", fn, h);
    if (fabs(t - c->time) > 1e-9 * (1.0 + fabs(t)))
        return core_fail(c, "%s: currentCommunicationPoint %.12g differs from the FMU time %.12g", fn, t, c->time);
    if (c->params_dirty && update_parameters(c, fn)) { c->state = S_ERROR; return 1; }
    ratio = h / c->v[VR_MAX_STEP];
    if (ratio > MAX_SUBSTEPS)
        return core_fail(c, "%s: a communication step of %g s with max_internal_step = %g s needs %.3g "
                         "sub-steps, more than %.0f; raise max_internal_step", fn, h, c->v[VR_MAX_STEP], ceil(ratio), MAX_SUBSTEPS);
    substeps = (int)ceil(ratio * (1.0 - SUBSTEP_ROUNDING));
    if (substeps < 1) substeps = 1;
    x = c->v + OFF_X;
    dt = h / substeps;
    for (s = 0; s < substeps && n; s++) {
        if (c->v[VR_ORDER] == 6.0 ? rk6(c, x, dt) : rk4(c, x, dt)) goto error;
    }
    c->time = t + h;
    if (update_algebraics(c, fn, 0)) goto error;
    return 0;
error:
    c->state = S_ERROR;
    return 1;
}

int core_set_states(Core *c, const double x[], size_t n, const char *fn) {
    size_t i;
    if (n != (size_t)M.n_x) return core_fail(c, "%s: %zu states given, the model has %d", fn, n, M.n_x);
    if (n && !x) return core_fail(c, "%s: NULL argument", fn);
    for (i = 0; i < n; i++) {
        if (!isfinite(x[i]))
            return core_fail(c, "%s at t = %.9g: %s = %g is not finite", fn, c->time, var_name(OFF_X + (unsigned int)i), x[i]);
    }
    memcpy(c->v + OFF_X, x, sizeof(double) * n);
    c->values_dirty = 1;
    return 0;
}

int core_get_states(Core *c, double x[], size_t n, const char *fn) {
    if (n != (size_t)M.n_x) return core_fail(c, "%s: %zu states asked, the model has %d", fn, n, M.n_x);
    if (n && !x) return core_fail(c, "%s: NULL argument", fn);
    memcpy(x, c->v + OFF_X, sizeof(double) * n);
    return 0;
}

int core_get_derivatives(Core *c, double dx[], size_t n, const char *fn) {
    if (n != (size_t)M.n_x) return core_fail(c, "%s: %zu derivatives asked, the model has %d", fn, n, M.n_x);
    if (n && !dx) return core_fail(c, "%s: NULL argument", fn);
    if (c->state == S_INIT) {
        if (core_initial_values(c)) return 1;
    } else if (core_refresh(c, fn) || core_derivatives(c, fn)) {
        return 1;
    }
    memcpy(dx, c->v + OFF_DX, sizeof(double) * n);
    return 0;
}

size_t core_snapshot_size(void) { return sizeof(Snapshot) + sizeof(double) * (size_t)N_REAL; }

void core_snapshot_save(const Core *c, void *snapshot) {
    Snapshot *s = (Snapshot *)snapshot;
    s->time = c->time; s->state = c->state;
    memcpy(s->v, c->v, sizeof(double) * (size_t)N_REAL);
}

void core_snapshot_restore(Core *c, const void *snapshot) {
    const Snapshot *s = (const Snapshot *)snapshot;
    c->time = s->time; c->state = s->state;
    memcpy(c->v, s->v, sizeof(double) * (size_t)N_REAL);
    c->params_dirty = 0;
    c->values_dirty = 1;
    update_hoisted(c); /* the parameters of the snapshot, already checked when it was taken */
}
