/* The native core's data layout, shared by core.c (plain C, the FMU work) and python_blocks.c
 * (the Python blocks, through the CPython C API).  Python fills these structs through ctypes
 * (pysim/cosim/native/__init__.py mirrors them field for field). */

#ifndef PYSIM_CORE_H
#define PYSIM_CORE_H

#include <stddef.h>
#include <stdint.h>

#include "fmi2Functions.h"
#include "fmi3FunctionTypes.h"

#define KINDS 3 /* Real, Integer, Boolean: the order of the master's output slots */

enum { F_DO_STEP = 0, F_GET = 1, F_SET = 4 }; /* F_GET + kind, F_SET + kind */
/* FMI 3.0 units: what failed (FUNCTIONS in __init__.py continues the list); a group's own get
 * or set is F3_GROUP + its index in the unit's groups. */
enum { F3_DO_STEP = 7, F3_TERMINATE = 8, F3_EARLY_RETURN = 9, F3_ENTER_EVENT = 10, F3_UPDATE = 11, F3_ENTER_STEP = 12,
       F3_GROUP = 100 };

/* The C types of FMI 3.0's numeric values, in the order of CTYPES in __init__.py. */
enum { C_FLOAT32, C_FLOAT64, C_INT8, C_UINT8, C_INT16, C_UINT16, C_INT32, C_UINT32, C_INT64, C_UINT64, C_BOOL };

typedef fmi3Status (*get3_fn)(fmi3Instance, const fmi3ValueReference *, size_t, void *, size_t);
typedef fmi3Status (*set3_fn)(fmi3Instance, const fmi3ValueReference *, size_t, const void *, size_t);

/* One typed fmi3Get/fmi3Set of whole variables (FMI 3.0 unit): buf holds their nvalues values;
 * element buf_idx[j] is signal slot[j]. */
typedef struct {
    int32_t input;   /* 0: an output group (get), 1: an input group (set) */
    int32_t ctype;   /* C_FLOAT32 ... C_BOOL */
    void *fn;        /* get3_fn or set3_fn */
    const fmi3ValueReference *vr;
    int64_t nvr;
    void *buf;
    int64_t nvalues;
    int64_t n;
    const int64_t *buf_idx;
    const int64_t *slot;
} Group3;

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
    /* FMI 3.0 units (fmi3 = 1) use these instead of do_step/get/set and the per-kind fields */
    int32_t fmi3;
    int32_t event_mode;            /* Event Mode after a step that needs it (eventModeUsed) */
    fmi3DoStepTYPE *do_step3;
    fmi3EnterEventModeTYPE *enter_event;
    fmi3UpdateDiscreteStatesTYPE *update_discrete;
    fmi3EnterStepModeTYPE *enter_step;
    int64_t n_groups;
    const Group3 *groups;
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
    /* the order of work after the step and the delays (pysim/cosim/feedthrough.py): n_ops pairs
     * (OP_*, index), then the row, then (k < n) n_final units' inputs set */
    int64_t n_ops;
    const int64_t *ops;
    int64_t n_final;
    const int64_t *final_units;
} Core;

enum { OP_READ = 0, OP_WRITE = 1, OP_BLOCK = 2 }; /* a unit's outputs read, its inputs set, a block evaluated */

/* Evaluate block b of a tick at t_k: the Python blocks (python_blocks.c).  Returns 0, or
 * nonzero to stop the run (the reason is kept by the callee). */
typedef int (*evaluate_fn)(Core *core, int64_t k, int64_t b, void *context);

int pysim_step(Core *core, int64_t u0, int64_t u1, int64_t k);
void pysim_delays(Core *core);
int pysim_read(Core *core, int64_t u0, int64_t u1, int64_t k);
int pysim_write(Core *core, int64_t u0, int64_t u1, int64_t k);
void pysim_record(Core *core, int64_t k);
int pysim_ticks(Core *core, int64_t k0, int64_t k1, evaluate_fn evaluate, void *context);

#endif
