/* The native stepping core of pysim.cosim.master: the per-tick FMU work of every FMU component
 * in one C call, with the master's semantics (see master.py) unchanged.
 *
 * Why: in the Python loop each FMU costs three foreign calls per tick plus numpy gathers, and
 * ctypes' per-call overhead (~0.5 us) is larger than the model's own C work.  Here Python hands
 * over, once per run, the FMUs' own function pointers, value references, the signal vector and
 * the trace chunk; a tick is then plain C between the FMUs, and a stretch of ticks (up to the next
 * flush, progress report or chunk end) is one call.  The Python blocks of a tick are called from
 * here too, through the C API (python_blocks.c), so a Python block costs its own step and no
 * foreign call; a system without Python blocks runs its stretches with the GIL released.
 *
 * The order of work inside a tick is the Python schedule's, call for call:
 *   fmi2DoStep of every unit (file order), delayed slots <- their sources (values at t_{k-1}),
 *   then the plan Python hands over (pysim/cosim/feedthrough.py): units' outputs read into the
 *   signal vector, units' inputs gathered and set, Python blocks evaluated, in topological
 *   order; trace row k; and when k < n: gather + fmi2SetReal/Integer/Boolean of the units the
 *   plan names.
 * A failing call stops the tick and is reported as (unit, function, status, time); Python then
 * raises the same ComponentError as the Python path (the FMU log lives in the Python logger).
 *
 * An FMI 3.0 unit (Unit.fmi3) does the same work as FMU3Component's Python path: fmi3DoStep, and
 * Event Mode after it when the FMU needs it and eventModeUsed is on; its typed getters and
 * setters are groups of whole variables, each element cast between its C type and the signal's
 * double as numpy casts it (C's conversions: truncation toward zero, nonzero -> true). */

#include "core.h"

static int fail(Core *core, int64_t unit, int function, int status, double t) {
    core->fail_unit = unit;
    core->fail_function = function;
    core->fail_status = (int32_t)status;
    core->fail_time = t;
    return 1;
}

/* fmi2Warning passes (its message stays in the FMU log), as in FMUComponent._check. */
#define FAILED(status) ((status) > fmi2Warning)
#define FAILED3(status) ((status) > fmi3Warning)

static int step3(Core *core, int64_t i, Unit *u, double t_prev, double dt) {
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Boolean again = fmi3True, nominals, states, defined;
    fmi3Float64 last = 0, next_time;
    fmi3Status st = u->do_step3(u->instance, t_prev, dt, fmi3True, &event, &terminate, &early, &last);
    if (FAILED3(st)) return fail(core, i, F3_DO_STEP, st, t_prev);
    if (terminate) return fail(core, i, F3_TERMINATE, st, last);
    if (early) return fail(core, i, F3_EARLY_RETURN, fmi3Error, last);
    if (!(event && u->event_mode)) return 0;
    const double t = t_prev + dt;
    st = u->enter_event(u->instance);
    if (FAILED3(st)) return fail(core, i, F3_ENTER_EVENT, st, t);
    while (again) {
        st = u->update_discrete(u->instance, &again, &terminate, &nominals, &states, &defined, &next_time);
        if (FAILED3(st)) return fail(core, i, F3_UPDATE, st, t);
        if (terminate) return fail(core, i, F3_TERMINATE, fmi3Error, t);
    }
    st = u->enter_step(u->instance);
    if (FAILED3(st)) return fail(core, i, F3_ENTER_STEP, st, t);
    return 0;
}

int pysim_step(Core *core, int64_t u0, int64_t u1, int64_t k) {
    const double t_prev = (double)(k - 1) * core->h;
    const double dt = (double)k * core->h - t_prev;
    for (int64_t i = u0; i < u1; i++) {
        Unit *u = &core->units[i];
        if (u->fmi3) {
            if (step3(core, i, u, t_prev, dt)) return 1;
            continue;
        }
        fmi2Status st = u->do_step(u->instance, t_prev, dt, fmi2True);
        if (FAILED(st)) return fail(core, i, F_DO_STEP, st, t_prev);
    }
    return 0;
}

#define CAST_OUT(T)                                                          \
    for (int64_t j = 0; j < g->n; j++) s[g->slot[j]] = (double)((const T *)g->buf)[g->buf_idx[j]]; \
    break
#define CAST_IN(T)                                                           \
    for (int64_t j = 0; j < g->n; j++) ((T *)g->buf)[g->buf_idx[j]] = (T)s[g->slot[j]]; \
    break

/* The unit's output groups (input = 0) or input groups (input = 1), at time t. */
static int exchange3(Core *core, int64_t i, const Unit *u, int input, double t) {
    double *s = core->s;
    for (int64_t gi = 0; gi < u->n_groups; gi++) {
        const Group3 *g = &u->groups[gi];
        fmi3Status st;
        if (g->input != input) continue;
        if (!input) {
            st = ((get3_fn)g->fn)(u->instance, g->vr, (size_t)g->nvr, g->buf, (size_t)g->nvalues);
            if (FAILED3(st)) return fail(core, i, F3_GROUP + (int)gi, st, t);
            switch (g->ctype) {
            case C_FLOAT32: CAST_OUT(fmi3Float32);
            case C_FLOAT64: CAST_OUT(fmi3Float64);
            case C_INT8: CAST_OUT(fmi3Int8);
            case C_UINT8: CAST_OUT(fmi3UInt8);
            case C_INT16: CAST_OUT(fmi3Int16);
            case C_UINT16: CAST_OUT(fmi3UInt16);
            case C_INT32: CAST_OUT(fmi3Int32);
            case C_UINT32: CAST_OUT(fmi3UInt32);
            case C_INT64: CAST_OUT(fmi3Int64);
            case C_UINT64: CAST_OUT(fmi3UInt64);
            default: CAST_OUT(fmi3Boolean);
            }
        } else {
            switch (g->ctype) {
            case C_FLOAT32: CAST_IN(fmi3Float32);
            case C_FLOAT64: CAST_IN(fmi3Float64);
            case C_INT8: CAST_IN(fmi3Int8);
            case C_UINT8: CAST_IN(fmi3UInt8);
            case C_INT16: CAST_IN(fmi3Int16);
            case C_UINT16: CAST_IN(fmi3UInt16);
            case C_INT32: CAST_IN(fmi3Int32);
            case C_UINT32: CAST_IN(fmi3UInt32);
            case C_INT64: CAST_IN(fmi3Int64);
            case C_UINT64: CAST_IN(fmi3UInt64);
            default:
                for (int64_t j = 0; j < g->n; j++) ((fmi3Boolean *)g->buf)[g->buf_idx[j]] = s[g->slot[j]] != 0;
                break;
            }
            st = ((set3_fn)g->fn)(u->instance, g->vr, (size_t)g->nvr, g->buf, (size_t)g->nvalues);
            if (FAILED3(st)) return fail(core, i, F3_GROUP + (int)gi, st, t);
        }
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
        if (u->fmi3) {
            if (exchange3(core, i, u, 0, t)) return 1;
            continue;
        }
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
        if (u->fmi3) {
            if (exchange3(core, i, u, 1, t)) return 1;
            continue;
        }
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
    double *row = core->data + (k - core->row0) * core->n_cols + 1;
    const double *s = core->s;
    for (int64_t j = 0; j < core->n_rec; j++) row[j] = s[core->rec_idx[j]];
    core->rows_done = k + 1;
}

/* Whole ticks k0..k1 (inclusive), the Python schedule's order: step every unit to t_k, delays,
 * the plan's ops (units read, units' inputs set, blocks evaluated, in the order feedthrough.py
 * gives), record row k, and when k < n set the final units' inputs for [t_k, t_{k+1}].  Rows
 * k0..k1 must lie in the current trace chunk (the caller stops a stretch at each chunk's last row). */
int pysim_ticks(Core *core, int64_t k0, int64_t k1, evaluate_fn evaluate, void *context) {
    for (int64_t k = k0; k <= k1; k++) {
        if (pysim_step(core, 0, core->n_units, k)) return 1;
        core->ticks_done = k;
        pysim_delays(core);
        for (int64_t j = 0; j < core->n_ops; j++) {
            const int64_t op = core->ops[2 * j], i = core->ops[2 * j + 1];
            if (op == OP_READ) {
                if (pysim_read(core, i, i + 1, k)) return 1;
            } else if (op == OP_WRITE) {
                if (pysim_write(core, i, i + 1, k)) return 1;
            } else if (evaluate(core, k, i, context)) {
                return 2;
            }
        }
        pysim_record(core, k);
        if (k < core->n_ticks)
            for (int64_t j = 0; j < core->n_final; j++)
                if (pysim_write(core, core->final_units[j], core->final_units[j] + 1, k)) return 1;
    }
    return 0;
}
