"""Scenes: a plant + inputs (+ controller) + the outputs that matter, and the fidelity they need.

A :class:`Scene` names its inputs, outputs, horizon and what it requires of the model (``object``
level, minimum component levels such as ``fingers=n-fingers``); :func:`build_model` assembles only
those components. Open-loop scenes give an initial state and a piecewise-constant input schedule;
closed-loop scenes (registered by :mod:`hydrogrip.controllers` users) give a ``run`` function.

Register new scenes with :func:`register`; run any scene at any fidelity with :func:`run`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, SimResult, simulate


@dataclass(frozen=True)
class Scene:
    """A named simulation scenario.

    Attributes
    ----------
    name, description : str
    object : str
        Object level the scene needs (``none`` or ``weight-contact``).
    requires : dict
        Component levels the scene cannot do without (e.g. ``{"fingers": "n-fingers"}``); applied on
        top of any requested fidelity.
    default_fidelity : str
        Rung used when the user does not ask for one.
    t_end : float
        Default horizon [s].
    outputs : tuple
        Outputs the scene is judged on (accuracy of a rung is measured on these).
    setup : callable
        Open loop: ``setup(model, args) -> (x0, InputSchedule)``.
    run : callable or None
        Closed loop: ``run(model, args, options, t_end) -> SceneResult``; replaces ``setup``.
    defaults : dict
        Default scene arguments (SI), e.g. ``{"current": 1.2}``.
    """

    name: str
    description: str
    object: str = "none"
    requires: dict = field(default_factory=dict)
    default_fidelity: str = "standard"
    t_end: float = 5.0
    outputs: tuple = ("theta", "dp")
    setup: Callable | None = None
    run: Callable | None = None
    defaults: dict = field(default_factory=dict)


@dataclass
class SceneResult:
    """A scene's trajectory plus its metrics (SI values, names with units in ``metrics_units``)."""

    scene: Scene
    model: PlantModel
    result: SimResult
    metrics: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)  # e.g. controller signals (name -> array over result.t)


REGISTRY: dict[str, Scene] = {}


def register(scene: Scene) -> Scene:
    """Add a scene to the registry (name must be new)."""
    if scene.name in REGISTRY:
        raise InputError(f"scene '{scene.name}' is registered twice")
    REGISTRY[scene.name] = scene
    return scene


def get(name: str) -> Scene:
    _load_plugins()
    if name not in REGISTRY:
        raise InputError(f"unknown scene '{name}' (known: {', '.join(sorted(REGISTRY))})")
    return REGISTRY[name]


def names() -> list[str]:
    _load_plugins()
    return sorted(REGISTRY)


def _load_plugins():
    """Import modules that register more scenes (closed-loop scenes live with the controllers' users)."""
    import importlib

    for mod in ("hydrogrip.closed_loop",):
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name != mod:
                raise


def fidelity_for(scene: Scene, fidelity: str | Fidelity | None = None, overrides=None) -> Fidelity:
    """The fidelity a scene runs at: requested rung (or the scene's default) + overrides + requirements."""
    if isinstance(fidelity, Fidelity):
        fid = _apply(fidelity, overrides) if overrides else fidelity
    else:
        fid = Fidelity.named(fidelity or scene.default_fidelity, overrides)
    levels = fid.as_dict()
    levels["object"] = scene.object
    levels.update(scene.requires)
    # keep the oil/finger pairing valid when a scene requires dynamic fingers
    if levels["fingers"] != "quasi-static" and levels["oil"] == "incompressible":
        levels["oil"] = "constant-bulk"
    return Fidelity(**levels)


def _apply(fid: Fidelity, overrides) -> Fidelity:
    if isinstance(overrides, str):
        pairs = dict(item.split("=", 1) for item in overrides.split(",") if item.strip())
    else:
        pairs = dict(overrides)
    return Fidelity(**{**fid.as_dict(), **{k.strip(): v.strip() for k, v in pairs.items()}})


def build_model(scene: Scene | str, fidelity=None, overrides=None, params: PlantParams | None = None) -> PlantModel:
    """Assemble the plant a scene needs (only those components)."""
    sc = get(scene) if isinstance(scene, str) else scene
    return PlantModel(fidelity_for(sc, fidelity, overrides), params or PlantParams())


def run(scene: Scene | str, *, fidelity=None, overrides=None, params: PlantParams | None = None,
        options: SimOptions | None = None, t_end: float | None = None, model: PlantModel | None = None,
        **args) -> SceneResult:
    """Run a scene. Scene arguments (SI) override the scene's defaults; unknown ones are an error."""
    sc = get(scene) if isinstance(scene, str) else scene
    unknown = set(args) - set(sc.defaults)
    if unknown:
        raise InputError(f"scene '{sc.name}' has no argument(s) {', '.join(sorted(unknown))} "
                         f"(it takes: {', '.join(sorted(sc.defaults)) or 'none'})")
    a = dict(sc.defaults, **args)
    model = model or build_model(sc, fidelity, overrides, params)
    options = options or SimOptions()
    horizon = sc.t_end if t_end is None else t_end
    if sc.run is not None:
        return sc.run(model, a, options, horizon)
    x0, sched = sc.setup(model, a)
    res = simulate(model, x0, sched, horizon, options)
    return SceneResult(sc, model, res, metrics=open_loop_metrics(res))


def open_loop_metrics(res: SimResult) -> dict:
    """Final values and extremes of the main outputs (SI)."""
    th, dp = res.output("theta"), res.output("dp")
    return {"theta_final": float(th[-1]), "dp_final": float(dp[-1]), "dp_peak": float(np.max(dp)),
            "theta_peak": float(np.max(th)), "min_slip_margin": float(np.min(res.output("slip_margin")))}


# ---------------------------------------------------------------------------------------------
# Open-loop scenes
# ---------------------------------------------------------------------------------------------
def _free_bending(model: PlantModel, a: dict):
    """Start at rest (zero command), then a constant current command from t_step."""
    x0, u0 = model.rest_state(0.0)
    return x0, InputSchedule({model.actuator: [(0.0, 0.0), (a["t_step"], a["current"])]})


def _pressure_step(model: PlantModel, a: dict):
    """Current step sized by the torque feedforward i = D_r Δp (1 + C_f)/K_t for a target Δp."""
    P = model.params
    x0, u0 = model.rest_state(0.0)
    i1 = P.pump.D_r * a["dp_target"] * (1.0 + P.pump.C_f) / P.motor.K_t
    return x0, InputSchedule({model.actuator: [(0.0, 0.0), (a["t_step"], i1)]})


def _payload_hold(model: PlantModel, a: dict):
    """Hold the object at rest at bend θ_hold (beyond the contact angle), with the current that holds it."""
    x0, u0 = model.operating_point(a["theta_hold"])
    i_hold = u0[model.index("u", model.actuator)]
    return x0, InputSchedule({model.actuator: i_hold, "F_d": 0.0})


register(Scene("free-bending", "constant current command, no object (the no-load curve f(θ) at steady state)",
               object="none", t_end=10.0, setup=_free_bending, defaults={"current": 1.2, "t_step": 0.1},
               outputs=("theta", "dp", "omega")))
register(Scene("pressure-step", "current step sized for a differential-pressure target, no object",
               object="none", t_end=5.0, setup=_pressure_step, defaults={"dp_target": 1.0e6, "t_step": 0.1},
               outputs=("theta", "dp", "omega")))
register(Scene("payload-hold", "object of mass m held at rest at a bend beyond the contact angle",
               object="weight-contact", t_end=5.0, setup=_payload_hold,
               defaults={"theta_hold": math.radians(50.0)}, outputs=("theta", "dp", "slip_margin")))
