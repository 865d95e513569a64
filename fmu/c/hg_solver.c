/* hg_solver.c -- see hg_solver.h. No dynamic memory: the caller passes hg_ros_work_size(nx) doubles. */
#include "hg_solver.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* Shampine (1982) parameters, as in Numerical Recipes' stiff */
#define GAM (1.0 / 2.0)
#define A21 2.0
#define A31 (48.0 / 25.0)
#define A32 (6.0 / 25.0)
#define C21 (-8.0)
#define C31 (372.0 / 25.0)
#define C32 (12.0 / 5.0)
#define C41 (-112.0 / 125.0)
#define C42 (-54.0 / 125.0)
#define C43 (-2.0 / 5.0)
#define B1 (19.0 / 9.0)
#define B2 (1.0 / 2.0)
#define B3 (25.0 / 108.0)
#define B4 (125.0 / 108.0)
#define E1 (17.0 / 54.0)
#define E2 (7.0 / 36.0)
#define E3 0.0
#define E4 (125.0 / 108.0)

#define SAFETY 0.9
#define GROW 5.0
#define SHRINK 0.2

size_t hg_ros_work_size(int nx) {
    size_t n = (size_t)(nx > 0 ? nx : 1);
    /* J, A (n*n each); f0, g1..g4, xs, f3, xn, err (9 n); pivots stored as doubles' worth (n) */
    return 2 * n * n + 10 * n;
}

int hg_lu_factor(int n, double *A, int *piv) {
    for (int k = 0; k < n; k++) {
        int p = k;
        double amax = fabs(A[k + k * n]);
        for (int i = k + 1; i < n; i++) {
            double v = fabs(A[i + k * n]);
            if (v > amax) { amax = v; p = i; }
        }
        piv[k] = p;
        if (!(amax > 0.0) || !isfinite(amax)) return 1 + k;
        if (p != k)
            for (int j = 0; j < n; j++) { double t = A[k + j * n]; A[k + j * n] = A[p + j * n]; A[p + j * n] = t; }
        double inv = 1.0 / A[k + k * n];
        for (int i = k + 1; i < n; i++) A[i + k * n] *= inv;
        for (int j = k + 1; j < n; j++) {
            double akj = A[k + j * n];
            if (akj != 0.0)
                for (int i = k + 1; i < n; i++) A[i + j * n] -= A[i + k * n] * akj;
        }
    }
    return 0;
}

void hg_lu_solve(int n, const double *LU, const int *piv, double *b) {
    /* rows were swapped across the whole matrix (LAPACK getrf style): permute b first, then substitute */
    for (int k = 0; k < n; k++) {
        int p = piv[k];
        if (p != k) { double t = b[k]; b[k] = b[p]; b[p] = t; }
    }
    for (int k = 0; k < n; k++)
        for (int i = k + 1; i < n; i++) b[i] -= LU[i + k * n] * b[k];
    for (int k = n - 1; k >= 0; k--) {
        b[k] /= LU[k + k * n];
        for (int i = 0; i < k; i++) b[i] -= LU[i + k * n] * b[k];
    }
}

static int all_finite(int n, const double *v) {
    for (int i = 0; i < n; i++) if (!isfinite(v[i])) return 0;
    return 1;
}

static int eval_f(const hg_model *m, const double *x, const double *u, const double *p, double *f, hg_ros_stats *st) {
    st->f_evals++;
    if (m->ode(x, u, p, f)) return 1;
    return !all_finite(m->nx, f);
}

/* first step guess from the size of f relative to the tolerance scale */
static double initial_step(int n, const double *x, const double *f, const double *nominal, const hg_ros_options *o,
                           double span) {
    double d = 0.0;
    for (int i = 0; i < n; i++) {
        double sc = o->atol * nominal[i] + o->rtol * fabs(x[i]);
        double r = f[i] / sc;
        d += r * r;
    }
    d = sqrt(d / (n > 0 ? n : 1));
    double h = d > 0.0 ? 0.5 * pow(1.0 / d, 0.25) * 1e-2 : span;
    if (h > span) h = span;
    if (h < 1e-12 * span) h = 1e-12 * span;
    return h;
}

int hg_ros_integrate(const hg_model *m, double *x, const double *u, const double *p, double t0, double t1,
                     const hg_ros_options *o, double *h_io, double *work, hg_ros_stats *st,
                     double *t_reached, char *msg, size_t msglen) {
    const int n = m->nx;
    double t = t0;
    *t_reached = t0;
    if (n == 0 || !(t1 > t0)) { *t_reached = t1 > t0 ? t1 : t0; return 0; }
    const double span = t1 - t0;
    double *J = work, *A = J + n * n, *f0 = A + n * n, *g1 = f0 + n, *g2 = g1 + n, *g3 = g2 + n, *g4 = g3 + n;
    double *xs = g4 + n, *f3 = xs + n, *xn = f3 + n, *er = xn + n;
    int *piv = (int *)(er + n); /* n ints fit in n doubles */
    double h = *h_io;
    double hmax = (o->max_step > 0.0 && o->max_step < span) ? o->max_step : span;

    if (eval_f(m, x, u, p, f0, st)) {
        snprintf(msg, msglen, "the model's derivatives are not finite at t = %.9g s", t);
        return 1;
    }
    if (!(h > 0.0)) h = initial_step(n, x, f0, m->x_nominal, o, hmax);
    long budget = o->max_steps;
    int last_rejected = 0;
    while (t < t1) {
        if (budget-- <= 0) {
            snprintf(msg, msglen, "more than %ld internal steps between t = %.9g s and %.9g s", o->max_steps, t0, t1);
            return 2;
        }
        if (h > hmax) h = hmax;
        int final = 0;
        const double h_free = h;
        if (t + h >= t1 - 1e-12 * span) { h = t1 - t; final = 1; }
        if (h < 1e-14 * (fabs(t) + span)) {
            snprintf(msg, msglen, "step size %.3g s too small at t = %.9g s (tolerance not met)", h, t);
            return 3;
        }
        /* Jacobian and iteration matrix */
        st->jac_evals++;
        if (m->jac(x, u, p, J) || !all_finite(n * n, J)) {
            snprintf(msg, msglen, "the model's Jacobian is not finite at t = %.9g s", t);
            return 4;
        }
        for (int j = 0; j < n; j++)
            for (int i = 0; i < n; i++) A[i + j * n] = (i == j ? 1.0 / (GAM * h) : 0.0) - J[i + j * n];
        if (hg_lu_factor(n, A, piv)) { h *= 0.25; st->rejected++; last_rejected = 1; continue; }
        int bad = 0;
        memcpy(g1, f0, sizeof(double) * n);
        hg_lu_solve(n, A, piv, g1);
        for (int i = 0; i < n; i++) xs[i] = x[i] + A21 * g1[i];
        bad |= eval_f(m, xs, u, p, g2, st);
        for (int i = 0; i < n; i++) g2[i] += C21 * g1[i] / h;
        hg_lu_solve(n, A, piv, g2);
        for (int i = 0; i < n; i++) xs[i] = x[i] + A31 * g1[i] + A32 * g2[i];
        bad |= eval_f(m, xs, u, p, f3, st);
        for (int i = 0; i < n; i++) g3[i] = f3[i] + (C31 * g1[i] + C32 * g2[i]) / h;
        hg_lu_solve(n, A, piv, g3);
        for (int i = 0; i < n; i++) g4[i] = f3[i] + (C41 * g1[i] + C42 * g2[i] + C43 * g3[i]) / h;
        hg_lu_solve(n, A, piv, g4);
        double err = 0.0;
        for (int i = 0; i < n; i++) {
            xn[i] = x[i] + B1 * g1[i] + B2 * g2[i] + B3 * g3[i] + B4 * g4[i];
            er[i] = E1 * g1[i] + E2 * g2[i] + E3 * g3[i] + E4 * g4[i];
            double sc = o->atol * m->x_nominal[i] + o->rtol * fmax(fabs(x[i]), fabs(xn[i]));
            double r = fabs(er[i]) / sc;
            if (!(r <= err)) err = r; /* also catches NaN */
        }
        if (bad || !isfinite(err)) { h *= 0.25; st->rejected++; last_rejected = 1; continue; }
        /* domain: the states' declared bounds (the reservoir volume above 0, an accumulator below its capacity) */
        int out_of_domain = hg_out_of_domain(m, xn, p);
        double fac = err > 0.0 ? SAFETY * pow(err, -0.25) : GROW;
        if (err <= 1.0 && out_of_domain < 0) {
            t = final ? t1 : t + h;
            memcpy(x, xn, sizeof(double) * n);
            st->steps++;
            *t_reached = t;
            if (t < t1 && eval_f(m, x, u, p, f0, st)) {
                snprintf(msg, msglen, "the model's derivatives are not finite at t = %.9g s", t);
                return 1;
            }
            if (fac > GROW) fac = GROW;
            if (last_rejected && fac > 1.0) fac = 1.0;
            if (fac < SHRINK) fac = SHRINK;
            h = (final && h < h_free) ? h_free * (fac < 1.0 ? fac : 1.0) : h * fac; /* a shortened final step does not shrink the next */
            last_rejected = 0;
        } else if (err <= 1.0 && out_of_domain >= 0 && h < 1e-9 * span) {
            hg_domain_message(m, out_of_domain, t + h, xn[out_of_domain], p, msg, msglen);
            return 5;
        } else {
            st->rejected++;
            last_rejected = 1;
            if (fac > 1.0 || out_of_domain >= 0) fac = out_of_domain >= 0 ? 0.5 : 1.0;
            if (fac < SHRINK) fac = SHRINK;
            h *= fac;
        }
    }
    *h_io = h;
    return 0;
}

/* ------------------------------------------------------------------ eigenvalues (stability of a rest) */
/* The eigenvalues of a real n x n matrix (either storage order: a matrix and its transpose share them):
 * balancing (Parlett and Reinsch: row/column scaling by powers of 2), reduction to upper Hessenberg
 * form by stabilised elementary similarity transformations, then Francis' double-shift QR iteration on
 * the Hessenberg matrix (eigenvalues only). A is overwritten. Returns 0, or 1 if the QR iteration did
 * not converge within 30 iterations per eigenvalue. */
#define EA(i, j) A[(size_t)(i) * (size_t)n + (size_t)(j)]

static void eig_balance(int n, double *A) {
    const double radix = 2.0, sq = radix * radix;
    for (int sweep = 0, done = 0; !done && sweep < 200; sweep++) {
        done = 1;
        for (int i = 0; i < n; i++) {
            double c = 0.0, r = 0.0;
            for (int j = 0; j < n; j++)
                if (j != i) { c += fabs(EA(j, i)); r += fabs(EA(i, j)); }
            if (c == 0.0 || r == 0.0) continue;
            double g = r / radix, f = 1.0, s = c + r;
            while (c < g) { f *= radix; c *= sq; }
            g = r * radix;
            while (c > g) { f /= radix; c /= sq; }
            if ((c + r) / f < 0.95 * s) {
                done = 0;
                g = 1.0 / f;
                for (int j = 0; j < n; j++) EA(i, j) *= g;
                for (int j = 0; j < n; j++) EA(j, i) *= f;
            }
        }
    }
}

static void eig_hessenberg(int n, double *A) {
    for (int m = 1; m < n - 1; m++) {
        double x = 0.0;
        int piv = m;
        for (int j = m; j < n; j++)
            if (fabs(EA(j, m - 1)) > fabs(x)) { x = EA(j, m - 1); piv = j; }
        if (piv != m) {
            for (int j = m - 1; j < n; j++) { double t = EA(piv, j); EA(piv, j) = EA(m, j); EA(m, j) = t; }
            for (int j = 0; j < n; j++) { double t = EA(j, piv); EA(j, piv) = EA(j, m); EA(j, m) = t; }
        }
        if (x == 0.0) continue;
        for (int i = m + 1; i < n; i++) {
            double y = EA(i, m - 1);
            if (y == 0.0) continue;
            y /= x;
            EA(i, m - 1) = 0.0;
            for (int j = m; j < n; j++) EA(i, j) -= y * EA(m, j);
            for (int j = 0; j < n; j++) EA(j, m) += y * EA(j, i);
        }
    }
}

static double sign_of(double a, double b) { return b >= 0.0 ? fabs(a) : -fabs(a); }

static int eig_hqr(int n, double *A, double *wr, double *wi) {
    double anorm = 0.0, t = 0.0;
    for (int i = 0; i < n; i++)
        for (int j = i > 0 ? i - 1 : 0; j < n; j++) anorm += fabs(EA(i, j));
    int nn = n - 1;
    while (nn >= 0) {
        int its = 0, l;
        do {
            for (l = nn; l >= 1; l--) {
                double s = fabs(EA(l - 1, l - 1)) + fabs(EA(l, l));
                if (s == 0.0) s = anorm;
                if (fabs(EA(l, l - 1)) + s == s) { EA(l, l - 1) = 0.0; break; }
            }
            double x = EA(nn, nn);
            if (l == nn) { /* one root */
                wr[nn] = x + t; wi[nn] = 0.0; nn--;
            } else {
                double y = EA(nn - 1, nn - 1), w = EA(nn, nn - 1) * EA(nn - 1, nn);
                if (l == nn - 1) { /* two roots */
                    double p = 0.5 * (y - x), q = p * p + w, z = sqrt(fabs(q));
                    x += t;
                    if (q >= 0.0) {
                        z = p + sign_of(z, p);
                        wr[nn - 1] = wr[nn] = x + z;
                        if (z != 0.0) wr[nn] = x - w / z;
                        wi[nn - 1] = wi[nn] = 0.0;
                    } else {
                        wr[nn - 1] = wr[nn] = x + p;
                        wi[nn - 1] = -z; wi[nn] = z;
                    }
                    nn -= 2;
                } else {
                    if (its == 30) return 1;
                    if (its == 10 || its == 20) { /* exceptional shift */
                        t += x;
                        for (int i = 0; i <= nn; i++) EA(i, i) -= x;
                        double s = fabs(EA(nn, nn - 1)) + fabs(EA(nn - 1, nn - 2));
                        y = x = 0.75 * s;
                        w = -0.4375 * s * s;
                    }
                    ++its;
                    int m;
                    double p = 0.0, q = 0.0, r = 0.0, z;
                    for (m = nn - 2; m >= l; m--) {
                        z = EA(m, m);
                        r = x - z;
                        double s = y - z;
                        p = (r * s - w) / EA(m + 1, m) + EA(m, m + 1);
                        q = EA(m + 1, m + 1) - z - r - s;
                        r = EA(m + 2, m + 1);
                        s = fabs(p) + fabs(q) + fabs(r);
                        p /= s; q /= s; r /= s;
                        if (m == l) break;
                        double u = fabs(EA(m, m - 1)) * (fabs(q) + fabs(r));
                        double v = fabs(p) * (fabs(EA(m - 1, m - 1)) + fabs(z) + fabs(EA(m + 1, m + 1)));
                        if (u + v == v) break;
                    }
                    for (int i = m + 2; i <= nn; i++) {
                        EA(i, i - 2) = 0.0;
                        if (i != m + 2) EA(i, i - 3) = 0.0;
                    }
                    for (int k = m; k <= nn - 1; k++) {
                        if (k != m) {
                            p = EA(k, k - 1);
                            q = EA(k + 1, k - 1);
                            r = k != nn - 1 ? EA(k + 2, k - 1) : 0.0;
                            if ((x = fabs(p) + fabs(q) + fabs(r)) != 0.0) { p /= x; q /= x; r /= x; }
                        }
                        double s = sign_of(sqrt(p * p + q * q + r * r), p);
                        if (s == 0.0) continue;
                        if (k == m) {
                            if (l != m) EA(k, k - 1) = -EA(k, k - 1);
                        } else {
                            EA(k, k - 1) = -s * x;
                        }
                        p += s; x = p / s; y = q / s; z = r / s; q /= p; r /= p;
                        for (int j = k; j <= nn; j++) {
                            p = EA(k, j) + q * EA(k + 1, j);
                            if (k != nn - 1) { p += r * EA(k + 2, j); EA(k + 2, j) -= p * z; }
                            EA(k + 1, j) -= p * y;
                            EA(k, j) -= p * x;
                        }
                        int mmin = nn < k + 3 ? nn : k + 3;
                        for (int i = l; i <= mmin; i++) {
                            p = x * EA(i, k) + y * EA(i, k + 1);
                            if (k != nn - 1) { p += z * EA(i, k + 2); EA(i, k + 2) -= p * r; }
                            EA(i, k + 1) -= p * q;
                            EA(i, k) -= p;
                        }
                    }
                }
            }
        } while (l < nn - 1);
    }
    return 0;
}
#undef EA

int hg_eigenvalues(int n, double *A, double *wr, double *wi) {
    if (n <= 0) return 0;
    for (size_t k = 0; k < (size_t)n * (size_t)n; k++)
        if (!isfinite(A[k])) return 1;
    eig_balance(n, A);
    eig_hessenberg(n, A);
    return eig_hqr(n, A, wr, wi);
}

/* ------------------------------------------------------------------------------- the states' bounds */
static double bound_lo(const hg_model *m, int i, const double *p) {
    return m->x_min_p[i] >= 0 ? p[m->x_min_p[i]] : m->x_min[i];
}

static double bound_hi(const hg_model *m, int i, const double *p) {
    return m->x_max_p[i] >= 0 ? p[m->x_max_p[i]] : m->x_max[i];
}

int hg_out_of_domain(const hg_model *m, const double *x, const double *p) {
    for (int i = 0; i < m->nx; i++) {
        if (!m->x_min_msg[i]) continue;
        double lo = bound_lo(m, i, p), hi = bound_hi(m, i, p), v = x[i];
        int ok_lo = m->x_lo_open[i] ? (v > lo) : (v >= lo); /* NaN fails both */
        int ok_hi = m->x_hi_open[i] ? (v < hi) : (v <= hi);
        if (!(ok_lo && ok_hi)) return i;
    }
    return -1;
}

static void end_text(char *buf, size_t n, const char *name, double v) {
    if (name && name[0]) snprintf(buf, n, "%s = %g", name, v);
    else snprintf(buf, n, "%g", v);
}

void hg_bound_text(const hg_model *m, int i, const double *p, char *buf, size_t n) {
    double lo = bound_lo(m, i, p), hi = bound_hi(m, i, p);
    char a[160], b[160];
    end_text(a, sizeof a, m->x_min_name[i], lo);
    end_text(b, sizeof b, m->x_max_name[i], hi);
    if (isinf(hi) && hi > 0 && !(isinf(lo) && lo < 0))
        snprintf(buf, n, "%s %s %s", m->x_lo_open[i] ? ">" : "\xe2\x89\xa5", a, m->x_units[i]);
    else if (isinf(lo) && lo < 0 && !(isinf(hi) && hi > 0))
        snprintf(buf, n, "%s %s %s", m->x_hi_open[i] ? "<" : "\xe2\x89\xa4", b, m->x_units[i]);
    else
        snprintf(buf, n, "%s%s, %s%s %s", m->x_lo_open[i] ? "(" : "[", a, b, m->x_hi_open[i] ? ")" : "]", m->x_units[i]);
}

void hg_domain_message(const hg_model *m, int i, double t, double xi, const double *p, char *buf, size_t n) {
    char bt[400], what[800];
    hg_bound_text(m, i, p, bt, sizeof bt);
    if (m->x_min_msg[i] && m->x_min_msg[i][0]) snprintf(what, sizeof what, "%s", m->x_min_msg[i]);
    else snprintf(what, sizeof what, "%s left its valid range %s", m->x_names[i], bt);
    snprintf(buf, n, "at t = %.6g s %s (%s = %.4g %s, must be %s)", t, what, m->x_names[i], xi, m->x_units[i], bt);
}
