/* The contract between the FMI 1.0 Co-Simulation layer of the hand-written test FMUs
 * (cs1_layer.c) and one model (<Model>/model.c); the FMI 1.0 sibling of cs_layer.h. */
#ifndef TEST_FMU_CS1_LAYER_H
#define TEST_FMU_CS1_LAYER_H

#include "fmi1Functions.h"

#define MAX_VARS1 12

typedef enum { PAR1, IN1, OUT1 } Causality1;

typedef struct Instance1 Instance1;

/* The states of an instance (S_RUNNING: initialized, CS or ME). */
enum { S_INSTANTIATED, S_RUNNING, S_TERMINATED };

/* What me1_layer.c needs beyond Model1 for Model Exchange (the FMI 1.0 sibling of me_layer.h):
 * the importer integrates the states, the FMU only evaluates. */
typedef struct {
    int n_states, n_event_indicators;
    const int *state_vr;      /* Real value references of the continuous states, in state order */
    const int *derivative_vr; /* Real value references of their derivatives (calculate() sets them) */
    void (*event_indicators)(Instance1 *c, double z[]);
    /* One event iteration at c->time: the layer presets the flags to "nothing needed" and
     * repeats it while *need_update (fmiEventUpdate with intermediateResults = false returns
     * converged); the model sets c->next_event_time (or +inf). */
    void (*event_update)(Instance1 *c, int *need_update, int *values_changed, int *terminate);
    /* fmiCompletedIntegratorStep: nonzero asks for fmiEventUpdate (a step event). May be NULL. */
    int (*step_event)(Instance1 *c);
} MEModel1;

typedef struct {
    const char *guid;
    int n_real, n_integer, n_boolean, n_string;
    const Causality1 *real_causality, *integer_causality, *boolean_causality, *string_causality;
    const double *real_start;
    const int *integer_start;
    const int *boolean_start;
    const char *const *string_start;
    /* At instantiation, with the FMU's folder as a path (NULL if fmuLocation is no file URI);
     * returns 0, or nonzero to fail. May be NULL. */
    int (*instantiate)(Instance1 *c, const char *fmu_dir);
    void (*step)(Instance1 *c, double t, double h); /* discrete states over [t, t + h]; c->time is t */
    void (*calculate)(Instance1 *c);                /* outputs at c->time */
    const MEModel1 *me;                             /* NULL: Co-Simulation only */
} Model1;

struct Instance1 {
    char *name;
    fmi1CallbackFunctions cb;
    int state;
    double time;
    double r[MAX_VARS1];
    int i[MAX_VARS1];
    int b[MAX_VARS1];
    char *s[MAX_VARS1];
    double data[2]; /* constants, e.g. read from resources/ */
    double x[8];    /* discrete states */
    double next_event_time;
};

extern const Model1 MODEL1;

void logf1(Instance1 *c, fmi1Status status, const char *fmt, ...);
/* A new instance with the start values (NULL after logging why); fmu_dir may be NULL. */
Instance1 *instantiate1(fmi1String instanceName, fmi1String fmuGUID, const char *fmu_dir, fmi1CallbackFunctions functions);

#endif
