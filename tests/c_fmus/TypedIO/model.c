/* TypedIO: one variable of every FMI 2.0 type and causality, with outputs in closed form, and a
 * value read from its resources/ folder. The test of an importer's type handling.
 *
 * At a communication point t (time), with gain read from resources/gain.txt at instantiate:
 *   f(t)    = k t            (mode "linear")  or  k t^2  (mode "quadratic")
 *   y       = s (gain f(t) + u),  s = -1 if invert else 1     Real output, direct feedthrough
 *   above   = y > threshold                                   Boolean output
 *   counter = offset + sum over the steps so far of (enabled ? increment : 0)
 *             where increment is the value held over each step   Integer output
 *
 * Real:    k (0, parameter, tunable), threshold (1, parameter), gain (2, calculatedParameter),
 *          u (3, input), y (4, output)
 * Integer: offset (0, parameter), increment (1, input), counter (2, output)
 * Boolean: enabled (0, parameter), invert (1, input), above (2, output)
 * String:  mode (0, parameter): "linear" | "quadratic"
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cs_layer.h"

enum { K, THRESHOLD, GAIN, U, Y };
enum { OFFSET, INCREMENT, COUNTER };
enum { ENABLED, INVERT, ABOVE };
enum { MODE };

#define RESOURCE "gain.txt"

static const VarInfo reals[] = {
    {"k", PARAMETER, 1}, {"threshold", PARAMETER, 0}, {"gain", CALCULATED_PARAMETER, 0}, {"u", INPUT, 0}, {"y", OUTPUT, 0},
};
static const VarInfo integers[] = {{"offset", PARAMETER, 0}, {"increment", INPUT, 0}, {"counter", OUTPUT, 0}};
static const VarInfo booleans[] = {{"enabled", PARAMETER, 0}, {"invert", INPUT, 0}, {"above", OUTPUT, 0}};
static const VarInfo strings[] = {{"mode", PARAMETER, 0}};

static const double real_start[] = {1.0, 1.0, 0.0, 0.0, 0.0};
static const int integer_start[] = {0, 1, 0};
static const int boolean_start[] = {1, 0, 0};
static const char *const string_start[] = {"linear"};

static int quadratic(const Instance *c) { return strcmp(c->s[MODE], "quadratic") == 0; }

static int instantiate(Instance *c, const char *resource_dir) {
    char path[4096];
    FILE *f;
    double gain;
    int ok;
    if (!resource_dir) {
        log_error(c, "TypedIO needs its resources folder (" RESOURCE "); the importer gave no file: resource location");
        return 1;
    }
    snprintf(path, sizeof path, "%s/" RESOURCE, resource_dir);
    f = fopen(path, "r");
    if (!f) {
        log_error(c, "TypedIO cannot read %s: %s (the FMU's resources/" RESOURCE " is missing)", path, strerror(errno));
        return 1;
    }
    ok = fscanf(f, "%lf", &gain) == 1 && isfinite(gain);
    fclose(f);
    if (!ok) {
        log_error(c, "TypedIO: %s does not start with a finite number (the gain)", path);
        return 1;
    }
    c->data[0] = gain;
    c->r[GAIN] = gain;
    return 0;
}

static fmi2Status initialize(Instance *c) {
    if (strcmp(c->s[MODE], "linear") != 0 && !quadratic(c)) {
        log_error(c, "TypedIO: mode = \"%s\" is not a mode; modes: \"linear\", \"quadratic\"", c->s[MODE]);
        return fmi2Error;
    }
    return fmi2OK;
}

/* x[0]: the sum of the increments counted so far (exact in a double up to 2^53). */
static fmi2Status step(Instance *c, double t, double h) {
    (void)t; (void)h;
    if (c->b[ENABLED]) c->x[0] += c->i[INCREMENT];
    return fmi2OK;
}

static void calculate(Instance *c) {
    double t = c->time, f = quadratic(c) ? c->r[K] * t * t : c->r[K] * t;
    double y = c->data[0] * f + c->r[U];
    c->r[GAIN] = c->data[0];
    c->r[Y] = c->b[INVERT] ? -y : y;
    c->b[ABOVE] = c->r[Y] > c->r[THRESHOLD];
    c->i[COUNTER] = c->i[OFFSET] + (int)c->x[0];
}

const Model MODEL = {
    "TypedIO", "{d8bb9467-4393-4bb4-9788-16cf3c701c9d}",
    5, 3, 3, 1,
    reals, integers, booleans, strings,
    real_start, integer_start, boolean_start, string_start,
    instantiate, initialize, step, calculate,
    NULL,
};
