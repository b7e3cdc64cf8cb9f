/* A minimal FMI 2.0 co-simulation master in C: loads an FMU's library, runs it, prints x. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String msg, ...) {
    (void)e; (void)c;
    va_list ap; va_start(ap, msg);
    fprintf(stderr, "[%s %d] ", n, s); vfprintf(stderr, msg, ap); fprintf(stderr, "\n");
    va_end(ap);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(h, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
    /* argv: library, guid, resources URI, value reference of x (set to 0.1 before the run,
       read after it), number of 0.01 s steps */
    if (argc < 6) return 2;
    void *h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!h) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2SetReal)
    LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("c", fmi2CoSimulation, argv[2], argv[3], &cb, 0, 0);
    if (!c) { fprintf(stderr, "instantiate failed\n"); return 1; }
    fmi2ValueReference vx = (fmi2ValueReference)atoi(argv[4]);
    fmi2Real x0 = 0.1, x = 0;
    int steps = atoi(argv[5]);
    if (fmi2SetupExperiment(c, 0, 0, 0, 0, 0) > fmi2Warning) return 1;
    if (fmi2SetReal(c, &vx, 1, &x0) > fmi2Warning) return 1;
    if (fmi2EnterInitializationMode(c) > fmi2Warning) return 1;
    if (fmi2ExitInitializationMode(c) > fmi2Warning) return 1;
    for (int k = 0; k < steps; k++)
        if (fmi2DoStep(c, k * 0.01, 0.01, 1) > fmi2Warning) return 1;
    fmi2GetReal(c, &vx, 1, &x);
    printf("%.17g\n", x);
    fmi2Terminate(c);
    fmi2FreeInstance(c);
    /* pythonfmu 0.7: release its state (and the interpreter it started) now, while everything
       is alive; left to its unload at exit() it writes into freed memory (see
       models/framework/teardown.py) */
    void (*release)(void) = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    if (release) release();
    return 0;
}
