/* BouncingBall1: the FMI 1.0 Model Exchange twin of BouncingBall (same equations, parameters
 * and state, time and step events, FMI 1.0's calls), on cs1_layer.c + me1_layer.c.
 *
 *   der(h) = v, der(v) = -g              (at rest: both 0)
 *   state event   z = h falls through 0: v := -e v, h := 0 (stateValuesChanged); below v_min
 *                 the ball rests. The bounce is counted in a second internal iteration.
 *   time event    at t_kick: v := v + dv (upcomingTimeEvent, from fmiInitialize on)
 *   step event    fmiCompletedIntegratorStep asks for fmiEventUpdate at the first completed
 *                 step after the apex (v went from > 0 to <= 0); apexes counts them
 *
 * Real:    h (0), der(h) (1), v (2), der(v) (3), g (4), e (5), v_min (6), t_kick (7), dv (8)
 * Integer: bounces (0), apexes (1)
 */
#include <math.h>
#include <stddef.h>

#include "cs1_layer.h"

enum { H, DER_H, V, DER_V, G, E, V_MIN, T_KICK, DV };
enum { BOUNCES, APEXES };
enum { PENDING_BOUNCE, KICKED, RESTING, RISING, PENDING_APEX };

static const Causality1 real_causality[] = {OUT1, OUT1, OUT1, OUT1, PAR1, PAR1, PAR1, PAR1, PAR1};
static const Causality1 integer_causality[] = {OUT1, OUT1};
static const double real_start[] = {1.0, 0.0, 0.0, -9.81, 9.81, 0.8, 0.05, 1.7, 3.0};
static const int integer_start[] = {0, 0};
static const int no_boolean[] = {0};
static const char *const no_string[] = {""};
static const int state_vr[] = {H, V};
static const int derivative_vr[] = {DER_H, DER_V};

static void calculate(Instance1 *c) {
    int resting = c->x[RESTING] != 0;
    c->r[DER_H] = resting ? 0.0 : c->r[V];
    c->r[DER_V] = resting ? 0.0 : -c->r[G];
}

static void event_indicators(Instance1 *c, double z[]) { z[0] = c->x[RESTING] ? 1.0 : c->r[H]; }

static void event_update(Instance1 *c, int *need_update, int *values_changed, int *terminate) {
    (void)terminate;
    if (c->x[PENDING_BOUNCE]) { /* the second iteration of a bounce */
        c->x[PENDING_BOUNCE] = 0;
        c->i[BOUNCES] += 1;
    }
    if (c->x[PENDING_APEX]) {
        c->x[PENDING_APEX] = 0;
        c->i[APEXES] += 1;
    }
    if (!c->x[KICKED] && c->time >= c->r[T_KICK]) {
        c->x[KICKED] = 1;
        c->x[RESTING] = 0;
        c->r[V] += c->r[DV];
        c->x[RISING] = c->r[V] > 0;
        *values_changed = 1;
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
        *need_update = 1;
        *values_changed = 1;
    }
    c->next_event_time = c->x[KICKED] ? INFINITY : c->r[T_KICK];
}

static int step_event(Instance1 *c) {
    if (c->x[RISING] && c->r[V] <= 0) {
        c->x[RISING] = 0;
        c->x[PENDING_APEX] = 1;
        return 1;
    }
    return 0;
}

static const MEModel1 ME_MODEL = {2, 1, state_vr, derivative_vr, event_indicators, event_update, step_event};

const Model1 MODEL1 = {"{0c7e2f4a-9b1d-4e63-8a25-d3f6b1c0e947}", 9, 2, 0, 0, real_causality, integer_causality,
                       NULL, NULL, real_start, integer_start, no_boolean, no_string,
                       NULL, NULL, calculate, &ME_MODEL};
