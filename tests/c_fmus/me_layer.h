/* The Model Exchange part of the contract between the test FMUs' layer and one model: what
 * me_layer.c needs beyond cs_layer.h to hand states, derivatives and events to the importer's
 * solver, as FMI 2.0 section 3 prescribes (the importer integrates; the FMU only evaluates). */
#ifndef TEST_FMU_ME_LAYER_H
#define TEST_FMU_ME_LAYER_H

#include "cs_layer.h"

struct MEModel {
    int n_states, n_event_indicators;
    const int *state_vr;      /* Real value references of the continuous states, in state order */
    const int *derivative_vr; /* Real value references of their derivatives (MODEL.calculate sets them) */
    /* The event indicators z[0..n_event_indicators-1] at the current time, states and inputs. */
    void (*event_indicators)(Instance *c, double z[]);
    /* One event iteration (fmi2NewDiscreteStates), in event mode at c->time. The layer presets
     * info to "nothing needed, no next time event"; the model sets what applies. */
    void (*event_update)(Instance *c, fmi2EventInfo *info);
    /* fmi2CompletedIntegratorStep: nonzero asks the importer for event mode (a step event).
     * NULL: the model needs no call (completedIntegratorStepNotNeeded="true"). */
    int (*step_event)(Instance *c);
};

#endif
