/* The FMI-version-neutral half of every acrobot-cosim FMU, shared by fmi2_layer.c and fmi3_layer.c.
 *
 * As in the Modelica Association's Reference-FMUs (cosimulation.c beside fmi2Functions.c and
 * fmi3Functions.c), everything that does not depend on the FMI version lives here once: the
 * variable array, parameter and range checks, the algebraic and derivative evaluation, the
 * initial equations, the integrator of a co-simulation step and the FMU state snapshots.
 * The layers only translate their version's calling conventions, types and state machine, so an
 * FMI 2.0 and an FMI 3.0 FMU built from the same model compute the same numbers.
 *
 * Functions returning int return 0 on success and nonzero after logging an error; `fn` is the
 * calling FMI function's name, used in the messages.
 */
#ifndef ACROBOT_COSIM_CORE_H
#define ACROBOT_COSIM_CORE_H

#include <stddef.h>
#include <stdint.h>

#include "model.h"

typedef enum { S_INSTANTIATED, S_INIT, S_STEP, S_TERMINATED, S_ERROR } CoreState;

#define RK_MAX_STAGES 7 /* Butcher's 6th-order method; RK4 uses the first 4 */
#define EXACT_CACHE 4   /* (step size, region) pairs whose exact-step matrices are kept */

typedef struct Core Core;

/* The exact step's matrices for one step size h and one region of a model that is affine between
 * switches (region: bit i set when switching function i is positive; 0 for a linear model). */
typedef struct {
    int used;
    double h;
    uint64_t region;
    double norm;                  /* A's 1-norm */
    double *a, *e, *psi;          /* A, e^{A h} and the integral of e^{A s} over [0, h], n_x x n_x each */
} ExactEntry;

/* The layer's logger: formats nothing, only hands the finished message to the importer. */
typedef void (*core_emit_fn)(Core *c, int is_error, const char *category, const char *message);

struct Core {
    char *name;
    const char *api;              /* "fmi2" or "fmi3": names the layer's functions in messages */
    core_emit_fn emit;
    int logging_on;
    CoreState state;              /* S_STEP: initialized (step mode in CS; event or continuous-time mode in ME) */
    int model_exchange;
    double time;
    int params_dirty;
    int values_dirty;             /* inputs or states changed since the algebraics were computed */
    int derivs_dirty;             /* the derivatives (der(x) variables) are not yet computed for them */
    double *v;                    /* all Real variables, indexed by value reference */
    double *x0, *k[RK_MAX_STAGES], *xt; /* the Runge-Kutta stages and the stage state */
    double *pp;                   /* the derivatives' parameter-only subexpressions, kept with the parameters */
    /* The exact step (MODEL_INFO.lin, integrator_order = 0): for the last EXACT_CACHE pairs of a
     * step size and a region (the signs of the switching functions), A and its matrices */
    ExactEntry exact[EXACT_CACHE];
    int exact_next;               /* the entry the next new pair replaces */
    double *exact_memory;         /* the entries' matrices */
    ExactEntry piece;             /* a piece of a step across a switch (not cached) */
    double *scratch;              /* the exponential's work (four 2 n_x x 2 n_x matrices), states, the switches */
    const double **arg;           /* CasADi uses arg/res beyond its inputs as scratch space */
    double **res;
    double *w;
    casadi_int_t *iw;
};

#define M MODEL_INFO
#define N_REAL (M.n_free + M.n_calc + M.n_x + M.n_u + M.n_z + M.n_x + 2)
#define OFF_CALC (M.n_free)
#define OFF_X (M.n_free + M.n_calc)
#define OFF_U (OFF_X + M.n_x)
#define OFF_Z (OFF_U + M.n_u)
#define OFF_DX (OFF_Z + M.n_z)
#define VR_MAX_STEP (OFF_DX + M.n_x) /* the integrator's parameters, last: see model.h */
#define VR_ORDER (VR_MAX_STEP + 1)

/* Allocation and life cycle; core_open returns 0 or nonzero when out of memory. */
int core_open(Core *c, const char *instance_name, const char *api, core_emit_fn emit, int logging_on, int model_exchange);
void core_close(Core *c);
void core_reset(Core *c);

/* Log an error (the message names the problem) and return nonzero. */
int core_fail(Core *c, const char *fmt, ...);

/* Initialization: outputs read in initialization mode, and the end of it. */
int core_initial_values(Core *c);
int core_exit_initialization(Core *c);

/* Values by value reference. */
int core_get(Core *c, const unsigned int vr[], size_t nvr, double value[], const char *fn);
int core_set(Core *c, const unsigned int vr[], size_t nvr, const double value[], const char *fn);
int core_refresh(Core *c, const char *fn);
/* The der(x) variables, computed on demand: a co-simulation step needs them only when asked. */
int core_derivatives(Core *c, const char *fn);
#define CORE_IS_DERIVATIVE(vr) ((int)(vr) >= OFF_DX && (int)(vr) < OFF_DX + M.n_x)

/* Co-Simulation: one communication step of h from t: ceil(h / max_internal_step) Runge-Kutta sub-steps
 * of order integrator_order (4 or 6), or for integrator_order = 0 (a linear model) the exact step. */
int core_do_step(Core *c, double t, double h, const char *fn);

/* Model Exchange. */
int core_set_states(Core *c, const double x[], size_t n, const char *fn);
int core_get_states(Core *c, double x[], size_t n, const char *fn);
int core_get_derivatives(Core *c, double dx[], size_t n, const char *fn);

/* FMU state snapshots, as opaque blocks of core_snapshot_size() bytes. */
size_t core_snapshot_size(void);
void core_snapshot_save(const Core *c, void *snapshot);
void core_snapshot_restore(Core *c, const void *snapshot);

#endif
