/* What valvesim's C test FMUs (mass.c, ball.c, ball3.c) share that is not their physics. */
#ifndef FMU_COMMON_H
#define FMU_COMMON_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* The step size the master meant (models/framework/slave.py snap_step, the same rule):
 * libcosim passes each step as the difference of two double time points, ulps off the step
 * it was given. A step within 1e-9 (relative) of a decimal of at most 6 significant digits
 * is that decimal; any other step is used as given. */
static double snap_step(double h) {
    if (!(h > 0.0) || !isfinite(h)) return h;
    for (int digits = 1; digits <= 6; digits++) {
        char buf[40];
        snprintf(buf, sizeof buf, "%.*g", digits, h);
        double nominal = strtod(buf, NULL);
        if (fabs(nominal - h) <= 1e-9 * nominal) return nominal;
    }
    return h;
}

#endif
