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

static const double SOLVER_START[HG_N_SOLVER] = {1e-6, 1e-8, 0.0};
static const double SOLVER_MIN[HG_N_SOLVER] = {1e-12, 1e-16, 0.0};
static const double SOLVER_MAX[HG_N_SOLVER] = {0.1, 1.0, 1e3};
static const char *const SOLVER_NAMES[HG_N_SOLVER] = {"solver.rtol", "solver.atol", "solver.max_step"};

unsigned hg_vr_x(const hg_model *m) { (void)m; return 1; }
unsigned hg_vr_dx(const hg_model *m) { return hg_vr_x(m) + (unsigned)m->nx; }
unsigned hg_vr_u(const hg_model *m) { return hg_vr_dx(m) + (unsigned)m->nx; }
unsigned hg_vr_y(const hg_model *m) { return hg_vr_u(m) + (unsigned)m->nu; }
unsigned hg_vr_p(const hg_model *m) { return hg_vr_y(m) + (unsigned)m->ny; }
unsigned hg_vr_s(const hg_model *m) { return hg_vr_p(m) + (unsigned)m->np; }
unsigned hg_vr_z(const hg_model *m) { return hg_vr_s(m) + HG_N_SOLVER; }
unsigned hg_vr_end(const hg_model *m) { return hg_vr_z(m) + (unsigned)m->nz; }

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
    for (int i = 0; i < HG_N_SOLVER; i++) inst->solver[i] = SOLVER_START[i];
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
    inst->ndyn = (size_t)(2 * m->nx + m->nu + m->np + HG_N_SOLVER + 2 * m->nz + 2 * m->ny);
    inst->dyn = calloc(inst->ndyn + 1, sizeof(double));
    inst->work = calloc(hg_ros_work_size(m->nx) + 1, sizeof(double));
    inst->tmp = calloc((size_t)(2 * (m->nx + m->nu + m->np) + m->nx + m->ny + 1), sizeof(double));
    if (!inst->name || !inst->dyn || !inst->work || !inst->tmp) { hg_free(inst); return NULL; }
    strcpy(inst->name, name);
    double *d = inst->dyn;
    inst->x = d; d += m->nx;
    inst->u = d; d += m->nu;
    inst->p = d; d += m->np;
    inst->solver = d; d += HG_N_SOLVER;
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
        if (!(tol >= SOLVER_MIN[0] && tol <= SOLVER_MAX[0])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "tolerance %g is outside [%g, %g]", tol, SOLVER_MIN[0], SOLVER_MAX[0]);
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
    if (m->nz > 0) {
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

static hg_status check_domain(hg_instance *inst, const double *x) {
    const hg_model *m = inst->m;
    for (int i = 0; i < m->nx; i++) {
        if (!isfinite(x[i])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "state '%s' = %g is not finite", m->x_names[i], x[i]);
            return HG_ERROR;
        }
        if (m->x_min_msg[i] && !(x[i] > m->x_min[i])) {
            hg_logf(inst, HG_ERROR, "logStatusError", "%s at t = %.9g s (%s = %g)", m->x_min_msg[i], inst->h.time,
                    m->x_names[i], x[i]);
            return HG_ERROR;
        }
    }
    return HG_OK;
}

hg_status hg_exit_init(hg_instance *inst) {
    hg_status st = check_domain(inst, inst->x);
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
    st = ensure_outputs(inst);
    if (st != HG_OK) return st;
    inst->h.last_ok_time = inst->h.time;
    inst->h.state = inst->kind == HG_ME ? HG_ST_EVENT : HG_ST_STEP;
    return HG_OK;
}

hg_status hg_terminate(hg_instance *inst) {
    inst->h.state = HG_ST_TERMINATED;
    return HG_OK;
}

typedef enum { K_TIME, K_X, K_DX, K_U, K_Y, K_P, K_S, K_Z, K_BAD } vr_kind;

static vr_kind classify(const hg_model *m, unsigned vr, int *idx) {
    if (vr == 0) { *idx = 0; return K_TIME; }
    struct { unsigned lo; int n; vr_kind k; } r[] = {
        {hg_vr_x(m), m->nx, K_X}, {hg_vr_dx(m), m->nx, K_DX}, {hg_vr_u(m), m->nu, K_U}, {hg_vr_y(m), m->ny, K_Y},
        {hg_vr_p(m), m->np, K_P}, {hg_vr_s(m), HG_N_SOLVER, K_S}, {hg_vr_z(m), m->nz, K_Z}};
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
        default: return HG_ERROR;
        }
    }
    return HG_OK;
}

static int in_bounds(double v, double lo, double hi, int lo_open) {
    if (!isfinite(v)) return 0;
    if (lo_open ? !(v > lo) : !(v >= lo)) return 0;
    return v <= hi;
}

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
            if (!in_bounds(v[k], m->u_min[i], m->u_max[i], 0)) {
                hg_logf(inst, HG_ERROR, "logStatusError", "set: input %s = %g is outside [%g, %g] or not finite",
                        m->u_names[i], v[k], m->u_min[i], m->u_max[i]);
                return HG_ERROR;
            }
            break;
        case K_P:
            if (!(s & (before_init | HG_ST_EVENT | HG_ST_STEP))) goto wrong_state;
            if (!in_bounds(v[k], m->p_min[i], m->p_max[i], m->p_lo_open[i])) {
                hg_logf(inst, HG_ERROR, "logStatusError", "set: parameter %s = %g is outside %s%g, %g] or not finite",
                        m->p_names[i], v[k], m->p_lo_open[i] ? "(" : "[", m->p_min[i], m->p_max[i]);
                return HG_ERROR;
            }
            if (!m->p_tunable[i] && !(s & before_init)) goto wrong_state; /* fixed parameter */
            break;
        case K_S:
            if (!(s & (before_init | HG_ST_STEP))) goto wrong_state;
            if (!in_bounds(v[k], SOLVER_MIN[i], SOLVER_MAX[i], 0)) {
                hg_logf(inst, HG_ERROR, "logStatusError", "set: %s = %g is outside [%g, %g] or not finite", SOLVER_NAMES[i],
                        v[k], SOLVER_MIN[i], SOLVER_MAX[i]);
                return HG_ERROR;
            }
            break;
        case K_Z:
            if (!(s & before_init)) goto wrong_state;
            if (!isfinite(v[k])) { hg_logf(inst, HG_ERROR, "logStatusError", "set: discrete state %u = %g is not finite", vr[k], v[k]); return HG_ERROR; }
            break;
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
    hg_status st = check_domain(inst, inst->x);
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
