"""What an FMU exposes: its variables (names, units, bounds, start values, value references) and the
CasADi Functions behind them. Built from an assembled model, never written by hand.

The value-reference layout is the one of the generic C layer (``fmu/c/hg_core.h``): time, states,
derivatives, inputs, model outputs, parameters, solver parameters, discrete states.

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

from hydrogrip.dynamics import units
from hydrogrip.dynamics.plant import PlantModel

#: the plant FMU's outputs (fixed interface); other model outputs are exposed as local variables
PLANT_OUTPUTS = ("theta", "p_high", "p_low", "dp", "omega", "slip_margin")
#: model parameters renamed in the FMU (short names users expect)
PARAM_ALIASES = {"object.m": "m"}
#: co-simulation solver parameters (same order, bounds and defaults as fmu/c/hg_core.c)
SOLVER_PARAMS = (
    ("solver.rtol", 1e-6, 1e-12, 0.1, "1", "relative tolerance of the co-simulation solver (Rosenbrock)"),
    ("solver.atol", 1e-8, 1e-16, 1.0, "1", "absolute tolerance of the co-simulation solver, on states divided by their nominal"),
    ("solver.max_step", 0.0, 0.0, 1e3, "s", "largest internal step of the co-simulation solver (0: the communication step)"),
)
#: parameter groups that are ``fixed`` (set before initialization only): they define the geometry and
#: the oil volumes of the circuit, whose bookkeeping (oil conservation) must not jump during a run;
#: the others (object, finger damping, motor, pump, sensors) are ``tunable``
FIXED_GROUPS = ("gripper", "oil", "reservoir")


@dataclass
class FmuVariable:
    """One FMU variable. ``kind`` ∈ time, x, dx, u, y, p, s, z; ``index`` within its kind."""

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
    lo_open: bool = False
    nominal: float | None = None
    derivative_of: int | None = None  # vr of the state (for kind dx)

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
    x_domain: dict = field(default_factory=dict)  # state index -> (lower bound, message)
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


def vr_offsets(nx: int, nu: int, ny: int, np_: int, nz: int) -> dict:
    """Value-reference offsets of each kind (mirror of hg_vr_* in hg_core.c)."""
    o = {"time": 0, "x": 1}
    o["dx"] = o["x"] + nx
    o["u"] = o["dx"] + nx
    o["y"] = o["u"] + nu
    o["p"] = o["y"] + ny
    o["s"] = o["p"] + np_
    o["z"] = o["s"] + len(SOLVER_PARAMS)
    o["end"] = o["z"] + nz
    return o


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def _deps(model, of: str, wrt: str, wrt_vrs) -> list[list[int]]:
    """For each row of ``of`` (``xdot`` or ``y``), the value references of the variables (``wrt``: ``xu`` or
    ``xup``) it structurally depends on (the model's Jacobian sparsity)."""
    n = {"xdot": model.n_states, "y": len(model.outputs)}[of]
    if n == 0:
        return []
    sp = model.derived.sparsity(of, wrt)
    rows, cols = sp.get_triplet()
    out = [[] for _ in range(n)]
    for r, c in zip(rows, cols):
        out[r].append(wrt_vrs[c])
    return [sorted(set(d)) for d in out]


def solver_variables(off: dict) -> list[FmuVariable]:
    return [FmuVariable(n, off["s"] + k, "s", k, "parameter", "tunable", d, u, start=s, initial="exact", lo=lo, hi=hi)
            for k, (n, s, lo, hi, u, d) in enumerate(SOLVER_PARAMS)]


def plant_spec(model: PlantModel, x0=None, u0=None, *, identifier: str = "hydrogrip_plant",
               outputs=PLANT_OUTPUTS, stop_time: float = 10.0, meta: dict | None = None) -> FmuSpec:
    """The FMU view of an assembled plant.

    Parameters
    ----------
    model : PlantModel
    x0, u0 : array, optional
        Start values of the states and inputs (default: the rest state at zero actuator input).
    outputs : tuple of str
        Model outputs that become FMU outputs (the others are local variables); with lagging sensors
        ``theta_meas`` and ``dp_meas`` are outputs too.
    """
    if x0 is None or u0 is None:
        x0, u0 = model.rest_state(0.0)
    if model.fidelity.sensors != "ideal":  # what a controller should read when the sensors lag
        outputs = tuple(outputs) + tuple(n for n in ("theta_meas", "dp_meas") if n not in outputs)
    x0, u0 = np.asarray(x0, float), np.asarray(u0, float)
    missing = [o for o in outputs if o not in model.output_names]
    if missing:
        raise ValueError(f"the model has no output(s) {missing}")
    nx, nu, ny, np_ = model.n_states, len(model.inputs), len(model.outputs), len(model.param_names)
    off = vr_offsets(nx, nu, ny, np_, 0)
    V: list[FmuVariable] = [FmuVariable("time", 0, "time", 0, "independent", "continuous", "simulation time", "s")]
    for i, s in enumerate(model.states):
        V.append(FmuVariable(s.name, off["x"] + i, "x", i, "local", "continuous", s.description, s.unit,
                             start=float(x0[i]), initial="exact", nominal=float(s.nominal)))
    for i, s in enumerate(model.states):
        V.append(FmuVariable(f"der({s.name})", off["dx"] + i, "dx", i, "local", "continuous",
                             f"time derivative of {s.name}", _rate_unit(s.unit), derivative_of=off["x"] + i))
    for i, s in enumerate(model.inputs):
        V.append(FmuVariable(s.name, off["u"] + i, "u", i, "input", "continuous", s.description, s.unit,
                             start=float(u0[i]), lo=_finite(s.lo), hi=_finite(s.hi)))
    for i, s in enumerate(model.outputs):
        V.append(FmuVariable(s.name, off["y"] + i, "y", i, "output" if s.name in outputs else "local",
                             "continuous", s.description, s.unit))
    for i, (n, meta_p, val) in enumerate(zip(model.param_names, model.param_meta, model.p_nominal)):
        V.append(FmuVariable(PARAM_ALIASES.get(n, n), off["p"] + i, "p", i, "parameter",
                             "fixed" if n.split(".")[0] in FIXED_GROUPS else "tunable",
                             f"{meta_p['description']} [{meta_p['source']}]", meta_p["unit"], start=float(val),
                             initial="exact", lo=_finite(meta_p["lo"]), hi=_finite(meta_p["hi"]),
                             lo_open=bool(meta_p["lo_open"])))
    V += solver_variables(off)

    x, u, p = model.x, model.u, model.p
    functions = {  # the model's own Functions (model.derived: built once, the only Jacobians of the model)
        "ode": ca.Function("ode", [x, u, p], [model.xdot]),
        "out": ca.Function("out", [x, u, p], [model.y]),
        "jac": model.derived.jac_x_dense,
        "dir": model.derived.directional,
    }
    xu_vrs = [off["x"] + i for i in range(nx)] + [off["u"] + i for i in range(nu)]
    xup_vrs = xu_vrs + [off["p"] + i for i in range(np_)]
    dep_y = _deps(model, "y", "xu", xu_vrs)
    dep_dx = _deps(model, "xdot", "xu", xu_vrs)
    init_y = _deps(model, "y", "xup", xup_vrs)
    init_dx = _deps(model, "xdot", "xup", xup_vrs)
    out_vrs = [v for v in V if v.kind == "y" and v.causality == "output"]
    output_deps = {v.vr: dep_y[v.index] for v in out_vrs}
    derivative_deps = {off["dx"] + i: dep_dx[i] for i in range(nx)}
    initial_deps = {**{v.vr: init_y[v.index] for v in out_vrs}, **{off["dx"] + i: init_dx[i] for i in range(nx)}}
    # the valid domain of the states, as declared with them (bound and what leaving it means)
    domain = {i: (v.lo, v.bound_message or f"{v.name} left its valid range {v.bound_text()}")
              for i, v in model.bounded_states if v.lo > -math.inf}
    meta = dict(meta or {})
    meta.setdefault("fidelity", model.fidelity.as_dict())
    return FmuSpec("hydrogrip plant", identifier,
                   "Hydraulically-driven soft gripper plant (hydrogrip; Yamamoto et al., Adv. Robotics 2026), "
                   f"fidelity {', '.join(f'{k}={v}' for k, v in model.fidelity.as_dict().items())}",
                   nx, nu, ny, np_, 0, V, functions, output_deps, derivative_deps, initial_deps,
                   x_domain=domain, experiment=dict(startTime=0.0, stopTime=float(stop_time), tolerance=1e-6,
                                                    stepSize=1e-3), meta=meta)


def _rate_unit(u: str) -> str:
    """Unit of the time derivative of a quantity in unit ``u`` (must exist in dynamics/units.py)."""
    table = {"rad": "rad/s", "rad/s": "rad/s2", "m3": "m3/s", "A": "A/s", "Pa": "Pa/s", "1": "Hz", "m": "m/s"}
    return table.get(u)
