"""Scenes: a plant + inputs (+ controller) + the outputs that matter, and the fidelity they need.

A :class:`Scene` names its inputs, outputs, horizon and what it requires of the model (``object``
level, minimum component levels such as ``fingers=mirror`` or ``n-fingers``); :func:`build_model` assembles only
those components. Open-loop scenes give an initial state and a piecewise-constant input schedule;
closed-loop scenes (registered by :mod:`hydrogrip.closed_loop`) give a ``run`` function.

Scene arguments are SI values named by key (``current`` [A], ``theta_hold`` [rad] …). Their units,
valid ranges and command-line flags are declared once, in :data:`ARGS` (a :class:`SceneArg` per key),
so that ``hydrogrip simulate`` exposes every scene's arguments (closed-loop ones included) without
knowing the scenes. Arguments with a ``param`` (``mass`` → ``object.m``, ``theta_c`` →
``object.theta_c``) change the plant's parameters rather than the scene's inputs; they apply to any
scene with an object.

Metrics (:func:`open_loop_metrics` and each scene's own) are SI values; :data:`METRIC_UNITS` gives
their display unit, and :meth:`SceneResult.metrics_display` converts them at the edge, with the unit
in the key (``dp_final_mpa``).

Register new scenes with :func:`register`; run any scene at any fidelity with :func:`run`.

The open-loop scenes and their defaults (parameter set ``default``; numbers measured at the
``standard`` rung, cvodes rtol 1e-8):

``free-bending``
    A 1.0 A current step at t = 0.1 s, no object. The pump over-shoots (rotor inertia) to about 94°
    and then creeps back through the pump's friction band as the leakage drains the fingers; θ settles
    (2 %) near 62° at about 29 s (about 38 s at the ``minimal`` rung, whose ideal motor has no
    friction), so the horizon is 60 s. At steady state Δp equals the paper's no-load curve f(θ). The step keeps the reservoir away from empty: the overshoot uses at most ~8 of its
    17.8 cm³ (1.5 A at the ``minimal`` rung, no motor friction, empties it: a clear SolverError).
``pressure-step``
    A step to the exact steady-state current for Δp = 1.0 MPa (solved on the model at the chosen rung,
    so the final Δp is the target at any fidelity), no object; θ settles near 75° (2 % at
    29–39 s), horizon 60 s.
``payload-hold``
    The 2 kg ball (``object.m``) held at rest at θ_hold = 46° with the current that holds it. Default
    object level: the ball as a body (``object=body``; the pads touch it where the geometry puts it): Δp
    0.7696 MPa, normal force 17.2 N per pad, both margins +12.07 N, ``slipping: false`` (the verdict does not
    depend on a smoothing length). At ``--component object=weight-contact`` (a wall at the contact angle
    θ_c = 45°, ``object.theta_c``): the 1° of penetration gives F_x ≈ 5.0 N per tip (contact stiffness
    3·10⁴ N/m, smoothing 0.2 mm), F_v ≈ 6.5 N and a friction margin of +2.0 N, but no verdict
    (``slipping: null``: that margin moves with the smoothing length ``object.eps_c``).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from hydrogrip.dynamics import units
from hydrogrip.dynamics.errors import InputError, SolverError
from hydrogrip.dynamics.parameters import parse_assignments
from hydrogrip.dynamics.quantities import QUANTITIES, Quantity, check_memory, domain_warnings
from hydrogrip.dynamics.plant import COMPONENT_LEVELS, Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, SimResult, check_horizon, simulate
from hydrogrip.dynamics.static_model import StaticModel

__all__ = ["SceneArg", "ARGS", "register_arg", "METRIC_UNITS", "unit_suffix", "Scene", "SceneResult", "REGISTRY",
           "register", "get", "names", "PLUGINS", "PLUGIN_ERRORS", "fidelity_for", "build_model", "resolve_args",
           "run", "check_start", "check_work", "result_warnings", "settling_time", "open_loop_metrics",
           "static_model_for", "CLEARANCE_TOL"]


# ---------------------------------------------------------------------------------------------
# Scene arguments: units, ranges, CLI flags
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SceneArg:
    """One scene argument: its key (SI value), unit, valid range and command-line flag.

    Attributes
    ----------
    name : str
        Key in the scene's arguments (``Scene.defaults``).
    unit : str
        SI unit of the value.
    flag : str
        Command-line flag (``--current-a``); its value is in ``display``.
    display : str
        Unit of the flag's value (``deg`` for an angle in rad).
    lo, hi : float
        Valid range in SI (inclusive unless ``lo_open``).
    description : str
    param : str or None
        ``"group.name"`` when the argument sets a plant parameter instead of a scene input.
    """

    name: str
    unit: str
    flag: str
    display: str
    lo: float
    hi: float
    description: str
    lo_open: bool = False
    param: str | None = None

    @property
    def quantity(self) -> Quantity:
        """The argument as a :class:`~hydrogrip.dynamics.quantities.Quantity` (the one range checker)."""
        return Quantity(self.name, self.unit, self.lo, self.hi, self.description, lo_open=self.lo_open,
                        display=self.display)

    @classmethod
    def of(cls, q: Quantity, flag: str, description: str | None = None, param: str | None = None) -> "SceneArg":
        """A scene argument declared by a shared quantity of :data:`~hydrogrip.dynamics.quantities.QUANTITIES`."""
        return cls(q.name, q.unit, flag, q.shown, q.lo, q.hi, description or q.description, lo_open=q.lo_open,
                   param=param)

    def to_si(self, value: float) -> float:
        """Convert a value given in the flag's display unit to SI."""
        return self.quantity.to_si(value)

    def from_si(self, value: float) -> float:
        return float(self.quantity.from_si(value))

    def range_text(self) -> str:
        return self.quantity.range_text()

    def argtype(self):
        """``argparse`` type of the flag: a number in the display unit, range-checked while parsing."""
        return self.quantity.argtype(self.flag)

    def check(self, value, scene: str) -> float:
        """``value`` (SI) if it is a finite number in range, else :class:`InputError` naming the flag."""
        return self.quantity.check(value, f"scene '{scene}': {self.name} ({self.flag})")


_DEG = math.pi / 180.0

#: Every known scene argument, by key. Closed-loop scenes (``hydrogrip.closed_loop``) use the keys
#: ``kp``, ``ki``, ``theta_ref``, ``push``, ``push_start``, ``push_duration``, ``rate_hz``.
_QA = QUANTITIES
ARGS: dict[str, SceneArg] = {a.name: a for a in (
    SceneArg.of(_QA["current"], "--current-a", "motor current command of the step"),
    SceneArg.of(_QA["t_step"], "--t-step-s"),
    SceneArg("dp_target", "Pa", "--dp-mpa", "MPa", 0.0, 20e6, "differential-pressure target", lo_open=True),
    SceneArg("theta_hold", "rad", "--theta-hold-deg", "deg", 0.0, math.pi, "bend angle at which the object is held",
             lo_open=True),
    SceneArg.of(_QA["mass"], "--mass-kg", param="object.m"),
    SceneArg("theta_c", "rad", "--contact-angle-deg", "deg", 0.0, math.pi,
             "bend angle at which the tips touch the object", lo_open=True, param="object.theta_c"),
    SceneArg.of(_QA["kp"], "--kp"),
    SceneArg.of(_QA["ki"], "--ki"),
    SceneArg("theta_ref", "rad", "--theta-ref-deg", "deg", 0.0, math.pi, "reference bend angle θ_ref", lo_open=True),
    SceneArg.of(_QA["push"], "--push-n"),
    SceneArg("push_start", "s", "--push-start-s", "s", 0.0, 1e4, "start of the disturbance"),
    SceneArg("push_duration", "s", "--push-duration-s", "s", 0.0, 1e4, "duration of the disturbance"),
    SceneArg.of(_QA["rate_hz"], "--rate-hz"),
)}


def register_arg(arg: SceneArg) -> SceneArg:
    """Declare a new scene argument (key must be new). Its flag appears in ``hydrogrip simulate``
    only if it is registered before the command line is built; ``--arg NAME=VALUE`` always works."""
    if arg.name in ARGS:
        raise InputError(f"scene argument '{arg.name}' is declared twice")
    ARGS[arg.name] = arg
    return arg


#: Display unit of each metric key (metrics are SI; keys not listed here are shown as they are).
METRIC_UNITS: dict[str, str] = {
    "theta_final": "deg", "theta_peak": "deg", "theta_initial": "deg", "theta_hold": "deg",
    "theta_drift": "deg", "theta_rate_final": "deg/s",
    "dp_final": "MPa", "dp_peak": "MPa", "dp_static": "MPa", "dp_static_error": "MPa",
    "dp_target": "MPa", "dp_error": "MPa",
    "settling_time": "s", "min_slip_margin": "N", "omega_final": "rpm", "current_final": "A",
    "min_reservoir_volume": "cm3", "contact_force": "N", "mass": "kg",
}


def unit_suffix(unit: str) -> str:
    """Key suffix for a display unit: ``MPa`` → ``mpa``, ``deg/s`` → ``deg_per_s``, ``1`` → ``""``."""
    if unit in ("1", ""):
        return ""
    return unit.replace("/", "_per_").replace(".", "").replace("(", "").replace(")", "").lower()


# ---------------------------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scene:
    """A named simulation scenario.

    Attributes
    ----------
    name, description : str
    object : str
        Object level the scene needs (``none`` or ``weight-contact``).
    requires : dict
        Component levels the scene cannot do without, each a level or a tuple of acceptable levels (e.g.
        ``{"fingers": ("mirror", "n-fingers")}``): a requested fidelity whose level is not acceptable gets the
        first one.
    default_fidelity : str
        Rung used when the user does not ask for one.
    default_overrides : str
        Component levels applied on top of ``default_fidelity`` when the user asks for no rung
        (``"oil=air"``): the cheapest model within 1 % of the full one on the scene's outputs (see
        ``benchmarks/fidelity_study.py``).
    t_end : float
        Default horizon [s].
    outputs : tuple
        Outputs the scene is judged on (accuracy of a rung is measured on these).
    key_metrics : tuple
        Metrics (keys of the run's metrics) a cheaper model must also reproduce to within 1 % of the full
        model's value to count as "within 1 %": the numbers users read off the scene (θ dip, peak Δp, ...).
    setup : callable
        Open loop: ``setup(model, args) -> (x0, InputSchedule)``.
    run : callable or None
        Closed loop: ``run(model, args, options, t_end) -> SceneResult``; replaces ``setup``. If it
        also takes a keyword ``progress``, it receives the ``progress(t_done, t_end)`` callback.
        ``options`` is a :class:`~hydrogrip.controllers.loop.LoopOptions` (what ``hydrogrip simulate``
        passes) or a :class:`SimOptions`; ``getattr(options, "sim", options)`` is the SimOptions in both.
    defaults : dict
        Default scene arguments (SI), e.g. ``{"current": 1.0}``; the keys' units, ranges and flags
        are in :data:`ARGS`.
    validate : callable or None
        ``validate(model, args)`` raises :class:`InputError` for argument combinations that make no
        physical sense (called after the per-argument range checks).
    metrics : callable or None
        Open loop: ``metrics(model, args, result) -> dict`` of scene-specific metrics (SI), added to
        :func:`open_loop_metrics`.
    t_start : str or None
        Key of the argument that gives the time of the scene's step (settling time is measured from it).
    """

    name: str
    description: str
    object: str = "none"
    requires: dict = field(default_factory=dict)
    default_fidelity: str = "standard"
    default_overrides: str = ""
    t_end: float = 5.0
    outputs: tuple = ("theta", "dp")
    key_metrics: tuple = ()
    setup: Callable | None = None
    run: Callable | None = None
    defaults: dict = field(default_factory=dict)
    validate: Callable | None = None
    metrics: Callable | None = None
    t_start: str | None = None
    #: the scene places the ball body by the contact angle (``theta_c``: the pads first touch it there); other
    #: scenes refuse ``--contact-angle-deg`` with the body, whose contact follows from the geometry
    body_contact_angle: bool = False
    #: whether a controller closes the loop (default: the scenes with a ``run``; long-hold has one but runs its
    #: current open loop)
    closed_loop: bool | None = None
    #: plant parameters the scene sets unless the user set them (``--set``): payload-test's object, the paper's
    #: stack of dumbbell plates, in place of the 240 mm sphere
    param_defaults: dict = field(default_factory=dict)

    @property
    def is_closed_loop(self) -> bool:
        return (self.run is not None) if self.closed_loop is None else bool(self.closed_loop)

    def arguments(self) -> dict[str, SceneArg]:
        """The arguments this scene takes (its defaults, plus the parameter arguments if it has an object)."""
        out = {k: ARGS[k] for k in self.defaults if k in ARGS}
        if self.object != "none":
            out.update({k: a for k, a in ARGS.items() if a.param and k not in self.defaults})
        return out


@dataclass
class SceneResult:
    """A scene's trajectory plus its metrics (SI; :meth:`metrics_display` for display units)."""

    scene: Scene
    model: PlantModel
    result: SimResult
    metrics: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)  # e.g. controller signals (name -> array over result.t)
    #: results outside the validated domain or requests that only partly mean something (text for users)
    warnings: list = field(default_factory=list)

    def metrics_display(self) -> dict:
        """Metrics in display units with the unit in the key (``dp_final`` [Pa] → ``dp_final_mpa``).

        Keys without an entry in :data:`METRIC_UNITS` (e.g. closed-loop metrics already named with
        their unit, ``peak_dp_mpa``) are passed through unchanged.
        """
        out = {}
        for k, v in self.metrics.items():
            du = METRIC_UNITS.get(k)
            if du is None or v is None or isinstance(v, (bool, str)):
                out[k if du is None else f"{k}_{unit_suffix(du)}".rstrip("_")] = _plain(v)
                continue
            out[f"{k}_{unit_suffix(du)}".rstrip("_")] = float(units.from_si(float(v), du))
        return out

    def final_display(self) -> dict:
        """Final values of the main outputs in display units (θ [deg], pressures [MPa], ω [rpm] …)."""
        fin = self.result.final()
        get = lambda k: fin.get(k, float("nan"))  # noqa: E731
        return {"theta_deg": math.degrees(get("theta")), "dp_mpa": get("dp") / 1e6,
                "p_high_mpa": get("p_high") / 1e6, "p_low_mpa": get("p_low") / 1e6,
                "omega_rpm": float(units.from_si(get("omega"), "rpm")),
                "current_a": get("motor.current"), "slip_margin_n": get("slip_margin")}


def _plain(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    return v


REGISTRY: dict[str, Scene] = {}


def register(scene: Scene) -> Scene:
    """Add a scene to the registry (name must be new)."""
    if scene.name in REGISTRY:
        raise InputError(f"scene '{scene.name}' is registered twice")
    REGISTRY[scene.name] = scene
    return scene


def get(name: str) -> Scene:
    """The registered scene ``name`` (clear error listing the known scenes)."""
    _load_plugins()
    if name not in REGISTRY:
        broken = "".join(f"; {mod} did not load: {err}" for mod, err in PLUGIN_ERRORS.items())
        raise InputError(f"unknown scene '{name}' (known: {', '.join(sorted(REGISTRY))}){broken}")
    return REGISTRY[name]


def names() -> list[str]:
    """Names of all registered scenes, closed-loop ones included (see :data:`PLUGIN_ERRORS`)."""
    _load_plugins()
    return sorted(REGISTRY)


#: modules that register more scenes (closed-loop scenes live with the controllers' users)
PLUGINS = ("hydrogrip.closed_loop", "hydrogrip.scenes_grasp", "hydrogrip.scenes_limits")
#: plugin module → one-line reason it failed to import. A broken plugin does not take the other
#: scenes down; asking for one of its scenes names the failure (never a silent "unknown scene").
PLUGIN_ERRORS: dict[str, str] = {}
_LOADED: set = set()


def _load_plugins():
    """Import the plugin modules once; record (not raise) an import failure in :data:`PLUGIN_ERRORS`."""
    import importlib

    for mod in PLUGINS:
        if mod in _LOADED:
            continue
        _LOADED.add(mod)
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as e:
            if e.name != mod:
                PLUGIN_ERRORS[mod] = f"{type(e).__name__}: {e}"
        except Exception as e:  # noqa: BLE001 - reported by get() and `simulate --list`
            PLUGIN_ERRORS[mod] = f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"


def fidelity_for(scene: Scene, fidelity: str | Fidelity | None = None, overrides=None) -> Fidelity:
    """The fidelity a scene runs at: requested rung (or the scene's default) + overrides + requirements."""
    if isinstance(fidelity, Fidelity):
        fid = _apply(fidelity, overrides) if overrides else fidelity
    elif fidelity is None:
        fid = _apply(Fidelity.named(scene.default_fidelity, scene.default_overrides or None), overrides or {})
    else:
        fid = Fidelity.named(fidelity, overrides)
    levels = fid.as_dict()
    asked = overrides if isinstance(overrides, dict) else \
        (parse_assignments(overrides, "fidelity override", "COMPONENT=LEVEL") if overrides else {})
    # a scene with an object may be run at another object level (weight-contact ↔ body), never without one; a
    # request the scene cannot honour is refused, not replaced
    # (a scene without an object keeps object=none whatever a rung or a shared override dict names: the command
    # line refuses an explicit --component object=… there)
    if asked.get("object") == "none" and scene.object != "none":
        raise InputError(f"scene '{scene.name}' needs an object: --component object=none is not possible "
                         "(use object=weight-contact or object=body)")
    levels["object"] = asked["object"] if scene.object != "none" and "object" in asked else scene.object
    for comp, need in scene.requires.items():
        ok = (need,) if isinstance(need, str) else tuple(need)
        if levels[comp] not in ok:
            levels[comp] = ok[0]
    if levels["object"] == "body" and levels["fingers"] == "quasi-static":
        levels["fingers"] = "lumped"  # the moving ball needs finger inertia
    # keep the oil/finger pairing valid when a scene requires dynamic fingers
    if levels["fingers"] != "quasi-static" and levels["oil"] == "incompressible":
        levels["oil"] = "constant-bulk"
    return Fidelity(**levels)


def _apply(fid: Fidelity, overrides) -> Fidelity:
    pairs = parse_assignments(overrides, "fidelity override", "COMPONENT=LEVEL") if isinstance(overrides, str) else dict(overrides)
    unknown = sorted(set(pairs) - set(COMPONENT_LEVELS))
    if unknown:
        raise InputError(f"fidelity: unknown component '{unknown[0]}' (valid: {', '.join(COMPONENT_LEVELS)})")
    return Fidelity(**{**fid.as_dict(), **pairs})


def build_model(scene: Scene | str, fidelity=None, overrides=None, params: PlantParams | None = None,
                system=None) -> PlantModel:
    """Assemble the plant a scene needs (only those components); ``system``: another
    :class:`~hydrogrip.dynamics.assembly.System` than the built-in gripper (a circuit file's)."""
    sc = get(scene) if isinstance(scene, str) else scene
    return PlantModel(fidelity_for(sc, fidelity, overrides), params or PlantParams(), system=system)


def _default_params() -> PlantParams:
    """The default parameter set, made once: ``PlantParams`` is frozen, and validating its ~55 groups again on
    every scene run cost ~2 ms (a tenth of a rest-state scene's run)."""
    global _DEFAULT_PARAMS
    if _DEFAULT_PARAMS is None:
        _DEFAULT_PARAMS = PlantParams()
    return _DEFAULT_PARAMS


_DEFAULT_PARAMS: PlantParams | None = None


def _untouched(params: PlantParams, base: PlantParams, name: str) -> bool:
    """Whether the user left parameter ``"group.name"`` alone (neither ``--set`` nor a parameter file changed it)."""
    g, n = name.split(".")
    return name not in params.given and getattr(getattr(params, g), n) == getattr(getattr(base, g), n)


def resolve_args(sc: Scene, args: dict, params: PlantParams | None = None) -> tuple[dict, PlantParams]:
    """Split and check a scene's arguments: returns (scene arguments with defaults, plant parameters).

    Unknown keys, values out of range and parameter arguments on a scene without object are
    :class:`InputError`; parameter arguments (``mass``, ``theta_c``) are applied to ``params``.
    """
    params = params or _default_params()
    takes = sc.arguments()
    unknown = [k for k in args if k not in sc.defaults and k not in takes]
    if unknown:
        raise InputError(f"scene '{sc.name}' has no argument(s) {', '.join(sorted(unknown))} "
                         f"(it takes: {', '.join(sorted(set(sc.defaults) | set(takes))) or 'none'})")
    a = dict(sc.defaults)
    to_params = {}
    for k, v in args.items():
        if k in ARGS:
            v = ARGS[k].check(v, sc.name)
        if k in sc.defaults:
            a[k] = v
        if k in ARGS and ARGS[k].param and (k not in sc.defaults or sc.run is None):
            to_params[ARGS[k].param] = v   # (a closed-loop run that declares it applies it itself: long-hold)
    for k, v in a.items():
        if k in ARGS and v is not None:
            ARGS[k].check(v, sc.name)
    # a scene's own default for a parameter argument (payload-test's 20 kg) sets the parameter, unless the user
    # gave the parameter (``--set object.m=…`` or the flag)
    base = _default_params()
    for k in sc.defaults:
        arg = ARGS.get(k)
        if arg is not None and arg.param and sc.run is None and k not in args and arg.param not in to_params:
            if _untouched(params, base, arg.param):
                to_params[arg.param] = a[k]
    for name, v in sc.param_defaults.items():
        if name not in to_params and _untouched(params, base, name):
            to_params[name] = v
    if to_params:
        params = params.with_overrides(to_params)
    return a, params


def run(scene: Scene | str, *, fidelity=None, overrides=None, params: PlantParams | None = None,
        options: SimOptions | None = None, t_end: float | None = None, model: PlantModel | None = None,
        progress: Callable | None = None, system=None, **args) -> SceneResult:
    """Run a scene.

    Parameters
    ----------
    scene : Scene or str
    fidelity, overrides :
        Rung name (or :class:`Fidelity`) and per-component overrides (``{"oil": "air"}``).
    params : PlantParams
    options : SimOptions
    t_end : float
        Horizon [s] (default: the scene's).
    model : PlantModel
        A model built already (its parameters then win over ``params`` and parameter arguments).
    progress : callable
        ``progress(t_done, t_end)`` [s], called about ten times during an open-loop run (the run is
        split into ten pieces; once at the end with ``options.compiled``).
    system : System
        Another system than the built-in gripper (a circuit file's :meth:`~hydrogrip.dynamics.circuit.Circuit.system`).
    **args :
        Scene arguments (SI) that override the scene's defaults; unknown ones are an error.

    Returns
    -------
    SceneResult
        The model, the trajectory (``result``), the SI metrics (``metrics``; :meth:`SceneResult.metrics_display`
        in display units with the unit in the key), controller signals of a closed-loop scene (``extra``) and
        the ``warnings`` (results outside the validated domain).

    Raises
    ------
    InputError
        An unknown scene, level or argument, a value outside its range, a request the model would ignore, or an
        infeasible start (the message names the quantity, unit and range or the cause).
    SolverError
        The simulation failed (the time reached and the reason).

    Examples
    --------
    The pressure step holds the exact steady-state current for Δp = 1 MPa, so the final Δp is the target at
    any rung:

    >>> from hydrogrip import scenes
    >>> sr = scenes.run("pressure-step", fidelity="minimal")
    >>> bool(abs(sr.metrics["dp_final"] - 1.0e6) <= 1e-4 * 1.0e6), sr.metrics["settled"]
    (True, True)
    >>> sr.model.fidelity.fingers, float(sr.result.t[-1])
    ('quasi-static', 60.0)
    """
    sc = get(scene) if isinstance(scene, str) else scene
    horizon = sc.t_end if t_end is None else t_end
    check_horizon(horizon, f"scene '{sc.name}': t_end")
    a, params = resolve_args(sc, args, params)
    model = model or build_model(sc, fidelity, overrides, params, system)
    if "theta_c" in args and model.fidelity.object == "body" and not sc.body_contact_angle:
        raise InputError(f"scene '{sc.name}': --contact-angle-deg (object.theta_c) does not apply to the ball as a "
                         "body, whose contact follows from the pad and ball geometry (it applies to "
                         "object=weight-contact, and to the body in payload-test)")
    if sc.validate is not None:
        sc.validate(model, a)
    options = options or SimOptions()
    pre_warnings = check_work(sc, model, a, options, horizon)
    if sc.run is not None:
        if progress is not None and _takes_progress(sc.run):
            sr = sc.run(model, a, options, horizon, progress=progress)
        else:
            sr = sc.run(model, a, options, horizon)
        sr.warnings = pre_warnings + result_warnings(sr)
        return sr
    x0, sched = sc.setup(model, a)
    check_start(model, x0, np.array([sched.value(k, 0.0) if k in sched.spec else v.start
                                     for k, v in zip(model.input_names, model.inputs)]), sc.name)
    if progress is None or options.compiled:
        # compiled: every simulate() call JIT-compiles its integrators again, so no chunks
        res = simulate(model, x0, sched, horizon, options)
        if progress is not None:
            progress(float(horizon), float(horizon))
    else:
        res = _simulate_in_chunks(model, x0, sched, horizon, options, progress)
    t0 = float(a.get(sc.t_start, 0.0)) if sc.t_start else 0.0
    metrics = open_loop_metrics(res, t_start=t0, model=model)
    if sc.metrics is not None:
        metrics.update(sc.metrics(model, a, res))
    sr = SceneResult(sc, model, res, metrics=metrics)
    sr.warnings = pre_warnings + result_warnings(sr)
    return sr


def check_start(model: PlantModel, x0, u0, scene: str) -> None:
    """The same feasibility checks for every scene's start state: a start whose differential pressure is at or above
    the relief valve's cracking pressure is not a rest (the valve would open), one whose actuator input is beyond
    the drive's limit cannot be held. :class:`InputError` naming the number and the limit."""
    P = model.params
    y = model.outputs_at(np.asarray(x0, float), np.asarray(u0, float))
    if model.fidelity.relief != "none" and "dp" in y and y["dp"] >= P.relief.p_crack:
        raise InputError(f"scene '{scene}': its start needs dp = {y['dp'] / 1e6:.4g} MPa, at or above the relief "
                         f"valve's cracking pressure relief.p_crack = {P.relief.p_crack / 1e6:g} MPa (the valve would "
                         "open: not a rest)")
    lim_name = model._actuator_limit
    if lim_name is not None and model.has_param(lim_name):
        lim = float(model.p_nominal[model.index("p", lim_name)])
        a = float(np.asarray(u0, float)[model.index("u", model.actuator)])
        if abs(a) > lim:
            unit = model.unit("u", model.actuator)
            raise InputError(f"scene '{scene}': its start needs {model.actuator} = {a:.4g} {unit}, beyond the drive's "
                             f"limit {lim_name} = {lim:g} {unit}")


def check_work(sc: Scene, model: PlantModel, a: dict, options, horizon: float) -> list[str]:
    """Before a run: refuse one whose stored samples exceed the memory limit
    (:func:`~hydrogrip.dynamics.quantities.check_memory`); return warnings for a request that only partly
    means something (a push that starts after the horizon or is cut by it)."""
    cols = model.n_states + len(model.inputs) + len(model.outputs)
    if sc.run is not None and "rate_hz" in a:
        n = float(horizon) * float(a["rate_hz"])
        advice = f"{horizon:g} s at {float(a['rate_hz']):g} Hz: shorten --t-end"
    else:
        dt = getattr(getattr(options, "sim", options), "dt_out", None) or 1e-3
        n = float(horizon) / float(dt)
        advice = f"{horizon:g} s every {dt:g} s: shorten --t-end or lengthen --dt-out"
    check_memory(n, cols, f"scene '{sc.name}'", advice)
    warnings = []
    if "push_start" in a and float(a.get("push", 0.0)) != 0.0:
        t1 = float(a["push_start"])
        t2 = t1 + float(a.get("push_duration", 0.0))
        if t1 >= horizon:
            warnings.append(f"the push starts at {t1:g} s, at or after the horizon {horizon:g} s: the run has no "
                            "disturbance, its deviation and recovery metrics describe no push")
        elif t2 > horizon:
            warnings.append(f"the push ({t1:g}–{t2:g} s) is cut by the horizon {horizon:g} s: the recovery after "
                            "it is not simulated")
    return warnings


def result_warnings(sr: SceneResult) -> list[str]:
    """Warnings for a result outside the validated domain: Δp above the FEM-checked 4 MPa, a negative
    friction margin (the object slips); and the machine's limits of :func:`hydrogrip.limits_report.warnings_for`
    (power pushed into the supply, the winding past or heading past 125 °C — estimated in every scene)."""
    from hydrogrip.limits_report import warnings_for

    return _domain_warnings(sr) + warnings_for(sr)


def _domain_warnings(sr: SceneResult) -> list[str]:
    res = sr.result
    names = [v.name for v in res.model_outputs]
    dp = float(np.max(res.output("dp"))) if "dp" in names else None
    margin = None
    if sr.model.fidelity.object != "none" and "slip_margin" in names:
        margin = float(np.min(res.output("slip_margin")))
    out = domain_warnings(pressure=dp, friction_margin=margin)
    if "object.clearance" in names:
        clear = res.output("object.clearance")
        k = int(np.argmin(clear))
        if clear[k] < -CLEARANCE_TOL:
            out.append(f"at t = {res.t[k]:.3g} s a finger passes {-clear[k] * 1e3:.3g} mm into the object short of its "
                       f"pad (tolerance {CLEARANCE_TOL * 1e3:g} mm): the body's contact acts on the pads alone, so "
                       "this grasp is outside its geometry (the object is too large for the hand, or a wrap grasp)")
    return out


#: how far [m] a link short of the pad may pass into the object before the result is flagged (object.clearance)
CLEARANCE_TOL = 0.5e-3


def _takes_progress(fn) -> bool:
    """Whether a closed-loop ``run`` accepts ``progress=`` (optional: ``progress(t_done, t_end)``)."""
    import inspect

    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return "progress" in sig.parameters or any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


def _simulate_in_chunks(model, x0, sched: InputSchedule, t_end, options, progress, n_chunks: int = 10) -> SimResult:
    """:func:`simulate` in ``n_chunks`` pieces, reporting progress after each (same result to solver
    tolerance: the integrator restarts at the cuts, as it does at every input breakpoint)."""
    edges = np.linspace(0.0, t_end, n_chunks + 1)
    parts, x = [], np.asarray(x0, dtype=float)
    for a, b in zip(edges[:-1], edges[1:]):
        spec = {}
        for k, pairs in sched.spec.items():
            shifted = [(0.0, sched.value(k, a))] + [(t - a, v) for t, v in pairs if a < t < b]
            spec[k] = shifted
        try:
            r = simulate(model, x, InputSchedule(spec), float(b - a), options)
        except SolverError as e:  # report the failure at scene time, not chunk time
            if e.t is None:
                raise
            t_abs = float(e.t) + float(a)
            msg = re.sub(r"t = [-+0-9.eE]+ s", f"t = {t_abs:.6g} s", str(e), count=1)
            raise SolverError(msg, t=t_abs, reason=e.reason) from None
        r.t = r.t + a
        parts.append(r)
        x = r.x[-1]
        progress(float(b), float(t_end))
    first = parts[0]
    cat = lambda attr: np.concatenate([getattr(parts[0], attr)] + [getattr(p, attr)[1:] for p in parts[1:]])  # noqa: E731
    stats = dict(first.stats)
    for key in ("steps", "rhs", "jac", "calls", "wall_setup_s", "wall_solve_s"):
        if key in stats:
            stats[key] = sum(p.stats.get(key, 0) for p in parts)
    return SimResult(first.model_states, first.model_inputs, first.model_outputs,
                     cat("t"), cat("x"), cat("u"), cat("y"), stats)


# ---------------------------------------------------------------------------------------------
# Metrics
# ---------------------------------------------------------------------------------------------
def settling_time(t: np.ndarray, y: np.ndarray, t_start: float = 0.0, band: float = 0.02) -> float:
    """Time after ``t_start`` from which ``y`` stays within ``band`` of its final value [s].

    The band is relative to the size of the change ``|y_end − y(t_start)|`` (or to ``|y_end|`` when
    the signal hardly moves, e.g. a hold). 0 when ``y`` never leaves the band.
    """
    from hydrogrip.controllers.metrics import time_to_band  # the one settling definition

    k0 = int(np.searchsorted(t, t_start, side="left"))
    y_end = y[-1]
    ref = abs(y_end - y[min(k0, len(y) - 1)])
    if ref < 1e-9 * max(abs(y_end), 1.0):
        ref = abs(y_end)
    return time_to_band(t, y, y_end, band * ref, t_start)


def open_loop_metrics(res: SimResult, t_start: float = 0.0, model: PlantModel | None = None) -> dict:
    """Final values and extremes of the main outputs (SI).

    ``settling_time`` is the 2 % settling time of θ after ``t_start`` (to the final simulated value);
    ``settled`` says whether θ settled within the first 90 % of the horizon after ``t_start`` and its
    final rate is below 0.01 °/s — if not, the horizon was too short for a steady state.
    """
    t, th, dp = res.t, res.output("theta"), res.output("dp")
    ts = settling_time(t, th, t_start)
    n = max(1, min(10, len(t) - 1))
    rate = float((th[-1] - th[-1 - n]) / (t[-1] - t[-1 - n])) if len(t) > 1 else 0.0
    m = {"theta_initial": float(th[0]), "theta_final": float(th[-1]), "theta_peak": float(np.max(th)),
         "dp_final": float(dp[-1]), "dp_peak": float(np.max(dp)),
         "settling_time": ts,
         "settled": bool(ts <= 0.9 * (t[-1] - t_start) and abs(rate) < math.radians(0.01)),
         "theta_rate_final": rate,
         "omega_final": float(res.output("omega")[-1]),
         "current_final": float(res.output("motor.current")[-1])}
    if model is None or model.fidelity.object != "none":
        m["min_slip_margin"] = float(np.min(res.output("slip_margin")))
    else:
        m["min_slip_margin"] = None  # no object: no grasp to slip
    if "reservoir.V" in [v.name for v in res.model_states]:
        m["min_reservoir_volume"] = float(np.min(res.state("reservoir.V")))
    return m


def static_model_for(model: PlantModel):
    """The paper's static model with the plant's gripper parameters and joint weights (cached)."""
    return StaticModel.shared(model.params.gripper, model.params.w)


# ---------------------------------------------------------------------------------------------
# Open-loop scenes
# ---------------------------------------------------------------------------------------------
def _steady_input_where(model: PlantModel, output: str, target: float, what: str, display: str = "1",
                        theta_range=(1e-3, math.radians(180.0)), n_grid: int = 25):
    """Steady state (x, u) at which output ``output`` equals ``target``: bisection on θ over the
    model's exact operating points (the output must be monotonic in θ on a bracket). The answer is kept on the
    model (a function of the model, the output and the target alone): a scene run again with the same model
    does not bracket and bisect again (~50 Newton solves, 5–10 ms a run at every rung)."""
    key = ("steady_input_where", output, float(target), tuple(float(v) for v in theta_range), int(n_grid))
    x, u = model.derived.get(key, lambda: _steady_input_search(model, output, target, what, display, theta_range,
                                                               n_grid))
    return np.array(x, dtype=float), np.array(u, dtype=float)


def _steady_input_search(model, output, target, what, display, theta_range, n_grid):
    from scipy.optimize import brentq

    def gap(th):
        x, u = model.operating_point(th)
        return model.outputs_at(x, u)[output] - target

    grid = np.linspace(*theta_range, n_grid)
    vals = []
    for th in grid:
        try:
            vals.append(gap(th))
        except (SolverError, InputError):
            vals.append(np.nan)
    for a, b, va, vb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
        if np.isfinite(va) and np.isfinite(vb) and va * vb <= 0:
            th = a if va == 0 else brentq(gap, a, b, xtol=1e-12, rtol=1e-12)
            return model.operating_point(th)
    finite = [float(units.from_si(v + target, display)) for v in vals if np.isfinite(v)]
    rng = f" (reachable: {min(finite):.4g} … {max(finite):.4g} {display})" if finite else ""
    raise InputError(f"no steady state with {what} for θ in [0, 180] deg{rng}")


def _check_current(model: PlantModel, i: float, scene: str):
    i_max = model.params.motor.i_max
    if i > i_max:
        raise InputError(f"scene '{scene}': current = {i:g} A exceeds the drive's current limit "
                         f"motor.i_max = {i_max:g} A (raise it with --set motor.i_max=…)")


def _free_bending(model: PlantModel, a: dict):
    """Start at rest (zero command), then a constant current command from t_step.

    With a voltage-driven motor (``motor=rl``) the step is the voltage whose steady state draws
    ``current`` (same end point, a different transient).
    """
    x0, u0 = model.rest_state(0.0)
    step = a["current"]
    if model.actuator != "i_cmd":
        _, u1 = _steady_input_where(model, "motor.current", a["current"], f"motor current {a['current']:g} A", "A")
        step = float(u1[model.index("u", model.actuator)])
    return x0, InputSchedule({model.actuator: [(0.0, 0.0), (a["t_step"], step)]})


def _free_bending_metrics(model: PlantModel, a: dict, res: SimResult) -> dict:
    """Δp against the paper's no-load curve f(θ_final) (equal at steady state)."""
    th = float(res.output("theta")[-1])
    f = float(np.asarray(static_model_for(model).f(th)).ravel()[0])
    return {"dp_static": f, "dp_static_error": float(res.output("dp")[-1]) - f}


def _validate_free_bending(model: PlantModel, a: dict):
    _check_current(model, a["current"], "free-bending")


def _pressure_step(model: PlantModel, a: dict):
    """Step to the exact steady-state actuator input for Δp = dp_target (solved on this model)."""
    x0, u0 = model.rest_state(0.0)
    _, u1 = _steady_input_where(model, "dp", a["dp_target"], f"dp = {a['dp_target'] / 1e6:g} MPa", "MPa")
    i1 = float(u1[model.index("u", model.actuator)])
    return x0, InputSchedule({model.actuator: [(0.0, 0.0), (a["t_step"], i1)]})


def _pressure_step_metrics(model: PlantModel, a: dict, res: SimResult) -> dict:
    dp = float(res.output("dp")[-1])
    return {"dp_target": float(a["dp_target"]), "dp_error": dp - float(a["dp_target"])}


def _payload_hold(model: PlantModel, a: dict):
    """Hold the object at rest at bend θ_hold (beyond the contact angle), with the current that holds it."""
    x0, u0 = model.operating_point(a["theta_hold"])
    i_hold = u0[model.index("u", model.actuator)]
    return x0, InputSchedule({model.actuator: float(i_hold), "F_d": 0.0})


def _validate_payload_hold(model: PlantModel, a: dict):
    if model.fidelity.object == "body":  # the contact follows from the pad and ball geometry
        return
    th, thc = a["theta_hold"], model.params.object.theta_c
    if th < thc:
        raise InputError(f"scene 'payload-hold': theta_hold = {math.degrees(th):g} deg is short of the contact "
                         f"angle theta_c = {math.degrees(thc):g} deg: the fingertips do not reach the object "
                         "(raise --theta-hold-deg or lower --contact-angle-deg)")


def _payload_hold_metrics(model: PlantModel, a: dict, res: SimResult) -> dict:
    """Drift from the operating point and Δp against the paper's P(θ, m, F_x) at the final state."""
    th = res.output("theta")
    Fx = float(res.output("contact.F_x")[-1])
    m = float(model.params.object.m)
    S = static_model_for(model)
    if model.fidelity.object == "body":  # the ball touches the last link at s* (1: the tip edge)
        s_star = float(res.output("contact.s")[-1]) if "contact.s" in model.output_names else \
            float(res.output("contact1.s")[-1])
        # kept on the model per s*: a repeated run does not validate a new parameter group again (~2 ms)
        S = model.derived.get(("static_model_at_s", s_star), lambda: StaticModel.shared(
            model.params.gripper.replace(contact_fraction=s_star), model.params.w))
    P = float(np.asarray(S.pressure(float(th[-1]), m, Fx)).ravel()[0])
    return {"theta_hold": float(a["theta_hold"]), "theta_drift": float(np.max(np.abs(th - a["theta_hold"]))),
            "mass": m, "contact_force": Fx, "dp_static": P, "dp_static_error": float(res.output("dp")[-1]) - P,
            "slipping": _slipping(model, res)}


def _slipping(model: PlantModel, res: SimResult) -> bool | None:
    """Body: the ball slid farther than its pre-sliding length, or dropped. Weight-contact: None — that object
    cannot move, and its margins depend on the contact smoothing ``object.eps_c`` (a numerical length), so it
    gives no verdict (run ``--component object=body`` for one)."""
    if model.fidelity.object == "body":
        from hydrogrip.object_report import object_report

        rep = object_report(model, res)
        return bool(not rep["held"] or rep["slip_mm"] * 1e-3 > model.params.ball.z_s)
    return None


register(Scene("free-bending", "constant current step, no object (the no-load curve f(θ) at steady state)",
               object="none", t_end=60.0, setup=_free_bending, defaults={"current": 1.0, "t_step": 0.1},
               default_overrides="oil=air",
               outputs=("theta", "dp", "omega"), key_metrics=("theta_peak", "dp_peak", "theta_final"),
               validate=_validate_free_bending,
               metrics=_free_bending_metrics, t_start="t_step"))
register(Scene("pressure-step", "step to the steady-state current for a differential-pressure target, no object",
               object="none", t_end=60.0, setup=_pressure_step, defaults={"dp_target": 1.0e6, "t_step": 0.1},
               default_overrides="oil=air",
               outputs=("theta", "dp", "omega"), key_metrics=("theta_peak", "dp_peak", "theta_final"),
               metrics=_pressure_step_metrics, t_start="t_step"))
register(Scene("payload-hold", "the 2 kg ball held at rest at 46° (the ball as a body)",
               object="body", t_end=5.0, setup=_payload_hold,
               defaults={"theta_hold": math.radians(46.0)}, outputs=("theta", "dp", "slip_margin"),
               key_metrics=("dp_final", "min_slip_margin"),
               validate=_validate_payload_hold, metrics=_payload_hold_metrics))
