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

void hg_logf(hg_instance *inst, hg_status st, const char *category, const char *fmt, ...) {
    if (!inst || !inst->log) return;
    if (st < HG_DISCARD && !inst->logging_on) return;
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
    inst->name = malloc(strlen(name) + 1);
    inst->ndyn = (size_t)(2 * m->nx + m->nu + m->np + m->ns + m->ne + 2 * m->nz + 2 * m->ny);
    inst->dyn = calloc(inst->ndyn + 1, sizeof(double));
    size_t nwork = hg_ros_work_size(m->nx), nw = (size_t)m->nw;
    if (nwork < nw * nw + 4 * nw + (size_t)m->nx) nwork = nw * nw + 4 * nw + (size_t)m->nx; /* Newton scratch */
    inst->work = calloc(nwork + 1, sizeof(double));
    inst->iwork = calloc(nw + 1, sizeof(int));
    inst->tmp = calloc((size_t)(2 * (m->nx + m->nu + m->np) + m->nx + m->ny + 1), sizeof(double));
    if (!inst->name || !inst->dyn || !inst->work || !inst->tmp || !inst->iwork) { hg_free(inst); return NULL; }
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
        if (m->x_min_msg[i] && !(x[i] > m->x_min[i])) {
            if (at_start && m->x_start_msg[i])
                hg_logf(inst, HG_ERROR, "logStatusError", "%s at t = %.9g s (%s = %g, must be > %g)", m->x_start_msg[i],
                        inst->h.time, m->x_names[i], x[i], m->x_min[i]);
            else
                hg_logf(inst, HG_ERROR, "logStatusError", "%s at t = %.9g s (%s = %g)", m->x_min_msg[i], inst->h.time,
                        m->x_names[i], x[i]);
            return HG_ERROR;
        }
    }
    return HG_OK;
}

/* ------------------------------------------------------------------------ steady-state initialisation */
/* Newton's method on init_res(w) = 0 from w (the native PlantModel.operating_point's settings: full steps,
 * stop at max|r| <= abstol or max|dw| <= steptol, at most max_iter iterations; a step onto an unusable
 * point -- non-finite residual, singular Jacobian -- is halved, see below). Returns max|r| at the
 * final w (HUGE_VAL if an evaluation failed or the Jacobian was singular). */
/* the residual at w is finite and its Jacobian can be factored (clobbers the residual/Jacobian scratch) */
static int usable_point(hg_instance *inst, const double *w) {
    const hg_model *m = inst->m;
    const int n = m->nw;
    double *r = inst->work, *J = r + n;
    if (m->init_res(w, inst->u, inst->p, r, J)) return 0;
    for (int i = 0; i < n; i++)
        if (!isfinite(r[i])) return 0;
    return hg_lu_factor(n, J, inst->iwork) == 0;
}

static double newton(hg_instance *inst, double *w, int *iters) {
    const hg_model *m = inst->m;
    const int n = m->nw;
    double *r = inst->work, *J = r + n, *dw = J + (size_t)n * n;
    *iters = 0;
    for (int it = 0; it <= m->newton_max_iter; it++) {
        if (m->init_res(w, inst->u, inst->p, r, J)) return HUGE_VAL;
        double rmax = 0.0;
        for (int i = 0; i < n; i++) {
            if (!isfinite(r[i])) return HUGE_VAL;
            if (fabs(r[i]) > rmax) rmax = fabs(r[i]);
        }
        if (rmax <= m->newton_abstol || it == m->newton_max_iter) return rmax;
        if (hg_lu_factor(n, J, inst->iwork)) return HUGE_VAL;
        memcpy(dw, r, sizeof(double) * (size_t)n);
        hg_lu_solve(n, J, inst->iwork, dw);
        double step = 0.0, lam = 1.0;
        for (int i = 0; i < n; i++) {
            w[i] -= dw[i];
            if (fabs(dw[i]) > step) step = fabs(dw[i]);
        }
        /* a full step onto a point where the residual is not finite or its Jacobian is singular (e.g. the
         * ball body lifted off the pads: its height no longer meets a force) is halved until it is not, at
         * most 30 times; any other step is the native solver's full Newton step */
        for (int h = 0; h < 30 && !usable_point(inst, w); h++) {
            lam *= 0.5;
            for (int i = 0; i < n; i++) w[i] += lam * dw[i];
        }
        step *= lam;
        *iters = it + 1;
        if (!(step > m->newton_steptol)) {
            if (m->init_res(w, inst->u, inst->p, r, J)) return HUGE_VAL;
            rmax = 0.0;
            for (int i = 0; i < n; i++) rmax = fmax(rmax, isfinite(r[i]) ? fabs(r[i]) : HUGE_VAL);
            return rmax;
        }
    }
    return HUGE_VAL;
}

#define RAD2DEG 57.29577951308232

/* the steady state for the parameters and inputs set: the same residual, guess and fallback as the
 * native PlantModel.operating_point / rest_state (the unknown is the finger angle, the actuator input
 * is given) */
static hg_status steady_state(hg_instance *inst) {
    const hg_model *m = inst->m;
    const int n = m->nw;
    double *w = inst->work + (size_t)n * n + 2 * (size_t)n, *xg = w + n;
    double th0 = 0.0;
    for (int k = 0; k < m->n_theta; k++) th0 += inst->x[m->theta_idx[k]];
    th0 /= m->n_theta > 0 ? m->n_theta : 1;
    int iters = 0, tries = 1;
    if (m->init_guess(inst->x, inst->u, inst->p, w)) goto eval_fail;
    double res = newton(inst, w, &iters), res_first = res, th_first = w[n - 1];
    /* a solution counts if its residual is small and its angle lies in the native rest_state's search
     * interval [theta_lo, theta_hi] (Newton can land on unphysical roots, e.g. a negative bend) */
#define ACCEPTED (res <= m->accept_tol && w[n - 1] >= m->theta_lo - 1e-9 && w[n - 1] <= m->theta_hi + 1e-9)
    /* fallback: Newton from each angle of the native rest_state's scan, lowest first */
    for (int g = 0; !ACCEPTED && g < m->n_grid; g++) {
        double th_try = m->theta_lo + (m->theta_hi - m->theta_lo) * g / (m->n_grid > 1 ? m->n_grid - 1 : 1);
        memcpy(xg, inst->x, sizeof(double) * (size_t)m->nx);
        for (int k = 0; k < m->n_theta; k++) xg[m->theta_idx[k]] = th_try;
        if (m->init_guess(xg, inst->u, inst->p, w)) goto eval_fail;
        res = newton(inst, w, &iters);
        tries++;
    }
    if (!ACCEPTED) {
        char first[160];
        if (res_first == HUGE_VAL)
            snprintf(first, sizeof first, "did not converge (singular Jacobian or a non-finite residual)");
        else if (res_first <= m->accept_tol)
            snprintf(first, sizeof first, "converged to an angle of %.4g deg, outside [%.4g, %.4g] deg", th_first * RAD2DEG,
                     m->theta_lo * RAD2DEG, m->theta_hi * RAD2DEG);
        else
            snprintf(first, sizeof first, "ended at residual %.3g", res_first);
        hg_logf(inst, HG_ERROR, "logStatusError",
                "steady-state initialisation failed: no steady state with the finger angle in [%.4g, %.4g] deg for the "
                "inputs and parameters set (Newton's method from the start angle %.4g deg %s, and from %d start angles "
                "across that interval found none; tolerance %.3g); check the inputs (e.g. %s = %g) and parameters, or set "
                "init = start-values to start from the states' start values",
                m->theta_lo * RAD2DEG, m->theta_hi * RAD2DEG, th0 * RAD2DEG, first, m->n_grid, m->accept_tol,
                m->nu > 0 ? m->u_names[0] : "-", m->nu > 0 ? inst->u[0] : 0.0);
        return HG_ERROR;
    }
#undef ACCEPTED
    double *x = xg;
    if (m->init_x(w, inst->u, inst->p, x)) goto eval_fail;
    /* the solve balances finger 1 (the others are the same equation under symmetric loads): check all */
    if (m->ode(x, inst->u, inst->p, inst->xdot)) goto eval_fail;
    for (int i = 0; i < m->nx; i++)
        if (!isfinite(inst->xdot[i]) || fabs(inst->xdot[i]) > 1e-6 * m->x_nominal[i]) {
            hg_logf(inst, HG_ERROR, "logStatusError",
                    "steady-state initialisation failed: at the solution (finger angle %.6g deg) der(%s) = %.3g, not 0: "
                    "the inputs have no steady state with every finger at the same angle (asymmetric loads such as F_h); "
                    "set init = start-values",
                    w[n - 1] * RAD2DEG, m->x_names[i], inst->xdot[i]);
            return HG_ERROR;
        }
    memcpy(inst->x, x, sizeof(double) * (size_t)m->nx);
    hg_logf(inst, HG_OK, "logEvents", "steady-state initialisation: finger angle %.9g deg, residual %.3g, %d Newton "
            "iterations (%d start guess%s)", w[n - 1] * RAD2DEG, res, iters, tries, tries > 1 ? "es" : "");
    return HG_OK;
eval_fail:
    hg_logf(inst, HG_ERROR, "logStatusError", "steady-state initialisation failed: the model could not be evaluated");
    return HG_ERROR;
}

hg_status hg_exit_init(hg_instance *inst) {
    if (inst->m->nw > 0 && inst->m->ne > 0 && (int)inst->e[0] == HG_INIT_STEADY_STATE) {
        hg_status s0 = steady_state(inst);
        if (s0 != HG_OK) return s0;
    }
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
    memcpy(inst->x, x, sizeof(double) * n);
    inst->h.outputs_valid = 0;
    return HG_OK;
}

hg_status hg_get_states(hg_instance *inst, double *x, size_t n) {
    if (check_n(inst, "get continuous states", n, (size_t)inst->m->nx, x)) return HG_ERROR;
    memcpy(x, inst->x, sizeof(double) * n);
    return HG_OK;
}

hg_status hg_get_derivatives(hg_instance *inst, double *dx, size_t n) {
    if (check_n(inst, "get derivatives", n, (size_t)inst->m->nx, dx)) return HG_ERROR;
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
