/* The contract between the FMI 3.0 Co-Simulation layer of the hand-written test FMUs
 * (cs3_layer.c) and one model (<Model>/model.c): the FMI 3.0 sibling of cs_layer.h.
 *
 * FMI 3.0 value references are unique across types, so the model lists its variables in one
 * table indexed by value reference (VARS[vr]); each variable holds up to MAX_ELEMS values
 * (an array's elements in row-major order, FMI 3.0's serialization), its length given by fixed
 * dimensions or by the current value of a structural parameter.
 */
#ifndef TEST_FMU_CS3_LAYER_H
#define TEST_FMU_CS3_LAYER_H

#include <stdint.h>

#include "fmi3Functions.h"

#define MAX_VARS3 48
#define MAX_ELEMS 16

typedef enum { T_FLOAT32, T_FLOAT64, T_INT8, T_UINT8, T_INT16, T_UINT16, T_INT32, T_UINT32, T_INT64, T_UINT64,
               T_BOOLEAN, T_STRING, T_BINARY } Type;

typedef enum { C_STRUCTURAL, C_PARAMETER, C_CALCULATED, C_INPUT, C_OUTPUT, C_INDEPENDENT } Causality3;

typedef struct {
    const char *name;
    Type type;
    Causality3 causality;
    double start;            /* numeric start of every element */
    const char *start_text;  /* String start, or Binary start as hex */
    int ndims;               /* 0: scalar */
    int dim[2];              /* a fixed extent, or 0: the extent is the structural parameter dim_vr[k] */
    int dim_vr[2];
} Var3;

typedef union {
    double f;
    int64_t i;
    uint64_t u;
    int b;
} Value;

typedef struct Instance3 Instance3;

/* The states of an instance; S_CONT (Continuous-Time Mode) is Model Exchange's (me3_layer.c). */
enum { S_INSTANTIATED, S_INIT, S_STEP, S_EVENT, S_TERMINATED, S_ERROR, S_CONT };

/* What me3_layer.c needs beyond Model3 for Model Exchange (the FMI 3.0 sibling of me_layer.h):
 * the importer integrates the states, the FMU only evaluates. */
typedef struct {
    int n_states, n_event_indicators;
    const int *state_vr;      /* Float64 scalars: the continuous states, in state order */
    const int *derivative_vr; /* Float64 scalars: their derivatives (calculate() sets them) */
    void (*event_indicators)(Instance3 *c, double z[]);
    /* One event iteration (fmi3UpdateDiscreteStates) at c->time: the layer presets the flags to
     * "nothing needed"; the model sets what applies, and c->next_event_time (or +inf). */
    void (*event_update)(Instance3 *c, int *need_update, int *values_changed, int *terminate);
    /* fmi3CompletedIntegratorStep: nonzero asks for Event Mode (a step event); NULL: no call needed. */
    int (*step_event)(Instance3 *c);
} MEModel3;

enum { STEP_FAIL = -1, STEP_TERMINATE = -2 };

typedef struct {
    const char *token; /* the instantiationToken */
    int n_vars;        /* VARS[0] .. VARS[n_vars - 1]; VARS[vr].name NULL: no such vr */
    const Var3 *vars;
    /* At instantiation, with the resources folder (ends in a separator; NULL if none given). */
    int (*instantiate)(Instance3 *c, const char *resource_path);
    /* From the inputs, parameters and discrete states: the outputs (after set, step, update). */
    void (*calculate)(Instance3 *c);
    /* Advance the continuous part from t to t + h; return 1 if an event falls at t + h (its
     * discrete update is then done by update(), now or in Event Mode), STEP_FAIL to fail the
     * step (after logging why), STEP_TERMINATE to ask the importer to stop. */
    int (*step)(Instance3 *c, double t, double h);
    /* The discrete update at an event; sets c->next_event_time (or leaves it at +inf). */
    void (*update)(Instance3 *c);
    /* Discrete states from the parameters at the end of initialization. */
    void (*initialize)(Instance3 *c);
    const MEModel3 *me; /* NULL: Co-Simulation only */
} Model3;

struct Instance3 {
    char *name;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    int event_mode_used;
    int model_exchange;
    int state;
    double time;
    Value v[MAX_VARS3][MAX_ELEMS];
    char *str[MAX_VARS3];
    unsigned char *bin[MAX_VARS3];
    size_t bin_size[MAX_VARS3];
    double data[4];  /* constants of the model, e.g. read from resources/ */
    double x[8];     /* states of the model */
    int event_pending;
    double next_event_time;
};

extern const Model3 MODEL3;

/* Number of values of variable vr (the product of its extents). */
size_t elems3(const Instance3 *c, int vr);
void log3(Instance3 *c, fmi3Status status, const char *fmt, ...);
/* A new instance (NULL after logging why), Co-Simulation or Model Exchange. */
Instance3 *instantiate3(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                        fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage, int event_mode_used,
                        int model_exchange);

#endif
