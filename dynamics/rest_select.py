"""The one rule that picks a rest state, for the native model (:meth:`PlantModel.rest_state`, every model, the
ball body included) and the FMU's initialisation in C (``steady_state`` in ``fmu/c/hg_core.c``, which implements
the same steps with the constants below, generated into each FMU by ``hydrogrip.fmu.spec`` or, for the Newton's
line search, defined there as C macros and checked against these by the tests).

A rest state is a steady state for a given actuator input (``i_cmd`` [A] or ``u`` [V]); the unknown is the
common finger angle θ. The rule, in this order:

1. **Scan.** θ on :data:`N_SCAN` evenly spaced angles over the scan interval (:func:`scan_grid`): the caller's
   bracket (default [0, 2.5] rad) cut to the joint stops widened by their compliance (``PlantModel.STOP_DEPTH``).
   At each angle the steady state with θ fixed and the actuator as unknown gives the actuator that holds it,
   ``a(θ)``: :func:`newton` from the native guess, then, where it does not reach :data:`ACCEPT`, from the
   components' further starts in their declared order (``PlantModel.op_retries``: the ball body's height
   offsets); a point where none converges is skipped.
2. **Roots in scan order.** Walking up the scan: a point where ``a(θ)`` equals the given input to rounding
   (1e-12 relative), or an interval where ``a(θ) − input`` changes sign, refined by Brent's method
   (:func:`brent`) to :data:`XTOL` rad, then solved with θ free and the input given (:func:`newton` from the
   fixed-angle solution; where that fails and the fixed-angle solve holds the input to :data:`POLISH_GAP`, the
   fixed-angle solution is the root).
3. **Stability.** A root is accepted only if no eigenvalue of the state Jacobian ∂ẋ/∂x there has a real part
   above ``EIG_TOL_ABS + EIG_TOL_REL · max|λ|`` (the tolerance keeps the zero eigenvalues of conserved
   quantities, e.g. the oil volume, which round to ±1e-10 · max|λ|). The first accepted root is the rest.
4. **Joint stops.** When the scan holds no accepted root and the given input is more than the last scanned
   angle needs (or less than the first needs), the fingers rest against the upper (lower) joint stop, beyond
   the scan: Newton's method with θ free from that end of the scan; a converged, stable root beyond that end
   is the rest, the physical rest against the stop.
5. **Bounds.** Every Newton solve stops after :data:`MAX_ITER` iterations (or when it stalls), Brent after
   :data:`BRENT_MAX_ITER`; the whole selection gives up after :data:`TIMEOUT_S` s of wall time with a message
   saying where it was.

Newton's method (:func:`newton`) has a backtracking line search on max|r|: with the full steps the friction
grasp's fixed-angle solve could leave the branch of steady states it starts on — for the 5 kg ball at the 2 kg
hold current, a step halved only until the point was usable landed on the branch where the ball has slid
tens of millimetres down the tip edges with its bristles saturated (friction margin 0), and the C start missed the 26.30°
rest; CasADi's own Newton (which PlantModel.operating_point still uses at a given angle) has a line search of
its own. The native entry point is :func:`rest_state` (what ``PlantModel._rest_state`` calls);
:func:`scan_roots`, :func:`is_stable` and :func:`select` are the rule's steps, usable on their own (and
tested on their own).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Iterator

import numpy as np

from .errors import InputError, SolverError

__all__ = ["N_SCAN", "ACCEPT", "MAX_ITER", "XTOL", "BRENT_MAX_ITER", "EIG_TOL_ABS", "EIG_TOL_REL", "TIMEOUT_S",
           "ZERO_REL", "Deadline", "scan_roots", "max_real_eig", "is_stable", "select", "unstable_text", "ABSTOL",
           "STEPTOL", "newton", "rest_state", "scan_grid", "brent", "MAX_HALVINGS", "POLISH_GAP"]

#: scan points over the interval (native and C)
N_SCAN = 26
#: a Newton solve counts as converged at max|residual| <= ACCEPT (scaled residual, dimensionless)
ACCEPT = 1e-6
#: Newton's iteration bound (CasADi rootfinder ``max_iter`` natively; the C loop's bound)
MAX_ITER = 60
#: Brent's method on the bracket: tolerance [rad] and iteration bound
XTOL = 1e-13
BRENT_MAX_ITER = 200
#: stability: a root is rejected when max Re(λ) > EIG_TOL_ABS [1/s] + EIG_TOL_REL · max|λ|
EIG_TOL_ABS = 1e-6
EIG_TOL_REL = 1e-8
#: wall-time bound of one selection [s] (native and C)
TIMEOUT_S = 60.0
#: a grid point is itself the root when |a(θ) − input| <= ZERO_REL · (1 + |input|)
ZERO_REL = 1e-12


class Deadline:
    """A wall-time bound: :meth:`check` raises :class:`SolverError` once ``seconds`` have passed, naming
    ``what`` and the step reached."""

    def __init__(self, seconds: float, what: str):
        self.t_end = time.monotonic() + float(seconds)
        self.seconds = float(seconds)
        self.what = what

    def check(self, where: str = ""):
        if time.monotonic() > self.t_end:
            raise SolverError(f"{self.what}: gave up after {self.seconds:g} s (time-out of the rest-state "
                              f"search{', ' + where if where else ''})", t=None, reason="time-out")


def scan_grid(lo: float, hi: float) -> np.ndarray:
    """The scan's :data:`N_SCAN` angles [rad] over [lo, hi], ``lo + (hi − lo) k / (N_SCAN − 1)`` (the C's
    expression, so that native and FMU solve at the same angles to the bit)."""
    return np.array([lo + (hi - lo) * k / (N_SCAN - 1) for k in range(N_SCAN)], dtype=float)


def scan_roots(grid, gaps) -> Iterator[tuple]:
    """The candidate roots in scan order: ``("point", θ)`` for a grid angle where the gap is zero to
    rounding, ``("bracket", θa, θb)`` for an interval where it changes sign. ``gaps``: ``a(θ) − input`` at
    each grid angle (NaN where the fixed-θ solve failed); ``scale``: the input's size for the rounding test."""
    grid, gaps = np.asarray(grid, float), np.asarray(gaps, float)
    for k in range(len(grid) - 1):
        va, vb = gaps[k], gaps[k + 1]
        if not math.isfinite(va):
            continue
        if abs(va) <= ZERO_REL:
            yield ("point", float(grid[k]))
        elif math.isfinite(vb) and va * vb < 0:
            yield ("bracket", float(grid[k]), float(grid[k + 1]))


def brent(f: Callable, a: float, b: float, fa: float, fb: float, xtol: float = XTOL,
          max_iter: int = BRENT_MAX_ITER) -> float:
    """Brent's method for a root of ``f`` in [a, b] (``fa``, ``fb`` of opposite signs) to ``xtol`` [rad]:
    inverse quadratic interpolation, secant and bisection (Brent 1973, as in Numerical Recipes' ``zbrent``),
    at most ``max_iter`` evaluations — the C initialisation's ``ss_brent`` line for line, so that native and
    FMU evaluate the gap at the same angles. Returns NaN when an evaluation is not finite (no steady state
    with θ fixed there)."""
    eps = 2.220446049250313e-16
    c, fc, d = b, fb, b - a
    e = d
    for _ in range(max_iter):
        if (fb > 0.0 and fc > 0.0) or (fb < 0.0 and fc < 0.0):
            c, fc = a, fa
            e = d = b - a
        if abs(fc) < abs(fb):
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * eps * abs(b) + 0.5 * xtol
        xm = 0.5 * (c - b)
        if abs(xm) <= tol or fb == 0.0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:
                pp, q = 2.0 * xm * s, 1.0 - s
            else:
                q, r = fa / fc, fb / fc
                pp = s * (2.0 * xm * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if pp > 0.0:
                q = -q
            pp = abs(pp)
            min1, min2 = 3.0 * xm * q - abs(tol * q), abs(e * q)
            if 2.0 * pp < min(min1, min2):
                e, d = d, pp / q
            else:
                d = xm
                e = d
        else:
            d = xm
            e = d
        a, fa = b, fb
        b += d if abs(d) > tol else (tol if xm >= 0.0 else -tol)
        fb = f(b)
        if not math.isfinite(fb):
            return math.nan
    return b


def max_real_eig(A) -> tuple[float, float]:
    """``(max Re λ, max |λ|)`` of the square matrix ``A`` [1/s] (numpy's eigvals, LAPACK)."""
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    return float(np.max(lam.real)), float(np.max(np.abs(lam)))


def is_stable(A) -> tuple[bool, float]:
    """``(stable, max Re λ)``: the rule's stability test on the state Jacobian ``A`` [1/s]."""
    re_max, mag = max_real_eig(A)
    return re_max <= EIG_TOL_ABS + EIG_TOL_REL * mag, re_max


def select(candidates, refine: Callable, stability: Callable, stops: Callable | None = None,
           deadline: Deadline | None = None):
    """Apply steps 2–4 of the rule: ``candidates`` from :func:`scan_roots`; ``refine(kind, *θs)`` → θ of
    the root (or raises); ``stability(θ)`` → ``(stable, max Re λ)``; ``stops()`` → a list of θ of the rests
    against a joint stop (step 4, tried only when no scanned root is stable). Returns ``(θ, rejected)``,
    ``rejected`` the ``(θ, max Re λ)`` of the unstable roots passed over; raises :class:`InputError` if no
    root is stable."""
    rejected = []
    for cand in candidates:
        if deadline:
            deadline.check(f"refining the root near {math.degrees(cand[1]):.2f} deg")
        try:
            th = refine(*cand)
        except SolverError:
            # a sign change the solve cannot follow to a root (the gap jumps between two branches of steady
            # states there, e.g. the ball's contact point switching between the pad face and the tip edge):
            # not a rest; the next candidate in scan order is tried
            continue
        ok, re_max = stability(th)
        if ok:
            return th, rejected
        rejected.append((th, re_max))
    for th in (stops() if stops else []):
        ok, re_max = stability(th)
        if ok:
            return th, rejected
        rejected.append((th, re_max))
    return None, rejected


def unstable_text(rejected) -> str:
    return ", ".join(f"{math.degrees(t):.2f} deg (eigenvalue with real part {r:+.3g} 1/s)" for t, r in rejected)


# ------------------------------------------------------------------------------------------ native
#: Newton's stopping rule (CasADi's "newton" settings of PlantModel._op_solver, and the C loop's)
ABSTOL, STEPTOL = 1e-13, 1e-15
#: the line search's bound: a Newton step is halved at most this often
MAX_HALVINGS = 30
#: a stalled Newton stops: max|r| must fall below STALL_FACTOR of its value STALL_ITER iterations earlier
STALL_ITER, STALL_FACTOR = 10, 0.5


def newton(F: Callable, w, deadline: Deadline | None = None, where: str = "", R: Callable | None = None):
    """Newton's method with a backtracking line search on ``F(w) -> (r, J)`` from ``w`` — the C
    initialisation's loop (``ss_newton`` in fmu/c/hg_core.c), step for step:

    * stop at max|r| <= :data:`ABSTOL`, or after :data:`MAX_ITER` iterations;
    * the step ``dw = J⁻¹ r`` is tried at λ = 1, ½, ¼, … (at most :data:`MAX_HALVINGS` halvings, and not
      below a step of :data:`STEPTOL`): the first trial point whose residual is finite, whose Jacobian is
      non-singular and whose max|r| is below the current one is taken;
    * when no trial is taken, the solve stops where it is; so it does when it stalls, max|r| above
      :data:`STALL_FACTOR` of its value :data:`STALL_ITER` iterations earlier (a line search creeping along a
      kink of the contact law; the caller has further starts).

    Returns ``(w, max|r|, halved)`` (``halved``: some step was shortened), max|r| = inf when the start itself
    is unusable. The line search keeps the iterates on the branch of steady states the start is on: a full
    step from a guess near a contact can throw the ball clear of the pads (a singular Jacobian: no contact) or
    onto another branch (the ball slid far down, its bristles saturated), where a step halved only until the
    point is usable lands. (CasADi's own Newton can loop for minutes once its Jacobian turns singular, e.g.
    at gripper.mu_sf = 1e8; this one cannot.)

    ``R(w) -> r`` (optional, the residual alone): a shortened trial step is then evaluated in full only where
    its residual decreased — the same iterates, fewer Jacobians."""
    w = np.array(w, dtype=float)
    halved = False

    def evaluate(v, below=math.inf):
        """(Newton step J⁻¹r, max|r|, usable) at v: usable where r and J are finite and J is non-singular;
        the Jacobian is not evaluated (usable False) where max|r| is not below ``below``."""
        if R is not None and below < math.inf:
            r = np.asarray(R(v), dtype=float).ravel()
            if not np.all(np.isfinite(r)):
                return None, math.inf, False
            rmax = float(np.max(np.abs(r))) if r.size else 0.0
            if not rmax < below:
                return None, rmax, False
        r, J = F(v)
        r, J = np.asarray(r, dtype=float).ravel(), np.asarray(J, dtype=float)
        if not np.all(np.isfinite(r)):
            return None, math.inf, False
        rmax = float(np.max(np.abs(r))) if r.size else 0.0
        if not np.all(np.isfinite(J)):
            return None, rmax, False
        try:
            return np.linalg.solve(J, r), rmax, True
        except np.linalg.LinAlgError:
            return None, rmax, False

    dw, rmax, ok = evaluate(w)
    if rmax <= ABSTOL:
        return w, rmax, halved
    if not ok:
        return w, math.inf, halved
    history = [rmax]
    for it in range(MAX_ITER):
        if deadline:
            deadline.check(where)
        if rmax <= ABSTOL:
            break
        if it >= STALL_ITER and not rmax < STALL_FACTOR * history[it - STALL_ITER]:
            break
        step, lam = float(np.max(np.abs(dw))), 1.0
        taken = None
        for _ in range(MAX_HALVINGS + 1):
            if not lam * step > STEPTOL:
                break
            trial = w - lam * dw
            # the full step in full (it is usually taken); a shortened one first by its residual alone
            dwt, rtmax, ok = evaluate(trial, rmax if lam < 1.0 else math.inf)
            if rtmax < rmax and (ok or rtmax <= ABSTOL):
                taken = (trial, dwt, rtmax)
                break
            lam *= 0.5
        if taken is None:
            break
        halved |= lam < 1.0
        w, dw, rmax = taken
        history.append(rmax)
    return w, rmax, halved


def _functions(model):
    """``(op, full, x_of_w, guess, op_r, full_r)`` CasADi Functions, kept in ``model.derived``: the fixed-θ
    residual and its Jacobian in z (PlantModel._op_solver's G), the full problem's (θ free, actuator given), the
    state of a full-problem w, the native guess, and the two residuals alone."""
    import casadi as ca

    def build():
        rf, G, free, theta_idx, act, other_u = model._op_solver
        z, par = G.sx_in(0), G.sx_in(1)
        r = G(z, par)
        op = ca.Function("rest_op", [z, par], [r, ca.jacobian(r, z)])
        op_r = ca.Function("rest_op_r", [z, par], [r])
        ss = model.derived.steady_state_problem
        up = ca.vertcat(model.u, model.p)
        full = ca.Function("rest_full", [ss.w, up], [ss.resid, ss.jac])
        full_r = ca.Function("rest_full_r", [ss.w, up], [ss.resid])
        xw = ca.Function("rest_full_x", [ss.w, up], [ss.x_of_w])
        guess = ca.Function("rest_full_guess", [model.x, up], [ss.w_guess])
        return op, full, xw, guess, op_r, full_r

    return model.derived.get(("rest_select", "functions"), build)


def _call1(f, *a):
    return np.array(f(*a).full(), dtype=float).ravel()


def _call(f, *a):
    r, J = f(*a)
    return np.array(r.full(), dtype=float).ravel(), np.array(J.full(), dtype=float)


class _Native:
    """The rule's steps on a PlantModel (its residuals and guesses; Newton from :func:`newton`)."""

    def __init__(self, model, actuator, p, inputs, deadline):
        self.m, self.a, self.inputs, self.deadline = model, float(actuator), inputs, deadline
        self.op, self.full, self.xw, self.guess, self.op_r, self.full_r = _functions(model)
        rf, G, self.free, self.theta_idx, self.act, self.other_u = model._op_solver
        self.p_true = model.p_nominal if p is None else np.asarray(p, dtype=float)
        self.p_lift = model._lifted(p)[0]
        self.uo = model._other_input_values(inputs)
        u = np.array([inputs.get(n, 0.0) for n in model.input_names], dtype=float)
        u[self.act] = self.a
        self.up = np.concatenate([u, self.p_true])

    def op_solve(self, th):
        """(z, max|r|, halved) of the fixed-θ steady state, from the native guess (actuator guess 0)."""
        m = self.m
        x0 = np.zeros(m.n_states)
        x0[self.theta_idx] = th
        u0 = np.zeros(len(m.inputs))
        u0[self.other_u] = self.uo
        w0 = np.asarray(self.guess(x0, np.concatenate([u0, self.p_lift]))).ravel()
        z0 = np.concatenate([w0[:-1], [0.0]])
        par = np.concatenate([[th], self.uo, self.p_lift])
        where = f"Newton at {math.degrees(th):.3f} deg"
        retries = m.op_retries()
        F, R = (lambda z: _call(self.op, z, par)), (lambda z: _call1(self.op_r, z, par))
        out = newton(F, z0, self.deadline, where, R)
        # where the first start fails: the component-declared further starts, in order (as the FMU's C)
        for k, off in retries:
            if out[1] <= ACCEPT and math.isfinite(out[0][-1]):
                break
            z1 = z0.copy()
            z1[k] += off
            out = newton(F, z1, self.deadline, where, R)
        return out

    def gap(self, th):
        z, r, _ = self.op_solve(th)
        if not (r <= ACCEPT) or not math.isfinite(z[-1]):
            return math.nan
        return (z[-1] - self.a) / (1.0 + abs(self.a))

    def full_solve(self, th0):
        """(w, max|r|) of the full problem from the native guess at θ0."""
        x0 = np.zeros(self.m.n_states)
        x0[self.theta_idx] = th0
        w0 = np.asarray(self.guess(x0, self.up)).ravel()
        w, r, _ = self.full_newton(w0, f"Newton with θ free from {math.degrees(th0):.3f} deg")
        return w, r

    def full_newton(self, w0, where):
        """:func:`newton` on the full problem (θ free, the actuator given) from ``w0``."""
        return newton(lambda v: _call(self.full, v, self.up), w0, self.deadline, where,
                      lambda v: _call1(self.full_r, v, self.up))

    def state(self, w):
        m = self.m
        x = np.asarray(self.xw(w, self.up)).ravel()
        u = self.up[: len(m.inputs)].copy()
        return x, u

    def stability(self, x, u):
        return is_stable(np.asarray(self.m.derived.jac_x_dense(x, u, self.p_true)))


def rest_state(model, actuator: float, theta_guess=(0.0, 2.5), p=None, timeout_s: float = TIMEOUT_S, **inputs):
    """The native rest state by the rule above: ``(x, u)``. ``model``: a PlantModel; ``actuator``: the
    actuator input (checked by the caller); ``theta_guess``: the scan's bracket [rad]; other inputs by name.

    Every step is the FMU's C initialisation's (``steady_state`` in fmu/c/hg_core.c): the scan's fixed-angle
    solves (:meth:`_Native.op_solve`: the line-search Newton from the native guess, then the components'
    further starts), Brent's method (:func:`brent`), the solve with θ free and the actuator given from the
    fixed-angle solution at the root (so ``u`` holds the given input), the stability test and the joint
    stops. The rest is then checked as :meth:`PlantModel.operating_point` checks a hold: the actuator's limit
    (a command beyond it is refused before the scan), the relief valve's cracking pressure (a rest within the
    scan; the FMU does not check it), and the fingers' balance (an asymmetric input has no rest with every
    finger at one angle). Raises :class:`InputError` when there is no stable rest (naming the unstable roots
    passed over), :class:`SolverError` on the time-out."""
    unit = model.unit("u", model.actuator)
    deadline = Deadline(timeout_s, f"rest state for {model.actuator} = {actuator:g} {unit}")
    N = _Native(model, actuator, p, inputs, deadline)
    lim = model._lifted(N.p_true)[1]
    if lim is not None and abs(actuator) > lim:
        raise InputError(f"no steady state for {model.actuator} = {actuator:g} {unit} within the drive's limit: the "
                         f"command is beyond {model._actuator_limit} = {lim:g} {unit}")
    lo, hi = theta_guess
    s_lo, s_hi = model._stop_range(p)
    lo, hi = max(lo, s_lo), min(hi, s_hi)   # no steady state beyond a joint stop's compliance
    grid = scan_grid(lo, hi)
    gaps = np.array([N.gap(float(t)) for t in grid])
    gap_at = dict(zip((float(t) for t in grid), (float(v) for v in gaps)))
    found = {}

    def refine(kind, a, b=None):
        th = a if kind == "point" else brent(N.gap, a, b, gap_at[a], gap_at[b])
        if not math.isfinite(th):
            raise SolverError(f"Brent's method left the branch in [{math.degrees(a):.3f}, {math.degrees(b):.3f}] deg",
                              t=None, reason="newton did not converge")
        z, r, _ = N.op_solve(th)
        if not (r <= ACCEPT and math.isfinite(z[-1])):
            raise SolverError(f"no steady state with θ fixed at the root {math.degrees(th):.4f} deg", t=None,
                              reason="newton did not converge")
        w = np.concatenate([z[:-1], [th]])
        w1, r2, _ = N.full_newton(w, "Newton with θ free at the root")
        if not r2 <= ACCEPT and abs(N.gap(th)) <= POLISH_GAP:
            # the solve with θ free left the branch (the ball's contact point jumps between the pad face and the
            # tip edge); the fixed-angle solve at Brent's root is the rest already
            w1, r2 = w, r
        if not r2 <= ACCEPT:
            raise SolverError(f"the rest state near {math.degrees(th):.4f} deg did not converge (residual {r2:.3g})",
                              t=None, reason="newton did not converge")
        found[float(w1[-1])] = w1
        return float(w1[-1])

    def stability(th):
        return N.stability(*N.state(found[th]))

    def stops():
        out = []
        for end, gap, below in ((lo, gaps[0], True), (hi, gaps[-1], False)):
            if not math.isfinite(gap) or (gap <= 0 if below else gap >= 0):
                continue
            w, r = N.full_solve(end)
            if np.all(np.isfinite(w)) and r <= ACCEPT and (w[-1] < lo if below else w[-1] > hi):
                found[float(w[-1])] = w
                out.append(float(w[-1]))
        return out

    th, rejected = select(scan_roots(grid, gaps), refine, stability, stops, deadline)
    if th is None:
        why = f"; the steady states there are unstable: {unstable_text(rejected)}" if rejected else ""
        raise InputError(f"no stable steady state for {model.actuator} = {actuator:g} {unit} with θ in "
                         f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg or against a joint stop{why}")
    x, u = N.state(found[th])
    _check_rest(model, N, x, u, th, inputs, relief=lo <= th <= hi)
    return x, u


#: the solve with θ free may fail at a root where the fixed-angle solve holds the input to this (relative)
POLISH_GAP = 1e-9


def _check_rest(model, N, x, u, th, inputs, relief=True):
    """The checks :meth:`PlantModel.operating_point` applies to a hold, on the rest ``(x, u)`` at ``th`` [rad]:
    :class:`InputError` beyond the actuator's limit, at the relief valve's cracking pressure (``relief``: a
    rest within the scan; a rest against a joint stop is the physical rest it is, its pressure whatever the
    stop takes), or where the fingers are out of balance (an asymmetric input such as F_h)."""
    unit = model.unit("u", model.actuator)
    a = float(u[N.act])
    lim = model._lifted(N.p_true)[1]
    if lim is not None and abs(a) > lim:
        raise InputError(f"no steady state for {model.actuator} = {a:g} {unit} within the drive's limit: the rest "
                         f"at {math.degrees(th):.3f} deg needs {model.actuator} = {a:.4g} {unit}, beyond "
                         f"{model._actuator_limit} = {lim:g} {unit}")
    p = N.p_true
    if relief and "relief.K_rv" in model.param_names:
        dp = model.outputs_at(x, u, p)["dp"]
        crack = float(p[model.index("p", "relief.p_crack")])
        if dp > crack - 40.0 * float(p[model.index("p", "relief.dp_rv_s")]):
            raise InputError(f"the rest at θ = {math.degrees(th):.3f} deg for {model.actuator} = {a:g} {unit} needs "
                             f"dp = {dp / 1e6:.4g} MPa, at or above the relief valve's cracking pressure "
                             f"relief.p_crack = {crack / 1e6:g} MPa (the valve would open: no steady hold)")
    # the solve balances the first symmetric state only (identical fingers under symmetric loads): an asymmetric
    # input such as F_h has no rest with every finger at one angle (PlantModel.operating_point's check)
    rates = model._symmetric()
    if len(rates) > 1:
        xd = model.derivatives(x, u, p)
        torque = np.abs(xd[rates]) * np.asarray(model._symmetric_scale(p)).ravel()
        unit_t = model._steady[model.states[rates[0]].name][2]
        if np.max(torque) > 1e-9:
            j = int(np.argmax(torque))
            raise InputError(f"no steady state with every finger at θ = {math.degrees(th):.3f} deg: "
                             f"{model.state_names[rates[j]].split('.')[0]} is out of balance by {torque[j]:.3g} {unit_t} "
                             f"(asymmetric inputs such as F_h = {inputs.get('F_h', 0.0):g} N bend the fingers differently)")
