/* The native core's data layout, shared by core.c (plain C, the FMU work) and python_blocks.c
 * (the Python blocks, through the CPython C API).  Python fills these structs through ctypes
 * (pysim/cosim/native/__init__.py mirrors them field for field). */

#ifndef PYSIM_CORE_H
#define PYSIM_CORE_H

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
    double *data;      /* the trace chunk holding rows row0.., row-major; column 0 (time) is filled by Python */
    int64_t row0;
    int64_t n_cols;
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

/* What a tick does between the FMUs' outputs at t_k and the trace row k: the Python blocks
 * (python_blocks.c).  Returns 0, or nonzero to stop the run (the reason is kept by the callee). */
typedef int (*evaluate_fn)(Core *core, int64_t k, void *context);

int pysim_step(Core *core, int64_t u0, int64_t u1, int64_t k);
void pysim_delays(Core *core);
int pysim_read(Core *core, int64_t u0, int64_t u1, int64_t k);
int pysim_write(Core *core, int64_t u0, int64_t u1, int64_t k);
void pysim_record(Core *core, int64_t k);
int pysim_ticks(Core *core, int64_t k0, int64_t k1, evaluate_fn evaluate, void *context);

#endif
