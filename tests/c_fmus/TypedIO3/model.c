/* TypedIO3: one variable of every FMI 3.0 type, arrays sized by a structural parameter, a
 * Binary and a String parameter, a time event and a state event, outputs in closed form, and a
 * value read from its resources/ folder. The test of an importer's FMI 3.0 handling.
 *
 * At a communication point t, with scale read from resources/scale.txt at instantiation,
 * ticks the number of time events so far (at period, 2 period, ...) and crossings the number of
 * upward zero crossings of sin(2 pi t) - 0.5 detected so far (a state event, seen at the end of
 * the step it falls in):
 *   y64 = scale gain (u + t)      y32 = k32 t                  (Float64, Float32)
 *   o_<int type> = <its parameter> + ticks (+ i_in for Int32)  (Int8 ... UInt64)
 *   o_bool = flag xor b_in xor (ticks odd)                     o_mode = mode (Enumeration)
 *   w[i] = gain v[i] + i + t  (i = 1..n)      M[r, j] = 10 r + j + t  (r = 1..2, j = 1..n)
 *   label_len = strlen(label)                 blob_sum = sum of the bytes of blob
 * The step ending past fail_at fails (fmi3Error, logged), the one past stop_at asks to terminate
 * (both off by default: negative).
 * n (UInt64, structural parameter, start 3) sizes v, w and M. With Event Mode the events'
 * discrete update happens in fmi3UpdateDiscreteStates, without it at the end of fmi3DoStep:
 * the outputs at a communication point are the same either way.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cs3_layer.h"

enum { TIME, N, GAIN, K32, I8, U8, I16, U16, I32, U32, I64, U64, FLAG, MODE, LABEL, BLOB, U, V, PERIOD, SCALE,
       Y64, Y32, O_I8, O_U8, O_I16, O_U16, O_I32, O_U32, O_I64, O_U64, O_BOOL, O_MODE, W, MAT, LABEL_LEN, BLOB_SUM,
       CROSSINGS, TICKS, I_IN, B_IN, FAIL_AT, STOP_AT, N_VARS };
enum { X_TICKS, X_CROSSINGS, X_NEXT_TICK, X_TIME_EVENT, X_STATE_EVENT };

#define PI 3.14159265358979323846

static const Var3 vars[N_VARS] = {
    [TIME] = {"time", T_FLOAT64, C_INDEPENDENT, 0, NULL, 0, {0}, {0}},
    [N] = {"n", T_UINT64, C_STRUCTURAL, 3, NULL, 0, {0}, {0}},
    [GAIN] = {"gain", T_FLOAT64, C_PARAMETER, 2.0, NULL, 0, {0}, {0}},
    [K32] = {"k32", T_FLOAT32, C_PARAMETER, 0.1, NULL, 0, {0}, {0}},
    [I8] = {"i8", T_INT8, C_PARAMETER, -3, NULL, 0, {0}, {0}},
    [U8] = {"u8", T_UINT8, C_PARAMETER, 200, NULL, 0, {0}, {0}},
    [I16] = {"i16", T_INT16, C_PARAMETER, -30000, NULL, 0, {0}, {0}},
    [U16] = {"u16", T_UINT16, C_PARAMETER, 60000, NULL, 0, {0}, {0}},
    [I32] = {"i32", T_INT32, C_PARAMETER, -2000000000, NULL, 0, {0}, {0}},
    [U32] = {"u32", T_UINT32, C_PARAMETER, 4000000000.0, NULL, 0, {0}, {0}},
    [I64] = {"i64", T_INT64, C_PARAMETER, -9000000000000.0, NULL, 0, {0}, {0}},
    [U64] = {"u64", T_UINT64, C_PARAMETER, 10000000000000.0, NULL, 0, {0}, {0}},
    [FLAG] = {"flag", T_BOOLEAN, C_PARAMETER, 0, NULL, 0, {0}, {0}},
    [MODE] = {"mode", T_INT64, C_PARAMETER, 1, NULL, 0, {0}, {0}},
    [LABEL] = {"label", T_STRING, C_PARAMETER, 0, "hello", 0, {0}, {0}},
    [BLOB] = {"blob", T_BINARY, C_PARAMETER, 0, "0a0b0c", 0, {0}, {0}},
    [U] = {"u", T_FLOAT64, C_INPUT, 0, NULL, 0, {0}, {0}},
    [V] = {"v", T_FLOAT64, C_INPUT, 0, NULL, 1, {0}, {N}},
    [PERIOD] = {"period", T_FLOAT64, C_PARAMETER, 0.25, NULL, 0, {0}, {0}},
    [SCALE] = {"scale", T_FLOAT64, C_CALCULATED, 0, NULL, 0, {0}, {0}},
    [Y64] = {"y64", T_FLOAT64, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [Y32] = {"y32", T_FLOAT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_I8] = {"o_i8", T_INT8, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_U8] = {"o_u8", T_UINT8, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_I16] = {"o_i16", T_INT16, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_U16] = {"o_u16", T_UINT16, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_I32] = {"o_i32", T_INT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_U32] = {"o_u32", T_UINT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_I64] = {"o_i64", T_INT64, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_U64] = {"o_u64", T_UINT64, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_BOOL] = {"o_bool", T_BOOLEAN, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [O_MODE] = {"o_mode", T_INT64, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [W] = {"w", T_FLOAT64, C_OUTPUT, 0, NULL, 1, {0}, {N}},
    [MAT] = {"M", T_FLOAT64, C_OUTPUT, 0, NULL, 2, {2, 0}, {0, N}},
    [LABEL_LEN] = {"label_len", T_INT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [BLOB_SUM] = {"blob_sum", T_UINT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [CROSSINGS] = {"crossings", T_INT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [TICKS] = {"ticks", T_INT32, C_OUTPUT, 0, NULL, 0, {0}, {0}},
    [I_IN] = {"i_in", T_INT32, C_INPUT, 0, NULL, 0, {0}, {0}},
    [B_IN] = {"b_in", T_BOOLEAN, C_INPUT, 0, NULL, 0, {0}, {0}},
    [FAIL_AT] = {"fail_at", T_FLOAT64, C_PARAMETER, -1, NULL, 0, {0}, {0}},
    [STOP_AT] = {"stop_at", T_FLOAT64, C_PARAMETER, -1, NULL, 0, {0}, {0}},
};

static int instantiate(Instance3 *c, const char *resource_path) {
    char path[4096];
    FILE *f;
    if (!resource_path) {
        log3(c, fmi3Error, "no resource path given; scale.txt lives in resources/");
        return 1;
    }
    snprintf(path, sizeof path, "%sscale.txt", resource_path);
    f = fopen(path, "r");
    if (!f || fscanf(f, "%lf", &c->data[0]) != 1) {
        log3(c, fmi3Error, "cannot read %s", path);
        if (f) fclose(f);
        return 1;
    }
    fclose(f);
    return 0;
}

static double z(double t) { return sin(2 * PI * t) - 0.5; }

static void initialize(Instance3 *c) {
    c->x[X_NEXT_TICK] = c->v[PERIOD][0].f;
    c->next_event_time = c->x[X_NEXT_TICK];
}

static void calculate(Instance3 *c) {
    const double t = c->time;
    const int64_t ticks = (int64_t)c->x[X_TICKS];
    const size_t n = (size_t)c->v[N][0].u;
    size_t sum = 0;
    c->v[TIME][0].f = t;
    c->v[SCALE][0].f = c->data[0];
    c->v[Y64][0].f = c->data[0] * c->v[GAIN][0].f * (c->v[U][0].f + t);
    c->v[Y32][0].f = (float)((float)c->v[K32][0].f * (float)t);
    c->v[O_I8][0].i = (int8_t)(c->v[I8][0].i + ticks);
    c->v[O_U8][0].u = (uint8_t)(c->v[U8][0].u + (uint64_t)ticks);
    c->v[O_I16][0].i = (int16_t)(c->v[I16][0].i + ticks);
    c->v[O_U16][0].u = (uint16_t)(c->v[U16][0].u + (uint64_t)ticks);
    c->v[O_I32][0].i = (int32_t)(c->v[I32][0].i + ticks + c->v[I_IN][0].i);
    c->v[O_U32][0].u = (uint32_t)(c->v[U32][0].u + (uint64_t)ticks);
    c->v[O_I64][0].i = c->v[I64][0].i + ticks;
    c->v[O_U64][0].u = c->v[U64][0].u + (uint64_t)ticks;
    c->v[O_BOOL][0].b = (c->v[FLAG][0].b != 0) ^ (c->v[B_IN][0].b != 0) ^ (int)(ticks & 1);
    c->v[O_MODE][0].i = c->v[MODE][0].i;
    for (size_t i = 0; i < n; i++) c->v[W][i].f = c->v[GAIN][0].f * c->v[V][i].f + (double)(i + 1) + t;
    for (size_t r = 0; r < 2; r++)
        for (size_t j = 0; j < n; j++) c->v[MAT][r * n + j].f = 10.0 * (double)(r + 1) + (double)(j + 1) + t;
    c->v[LABEL_LEN][0].i = (int64_t)strlen(c->str[LABEL] ? c->str[LABEL] : "");
    for (size_t i = 0; i < c->bin_size[BLOB]; i++) sum += c->bin[BLOB][i];
    c->v[BLOB_SUM][0].u = sum;
    c->v[CROSSINGS][0].i = (int64_t)c->x[X_CROSSINGS];
    c->v[TICKS][0].i = ticks;
}

static int step(Instance3 *c, double t, double h) {
    const double t1 = t + h;
    if (c->v[FAIL_AT][0].f >= 0 && t1 > c->v[FAIL_AT][0].f + 1e-12) {
        log3(c, fmi3Error, "failing as asked: t = %g > fail_at = %g", t1, c->v[FAIL_AT][0].f);
        return STEP_FAIL;
    }
    if (c->v[STOP_AT][0].f >= 0 && t1 > c->v[STOP_AT][0].f + 1e-12) return STEP_TERMINATE;
    c->x[X_TIME_EVENT] = t1 >= c->x[X_NEXT_TICK] - 1e-12;
    c->x[X_STATE_EVENT] = z(t) < 0 && z(t1) >= 0;
    return c->x[X_TIME_EVENT] || c->x[X_STATE_EVENT];
}

static void update(Instance3 *c) {
    if (c->x[X_TIME_EVENT]) {
        c->x[X_TICKS] += 1;
        c->x[X_NEXT_TICK] += c->v[PERIOD][0].f;
    }
    if (c->x[X_STATE_EVENT]) c->x[X_CROSSINGS] += 1;
    c->x[X_TIME_EVENT] = c->x[X_STATE_EVENT] = 0;
    c->next_event_time = c->x[X_NEXT_TICK];
}

const Model3 MODEL3 = {"{3f1c2b9e-7a41-4e0d-9c55-0e4b7f1d2a63}", N_VARS, vars, instantiate, calculate, step, update, initialize,
                       NULL};
