/* The contract between the shared layer of the hand-written test FMUs (cs_layer.c, with
 * me_layer.c for Model Exchange) and one model (<Model>/model.c).
 *
 * These FMUs stand for "an FMU from another tool": they are written by hand in the style of the
 * Modelica Association's Reference-FMUs (one FMI layer, one small file per model) and share
 * nothing with the project's exporter (fmus/), so the engine is tested against FMI 2.0 as
 * the standard writes it, not against the exporter's habits. Co-Simulation only.
 *
 * Value references are per type, as FMI 2.0 allows (Real 0 and Integer 0 are different
 * variables); each type's variables live in one array indexed by value reference.
 */
#ifndef TEST_FMU_CS_LAYER_H
#define TEST_FMU_CS_LAYER_H

#include "fmi2Functions.h"

#define MAX_VARS 32

/* S_STEP: initialized Co-Simulation; S_EVENT and S_CONT: initialized Model Exchange, in event
 * mode and in continuous-time mode (me_layer.c). */
enum { S_INSTANTIATED, S_INIT, S_STEP, S_TERMINATED, S_ERROR, S_EVENT, S_CONT };

/* STATE: an output with initial="exact" (a Model Exchange state): set before initialization only.
 * DISCRETE_INPUT: an input with discrete variability; in Model Exchange settable in event mode
 * (and before initialization) only. */
typedef enum { PARAMETER, CALCULATED_PARAMETER, INPUT, OUTPUT, STATE, DISCRETE_INPUT } Causality;

typedef struct {
    const char *name;
    Causality causality;
    int tunable; /* parameters only: settable after initialization */
} VarInfo;

typedef struct Instance Instance;
typedef struct MEModel MEModel; /* me_layer.h */

typedef struct {
    const char *identifier;
    const char *guid;
    int n_real, n_integer, n_boolean, n_string;
    const VarInfo *reals, *integers, *booleans, *strings;
    const double *real_start;
    const int *integer_start;
    const int *boolean_start;
    const char *const *string_start;
    /* Called once by fmi2Instantiate with the resources folder as a file path (NULL when the
     * importer gave none). Returns 0, or logs why and returns nonzero: fmi2Instantiate then
     * returns NULL. May be NULL. */
    int (*instantiate)(Instance *c, const char *resource_dir);
    /* At fmi2ExitInitializationMode: check the parameters (log and return fmi2Error if bad). */
    fmi2Status (*initialize)(Instance *c);
    /* fmi2DoStep from t to t + h; c->time is still t. NULL: no Co-Simulation interface. */
    fmi2Status (*step)(Instance *c, double t, double h);
    /* Outputs (and, in Model Exchange, derivatives) from time, parameters, inputs and states:
     * after every set, step and initialization. */
    void (*calculate)(Instance *c);
    /* The Model Exchange interface (me_layer.h); NULL: Co-Simulation only. */
    const MEModel *me;
} Model;

struct Instance {
    const Model *model;
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    int state;
    int model_exchange; /* instantiated as fmi2ModelExchange */
    double time;
    double r[MAX_VARS];
    int i[MAX_VARS];
    int b[MAX_VARS];
    char *s[MAX_VARS];
    double data[4]; /* the model's own constants, e.g. read from resources at instantiate; kept by fmi2Reset */
    double x[8];    /* the model's discrete states: zero at instantiate and after fmi2Reset */
};

extern const Model MODEL;

/* Log an error through the importer's logger (category logStatusError). */
void log_error(Instance *c, const char *fmt, ...);

#endif
