/* The energy-regulation supervisors (pysim/acrobot/supervisor.py) as a native block
 * (pysim/cosim/native_block.py): _Supervisor.step and its subclasses' crossings, line for line.
 *
 * A supervisor is decisions, not equations: sampled crossings of p_u = 0, |q_u| = pi (oscillation)
 * or q_u = 0 (rotation), interpolated inside the step, and the rule of Sec. IV-A on the
 * interpolated state.  Python's float semantics are kept where C's differ: % is Python's floored
 * modulo (CPython's float_rem), and two crossings in one step are taken in the order of
 * sorted((s, trigger)).  The initial decision stays in Python (reset, with the nominal energy);
 * each later decision is appended to the state's log, which supervisor_c.py reads as events().
 *
 * int supervisor_step(SupState *st, double t, const double *u, double *y): u = (q_u, p_u),
 * y = (I); 0, or SUP_NO_MEMORY when the log cannot grow. */

#include <math.h>
#include <stdint.h>
#include <stdlib.h>

enum { OSCILLATION = 0, ROTATION = 1 };
enum { INJECT = 0, DISSIPATE = 1, STRAIGHT = 2 };             /* the order of MODES in supervisor_c.py */
enum { TRIG_P0 = 0, TRIG_QPI = 1, TRIG_Q0 = 2 };              /* "p_u=0", "|q_u|=pi", "q_u=0": sorted order */
enum { SUP_OK = 0, SUP_NO_MEMORY = 1 };
#define LOG_FIELDS 6 /* t, wrapped q_u, p_u, mode, trigger, value */

typedef struct {
    int32_t kind;
    int32_t mode;
    double delta;
    double target;      /* q_des or p_des */
    double I_mode[3];   /* I of inject, dissipate, straight */
    double I;
    double t, q_raw, q, p; /* the previous sample: time, raw and unwrapped q_u, p_u */
    double *log;        /* LOG_FIELDS doubles per decision since reset; malloc'd here, freed by supervisor_free */
    int64_t n_log;
    int64_t cap_log;
} SupState;

static const double PI = 3.141592653589793;
static const double TWO_PI = 2.0 * 3.141592653589793;

static double py_mod(double vx, double wx) { /* CPython's float_rem */
    double mod = fmod(vx, wx);
    if (mod) {
        if ((wx < 0) != (mod < 0)) mod += wx;
    } else {
        mod = copysign(0.0, wx);
    }
    return mod;
}

static double wrap_angle(double x) { return PI - py_mod(PI - x, TWO_PI); }

static int periodic_crossing(double a, double b, double c, double period) {
    if (b > a) return floor((b - c) / period) > floor((a - c) / period);
    if (b < a) return ceil((a - c) / period) > ceil((b - c) / period);
    return 0;
}

static double level_of(double a, double b, double c, double period) {
    if (b > a) return c + floor((b - c) / period) * period;
    return c + ceil((b - c) / period) * period;
}

static int decide(SupState *st, double t, double q_u, double p_u, double value, int trigger) {
    int mode = STRAIGHT;
    if (value < (1.0 - st->delta) * st->target) {
        mode = INJECT;
    } else if (value > (1.0 + st->delta) * st->target) {
        mode = DISSIPATE;
    }
    st->mode = mode;
    st->I = st->I_mode[mode];
    if (st->n_log == st->cap_log) {
        const int64_t cap = st->cap_log ? 2 * st->cap_log : 64;
        double *grown = realloc(st->log, (size_t)(cap * LOG_FIELDS) * sizeof(double));
        if (!grown) return SUP_NO_MEMORY;
        st->log = grown;
        st->cap_log = cap;
    }
    double *row = st->log + st->n_log * LOG_FIELDS;
    row[0] = t;
    row[1] = wrap_angle(q_u);
    row[2] = p_u;
    row[3] = mode;
    row[4] = trigger;
    row[5] = value;
    st->n_log++;
    return SUP_OK;
}

static double decision_value(const SupState *st, double q, double p, int trigger) {
    if (st->kind == ROTATION) return fabs(p);
    return trigger == TRIG_QPI ? PI : fabs(wrap_angle(q));
}

int supervisor_step(SupState *st, double t, const double *u, double *y) {
    if (t > st->t) {
        const double q_raw = u[0], p1 = u[1];
        const double q1 = st->q + wrap_angle(q_raw - st->q_raw);
        const double q0 = st->q, p0 = st->p, t0 = st->t;
        double s[2];
        int trig[2], n = 0;
        if (st->kind == OSCILLATION) {
            if ((p0 < 0.0 && 0.0 <= p1) || (p0 > 0.0 && 0.0 >= p1)) {
                s[n] = p0 / (p0 - p1);
                trig[n++] = TRIG_P0;
            }
            if (periodic_crossing(q0, q1, PI, TWO_PI)) {
                s[n] = (level_of(q0, q1, PI, TWO_PI) - q0) / (q1 - q0);
                trig[n++] = TRIG_QPI;
            }
            if (n == 2 && s[1] < s[0]) { /* sorted((s, trigger)): by s, then TRIG_P0 before TRIG_QPI */
                const double s0 = s[0];
                s[0] = s[1], s[1] = s0;
                trig[0] = TRIG_QPI, trig[1] = TRIG_P0;
            }
        } else if (periodic_crossing(q0, q1, 0.0, TWO_PI)) {
            s[n] = (level_of(q0, q1, 0.0, TWO_PI) - q0) / (q1 - q0);
            trig[n++] = TRIG_Q0;
        }
        for (int i = 0; i < n; i++) {
            const double qs = q0 + s[i] * (q1 - q0);
            const double ps = p0 + s[i] * (p1 - p0);
            if (decide(st, t0 + s[i] * (t - t0), qs, ps, decision_value(st, qs, ps, trig[i]), trig[i])) return SUP_NO_MEMORY;
        }
        st->t = t, st->q_raw = q_raw, st->q = q1, st->p = p1;
    }
    y[0] = st->I;
    return SUP_OK;
}

void supervisor_free(SupState *st) {
    free(st->log);
    st->log = NULL;
    st->n_log = st->cap_log = 0;
}
