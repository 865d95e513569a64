"""Grasp scenes on the object body (``object=body``), closed loop under the tuned angle controller.

``drop-test``
    The 2 kg ball held at θ_ref = 60° (the ``disturbance`` scene's hold), then a downward push on the ball
    raised step by step — ``push_step`` every ``step_duration`` from ``push_start`` — until the ball drops
    (:func:`hydrogrip.object_report.drop_event`: its centre more than a radius below the lowest tip end).
    Reports ``drop_push_n``, the push acting when the last pad let go, and ``held_push_n``, the last step
    fully held (null if the ball never dropped up to ``push_max``).
``grasp``
    The ball rests on a support 1 mm above its held height at θ_ref; the fingers start open at
    ``theta_start`` (10°, no pad touching), θ_ref steps to 60° at ``t_step``, the support is removed at
    ``support_off``; the scene reports whether the ball is held at the end.

Registered into :mod:`hydrogrip.scenes` through :data:`hydrogrip.scenes.PLUGINS`.
"""

from __future__ import annotations

import math

import numpy as np

from hydrogrip import closed_loop as cl
from hydrogrip import scenes
from hydrogrip.controllers.loop import run_closed_loop
from hydrogrip.dynamics.errors import InputError
from hydrogrip.object_report import drop_event, object_report

for _arg in (
    scenes.SceneArg("dp_close", "Pa", "--dp-close-mpa", "MPa", 0.0, 20e6,
                    "differential pressure at which the fingers close on the object on its support (payload-test: the hold "
                    "pressure unless given)", lo_open=True),
    scenes.SceneArg("push_step", "N", "--push-step-n", "N", 0.0, 1e4, "increase of the push at each step", lo_open=True),
    scenes.SceneArg("step_duration", "s", "--step-duration-s", "s", 0.0, 100.0, "duration of each push step",
                    lo_open=True),
    scenes.SceneArg("push_max", "N", "--push-max-n", "N", 0.0, 1e5, "largest push tried", lo_open=True),
    scenes.SceneArg("support_off", "s", "--support-off-s", "s", 0.0, 1e4, "time the support under the ball is removed"),
    scenes.SceneArg("support_gap", "m", "--support-gap-mm", "mm", -0.05, 0.05,
                    "height of the support above the ball's held height at θ_ref"),
):
    if _arg.name not in scenes.ARGS:
        scenes.register_arg(_arg)


def _staircase(a) -> list:
    n = int(math.floor(a["push_max"] / a["push_step"] + 1e-9))
    t0, dt = float(a["push_start"]), float(a["step_duration"])
    return [(0.0, 0.0)] + [(t0 + k * dt, (k + 1) * float(a["push_step"])) for k in range(n)]


def _drop_test(model, a, options, t_end):
    ctrl = cl.make_controller(model, a)
    th = float(a["theta_ref"])
    x0, u0 = cl._check_reference(model, ctrl, th)
    cl._check_rate(model, ctrl, th)
    xc0 = ctrl.steady_state(x0, u0, th)
    stairs = _staircase(a)
    run = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": th, "F_d": stairs}, t_end, cl._loop_options(options))
    res = run.result
    m = cl._metrics(model, ctrl, run, th, float(a["push_start"]))
    dropped, t_drop = drop_event(res.t, res.output("object.below_tips"), res.output("object.contacts"),
                                 res.output("object.velocity"), float(model.params.ball.r))
    if dropped:
        k = int(np.searchsorted(res.t, t_drop, side="right")) - 1
        push = float(res.input("F_d")[max(k, 0)])
        m["drop_push_n"] = push
        m["held_push_n"] = push - float(a["push_step"]) if push > 0 else None
        m["dropped_at_s"] = t_drop
    else:
        m["drop_push_n"] = None
        m["held_push_n"] = float(stairs[-1][1]) if res.t[-1] >= stairs[-1][0] + a["step_duration"] else None
        m["dropped_at_s"] = None
    m["push_step_n"] = float(a["push_step"])
    m["engine"] = run.stats["engine"]
    return scenes.SceneResult(scenes.get("drop-test"), model, res, metrics=m, extra=cl._extra(run))


def _validate_drop(model, a):
    if a["push_max"] < a["push_step"]:
        raise InputError(f"scene 'drop-test': push_max (--push-max-n) = {a['push_max']:g} N is below push_step "
                         f"(--push-step-n) = {a['push_step']:g} N: no step to try")


def open_on_support(model, theta: float, y_support: float, scene: str, advice: str):
    """The rest with the fingers open at ``theta`` [rad] and the ball on its support at ``y_support`` [m], clear of
    the pads: ``(x, u)``, or one :class:`InputError` line (no such rest, or the pads already touch the ball)."""
    try:
        x, u = model.operating_point(theta, **{"object.support": 1.0, "object.y_support": y_support})
    except Exception as e:  # SolverError, InputError
        raise InputError(f"scene '{scene}': no rest with the fingers at {math.degrees(theta):.1f} deg and the ball on "
                         f"its support: {e}") from None
    if model.outputs_at(x, u)["object.contacts"] > 0:
        raise InputError(f"scene '{scene}': at {math.degrees(theta):.1f} deg the pads already touch the ball on its "
                         f"support: {advice}")
    return x, u


def _grasp(model, a, options, t_end):
    ctrl = cl.make_controller(model, a)
    th0, th1 = float(a["theta_start"]), float(a["theta_ref"])
    x1, _ = cl._check_reference(model, ctrl, th1)
    cl._check_rate(model, ctrl, th1)
    y_support = float(x1[model.index("x", "object.y")]) - float(a["support_gap"])
    x0, u0 = open_on_support(model, th0, y_support, "grasp", "open the fingers further (lower --theta-start-deg)")
    xc0 = ctrl.steady_state(x0, u0, th0)
    sched = {"theta_ref": [(0.0, th0), (float(a["t_step"]), th1)],
             "object.support": [(0.0, 1.0), (float(a["support_off"]), 0.0)], "object.y_support": y_support}
    run = run_closed_loop(model, ctrl, x0, xc0, sched, t_end, cl._loop_options(options))
    m = cl._metrics(model, ctrl, run, th1, float(a["t_step"]))
    rep = object_report(model, run.result)
    m["held"] = rep["held"]
    m["support_height_mm"] = y_support * 1e3
    m["ball_settle_mm"] = float(run.result.output("object.height")[-1] - y_support) * 1e3
    m["engine"] = run.stats["engine"]
    return scenes.SceneResult(scenes.get("grasp"), model, run.result, metrics=m, extra=cl._extra(run))


def _validate_grasp(model, a):
    if not a["t_step"] < a["support_off"]:
        raise InputError(f"scene 'grasp': the support is removed (--support-off-s {a['support_off']:g} s) before "
                         f"the fingers start closing (--t-step-s {a['t_step']:g} s)")
    if a["theta_start"] >= a["theta_ref"]:
        raise InputError("scene 'grasp': theta_start (--theta-start-deg) must be below theta_ref (--theta-ref-deg)")


_BASE = dict(cl._COMMON)
if "drop-test" not in scenes.REGISTRY:
    scenes.register(scenes.Scene(
        "drop-test", "closed loop: the 2 kg ball held at 60°, a downward push raised step by step until it drops",
        object="body", t_end=16.0, run=_drop_test, default_overrides="oil=air", validate=_validate_drop,
        defaults=dict(_BASE, push_start=1.0, push_step=20.0, step_duration=0.5, push_max=600.0),
        outputs=("theta", "dp", "object.height"), key_metrics=("drop_push_n",)))
    scenes.register(scenes.Scene(
        "grasp", "closed loop: the fingers close from 10° onto the ball on a support, then the support is removed",
        object="body", t_end=4.0, run=_grasp, default_overrides="oil=air,sensors=lag", validate=_validate_grasp,
        defaults=dict(_BASE, theta_start=math.radians(10.0), t_step=0.2, support_off=2.0, support_gap=1e-3),
        outputs=("theta", "dp", "object.height"), key_metrics=("held",)))
    scenes.METRIC_UNITS.setdefault("contact_s", "1")


# ------------------------------------------------------------------------------------------------
# payload-test: the paper's payload experiment (20 kg held for 10 s under 2.0 MPa pressure control)
# ------------------------------------------------------------------------------------------------
_PT_CLOSE = (0.1, 2.0)      # [s] the current ramps to the pressure's current over this interval (a gentle close)
_PT_RAMP = 0.5              # [s] the support is lowered away over this long (a quasi-static release)
_PT_RISE = 1.0              # [s] then the pressure rises from the closing pressure to the hold pressure
_PT_HOLD = 10.0             # [s] the paper's hold


def support_height(model, theta_c: float) -> float:
    """Height of the ball's centre on its support [m]: the pads touch it at bend ``theta_c`` [rad] (no
    penetration), the support carrying the ball's weight with its own compression m g / k_s."""
    import casadi as ca

    from hydrogrip.dynamics.components import ball

    g, q = model.params.gripper, model.params.ball
    touch = float(ca.evalf(ball.touch_height(float(theta_c), model.params.w, g, -q.R_g + q.x_c, q.r)))
    return touch - float(model.params.object.m) * g.g / q.k_s - q.eps_n / 2


def pressure_current(model, dp: float) -> float:
    """The actuator input that holds differential pressure ``dp`` [Pa] at rest. The pump's torque and its leakage
    speed depend on Δp alone, so the input is the same at every bend and load: it is solved on the same plant with
    a massless weight-contact object short of its wall, loaded by the external force that makes Δp = dp."""
    from scipy.optimize import brentq

    from hydrogrip.dynamics.errors import SolverError
    from hydrogrip.dynamics.plant import PlantModel

    # massless, and clear of its wall (10° short of θ_c): the external force alone loads the tips, Δp is affine in it
    twin = model.derived.get(("payload_test_twin",), lambda: PlantModel(
        type(model.fidelity)(**{**model.fidelity.as_dict(), "object": "weight-contact"}),
        model.params.with_overrides({"object.m": 0.0})))
    th = max(float(model.params.object.theta_c) - math.radians(10.0), math.radians(5.0))

    def gap(F_d):   # Δp rises with the external force on the object (the weight's share on the tips)
        try:
            x, u = twin.operating_point(th, F_d=F_d)
        except InputError:          # above the relief's cracking pressure: too high
            return float("inf")
        return twin.outputs_at(x, u)["dp"] - dp

    try:
        lo, hi, g_lo = 0.0, 0.0, gap(0.0)
        step = 50.0
        while True:   # bracket: grow the step away from F_d = 0 until the sign changes
            hi = lo + (step if g_lo < 0 else -step)
            g_hi = gap(hi)
            if np.sign(g_hi) != np.sign(g_lo):
                break
            lo, g_lo, step = hi, g_hi, 2 * step
            if step > 1e5:
                raise SolverError("no external force on the object within 1e5 N gives it", t=None, reason="bracket")
        a_, b_ = sorted((lo, hi))
        F = brentq(lambda f: min(gap(f), 1e9), a_, b_, xtol=1e-9)
    except (SolverError, ValueError) as e:
        raise InputError(f"scene 'payload-test': no steady current for dp = {dp / 1e6:g} MPa ({e})") from None
    _, u = twin.operating_point(th, F_d=F)
    return float(u[twin.index("u", twin.actuator)])


def _payload_test_setup(model, a):
    from hydrogrip.dynamics.simulate import InputSchedule

    thc = float(model.params.object.theta_c)
    y_s = support_height(model, thc)
    th0 = max(thc - math.radians(15.0), math.radians(2.0))
    x0, u0 = open_on_support(model, th0, y_s, "payload-test", "raise --contact-angle-deg")
    act = model.actuator
    i0 = float(u0[model.index("u", act)])
    dp_close = float(a["dp_target"] if a.get("dp_close") is None else a["dp_close"])
    i_close = pressure_current(model, dp_close)
    i_hold = pressure_current(model, float(a["dp_target"]))
    off = float(a["support_off"])
    ramp = lambda t0, t1, v0, v1, n=20: [(t0 + (t1 - t0) * k / n, v0 + (v1 - v0) * k / n) for k in range(1, n + 1)]  # noqa: E731
    t0, t1 = _PT_CLOSE
    t2 = off + _PT_RAMP                                     # the support is gone: the pressure rises to the hold
    current = [(0.0, i0)] + ramp(t0, t1, i0, i_close) + ramp(t2, t2 + _PT_RISE, i_close, i_hold)
    lower = [(0.0, 1.0)] + ramp(off, t2, 1.0, 0.0, 10)
    return x0, InputSchedule({act: current, "object.support": lower, "object.y_support": y_s, "F_d": 0.0})


#: the object is at rest at the end of the hold when it moves slower than this [m/s] (the 10 s hold of a slowly
#: sliding object is "sliding", not "held": it would drop in a longer hold)
V_REST = 1e-4


def _payload_test_metrics(model, a, res):
    from hydrogrip.dynamics.static_model import StaticModel
    from hydrogrip.object_report import object_report

    rep = object_report(model, res)
    th, dp = float(res.output("theta")[-1]), float(res.output("dp")[-1])
    # where the contact sits on the pad (s = 1: the tip end); with several contacts (n-fingers, mirror) their mean
    names = [v.name for v in res.model_outputs if v.name.startswith("contact") and v.name.endswith(".s")]
    s_c = float(np.mean([res.output(n)[-1] for n in names]))
    # the paper's static model, loaded where the body's contact sits on the pad (the tip end: s = 1)
    S = StaticModel.shared(model.params.gripper.replace(contact_fraction=min(max(s_c, 1e-3), 1.0)), model.params.w)
    lo, hi = (float(np.ravel(v)[0]) for v in S.payload_window(max(dp, 1.0), min(max(th, 1e-3), math.pi)))
    k_off = int(np.searchsorted(res.t, float(a["support_off"])))
    v_end = abs(float(res.output("object.velocity")[-1]))
    verdict = "dropped" if not rep["held"] else ("sliding" if v_end > V_REST else "held")
    return {"dp_target": float(a["dp_target"]), "dp_error": dp - float(a["dp_target"]),
            "held": bool(rep["held"]), "verdict": verdict, "final_speed_mm_per_s": v_end * 1e3,
            "rest_speed_mm_per_s": V_REST * 1e3, "contact_s": s_c,
            "theta_grasp": float(res.output("theta")[max(k_off - 1, 0)]),
            "support_height": float(support_height(model, float(model.params.object.theta_c))),
            "static_payload_min_kg": lo, "static_payload_max_kg": hi,
            "hold_s": float(res.t[-1]) - float(a["support_off"]) - _PT_RAMP - _PT_RISE}


def _validate_payload_test(model, a):
    if model.fidelity.object != "body":
        raise InputError("scene 'payload-test' runs the ball as a body (object=body): the weight-contact object "
                         "cannot be released from a support")


#: the paper's 20 kg object: "a set of dumbbells", its shape "largely different from the 240 mm diameter sphere"
#: (paper, section 4.3). Modelled as a stack of plates standing on the pads: a flat-bottomed cylinder 250 mm across
#: (the middle of the paper's 20–30 cm objects; the plates' size is not printed: an estimate), its bottom rim
#: rounded with 10 mm (an estimate): ball.r is the rim's radius, ball.x_c the rim circle's distance from the axis
PLATES = {"ball.r": 0.010, "ball.x_c": 0.125 - 0.010}
#: the bend at which the pads first touch the plates' rim (an estimate: the paper's 20 kg is its maximum payload
#: at 70°, and 60° puts the rim on the pad faces near their tips)
PT_CONTACT_ANGLE = math.radians(60.0)

if "payload-test" not in scenes.REGISTRY:
    for _k, _u in (("theta_grasp", "deg"), ("support_height", "mm"), ("hold_s", "s")):
        scenes.METRIC_UNITS.setdefault(_k, _u)
    scenes.register(scenes.Scene(
        "payload-test", "the paper's payload test: the fingers close under pressure control on the object (a stack "
        "of dumbbell plates, 250 mm across) on its support, the support goes, the hold lasts 10 s", object="body", t_end=3.0 + _PT_RAMP + _PT_RISE + _PT_HOLD,
        setup=_payload_test_setup, metrics=_payload_test_metrics, validate=_validate_payload_test,
        default_overrides="oil=air", body_contact_angle=True,
        defaults={"dp_target": 2.0e6, "dp_close": None, "mass": 20.0, "support_off": 3.0,
                  "theta_c": PT_CONTACT_ANGLE}, param_defaults=dict(PLATES),
        outputs=("theta", "dp", "object.height"), key_metrics=("held",)))
    scenes.METRIC_UNITS.setdefault("contact_s", "1")


__all__ = ["open_on_support", "support_height", "pressure_current", "V_REST", "PLATES", "PT_CONTACT_ANGLE"]
