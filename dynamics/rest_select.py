"""The one rule that picks a rest state, for the native model (:meth:`PlantModel.rest_state`) and the FMU's
initialisation in C (``fmu/c/hg_core.c``, which implements the same steps with the constants below, generated
into each FMU by ``hydrogrip.fmu.spec``).

A rest state is a steady state for a given actuator input (``i_cmd`` [A] or ``u`` [V]); the unknown is the
common finger angle θ. The rule, in this order:

1. **Scan.** θ on :data:`N_SCAN` evenly spaced angles over the scan interval: the caller's bracket
   (default [0, 2.5] rad) cut to the joint stops widened by their compliance (``PlantModel.STOP_DEPTH``).
   At each angle the steady state with θ fixed and the actuator as unknown gives the actuator that holds it,
   ``a(θ)``; a point whose Newton solve does not reach :data:`ACCEPT` is skipped.
2. **Roots in scan order.** Walking up the scan: a point where ``a(θ)`` equals the given input to rounding
   (1e-12 relative), or an interval where ``a(θ) − input`` changes sign, refined by Brent's method to
   :data:`XTOL` rad.
3. **Stability.** A root is accepted only if no eigenvalue of the state Jacobian ∂ẋ/∂x there has a real part
   above ``EIG_TOL_ABS + EIG_TOL_REL · max|λ|`` (the tolerance keeps the zero eigenvalues of conserved
   quantities, e.g. the oil volume, which round to ±1e-10 · max|λ|). The first accepted root is the rest.
4. **Joint stops.** When the scan holds no accepted root and the given input is more than the last scanned
   angle needs (or less than the first needs), the fingers rest against the upper (lower) joint stop, beyond
   the scan: Newton's method with θ free from that end of the scan; a converged, stable root beyond that end
   is the rest, the physical rest against the stop.
5. **Bounds.** Every Newton solve stops after :data:`MAX_ITER` iterations, Brent after :data:`BRENT_MAX_ITER`;
   the whole selection gives up after :data:`TIMEOUT_S` s of wall time with a message saying where it was.

The native entry point is :func:`rest_state` (what ``PlantModel._rest_state`` calls); :func:`scan_roots`,
:func:`is_stable` and :func:`select` are the rule's steps, usable on their own (and tested on their own).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Iterator

import numpy as np

from .errors import InputError, SolverError

__all__ = ["N_SCAN", "ACCEPT", "MAX_ITER", "XTOL", "BRENT_MAX_ITER", "EIG_TOL_ABS", "EIG_TOL_REL", "TIMEOUT_S",
           "ZERO_REL", "Deadline", "scan_roots", "max_real_eig", "is_stable", "select", "unstable_text", "ABSTOL",
           "STEPTOL", "newton", "rest_state"]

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


def newton(F: Callable, w, deadline: Deadline | None = None, where: str = "", halve: bool = True):
    """Newton's method on ``F(w) -> (r, J)`` from ``w``: full steps, stop at max|r| <= ABSTOL or a step
    <= STEPTOL, at most :data:`MAX_ITER` iterations; a step onto a point where the residual is not finite
    or the Jacobian singular is halved (at most 30 times) — the C initialisation's loop, step for step.
    Returns ``(w, max|r|, halved)``, max|r| = inf on failure. (CasADi's own Newton can loop for minutes
    once its Jacobian turns singular, e.g. at gripper.mu_sf = 1e8; this one cannot.)"""
    w = np.array(w, dtype=float)
    halved = False
    cache = {}

    def usable(v):
        r, J = F(v)
        cache["w"], cache["rJ"] = v.copy(), (r, J)
        if not np.all(np.isfinite(r)) or not np.all(np.isfinite(J)):
            return False
        try:
            np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            return False
        return True

    def at(v):   # the residual at v, reusing the last evaluation when it was at v
        if "w" in cache and np.array_equal(cache["w"], v):
            return cache["rJ"]
        return F(v)

    for it in range(MAX_ITER + 1):
        if deadline:
            deadline.check(where)
        r, J = at(w)
        if not np.all(np.isfinite(r)):
            return w, math.inf, halved
        rmax = float(np.max(np.abs(r))) if r.size else 0.0
        if rmax <= ABSTOL or it == MAX_ITER:
            return w, rmax, halved
        try:
            dw = np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            return w, math.inf, halved
        w = w - dw
        step, lam = float(np.max(np.abs(dw))), 1.0
        if not halve:   # a start that steps onto an unusable point fails (the caller has further starts)
            if not usable(w):
                return w, math.inf, halved
        for _ in range(30 if halve else 0):
            if usable(w):
                break
            halved = True
            lam *= 0.5
            w = w + lam * dw
        step *= lam
        if not step > STEPTOL:
            r, _ = at(w)
            return w, (float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else math.inf), halved
    return w, math.inf, halved


def _functions(model):
    """``(op, full, x_of_w, guess)`` CasADi Functions, kept in ``model.derived``: the fixed-θ residual and its
    Jacobian in z (PlantModel._op_solver's G), the full problem's (θ free, actuator given), the state of a
    full-problem w, and the native guess."""
    import casadi as ca

    def build():
        rf, G, free, theta_idx, act, other_u = model._op_solver
        z, par = G.sx_in(0), G.sx_in(1)
        r = G(z, par)
        op = ca.Function("rest_op", [z, par], [r, ca.jacobian(r, z)])
        ss = model.derived.steady_state_problem
        up = ca.vertcat(model.u, model.p)
        full = ca.Function("rest_full", [ss.w, up], [ss.resid, ss.jac])
        xw = ca.Function("rest_full_x", [ss.w, up], [ss.x_of_w])
        guess = ca.Function("rest_full_guess", [model.x, up], [ss.w_guess])
        return op, full, xw, guess

    return model.derived.get(("rest_select", "functions"), build)


def _call(f, *a):
    r, J = f(*a)
    return np.array(r.full(), dtype=float).ravel(), np.array(J.full(), dtype=float)


class _Native:
    """The rule's steps on a PlantModel (its residuals and guesses; Newton from :func:`newton`)."""

    def __init__(self, model, actuator, p, inputs, deadline):
        self.m, self.a, self.inputs, self.deadline = model, float(actuator), inputs, deadline
        self.op, self.full, self.xw, self.guess = _functions(model)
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
        halve = True          # (the FMU's C halves a step onto an unusable point, then tries the further starts)
        out = newton(lambda z: _call(self.op, z, par), z0, self.deadline, where, halve)
        # where the first start fails: the component-declared further starts, in order (as the FMU's C)
        for k, off in retries:
            if out[1] <= ACCEPT and math.isfinite(out[0][-1]):
                break
            z1 = z0.copy()
            z1[k] += off
            out = newton(lambda z: _call(self.op, z, par), z1, self.deadline, where, halve)
        return out

    def columns(self, thetas):
        """(Z, max|r|) of the fixed-angle solves at every angle of ``thetas`` in one call: the model's own
        solver (CasADi's Newton with the components' further starts, PlantModel._op_columns)."""
        if self.deadline is not None:
            self.deadline.check("the fixed-angle solves")
        return self.m._op_columns(np.asarray(thetas, dtype=float), self.p_lift, self.uo)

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
        w, r, _ = newton(lambda v: _call(self.full, v, self.up), w0, self.deadline,
                         f"Newton with θ free from {math.degrees(th0):.3f} deg")
        return w, r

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

    Each root is refined by Brent's method and then solved with θ free and the actuator given (as the FMU
    does), so ``u`` holds the given input. When the fixed-angle solve at the root needed no halved step (the
    normal case) the result is checked by :meth:`PlantModel.operating_point` (actuator limit, relief valve,
    asymmetric inputs) and is its state. Raises :class:`InputError` when there is no stable rest (naming the
    unstable roots passed over), :class:`SolverError` on the time-out."""
    from scipy.optimize import brentq

    unit = model.unit("u", model.actuator)
    deadline = Deadline(timeout_s, f"rest state for {model.actuator} = {actuator:g} {unit}")
    N = _Native(model, actuator, p, inputs, deadline)
    lo, hi = theta_guess
    s_lo, s_hi = model._stop_range(p)
    lo, hi = max(lo, s_lo), min(hi, s_hi)   # no steady state beyond a joint stop's compliance
    grid = np.linspace(lo, hi, N_SCAN)
    gaps = np.array([N.gap(float(t)) for t in grid])
    found = {}

    def refine(kind, a, b=None):
        th = a if kind == "point" else brentq(lambda t: N.gap(t), a, b, xtol=XTOL, rtol=4 * np.finfo(float).eps,
                                               maxiter=BRENT_MAX_ITER)
        z, r, halved = N.op_solve(th)
        w = np.concatenate([z[:-1], [th]])
        w1, r2, _ = newton(lambda v: _call(N.full, v, N.up), w, deadline, "Newton with θ free at the root")
        if not r2 <= ACCEPT and r <= ACCEPT and abs(N.gap(th)) <= 1e-9:
            # the polish with θ free left the branch (the ball's contact point jumps between the pad face and the
            # tip edge); the fixed-angle solve at Brent's root is the rest already
            w1, r2 = w, r
        w = w1
        if not r2 <= ACCEPT:
            raise SolverError(f"the rest state near {math.degrees(th):.4f} deg did not converge (residual {r2:.3g})",
                              t=None, reason="newton did not converge")
        found[float(w[-1])] = (w, th, halved)
        return float(w[-1])

    def stability(th):
        w = found[th][0]
        return N.stability(*N.state(w))

    def stops():
        out = []
        for end, gap, below in ((lo, gaps[0], True), (hi, gaps[-1], False)):
            if not math.isfinite(gap) or (gap <= 0 if below else gap >= 0):
                continue
            w, r = N.full_solve(end)
            if np.all(np.isfinite(w)) and r <= ACCEPT and (w[-1] < lo if below else w[-1] > hi):
                found[float(w[-1])] = (w, None, True)
                out.append(float(w[-1]))
        return out

    th, rejected = select(scan_roots(grid, gaps), refine, stability, stops, deadline)
    if th is None:
        why = f"; the steady states there are unstable: {unstable_text(rejected)}" if rejected else ""
        raise InputError(f"no stable steady state for {model.actuator} = {actuator:g} {unit} with θ in "
                         f"[{math.degrees(lo):.0f}, {math.degrees(hi):.0f}] deg or against a joint stop{why}")
    w, th_scan, halved = found[th]
    if th_scan is not None and not halved:
        return model.operating_point(th_scan, p=p, **inputs)
    x, u = N.state(w)
    lim = model._lifted(p)[1]
    if lim is not None and abs(u[N.act]) > lim:
        raise InputError(f"no steady state for {model.actuator} = {actuator:g} {unit} within the drive's limit: the rest "
                         f"at {math.degrees(th):.3f} deg needs {model.actuator} = {u[N.act]:.4g} {unit}, beyond "
                         f"{model._actuator_limit} = {lim:g} {unit}")
    return x, u
