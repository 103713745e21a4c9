/* TypedIO1: every FMI 1.0 type, outputs in closed form, a gain read from resources/gain.txt.
 *
 * At a communication point t, with steps the number of fmiDoStep calls so far:
 *   y = gain (k t + u)          Real output       (k: parameter, u: input)
 *   count = offset + steps      Integer output    (offset: parameter)
 *   above = (y > threshold) xor invert            Boolean output (threshold: parameter, invert: input)
 *   label_len = strlen(label)   Integer output    (label: String parameter)
 * Real: k 0, threshold 1, u 2, y 3, gain 4 (parameter read at instantiation: start ignored)
 * Integer: offset 0, count 1, label_len 2.   Boolean: invert 0, above 1.   String: label 0.
 */
#include <stdio.h>
#include <string.h>

#include "cs1_layer.h"

enum { K, THRESHOLD, U, Y, GAIN };
enum { OFFSET, COUNT, LABEL_LEN };
enum { INVERT, ABOVE };
enum { LABEL };

static const Causality1 real_causality[] = {PAR1, PAR1, IN1, OUT1, OUT1};
static const Causality1 integer_causality[] = {PAR1, OUT1, OUT1};
static const Causality1 boolean_causality[] = {IN1, OUT1};
static const Causality1 string_causality[] = {PAR1};
static const double real_start[] = {1.0, 1.5, 0.0, 0.0, 0.0};
static const int integer_start[] = {0, 0, 0};
static const int boolean_start[] = {0, 0};
static const char *const string_start[] = {"abc"};

static int instantiate(Instance1 *c, const char *fmu_dir) {
    char path[4096];
    FILE *f;
    if (!fmu_dir) return 1;
    snprintf(path, sizeof path, "%s/resources/gain.txt", fmu_dir);
    f = fopen(path, "r");
    if (!f) return 1;
    if (fscanf(f, "%lf", &c->data[0]) != 1) {
        fclose(f);
        return 1;
    }
    fclose(f);
    return 0;
}

static void step(Instance1 *c, double t, double h) {
    (void)t; (void)h;
    c->x[0] += 1;
}

static void calculate(Instance1 *c) {
    c->r[GAIN] = c->data[0];
    c->r[Y] = c->data[0] * (c->r[K] * c->time + c->r[U]);
    c->i[COUNT] = c->i[OFFSET] + (int)c->x[0];
    c->i[LABEL_LEN] = (int)strlen(c->s[LABEL] ? c->s[LABEL] : "");
    c->b[ABOVE] = (c->r[Y] > c->r[THRESHOLD]) ^ (c->b[INVERT] != 0);
}

const Model1 MODEL1 = {"{6b0d5a8e-1f3c-4d2a-9e7b-5c4a3b2d1e0f}", 5, 3, 2, 1, real_causality, integer_causality,
                       boolean_causality, string_causality, real_start, integer_start, boolean_start, string_start,
                       instantiate, step, calculate, NULL};
