/* The contract between the shared code (core.c, under fmi2_layer.c and fmi3_layer.c) and one generated
 * model (model.c).
 *
 * Like the Modelica Association's Reference-FMUs, the FMI functions are written once and every
 * model only describes itself. All Real variables live in one array whose index is the value
 * reference, laid out by kind:
 *
 *   [ free parameters | calculated parameters | states | inputs | algebraic variables | der(states)
 *     | max_internal_step | integrator_order ]
 *
 * so that the CasADi-generated functions read and write contiguous slices of it directly. The
 * last two entries are the integrator's own parameters (the bound on the Runge-Kutta sub-step and
 * the method's order, read only by fmi2DoStep and fmi3DoStep), placed after everything the
 * equations read so that they never shift a slice.
 */
#ifndef ACROBOT_COSIM_MODEL_H
#define ACROBOT_COSIM_MODEL_H

typedef long long casadi_int_t;

/* Signature of a CasADi-generated function (casadi_int is long long, casadi_real is double). */
typedef int (*casadi_fn)(const double **arg, double **res, casadi_int_t *iw, double *w, int mem);
typedef int (*casadi_work_fn)(casadi_int_t *sz_arg, casadi_int_t *sz_res, casadi_int_t *sz_iw, casadi_int_t *sz_w);

typedef struct {
    const char *name;
    double min;
    double max;
} VariableInfo;

typedef struct {
    const char *model_name;
    const char *guid;
    int n_free;  /* free parameters: settable before initialization and tunable after */
    int n_calc;  /* calculated parameters: bound to expressions of the free ones */
    int n_x;     /* continuous states */
    int n_u;     /* inputs */
    int n_z;     /* algebraic variables */
    const VariableInfo *variables; /* n_free + n_calc + n_x + n_u + n_z + n_x + 2 entries, by value reference */
    const double *start;           /* start values, same indexing */
    const char *calculated_states; /* one char per state: 1 if set by initial equations */

    casadi_fn calc_params;  /* p_free -> p_calc */
    casadi_fn ode;          /* (x, u, p, pp) -> der(x) */
    casadi_fn alg;          /* (x, u, p) -> z */
    casadi_fn init;         /* (x_start, u, p) -> x */
    int n_pp;               /* the derivatives' parameter-only subexpressions (fmus/parametric.py) */
    casadi_fn ode_params;   /* p -> pp, evaluated when a parameter changes */
    /* The exact step (fmus/linear_ode.py), NULL for a model that is not affine in its states and inputs: */
    casadi_fn lin;          /* (x, u, p) -> A = d der(x) / dx (n_x x n_x, column-major), constant between switches */
    int n_switch;           /* switching functions (kinks: min, max, abs); 0 for a model affine everywhere */
    casadi_fn switches;     /* (x, u, p) -> their values, whose signs pick the region; NULL when n_switch = 0 */
    casadi_work_fn work[7]; /* work sizes of the seven functions above (NULL for a missing one) */
} ModelInfo;

extern const ModelInfo MODEL_INFO;

#endif
