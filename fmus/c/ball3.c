/* A third-party-style FMI 3.0 co-simulation FMU, written in C for valvesim's tests: the
 * bouncing ball of ball_model.h (the same ball as ball.c, FMI 2.0), with FMI 3.0's types
 * (Float64, Int32, Boolean, String, Enumeration as Int64), arrays (the parameter restitution,
 * Float64[3]; the output hv = [h, v], Float64[2]), a step that ends the simulation
 * (terminateSimulation; with early return allowed, at the time of rest, else at the step's
 * end), one that stops short (fmi3Discard), and, with early_return_at_bounce, an FMU that
 * returns early at every bounce (mightReturnEarlyFromDoStep).
 *
 * Value references (one space for every type, FMI 3.0):
 *   1 h  2 v  3 g  4 v_rest  5 discard_time           Float64
 *   6 bounces                                          Int32
 *   7 surface  8 phase  9 leader_phase  10 leader_phase_seen   Enumeration (Int64)
 *   11 end_at_rest  12 resting  19 early_return_at_bounce      Boolean
 *   13 label  14 leader  15 leader_seen  16 phase_name         String
 *   17 restitution[3]  18 hv[2]                        Float64 arrays
 */
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_common.h"
#include "ball_model.h"

#define TOKEN "{9d6b1d0e-2c4f-4a7e-8f3a-0ba11f0003a0}"

typedef struct {
    Ball ball;
    bool early_return_at_bounce;
    bool early_return_allowed;
    int initialised;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char *name;
} Instance;

static void log_msg(Instance *m, fmi3Status s, const char *cat, const char *msg) {
    if (m->log) m->log(m->env, s, cat, msg);
}

/* Float64 scalars: vr 1 to 5 -> r[0..4] */
static double *float64_of(Instance *m, fmi3ValueReference vr) {
    return vr >= 1 && vr <= 5 ? &m->ball.r[vr - 1] : NULL;
}

static int settable(Instance *m, fmi3ValueReference vr) {
    int input = vr == 7 || vr == 9 || vr == 14;
    return input || !m->initialised;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
                                          fmi3Boolean vis, fmi3Boolean log,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback cb) {
    (void)name; (void)token; (void)res; (void)vis; (void)log; (void)env; (void)cb;
    return NULL;  /* co-simulation only */
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
                                         fmi3Boolean vis, fmi3Boolean logging,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback cb,
                                         fmi3IntermediateUpdateCallback update) {
    (void)res; (void)vis; (void)logging; (void)required; (void)nRequired; (void)update;
    if (eventModeUsed) return NULL;  /* hasEventMode = false */
    if (!token || strcmp(token, TOKEN) != 0) return NULL;
    Instance *m = calloc(1, sizeof(Instance));
    if (!m) return NULL;
    ball_defaults(&m->ball);
    m->early_return_allowed = earlyReturnAllowed;
    m->env = env;
    m->log = cb;
    m->name = malloc(strlen(name ? name : "") + 1);
    if (!m->name) { free(m); return NULL; }
    strcpy(m->name, name ? name : "");
    return m;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token,
                                               fmi3String res, fmi3Boolean vis, fmi3Boolean log,
                                               fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback cb,
                                               fmi3ClockUpdateCallback clock,
                                               fmi3LockPreemptionCallback lock,
                                               fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)res; (void)vis; (void)log; (void)env; (void)cb;
    (void)clock; (void)lock; (void)unlock;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    if (c) free(((Instance *)c)->name);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol,
                                       fmi3Float64 t0, fmi3Boolean stopDef, fmi3Float64 tStop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)tStop;
    ((Instance *)c)->ball.time = t0;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *m = c;
    if (!(m->ball.r[B_G] > 0.0)) {
        log_msg(m, fmi3Error, "logStatusError", "g must be positive");
        return fmi3Error;
    }
    for (int k = 0; k < 3; k++) {
        if (!(m->ball.e[k] >= 0.0 && m->ball.e[k] < 1.0)) {
            log_msg(m, fmi3Error, "logStatusError", "each restitution must be in [0, 1)");
            return fmi3Error;
        }
    }
    m->initialised = 1;
    ball_outputs(&m->ball);
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *m = c;
    ball_defaults(&m->ball);
    m->early_return_at_bounce = false;
    m->initialised = 0;
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 v[], size_t nv) {
    Instance *m = c;
    size_t j = 0;
    for (size_t k = 0; k < nvr; k++) {
        double *x = float64_of(m, vr[k]);
        if (x) {
            if (j + 1 > nv) return fmi3Error;
            v[j++] = *x;
        } else if (vr[k] == 17) {
            if (j + 3 > nv) return fmi3Error;
            for (int q = 0; q < 3; q++) v[j++] = m->ball.e[q];
        } else if (vr[k] == 18) {
            if (j + 2 > nv) return fmi3Error;
            v[j++] = m->ball.r[B_H];
            v[j++] = m->ball.r[B_V];
        } else {
            return fmi3Error;
        }
    }
    return j == nv ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 v[], size_t nv) {
    Instance *m = c;
    size_t j = 0;
    for (size_t k = 0; k < nvr; k++) {
        if (!settable(m, vr[k])) return fmi3Error;
        double *x = float64_of(m, vr[k]);
        if (x) {
            if (j + 1 > nv) return fmi3Error;
            *x = v[j++];
        } else if (vr[k] == 17) {
            if (j + 3 > nv) return fmi3Error;
            for (int q = 0; q < 3; q++) m->ball.e[q] = v[j++];
        } else {
            return fmi3Error;  /* hv is an output computed from h and v */
        }
    }
    return j == nv ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] != 6) return fmi3Error;
        v[k] = m->ball.i[B_BOUNCES];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 v[], size_t nv) {
    (void)c; (void)vr; (void)v;
    return nvr == 0 && nv == 0 ? fmi3OK : fmi3Error;  /* bounces is an output */
}

/* Enumerations (FMI 3.0: through the Int64 functions): vr 7 to 10 -> i[1..4] */
fmi3Status fmi3GetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int64 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < 7 || vr[k] > 10) return fmi3Error;
        v[k] = m->ball.i[vr[k] - 6];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int64 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        fmi3ValueReference r = vr[k];
        if (r < 7 || r > 10 || !settable(m, r)) return fmi3Error;
        int ok = r == 7 ? ball_valid_surface((int)v[k]) : ball_valid_phase((int)v[k]);
        if (!ok) {
            char msg[96];
            snprintf(msg, sizeof msg, "value reference %u: %lld is not an item of its "
                     "enumeration", (unsigned)r, (long long)v[k]);
            log_msg(m, fmi3Error, "logStatusError", msg);
            return fmi3Error;
        }
        m->ball.i[r - 6] = (int)v[k];
    }
    if (m->initialised) ball_outputs(&m->ball);
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] == 11) v[k] = m->ball.b[B_END_AT_REST];
        else if (vr[k] == 12) v[k] = m->ball.b[B_RESTING];
        else if (vr[k] == 19) v[k] = m->early_return_at_bounce;
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (!settable(m, vr[k])) return fmi3Error;
        if (vr[k] == 11) m->ball.b[B_END_AT_REST] = v[k];
        else if (vr[k] == 19) m->early_return_at_bounce = v[k];
        else return fmi3Error;
    }
    return fmi3OK;
}

/* Strings: vr 13 to 16 -> s[0..3] */
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < 13 || vr[k] > 16) return fmi3Error;
        v[k] = m->ball.s[vr[k] - 13];
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] < 13 || vr[k] > 16 || !settable(m, vr[k])) return fmi3Error;
        ball_set_string(&m->ball, (int)vr[k] - 13, v[k]);
    }
    if (m->initialised) ball_outputs(&m->ball);
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noPrior,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noPrior;
    Instance *m = c;
    char msg[160];
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    *lastSuccessfulTime = t;
    if (m->ball.terminated) {
        log_msg(m, fmi3Error, "logStatusError", "the ball ended the simulation already");
        return fmi3Error;
    }
    h = snap_step(h);
    m->ball.time = t;
    int what = ball_step(&m->ball, h, m->early_return_at_bounce);
    switch (what) {
    case BALL_RESTED:
        *terminateSimulation = true;
        if (m->early_return_allowed) {  /* at the time of rest */
            *earlyReturn = true;
        } else {  /* the step goes to its end, the ball at rest */
            m->ball.time = t + h;
        }
        *lastSuccessfulTime = m->ball.time;
        snprintf(msg, sizeof msg, "the ball came to rest at t = %.17g s: the simulation ends",
                 m->ball.time);
        log_msg(m, fmi3OK, "logStatusDiscard", msg);
        return fmi3OK;
    case BALL_BOUNCED:  /* returns early whether or not the master allowed it */
        *earlyReturn = true;
        *lastSuccessfulTime = m->ball.time;
        return fmi3OK;
    case BALL_DISCARDED:
        *lastSuccessfulTime = m->ball.time;
        snprintf(msg, sizeof msg, "cannot step past discard_time = %.17g s",
                 m->ball.r[B_DISCARD_TIME]);
        log_msg(m, fmi3Discard, "logStatusDiscard", msg);
        return fmi3Discard;
    default:
        *lastSuccessfulTime = m->ball.time;
        return fmi3OK;
    }
}

/* ---------------------------------------------------------------- what it does not offer */
#define UNSUPPORTED_GET(NAME, T) \
    fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, T v[], \
                    size_t nv) { \
        (void)c; (void)vr; (void)v; return nvr == 0 && nv == 0 ? fmi3OK : fmi3Error; }
#define UNSUPPORTED_SET(NAME, T) \
    fmi3Status NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const T v[], \
                    size_t nv) { \
        (void)c; (void)vr; (void)v; return nvr == 0 && nv == 0 ? fmi3OK : fmi3Error; }
UNSUPPORTED_GET(fmi3GetFloat32, fmi3Float32)
UNSUPPORTED_GET(fmi3GetInt8, fmi3Int8)
UNSUPPORTED_GET(fmi3GetUInt8, fmi3UInt8)
UNSUPPORTED_GET(fmi3GetInt16, fmi3Int16)
UNSUPPORTED_GET(fmi3GetUInt16, fmi3UInt16)
UNSUPPORTED_GET(fmi3GetUInt32, fmi3UInt32)
UNSUPPORTED_GET(fmi3GetUInt64, fmi3UInt64)
UNSUPPORTED_SET(fmi3SetFloat32, fmi3Float32)
UNSUPPORTED_SET(fmi3SetInt8, fmi3Int8)
UNSUPPORTED_SET(fmi3SetUInt8, fmi3UInt8)
UNSUPPORTED_SET(fmi3SetInt16, fmi3Int16)
UNSUPPORTED_SET(fmi3SetUInt16, fmi3UInt16)
UNSUPPORTED_SET(fmi3SetUInt32, fmi3UInt32)
UNSUPPORTED_SET(fmi3SetUInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)sizes; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)sizes; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock v[]) {
    (void)c; (void)vr; (void)nvr; (void)v; return fmi3Error;
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock v[]) {
    (void)c; (void)vr; (void)nvr; (void)v; return fmi3Error;
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
    (void)c; (void)vr; (void)n; return fmi3Error;
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dep, size_t ei[],
                                       fmi3ValueReference in[], size_t ii[],
                                       fmi3DependencyKind kinds[], size_t n) {
    (void)c; (void)dep; (void)ei; (void)in; (void)ii; (void)kinds; (void)n; return fmi3Error;
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *s) { (void)c; (void)s; return fmi3Error; }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s) { (void)c; (void)s; return fmi3Error; }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *s) { (void)c; (void)s; return fmi3Error; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t *n) {
    (void)c; (void)s; (void)n; return fmi3Error;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte b[], size_t n) {
    (void)c; (void)s; (void)b; (void)n; return fmi3Error;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n,
                                   fmi3FMUState *s) {
    (void)c; (void)b; (void)n; (void)s; return fmi3Error;
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk,
                                        const fmi3Float64 seed[], size_t ns,
                                        fmi3Float64 sens[], size_t nsens) {
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens;
    (void)nsens; return fmi3Error;
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk,
                                    const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sens[], size_t nsens) {
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens;
    (void)nsens; return fmi3Error;
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 iv[], fmi3IntervalQualifier q[]) {
    (void)c; (void)vr; (void)n; (void)iv; (void)q; return fmi3Error;
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 cnt[], fmi3UInt64 res[],
                                   fmi3IntervalQualifier q[]) {
    (void)c; (void)vr; (void)n; (void)cnt; (void)res; (void)q; return fmi3Error;
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 s[]) {
    (void)c; (void)vr; (void)n; (void)s; return fmi3Error;
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 cnt[], fmi3UInt64 res[]) {
    (void)c; (void)vr; (void)n; (void)cnt; (void)res; return fmi3Error;
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 iv[]) {
    (void)c; (void)vr; (void)n; (void)iv; return fmi3Error;
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 cnt[], const fmi3UInt64 res[]) {
    (void)c; (void)vr; (void)n; (void)cnt; (void)res; return fmi3Error;
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 s[]) {
    (void)c; (void)vr; (void)n; (void)s; return fmi3Error;
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 cnt[], const fmi3UInt64 res[]) {
    (void)c; (void)vr; (void)n; (void)cnt; (void)res; return fmi3Error;
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *a, fmi3Boolean *b,
                                    fmi3Boolean *d, fmi3Boolean *e, fmi3Boolean *f,
                                    fmi3Float64 *g) {
    (void)c; (void)a; (void)b; (void)d; (void)e; (void)f; (void)g; return fmi3Error;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSet, fmi3Boolean *ev,
                                       fmi3Boolean *term) {
    (void)c; (void)noSet; (void)ev; (void)term; return fmi3Error;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { (void)c; (void)t; return fmi3Error; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    (void)c; (void)x; (void)n; return fmi3Error;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 d[], size_t n) {
    (void)c; (void)d; (void)n; return fmi3Error;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
    (void)c; (void)z; (void)n; return fmi3Error;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)c; (void)x; (void)n; return fmi3Error;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)c; (void)x; (void)n; return fmi3Error;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)c; *n = 0; return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)c; *n = 0; return fmi3OK;
}
fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 order[], fmi3Float64 v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)order; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock,
                                      fmi3Float64 t) {
    (void)c; (void)clock; (void)t; return fmi3Error;
}
