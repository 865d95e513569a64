/* solver_harness.c -- the co-simulation Rosenbrock solver (fmu/c/hg_solver.c) on test problems with known
 * answers, for tests/fmu/test_solver.py. Usage: solver_harness PROBLEM H RTOL
 *   vdp:   Van der Pol, mu = 0.5, x(0) = (1, 0), integrated to t = 2 (prints x(2))
 *   stiff: x' = -1e6 (x - cos t) - sin t, x(0) = 1 (exact x = cos t), to t = 1 (prints x(1))
 * With RTOL >= 1 the error control accepts every step and H (max_step) fixes the step size. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hg_solver.h"

static int which;

static int ode(const double *x, const double *u, const double *p, double *f) {
    (void)u; (void)p;
    if (which == 0) { f[0] = x[1]; f[1] = -x[0] + 0.5 * (1 - x[0] * x[0]) * x[1]; }
    else { f[0] = -1e6 * (x[0] - cos(x[1])) - sin(x[1]); f[1] = 1.0; } /* time as a state */
    return 0;
}

static int jac(const double *x, const double *u, const double *p, double *J) {
    (void)u; (void)p;
    if (which == 0) { J[0] = 0; J[1] = -1 - x[0] * x[1]; J[2] = 1; J[3] = 0.5 * (1 - x[0] * x[0]); }
    else { J[0] = -1e6; J[1] = 0; J[2] = -1e6 * sin(x[1]) - cos(x[1]); J[3] = 0; }
    return 0;
}

static const double nominal[2] = {1, 1};
static const char *const nomsg[2] = {NULL, NULL}; /* no state bounded */
const hg_model HG_MODEL = {.model_name = "test", .token = "t", .nx = 2, .x_nominal = nominal, .x_min_msg = nomsg};

int main(int argc, char **argv) {
    if (argc < 4) return 2;
    which = strcmp(argv[1], "vdp") == 0 ? 0 : 1;
    hg_model m = HG_MODEL;
    m.ode = ode;
    m.jac = jac;
    double x[2] = {1.0, 0.0};
    double t1 = which == 0 ? 2.0 : 1.0;
    hg_ros_options o = {atof(argv[3]), atof(argv[3]), atof(argv[2]), 10000000};
    double h = atof(argv[2]), reached = 0;
    double work[64];
    hg_ros_stats st = {0, 0, 0, 0};
    char msg[256];
    int rc = hg_ros_integrate(&m, x, NULL, NULL, 0.0, t1, &o, &h, work, &st, &reached, msg, sizeof msg);
    printf("%d %.17g %.17g %ld %ld\n", rc, x[0], x[1], st.steps, st.rejected);
    return rc;
}
