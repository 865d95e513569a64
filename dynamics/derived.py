"""The one owner of every function derived from a model's symbolic equations.

A :class:`~.plant.PlantModel` holds one :class:`DerivedFunctions` (``model.derived``). Everything built
from ``ode``/``out``/``energy`` — state and input Jacobians, directional derivatives, Jacobian sparsity,
the RK4 step, column maps, compiled variants, integrator factories, the closed-loop sample — is built
here on first use and cached on that object, so it is built once per model and dies with it. Simulation
(:mod:`.simulate`), linearisation and tuning (:mod:`hydrogrip.controllers.linearize`), the closed loop
(:mod:`hydrogrip.controllers.loop`), the FMU spec (:mod:`hydrogrip.fmu.spec`, including the Jacobian of its
steady-state initialisation) and the benchmarks ask it; nothing else builds a Jacobian of the model.

Callers that derive something of their own (the closed-loop sample needs the controller's law) use
:meth:`DerivedFunctions.get` with a key and a builder: the result is cached here too, never in a module
global keyed by ``id(model)``.
"""

from __future__ import annotations

from functools import cached_property
from typing import NamedTuple

import casadi as ca

from . import compiled as cc
from .errors import SolverError

__all__ = ["SteadyStateProblem", "DerivedFunctions"]


class SteadyStateProblem(NamedTuple):
    """The steady-state initialisation as CasADi expressions of the model's own symbols (see
    :attr:`DerivedFunctions.steady_state_problem`)."""

    w: ca.SX            #: unknowns: the free states scaled by their nominal values, then θ [rad]
    resid: ca.SX        #: the residual (rows of PlantModel.operating_point's G)
    jac: ca.SX          #: ∂resid/∂w, dense
    x_of_w: ca.SX       #: the state vector in terms of w
    w_guess: ca.SX      #: the native first guess, in terms of the model's x, u, p
    theta_idx: list     #: indices of the finger angles in x


class DerivedFunctions:
    """Lazily built, cached functions of one model (see the module docstring)."""

    #: most entries of the generic cache before it is emptied (keys such as grid sizes can grow without bound)
    MAX_ENTRIES = 96

    def __init__(self, model):
        self._model = model
        self._memo: dict = {}

    # --- the generic cache ---------------------------------------------------------------------
    def get(self, key, build):
        """``build()`` on first request of ``key``, the cached result afterwards."""
        try:
            return self._memo[key]
        except KeyError:
            pass
        if len(self._memo) >= self.MAX_ENTRIES:
            keep = {k: v for k, v in self._memo.items() if not (isinstance(k, tuple) and k and k[0] == "map")}
            self._memo = keep
        v = self._memo[key] = build()
        return v

    def clear(self, keep_symbolic: bool = True):
        """Forget what was derived (a benchmark's cold start): integrators, compiled code, closed-loop
        samples. With ``keep_symbolic`` the symbolic Jacobians, RK4 step and maps stay (cheap to keep,
        what a cold start in the benchmarks has always kept)."""
        if keep_symbolic:
            self._memo = {k: v for k, v in self._memo.items() if isinstance(k, tuple) and k[0] in ("map", "sparsity")}
            return
        self._memo.clear()
        for name in ("state_jacobian", "jacobians", "jac_x_dense", "directional", "rk4_step", "nominal", "ode_hoisted",
                     "rk4_step_q"):
            self.__dict__.pop(name, None)

    # --- Jacobians -------------------------------------------------------------------------------
    @cached_property
    def state_jacobian(self) -> ca.Function:
        """``(x, u, p) -> A = ∂ẋ/∂x`` (exact, sparse)."""
        m = self._model
        return ca.Function("ode_jac_x", [m.x, m.u, m.p], [ca.jacobian(m.xdot, m.x)], ["x", "u", "p"], ["A"])

    @cached_property
    def jac_x_dense(self) -> ca.Function:
        """``(x, u, p) -> ∂ẋ/∂x`` dense (the FMU's C)."""
        m = self._model
        return ca.Function("jac_x", [m.x, m.u, m.p], [ca.densify(ca.jacobian(m.xdot, m.x))])

    @cached_property
    def jacobians(self) -> ca.Function:
        """``(x, u, p) -> (A, B, C, D)``: ∂ẋ/∂x, ∂ẋ/∂u, ∂y/∂x, ∂y/∂u (exact; the linearisation)."""
        m = self._model
        return ca.Function("lin", [m.x, m.u, m.p],
                           [ca.jacobian(m.xdot, m.x), ca.jacobian(m.xdot, m.u),
                            ca.jacobian(m.y, m.x), ca.jacobian(m.y, m.u)],
                           ["x", "u", "p"], ["A", "B", "C", "D"])

    @cached_property
    def directional(self) -> ca.Function:
        """``(x, u, p, dx, du, dp) -> (dẋ, dy)``: forward directional derivatives along the seed (dx, du, dp)."""
        m = self._model
        nx, nu, npar = m.x.numel(), m.u.numel(), m.p.numel()
        dx, du, dp = ca.SX.sym("dx", nx), ca.SX.sym("du", nu), ca.SX.sym("dp", npar)
        xup, seed = ca.vertcat(m.x, m.u, m.p), ca.vertcat(dx, du, dp)
        return ca.Function("dir", [m.x, m.u, m.p, dx, du, dp], [ca.jtimes(m.xdot, xup, seed), ca.jtimes(m.y, xup, seed)])

    def sparsity(self, of: str, wrt: str) -> ca.Sparsity:
        """Structural dependence of ``of`` ∈ {"xdot", "y"} on ``wrt`` ∈ {"xu", "xup"} (rows × columns)."""
        def build():
            m = self._model
            expr = {"xdot": m.xdot, "y": m.y}[of]
            syms = {"xu": ca.vertcat(m.x, m.u), "xup": ca.vertcat(m.x, m.u, m.p)}[wrt]
            return ca.jacobian(expr, syms).sparsity()
        return self.get(("sparsity", of, wrt), build)

    # --- the steady-state initialisation (the FMU's) ----------------------------------------------
    @cached_property
    def steady_state_problem(self) -> SteadyStateProblem:
        """The steady-state initialisation as CasADi expressions of the model's own symbols.

        The residual is the one of :meth:`PlantModel.operating_point` (its Newton function ``G``: every
        free state's derivative scaled by its nominal except the finger rates and the reservoir, the oil
        conservation, θ̇_j = 0 and the first finger's balance as a torque), with the roles swapped the way
        :meth:`PlantModel.rest_state` uses it: the actuator input is given, the unknowns are the free states
        (scaled) and the common finger angle θ. ``jac`` = ∂resid/∂w is the residual's exact Jacobian (the
        FMU's Newton solve); ``w_guess`` is the native starting point (``_guess_fn`` at the mean finger angle
        of ``model.x``).
        """
        model = self._model
        rf, G, free, theta_idx, act, other_u = model._op_solver
        nx, nf = model.n_states, len(free)
        w = ca.SX.sym("w", nf + 1)
        th = w[nf]
        uo = ca.vertcat(*[model.u[i] for i in other_u])
        resid = G(ca.vertcat(w[:nf], model.u[act]), ca.vertcat(th, uo, model.p))
        nom = [float(model.states[i].nominal) for i in free]
        xs = [None] * nx
        for k, i in enumerate(free):
            xs[i] = w[k] * nom[k]
        for i in theta_idx:
            xs[i] = th
        for i in range(nx):   # "held" states (the ball body's bristles and slip) keep their start value, as in G
            if xs[i] is None:
                xs[i] = ca.SX(model.states[i].start)
        x_of_w = ca.vertcat(*xs)
        # the guess: as PlantModel._op_columns, at the mean of the finger angles of the start state
        th0 = sum(model.x[i] for i in theta_idx) / len(theta_idx)
        Xg = [ca.SX(0)] * nx
        for i in theta_idx:
            Xg[i] = th0
        Ug = [ca.SX(0)] * len(model.inputs)
        for i in other_u:
            Ug[i] = model.u[i]
        guess = model._guess_fn(ca.vertcat(*Xg), ca.vertcat(*Ug), model.p)
        w0 = [ca.SX(0)] * (nf + 1)
        for k, i in enumerate(free):
            nme = model.state_names[i]
            if nme in model._guess_names:
                w0[k] = guess[model._guess_names.index(nme)] / nom[k]
        w0[nf] = th0
        return SteadyStateProblem(w, resid, ca.densify(ca.jacobian(resid, w)), x_of_w, ca.vertcat(*w0),
                                  list(theta_idx))

    # --- steps and maps ----------------------------------------------------------------------------
    @cached_property
    def rk4_step(self) -> ca.Function:
        """One classical RK4 step ``(x, u, p, h) -> x_next`` of the plant."""
        m = self._model
        X, U, P, H = (ca.MX.sym(n, k) for n, k in (("x", m.n_states), ("u", len(m.inputs)),
                                                  ("p", m.p.numel()), ("h", 1)))
        k1 = m.ode(X, U, P)
        k2 = m.ode(X + H / 2 * k1, U, P)
        k3 = m.ode(X + H / 2 * k2, U, P)
        k4 = m.ode(X + H * k3, U, P)
        return ca.Function("rk4", [X, U, P, H], [X + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                           ["x", "u", "p", "h"], ["x_next"])

    @cached_property
    def ode_hoisted(self) -> tuple[ca.Function, ca.Function]:
        """The ``ode`` split at its parameter-only subexpressions (``casadi.extract_parametric``):
        ``(params, ode_q)`` with ``params(p) -> q`` and ``ode_q(x, u, p, q) -> xdot``, so that
        ``ode_q(x, u, p, params(p)) == ode(x, u, p)`` — the same operations on the same values, bit for bit. A loop
        that holds ``p`` computes ``q`` once instead of at every right-hand side (on the standard rung: 148
        values, about a quarter of the ode's arithmetic)."""
        m = self._model
        x, u, p = m.ode.sx_in()
        e, syms, par = ca.extract_parametric(m.ode(x, u, p), p)
        q = ca.vertcat(*syms) if syms else ca.SX(0, 1)
        e = e[0] if isinstance(e, (list, tuple)) else e
        params = ca.Function("ode_params", [p], [ca.vertcat(*par) if par else ca.SX(0, 1)], ["p"], ["q"])
        return params, ca.Function("ode_q", [x, u, p, q], [e], ["x", "u", "p", "q"], ["xdot"])

    @cached_property
    def rk4_step_q(self) -> ca.Function:
        """:attr:`rk4_step` on :attr:`ode_hoisted`: ``(x, u, p, q, h) -> x_next`` with ``q = params(p)``; bit for bit
        the same step."""
        m = self._model
        ode_q = self.ode_hoisted[1]
        X, U, P, Q, H = (ca.MX.sym(n, k) for n, k in (("x", m.n_states), ("u", len(m.inputs)), ("p", m.p.numel()),
                                                     ("q", ode_q.size1_in(3)), ("h", 1)))
        k1 = ode_q(X, U, P, Q)
        k2 = ode_q(X + H / 2 * k1, U, P, Q)
        k3 = ode_q(X + H / 2 * k2, U, P, Q)
        k4 = ode_q(X + H * k3, U, P, Q)
        return ca.Function("rk4q", [X, U, P, Q, H], [X + H / 6 * (k1 + 2 * k2 + 2 * k3 + k4)],
                           ["x", "u", "p", "q", "h"], ["x_next"])

    @cached_property
    def nominal(self):
        import numpy as np
        return np.array([v.nominal for v in self._model.states], dtype=float)

    def function(self, name: str) -> ca.Function:
        """A model Function by name: ``ode``, ``out``, ``energy`` or one of the derived ones."""
        m = self._model
        base = {"ode": m.ode, "out": m.out, "energy": m.energy_fn}
        return base[name] if name in base else getattr(self, name)

    def map(self, name: str, n: int, reduce_in=(), f: ca.Function | None = None) -> ca.Function:
        """Function ``name`` (or ``f`` under that name) over ``n`` columns in one call, inputs in
        ``reduce_in`` given once for all (cached per name and ``n``). Passing p once rather than tiled
        matters: converting a tiled 55 × n parameter matrix cost three times the evaluation itself."""
        def build():
            g = f if f is not None else self.function(name)
            return g if n == 1 else g.map(f"{name}_map", "serial", n, list(reduce_in), [])
        return self.get(("map", name, n, tuple(reduce_in)), build)

    # --- compiled variants -------------------------------------------------------------------------------
    def columns(self, name: str = "out"):
        """A gcc-compiled :class:`~.compiled.ColumnMap` of Function ``name`` (None without gcc or when it
        cannot be built)."""
        def build():
            if not cc.have_gcc():
                return None
            try:
                return cc.ColumnMap(self.function(name))
            except (OSError, ValueError, SolverError):
                return None
        return self.get(("columns", name), build)

    # --- Jacobians of functions built from the model (calibration's shooting steps) ----------------
    def jacobian_of(self, key, f: ca.Function, wrt, of: int = 0) -> ca.Function:
        """``f``'s inputs ``-> [∂f_of/∂in_w for w in wrt]``: the exact Jacobians of output ``of`` of a
        Function ``f`` built from this model (a multiple-shooting step, an output selection, a rest
        residual) with respect to its inputs numbered ``wrt``, cached under ``("jacobian_of", key)``.

        ``f`` is expanded to SX where it can be (cheap exact derivatives); a Function that cannot be
        expanded is differentiated in MX. The key names what ``f`` is: the same key gives the cached
        Function, whatever ``f`` is passed the second time."""
        wrt = tuple(int(w) for w in wrt)

        def build():
            try:
                g = f.expand() if not f.is_a("SXFunction") else f
                sym = ca.SX.sym
            except RuntimeError:
                g, sym = f, ca.MX.sym
            args = [sym(g.name_in(i), g.sparsity_in(i)) for i in range(g.n_in())]
            y = g(*args)
            y = y[of] if isinstance(y, (list, tuple)) else y
            return ca.Function(f"{g.name()}_jac", args, [ca.jacobian(y, args[w]) for w in wrt],
                               [g.name_in(i) for i in range(g.n_in())],
                               [f"d{g.name_out(of)}_d{g.name_in(w)}" for w in wrt])
        return self.get(("jacobian_of", key), build)
