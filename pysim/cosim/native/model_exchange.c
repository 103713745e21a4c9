/* CVode's right-hand side and root function for a Model Exchange FMU (pysim.cosim.fmu_me), in C.
 *
 * Why: CVode calls the right-hand side 10-30 times per communication step of a closed loop (it
 * restarts at every tick whose input changed); through a Python callback each call costs
 * several microseconds of ctypes and interpreter work around three FMU calls of a few hundred
 * nanoseconds.  Here CVode calls C, which calls the FMU's own functions; Python only sets up
 * the table and reads a failure back (the FMU's log lives in the Python logger).
 *
 * No SUNDIALS header is needed: an N_Vector's data comes from N_VGetArrayPointer, whose address
 * Python passes in (from the SUNDIALS build fmpy ships), and CVode passes the table as user_data.
 * The status rules are fmu_me.py's: fmi2Warning passes, fmi2Discard is a recoverable failure
 * (CVode retries with a smaller step), anything worse stops the integration. */

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fmi2Functions.h"

typedef fmi2Status (*SetTimeFn)(fmi2Component, fmi2Real);
typedef fmi2Status (*SetArrayFn)(fmi2Component, const fmi2Real[], size_t);
typedef fmi2Status (*GetArrayFn)(fmi2Component, fmi2Real[], size_t);
typedef double *(*DataFn)(void *);

enum { ME_SET_TIME = 1, ME_SET_STATES, ME_GET_DERIVATIVES, ME_GET_EVENT_INDICATORS };

typedef struct {
    void *instance;
    SetTimeFn set_time;
    SetArrayFn set_states;
    GetArrayFn get_derivatives;
    GetArrayFn get_event_indicators;
    DataFn data;           /* N_VGetArrayPointer */
    int64_t nx, nz, n;     /* n: CVode's length (1 for a model without states: a dummy state) */
    int32_t fail_function; /* ME_*, 0: none */
    int32_t fail_status;
    double fail_time;
} MEUnit;

static int me_failed(MEUnit *u, int function, fmi2Status status, double t) {
    u->fail_function = function;
    u->fail_status = (int32_t)status;
    u->fail_time = t;
    return status == fmi2Discard ? 1 : -1;
}

static int at(MEUnit *u, double t, void *y) {
    fmi2Status st = u->set_time(u->instance, t);
    if (st > fmi2Warning) return me_failed(u, ME_SET_TIME, st, t);
    if (u->nx) {
        st = u->set_states(u->instance, u->data(y), (size_t)u->nx);
        if (st > fmi2Warning) return me_failed(u, ME_SET_STATES, st, t);
    }
    return 0;
}

int pysim_me_rhs(double t, void *y, void *ydot, void *user_data) {
    MEUnit *u = (MEUnit *)user_data;
    int rc = at(u, t, y);
    if (rc) return rc;
    if (!u->nx) {
        memset(u->data(ydot), 0, sizeof(double) * (size_t)u->n);
        return 0;
    }
    fmi2Status st = u->get_derivatives(u->instance, u->data(ydot), (size_t)u->nx);
    return st > fmi2Warning ? me_failed(u, ME_GET_DERIVATIVES, st, t) : 0;
}

int pysim_me_roots(double t, void *y, double *gout, void *user_data) {
    MEUnit *u = (MEUnit *)user_data;
    int rc = at(u, t, y);
    if (rc) return rc;
    fmi2Status st = u->get_event_indicators(u->instance, gout, (size_t)u->nz);
    return st > fmi2Warning ? me_failed(u, ME_GET_EVENT_INDICATORS, st, t) : 0;
}
