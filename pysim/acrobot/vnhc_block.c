/* The VNHC controller (pysim/acrobot/vnhc.py) as a native block (pysim/cosim/native_block.py).
 *
 * Compiled together with the CasADi-generated law (vnhc_c.py): vnhc_law is the torque law (14)
 * or the setpoint law, generated from the same Python lines the Python controller runs.  What is
 * here is the block's bookkeeping around it, line for line as VNHCController.step: the check of
 * the input I, setpoint mode's one-sample memory of p_u, and the servo range's clamp.
 *
 * Signature of both steps: int step(void *state, double t, const double *u, double *y), with
 * u = (q_u, q_a, dq_u, dq_a, I) and y = (tau or q_a_ref, p_u, h); 0, or an error code that
 * VNHCController.native_error turns into the Python controller's exception. */

#include <math.h>

typedef struct {
    double *w;        /* the generated law's work arrays */
    long long *iw;
    double p_u_prev;  /* setpoint mode: p_u of the previous sample (the MCU's one-sample delay) */
    double t_last;    /* the last sample's time, -inf before the first */
    double p_u_last;  /* p_u of the last sample */
    double limit;     /* the servo's range (q_a_limit) */
} VnhcState;

enum { VNHC_OK = 0, VNHC_I_NOT_FINITE = 1, VNHC_LAW_FAILED = 2 };

int vnhc_law(const double **arg, double **res, long long *iw, double *w, int mem);

int vnhc_torque_step(VnhcState *st, double t, const double *u, double *y) {
    (void)t;
    if (!isfinite(u[4])) return VNHC_I_NOT_FINITE;
    const double *arg[1] = {u};
    double *res[1] = {y};
    return vnhc_law(arg, res, st->iw, st->w, 0) ? VNHC_LAW_FAILED : VNHC_OK;
}

int vnhc_setpoint_step(VnhcState *st, double t, const double *u, double *y) {
    if (!isfinite(u[4])) return VNHC_I_NOT_FINITE;
    /* repeated calls at the same t (the master's initialization passes) keep the memory */
    if (t > st->t_last) {
        if (st->t_last != -INFINITY) st->p_u_prev = st->p_u_last;
        st->t_last = t;
    }
    const double *arg[2] = {u, &st->p_u_prev};
    double *res[1] = {y};
    if (vnhc_law(arg, res, st->iw, st->w, 0)) return VNHC_LAW_FAILED;
    st->p_u_last = y[1];
    if (y[0] > st->limit) {
        y[0] = st->limit;
    } else if (y[0] < -st->limit) {
        y[0] = -st->limit;
    }
    return VNHC_OK;
}
