/* A third-party-style FMI 2.0 co-simulation FMU, written in C for valvesim's tests: the
 * bouncing ball of ball_model.h, with what FMI 2.0 offers that valvesim's own units do not use:
 * Enumeration and String inputs, outputs and parameters, and a step that ends the simulation
 * (fmi2DoStep returns fmi2Discard and fmi2GetBooleanStatus(fmi2Terminated) is true, FMI 2.0
 * section 4.2.3) or that stops short without ending it (fmi2Discard, fmi2Terminated false).
 *
 * Value references: see ball_model.h (Real, Integer and Enumeration, Boolean, String).
 */
#define _POSIX_C_SOURCE 200809L /* strdup */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_common.h"
#include "ball_model.h"
#include "fmi2_shared.h"

#define GUID "{3b1f9a52-6a0e-4c53-9d7e-0ba11f0002a0}"

typedef struct {
    Ball ball;
    int initialised;
    const fmi2CallbackFunctions *cb;
    char *name;
} Instance;

static void log_msg(Instance *m, fmi2Status s, const char *cat, const char *msg) {
    if (m->cb && m->cb->logger)
        m->cb->logger(m->cb->componentEnvironment, m->name, s, cat, "%s", msg);
}


fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)res; (void)vis; (void)log;
    if (type != fmi2CoSimulation) return NULL;
    if (!guid || strcmp(guid, GUID) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (!m) return NULL;
    ball_defaults(&m->ball);
    m->cb = cb;
    m->name = strdup(name ? name : "");
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) free(((Instance *)c)->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real tStop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)tStop;
    ((Instance *)c)->ball.time = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *m = c;
    if (!(m->ball.r[B_G] > 0.0)) {
        log_msg(m, fmi2Error, "logStatusError", "g must be positive");
        return fmi2Error;
    }
    m->initialised = 1;
    ball_outputs(&m->ball);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = c;
    ball_defaults(&m->ball);
    m->initialised = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_R) return fmi2Error;
        v[k] = m->ball.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_I) return fmi2Error;
        v[k] = m->ball.i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_B) return fmi2Error;
        v[k] = m->ball.b[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_S) return fmi2Error;
        v[k] = m->ball.s[vr[k]];  /* valid until the next call into this instance */
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_R || m->initialised) return fmi2Error;  /* no Real input */
        m->ball.r[vr[k]] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        fmi2ValueReference r = vr[k];
        if (r >= NB_I) return fmi2Error;
        int input = r == B_SURFACE || r == B_LEADER_PHASE;
        if (m->initialised && !input) return fmi2Error;
        if ((r == B_SURFACE && !ball_valid_surface(v[k])) ||
            ((r == B_LEADER_PHASE || r == B_PHASE || r == B_LEADER_PHASE_SEEN) &&
             !ball_valid_phase(v[k]))) {
            char msg[96];
            snprintf(msg, sizeof msg, "value reference %u: %d is not an item of its enumeration",
                     (unsigned)r, (int)v[k]);
            log_msg(m, fmi2Error, "logStatusError", msg);
            return fmi2Error;
        }
        m->ball.i[r] = v[k];
    }
    if (m->initialised) ball_outputs(&m->ball);
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_B || m->initialised) return fmi2Error;  /* no Boolean input */
        m->ball.b[vr[k]] = v[k] != fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NB_S) return fmi2Error;
        if (m->initialised && vr[k] != B_LEADER) return fmi2Error;
        ball_set_string(&m->ball, (int)vr[k], v[k]);
    }
    if (m->initialised) ball_outputs(&m->ball);
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    (void)noPrior;
    Instance *m = c;
    char msg[160];
    if (m->ball.terminated) {
        log_msg(m, fmi2Error, "logStatusError", "the ball ended the simulation already");
        return fmi2Error;
    }
    m->ball.time = t;
    switch (ball_step(&m->ball, snap_step(h), 0)) {
    case BALL_RESTED:
        snprintf(msg, sizeof msg, "the ball came to rest at t = %.17g s: the simulation ends",
                 m->ball.time);
        log_msg(m, fmi2OK, "logStatusDiscard", msg);
        return fmi2Discard;
    case BALL_DISCARDED:
        snprintf(msg, sizeof msg, "cannot step past discard_time = %.17g s",
                 m->ball.r[B_DISCARD_TIME]);
        log_msg(m, fmi2Discard, "logStatusDiscard", msg);
        return fmi2Discard;
    default:
        return fmi2OK;
    }
}


fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c;
    if (s == fmi2DoStepStatus) { *v = fmi2OK; return fmi2OK; }  /* no asynchronous steps */
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    Instance *m = c;
    if (s == fmi2LastSuccessfulTime) { *v = m->ball.time; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    Instance *m = c;
    if (s == fmi2Terminated) { *v = m->ball.terminated ? fmi2True : fmi2False; return fmi2OK; }
    return fmi2Discard;
}
