"""What an FMU exposes: its variables (names, units, bounds, start values, value references) and the
CasADi Functions behind them. Built from an assembled model, never written by hand.

The value-reference layout (time, states, derivatives, inputs, model outputs, parameters, solver
parameters, discrete states, enumerations) is computed here (:func:`vr_offsets`) and generated into the
model's C record, so the C layer and the modelDescription use the same numbers.

* :func:`plant_spec` — the plant (:class:`~hydrogrip.dynamics.plant.PlantModel`): continuous states,
  ``ode``/``out`` plus the exact Jacobian and forward directional derivatives.
* :func:`hydrogrip.fmu.controller.controller_spec` — the discrete 2-DOF controller.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hydrogrip.dynamics import rest_select as _rs
from hydrogrip.dynamics import units
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.quantities import QUANTITIES
from hydrogrip.dynamics.plant import PlantModel

__all__ = ["PLANT_OUTPUTS", "SOLVER_PARAMS", "INIT_TYPE", "INIT_ITEMS", "INIT_MODE", "NEWTON", "FIXED_GROUPS",
           "FmuVariable", "FmuSpec", "vr_offsets", "inclusive_lo", "solver_variables", "init_variable",
           "init_mode_variable", "check_spec_args", "plant_spec", "inclusive_hi"]

#: the plant FMU's outputs (when the model has them and they are not constant); other model outputs are
#: exposed as local variables
PLANT_OUTPUTS = ("theta", "p_high", "p_low", "dp", "omega", "slip_margin")
#: co-simulation solver parameters (name, start, min, max, unit, description); generated into model.c
#: (``s_*`` arrays) and the modelDescription from this one table; only FMUs with continuous states have them
SOLVER_PARAMS = (
    ("solver.rtol", 1e-6, 1e-12, 0.1, "1", "relative tolerance of the co-simulation solver (Rosenbrock)"),
    ("solver.atol", 1e-8, 1e-16, 1.0, "1", "absolute tolerance of the co-simulation solver, on states divided by their nominal"),
    ("solver.max_step", 0.0, 0.0, 1e3, "s", "largest internal step of the co-simulation solver (0: the communication step)"),
    ("solver.init_timeout", _rs.TIMEOUT_S, 0.0, 1e4, "s", "wall-time bound of the steady-state initialisation (then "
     "it fails with a message)"),
)
#: the initialisation-mode enumeration ``init`` (item name, value, description); value 1 is HG_INIT_STEADY_STATE
INIT_TYPE = "hydrogrip.Initialization"
INIT_ITEMS = (
    ("steady-state", 1, "solve der(x) = 0 for the parameters and inputs set (the rest state by hydrogrip's rule, "
                        "the native PlantModel.rest_state's: the first stable steady state of a scan of the finger "
                        "angle, or the rest against a joint stop); the states' start values are not used; read in "
                        "initialisation mode, states, derivatives and outputs are the solved ones"),
    ("start-values", 2, "start from the states' start values as set"),
)
#: the Integer twin of ``init`` for masters that cannot set enumerations (libcosim): 0 follows ``init``
INIT_MODE = ("init_mode", 0, 0, 2, "initialisation mode as an Integer, for masters that set no enumerations: 0 = as "
             "the enumeration init; " + "; ".join(f"{v} = {n}" for n, v, _ in INIT_ITEMS))
#: settings of the steady-state solve: Newton's as PlantModel.operating_point's (CasADi rootfinder "newton":
#: abstol, abstolStep, max_iter; a solution is accepted at residual <= 1e-6) and the rest-state rule's
#: constants, from its one definition (hydrogrip.dynamics.rest_select: the scan of the finger angle over
#: [0, 2.5] rad within the joint stops, Brent, the stability tolerance, the time-out)
NEWTON = dict(abstol=1e-13, steptol=1e-15, max_iter=_rs.MAX_ITER, accept=_rs.ACCEPT, theta_lo=0.0, theta_hi=2.5,
              n_grid=_rs.N_SCAN, xtol=_rs.XTOL, brent_max_iter=_rs.BRENT_MAX_ITER, zero_rel=_rs.ZERO_REL,
              eig_tol_abs=_rs.EIG_TOL_ABS, eig_tol_rel=_rs.EIG_TOL_REL, timeout_s=_rs.TIMEOUT_S)
#: parameter groups that are ``fixed`` (set before initialization only): they define the geometry and
#: the oil volumes of the circuit, whose bookkeeping (oil conservation) must not jump during a run;
#: the others (object, finger damping, motor, pump, sensors) are ``tunable``. With ``init = steady-state``
#: the steady state is solved with the values set, so changing them re-initialises consistently.
FIXED_GROUPS = ("gripper", "oil", "reservoir")


@dataclass
class FmuVariable:
    """One FMU variable. ``kind`` ∈ time, x, dx, u, y, p, s, z, e; ``index`` within its kind.
    ``lo``/``hi`` are inclusive (FMI's ``min``/``max``) and are exactly what the C layer checks."""

    name: str
    vr: int
    kind: str
    index: int
    causality: str
    variability: str
    description: str = ""
    unit: str | None = "1"
    start: float | None = None
    initial: str | None = None
    lo: float | None = None
    hi: float | None = None
    nominal: float | None = None
    derivative_of: int | None = None  # vr of the state (for kind dx)
    declared_type: str | None = None  # enumeration type (kind e)

    @property
    def display_unit(self) -> str | None:
        if self.unit is None:
            return None
        d = units.display_unit(self.unit)
        return d if d != self.unit else None


@dataclass
class FmuSpec:
    """Everything the exporter needs: sizes, variables, functions, structure, experiment."""

    model_name: str
    identifier: str
    description: str
    nx: int
    nu: int
    ny: int
    np: int
    nz: int
    variables: list[FmuVariable]
    functions: dict  # name -> ca.Function: ode, out, jac, dir (continuous); update (discrete)
    output_deps: dict  # vr of an output -> list of vr it depends on (states, inputs)
    derivative_deps: dict  # vr of a derivative -> list of vr (states, inputs)
    initial_deps: dict  # vr of an initial unknown -> list of vr (states, inputs, parameters)
    p_rate: int = -1
    ns: int = 0
    ne: int = 0
    y_init_z: list | None = None  # discrete model: output -> discrete state it equals before the first sample
    init: dict = field(default_factory=dict)  # steady-state initialisation: nw, theta_idx, Newton settings
    #: state index -> its declared bounds: dict(lo, hi, lo_open, hi_open, lo_p, hi_p (index in the FMU's
    #: parameters of a bound that is a parameter, -1: the number), lo_name, hi_name, message)
    x_domain: dict = field(default_factory=dict)
    experiment: dict = field(default_factory=lambda: dict(startTime=0.0, stopTime=10.0, tolerance=1e-6, stepSize=1e-3))
    meta: dict = field(default_factory=dict)  # written as a vendor annotation (fidelity, parameter set)
    me: bool = True

    def by_kind(self, kind: str) -> list[FmuVariable]:
        return [v for v in self.variables if v.kind == kind]

    def var(self, name: str) -> FmuVariable:
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    @property
    def token(self) -> str:
        """Instantiation token / GUID: a hash of everything that defines the binary's interface."""
        blob = json.dumps([self.model_name, self.identifier, [(v.name, v.vr, v.kind, v.start) for v in self.variables],
                           self.meta], sort_keys=True, default=str)
        h = hashlib.sha1(blob.encode()).hexdigest()
        return "{%s-%s-%s-%s-%s}" % (h[:8], h[8:12], h[12:16], h[16:20], h[20:32])


def vr_offsets(nx: int, nu: int, ny: int, np_: int, nz: int, ns: int = 0, ne: int = 0) -> dict:
    """Value-reference offsets of each kind: time, states, derivatives, inputs, outputs, parameters,
    solver parameters, discrete states, enumerations. Written into model.c (``vr_*``) and used for the
    modelDescription, so the two cannot differ."""
    o = {"time": 0, "x": 1}
    o["dx"] = o["x"] + nx
    o["u"] = o["dx"] + nx
    o["y"] = o["u"] + nu
    o["p"] = o["y"] + ny
    o["s"] = o["p"] + np_
    o["z"] = o["s"] + ns
    o["e"] = o["z"] + nz
    o["end"] = o["e"] + ne
    return o


def inclusive_lo(lo, lo_open: bool):
    """FMI ``min`` of a bound: inclusive, so an open lower bound ``v > lo`` becomes the next double above lo."""
    lo = _finite(lo)
    return None if lo is None else (float(np.nextafter(lo, np.inf)) if lo_open else lo)


def inclusive_hi(hi, hi_open: bool):
    """FMI ``max`` of a bound: inclusive, so an open upper bound ``v < hi`` becomes the next double below hi."""
    hi = _finite(hi)
    return None if hi is None else (float(np.nextafter(hi, -np.inf)) if hi_open else hi)


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def _deps(model, of: str, rows, col_vrs) -> list[list[int]]:
    """For each model row in ``rows`` of ``of`` (``xdot`` or ``y``), the value references of the states and
    inputs it structurally depends on (the model's Jacobian sparsity, ``model.derived.sparsity``);
    ``col_vrs``: the value reference of each state and model input (None: not exported)."""
    if not rows:
        return []
    r, c = model.derived.sparsity(of, "xu").get_triplet()
    out = {row: set() for row in rows}
    for a, b in zip(r, c):
        if a in out and col_vrs[b] is not None:
            out[a].add(col_vrs[b])
    return [sorted(out[row]) for row in rows]


def solver_variables(off: dict) -> list[FmuVariable]:
    return [FmuVariable(n, off["s"] + k, "s", k, "parameter", "tunable", d, u, start=s, initial="exact", lo=lo, hi=hi)
            for k, (n, s, lo, hi, u, d) in enumerate(SOLVER_PARAMS)]


def init_variable(off: dict) -> FmuVariable:
    return FmuVariable("init", off["e"], "e", 0, "parameter", "fixed",
                       "initialisation: " + "; ".join(f"{n} ({v}): {d}" for n, v, d in INIT_ITEMS), None,
                       start=1, initial="exact", lo=1, hi=len(INIT_ITEMS), declared_type=INIT_TYPE)


def init_mode_variable(off: dict) -> FmuVariable:
    """The Integer ``init_mode`` (FMI 2 Integer, FMI 3 Int64; no declared type): ``init`` for masters that
    set no enumerations."""
    name, start, lo, hi, desc = INIT_MODE
    return FmuVariable(name, off["e"] + 1, "e", 1, "parameter", "fixed", desc, None, start=start, initial="exact",
                       lo=lo, hi=hi)


def _depends(expr, sym) -> bool:
    return expr.numel() > 0 and bool(ca.depends_on(expr, sym))


def check_spec_args(where: str, identifier: str, stop_time: float) -> float:
    """The FMU's model identifier (a C identifier: it names the shared library and every exported symbol)
    and its default-experiment stop time [s], checked before any code is generated."""
    if not (isinstance(identifier, str) and identifier.isidentifier() and identifier.isascii()):
        raise InputError(f"{where}: identifier {identifier!r} must be a C identifier (ASCII letters, digits and _, "
                         "not starting with a digit)")
    return QUANTITIES["stop_time"].check(stop_time, f"{where}: stop_time")


def plant_spec(model: PlantModel, x0=None, u0=None, *, identifier: str = "hydrogrip_plant",
               outputs=PLANT_OUTPUTS, stop_time: float = 10.0, meta: dict | None = None) -> FmuSpec:
    """The FMU view of an assembled plant: only what the chosen levels use.

    * inputs: those ``ẋ`` or ``y`` depend on (no ``F_d`` without an object);
    * outputs: the model outputs that are not constant (no ``slip_margin`` without an object);
      ``outputs`` of them are FMU outputs, the others local variables;
    * parameters: those the derivatives, the kept outputs or the steady-state residual depend on
      (structural dependency, CasADi ``depends_on``), with the model's names;
    * ``init`` (enumeration, default ``steady-state``): the FMU solves its steady state in
      initialisation mode (``model.derived.steady_state_problem``), or starts from the states' start values.

    Parameters
    ----------
    model : PlantModel
    x0, u0 : array, optional
        Start values of the states and inputs (default: the rest state at zero actuator input). With
        ``init = steady-state`` the states' start values are the Newton solve's first guess.
    outputs : tuple of str
        Model outputs that become FMU outputs (the others are local variables); with lagging sensors
        ``theta_meas`` and ``dp_meas`` are outputs too.
    identifier : str
        The FMU's model identifier (its shared library's name).
    stop_time : float
        The default experiment's stop time [s].
    meta : dict, optional
        Written into the model description as a vendor annotation (fidelity, parameter set).

    Returns
    -------
    FmuSpec
        Sizes (``nx``, ``nu``, ``ny``, ``np``), the variables with value references, units and bounds, the
        CasADi functions the C code is generated from, the dependency structure and the experiment.

    Raises
    ------
    InputError, SolverError
        No rest state at zero actuator input when ``x0`` is not given (as :meth:`PlantModel.rest_state`).

    Examples
    --------
    Without an object the push ``F_d`` and the friction margins drop out of the FMU:

    >>> from hydrogrip.dynamics.plant import Fidelity, PlantModel
    >>> from hydrogrip.fmu import plant_spec
    >>> model = PlantModel(Fidelity.named("minimal", object="none"))
    >>> spec = plant_spec(model, stop_time=2.0)
    >>> spec.nx, [v.name for v in spec.by_kind("u")], spec.experiment["stopTime"]
    (3, ['i_cmd'], 2.0)
    >>> "slip_margin" in [v.name for v in spec.by_kind("y")], spec.var("theta").causality
    (False, 'output')
    """
    stop_time = check_spec_args("plant_spec", identifier, stop_time)
    if x0 is None or u0 is None:
        x0, u0 = model.rest_state(0.0)
    for name, v, n in (("x0", x0, model.n_states), ("u0", u0, len(model.inputs))):
        v = np.asarray(v, dtype=float)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise InputError(f"plant_spec: {name} must be {n} finite values (the model's "
                             f"{'states' if name == 'x0' else 'inputs'}), got shape {v.shape}")
    if model.fidelity.sensors != "ideal":  # what a controller should read when the sensors lag
        outputs = tuple(outputs) + tuple(n for n in ("theta_meas", "dp_meas") if n not in outputs)
    x0, u0 = np.asarray(x0, float), np.asarray(u0, float)
    x, u, p = model.x, model.u, model.p
    xup = ca.vertcat(x, u, p)
    y_keep = [i for i in range(len(model.outputs)) if _depends(model.y[i], xup)]
    y_fmu = ca.vertcat(*[model.y[i] for i in y_keep])
    missing = [o for o in outputs if o not in model.output_names]
    if missing:
        raise ValueError(f"the model has no output(s) {missing}")
    outputs = tuple(o for o in outputs if model.index("y", o) in y_keep)
    ss = model.derived.steady_state_problem
    w, resid, x_of_w, w_guess, theta_idx = ss.w, ss.resid, ss.x_of_w, ss.w_guess, ss.theta_idx
    dyn = ca.vertcat(model.xdot, y_fmu)
    u_keep = [i for i in range(len(model.inputs)) if _depends(dyn, u[i])]
    p_keep = [i for i in range(len(model.param_names)) if _depends(ca.vertcat(dyn, resid), p[i])]
    uf = ca.vertcat(*[u[i] for i in u_keep])
    pf = ca.vertcat(*[p[i] for i in p_keep])
    nx, nu, ny, np_ = model.n_states, len(u_keep), len(y_keep), len(p_keep)
    ns, ne = len(SOLVER_PARAMS), 2
    off = vr_offsets(nx, nu, ny, np_, 0, ns, ne)
    V: list[FmuVariable] = [FmuVariable("time", 0, "time", 0, "independent", "continuous", "simulation time", "s")]
    # the states' declared bounds at the FMU's parameters (a bound that is a parameter: at its start value;
    # the C checks it at the parameter's current value) — the modelDescription's min/max and the C's domain
    from hydrogrip.dynamics.simulate import state_bounds

    p_start = np.asarray(model.p_nominal, float)
    bounds = {i: (lo, hi) for i, _, lo, hi in state_bounds(model, p_start)}
    for i, s in enumerate(model.states):
        lo, hi = bounds.get(i, (-math.inf, math.inf))
        V.append(FmuVariable(s.name, off["x"] + i, "x", i, "local", "continuous", s.description, s.unit,
                             start=float(x0[i]), initial="approx", nominal=float(s.nominal),
                             lo=inclusive_lo(lo, s.lo_open), hi=inclusive_hi(hi, s.hi_open)))
    for i, s in enumerate(model.states):
        V.append(FmuVariable(f"der({s.name})", off["dx"] + i, "dx", i, "local", "continuous",
                             f"time derivative of {s.name}", _rate_unit(s.unit), derivative_of=off["x"] + i))
    for k, i in enumerate(u_keep):
        s = model.inputs[i]
        V.append(FmuVariable(s.name, off["u"] + k, "u", k, "input", "continuous", s.description, s.unit,
                             start=float(u0[i]), lo=_finite(s.lo), hi=_finite(s.hi)))
    for k, i in enumerate(y_keep):
        s = model.outputs[i]
        V.append(FmuVariable(s.name, off["y"] + k, "y", k, "output" if s.name in outputs else "local",
                             "continuous", s.description, s.unit))
    for k, i in enumerate(p_keep):
        n, meta_p, val = model.param_names[i], model.param_meta[i], model.p_nominal[i]
        V.append(FmuVariable(n, off["p"] + k, "p", k, "parameter",
                             "fixed" if n.split(".")[0] in FIXED_GROUPS else "tunable",
                             f"{meta_p['description']} [{meta_p['source']}]", meta_p["unit"], start=float(val),
                             initial="exact", lo=inclusive_lo(meta_p["lo"], bool(meta_p["lo_open"])),
                             hi=_finite(meta_p["hi"])))
    V += solver_variables(off)
    V += [init_variable(off), init_mode_variable(off)]

    # the model's own derived Functions (model.derived: the one owner of its Jacobians), evaluated with the
    # FMU's inputs and parameters; the unused ones reach no equation, so they drop out
    d = model.derived
    dx, du, dp = (ca.SX.sym("dx", nx), ca.SX.sym("du", nu), ca.SX.sym("dp", np_))
    du_full, dp_full = [ca.SX(0)] * len(model.inputs), [ca.SX(0)] * len(model.param_names)
    for k, i in enumerate(u_keep):
        du_full[i] = du[k]
    for k, i in enumerate(p_keep):
        dp_full[i] = dp[k]
    dxdot, dy = d.directional(x, u, p, dx, ca.vertcat(*du_full), ca.vertcat(*dp_full))
    functions = {
        "ode": ca.Function("ode", [x, uf, pf], [model.xdot]),
        "out": ca.Function("out", [x, uf, pf], [y_fmu]),
        "jac": ca.Function("jac_x", [x, uf, pf], [d.jac_x_dense(x, u, p)]),
        "dir": ca.Function("dir", [x, uf, pf, dx, du, dp], [dxdot, ca.vertcat(*[dy[i] for i in y_keep])]),
        # the steady-state residual is the FMU's own (PlantModel.operating_point's G with the roles swapped)
        "init_guess": ca.Function("init_guess", [x, uf, pf], [w_guess]),
        "init_res": ca.Function("init_res", [w, uf, pf], [resid, ss.jac]),
        "init_x": ca.Function("init_x", [w, uf, pf], [x_of_w]),
        "init_op": _init_op(model, ss, uf, pf),
    }
    col_vrs = [off["x"] + i for i in range(nx)] + [None] * len(model.inputs)
    for k, i in enumerate(u_keep):
        col_vrs[nx + i] = off["u"] + k
    dep_y = _deps(model, "y", y_keep, col_vrs)
    dep_dx = _deps(model, "xdot", list(range(nx)), col_vrs)
    out_vrs = [v for v in V if v.kind == "y" and v.causality == "output"]
    output_deps = {v.vr: dep_y[v.index] for v in out_vrs}
    derivative_deps = {off["dx"] + i: dep_dx[i] for i in range(nx)}
    # at initialisation the states are unknowns too (steady state, or their start values): outputs,
    # states and derivatives depend on the knowns through them, which ModelStructure states by leaving
    # the dependencies out ("depends on all knowns")
    initial_deps = {**{v.vr: None for v in out_vrs}, **{off["x"] + i: None for i in range(nx)},
                    **{off["dx"] + i: None for i in range(nx)}}
    # the valid domain of the states, as declared with them (bound and what leaving it means)
    def p_index(name):
        if not name or name not in model.param_names:
            return -1
        j = model.param_names.index(name)
        return p_keep.index(j) if j in p_keep else -1

    domain = {i: dict(lo=lo, hi=hi, lo_open=bool(v.lo_open), hi_open=bool(v.hi_open), lo_p=p_index(v.lo_param),
                      hi_p=p_index(v.hi_param), lo_name=v.lo_param, hi_name=v.hi_param, message=v.bound_message)
              for i, v, lo, hi in state_bounds(model, p_start)}
    meta = dict(meta or {})
    meta.setdefault("fidelity", model.fidelity.as_dict())
    spec = FmuSpec("hydrogrip plant", identifier,
                   "Hydraulically-driven soft gripper plant (hydrogrip; Yamamoto et al., Adv. Robotics 2026), "
                   f"fidelity {', '.join(f'{k}={v}' for k, v in model.fidelity.as_dict().items())}",
                   nx, nu, ny, np_, 0, V, functions, output_deps, derivative_deps, initial_deps,
                   x_domain=domain, experiment=dict(startTime=0.0, stopTime=float(stop_time), tolerance=1e-6,
                                                    stepSize=1e-3), meta=meta, ns=ns, ne=ne)
    act = model.index("u", model.actuator)
    stop = {k: (p_keep.index(model.index("p", f"finger.{k}")) if model.has_param(f"finger.{k}") and
                model.index("p", f"finger.{k}") in p_keep else -1) for k in ("theta_min", "theta_max")}
    spec.init = dict(nw=int(w.numel()), theta_idx=list(theta_idx), act_u=u_keep.index(act),
                     p_theta_min=stop["theta_min"], p_theta_max=stop["theta_max"],
                     stop_depth=float(model.STOP_DEPTH), retries=model.op_retries(), **NEWTON)
    return spec


def _init_op(model: PlantModel, ss, uf, pf) -> ca.Function:
    """``(z, θ, u, p) -> (r, ∂r/∂z)``: the steady-state residual at a fixed finger angle θ with the actuator as
    the last unknown (z = free states scaled, actuator), the native operating point's problem
    (``PlantModel._op_solver``'s G) with the limits lifted as ``PlantModel._lifted`` lifts them (the actuator
    limit at 1e12, the relief valve shut) — the rest-state rule's scan (hydrogrip.dynamics.rest_select)."""
    nw = int(ss.w.numel())
    act = model.index("u", model.actuator)
    z, th = ca.SX.sym("z", nw), ca.SX.sym("th")
    r = ca.substitute(ss.resid, ca.vertcat(ss.w, model.u[act]), ca.vertcat(z[: nw - 1], th, z[nw - 1]))
    lift = []
    if model.has_param("relief.K_rv"):
        lift.append((model.p[model.index("p", "relief.K_rv")], 0.0))
    if model._actuator_limit is not None and model.has_param(model._actuator_limit):
        lift.append((model.p[model.index("p", model._actuator_limit)], 1e12))
    for sym, val in lift:
        r = ca.substitute(r, sym, ca.SX(val))
    return ca.Function("init_op", [z, th, uf, pf], [r, ca.densify(ca.jacobian(r, z))])


def _rate_unit(u: str) -> str:
    """Unit of the time derivative of a quantity in unit ``u``: the unit parser's algebra (``K`` → ``K/s``)."""
    return units.rate_unit(u)
