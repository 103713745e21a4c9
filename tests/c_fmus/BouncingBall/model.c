/* BouncingBall: a Model Exchange FMU with every kind of event an importer must handle.
 *
 *   der(h) = v, der(v) = -g              (at rest: both 0)
 *   state event   z = h falls through 0: v := -e v, h := 0, valuesOfContinuousStatesChanged;
 *                 below v_min the ball rests. The bounce is counted (Integer bounces) in a
 *                 second event iteration (newDiscreteStatesNeeded), so an importer that does
 *                 not iterate misses every count.
 *   time event    at t_kick: v := v + dv (nextEventTime, from initialization on)
 *   step event    fmi2CompletedIntegratorStep asks for event mode at the first completed step
 *                 after the apex (v went from > 0 to <= 0); apexes counts them
 *   terminate     at t_terminate (a time event) the FMU asks to end the simulation
 *   input event   each unit the Integer input kicks rises adds kick_dv to v; as FMI 2.0 says,
 *                 a discrete input is set in event mode only (fmi2SetInteger refuses it in
 *                 continuous-time mode), so an importer must make a change an event
 *
 * Real:    h (0, state, output), der_h (1), v (2, state, output), der_v (3), g (4), e (5),
 *          v_min (6), t_kick (7), dv (8), kick_dv (9), t_terminate (10)  (parameters 4-10)
 * Integer: bounces (0, output), apexes (1, output), kicks (2, input)
 */
#include <math.h>

#include "me_layer.h"

enum { H, DER_H, V, DER_V, G, E, V_MIN, T_KICK, DV, KICK_DV, T_TERMINATE };
enum { BOUNCES, APEXES, KICKS };
enum { PENDING_BOUNCE, KICKED, RESTING, RISING, PENDING_APEX, KICKS_SEEN };

static const VarInfo reals[] = {
    {"h", STATE, 0}, {"der(h)", OUTPUT, 0}, {"v", STATE, 0}, {"der(v)", OUTPUT, 0}, {"g", PARAMETER, 0},
    {"e", PARAMETER, 0}, {"v_min", PARAMETER, 0}, {"t_kick", PARAMETER, 0}, {"dv", PARAMETER, 0},
    {"kick_dv", PARAMETER, 0}, {"t_terminate", PARAMETER, 0},
};
static const VarInfo integers[] = {{"bounces", OUTPUT, 0}, {"apexes", OUTPUT, 0}, {"kicks", DISCRETE_INPUT, 0}};
static const double real_start[] = {1.0, 0.0, 0.0, -9.81, 9.81, 0.8, 0.05, 1.7, 3.0, 1.0, 1e9};
static const int integer_start[] = {0, 0, 0};
static const int state_vr[] = {H, V};
static const int derivative_vr[] = {DER_H, DER_V};

static fmi2Status initialize(Instance *c) {
    if (!(c->r[G] > 0) || !(c->r[E] >= 0 && c->r[E] <= 1) || !(c->r[V_MIN] >= 0)) {
        log_error(c, "BouncingBall: need g > 0, 0 <= e <= 1, v_min >= 0 (g = %g, e = %g, v_min = %g)", c->r[G], c->r[E],
                  c->r[V_MIN]);
        return fmi2Error;
    }
    c->x[RISING] = c->r[V] > 0;
    c->x[KICKS_SEEN] = c->i[KICKS];
    return fmi2OK;
}

static void calculate(Instance *c) {
    int resting = c->x[RESTING] != 0;
    c->r[DER_H] = resting ? 0.0 : c->r[V];
    c->r[DER_V] = resting ? 0.0 : -c->r[G];
}

static void event_indicators(Instance *c, double z[]) { z[0] = c->x[RESTING] ? 1.0 : c->r[H]; }

static void event_update(Instance *c, fmi2EventInfo *info) {
    if (c->x[PENDING_BOUNCE]) { /* the second iteration of a bounce */
        c->x[PENDING_BOUNCE] = 0;
        c->i[BOUNCES] += 1;
    }
    if (c->x[PENDING_APEX]) {
        c->x[PENDING_APEX] = 0;
        c->i[APEXES] += 1;
    }
    if (c->i[KICKS] != c->x[KICKS_SEEN]) { /* an input event */
        c->r[V] += c->r[KICK_DV] * (c->i[KICKS] - c->x[KICKS_SEEN]);
        c->x[KICKS_SEEN] = c->i[KICKS];
        c->x[RESTING] = 0;
        c->x[RISING] = c->r[V] > 0;
        info->valuesOfContinuousStatesChanged = fmi2True;
    }
    if (!c->x[KICKED] && c->time >= c->r[T_KICK]) {
        c->x[KICKED] = 1;
        c->x[RESTING] = 0;
        c->r[V] += c->r[DV];
        c->x[RISING] = c->r[V] > 0;
        info->valuesOfContinuousStatesChanged = fmi2True;
    }
    if (!c->x[RESTING] && c->r[H] <= 0 && c->r[V] < 0) {
        c->r[H] = 0.0;
        c->r[V] = -c->r[E] * c->r[V];
        if (c->r[V] < c->r[V_MIN]) {
            c->r[V] = 0.0;
            c->x[RESTING] = 1;
        }
        c->x[RISING] = c->r[V] > 0;
        c->x[PENDING_BOUNCE] = 1;
        info->newDiscreteStatesNeeded = fmi2True;
        info->valuesOfContinuousStatesChanged = fmi2True;
    }
    if (c->time >= c->r[T_TERMINATE]) info->terminateSimulation = fmi2True;
    info->nextEventTimeDefined = fmi2True;
    info->nextEventTime = c->x[KICKED] || c->r[T_TERMINATE] < c->r[T_KICK] ? c->r[T_TERMINATE] : c->r[T_KICK];
}

static int step_event(Instance *c) {
    if (c->x[RISING] && c->r[V] <= 0) {
        c->x[RISING] = 0;
        c->x[PENDING_APEX] = 1;
        return 1;
    }
    return 0;
}

static const MEModel ME_MODEL = {2, 1, state_vr, derivative_vr, event_indicators, event_update, step_event};

const Model MODEL = {
    "BouncingBall", "{6f3c9d0a-2b7e-4c1f-9a55-0e8d7b1c4a21}",
    11, 3, 0, 0,
    reals, integers, NULL, NULL,
    real_start, integer_start, NULL, NULL,
    NULL, initialize, NULL, calculate,
    &ME_MODEL,
};
