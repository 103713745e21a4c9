/* The Python blocks inside the native core's tick loop, through the CPython C API.
 *
 * Why: with the blocks evaluated by a Python loop, each tick of a system of FMUs and Python blocks
 * cost one ctypes call into the core (~0.3-0.5 us, more than the FMU work it wrapped), a closure
 * per block and the loop's own bytecode.  Here the loop is C (core.c's pysim_ticks) and each block
 * is one vectorcall of its own step(t, u, y), with u gathered from the signal vector in C first:
 * exactly what BlockComponent.write_inputs and read_outputs do, in the same order, so the trace is
 * the same bit for bit.
 *
 * pysim_run is called through ctypes.PyDLL, so the GIL is held and a Python exception left set
 * here is raised by ctypes in the caller; which block raised, and when, is kept in the block table
 * for the caller's BlockError.  Without blocks the stretch runs with the GIL released, as before.
 *
 * A native block (pysim/cosim/native_block.py) has a C step instead: the same gather, then one
 * plain C call on its own state; a nonzero return stops the tick with the code kept in the table
 * (fail_code), and the caller asks the block what it means.  A stretch whose blocks are all
 * native runs with the GIL released too. */

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "core.h"

typedef int (*native_step_fn)(void *state, double t, const double *u, double *y);

typedef struct {
    PyObject *step;          /* the block's own step(t, u, y), bound */
    PyObject *u;             /* its input array (what step receives) ... */
    PyObject *y;             /* ... and its output view of the signal vector */
    double *u_data;          /* u's buffer */
    int64_t n_in;
    const int64_t *in_slot;  /* the slots of s that u gathers */
    native_step_fn native;   /* a native block's C step (then step, u, y are unused), or NULL */
    void *state;             /* its state */
    double *y_data;          /* its outputs in s */
} PyBlock;

typedef struct {
    int64_t n_blocks;
    PyBlock *blocks;         /* in evaluation order */
    int64_t fail_block;      /* set when a block raised or a native block failed */
    double fail_time;
    int32_t fail_code;       /* a native block's nonzero return (0: a Python block raised) */
    int32_t all_native;      /* every block is native: no Python per tick, the GIL released */
} PyBlocks;

static int evaluate_block(Core *core, int64_t k, int64_t b, void *context) {
    PyBlocks *table = (PyBlocks *)context;
    const double t = (double)k * core->h; /* what the Python loop computes as k * h */
    const double *s = core->s;
    PyBlock *blk = &table->blocks[b];
    for (int64_t j = 0; j < blk->n_in; j++) blk->u_data[j] = s[blk->in_slot[j]];
    if (blk->native) {
        const int rc = blk->native(blk->state, t, blk->u_data, blk->y_data);
        if (rc) {
            table->fail_block = b;
            table->fail_time = t;
            table->fail_code = rc;
            return 1;
        }
        return 0;
    }
    PyObject *time = PyFloat_FromDouble(t);
    if (!time) return 1;
    /* argv[0] is scratch for the callee (PY_VECTORCALL_ARGUMENTS_OFFSET: a bound method puts
     * self there instead of building a new tuple) */
    PyObject *argv[4] = {NULL, time, blk->u, blk->y};
    PyObject *res = PyObject_Vectorcall(blk->step, argv + 1, 3 | PY_VECTORCALL_ARGUMENTS_OFFSET, NULL);
    Py_DECREF(time);
    if (!res) {
        table->fail_block = b;
        table->fail_time = t;
        return 1;
    }
    Py_DECREF(res);
    return 0;
}

/* Ticks k0..k1: 0 done, 1 an FMU failed (core->fail_*), 2 a block raised (table->fail_*, the
 * exception set) or a native block failed (table->fail_code, no exception). */
int pysim_run(Core *core, int64_t k0, int64_t k1, PyBlocks *table) {
    int rc;
    if (table->n_blocks == 0) {
        Py_BEGIN_ALLOW_THREADS
        rc = pysim_ticks(core, k0, k1, NULL, NULL);
        Py_END_ALLOW_THREADS
    } else if (table->all_native) {
        Py_BEGIN_ALLOW_THREADS
        rc = pysim_ticks(core, k0, k1, evaluate_block, table);
        Py_END_ALLOW_THREADS
    } else {
        rc = pysim_ticks(core, k0, k1, evaluate_block, table);
    }
    return rc;
}
