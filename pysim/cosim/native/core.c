/* The native stepping core of pysim.cosim.master: the per-tick FMU work of every FMU component
 * in one C call, with the master's semantics (see master.py) unchanged.
 *
 * Why: in the Python loop each FMU costs three foreign calls per tick plus numpy gathers, and
 * ctypes' per-call overhead (~0.5 us) is larger than the model's own C work.  Here Python hands
 * over, once per run, the FMUs' own function pointers, value references, the signal vector and
 * the trace array; a tick is then plain C between the FMUs.  The library is called through
 * ctypes.CDLL, which releases the GIL for the duration of each call: a system without Python
 * blocks runs whole stretches of ticks (up to the next flush) without holding it.
 *
 * The order of work inside a tick is the Python loop's, call for call:
 *   fmi2DoStep of every unit (file order), delayed slots <- their sources (values at t_{k-1}),
 *   fmi2GetReal/Integer/Boolean of every unit into the signal vector, [Python blocks],
 *   trace row k, and when k < n: gather + fmi2SetReal/Integer/Boolean of every unit.
 * A failing call stops the tick and is reported as (unit, function, status, time); Python then
 * raises the same ComponentError as the Python path (the FMU log lives in the Python logger). */

#include <stddef.h>
#include <stdint.h>

#include "fmi2Functions.h"

#define KINDS 3 /* Real, Integer, Boolean: the order of the master's output slots */

enum { F_DO_STEP = 0, F_GET = 1, F_SET = 4 }; /* F_GET + kind, F_SET + kind */

typedef fmi2Status (*get_fn)(fmi2Component, const fmi2ValueReference *, size_t, void *);
typedef fmi2Status (*set_fn)(fmi2Component, const fmi2ValueReference *, size_t, const void *);

typedef struct {
    fmi2Component instance;
    fmi2DoStepTYPE *do_step;
    get_fn get[KINDS];
    set_fn set[KINDS];
    /* outputs: kind by kind, contiguous in s from out_start */
    int64_t out_start;
    int64_t n_out[KINDS];
    const fmi2ValueReference *out_vr[KINDS];
    fmi2Integer *out_buf[KINDS];   /* Integer/Boolean staging (the FMU writes Reals into s) */
    /* inputs: per kind, the value references, the slots of s they read, a staging buffer */
    int64_t n_in[KINDS];
    const fmi2ValueReference *in_vr[KINDS];
    const int64_t *in_slot[KINDS];
    void *in_buf[KINDS];           /* fmi2Real[] for Real, fmi2Integer[] otherwise */
} Unit;

typedef struct {
    int64_t n_units;
    Unit *units;
    double *s;
    int64_t n_delays;
    const int64_t *delay_src;
    int64_t delay_start;
    int64_t n_rec;
    const int64_t *rec_idx;
    double *data;      /* (n_ticks + 1) x n_cols, row-major; column 0 (time) is filled by Python */
    int64_t n_cols;
    /* block inputs gathered in C right after the FMU outputs (blocks fed by no other block) */
    int64_t n_pre;
    double *const *pre_dst;
    const int64_t *pre_src;
    double h;
    int64_t n_ticks;
    /* progress and failure report (read by Python after each call) */
    int64_t ticks_done;
    int64_t rows_done;
    int64_t fail_unit;
    int32_t fail_function;
    int32_t fail_status;
    double fail_time;
} Core;

static int fail(Core *core, int64_t unit, int function, fmi2Status status, double t) {
    core->fail_unit = unit;
    core->fail_function = function;
    core->fail_status = (int32_t)status;
    core->fail_time = t;
    return 1;
}

/* fmi2Warning passes (its message stays in the FMU log), as in FMUComponent._check. */
#define FAILED(status) ((status) > fmi2Warning)

int pysim_step(Core *core, int64_t u0, int64_t u1, int64_t k) {
    const double t_prev = (double)(k - 1) * core->h;
    const double dt = (double)k * core->h - t_prev;
    for (int64_t i = u0; i < u1; i++) {
        Unit *u = &core->units[i];
        fmi2Status st = u->do_step(u->instance, t_prev, dt, fmi2True);
        if (FAILED(st)) return fail(core, i, F_DO_STEP, st, t_prev);
    }
    return 0;
}

void pysim_delays(Core *core) {
    double *s = core->s;
    for (int64_t j = 0; j < core->n_delays; j++) s[core->delay_start + j] = s[core->delay_src[j]];
}

int pysim_read(Core *core, int64_t u0, int64_t u1, int64_t k) {
    const double t = (double)k * core->h;
    double *s = core->s;
    for (int64_t i = u0; i < u1; i++) {
        Unit *u = &core->units[i];
        int64_t pos = u->out_start;
        for (int kind = 0; kind < KINDS; kind++) {
            const int64_t n = u->n_out[kind];
            if (!n) continue;
            void *dst = kind == 0 ? (void *)(s + pos) : (void *)u->out_buf[kind];
            fmi2Status st = u->get[kind](u->instance, u->out_vr[kind], (size_t)n, dst);
            if (FAILED(st)) return fail(core, i, F_GET + kind, st, t);
            if (kind) {
                const fmi2Integer *b = u->out_buf[kind];
                for (int64_t j = 0; j < n; j++) s[pos + j] = (double)b[j];
            }
            pos += n;
        }
    }
    return 0;
}

int pysim_write(Core *core, int64_t u0, int64_t u1, int64_t k) {
    const double t = (double)k * core->h;
    const double *s = core->s;
    for (int64_t i = u0; i < u1; i++) {
        Unit *u = &core->units[i];
        for (int kind = 0; kind < KINDS; kind++) {
            const int64_t n = u->n_in[kind];
            if (!n) continue;
            const int64_t *slot = u->in_slot[kind];
            if (kind == 0) {
                fmi2Real *b = (fmi2Real *)u->in_buf[0];
                for (int64_t j = 0; j < n; j++) b[j] = s[slot[j]];
            } else { /* the Python path's float64 -> int32 cast (truncation toward zero) */
                fmi2Integer *b = (fmi2Integer *)u->in_buf[kind];
                for (int64_t j = 0; j < n; j++) b[j] = (fmi2Integer)s[slot[j]];
            }
            fmi2Status st = u->set[kind](u->instance, u->in_vr[kind], (size_t)n, u->in_buf[kind]);
            if (FAILED(st)) return fail(core, i, F_SET + kind, st, t);
        }
    }
    return 0;
}

void pysim_record(Core *core, int64_t k) {
    double *row = core->data + k * core->n_cols + 1;
    const double *s = core->s;
    for (int64_t j = 0; j < core->n_rec; j++) row[j] = s[core->rec_idx[j]];
    core->rows_done = k + 1;
}

/* The first half of tick k: step all units, delays, read all units, gather the block inputs
 * that depend on no block (the Python adapter would gather the same slots with numpy.take). */
int pysim_advance(Core *core, int64_t k) {
    if (pysim_step(core, 0, core->n_units, k)) return 1;
    core->ticks_done = k;
    pysim_delays(core);
    if (pysim_read(core, 0, core->n_units, k)) return 1;
    for (int64_t j = 0; j < core->n_pre; j++) *core->pre_dst[j] = core->s[core->pre_src[j]];
    return 0;
}

/* The second half of tick k = ticks_done (after the Python blocks) fused with the first half of
 * tick k+1: one foreign call per tick for a system of FMUs and Python blocks.  The tick comes
 * from the core, so the call has one argument that Python passes ready-made (0.5 us less per
 * tick than converting a Python int through argtypes, measured). */
int pysim_between(Core *core) {
    const int64_t k = core->ticks_done;
    pysim_record(core, k);
    if (k >= core->n_ticks) return 0;
    if (pysim_write(core, 0, core->n_units, k)) return 1;
    return pysim_advance(core, k + 1);
}

/* Whole ticks k0..k1 (inclusive) of a system with no Python between the FMUs. */
int pysim_run(Core *core, int64_t k0, int64_t k1) {
    for (int64_t k = k0; k <= k1; k++) {
        if (pysim_advance(core, k)) return 1;
        pysim_record(core, k);
        if (k < core->n_ticks && pysim_write(core, 0, core->n_units, k)) return 1;
    }
    return 0;
}
