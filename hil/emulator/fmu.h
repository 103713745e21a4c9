/* One FMI 2.0 Co-Simulation FMU, loaded from its extracted folder with dlopen: the emulator steps
 * Acrobot.fmu and ServoPID.fmu from C, in the emulator's own single thread, at the inner step.
 * Why C and not a Python side process: a 0.5 ms step of both FMUs costs a few microseconds here,
 * against two pipe round trips (~20 us each on this machine) per step through a side process. */
#ifndef EMU_FMU_H
#define EMU_FMU_H

#include "fmi2Functions.h"

typedef struct {
    void *so;
    fmi2Component c;
    fmi2CallbackFunctions callbacks;
    char name[32];
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *setReal;
    fmi2GetRealTYPE *getReal;
    fmi2DoStepTYPE *doStep;
} emu_fmu_t;

/* dir: the extracted FMU; id: its modelIdentifier; guid from its modelDescription.xml.
 * Returns 0, or -1 with a message in err (what is missing and where it was looked for). */
int emu_fmu_load(emu_fmu_t *f, const char *dir, const char *id, const char *guid, const char *name, char *err, size_t errlen);
int emu_fmu_init(emu_fmu_t *f); /* setup at t = 0, initialization mode in and out */
int emu_fmu_set_real(emu_fmu_t *f, unsigned vr, double v);
double emu_fmu_get_real(emu_fmu_t *f, unsigned vr);
int emu_fmu_step(emu_fmu_t *f, double t, double h);
void emu_fmu_free(emu_fmu_t *f);

#endif
