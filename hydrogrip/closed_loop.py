"""Closed-loop scenes: the paper's 2-DOF angle controller (+ pressure loop) on the plant.

Registered into :mod:`hydrogrip.scenes` on import (``scenes.get``/``names`` import this module):

``disturbance``
    The 2 kg ball held at θ_ref = 60° (past the contact angle, friction margin +2.2 N), then a downward
    push ``F_d = push`` on the object for ``push_duration`` from ``push_start`` (default 20 N ≈ the ball's
    weight, 1 s at t = 1 s): the controller raises the pressure to keep the angle and recovers it
    (the paper's Fig. 13).
``horizontal-disturbance``
    The same hold with a sideways (outward) push ``F_h`` on finger 1 (default 10 N: the friction-carrying grasp
    is stiff sideways, and 2 N moved Δp by only 0.3 %; 10 N moves it by 1.4 %); needs the fingers one by
    one: ``fingers=mirror`` (the default: fingers 1, {2, 4}, 3, by the push's mirror symmetry) or
    ``n-fingers``.
``step``
    θ_ref steps from ``theta_start`` (60°) to ``theta_ref`` (65°) at ``t_step``, through the reference prefilter
    (``ref_tau`` 0.3 s): rise time, overshoot, settling time, peak pressure, the ball's slide.

Every scene starts at the exact steady state with a bumpless controller state, and runs the discrete
controller at ``rate_hz`` on the plant with ZOH (:mod:`hydrogrip.controllers.loop`, ``fixed`` engine:
RK4 substeps, checked against CVODES; pass ``options=LoopOptions(engine="stepper", ...)`` to
:func:`hydrogrip.scenes.run` for the CVODES stepper). Default gains are the ones ``hydrogrip tune --component
sensors=noisy`` chooses at (60°, 2 kg) over the default robustness set (:data:`TUNED`).

The default law is the load-pressure feedforward with speed feedback (``load_ff`` = 1, ``k_speed`` = 1e-3
N·m·s/rad) with those gains; what each scene gives with it, with the scene's own sensors and with
``sensors=noisy``, is the generated table of docs/control.md (``python benchmarks/control_tables.py --write``,
checked by tests/controllers/test_control_tables.py): the push dips θ by ≈ 0.19° and never leaves 0.2° of θ_ref,
the step overshoots ≈ 2 % and the ball slides ≈ 0.03 mm, far inside the verdict's 0.5 mm. The former step
60° → 75° is not slip-free with any law: closing on the ball grasped at 60° loads the pads tangentially until,
near 68°, the load reaches the friction cone and the ball slides 5–17 mm, whatever the law (the table's "former
step" rows); the step 30° → 60° crosses angles where the object slips even at rest. Both are reported
``stable: false`` with ``slip`` in the verdict.

Metrics (display units in the key): ``theta_ref_deg``, ``max_angle_deviation_deg`` (largest
|θ − θ_ref| after the disturbance starts / after the step), ``final_angle_error_deg`` (θ_ref − θ at the
end), ``recovery_time_s`` (from the disturbance start / step until |θ − θ_ref| stays within
``band`` = 0.5°; inf if it never does), ``peak_dp_mpa``, ``pressure_limit_hit`` (P_ref clamped at the
limit at any sample), ``min_friction_margin_n``, plus ``ise_rad2_s`` (∫(θ − θ_ref)² dt after the start),
``overshoot_deg`` and, for ``step``, ``rise_time_s``, ``overshoot_pct``, ``settling_time_s``; the verdict
``stable`` = settled and ``held`` (friction margin ≥ 0 at every sample) and ``within_limits`` (Δp, current,
drive voltage R i + K_e ω, ``peak_voltage_v``), with ``verdict`` naming what failed (:mod:`.controllers.metrics`).
``--load-ff 1`` selects the load-pressure feedforward structure (docs/control.md).

With ``--component sensors=noisy`` the controller samples the sensors' noise and the encoder
(dynamics/components/sensors.py), generated from ``--seed`` (the same seed gives the same run); every
closed-loop scene reports ``current_noise_rms_a``, ``current_noise_pct``, ``hold_current_a`` and
``p_ref_noise_rms_mpa`` over the last 80 % of the hold before the push or the step (:func:`hold_noise`; zero
with noise-free sensors), beside the dip of the true angle.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from hydrogrip import scenes
from hydrogrip.controllers.control_law import (AngleGains, Controller, ControllerParams, PressureGains,
                                               check_rate)
from hydrogrip.controllers.linearize import bandwidth_hz, closed_loop_bandwidth_hz
from hydrogrip.controllers.loop import LoopOptions, run_closed_loop
from hydrogrip.controllers.metrics import BAND_RAD, response_metrics, time_to_band
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.simulate import SimOptions

__all__ = ["TUNED", "FIXED_OIL_TUNED", "TEMPERATURE_TUNED", "STRUCTURE", "PAPER_LAW", "BAND", "make_controller",
           "drive_voltage", "hold_noise", "sweep_problem"]

#: The scenes' default gains: ``hydrogrip tune --angle-deg 60 --mass-kg 2 --component sensors=noisy`` (the default
#: robustness set, oil.T −20 … 120 °C and the bend sensor's lag 10 … 20 ms included, designed for the noisy
#: sensors with the 10 % current-noise spec; standard rung, 1 kHz). They meet issue 26's targets with the ideal,
#: lagged and noisy sensors (docs/control.md, benchmarks/results/control_spread.md).
TUNED = {"kp": 1.57e6, "ki": 5.40e4, "kp_p": 9.53e-7, "ki_p": 1.87e-8}
#: the scenes' former default, ``hydrogrip tune --robust fixed-oil`` (the set without the oil-temperature extremes,
#: ideal sensors): 17× stiffer, it passes 24–45 % of the hold current as noise with the noisy sensors
FIXED_OIL_TUNED = {"kp": 2.69e7, "ki": 2.05e7, "kp_p": 1.32e-6, "ki_p": 1.62e-7}
#: ``hydrogrip tune --angle-deg 60 --mass-kg 2`` over the default set, oil temperature included (docs/control.md)
TEMPERATURE_TUNED = {"kp": 1.76e6, "ki": 6.99e4, "kp_p": 9.53e-7, "ki_p": 1.87e-8}
#: the default structure: load-pressure feedforward with speed feedback (docs/control.md)
STRUCTURE = {"load_ff": 1.0, "k_speed": 1e-3}
#: the paper's 2-DOF law over the pressure loop with the gains tune gives it (the comparison in docs/control.md)
PAPER_LAW = {"load_ff": 0.0, "k_speed": 0.0, "kp": 1.57e6, "ki": 2.21e5}

#: recovery band [rad]
BAND = BAND_RAD


def _field_arg(cls, field: str, name: str, flag: str, display: str | None = None, description: str | None = None):
    """A scene argument whose unit and range are those of a controller parameter's own declaration."""
    q = next(f for f in dataclasses.fields(cls) if f.name == field).metadata["quantity"]
    return scenes.SceneArg.of(q.with_(name=name, display=display), flag, description or q.description)


for _arg in (
    _field_arg(PressureGains, "kp", "kp_p", "--pressure-kp", description="proportional gain of the pressure loop"),
    _field_arg(PressureGains, "ki", "ki_p", "--pressure-ki", description="integral gain of the pressure loop"),
    _field_arg(ControllerParams, "p_limit", "p_limit", "--p-limit-mpa", "MPa"),
    scenes.SceneArg("allow_above_fem", "1", "--allow-above-fem", "1", 0.0, 1.0,
                    "1 permits a pressure limit above the FEM-checked 4.0 MPa"),
    _field_arg(ControllerParams, "ref_tau", "ref_tau", "--ref-tau-s",
               description="time constant of the reference prefilter (0 = none, the paper's law)"),
    scenes.SceneArg("load_ff", "1", "--load-ff", "1", 0.0, 1.0,
                    "1 = load-pressure feedforward structure (P_ref += Δp_meas − f(θ_meas)), 0 = the paper's "
                    "2-DOF law over the pressure loop"),
    _field_arg(ControllerParams, "k_speed", "k_speed", "--speed-feedback-nms-per-rad",
               description="speed feedback of the inner loop (motor torque per rad/s below the leakage-replacing "
                           "speed)"),
    scenes.SceneArg("theta_start", "rad", "--theta-start-deg", "deg", 0.0, math.pi, "initial reference of the step",
                    lo_open=True),
):
    if _arg.name not in scenes.ARGS:
        scenes.register_arg(_arg)


@dataclasses.dataclass(frozen=True)
class _WholeSceneArg(scenes.SceneArg):
    """A scene argument that must be a whole number (the noise seed)."""

    @property
    def quantity(self):
        return super().quantity.with_(integer=True)


if "seed" not in scenes.ARGS:
    scenes.register_arg(_WholeSceneArg("seed", "1", "--seed", "1", 0.0, float(2 ** 32 - 1),
                                       "seed of the measurement noise and the encoder phase (sensors=noisy; "
                                       "the same seed gives the same run)"))


def _seed(a) -> int:
    return int(a.get("seed", 0))


def _loop_options(options) -> LoopOptions:
    if isinstance(options, LoopOptions):
        return options
    if isinstance(options, SimOptions) and options.solver == "rk":
        return LoopOptions(engine="fixed", substeps=None)
    return LoopOptions(engine="fixed", sim=options if isinstance(options, SimOptions) else SimOptions())


def make_controller(model, a: dict) -> Controller:
    """The scene's controller from its arguments (gains, rate, pressure limit)."""
    params = ControllerParams(rate_hz=float(a["rate_hz"]), p_limit=float(a["p_limit"]),
                              ref_tau=float(a.get("ref_tau", 0.0)), k_speed=float(a.get("k_speed", 0.0)))
    return Controller(model, AngleGains(kp=float(a["kp"]), ki=float(a["ki"])),
                      PressureGains(kp=float(a["kp_p"]), ki=float(a["ki_p"])), params,
                      allow_above_fem=bool(a.get("allow_above_fem", 0.0)),
                      structure="load-ff" if float(a.get("load_ff", 0.0)) >= 0.5 else "pressure")


def _check_reference(model, ctrl: Controller, theta_ref: float, name="theta_ref"):
    """The held steady state at θ_ref (error when it does not exist or needs more than the limit)."""
    try:
        x0, u0 = model.operating_point(theta_ref)
    except Exception as e:  # SolverError, InputError
        raise InputError(f"θ_ref = {math.degrees(theta_ref):.1f} deg cannot be held: {e}") from None
    dp = model.outputs_at(x0, u0)["dp"]
    if dp > ctrl.params.p_limit or dp < ctrl.params.p_min:
        raise InputError(f"{name} = {math.degrees(theta_ref):.1f} deg is unreachable: holding it needs "
                         f"Δp = {dp / 1e6:.3f} MPa, outside the pressure range [{ctrl.params.p_min / 1e6:.3g}, "
                         f"{ctrl.params.p_limit / 1e6:.3g}] MPa")
    i = float(u0[model.index("u", model.actuator)])
    if abs(i) > ctrl.params.i_limit:
        raise InputError(f"{name} = {math.degrees(theta_ref):.1f} deg needs {i:.3g} A, above the current limit "
                         f"{ctrl.params.i_limit:g} A")
    return x0, u0


def _closed_loop_bandwidth(model, ctrl: Controller, theta: float) -> tuple[float, float]:
    """:func:`closed_loop_bandwidth_hz` at the model's nominal parameters, kept on the model per controller
    (law, gains, rate) and θ: a deterministic function of those, so a scene run again with the same model and
    controller (a study's repeats, a push sweep) makes the same check without linearising, discretising and
    sweeping the frequency response again (15–30 ms a run, the same for every rung)."""
    key = ("closed_loop_bandwidth", ctrl.pressure, ctrl.params, ctrl.anti_windup, ctrl.feedforward, ctrl.friction_ff,
           ctrl.structure, ctrl.angle, float(theta))
    return model.derived.get(key, lambda: closed_loop_bandwidth_hz(model, ctrl, theta))


def _check_rate(model, ctrl: Controller, theta: float):
    """The sample rate against the closed loop's bandwidth (the highest loop crossover, not the plant's
    fastest pole: a stable fast pole needs no sampling). When the linearised sampled loop is unstable at this
    rate: an error if it is stable at 10× the rate (the sampling is too slow), else a warning (the gains
    are; the run shows what that does)."""
    rate = ctrl.params.rate_hz
    bw, radius = _closed_loop_bandwidth(model, ctrl, theta)
    if radius >= 1.0:
        fast = ctrl.replace(params=ctrl.params.replace(rate_hz=min(10 * rate, 1e6)))
        if _closed_loop_bandwidth(model, fast, theta)[1] < 1.0:
            raise InputError(f"controller rate {rate:g} Hz is too slow: the sampled closed loop is unstable at "
                             f"θ_ref = {math.degrees(theta):.1f} deg (largest |pole| {radius:.4f} ≥ 1) and stable at "
                             f"{10 * rate:g} Hz (the plant's fastest mode is {bandwidth_hz(model, theta):.3g} Hz)")
        warnings.warn(f"the linearised closed loop is unstable at θ_ref = {math.degrees(theta):.1f} deg with these gains "
                      f"(largest |pole| {radius:.4f} ≥ 1 at {rate:g} Hz and at {10 * rate:g} Hz)", RuntimeWarning,
                      stacklevel=3)
        return
    check_rate(rate, bw, "closed-loop")


def drive_voltage(model, res) -> np.ndarray:
    """The drive's terminal voltage [V] over a run: the plant's own ``motor.voltage`` output (the one symbolic
    model, with the supply limit), or R i + K_e ω at a motor level without it."""
    if "motor.voltage" in model.output_names:
        return res.output("motor.voltage")
    mp = model.params.motor
    return mp.R * res.output("motor.current") + mp.K_t * res.output("omega")


def _metrics(model, ctrl: Controller, cl, theta_ref: float, t0: float) -> dict:
    """The scene's metrics and verdict (:func:`response_metrics`); with the ball as a body the verdict also
    reads the body's own slide along the pads (bound ``SLIP_LIMIT_M``, 0.5 mm) and its drop event."""
    res, sig = cl.result, cl.signals
    m = {"theta_ref_deg": math.degrees(theta_ref)}
    slip_distance = dropped_at = None
    if model.fidelity.object == "body":
        # the ball as a body: "held" is the body's own verdict (it can slide and drop), not only the margins
        from hydrogrip.object_report import object_report

        rep = object_report(model, res)
        if rep is not None:
            slip_distance = rep["slip_mm"] * 1e-3
            if rep.get("held") is False:
                dropped_at = rep["dropped_at_s"] if rep.get("dropped_at_s") is not None else float(res.t[-1])
    m.update(response_metrics(res.t, res.output("theta"), sig["theta_ref"], res.output("dp"), sig["P_unsat"],
                              res.output("slip_margin"), t0, ctrl.params.p_limit, band=BAND,
                              current=res.output("motor.current"), voltage=drive_voltage(model, res),
                              i_limit=min(ctrl.params.i_limit, model.params.motor.i_max),
                              v_supply=ctrl.params.v_supply, slip_distance=slip_distance, dropped_at=dropped_at))
    m["structure"] = ctrl.structure
    m["p_limit_mpa"] = ctrl.params.p_limit / 1e6
    m["wall_solve_s"] = float(cl.stats.get("wall_solve_s", float("nan")))
    return m


def hold_noise(cl, t_event: float) -> dict:
    """The noise the controller passes on while it holds, over the last 80 % of the hold before the push
    (or the step) at ``t_event`` [s], from 0.2 ``t_event`` (the loop settled on the noise): ``current_noise_rms_a`` (rms of i_cmd about its mean over the window),
    ``hold_current_a`` (that mean), ``current_noise_pct`` (their ratio, %) and ``p_ref_noise_rms_mpa`` (rms
    of P_ref about its mean). Zero with noise-free sensors at a steady hold."""
    t, sig = cl.result.t, cl.signals
    w = (t >= 0.2 * t_event) & (t < t_event)
    if np.count_nonzero(w) < 2:
        return {}
    i, P = sig["i_cmd"][w], sig["P_ref"][w]
    i_rms = float(np.sqrt(np.mean((i - i.mean()) ** 2)))
    i_hold = float(i.mean())
    return {"current_noise_rms_a": i_rms, "hold_current_a": i_hold,
            "current_noise_pct": 100.0 * i_rms / abs(i_hold) if i_hold != 0 else float("inf"),
            "p_ref_noise_rms_mpa": float(np.sqrt(np.mean((P - P.mean()) ** 2))) / 1e6,
            "noise_window_s": [float(0.2 * t_event), float(t_event)]}


def _extra(cl) -> dict:
    sig = cl.signals
    ex = {"theta_ref": (sig["theta_ref"], "rad"), "theta_ref_raw": (sig["theta_ref_raw"], "rad"),
          "P_ref": (sig["P_ref"], "Pa")}
    for k in ("F_d", "F_h"):
        if k in sig:
            ex[k] = (sig[k], "N")
    ex["i_cmd"] = (sig["i_cmd"], "A")
    # sensors=noisy: the readings the law sampled (noise and encoder included)
    for k, unit in zip(("theta_sampled", "dp_sampled", "omega_sampled"), ("rad", "Pa", "rad/s")):
        if k in sig:
            ex[k] = (sig[k], unit)
    return ex


def _hold_and_push(force: str):
    def run(model, a, options, t_end):
        ctrl = make_controller(model, a)
        th = float(a["theta_ref"])
        x0, u0 = _check_reference(model, ctrl, th)
        _check_rate(model, ctrl, th)
        xc0 = ctrl.steady_state(x0, u0, th)
        t1, t2 = float(a["push_start"]), float(a["push_start"]) + float(a["push_duration"])
        sched = {"theta_ref": th, force: [(0.0, 0.0), (t1, float(a["push"])), (t2, 0.0)]}
        cl = run_closed_loop(model, ctrl, x0, xc0, sched, t_end, _loop_options(options), seed=_seed(a))
        m = _metrics(model, ctrl, cl, th, t1)
        m.update(hold_noise(cl, t1))
        m["push_n"] = float(a["push"])
        m["dp_before_push_mpa"] = float(np.interp(t1 - 1e-9, cl.result.t, cl.result.output("dp"))) / 1e6
        m["engine"] = cl.stats["engine"]
        return scenes.SceneResult(scenes.get(_NAMES[force]), model, cl.result, metrics=m, extra=_extra(cl))
    return run


def _step(model, a, options, t_end):
    ctrl = make_controller(model, a)
    th0, th1, ts = float(a["theta_start"]), float(a["theta_ref"]), float(a["t_step"])
    if ts >= t_end:   # nothing after the step to measure: refused before the run
        raise InputError(f"step: the step at {scenes.ARGS['t_step'].flag} {ts:g} s is not inside the run "
                         f"(--t-end-s {t_end:g} s): lengthen the run or step earlier")
    if th1 == th0:   # a step of zero size: rise, overshoot and settling would divide by 0 (a RuntimeWarning leaked)
        raise InputError(f"step: {scenes.ARGS['theta_start'].flag} equals {scenes.ARGS['theta_ref'].flag} "
                         f"({math.degrees(th0):g} deg): a step of zero size has no rise, overshoot or settling")
    x0, u0 = _check_reference(model, ctrl, th0, "theta_start")
    _check_reference(model, ctrl, th1)
    _check_rate(model, ctrl, th1)
    xc0 = ctrl.steady_state(x0, u0, th0)
    cl = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": [(0.0, th0), (ts, th1)]}, t_end, _loop_options(options),
                         seed=_seed(a))
    m = _metrics(model, ctrl, cl, th1, ts)
    m.update(hold_noise(cl, ts))
    t, th = cl.result.t, cl.result.output("theta")
    after = t >= ts
    span = th1 - th0
    frac = (th - th0) / span
    def first(level):
        k = np.nonzero(after & (frac >= level))[0]
        return float(t[k[0]]) if k.size else float("inf")
    m["rise_time_s"] = first(0.9) - first(0.1)
    m["overshoot_pct"] = float(max(0.0, (np.max(frac[after]) - 1.0) * 100.0))
    m["settling_time_s"] = time_to_band(t, th, th1, 0.02 * abs(span), ts)
    m["theta_start_deg"] = math.degrees(th0)
    m["engine"] = cl.stats["engine"]
    return scenes.SceneResult(scenes.get("step"), model, cl.result, metrics=m, extra=_extra(cl))


_COMMON = {"kp": TUNED["kp"], "ki": TUNED["ki"], "kp_p": TUNED["kp_p"], "ki_p": TUNED["ki_p"],
           "theta_ref": math.radians(60.0), "rate_hz": 1000.0, "p_limit": 3.5e6, "allow_above_fem": 0.0, "ref_tau": 0.0,
           "seed": 0,
           **STRUCTURE}
_NAMES = {"F_d": "disturbance", "F_h": "horizontal-disturbance"}

# Default object level: the ball as a body in every scene (the weight-contact wall gives no held verdict: its
# margins move with the contact smoothing length; docs/model.md §3.1). Default fidelities: the cheapest model
# found within 1 % of the full one on each scene's outputs at
# every 1 kHz sample *and* on its key metrics (benchmarks/fidelity_study.py; tests/test_scene_defaults.py
# keeps the promise):
# * disturbance: entrained-air oil (constant-bulk oil misses the Δp spike when the push ends by 4 % and the
#   dip by 2 %); the ideal motor would pass on the outputs (0.7 %) and be 4× cheaper than full, but its dip
#   is 6 % deeper;
# * horizontal-disturbance: n fingers (required) with the ideal motor, entrained-air oil and the sensors' lags (on
#   the friction-carrying rest the 10 N push dips θ by 0.0098°: ideal sensors miss it by 1.5 %, with the lags 0.27 %);
# * step: entrained-air oil and the sensors' lags (with ideal sensors the large-signal step's overshoot is
#   13 % off and its slip-margin trajectory 50 %).
if "disturbance" not in scenes.REGISTRY:
    scenes.register(scenes.Scene(
        "disturbance", "closed loop: hold the 2 kg ball at θ_ref, then a downward push on the object",
        object="body", t_end=5.0, run=_hold_and_push("F_d"), default_overrides="oil=air",
        defaults=dict(_COMMON, push=20.0, push_start=1.0, push_duration=1.0),
        outputs=("theta", "dp", "slip_margin"),
        key_metrics=("max_angle_deviation_deg", "peak_dp_mpa", "min_friction_margin_n"),))
    scenes.register(scenes.Scene(
        "horizontal-disturbance", "closed loop: hold the ball, then a sideways push on finger 1 (n fingers)",
        object="body", requires={"fingers": ("mirror", "n-fingers")}, t_end=5.0, run=_hold_and_push("F_h"),
        default_overrides="motor=ideal,oil=air,sensors=lag",
        defaults=dict(_COMMON, push=10.0, push_start=1.0, push_duration=1.0),
        outputs=("theta", "dp", "slip_margin"),
        key_metrics=("max_angle_deviation_deg", "peak_dp_mpa", "min_friction_margin_n"),))
    scenes.register(scenes.Scene(
        "step", "closed loop: reference step θ_ref 60° → 65° with the object (prefiltered, 0.3 s)",
        object="body", t_end=5.0, run=_step, default_overrides="oil=air,sensors=lag",
        defaults=dict(_COMMON, theta_start=math.radians(60.0), theta_ref=math.radians(65.0), t_step=0.5, ref_tau=0.3),
        outputs=("theta", "dp", "slip_margin"),
        key_metrics=("overshoot_pct", "rise_time_s", "peak_dp_mpa", "min_friction_margin_n")))


def sweep_problem(scene_name: str, *, fidelity=None, overrides=None, params=None, t_end=None, system=None, **args):
    """A :class:`hydrogrip.controllers.sweep.SweepProblem` for a closed-loop scene with its arguments
    (the swept ``kp``, ``ki`` of ``args`` are ignored)."""
    from hydrogrip.controllers.sweep import SweepProblem

    sc = scenes.get(scene_name)
    if sc.run is None or scene_name not in ("disturbance", "horizontal-disturbance", "step"):
        raise InputError(f"scene '{scene_name}' cannot be swept (closed-loop scenes: disturbance, "
                         "horizontal-disturbance, step)")
    a, params = scenes.resolve_args(sc, args, params)
    model = scenes.build_model(sc, fidelity, overrides, params, system)
    ctrl = make_controller(model, a)
    th = float(a["theta_ref"])
    if scene_name == "step":
        th0 = float(a["theta_start"])
        _check_reference(model, ctrl, th0, "theta_start")
        _check_reference(model, ctrl, th)
        sched = {"theta_ref": [(0.0, th0), (float(a["t_step"]), th)]}
        t0 = float(a["t_step"])
    else:
        th0 = th
        _check_reference(model, ctrl, th)
        force = "F_d" if scene_name == "disturbance" else "F_h"
        t1 = float(a["push_start"])
        sched = {"theta_ref": th, force: [(0.0, 0.0), (t1, float(a["push"])), (t1 + float(a["push_duration"]), 0.0)]}
        t0 = t1
    _check_rate(model, ctrl, th)
    return SweepProblem(model.fidelity, model.params, sched, th0, t0, float(sc.t_end if t_end is None else t_end),
                        ctrl.pressure, ctrl.params, ctrl.anti_windup, None, scene_name, structure=ctrl.structure,
                        system=system)
