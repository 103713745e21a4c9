/* Crashy: an FMU that fails on purpose, the way real FMUs fail, for the engine's and the batch
 * runner's crash handling. Below the threshold it is harmless: y = x * time.
 *
 * When x > threshold, the first fmi2DoStep starting at t >= t_fault (1e-9 s slack for a time
 * summed from steps) faults, by mode:
 *   0  abort()                       the process dies by SIGABRT
 *   1  a write through NULL          the process dies by SIGSEGV
 *   2  hangs in fmi2DoStep forever   a sleep loop: no CPU used, killable only from outside
 *   3  returns fmi2Error             with a log message; the process lives
 *
 * Real:    x (0, parameter), threshold (1, parameter), t_fault (2, parameter), y (3, output)
 * Integer: mode (0, parameter)
 */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <time.h>

#include "cs_layer.h"

enum { X, THRESHOLD, T_FAULT, Y };
enum { MODE };
enum { ABORT, SEGFAULT, HANG, ERROR, N_MODES };

static const VarInfo reals[] = {
    {"x", PARAMETER, 0}, {"threshold", PARAMETER, 0}, {"t_fault", PARAMETER, 0}, {"y", OUTPUT, 0},
};
static const VarInfo integers[] = {{"mode", PARAMETER, 0}};
static const double real_start[] = {0.0, 1.0, 0.5, 0.0};
static const int integer_start[] = {ABORT};

/* Read through a volatile pointer so that the compiler cannot see the NULL and replace the
 * write with a trap instruction (GCC does, at -O2, for a literal NULL: SIGILL, not SIGSEGV). */
static int *volatile null_pointer = NULL;

static fmi2Status initialize(Instance *c) {
    if (c->i[MODE] < 0 || c->i[MODE] >= N_MODES) {
        log_error(c, "Crashy: mode = %d is not a mode; modes: 0 abort, 1 SIGSEGV, 2 hang, 3 fmi2Error", c->i[MODE]);
        return fmi2Error;
    }
    return fmi2OK;
}

static fmi2Status step(Instance *c, double t, double h) {
    struct timespec nap = {0, 10000000}; /* 10 ms */
    (void)h;
    if (!(c->r[X] > c->r[THRESHOLD]) || t < c->r[T_FAULT] - 1e-9) return fmi2OK;
    switch (c->i[MODE]) {
    case ABORT:
        abort();
    case SEGFAULT:
        *null_pointer = 1;
        return fmi2OK;
    case HANG:
        for (;;) nanosleep(&nap, NULL);
    default:
        log_error(c, "Crashy: x = %g > threshold = %g at t = %g: failing as asked (mode 3, fmi2Error)", c->r[X],
                  c->r[THRESHOLD], t);
        return fmi2Error;
    }
}

static void calculate(Instance *c) { c->r[Y] = c->r[X] * c->time; }

const Model MODEL = {
    "Crashy", "{5bd72e7a-c9ee-4f06-b7d9-c79b3259f802}",
    4, 1, 0, 0,
    reals, integers, NULL, NULL,
    real_start, integer_start, NULL, NULL,
    NULL, initialize, step, calculate,
    NULL,
};
