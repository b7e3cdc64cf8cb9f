/* A third-party-style FMI 2.0 co-simulation FMU, written in C for valvesim's tests.
 *
 * One mass on a spring and damper to the wall, coupled by a second spring to a neighbour whose
 * position arrives as the input x_other (held over each communication step):
 *
 *     m x'' = -k x - c x' + k_c (x_other - x) + f_ext
 *
 * Each doStep integrates with classical RK4 over `substeps` equal substeps. The parameters
 * fault_mode and fault_time inject faults for the master's tests: from fault_time on, mode 1
 * makes doStep return fmi2Error, mode 2 makes every output NaN.
 *
 * Value references (all Real but fault_mode and substeps, Integer):
 *   0 x_other (input)   1 f_ext (input)   2 x (output)   3 v (output)   4 f_coupling (output)
 *   5 mass  6 stiffness  7 damping  8 coupling  9 fault_time (parameters)
 *   Integer: 0 fault_mode, 1 substeps (parameters)
 */
#define _POSIX_C_SOURCE 200809L /* strdup */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_common.h"
#include "fmi2_shared.h"

#define NR 10
#define NI 2

typedef struct {
    double r[NR];
    int i[NI];
    double time;
    int initialised;
    const fmi2CallbackFunctions *cb;
    char *name;
} Mass;

static const double R_START[NR] = {0, 0, 0, 0, 0, 1.0, 10.0, 0.0, 5.0, 0.0};
static const int I_START[NI] = {0, 10};

static void log_msg(Mass *m, fmi2Status s, const char *cat, const char *msg) {
    if (m->cb && m->cb->logger)
        m->cb->logger(m->cb->componentEnvironment, m->name, s, cat, "%s", msg);
}

static void outputs(Mass *m) {
    m->r[4] = m->r[8] * (m->r[0] - m->r[2]);
}

static void deriv(const Mass *m, const double s[2], double d[2]) {
    const double *r = m->r;
    d[0] = s[1];
    d[1] = (-r[6] * s[0] - r[7] * s[1] + r[8] * (r[0] - s[0]) + r[1]) / r[5];
}


fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)res; (void)vis; (void)log;
    if (type != fmi2CoSimulation) return NULL;
    if (!guid || strcmp(guid, "{8c4e810f-3df3-4a00-8276-176fa3c9f000}") != 0) return NULL;
    Mass *m = calloc(1, sizeof(Mass));
    if (!m) return NULL;
    memcpy(m->r, R_START, sizeof(R_START));
    memcpy(m->i, I_START, sizeof(I_START));
    m->cb = cb;
    m->name = strdup(name ? name : "");  /* the master's string need not outlive this call */
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) free(((Mass *)c)->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real tStop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)tStop;
    ((Mass *)c)->time = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Mass *m = c;
    if (m->r[5] <= 0) {
        log_msg(m, fmi2Error, "logStatusError", "mass must be positive");
        return fmi2Error;
    }
    m->initialised = 1;
    outputs(m);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c) {
    Mass *m = c;
    memcpy(m->r, R_START, sizeof(R_START));
    memcpy(m->i, I_START, sizeof(I_START));
    m->initialised = 0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Mass *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR) return fmi2Error;
        v[k] = m->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Mass *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NI) return fmi2Error;
        v[k] = m->i[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Mass *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR) return fmi2Error;
        /* after initialisation only inputs and the tunable damping may change */
        if (m->initialised && vr[k] > 1 && vr[k] != 7) return fmi2Error;
        m->r[vr[k]] = v[k];
    }
    if (m->initialised) outputs(m);
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Mass *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NI || m->initialised) return fmi2Error;
        m->i[vr[k]] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    (void)noPrior;
    Mass *m = c;
    h = snap_step(h);
    if (m->i[0] != 0 && t >= m->r[9]) {
        if (m->i[0] == 1) {
            char msg[128];
            snprintf(msg, sizeof msg, "injected fault at t = %g s", t);
            log_msg(m, fmi2Error, "logStatusError", msg);
            return fmi2Error;
        }
        for (int k = 2; k < 5; k++) m->r[k] = NAN;
        m->time = t + h;
        return fmi2OK;
    }
    int ns = m->i[1] > 0 ? m->i[1] : 1;
    double dt = h / ns, s[2] = {m->r[2], m->r[3]}, k1[2], k2[2], k3[2], k4[2], y[2];
    for (int j = 0; j < ns; j++) {
        deriv(m, s, k1);
        for (int q = 0; q < 2; q++) y[q] = s[q] + 0.5 * dt * k1[q];
        deriv(m, y, k2);
        for (int q = 0; q < 2; q++) y[q] = s[q] + 0.5 * dt * k2[q];
        deriv(m, y, k3);
        for (int q = 0; q < 2; q++) y[q] = s[q] + dt * k3[q];
        deriv(m, y, k4);
        for (int q = 0; q < 2; q++) s[q] += dt / 6.0 * (k1[q] + 2 * k2[q] + 2 * k3[q] + k4[q]);
    }
    m->r[2] = s[0];
    m->r[3] = s[1];
    outputs(m);
    m->time = t + h;
    return fmi2OK;
}


fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    Mass *m = c;
    if (s == fmi2LastSuccessfulTime) { *v = m->time; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)c; (void)s; (void)v; return fmi2Discard;
}
