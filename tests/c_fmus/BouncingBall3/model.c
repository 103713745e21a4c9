/* BouncingBall3: the FMI 3.0 Model Exchange twin of BouncingBall (same equations, parameters
 * and events, FMI 3.0's calls), on cs3_layer.c + me3_layer.c.
 *
 *   der(h) = v, der(v) = -g              (at rest: both 0)
 *   state event   z = h falls through 0: v := -e v, h := 0, valuesOfContinuousStatesChanged;
 *                 below v_min the ball rests. The bounce is counted (Int32 bounces) in a second
 *                 event iteration (discreteStatesNeedUpdate), so an importer that does not
 *                 iterate misses every count.
 *   time event    at t_kick: v := v + dv (nextEventTime, from initialization on)
 *   step event    fmi3CompletedIntegratorStep asks for Event Mode at the first completed step
 *                 after the apex (v went from > 0 to <= 0); apexes counts them
 *
 * Value references: time 0, h 1, der(h) 2, v 3, der(v) 4, g 5, e 6, v_min 7, t_kick 8, dv 9,
 * bounces 10, apexes 11, z 12 (the event indicator).
 */
#include <math.h>

#include "cs3_layer.h"

enum { TIME, H, DER_H, V, DER_V, G, E, V_MIN, T_KICK, DV, BOUNCES, APEXES, Z, N_VARS };
enum { PENDING_BOUNCE, KICKED, RESTING, RISING, PENDING_APEX };

#define F(vr) c->v[vr][0].f

static const Var3 vars[N_VARS] = {
    [TIME] = {"time", T_FLOAT64, C_INDEPENDENT, 0, NULL, 0, {0}, {0}},
    [H] = {"h", T_FLOAT64, C_OUTPUT, 1.0, NULL, 0, {0}, {0}},
    [DER_H] = {"der(h)", T_FLOAT64, C_CALCULATED, 0, NULL, 0, {0}, {0}},
    [V] = {"v", T_FLOAT64, C_OUTPUT, 0.0, NULL, 0, {0}, {0}},
    [DER_V] = {"der(v)", T_FLOAT64, C_CALCULATED, -9.81, NULL, 0, {0}, {0}},
    [G] = {"g", T_FLOAT64, C_PARAMETER, 9.81, NULL, 0, {0}, {0}},
    [E] = {"e", T_FLOAT64, C_PARAMETER, 0.8, NULL, 0, {0}, {0}},
    [V_MIN] = {"v_min", T_FLOAT64, C_PARAMETER, 0.05, NULL, 0, {0}, {0}},
    [T_KICK] = {"t_kick", T_FLOAT64, C_PARAMETER, 1.7, NULL, 0, {0}, {0}},
    [DV] = {"dv", T_FLOAT64, C_PARAMETER, 3.0, NULL, 0, {0}, {0}},
    [BOUNCES] = {"bounces", T_INT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [APEXES] = {"apexes", T_INT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [Z] = {"z", T_FLOAT64, C_CALCULATED, 1.0, NULL, 0, {0}, {0}},
};
static const int state_vr[] = {H, V};
static const int derivative_vr[] = {DER_H, DER_V};

static void calculate(Instance3 *c) {
    int resting = c->x[RESTING] != 0;
    F(TIME) = c->time;
    F(DER_H) = resting ? 0.0 : F(V);
    F(DER_V) = resting ? 0.0 : -F(G);
    F(Z) = resting ? 1.0 : F(H);
}

static void initialize(Instance3 *c) { c->x[RISING] = F(V) > 0; }

static void event_indicators(Instance3 *c, double z[]) { z[0] = c->x[RESTING] ? 1.0 : F(H); }

static void event_update(Instance3 *c, int *need_update, int *values_changed, int *terminate) {
    (void)terminate;
    if (c->x[PENDING_BOUNCE]) { /* the second iteration of a bounce */
        c->x[PENDING_BOUNCE] = 0;
        c->v[BOUNCES][0].i += 1;
    }
    if (c->x[PENDING_APEX]) {
        c->x[PENDING_APEX] = 0;
        c->v[APEXES][0].i += 1;
    }
    if (!c->x[KICKED] && c->time >= F(T_KICK)) {
        c->x[KICKED] = 1;
        c->x[RESTING] = 0;
        F(V) += F(DV);
        c->x[RISING] = F(V) > 0;
        *values_changed = 1;
    }
    if (!c->x[RESTING] && F(H) <= 0 && F(V) < 0) {
        F(H) = 0.0;
        F(V) = -F(E) * F(V);
        if (F(V) < F(V_MIN)) {
            F(V) = 0.0;
            c->x[RESTING] = 1;
        }
        c->x[RISING] = F(V) > 0;
        c->x[PENDING_BOUNCE] = 1;
        *need_update = 1;
        *values_changed = 1;
    }
    c->next_event_time = c->x[KICKED] ? INFINITY : F(T_KICK);
}

static int step_event(Instance3 *c) {
    if (c->x[RISING] && F(V) <= 0) {
        c->x[RISING] = 0;
        c->x[PENDING_APEX] = 1;
        return 1;
    }
    return 0;
}

static const MEModel3 ME_MODEL = {2, 1, state_vr, derivative_vr, event_indicators, event_update, step_event};

const Model3 MODEL3 = {"{b3a1d6e2-5c4f-4d8a-9e17-2f6c0b8a7d35}", N_VARS, vars, NULL, calculate, NULL, NULL, initialize,
                       &ME_MODEL};
