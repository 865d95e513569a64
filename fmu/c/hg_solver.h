/* hg_solver.h -- the co-simulation solver: a linearly implicit Rosenbrock method with error control.
 *
 * Method: Shampine's 4-stage, order-4 Rosenbrock scheme with an embedded order-3 estimate (A-stable;
 * the parameters of Numerical Recipes' `stiff`), for autonomous systems x' = f(x) (inputs are held
 * constant over a communication step). Each step needs one Jacobian J = df/dx (exact, CasADi), one
 * dense LU of (I/(gamma h) - J) with partial pivoting, and three evaluations of f.
 *
 * Error control: err = max_i |e_i| / (atol * nominal_i + rtol * max(|x_i|, |x_new_i|)); a step is
 * accepted when err <= 1; h_new = h * clamp(0.9 err^(-1/4), 0.2, 5).
 */
#ifndef HG_SOLVER_H
#define HG_SOLVER_H

#include <stddef.h>
#include "hg_model.h"

typedef struct {
    double rtol, atol;   /* relative tolerance; absolute tolerance on states scaled by nominal */
    double max_step;     /* largest internal step [s]; <= 0: no limit */
    long max_steps;      /* step budget per call */
} hg_ros_options;

typedef struct {
    long steps, rejected, f_evals, jac_evals;
} hg_ros_stats;

/* doubles of scratch memory the solver needs for a model with nx states */
size_t hg_ros_work_size(int nx);

/* Integrate x from t0 to t1 with u, p held. h_io: step-size guess in, last good step out (<= 0: pick one).
 * On success returns 0 and x holds x(t1). On failure returns nonzero, x holds the last accepted state at
 * *t_reached and msg says why. */
int hg_ros_integrate(const hg_model *m, double *x, const double *u, const double *p, double t0, double t1,
                     const hg_ros_options *o, double *h_io, double *work, hg_ros_stats *st,
                     double *t_reached, char *msg, size_t msglen);

/* small dense LU with partial pivoting (column-major n x n); returns 0 or 1 + index of a zero pivot */
/* the first state outside its declared bounds (at the parameters p), or -1 */
int hg_out_of_domain(const hg_model *m, const double *x, const double *p);
/* the message of state i at value xi leaving its bounds at time t: the words of the native run
 * (hydrogrip.dynamics.simulate.domain_message) */
void hg_domain_message(const hg_model *m, int i, double t, double xi, const double *p, char *buf, size_t n);
/* "> 0 m3", "<= accumulator.V_max = 2e-06 m3", "[a, b] unit": Variable.bound_text's words */
void hg_bound_text(const hg_model *m, int i, const double *p, char *buf, size_t n);

int hg_lu_factor(int n, double *A, int *piv);
void hg_lu_solve(int n, const double *LU, const int *piv, double *b);

/* eigenvalues (wr + i wi) of the real n x n matrix A (overwritten; row- or column-major alike): balancing,
 * Hessenberg reduction, Francis double-shift QR. Returns 0, or 1 (no convergence / a non-finite entry). */
int hg_eigenvalues(int n, double *A, double *wr, double *wi);

#endif
