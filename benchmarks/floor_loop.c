/* The floor of a co-simulation tick on one FMU: a plain C loop of fmi2SetReal / fmi2DoStep /
 * fmi2GetReal, nothing recorded, no controller.  bench_loops.py compiles it against fmpy's FMI 2.0
 * headers and prints its us/step beside the master's rows.
 *
 * Usage: floor_loop LIBRARY GUID RESOURCE_URI N_STEPS STEP VR_IN[,VR_IN...] VR_OUT... [VR=START...] [@INPUTS]
 * Prints the wall time of the N_STEPS ticks in seconds.  VR=START sets a start value before
 * initialization, and @INPUTS names a file of N_STEPS rows of the inputs (doubles, row-major; else
 * they are 0): the loop must follow the trajectory the master's row does, since the model's own
 * cost depends on it (glibc's sin of 0 returns at once; the Acrobot at rest costs 0.88 us a step,
 * swinging from q_u = 0.3 1.1, measured 2026-12-18). */

#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env, (void)name, (void)status, (void)category, (void)message;
}

#define LOAD(T, name) T *name = (T *)dlsym(lib, #name); if (!name) { fprintf(stderr, "no %s\n", #name); return 2; }

int main(int argc, char **argv) {
    if (argc < 8) {
        fprintf(stderr, "usage: %s LIBRARY GUID RESOURCE_URI N_STEPS STEP VR_IN VR_OUT...\n", argv[0]);
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    const long n = atol(argv[4]);
    const double h = atof(argv[5]);
    int n_in = 0, n_out = 0, n_start = 0;
    fmi2ValueReference vr_in[16], vr_out[16], vr_start[16];
    double out[16], start[16], zero[16] = {0}, *inputs = NULL;
    for (const char *q = argv[6]; *q && n_in < 16; q = strchr(q, ',') ? strchr(q, ',') + 1 : "")
        vr_in[n_in++] = (fmi2ValueReference)atol(q);
    for (int j = 7; j < argc; j++) {
        const char *eq = strchr(argv[j], '=');
        if (n_out >= 16 || n_start >= 16) return 2;
        if (argv[j][0] == '@') {
            FILE *f = fopen(argv[j] + 1, "rb");
            inputs = (double *)malloc(sizeof(double) * (size_t)n * (size_t)n_in);
            if (!f || !inputs || fread(inputs, sizeof(double) * (size_t)n_in, (size_t)n, f) != (size_t)n) {
                fprintf(stderr, "cannot read %ld rows of %d inputs from %s\n", n, n_in, argv[j] + 1);
                return 2;
            }
            fclose(f);
        } else if (eq) {
            vr_start[n_start] = (fmi2ValueReference)atol(argv[j]);
            start[n_start++] = atof(eq + 1);
        } else {
            vr_out[n_out++] = (fmi2ValueReference)atol(argv[j]);
        }
    }
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("floor", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
    if (!c) return 3;
    if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return 3;
    if (n_start && fmi2SetReal(c, vr_start, (size_t)n_start, start) > fmi2Warning) return 3;
    if (fmi2EnterInitializationMode(c) > fmi2Warning || fmi2ExitInitializationMode(c) > fmi2Warning) return 3;
    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long k = 1; k <= n; k++) {
        const double *u = inputs ? inputs + (size_t)(k - 1) * (size_t)n_in : zero;
        if (fmi2SetReal(c, vr_in, (size_t)n_in, u) > fmi2Warning) return 4;
        if (fmi2DoStep(c, (double)(k - 1) * h, h, fmi2True) > fmi2Warning) return 4;
        if (fmi2GetReal(c, vr_out, (size_t)n_out, out) > fmi2Warning) return 4;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    printf("%.9f\n", (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
    fmi2FreeInstance(c);
    free(inputs);
    return 0;
}
