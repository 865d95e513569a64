/* hg_model.h -- what a generated hydrogrip model provides to the generic FMI layer.
 *
 * One model = one constant hg_model record (written by hydrogrip.fmu.export into model.c) with its
 * sizes, start values, bounds and the CasADi-generated functions:
 *
 *   continuous part (nx >= 0):  xdot = ode(x, u, p),  y = out(x, u, p),  J = d ode/dx (dense, column-major),
 *                               (dxdot, dy) = dir(x, u, p; dx, du, dp)  (forward directional derivative)
 *   discrete part  (nz >= 0):   (z+, y) = update(z, u, p), evaluated at t0 + k/rate, rate = p[p_rate] [Hz]
 *
 * Value references are laid out by the generic layer from these sizes (see hg_core.h); the Python
 * exporter writes modelDescription.xml with the same layout.
 */
#ifndef HG_MODEL_H
#define HG_MODEL_H

typedef int (*hg_fn_xup)(const double *x, const double *u, const double *p, double *res);
typedef int (*hg_fn_dir)(const double *x, const double *u, const double *p,
                         const double *dx, const double *du, const double *dp,
                         double *dxdot, double *dy);
typedef int (*hg_fn_update)(const double *z, const double *u, const double *p, double *z_next, double *y);

typedef struct {
    const char *model_name;
    const char *token;          /* FMI2 guid / FMI3 instantiationToken */
    int nx, nu, ny, np, nz;
    const double *x_start, *x_nominal, *x_min; /* x_min: states that must stay above a bound (domain) */
    const char *const *x_names;
    const char *const *x_min_msg; /* message when a state leaves its domain (NULL = none) */
    const double *u_start, *u_min, *u_max;
    const char *const *u_names;
    const char *const *y_names;
    const double *p_start, *p_min, *p_max;
    const unsigned char *p_lo_open;
    const unsigned char *p_tunable; /* 1: may change between steps / in event mode; 0: fixed after initialization */
    const char *const *p_names;
    const double *z_start;
    int p_rate;                   /* index of the sample-rate parameter [Hz] of a discrete model, -1 if none */
    hg_fn_xup ode, out, jac;
    hg_fn_dir dir;
    hg_fn_update update;
} hg_model;

extern const hg_model HG_MODEL;

#endif
