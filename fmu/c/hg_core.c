/* hg_core.c -- see hg_core.h. Errors never crash and never produce NaN outputs: every bad call returns
 * an error status and tells the logger why. */
#include "hg_core.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define HG_STATE_MAGIC 0x48475354u /* "HGST" */
#define HG_MAX_STEPS 2000000L

/* the value-reference layout and the solver-parameter table come from the generated model record */
unsigned hg_vr_x(const hg_model *m) { return m->vr_x; }
unsigned hg_vr_dx(const hg_model *m) { return m->vr_dx; }
unsigned hg_vr_u(const hg_model *m) { return m->vr_u; }
unsigned hg_vr_y(const hg_model *m) { return m->vr_y; }
unsigned hg_vr_p(const hg_model *m) { return m->vr_p; }
unsigned hg_vr_s(const hg_model *m) { return m->vr_s; }
unsigned hg_vr_z(const hg_model *m) { return m->vr_z; }
unsigned hg_vr_e(const hg_model *m) { return m->vr_e; }
unsigned hg_vr_end(const hg_model *m) { return m->vr_end; }

/* the generated layout must be the contiguous one the sizes imply (checked once at instantiation) */
static int layout_ok(const hg_model *m) {
    return m->vr_x == 1 && m->vr_dx == m->vr_x + (unsigned)m->nx && m->vr_u == m->vr_dx + (unsigned)m->nx &&
           m->vr_y == m->vr_u + (unsigned)m->nu && m->vr_p == m->vr_y + (unsigned)m->ny &&
           m->vr_s == m->vr_p + (unsigned)m->np && m->vr_z == m->vr_s + (unsigned)m->ns &&
           m->vr_e == m->vr_z + (unsigned)m->nz && m->vr_end == m->vr_e + (unsigned)m->ne;
}

/* the log categories (declared in the modelDescription: hydrogrip.fmu.model_description.LOG_CATEGORIES) */
static const char *const LOG_NAMES[] = {"logEvents", "logStatusError", "logStatusDiscard", "logSolver"};
#define N_LOG (int)(sizeof LOG_NAMES / sizeof LOG_NAMES[0])

static unsigned log_bit(const char *category) {
    for (int k = 0; k < N_LOG; k++)
        if (category && strcmp(category, LOG_NAMES[k]) == 0) return 1u << k;
    return 0u;
}

hg_status hg_set_debug_logging(hg_instance *inst, int on, size_t n, const char *const *categories) {
    unsigned mask = 0;
    if (n > 0 && !categories) { hg_logf(inst, HG_ERROR, "logStatusError", "set debug logging: NULL categories"); return HG_ERROR; }
    for (size_t k = 0; k < n; k++) {
        unsigned b = log_bit(categories[k]);
        if (!b) {
            hg_logf(inst, HG_ERROR, "logStatusError", "set debug logging: unknown log category '%s' (this FMU has "
                    "logEvents, logStatusError, logStatusDiscard, logSolver)", categories[k] ? categories[k] : "(null)");
            return HG_ERROR;
        }
        mask |= b;
    }
    inst->logging_on = on ? 1 : 0;
    inst->log_mask = n == 0 ? ~0u : mask;
    return HG_OK;
}

void hg_logf(hg_instance *inst, hg_status st, const char *category, const char *fmt, ...) {
    if (!inst || !inst->log) return;
    /* errors and discards always reach the logger; the rest only with logging on, in the categories enabled */
    if (st < HG_DISCARD && (!inst->logging_on || !(inst->log_mask & log_bit(category)))) return;
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->log(inst, st, category, buf);
}

static const char *state_name(int s) {
    switch (s) {
    case HG_ST_INSTANTIATED: return "instantiated";
    case HG_ST_INIT: return "initialization mode";
    case HG_ST_EVENT: return "event mode";
    case HG_ST_CONT: return "continuous-time mode";
    case HG_ST_STEP: return "step mode";
    case HG_ST_TERMINATED: return "terminated";
    case HG_ST_ERROR: return "error";
    default: return "unknown";
    }
}

int hg_allowed(hg_instance *inst, const char *fn, int mask) {
    if (!inst) return 0;
    if (inst->h.state & mask) return 1;
    hg_logf(inst, HG_ERROR, "logStatusError", "%s must not be called in state '%s'", fn, state_name(inst->h.state));
    return 0;
}

static void load_start(hg_instance *inst) {
    const hg_model *m = inst->m;
    memset(inst->dyn, 0, sizeof(double) * inst->ndyn);
    for (int i = 0; i < m->nx; i++) inst->x[i] = m->x_start[i];
    for (int i = 0; i < m->nu; i++) inst->u[i] = m->u_start[i];
    for (int i = 0; i < m->np; i++) inst->p[i] = m->p_start[i];
    for (int i = 0; i < m->ns; i++) inst->solver[i] = m->s_start[i];
    for (int i = 0; i < m->ne; i++) inst->e[i] = (double)m->e_start[i];
    for (int i = 0; i < m->nz; i++) inst->z[i] = m->z_start[i];
    memset(&inst->h, 0, sizeof inst->h);
    inst->h.state = HG_ST_INSTANTIATED;
}

hg_instance *hg_new(const char *name, hg_kind kind, const char *token, hg_log_fn log, void *env, void *cb,
                    int logging_on, const char *api) {
    const hg_model *m = &HG_MODEL;
    hg_instance tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.log = log; tmp.env = env; tmp.cb = cb; tmp.name = (char *)(name ? name : "?"); tmp.logging_on = 1;
    tmp.log_mask = ~0u;
    if (!name || !name[0]) { hg_logf(&tmp, HG_ERROR, "logStatusError", "%s: missing instance name", api); return NULL; }
    if (!token || strcmp(token, m->token) != 0) {
        hg_logf(&tmp, HG_ERROR, "logStatusError", "%s: token '%s' does not match this FMU's '%s'", api,
                token ? token : "(null)", m->token);
        return NULL;
    }
    if (!layout_ok(m)) {
        hg_logf(&tmp, HG_ERROR, "logStatusError", "%s: model '%s' has an inconsistent value-reference layout", api, m->model_name);
        return NULL;
    }
    if (kind == HG_ME && (m->nz > 0 || m->nx == 0)) {
        hg_logf(&tmp, HG_ERROR, "logStatusError", "%s: model '%s' supports co-simulation only", api, m->model_name);
        return NULL;
    }
    hg_instance *inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->m = m;
    inst->kind = kind;
    inst->log = log; inst->env = env; inst->cb = cb; inst->logging_on = logging_on;
    inst->log_mask = ~0u;
    inst->name = malloc(strlen(name) + 1);
    inst->ndyn = (size_t)(2 * m->nx + m->nu + m->np + m->ns + m->ne + 2 * m->nz + 2 * m->ny);
    inst->dyn = calloc(inst->ndyn + 1, sizeof(double));
    size_t nwork = hg_ros_work_size(m->nx), nw = (size_t)m->nw;
    if (nwork < nw * nw + 4 * nw + (size_t)m->nx) nwork = nw * nw + 4 * nw + (size_t)m->nx; /* Newton scratch */
    inst->work = calloc(nwork + 1, sizeof(double));
    inst->iwork = calloc(nw + 1, sizeof(int));
    const size_t nxs = (size_t)m->nx;
    inst->x_set = calloc(nxs + 1, sizeof(double));
    inst->init_work = calloc(nw * nw + 6 * nw + nxs * nxs + 4 * nxs + (size_t)(m->n_grid > 0 ? m->n_grid : 0) + 1, sizeof(double));
    inst->tmp = calloc((size_t)(2 * (m->nx + m->nu + m->np) + m->nx + m->ny + 1), sizeof(double));
    if (!inst->name || !inst->dyn || !inst->work || !inst->tmp || !inst->iwork || !inst->init_work || !inst->x_set) { hg_free(inst); return NULL; }
    strcpy(inst->name, name);
    double *d = inst->dyn;
    inst->x = d; d += m->nx;
    inst->u = d; d += m->nu;
    inst->p = d; d += m->np;
    inst->solver = d; d += m->ns;
    inst->e = d; d += m->ne;
    inst->z = d; d += m->nz;
    inst->y_hold = d; d += m->ny;
    inst->z_next = d; d += m->nz;
    inst->y = d; d += m->ny;
    inst->xdot = d;
    load_start(inst);
    return inst;
}

void hg_free(hg_instance *inst) {
    if (!inst) return;
    free(inst->name);
    free(inst->dyn);
    free(inst->work);
    free(inst->tmp);
    free(inst->iwork);
    free(inst->init_work);
    free(inst->x_set);
    free(inst);
}

hg_status hg_reset(hg_instance *inst) {
    load_start(inst);
    return HG_OK;
}

/* sample period [s] of a discrete model (1 / rate) */
static double sample_time(const hg_instance *inst) {
    return inst->m->p_rate >= 0 && inst->p[inst->m->p_rate] > 0.0 ? 1.0 / inst->p[inst->m->p_rate] : 0.0;
}

static double tick_time(const hg_instance *inst, long k) { return inst->h.t_start + (double)k * sample_time(inst); }

static int near(double a, double b, double scale) { return fabs(a - b) <= 1e-9 * (scale > 1.0 ? scale : 1.0); }

hg_status hg_setup(hg_instance *inst, int tol_defined, double tol, double t0, int stop_defined, double t_stop) {
    if (!isfinite(t0) || (stop_defined && (!isfinite(t_stop) || t_stop < t0))) {
        hg_logf(inst, HG_ERROR, "logStatusError", "start time %g s / stop time %g s are not a valid interval", t0, t_stop);
        return HG_ERROR;
    }
    if (tol_defined) {
        if (inst->m->ns > 0 && !(tol >= inst->m->s_min[0] && tol <= inst->m->s_max[0])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "tolerance %g is outside [%g, %g]", tol, inst->m->s_min[0],
                    inst->m->s_max[0]);
            return HG_ERROR;
        }
        inst->h.tol_exp = tol; /* the solver uses the tighter of this and the solver.rtol parameter */
    }
    inst->h.time = inst->h.t_start = t0;
    inst->h.stop_defined = stop_defined;
    inst->h.t_stop = stop_defined ? t_stop : 0.0;
    inst->h.outputs_valid = 0;
    return HG_OK;
}

hg_status hg_enter_init(hg_instance *inst) {
    inst->h.state = HG_ST_INIT;
    inst->h.outputs_valid = 0;
    inst->h.init_valid = 0;
    return HG_OK;
}

/* evaluate outputs and derivatives at the current (x, u, p); for discrete models the held output or the
 * output of the pending tick (direct feedthrough at sample instants) */
static hg_status ensure_outputs(hg_instance *inst) {
    const hg_model *m = inst->m;
    if (inst->h.outputs_valid) return HG_OK;
    if (m->nz > 0 && (inst->h.state & (HG_ST_INSTANTIATED | HG_ST_INIT))) {
        /* before the first sample: the command held from before the start (e.g. i_prev) */
        for (int i = 0; i < m->ny; i++) inst->y[i] = m->y_init_z[i] >= 0 ? inst->z[m->y_init_z[i]] : 0.0;
    } else if (m->nz > 0) {
        if (inst->h.z_pending) {
            if (m->update(inst->z, inst->u, inst->p, inst->z_next, inst->y)) goto fail;
        } else {
            memcpy(inst->y, inst->y_hold, sizeof(double) * m->ny);
        }
    } else {
        if (m->out(inst->x, inst->u, inst->p, inst->y)) goto fail;
    }
    if (m->nx > 0 && m->ode(inst->x, inst->u, inst->p, inst->xdot)) goto fail;
    for (int i = 0; i < m->ny; i++)
        if (!isfinite(inst->y[i])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "output '%s' is not finite at t = %.9g s", m->y_names[i], inst->h.time);
            return HG_ERROR;
        }
    for (int i = 0; i < m->nx; i++)
        if (!isfinite(inst->xdot[i])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "der(%s) is not finite at t = %.9g s", m->x_names[i], inst->h.time);
            return HG_ERROR;
        }
    inst->h.outputs_valid = 1;
    return HG_OK;
fail:
    hg_logf(inst, HG_ERROR, "logStatusError", "model evaluation failed at t = %.9g s", inst->h.time);
    return HG_ERROR;
}

/* at_start: the state is the start state (initialisation, or no step taken yet), so a state outside its
 * domain is an infeasible start, named by its cause -- never the run-time message ("lower the command") */
static hg_status check_domain(hg_instance *inst, const double *x, int at_start) {
    const hg_model *m = inst->m;
    for (int i = 0; i < m->nx; i++) {
        if (!isfinite(x[i])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "state '%s' = %g is not finite", m->x_names[i], x[i]);
            return HG_ERROR;
        }
    }
    int i = hg_out_of_domain(m, x, inst->p);
    if (i >= 0) {
        char msg[1200];
        if (at_start && m->x_start_msg[i]) {
            char bt[400];
            hg_bound_text(m, i, inst->p, bt, sizeof bt);
            hg_logf(inst, HG_ERROR, "logStatusError", "%s at t = %.9g s (%s = %g, must be %s)", m->x_start_msg[i],
                    inst->h.time, m->x_names[i], x[i], bt);
        } else {
            hg_domain_message(m, i, inst->h.time, x[i], inst->p, msg, sizeof msg);
            hg_logf(inst, HG_ERROR, "logStatusError", "%s", msg);
        }
        return HG_ERROR;
    }
    return HG_OK;
}

/* ------------------------------------------------------------------------ steady-state initialisation */
/* The rest state by hydrogrip's one rule (hydrogrip/dynamics/rest_select.py; the native
 * PlantModel.rest_state applies the same steps with the same constants, generated into the model record):
 *   1. scan: theta on n_grid angles over [theta_lo, theta_hi] cut to the joint stops widened by stop_depth;
 *      at each the steady state with theta fixed and the actuator as unknown (init_op: the native
 *      operating point, actuator limit lifted) gives the actuator that holds it, a(theta);
 *   2. roots in scan order: a grid angle where a(theta) is the given input to rounding, or an interval where
 *      a(theta) - input changes sign, refined by Brent's method to xtol, then Newton on the full problem
 *      (init_res: theta free, the actuator given) from there;
 *   3. stability: a root is accepted when no eigenvalue of d ode/dx there has a real part above
 *      eig_tol_abs + eig_tol_rel max|lambda|; the first accepted root is the rest;
 *   4. joint stops: with no accepted root in the scan and the input pushing past an end of it, Newton with
 *      theta free from that end; a converged, stable root beyond it is the rest against the stop;
 *   5. bounds: every Newton at most newton_max_iter iterations, Brent brent_max_iter, the whole solve
 *      timeout_s seconds of wall time (then an error saying so).
 * The unknowns (their number nw, theta last) and the functions come from the spec, never from here. */
#include <time.h>

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

typedef struct {
    hg_instance *inst;
    double t_end;      /* wall-clock deadline [s] */
    int timed_out;
    int newton_solves, newton_iters;
    double *r, *J, *dw, *w, *z, *xg, *A, *wr, *wi, *gaps, *wt, *wfix;
} ss_ctx;

/* residual of the full problem (op = 0: w = free states scaled + theta, actuator given) or of the fixed-theta
 * problem (op = 1: z = free states scaled + actuator, at theta = th) */
static int ss_res(ss_ctx *c, int op, double th, const double *w, double *r, double *J) {
    const hg_model *m = c->inst->m;
    return op ? m->init_op(w, &th, c->inst->u, c->inst->p, r, J) : m->init_res(w, c->inst->u, c->inst->p, r, J);
}

/* evaluate at w: *rmax = max|r| (HUGE_VAL if the residual is not finite); returns whether w is usable (r and J
 * finite, J non-singular), J then holding its LU factors (pivots in iwork) */
static int ss_eval(ss_ctx *c, int op, double th, const double *w, double *rmax) {
    const int n = c->inst->m->nw;
    *rmax = HUGE_VAL;
    if (ss_res(c, op, th, w, c->r, c->J)) return 0;
    double mx = 0.0;
    for (int i = 0; i < n; i++) {
        if (!isfinite(c->r[i])) return 0;
        if (fabs(c->r[i]) > mx) mx = fabs(c->r[i]);
    }
    *rmax = mx;
    for (int i = 0; i < n * n; i++)
        if (!isfinite(c->J[i])) return 0;
    return hg_lu_factor(n, c->J, c->inst->iwork) == 0;
}

/* Newton's method with a backtracking line search on the residual from w (in place), the native rule's
 * (hydrogrip.dynamics.rest_select.newton) step for step: stop at max|r| <= abstol or after newton_max_iter
 * iterations; the step dw = J^-1 r is tried at lambda = 1, 1/2, 1/4, ... (at most HG_MAX_HALVINGS halvings and
 * not below a step of steptol): the first trial point whose residual is finite, whose Jacobian is non-singular
 * and whose max|r| is below the current one is taken (or whose max|r| is <= abstol); when none is, the solve
 * stops where it is, and so it does when it stalls (max|r| not below HG_STALL_FACTOR of its value HG_STALL_ITER
 * iterations earlier). The line search keeps the iterates on the branch of steady states the start is on.
 * Returns max|r| at the final w, HUGE_VAL when the start is unusable or on time-out (c->timed_out set).
 * The constants are rest_select's MAX_HALVINGS, STALL_ITER, STALL_FACTOR (tests/fmu/test_rest_select.py
 * checks them against these). */
#define HG_MAX_HALVINGS 30
#define HG_STALL_ITER 10
#define HG_STALL_FACTOR 0.5
static double ss_newton(ss_ctx *c, int op, double th, double *w) {
    hg_instance *inst = c->inst;
    const hg_model *m = inst->m;
    const int n = m->nw;
    double *dw = c->dw, *wt = c->wt;
    double rmax, rt;
    c->newton_solves++;
    int ok = ss_eval(c, op, th, w, &rmax);
    if (rmax <= m->newton_abstol) return rmax;
    if (!ok) return HUGE_VAL;
    memcpy(dw, c->r, sizeof(double) * (size_t)n);
    hg_lu_solve(n, c->J, inst->iwork, dw);
    double hist[HG_STALL_ITER + 1]; /* max|r| after iteration k in hist[k % (HG_STALL_ITER + 1)] */
    hist[0] = rmax;
    for (int it = 0; it < m->newton_max_iter; it++) {
        if (now_s() > c->t_end) { c->timed_out = 1; return HUGE_VAL; }
        if (rmax <= m->newton_abstol) break;
        if (it >= HG_STALL_ITER && !(rmax < HG_STALL_FACTOR * hist[(it - HG_STALL_ITER) % (HG_STALL_ITER + 1)])) break;
        double step = 0.0, lam = 1.0;
        for (int i = 0; i < n; i++)
            if (fabs(dw[i]) > step) step = fabs(dw[i]);
        int taken = 0;
        for (int h = 0; h <= HG_MAX_HALVINGS; h++) {
            if (!(lam * step > m->newton_steptol)) break;
            for (int i = 0; i < n; i++) wt[i] = w[i] - lam * dw[i];
            ok = ss_eval(c, op, th, wt, &rt);
            if (rt < rmax && (ok || rt <= m->newton_abstol)) { taken = 1; break; }
            lam *= 0.5;
        }
        if (!taken) break;
        memcpy(w, wt, sizeof(double) * (size_t)n);
        rmax = rt;
        hist[(it + 1) % (HG_STALL_ITER + 1)] = rmax;
        c->newton_iters++;
        if (ok) {
            memcpy(dw, c->r, sizeof(double) * (size_t)n);
            hg_lu_solve(n, c->J, inst->iwork, dw);
        }
    }
    return rmax;
}

/* the native first guess at angle th: init_guess at the state with every finger at th (other inputs as set) */
static int ss_guess(ss_ctx *c, double th, double *w) {
    const hg_model *m = c->inst->m;
    memcpy(c->xg, c->inst->x, sizeof(double) * (size_t)m->nx);
    for (int k = 0; k < m->n_theta; k++) c->xg[m->theta_idx[k]] = th;
    return m->init_guess(c->xg, c->inst->u, c->inst->p, w);
}

/* the actuator that holds angle th, minus the given input, relative to (1 + |input|); NaN if no steady state
 * with theta fixed was found (z keeps the solution) */
static double ss_gap(ss_ctx *c, double th, double *z) {
    const hg_model *m = c->inst->m;
    const int n = m->nw;
    if (ss_guess(c, th, z)) return NAN;
    z[n - 1] = 0.0; /* the actuator's guess, as the native solve */
    double res = ss_newton(c, 1, th, z);
    /* where the first start fails: the component-declared further starts, in order (the native solve's) */
    for (int k = 0; k < m->n_retry && !(res <= m->accept_tol && isfinite(z[n - 1])); k++) {
        if (ss_guess(c, th, z)) return NAN;
        z[n - 1] = 0.0;
        z[m->retry_idx[k]] += m->retry_off[k];
        res = ss_newton(c, 1, th, z);
    }
    if (!(res <= m->accept_tol) || !isfinite(z[n - 1])) return NAN;
    const double a = c->inst->u[m->act_u];
    return (z[n - 1] - a) / (1.0 + fabs(a));
}

/* Brent's method for the gap's root in [a, b] (fa, fb of opposite signs); NaN if an evaluation failed */
static double ss_brent(ss_ctx *c, double a, double b, double fa, double fb) {
    const hg_model *m = c->inst->m;
    double cc = b, fc = fb, d = b - a, e = d;
    for (int it = 0; it < m->brent_max_iter; it++) {
        if ((fb > 0.0 && fc > 0.0) || (fb < 0.0 && fc < 0.0)) { cc = a; fc = fa; e = d = b - a; }
        if (fabs(fc) < fabs(fb)) { a = b; b = cc; cc = a; fa = fb; fb = fc; fc = fa; }
        const double tol = 2.0 * 2.220446049250313e-16 * fabs(b) + 0.5 * m->xtol, xm = 0.5 * (cc - b);
        if (fabs(xm) <= tol || fb == 0.0) return b;
        if (fabs(e) >= tol && fabs(fa) > fabs(fb)) {
            double s = fb / fa, p, q, r;
            if (a == cc) { p = 2.0 * xm * s; q = 1.0 - s; }
            else {
                q = fa / fc; r = fb / fc;
                p = s * (2.0 * xm * q * (q - r) - (b - a) * (r - 1.0));
                q = (q - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if (p > 0.0) q = -q;
            p = fabs(p);
            const double min1 = 3.0 * xm * q - fabs(tol * q), min2 = fabs(e * q);
            if (2.0 * p < (min1 < min2 ? min1 : min2)) { e = d; d = p / q; }
            else { d = xm; e = d; }
        } else {
            d = xm; e = d;
        }
        a = b; fa = fb;
        b += fabs(d) > tol ? d : (xm >= 0.0 ? tol : -tol);
        fb = ss_gap(c, b, c->z);
        if (!isfinite(fb)) return NAN;
    }
    return b;
}

/* the state at a converged full-problem w, and whether it is stable (max Re of the eigenvalues in *re) */
static int ss_stable(ss_ctx *c, const double *w, double *x, double *re, int *ok) {
    hg_instance *inst = c->inst;
    const hg_model *m = inst->m;
    const int nx = m->nx;
    if (m->init_x(w, inst->u, inst->p, x)) return 1;
    if (m->jac(x, inst->u, inst->p, c->A)) return 1;
    if (hg_eigenvalues(nx, c->A, c->wr, c->wi)) return 1;
    double remax = -HUGE_VAL, mag = 0.0;
    for (int i = 0; i < nx; i++) {
        if (c->wr[i] > remax) remax = c->wr[i];
        double a = hypot(c->wr[i], c->wi[i]);
        if (a > mag) mag = a;
    }
    *re = remax;
    *ok = remax <= m->eig_tol_abs + m->eig_tol_rel * mag;
    return 0;
}

#define RAD2DEG 57.29577951308232

/* the full problem from w (theta free, the actuator given): converged? */
static int ss_polish(ss_ctx *c, double *w) { return ss_newton(c, 0, 0.0, w) <= c->inst->m->accept_tol; }

/* the fixed-angle solution at a root is taken as the rest where the solve with theta free fails and the gap
 * there is at most this (relative; rest_select.POLISH_GAP) */
#define HG_POLISH_GAP 1e-9

static hg_status steady_state(hg_instance *inst) {
    const hg_model *m = inst->m;
    const int n = m->nw, nx = m->nx;
    double *b = inst->init_work;
    const double timeout = m->ns > 3 ? inst->solver[3] : m->timeout_s; /* solver.init_timeout */
    ss_ctx c = {inst, now_s() + timeout, 0, 0, 0, b, b + n, b + n + (size_t)n * n, b + 2 * n + (size_t)n * n,
                b + 3 * n + (size_t)n * n, NULL, NULL, NULL, NULL, NULL, NULL, NULL};
    c.xg = b + 4 * n + (size_t)n * n;
    c.A = c.xg + nx;
    c.wr = c.A + (size_t)nx * nx;
    c.wi = c.wr + nx;
    c.gaps = c.wi + nx;
    double *x = c.gaps + m->n_grid, *w = c.w;
    c.wt = x + nx;
    c.wfix = c.wt + n;
    double lo = m->theta_lo, hi = m->theta_hi;
    if (m->p_theta_min >= 0 && inst->p[m->p_theta_min] - m->stop_depth > lo) lo = inst->p[m->p_theta_min] - m->stop_depth;
    if (m->p_theta_max >= 0 && inst->p[m->p_theta_max] + m->stop_depth < hi) hi = inst->p[m->p_theta_max] + m->stop_depth;
    const int ng = m->n_grid;
    char rejected[400] = "";
    size_t rl = 0;
    int n_roots = 0, found = 0;
    double th_rest = 0.0, re_rest = 0.0;
    const char *how = "";
    int n_ok = 0;
    for (int g = 0; g < ng; g++) {
        const double th = lo + (hi - lo) * g / (ng > 1 ? ng - 1 : 1);
        c.gaps[g] = ss_gap(&c, th, c.z);
        n_ok += isfinite(c.gaps[g]) != 0;
        hg_logf(inst, HG_OK, "logSolver", "rest-state scan point %d: theta = %.17g rad, gap = %.17g", g, th, c.gaps[g]);
    }
    if (c.timed_out) goto timeout;
    hg_logf(inst, HG_OK, "logSolver", "rest-state scan: %d angles over [%.6g, %.6g] deg, %d with a steady state at a "
            "fixed angle; %s = %g", ng, lo * RAD2DEG, hi * RAD2DEG, n_ok, m->u_names[m->act_u], inst->u[m->act_u]);
    /* roots in scan order */
    for (int g = 0; g + 1 < ng && !found; g++) {
        const double ta = lo + (hi - lo) * g / (ng - 1), tb = lo + (hi - lo) * (g + 1) / (ng - 1);
        const double va = c.gaps[g], vb = c.gaps[g + 1];
        double th;
        if (!isfinite(va)) continue;
        if (fabs(va) <= m->zero_rel) th = ta;
        else if (isfinite(vb) && va * vb < 0.0) th = ss_brent(&c, ta, tb, va, vb);
        else continue;
        if (c.timed_out) goto timeout;
        if (!isfinite(th)) continue;
        const double gap_th = ss_gap(&c, th, c.z);
        if (c.timed_out) goto timeout;
        if (!isfinite(gap_th)) continue;
        memcpy(w, c.z, sizeof(double) * (size_t)n);
        w[n - 1] = th;
        memcpy(c.wfix, w, sizeof(double) * (size_t)n);
        if (!ss_polish(&c, w)) {
            if (c.timed_out) goto timeout;
            /* the solve with theta free left the branch (the ball's contact point jumps between the pad face and
             * the tip edge): the fixed-angle solve at Brent's root is the rest already when it holds the input */
            if (!(fabs(gap_th) <= HG_POLISH_GAP)) continue;
            memcpy(w, c.wfix, sizeof(double) * (size_t)n);
        }
        n_roots++;
        double re;
        int ok;
        if (ss_stable(&c, w, x, &re, &ok)) goto eval_fail;
        if (ok) { found = 1; th_rest = w[n - 1]; re_rest = re; how = "scan"; break; }
        if (rl < sizeof rejected - 80)
            rl += (size_t)snprintf(rejected + rl, sizeof rejected - rl, "%s%.2f deg (eigenvalue with real part %+.3g 1/s)",
                                   rl ? ", " : "", w[n - 1] * RAD2DEG, re);
    }
    /* against a joint stop, beyond the scan */
    for (int end = 0; end < 2 && !found; end++) {
        const double gap = end == 0 ? c.gaps[0] : c.gaps[ng - 1], th0 = end == 0 ? lo : hi;
        if (!isfinite(gap) || (end == 0 ? !(gap > 0.0) : !(gap < 0.0))) continue;
        if (ss_guess(&c, th0, w)) goto eval_fail;
        if (!ss_polish(&c, w)) { if (c.timed_out) goto timeout; continue; }
        if (end == 0 ? !(w[n - 1] < lo) : !(w[n - 1] > hi)) continue;
        n_roots++;
        double re;
        int ok;
        if (ss_stable(&c, w, x, &re, &ok)) goto eval_fail;
        if (ok) { found = 1; th_rest = w[n - 1]; re_rest = re; how = end == 0 ? "against the lower joint stop" : "against the upper joint stop"; break; }
        if (rl < sizeof rejected - 80)
            rl += (size_t)snprintf(rejected + rl, sizeof rejected - rl, "%s%.2f deg (eigenvalue with real part %+.3g 1/s)",
                                   rl ? ", " : "", w[n - 1] * RAD2DEG, re);
    }
    if (!found) {
        hg_logf(inst, HG_ERROR, "logStatusError",
                "steady-state initialisation failed: no stable steady state with the finger angle in [%.4g, %.4g] deg or "
                "against a joint stop for the inputs and parameters set (%s%s; %d Newton solves); check the inputs "
                "(e.g. %s = %g) and parameters, or set init = start-values to start from the states' start values",
                lo * RAD2DEG, hi * RAD2DEG, n_roots ? "its steady states are unstable: " : "no steady state found",
                rejected, c.newton_solves, m->nu > 0 ? m->u_names[0] : "-", m->nu > 0 ? inst->u[0] : 0.0);
        return HG_ERROR;
    }
    /* the solve balances finger 1 (the others are the same equation under symmetric loads): check all */
    if (m->ode(x, inst->u, inst->p, inst->xdot)) goto eval_fail;
    for (int i = 0; i < nx; i++)
        if (!isfinite(inst->xdot[i]) || fabs(inst->xdot[i]) > 1e-6 * m->x_nominal[i]) {
            hg_logf(inst, HG_ERROR, "logStatusError",
                    "steady-state initialisation failed: at the solution (finger angle %.6g deg) der(%s) = %.3g, not 0: "
                    "the inputs have no steady state with every finger at the same angle (asymmetric loads such as F_h); "
                    "set init = start-values",
                    th_rest * RAD2DEG, m->x_names[i], inst->xdot[i]);
            return HG_ERROR;
        }
    memcpy(inst->x, x, sizeof(double) * (size_t)nx);
    hg_logf(inst, HG_OK, "logEvents", "steady-state initialisation: finger angle %.9g deg (%s), largest real part of "
            "the eigenvalues %.6g 1/s, %d Newton solves, %d iterations%s%s", th_rest * RAD2DEG, how, re_rest,
            c.newton_solves, c.newton_iters, rl ? "; passed over unstable steady states at " : "", rejected);
    return HG_OK;
timeout:
    hg_logf(inst, HG_ERROR, "logStatusError", "steady-state initialisation failed: gave up after %g s (time-out of the "
            "rest-state search, %d Newton solves; solver.init_timeout); set init = start-values to start from the "
            "states' start values", timeout, c.newton_solves);
    return HG_ERROR;
eval_fail:
    hg_logf(inst, HG_ERROR, "logStatusError", "steady-state initialisation failed: the model could not be evaluated");
    return HG_ERROR;
}

/* a value set after a solve in initialisation mode: the states go back to their start values as set */
static void invalidate_init(hg_instance *inst) {
    if (inst->h.init_valid && inst->h.state == HG_ST_INIT) memcpy(inst->x, inst->x_set, sizeof(double) * (size_t)inst->m->nx);
    inst->h.init_valid = 0;
    inst->h.outputs_valid = 0;
}

/* the initialisation mode in force: the Integer parameter init_mode (0 = as init) or the enumeration init */
static int init_mode(const hg_instance *inst) {
    if (inst->m->ne <= 0) return 0;
    if (inst->m->ne > 1 && (int)inst->e[1] != 0) return (int)inst->e[1];
    return (int)inst->e[0];
}

/* in initialisation mode with init = steady-state: solve for the values set so far, once (cached until a
 * state, input, parameter or the mode is set) -- the initial unknowns read there are the computed ones */
static hg_status ensure_init(hg_instance *inst) {
    if (inst->m->nw <= 0 || init_mode(inst) != HG_INIT_STEADY_STATE || inst->h.init_valid) return HG_OK;
    memcpy(inst->x_set, inst->x, sizeof(double) * (size_t)inst->m->nx);
    hg_status st = steady_state(inst);
    if (st != HG_OK) return st;
    inst->h.init_valid = 1;
    inst->h.outputs_valid = 0;
    return HG_OK;
}

hg_status hg_exit_init(hg_instance *inst) {
    hg_status s0 = ensure_init(inst);
    if (s0 != HG_OK) return s0;
    hg_status st = check_domain(inst, inst->x, 1);
    if (st != HG_OK) return st;
    if (inst->m->nz > 0) {
        if (!(sample_time(inst) > 0.0)) {
            hg_logf(inst, HG_ERROR, "logStatusError", "sample rate must be > 0");
            return HG_ERROR;
        }
        inst->h.tick = 0;
        inst->h.z_pending = 1; /* first tick at the start time */
    }
    inst->h.outputs_valid = 0;
    inst->h.state = inst->kind == HG_ME ? HG_ST_EVENT : HG_ST_STEP; /* outputs of the running model from here */
    st = ensure_outputs(inst);
    if (st != HG_OK) {
        inst->h.state = HG_ST_INIT;
        return st;
    }
    inst->h.last_ok_time = inst->h.time;
    inst->h.init_valid = 0; /* the solve belongs to initialisation mode only */
    return HG_OK;
}

hg_status hg_terminate(hg_instance *inst) {
    inst->h.state = HG_ST_TERMINATED;
    return HG_OK;
}

typedef enum { K_TIME, K_X, K_DX, K_U, K_Y, K_P, K_S, K_Z, K_E, K_BAD } vr_kind;

static vr_kind classify(const hg_model *m, unsigned vr, int *idx) {
    if (vr == 0) { *idx = 0; return K_TIME; }
    struct { unsigned lo; int n; vr_kind k; } r[] = {
        {hg_vr_x(m), m->nx, K_X}, {hg_vr_dx(m), m->nx, K_DX}, {hg_vr_u(m), m->nu, K_U}, {hg_vr_y(m), m->ny, K_Y},
        {hg_vr_p(m), m->np, K_P}, {hg_vr_s(m), m->ns, K_S}, {hg_vr_z(m), m->nz, K_Z}, {hg_vr_e(m), m->ne, K_E}};
    for (size_t j = 0; j < sizeof r / sizeof r[0]; j++)
        if (vr >= r[j].lo && vr < r[j].lo + (unsigned)r[j].n) { *idx = (int)(vr - r[j].lo); return r[j].k; }
    *idx = -1;
    return K_BAD;
}

hg_status hg_get_real(hg_instance *inst, const unsigned *vr, size_t n, double *v) {
    const hg_model *m = inst->m;
    if (n > 0 && (!vr || !v)) { hg_logf(inst, HG_ERROR, "logStatusError", "get: NULL array"); return HG_ERROR; }
    int need_eval = 0;
    for (size_t k = 0; k < n; k++) {
        int i;
        vr_kind kd = classify(m, vr[k], &i);
        if (kd == K_BAD) { hg_logf(inst, HG_ERROR, "logStatusError", "get: unknown value reference %u", vr[k]); return HG_ERROR; }
        if (kd == K_DX || kd == K_Y) need_eval = 1;
    }
    if (inst->h.state == HG_ST_INIT) { /* the initial unknowns read in initialisation mode are computed */
        int unknown = 0;
        for (size_t k = 0; k < n; k++) {
            int i;
            vr_kind kd = classify(m, vr[k], &i);
            unknown |= kd == K_X || kd == K_DX || kd == K_Y;
        }
        hg_status st = unknown ? ensure_init(inst) : HG_OK;
        if (st != HG_OK) return st;
    }
    if (need_eval) {
        hg_status st = ensure_outputs(inst);
        if (st != HG_OK) return st;
    }
    for (size_t k = 0; k < n; k++) {
        int i;
        switch (classify(m, vr[k], &i)) {
        case K_TIME: v[k] = inst->h.time; break;
        case K_X: v[k] = inst->x[i]; break;
        case K_DX: v[k] = inst->xdot[i]; break;
        case K_U: v[k] = inst->u[i]; break;
        case K_Y: v[k] = inst->y[i]; break;
        case K_P: v[k] = inst->p[i]; break;
        case K_S: v[k] = inst->solver[i]; break;
        case K_Z: v[k] = inst->z[i]; break;
        case K_E:
            hg_logf(inst, HG_ERROR, "logStatusError", "get: %s is an enumeration (get it as an integer)", m->e_names[i]);
            return HG_ERROR;
        default: return HG_ERROR;
        }
    }
    return HG_OK;
}

/* FMI's min and max are inclusive: the FMU accepts exactly the values its modelDescription allows */
static int in_bounds(double v, double lo, double hi) { return isfinite(v) && v >= lo && v <= hi; }

hg_status hg_set_real(hg_instance *inst, const unsigned *vr, size_t n, const double *v) {
    const hg_model *m = inst->m;
    const int before_init = HG_ST_INSTANTIATED | HG_ST_INIT;
    const int s = inst->h.state;
    if (n > 0 && (!vr || !v)) { hg_logf(inst, HG_ERROR, "logStatusError", "set: NULL array"); return HG_ERROR; }
    /* validate everything first: a rejected call changes nothing */
    for (size_t k = 0; k < n; k++) {
        int i;
        vr_kind kd = classify(m, vr[k], &i);
        switch (kd) {
        case K_X:
            if (!(s & before_init)) goto wrong_state;
            if (!isfinite(v[k])) { hg_logf(inst, HG_ERROR, "logStatusError", "set: %s = %g is not finite", m->x_names[i], v[k]); return HG_ERROR; }
            break;
        case K_U:
            if (!(s & (before_init | HG_ST_EVENT | HG_ST_CONT | HG_ST_STEP))) goto wrong_state;
            if (!in_bounds(v[k], m->u_min[i], m->u_max[i])) {
                hg_logf(inst, HG_ERROR, "logStatusError", "set: input %s = %g is outside [%g, %g] or not finite",
                        m->u_names[i], v[k], m->u_min[i], m->u_max[i]);
                return HG_ERROR;
            }
            break;
        case K_P:
            if (!(s & (before_init | HG_ST_EVENT | HG_ST_STEP))) goto wrong_state;
            if (!in_bounds(v[k], m->p_min[i], m->p_max[i])) {
                hg_logf(inst, HG_ERROR, "logStatusError", "set: parameter %s = %.17g is outside [%.17g, %.17g] or not finite",
                        m->p_names[i], v[k], m->p_min[i], m->p_max[i]);
                return HG_ERROR;
            }
            if (!m->p_tunable[i] && !(s & before_init)) { /* fixed parameter */
                hg_logf(inst, HG_ERROR, "logStatusError", "set: parameter %s is fixed (it sets the geometry or the oil "
                        "volumes, which the initialisation balances): set it before ExitInitializationMode", m->p_names[i]);
                return HG_ERROR;
            }
            break;
        case K_S:
            if (!(s & (before_init | HG_ST_STEP))) goto wrong_state;
            if (!in_bounds(v[k], m->s_min[i], m->s_max[i])) {
                hg_logf(inst, HG_ERROR, "logStatusError", "set: %s = %g is outside [%g, %g] or not finite", m->s_names[i],
                        v[k], m->s_min[i], m->s_max[i]);
                return HG_ERROR;
            }
            break;
        case K_Z:
            if (!(s & before_init)) goto wrong_state;
            if (!isfinite(v[k])) { hg_logf(inst, HG_ERROR, "logStatusError", "set: discrete state %u = %g is not finite", vr[k], v[k]); return HG_ERROR; }
            break;
        case K_E:
            hg_logf(inst, HG_ERROR, "logStatusError", "set: %s is an enumeration (set it as an integer)", m->e_names[i]);
            return HG_ERROR;
        case K_TIME: case K_DX: case K_Y:
            hg_logf(inst, HG_ERROR, "logStatusError", "set: value reference %u is not settable (time, derivative or output)", vr[k]);
            return HG_ERROR;
        default:
            hg_logf(inst, HG_ERROR, "logStatusError", "set: unknown value reference %u", vr[k]);
            return HG_ERROR;
        }
        continue;
    wrong_state:
        hg_logf(inst, HG_ERROR, "logStatusError", "set: value reference %u must not be set in state '%s'", vr[k], state_name(s));
        return HG_ERROR;
    }
    if (n) invalidate_init(inst);
    for (size_t k = 0; k < n; k++) {
        int i;
        switch (classify(m, vr[k], &i)) {
        case K_X: inst->x[i] = v[k]; break;
        case K_U: inst->u[i] = v[k]; break;
        case K_P: inst->p[i] = v[k]; break;
        case K_S: inst->solver[i] = v[k]; break;
        case K_Z: inst->z[i] = v[k]; break;
        default: break;
        }
    }
    if (n) inst->h.outputs_valid = 0;
    return HG_OK;
}

/* enumerations (the initialisation mode): FMI 2 Integer / FMI 3 Int64 access */
hg_status hg_get_int(hg_instance *inst, const unsigned *vr, size_t n, long long *v) {
    const hg_model *m = inst->m;
    if (n > 0 && (!vr || !v)) { hg_logf(inst, HG_ERROR, "logStatusError", "get: NULL array"); return HG_ERROR; }
    for (size_t k = 0; k < n; k++) {
        int i;
        if (classify(m, vr[k], &i) != K_E) {
            hg_logf(inst, HG_ERROR, "logStatusError", "get: value reference %u is not an enumeration or integer", vr[k]);
            return HG_ERROR;
        }
        v[k] = (long long)inst->e[i];
    }
    return HG_OK;
}

hg_status hg_set_int(hg_instance *inst, const unsigned *vr, size_t n, const long long *v) {
    const hg_model *m = inst->m;
    if (n > 0 && (!vr || !v)) { hg_logf(inst, HG_ERROR, "logStatusError", "set: NULL array"); return HG_ERROR; }
    for (size_t k = 0; k < n; k++) {
        int i;
        if (classify(m, vr[k], &i) != K_E) {
            hg_logf(inst, HG_ERROR, "logStatusError", "set: value reference %u is not an enumeration or integer", vr[k]);
            return HG_ERROR;
        }
        if (!(inst->h.state & (HG_ST_INSTANTIATED | HG_ST_INIT))) {
            hg_logf(inst, HG_ERROR, "logStatusError", "set: %s is fixed: set it before initialisation ends", m->e_names[i]);
            return HG_ERROR;
        }
        if (v[k] < m->e_min[i] || v[k] > m->e_max[i]) {
            hg_logf(inst, HG_ERROR, "logStatusError", "set: %s = %lld is not one of its items (%d..%d)", m->e_names[i], v[k],
                    m->e_min[i], m->e_max[i]);
            return HG_ERROR;
        }
    }
    if (n) invalidate_init(inst);
    for (size_t k = 0; k < n; k++) {
        int i;
        classify(m, vr[k], &i);
        inst->e[i] = (double)v[k];
    }
    return HG_OK;
}

/* ---------------------------------------------------------------------------------------------- ME */
hg_status hg_set_time(hg_instance *inst, double t) {
    if (!isfinite(t)) { hg_logf(inst, HG_ERROR, "logStatusError", "set time: %g is not finite", t); return HG_ERROR; }
    inst->h.time = t;
    inst->h.outputs_valid = 0;
    return HG_OK;
}

static hg_status check_n(hg_instance *inst, const char *fn, size_t n, size_t want, const void *ptr) {
    if (n != want || (want > 0 && !ptr)) {
        hg_logf(inst, HG_ERROR, "logStatusError", "%s: got %zu values (pointer %p), the model has %zu", fn, n, ptr, want);
        return HG_ERROR;
    }
    return HG_OK;
}

hg_status hg_set_states(hg_instance *inst, const double *x, size_t n) {
    if (check_n(inst, "set continuous states", n, (size_t)inst->m->nx, x)) return HG_ERROR;
    for (size_t i = 0; i < n; i++)
        if (!isfinite(x[i])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "set continuous states: %s = %g is not finite", inst->m->x_names[i], x[i]);
            return HG_ERROR;
        }
    invalidate_init(inst);
    memcpy(inst->x, x, sizeof(double) * n);
    return HG_OK;
}

hg_status hg_get_states(hg_instance *inst, double *x, size_t n) {
    if (check_n(inst, "get continuous states", n, (size_t)inst->m->nx, x)) return HG_ERROR;
    if (inst->h.state == HG_ST_INIT && ensure_init(inst) != HG_OK) return HG_ERROR;
    memcpy(x, inst->x, sizeof(double) * n);
    return HG_OK;
}

hg_status hg_get_derivatives(hg_instance *inst, double *dx, size_t n) {
    if (check_n(inst, "get derivatives", n, (size_t)inst->m->nx, dx)) return HG_ERROR;
    if (inst->h.state == HG_ST_INIT && ensure_init(inst) != HG_OK) return HG_ERROR;
    hg_status st = ensure_outputs(inst);
    if (st != HG_OK) return st;
    memcpy(dx, inst->xdot, sizeof(double) * n);
    return HG_OK;
}

hg_status hg_get_nominals(hg_instance *inst, double *v, size_t n) {
    if (check_n(inst, "get nominals", n, (size_t)inst->m->nx, v)) return HG_ERROR;
    memcpy(v, inst->m->x_nominal, sizeof(double) * n);
    return HG_OK;
}

hg_status hg_completed_step(hg_instance *inst, int *terminate) {
    hg_status st = check_domain(inst, inst->x, inst->h.time == inst->h.t_start);
    if (terminate) *terminate = st != HG_OK;
    if (st == HG_OK) inst->h.last_ok_time = inst->h.time;
    return st;
}

/* ---------------------------------------------------------------------------------------------- CS */
static void commit_tick(hg_instance *inst) {
    const hg_model *m = inst->m;
    /* the pending tick's update uses the inputs as they are now */
    m->update(inst->z, inst->u, inst->p, inst->z_next, inst->y_hold);
    memcpy(inst->z, inst->z_next, sizeof(double) * m->nz);
    inst->h.z_pending = 0;
    inst->h.tick++;
    inst->h.outputs_valid = 0;
}

hg_status hg_do_step(hg_instance *inst, double t, double h) {
    const hg_model *m = inst->m;
    if (!isfinite(t) || !isfinite(h) || !(h > 0.0)) {
        hg_logf(inst, HG_ERROR, "logStatusError", "do step: communication step %g s from t = %g s is not valid (need h > 0)", h, t);
        return HG_ERROR;
    }
    if (!near(t, inst->h.time, fabs(t))) {
        hg_logf(inst, HG_ERROR, "logStatusError", "do step: communication point %.12g s differs from the FMU's time %.12g s", t, inst->h.time);
        return HG_ERROR;
    }
    const double t_end = inst->h.time + h;
    if (inst->h.stop_defined && t_end > inst->h.t_stop + 1e-9 * (fabs(inst->h.t_stop) > 1 ? fabs(inst->h.t_stop) : 1)) {
        hg_logf(inst, HG_ERROR, "logStatusError", "do step: t + h = %.12g s is past the stop time %.12g s", t_end, inst->h.t_stop);
        return HG_ERROR;
    }
    const double rtol = inst->h.tol_exp > 0.0 && inst->h.tol_exp < inst->solver[0] ? inst->h.tol_exp : inst->solver[0];
    hg_ros_options o = {rtol, inst->solver[1], inst->solver[2], HG_MAX_STEPS};
    double tc = inst->h.time;
    while (tc < t_end && !near(tc, t_end, fabs(t_end))) {
        double tn = t_end;
        if (m->nz > 0) {
            if (inst->h.z_pending) commit_tick(inst);
            double tk = tick_time(inst, inst->h.tick);
            if (tk < tn && !near(tk, tn, fabs(tn))) tn = tk;
        }
        if (m->nx > 0) {
            char msg[512] = "";
            double reached = tc;
            int rc = hg_ros_integrate(m, inst->x, inst->u, inst->p, tc, tn, &o, &inst->h.h_est, inst->work, &inst->h.stats,
                                      &reached, msg, sizeof msg);
            if (rc) {
                inst->h.time = reached;
                inst->h.last_ok_time = reached;
                inst->h.outputs_valid = 0;
                hg_logf(inst, HG_DISCARD, "logStatusDiscard", "do step from t = %.9g s, h = %.9g s failed: %s", t, h, msg);
                return HG_DISCARD;
            }
        }
        tc = tn;
        if (m->nz > 0 && near(tc, tick_time(inst, inst->h.tick), fabs(tc))) inst->h.z_pending = 1;
    }
    inst->h.time = t_end;
    inst->h.last_ok_time = t_end;
    inst->h.outputs_valid = 0;
    if (m->nz > 0 && near(t_end, tick_time(inst, inst->h.tick), fabs(t_end))) inst->h.z_pending = 1;
    return ensure_outputs(inst) == HG_OK ? HG_OK : HG_DISCARD;
}

/* ------------------------------------------------------------------------------- derivatives */
hg_status hg_directional(hg_instance *inst, const unsigned *unknowns, size_t nun, const unsigned *knowns, size_t nk,
                         const double *seed, double *sens) {
    const hg_model *m = inst->m;
    if (!m->dir) { hg_logf(inst, HG_ERROR, "logStatusError", "this model provides no directional derivatives"); return HG_ERROR; }
    if ((nun && (!unknowns || !sens)) || (nk && (!knowns || !seed))) {
        hg_logf(inst, HG_ERROR, "logStatusError", "directional derivative: NULL array");
        return HG_ERROR;
    }
    double *dx = inst->tmp, *du = dx + m->nx, *dp = du + m->nu, *dxdot = dp + m->np, *dy = dxdot + m->nx;
    memset(inst->tmp, 0, sizeof(double) * (size_t)(2 * m->nx + m->nu + m->np + m->ny));
    for (size_t k = 0; k < nk; k++) {
        int i;
        switch (classify(m, knowns[k], &i)) {
        case K_X: dx[i] += seed[k]; break;
        case K_U: du[i] += seed[k]; break;
        case K_P: dp[i] += seed[k]; break;
        default:
            hg_logf(inst, HG_ERROR, "logStatusError", "directional derivative: value reference %u is not a state, input or parameter", knowns[k]);
            return HG_ERROR;
        }
        if (!isfinite(seed[k])) { hg_logf(inst, HG_ERROR, "logStatusError", "directional derivative: seed %g is not finite", seed[k]); return HG_ERROR; }
    }
    for (size_t k = 0; k < nun; k++) {
        int i;
        vr_kind kd = classify(m, unknowns[k], &i);
        if (kd != K_DX && kd != K_Y) {
            hg_logf(inst, HG_ERROR, "logStatusError", "directional derivative: value reference %u is not a derivative or output", unknowns[k]);
            return HG_ERROR;
        }
    }
    if (m->dir(inst->x, inst->u, inst->p, dx, du, dp, dxdot, dy)) {
        hg_logf(inst, HG_ERROR, "logStatusError", "directional derivative: evaluation failed");
        return HG_ERROR;
    }
    for (size_t k = 0; k < nun; k++) {
        int i;
        vr_kind kd = classify(m, unknowns[k], &i);
        sens[k] = kd == K_DX ? dxdot[i] : dy[i];
        if (!isfinite(sens[k])) { hg_logf(inst, HG_ERROR, "logStatusError", "directional derivative is not finite"); return HG_ERROR; }
    }
    return HG_OK;
}

/* ------------------------------------------------------------------------------- FMU state */
typedef struct {
    unsigned magic;
    unsigned ndyn;
    char token[64];
    hg_dynamic_header h;
} hg_snap;

size_t hg_state_size(const hg_instance *inst) { return sizeof(hg_snap) + sizeof(double) * inst->ndyn; }

static void snap_fill(const hg_instance *inst, hg_snap *s) {
    memset(s, 0, sizeof *s);
    s->magic = HG_STATE_MAGIC;
    s->ndyn = (unsigned)inst->ndyn;
    strncpy(s->token, inst->m->token, sizeof s->token - 1);
    s->h = inst->h;
    memcpy((char *)s + sizeof *s, inst->dyn, sizeof(double) * inst->ndyn);
}

static hg_status snap_check(hg_instance *inst, const hg_snap *s) {
    if (!s || s->magic != HG_STATE_MAGIC || s->ndyn != inst->ndyn || strncmp(s->token, inst->m->token, sizeof s->token - 1) != 0) {
        hg_logf(inst, HG_ERROR, "logStatusError", "FMU state does not belong to this model");
        return HG_ERROR;
    }
    return HG_OK;
}

hg_status hg_state_get(hg_instance *inst, void **state) {
    if (!state) { hg_logf(inst, HG_ERROR, "logStatusError", "get FMU state: NULL pointer"); return HG_ERROR; }
    hg_snap *s = *state;
    if (s && snap_check(inst, s) != HG_OK) return HG_ERROR; /* reuse an existing state of this model */
    if (!s) s = malloc(hg_state_size(inst));
    if (!s) { hg_logf(inst, HG_ERROR, "logStatusError", "get FMU state: out of memory"); return HG_ERROR; }
    snap_fill(inst, s);
    *state = s;
    return HG_OK;
}

hg_status hg_state_set(hg_instance *inst, const void *state) {
    const hg_snap *s = state;
    if (snap_check(inst, s) != HG_OK) return HG_ERROR;
    inst->h = s->h;
    memcpy(inst->dyn, (const char *)s + sizeof *s, sizeof(double) * inst->ndyn);
    return HG_OK;
}

hg_status hg_state_free(hg_instance *inst, void **state) {
    (void)inst;
    if (state) { free(*state); *state = NULL; }
    return HG_OK;
}

hg_status hg_state_serialize(hg_instance *inst, const void *state, char *buf, size_t size) {
    if (snap_check(inst, state) != HG_OK) return HG_ERROR;
    if (!buf || size < hg_state_size(inst)) {
        hg_logf(inst, HG_ERROR, "logStatusError", "serialize FMU state: buffer of %zu bytes, need %zu", size, hg_state_size(inst));
        return HG_ERROR;
    }
    memcpy(buf, state, hg_state_size(inst));
    return HG_OK;
}

hg_status hg_state_deserialize(hg_instance *inst, const char *buf, size_t size, void **state) {
    if (!buf || !state || size != hg_state_size(inst)) {
        hg_logf(inst, HG_ERROR, "logStatusError", "deserialize FMU state: %zu bytes, need %zu", size, hg_state_size(inst));
        return HG_ERROR;
    }
    hg_snap *s = malloc(size);
    if (!s) return HG_ERROR;
    memcpy(s, buf, size);
    if (snap_check(inst, s) != HG_OK) { free(s); return HG_ERROR; }
    if (*state) free(*state);
    *state = s;
    return HG_OK;
}
