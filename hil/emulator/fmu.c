/* See fmu.h. */
#define _GNU_SOURCE
#include "fmu.h"

#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status, fmi2String category, fmi2String message, ...)
{
    va_list ap;
    (void)env;
    if (status == fmi2OK) return;
    fprintf(stderr, "FMU %s [%s] ", instance ? instance : "?", category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

#define SYM(field, sym)                                                                              \
    do {                                                                                             \
        *(void **)(&f->field) = dlsym(f->so, sym);                                                   \
        if (!f->field) {                                                                             \
            snprintf(err, errlen, "%s: no symbol %s in %s", name, sym, path);                        \
            return -1;                                                                               \
        }                                                                                            \
    } while (0)

int emu_fmu_load(emu_fmu_t *f, const char *dir, const char *id, const char *guid, const char *name, char *err, size_t errlen)
{
    char path[4096], uri[4200];
    memset(f, 0, sizeof *f);
    snprintf(f->name, sizeof f->name, "%s", name);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, id);
    f->so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!f->so) {
        snprintf(err, errlen, "%s: cannot load %s (%s); build the FMUs with: python -m fmus build", name, path, dlerror());
        return -1;
    }
    SYM(instantiate, "fmi2Instantiate");
    SYM(freeInstance, "fmi2FreeInstance");
    SYM(setupExperiment, "fmi2SetupExperiment");
    SYM(enterInitializationMode, "fmi2EnterInitializationMode");
    SYM(exitInitializationMode, "fmi2ExitInitializationMode");
    SYM(terminate, "fmi2Terminate");
    SYM(setReal, "fmi2SetReal");
    SYM(getReal, "fmi2GetReal");
    SYM(doStep, "fmi2DoStep");
    f->callbacks.logger = logger;
    f->callbacks.allocateMemory = calloc;
    f->callbacks.freeMemory = free;
    snprintf(uri, sizeof uri, "file://%s/resources", dir);
    f->c = f->instantiate(name, fmi2CoSimulation, guid, uri, &f->callbacks, fmi2False, fmi2False);
    if (!f->c) {
        snprintf(err, errlen, "%s: fmi2Instantiate failed (GUID %s)", name, guid);
        return -1;
    }
    return 0;
}

int emu_fmu_init(emu_fmu_t *f)
{
    if (f->setupExperiment(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) > fmi2Warning) return -1;
    if (f->enterInitializationMode(f->c) > fmi2Warning) return -1;
    return f->exitInitializationMode(f->c) > fmi2Warning ? -1 : 0;
}

int emu_fmu_set_real(emu_fmu_t *f, unsigned vr, double v)
{
    fmi2ValueReference r = vr;
    return f->setReal(f->c, &r, 1, &v) > fmi2Warning ? -1 : 0;
}

double emu_fmu_get_real(emu_fmu_t *f, unsigned vr)
{
    fmi2ValueReference r = vr;
    double v = 0.0;
    f->getReal(f->c, &r, 1, &v);
    return v;
}

int emu_fmu_step(emu_fmu_t *f, double t, double h)
{
    return f->doStep(f->c, t, h, fmi2True) > fmi2Warning ? -1 : 0;
}

void emu_fmu_free(emu_fmu_t *f)
{
    if (f->c) {
        f->terminate(f->c);
        f->freeInstance(f->c);
        f->c = 0;
    }
    if (f->so) dlclose(f->so);
    f->so = 0;
}
