/* hg_model.h -- what a generated hydrogrip model provides to the generic FMI layer.
 *
 * One model = one constant hg_model record (written by hydrogrip.fmu.export into model.c) with its
 * sizes, start values, bounds and the CasADi-generated functions:
 *
 *   continuous part (nx >= 0):  xdot = ode(x, u, p),  y = out(x, u, p),  J = d ode/dx (dense, column-major),
 *                               (dxdot, dy) = dir(x, u, p; dx, du, dp)  (forward directional derivative)
 *   discrete part  (nz >= 0):   (z+, y) = update(z, u, p), evaluated at t0 + k/rate, rate = p[p_rate] [Hz]
 *
 *   steady state (nw > 0):     w0 = init_guess(x, u, p) (the start guess, from the finger angles in x),
 *                               (r, dr/dw) = init_res(w, u, p), x = init_x(w, u, p): the unknowns w are the
 *                               free states scaled by their nominal values and the common finger angle
 *                               (last); (r, dr/dz) = init_op(z, theta, u, p): the same steady state at a
 *                               fixed angle theta with the actuator input as the last unknown instead (the
 *                               native operating point, the actuator's limit lifted), for the rest-state scan
 *
 * The value-reference layout (vr_*) and the solver-parameter table are generated into model.c by the
 * Python exporter from the same spec that writes modelDescription.xml (hydrogrip.fmu.spec.vr_offsets).
 */
#ifndef HG_MODEL_H
#define HG_MODEL_H

typedef int (*hg_fn_xup)(const double *x, const double *u, const double *p, double *res);
typedef int (*hg_fn_dir)(const double *x, const double *u, const double *p,
                         const double *dx, const double *du, const double *dp,
                         double *dxdot, double *dy);
typedef int (*hg_fn_update)(const double *z, const double *u, const double *p, double *z_next, double *y);
typedef int (*hg_fn_res)(const double *w, const double *u, const double *p, double *r, double *J);
typedef int (*hg_fn_op)(const double *z, const double *th, const double *u, const double *p, double *r, double *J);

typedef struct {
    const char *model_name;
    const char *token;          /* FMI2 guid / FMI3 instantiationToken */
    int nx, nu, ny, np, nz;
    const double *x_start, *x_nominal;
    /* the states' bounds, as declared with them (dynamics/components/interfaces.py Context.state): x_min/x_max
     * the values (-inf/inf: none), x_min_p/x_max_p the index in p of a bound that is a parameter (-1: the
     * number), x_lo_open/x_hi_open exclusive ends; hg_out_of_domain / hg_domain_message (hg_solver.c) */
    const double *x_min, *x_max;
    const int *x_min_p, *x_max_p;
    const unsigned char *x_lo_open, *x_hi_open;
    const char *const *x_min_name, *const *x_max_name; /* the parameter a bound is ("" none) */
    const char *const *x_units;
    const char *const *x_names;
    const char *const *x_min_msg; /* message when a state leaves its bounds (NULL = the state is unbounded) */
    const char *const *x_start_msg; /* message when the start state is already outside it (the cause, not a command) */
    const double *u_start, *u_min, *u_max;
    const char *const *u_names;
    const char *const *y_names;
    const double *p_start, *p_min, *p_max; /* inclusive bounds, the modelDescription's min/max */
    const unsigned char *p_tunable; /* 1: may change between steps / in event mode; 0: fixed after initialization */
    const char *const *p_names;
    const double *z_start;
    const int *y_init_z;          /* discrete model: output i before the first sample = z[y_init_z[i]] (-1: 0) */
    int p_rate;                   /* index of the sample-rate parameter [Hz] of a discrete model, -1 if none */
    int ns;                       /* co-simulation solver parameters (0 without continuous states) */
    const double *s_start, *s_min, *s_max;
    const char *const *s_names;
    int ne;                       /* integer parameters: the enumeration `init`, then the Integer `init_mode` (0 = as init) */
    const int *e_start, *e_min, *e_max;
    const char *const *e_names;
    unsigned vr_x, vr_dx, vr_u, vr_y, vr_p, vr_s, vr_z, vr_e, vr_end; /* value-reference layout */
    int nw;                       /* unknowns of the steady-state solve (0: no steady-state initialisation) */
    int n_theta;                  /* finger-angle states (the guess's angle is their mean) */
    const int *theta_idx;
    int n_grid;                   /* fallback: Newton from the angles theta_lo + k (theta_hi - theta_lo)/(n_grid - 1) */
    double theta_lo, theta_hi;
    double newton_abstol, newton_steptol, accept_tol; /* Newton: stop at max|r| <= abstol or max|dw| <= steptol; accept max|r| <= accept_tol */
    int newton_max_iter;
    int act_u;                    /* index of the actuator input in u (the input the rest state is for) */
    int p_theta_min, p_theta_max; /* indices of the joint stops in p (-1: none); the scan stays within them */
    double stop_depth;            /* ... widened by this [rad] (PlantModel.STOP_DEPTH) */
    double eig_tol_abs, eig_tol_rel; /* a rest is stable when max Re(lambda) <= abs + rel * max|lambda| */
    double xtol, zero_rel;        /* Brent's tolerance [rad]; a grid angle is a root at |gap| <= zero_rel */
    int brent_max_iter;
    double timeout_s;             /* wall-time bound of the whole solve [s] */
    int n_retry;                  /* further starts of the fixed-angle solve where the first fails (PlantModel's
                                   * component-declared retries, in order): unknown retry_idx[k] of the guess
                                   * shifted by retry_off[k] (scaled, as the unknowns) */
    const int *retry_idx;
    const double *retry_off;
    hg_fn_xup ode, out, jac;
    hg_fn_dir dir;
    hg_fn_update update;
    hg_fn_xup init_guess;
    hg_fn_res init_res;
    hg_fn_xup init_x;
    hg_fn_op init_op;
} hg_model;

extern const hg_model HG_MODEL;

#endif
