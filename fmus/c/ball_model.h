/* The bouncing ball of valvesim's C test FMUs (ball.c for FMI 2.0, ball3.c for FMI 3.0): the
 * physics and the variables, free of any FMI type, so that both FMUs step the same ball.
 *
 * A ball falls from the height h under gravity g onto a surface and bounces with the surface's
 * coefficient of restitution e (the Enumeration input `surface`: concrete 0.8, rubber 0.9,
 * sand 0.3). Between bounces the motion is the exact parabola, and each impact is found within
 * the step in closed form (the positive root of h + v tau - g tau^2 / 2 = 0), so a step of any
 * size gives the same ball to rounding. A bounce slower than v_rest leaves the ball resting on
 * the surface; with end_at_rest the ball then ends the simulation: the step stops at the time
 * of rest (the last successful time) and the FMU says it terminated. From discard_time on (if
 * >= 0) a step stops there and says it could not go on, without ending the simulation.
 *
 * It also carries what the master must move between units that valvesim's own FMUs never
 * use: Enumerations (`surface` in; `phase` out, and `leader_phase` in, echoed as
 * `leader_phase_seen`) and Strings (`label` a parameter; `phase_name` out, "LABEL: falling";
 * `leader` in, echoed as `leader_seen`): two balls connected leader to follower pass them on.
 */
#ifndef BALL_MODEL_H
#define BALL_MODEL_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* Float64 / Real */
enum { B_H, B_V, B_G, B_V_REST, B_DISCARD_TIME, NB_R };
/* Int32 / Integer, and the Enumerations (FMI 2.0: one value reference space for both) */
enum { B_BOUNCES, B_SURFACE, B_PHASE, B_LEADER_PHASE, B_LEADER_PHASE_SEEN, NB_I };
/* Boolean */
enum { B_END_AT_REST, B_RESTING, NB_B };
/* String */
enum { B_LABEL, B_LEADER, B_LEADER_SEEN, B_PHASE_NAME, NB_S };

enum { SURFACE_CONCRETE = 1, SURFACE_RUBBER = 2, SURFACE_SAND = 3 };
enum { PHASE_FALLING = 1, PHASE_RISING = 2, PHASE_RESTING = 3 };

#define BALL_STRING_MAX 256

typedef struct {
    double r[NB_R];
    double e[3];           /* the restitution of concrete, rubber and sand */
    int i[NB_I];
    int b[NB_B];
    char s[NB_S][BALL_STRING_MAX];
    double time;           /* the last successful time */
    int terminated;        /* the ball ended the simulation */
} Ball;

static void ball_defaults(Ball *m) {
    static const double R[NB_R] = {1.0, 0.0, 9.81, 0.1, -1.0};
    static const int I[NB_I] = {0, SURFACE_CONCRETE, PHASE_FALLING, PHASE_FALLING, PHASE_FALLING};
    memset(m, 0, sizeof *m);
    memcpy(m->r, R, sizeof R);
    memcpy(m->i, I, sizeof I);
    m->e[0] = 0.8;
    m->e[1] = 0.9;
    m->e[2] = 0.3;
    m->b[B_END_AT_REST] = 1;
    strcpy(m->s[B_LABEL], "ball");
}

/* Whether a value is an item of the Surface enumeration. */
static int ball_valid_surface(int s) { return s >= SURFACE_CONCRETE && s <= SURFACE_SAND; }

static int ball_valid_phase(int p) { return p >= PHASE_FALLING && p <= PHASE_RESTING; }

/* Copy a string into one of the ball's (cut to BALL_STRING_MAX - 1 bytes). */
static void ball_set_string(Ball *m, int k, const char *v) {
    strncpy(m->s[k], v ? v : "", BALL_STRING_MAX - 1);
    m->s[k][BALL_STRING_MAX - 1] = '\0';
}

/* The outputs that follow from the state and the inputs. */
static void ball_outputs(Ball *m) {
    static const char *NAMES[] = {"", "falling", "rising", "resting"};
    int phase = m->b[B_RESTING] ? PHASE_RESTING : m->r[B_V] > 0.0 ? PHASE_RISING : PHASE_FALLING;
    m->i[B_PHASE] = phase;
    m->i[B_LEADER_PHASE_SEEN] = m->i[B_LEADER_PHASE];
    strcpy(m->s[B_LEADER_SEEN], m->s[B_LEADER]);
    char buf[BALL_STRING_MAX + 16];
    strcpy(buf, m->s[B_LABEL]);
    strcat(buf, ": ");
    strcat(buf, NAMES[phase]);
    ball_set_string(m, B_PHASE_NAME, buf);
}

/* What a step did. */
enum { BALL_STEPPED, BALL_RESTED, BALL_DISCARDED, BALL_BOUNCED };

/* Step the ball from m->time by h (the caller checked the inputs); returns what happened.
 * On BALL_RESTED (with end_at_rest), BALL_DISCARDED and BALL_BOUNCED (with stop_at_bounce:
 * the step stops at the first bounce), m->time is where the step stopped. */
static int ball_step(Ball *m, double h, int stop_at_bounce) {
    double *r = m->r;
    double t = m->time, end = t + h;
    int result = BALL_STEPPED;
    if (r[B_DISCARD_TIME] >= 0.0 && end > r[B_DISCARD_TIME]) {
        end = r[B_DISCARD_TIME] > t ? r[B_DISCARD_TIME] : t;
        result = BALL_DISCARDED;
    }
    double e = m->e[m->i[B_SURFACE] - 1], g = r[B_G];
    while (t < end && !m->b[B_RESTING]) {
        double x = r[B_H], v = r[B_V];
        double tau = (v + sqrt(v * v + 2.0 * g * (x > 0.0 ? x : 0.0))) / g;  /* to the impact */
        if (t + tau >= end) {  /* no impact in what is left of the step */
            double d = end - t;
            r[B_H] = x + v * d - 0.5 * g * d * d;
            r[B_V] = v - g * d;
            t = end;
            break;
        }
        t += tau;
        double v_in = v - g * tau;
        r[B_H] = 0.0;
        r[B_V] = -e * v_in;
        m->i[B_BOUNCES] += 1;
        if (r[B_V] < r[B_V_REST]) {
            r[B_V] = 0.0;
            m->b[B_RESTING] = 1;
            if (m->b[B_END_AT_REST]) {  /* the rest comes before any discard time */
                m->time = t;
                m->terminated = 1;
                ball_outputs(m);
                return BALL_RESTED;
            }
        }
        if (stop_at_bounce) {
            m->time = t;
            ball_outputs(m);
            return BALL_BOUNCED;
        }
    }
    m->time = end;
    ball_outputs(m);
    return result;
}

#endif
