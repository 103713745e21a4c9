/* The FMI-version-neutral half of every acrobot-cosim FMU (see core.h): one fixed-step
 * integrator (inputs held constant over the step, as in any fixed-step co-simulation master).
 * For a Runge-Kutta method every communication step of h splits into n = ceil(h /
 * max_internal_step) equal sub-steps, so the step size, not the count, bounds the integration
 * error and a master may choose a long communication step without silently losing accuracy.
 * integrator_order picks the method: 4, the classical RK4 (the default), or 6, Butcher's 7-stage
 * method, which on the Acrobot is ten times as accurate at a 2 ms sub-step as RK4 at 0.5 ms, with
 * 7 evaluations of the derivatives a 2 ms step instead of 16 (benchmarks/bench_accuracy.py); or 0,
 * the default of a model whose derivatives are affine in its states and inputs (everywhere, or
 * between the switches of min, max and abs: fmus/linear_ode.py), the exact step: the solution of
 * its ODE over the step by the matrix exponential, one evaluation of the derivatives and no
 * truncation error, and a step across a switch in exact pieces, the switch located by bisection.
 *
 * Errors never crash and never let NaN spread: non-finite inputs, parameters outside their
 * Modelica min/max and non-finite results are refused with a log message that names the
 * variable, and the instance then refuses further steps.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"

/* The exact step's scratch (Core.scratch): the exponential's four 2 n x 2 n matrices, then states
 * and the switching functions' values. */
#define SCRATCH_X1 (16 * M.n_x * M.n_x)
#define SCRATCH_X0 (SCRATCH_X1 + M.n_x)
#define SCRATCH_XM (SCRATCH_X0 + M.n_x)
#define SCRATCH_SWITCHES (SCRATCH_XM + M.n_x)
#define SCRATCH_SIZE ((size_t)(SCRATCH_SWITCHES + M.n_switch))
/* A step across switches is taken in at most this many exact pieces, else by RK4 sub-steps. */
#define MAX_PIECES 8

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

/* The 1-norm (largest column sum) of the n x m column-major matrix a. */
static double norm1(int n, int m, const double *a) {
    double best = 0;
    int i, j;
    for (j = 0; j < m; j++) {
        double sum = 0;
        for (i = 0; i < n; i++) sum += fabs(a[i + n * j]);
        if (sum > best) best = sum;
    }
    return best;
}

/* What follows from the parameters alone: the derivatives' hoisted terms; and the exact step's
 * matrices, computed from them on demand, are dropped. */
static int update_parameter_terms(Core *c) {
    int i;
    for (i = 0; i < EXACT_CACHE; i++) c->exact[i].used = 0;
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
    for (i = 0; i < 7; i++) {
        if (!M.work[i]) continue;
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
    if (M.lin) {
        const size_t n = (size_t)M.n_x;
        c->exact_memory = (double *)calloc(3 * n * n * EXACT_CACHE, sizeof(double));
        c->piece.a = (double *)calloc(3 * n * n, sizeof(double));
        c->scratch = (double *)calloc(SCRATCH_SIZE, sizeof(double));
        if (!c->exact_memory || !c->piece.a || !c->scratch) { core_close(c); return 1; }
        c->piece.e = c->piece.a + n * n;
        c->piece.psi = c->piece.e + n * n;
        for (i = 0; i < EXACT_CACHE; i++) {
            c->exact[i].a = c->exact_memory + 3 * n * n * (size_t)i;
            c->exact[i].e = c->exact[i].a + n * n;
            c->exact[i].psi = c->exact[i].e + n * n;
        }
    }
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
    free(c->exact_memory); free(c->scratch); free(c->piece.a);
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
    double order = c->v[VR_ORDER];
    if (order == 0.0 && !M.lin)
        return core_fail(c, "%s: integrator_order = 0 (the exact step) needs a model whose derivatives are affine "
                         "in its states and inputs (everywhere, or between the switches of min, max and abs), and "
                         "%s's are not; set 4 (RK4) or 6 (Butcher's 6th-order method)", when, M.model_name);
    for (i = 0; i <= M.n_free + 1; i++) {
        int vr = i < M.n_free ? i : i == M.n_free ? VR_MAX_STEP : VR_ORDER;
        double p = c->v[vr];
        if (!isfinite(p)) return core_fail(c, "%s: parameter %s = %g is not finite", when, var_name(vr), p);
        if (p < M.variables[vr].min || p > M.variables[vr].max)
            return core_fail(c, "%s: parameter %s = %g is outside its range [%g, %g] (Modelica min/max); "
                             "set a physical value", when, var_name(vr), p, M.variables[vr].min, M.variables[vr].max);
    }
    if (order != 4.0 && order != 6.0 && !(order == 0.0 && M.lin))
        return core_fail(c, "%s: integrator_order = %g; set %s4 (RK4) or 6 (Butcher's 6th-order method)", when, order,
                         M.lin ? "0 (the exact step of this model, affine in its states and inputs), " : "");
    if (M.n_calc && call(c, M.calc_params, c->v, NULL, NULL, c->v + OFF_CALC))
        return core_fail(c, "%s: evaluating calculated parameters failed", when);
    for (i = OFF_CALC; i < OFF_X; i++) {
        if (!isfinite(c->v[i]) || c->v[i] < M.variables[i].min || c->v[i] > M.variables[i].max)
            return core_fail(c, "%s: calculated parameter %s = %g is outside its range [%g, %g]", when,
                             var_name(i), c->v[i], M.variables[i].min, M.variables[i].max);
    }
    if (update_parameter_terms(c))
        return core_fail(c, "%s: evaluating the parameter terms of the derivatives failed (or gave a value that is "
                         "not finite: check the parameters)", when);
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

/* r = a b for N x N column-major matrices. */
static void matmul(int N, const double *a, const double *b, double *r) {
    int i, j, l;
    for (j = 0; j < N; j++) {
        for (i = 0; i < N; i++) r[i + N * j] = 0;
        for (l = 0; l < N; l++) {
            const double blj = b[l + N * j];
            for (i = 0; i < N; i++) r[i + N * j] += a[i + N * l] * blj;
        }
    }
}

/* y = a x for the n x n column-major matrix a. */
static void matvec(int n, const double *a, const double *x, double *y) {
    int i, j;
    for (i = 0; i < n; i++) y[i] = 0;
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) y[i] += a[i + n * j] * x[j];
}

/* For a step h: e = e^{A h} and psi = the integral of e^{A s} over [0, h] (n x n each), the blocks
 * of e^{X h} with X = [[A, I], [0, 0]] (Van Loan, 1978), by scaling and squaring its Taylor series:
 * X h / 2^s has 1-norm at most 1/2, the series is summed until a term falls below 2^-60 of the
 * sum (at most 18 terms), and the result is squared s times. */
static void exact_matrices(Core *c, ExactEntry *en) {
    const int n = M.n_x, N = 2 * M.n_x;
    double *x = c->scratch, *r = x + N * N, *term = r + N * N, *tmp = term + N * N;
    const double h = en->h, norm = en->norm > 1 ? en->norm : 1; /* the 1-norm of X */
    int i, j, k, s;
    frexp(norm * h, &s); /* norm h < 2^s */
    s = s + 1 > 0 ? s + 1 : 0;
    for (i = 0; i < N * N; i++) x[i] = r[i] = term[i] = 0;
    for (j = 0; j < n; j++) {
        for (i = 0; i < n; i++) x[i + N * j] = ldexp(en->a[i + n * j] * h, -s);
        x[j + N * (n + j)] = ldexp(h, -s);
    }
    for (i = 0; i < N; i++) r[i + N * i] = term[i + N * i] = 1;
    for (k = 1; k <= 30; k++) {
        matmul(N, term, x, tmp);
        for (i = 0; i < N * N; i++) r[i] += term[i] = tmp[i] / k;
        if (norm1(N, N, term) <= 0x1p-60 * norm1(N, N, r)) break;
    }
    for (k = 0; k < s; k++) {
        matmul(N, r, r, tmp);
        memcpy(r, tmp, sizeof(double) * (size_t)(N * N));
    }
    for (j = 0; j < n; j++)
        for (i = 0; i < n; i++) {
            en->e[i + n * j] = r[i + N * j];
            en->psi[i + n * j] = r[i + N * (n + j)];
        }
}

/* The region of state x (the inputs held): bit i set when switching function i is positive.
 * Returns 1 when one of them is zero (a kink's two branches meet there, and its Jacobian is neither
 * branch's) or not finite. */
static int region_of(Core *c, const double *x, uint64_t *region) {
    double *s = c->scratch + SCRATCH_SWITCHES;
    int i;
    *region = 0;
    if (!M.n_switch) return 0;
    if (call(c, M.switches, x, c->v + OFF_U, c->v, s)) return 1;
    for (i = 0; i < M.n_switch; i++) {
        if (!(s[i] != 0) || !isfinite(s[i])) return 1;
        if (s[i] > 0) *region |= (uint64_t)1 << i;
    }
    return 0;
}

/* en->a = A, the Jacobian of der(x) at x with the inputs held, and en->norm its 1-norm.  Returns 1
 * when the call fails, 2 when A or its norm is not finite. */
static int jacobian(Core *c, const double *x, ExactEntry *en) {
    int i;
    if (call(c, M.lin, x, c->v + OFF_U, c->v, en->a)) return 1;
    for (i = 0; i < M.n_x * M.n_x; i++)
        if (!isfinite(en->a[i])) return 2;
    en->norm = norm1(M.n_x, M.n_x, en->a);
    return isfinite(en->norm) ? 0 : 2;
}

/* The entry for a step of h from x in region: found, or computed into the oldest entry.  Its step
 * is h rounded to 21 bits, hq: a master's t_k - t_{k-1} differs from its nominal step in the last
 * bits, and matrices of its own for every such value would recompute the exponential nearly
 * every step (exact_step applies the remainder).  Where |A (h - hq)| is not small (a stiff model
 * with a long step) the entry is computed for h itself.  NULL: A is not finite (logged). */
static ExactEntry *exact_entry(Core *c, const double *x, double h, uint64_t region) {
    ExactEntry *en;
    double hq;
    uint64_t bits;
    int i;
    memcpy(&bits, &h, sizeof bits); /* h > 0 and finite: round its 52-bit mantissa to 21 bits */
    bits = (bits + ((uint64_t)1 << 30)) & ~(((uint64_t)1 << 31) - 1);
    memcpy(&hq, &bits, sizeof hq);
    for (i = 0; i < EXACT_CACHE; i++) {
        en = &c->exact[i];
        if (en->used && en->region == region && (en->h == hq || en->h == h)) return en;
    }
    en = &c->exact[c->exact_next];
    c->exact_next = (c->exact_next + 1) % EXACT_CACHE;
    en->used = 0;
    switch (jacobian(c, x, en)) {
    case 1:
        core_fail(c, "evaluating the Jacobian of the exact step failed");
        return NULL;
    case 2:
        core_fail(c, "at t = %.9g: the Jacobian of the exact step is not finite (check the parameters)", c->time);
        return NULL;
    }
    en->h = en->norm * fabs(h - hq) > 0.5 ? h : hq;
    en->region = region;
    exact_matrices(c, en);
    en->used = 1;
    return en;
}

/* out = x + psi(t) f for the piece's A (c->piece), its matrices computed for t. */
static void piece_to(Core *c, const double *x, const double *f, double t, double *out) {
    const int n = M.n_x;
    int i;
    c->piece.h = t;
    exact_matrices(c, &c->piece);
    matvec(n, c->piece.psi, f, out);
    for (i = 0; i < n; i++) out[i] += x[i];
}

/* A step of h that leaves its start's region: exact piece by piece.  In each region the first
 * time the trajectory x + psi(t) f is outside it is found by bisection to the last bit of t (a
 * point just past the switch, in the next region), the state moves there, and the next region's A
 * is the Jacobian there.  c->k[0] holds der(x) at x on entry (exact_step's).  Returns as
 * exact_step does; 2, with x unchanged, when a point lands on a switch, the region cannot be
 * told, or the step needs more than MAX_PIECES pieces. */
static int exact_pieces(Core *c, double *x, double h, uint64_t region, const ExactEntry *start) {
    const int n = M.n_x;
    double *f = c->k[0], *x0 = c->scratch + SCRATCH_X0, *xm = c->scratch + SCRATCH_XM;
    double remaining = h, gap;
    uint64_t here;
    int i, piece;
    memcpy(x0, x, sizeof(double) * (size_t)n);
    memcpy(c->piece.a, start->a, sizeof(double) * (size_t)(n * n));
    c->piece.norm = start->norm;
    for (piece = 0; piece < MAX_PIECES; piece++) { /* f: der(x) at x */
        double lo = 0, hi = remaining;
        piece_to(c, x, f, remaining, xm);
        if (!region_of(c, xm, &here) && here == region) {
            memcpy(x, xm, sizeof(double) * (size_t)n);
            return 0;
        }
        for (i = 0; i < 200; i++) { /* the region holds at lo and not at hi */
            const double mid = lo + (hi - lo) / 2;
            if (mid <= lo || mid >= hi) break;
            piece_to(c, x, f, mid, xm);
            if (!region_of(c, xm, &here) && here == region) lo = mid; else hi = mid;
        }
        /* hi lies within a bit or two of the switch, where its function may round to zero: step
         * further into the next region, 4x the bracket at a time (the derivatives are continuous
         * across a kink of min, max or abs, so those few ulps on the old region's A cost nothing) */
        for (i = 0, gap = hi - lo;; i++, gap *= 4) {
            piece_to(c, x, f, hi, xm);
            if (!region_of(c, xm, &here) || hi >= remaining || i == 40) break;
            hi = hi + gap < remaining ? hi + gap : remaining;
        }
        if (region_of(c, xm, &here)) break;
        memcpy(x, xm, sizeof(double) * (size_t)n);
        remaining -= hi;
        if (!(remaining > 0)) return 0; /* the switch was at the step's very end */
        region = here;
        if (jacobian(c, x, &c->piece)) break;
        if (ode(c, x, f)) return 1;
    }
    memcpy(x, x0, sizeof(double) * (size_t)n);
    return 2;
}

/* The exact step of a model affine in its states and inputs (der(x) = A x + B u + c in its region,
 * u held): x(t + h) = x + psi(h) f, f = der(x) at the step's start (the model's own derivatives,
 * so an equilibrium stays exactly where it is).  With the entry's step hq and the remainder
 * d = h - hq (at most 2^-22 h): psi(hq + d) f = psi(hq) f + e^{A hq} psi(d) f, where
 * psi(d) f = d (f + d A f / 2! + (d A)^2 f / 3! + ...) summed to the term below 2^-60 of the sum,
 * so the result depends on h alone, not on the steps before it.
 * A step that ends in another region is taken again piece by piece (exact_pieces); a region left
 * and re-entered within one step goes unseen, as it does between two Runge-Kutta stages.
 * Returns 0 when done, 1 on a failure (logged), 2 when the step cannot be taken exactly (a
 * switching function zero at its start, or more than MAX_PIECES pieces: x is then unchanged). */
static int exact_step(Core *c, double *x, double h) {
    const int n = M.n_x;
    double *f = c->k[0], *w = c->k[1], *term = c->k[2], *next = c->k[3], *y = c->k[4];
    double *x1 = c->scratch + SCRATCH_X1;
    ExactEntry *en;
    uint64_t region, region_end;
    double d;
    int i, k;
    if (region_of(c, x, &region)) return 2;
    if (!(en = exact_entry(c, x, h, region))) return 1;
    d = h - en->h;
    if (ode(c, x, f)) return 1;
    matvec(n, en->psi, f, y);
    if (d != 0) {
        double largest, sum_largest;
        memcpy(term, f, sizeof(double) * (size_t)n);
        memcpy(w, f, sizeof(double) * (size_t)n);
        for (k = 2; k <= 30; k++) { /* term <- d A term / k */
            matvec(n, en->a, term, next);
            largest = sum_largest = 0;
            for (i = 0; i < n; i++) {
                term[i] = next[i] * d / k;
                w[i] += term[i];
                if (fabs(term[i]) > largest) largest = fabs(term[i]);
                if (fabs(w[i]) > sum_largest) sum_largest = fabs(w[i]);
            }
            if (largest <= 0x1p-60 * sum_largest) break;
        }
        for (i = 0; i < n; i++) w[i] *= d;
        matvec(n, en->e, w, next);
        for (i = 0; i < n; i++) y[i] += next[i];
    }
    for (i = 0; i < n; i++) x1[i] = x[i] + y[i];
    if (M.n_switch && (region_of(c, x1, &region_end) || region_end != region)) return exact_pieces(c, x, h, region, en);
    memcpy(x, x1, sizeof(double) * (size_t)n);
    return 0;
}

int core_do_step(Core *c, double t, double h, const char *fn) {
    double dt, ratio, order;
    double *x;
    int s, substeps, n = M.n_x;
    if (c->state != S_STEP)
        return core_fail(c, c->state == S_ERROR ? "%s: the instance failed earlier and cannot step"
                                                : "%s: call %sExitInitializationMode first", fn, c->api);
    if (!(h > 0) || !isfinite(h)) return core_fail(c, "%s: communication step %g must be positive and finite", fn, h);
    if (fabs(t - c->time) > 1e-9 * (1.0 + fabs(t)))
        return core_fail(c, "%s: currentCommunicationPoint %.12g differs from the FMU time %.12g", fn, t, c->time);
    if (c->params_dirty && update_parameters(c, fn)) { c->state = S_ERROR; return 1; }
    x = c->v + OFF_X;
    order = c->v[VR_ORDER];
    if (order == 0.0 && n) {
        int exact = exact_step(c, x, h);
        if (exact == 1) goto error;
        if (exact == 0) {
            c->time = t + h;
            if (update_algebraics(c, fn, 0)) goto error;
            return 0;
        }
        order = 4.0; /* not exact (a switch at zero at the step's start): RK4 sub-steps of max_internal_step */
    }
    ratio = h / c->v[VR_MAX_STEP];
    if (ratio > MAX_SUBSTEPS)
        return core_fail(c, "%s: a communication step of %g s with max_internal_step = %g s needs %.3g "
                         "sub-steps, more than %.0f; raise max_internal_step", fn, h, c->v[VR_MAX_STEP], ceil(ratio), MAX_SUBSTEPS);
    substeps = (int)ceil(ratio * (1.0 - SUBSTEP_ROUNDING));
    if (substeps < 1) substeps = 1;
    dt = h / substeps;
    for (s = 0; s < substeps && n; s++) {
        if (order == 6.0 ? rk6(c, x, dt) : rk4(c, x, dt)) goto error;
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
    update_parameter_terms(c); /* the parameters of the snapshot, already checked when it was taken */
}
