/* The contract between the FMI 1.0 Co-Simulation layer of the hand-written test FMUs
 * (cs1_layer.c) and one model (<Model>/model.c); the FMI 1.0 sibling of cs_layer.h. */
#ifndef TEST_FMU_CS1_LAYER_H
#define TEST_FMU_CS1_LAYER_H

#include "fmi1Functions.h"

#define MAX_VARS1 8

typedef enum { PAR1, IN1, OUT1 } Causality1;

typedef struct Instance1 Instance1;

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
    double x[2];    /* discrete states */
};

extern const Model1 MODEL1;

#endif
