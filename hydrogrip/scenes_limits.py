"""Scenes about the gripper's physical limits (registered into :mod:`hydrogrip.scenes` on import).

``long-hold``
    The paper's 20 kg payload (``object.m``) held for ten minutes at its 3.5 MPa design pressure
    (``dp_target``), open loop at the hold current, the motor's thermal level switched on (winding and
    housing start at ambient). Reports the winding temperature (final, peak, the closed-form steady
    value at the hold current, and the time it passes the datasheet's 125 °C if it does), the hold
    current against the motor's 3.29 A continuous rating, and the angle creep over the hold.

    With the object body (``object=body``, the default) the hold is a grasp that friction carries:
    the ball rests on a support with its centre level with the pads' tip ends at ``theta_hold`` (15°),
    so the pads' normals are horizontal and only squeeze. Its radius is the one that fits
    (:func:`fit_ball`): the squeeze it takes is the paper's F_x of P(θ_hold, m, F_x) = ``dp_target``, so
    that once the support is removed (``support_off``, 2 s) and the current steps to the 3.5 MPa hold
    current, the pads carry the weight by friction with the fingers where they were. 253.0 mm diameter
    for 20 kg, inside the paper's 20–30 cm objects. A hold angle where a larger bend needs less pressure
    (past ≈ 24–26°, e.g. 40°: the fingers ran open to 8.8°) cannot be held at a constant current and is
    refused. ``theta_release_shift`` is the angle's change 10 s after the release, ``theta_creep`` the
    drift after that. ``hydrogrip simulate long-hold`` (600 s): 3.50 MPa at 3.470 A (continuous rating
    3.29 A), winding 107.46 °C after 600 s (steady state 109.23 °C), release shift −0.017°, creep
    1.6e-9°, held, ``limits_hit`` [] (docs/model.md §2.9).

    The ``weight-contact`` object (``--component object=weight-contact``) cannot reach the target: with
    FEM joint weights the tip's outward travel turns back at 51.4°, so its 20 kg hold tops out at
    ≈ 2.59 MPa. At that level the scene holds at the largest Δp the object allows and reports
    ``dp_target_reached = false`` with ``dp_hold_mpa`` (never a silent substitute).
"""

from __future__ import annotations

import math

import numpy as np

from hydrogrip import scenes
from hydrogrip.dynamics.plant import PlantModel
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, SimResult, simulate
from hydrogrip.dynamics.static_model import StaticModel

__all__ = ["CONTINUOUS_CURRENT", "fit_ball", "winding_steady"]

_TARGET = 3.5e6
_MASS = 20.0
_HOLD = math.radians(15.0)
#: the motor's continuous (nominal) current [A], maxon EC 45 flat 70 W, 24 V (its datasheet, docs/parameters.md §3)
CONTINUOUS_CURRENT = 3.29
_SETTLE = 10.0   # [s] after the support is removed, before the creep is measured

if "support_off" not in scenes.ARGS:   # the same argument as the grasp scene's (whichever registers first)
    scenes.register_arg(scenes.SceneArg("support_off", "s", "--support-off-s", "s", 0.0, 1e4,
                                        "time the support under the ball is removed"))


def _op_state(model, z, theta, uo, p):
    """(x, u) of the steady-state solver's scaled unknowns ``z`` at bend ``theta``."""
    _, _, free, theta_idx, act, other_u = model._op_solver
    x = np.zeros(model.n_states)
    x[free] = z[: len(free)] * np.array([model.states[i].nominal for i in free])
    x[theta_idx] = theta
    for i, v in enumerate(model.states):   # held states (bristles, slip) keep their start value
        if i not in free and i not in theta_idx:
            x[i] = v.start
    u = np.zeros(len(model.inputs))
    u[act] = z[-1]
    u[other_u] = uo
    return x, u


def fit_ball(model, theta, target):
    """The ball that fits the hold, and the currents: ``dict(r, x0, u0, y_support, i_hold, F_squeeze)``.

    The ball rests on a support that puts its centre level with the pads' tip ends at bend ``theta``,
    so the pads' normals are horizontal: they squeeze and do not carry. Once the support is gone the
    pads carry the weight by friction, and the fingers stay at ``theta`` with Δp = ``target`` when the
    squeeze is the static model's ``F_x`` of ``P(θ, m, F_x) = target`` (the paper's balance, contact at
    the tip end). So the ball's radius is the one whose squeeze on the support, fingers at ``theta``,
    is that ``F_x``; ``x0, u0`` is that steady state (with its own, lower, current), and ``i_hold`` is
    the current of a steady Δp = ``target`` (the pump's balance depends on Δp alone: it is read off the
    same family of steady states, the support carrying the ball).

    Solved by continuation in ``ball.r`` from a light touch (2 mm deeper than the tips' reach) on the
    steady-state solver's own residual, each solve starting from the last (the solver's generic start
    puts a large ball on top of the tips). :class:`InputError` when no radius up to the reach plus 60 mm
    presses that hard."""
    from scipy.optimize import brentq

    from hydrogrip.dynamics.components.ball import pad_kinematics

    P = model.params
    _, _, bx, by, _, _ = pad_kinematics(theta, P.w, P.gripper)
    reach = P.ball.R_g + float(bx)               # horizontal distance of the tip end from the gripper axis
    y_support = float(by) - P.object.m * P.gripper.g / P.ball.k_s   # centre level with the tip (support's sag)
    inputs = {"object.support": 1.0, "object.y_support": y_support}
    S = StaticModel.shared(P.gripper.replace(contact_fraction=1.0), P.w)
    p0 = float(np.ravel(S.pressure(theta, P.object.m, 0.0))[0])
    p1 = float(np.ravel(S.pressure(theta, P.object.m, 100.0))[0])
    if not p1 > p0:
        raise scenes.InputError(f"scene 'long-hold': at theta_hold = {math.degrees(theta):.1f} deg a squeeze does "
                                "not raise the hold pressure (the tips' travel has turned back): lower --theta-hold-deg")
    F_sq = 100.0 * (target - p0) / (p1 - p0)
    if F_sq <= 0:
        raise scenes.InputError(f"scene 'long-hold': the weight alone needs {p0 / 1e6:.3g} MPa at theta_hold = "
                                f"{math.degrees(theta):.1f} deg, above dp_target = {target / 1e6:g} MPa")
    # at a constant current the hold is stable only where a larger bend needs more pressure, dP/dθ > 0 along
    # the fitted squeeze F_x(θ) = F_x + k_n (reach(θ_hold) − reach(θ)) (the tips' travel with the ball stuck)
    def p_along(th):
        rch = P.ball.R_g + float(pad_kinematics(th, P.w, P.gripper)[2])
        return float(np.ravel(S.pressure(th, P.object.m, F_sq + P.ball.k_n * (reach - rch)))[0])
    if not p_along(theta + 1e-3) > p_along(theta - 1e-3):
        raise scenes.InputError(f"scene 'long-hold': at theta_hold = {math.degrees(theta):.1f} deg a larger bend needs "
                                "less pressure with the ball squeezed, so a constant current cannot hold it there "
                                "(the fingers run to another equilibrium): lower --theta-hold-deg (default 15 deg)")
    rf, G, *_ = model._op_solver
    p, _ = model._lifted(None)
    p = p.copy()
    kr = model.index("p", "ball.r")
    uo = model._other_input_values(inputs)
    act = model.index("u", model.actuator)
    p[kr] = reach + 2e-3
    Z, res = model._op_columns(np.array([theta]), p, uo)
    if not (np.all(np.isfinite(Z)) and res[0] < 1e-6):
        raise scenes.InputError(f"scene 'long-hold': no rest of the ball on its support at theta_hold = "
                                f"{math.degrees(theta):.1f} deg")

    def solve(r, z0):
        p[kr] = r
        par = np.concatenate([[theta], uo, p])
        zz = np.asarray(rf(z0, par)).ravel()
        if not (np.all(np.isfinite(zz)) and np.max(np.abs(np.asarray(G(zz, par)))) < 1e-6):
            raise scenes.InputError(f"scene 'long-hold': no steady squeeze of a {2e3 * r:.0f} mm ball at "
                                    f"theta_hold = {math.degrees(theta):.1f} deg")
        x, u = _op_state(model, zz, theta, uo, p)
        y = model.outputs_at(x, u, p)
        return zz, x, u, y

    fn = "contact.F_n" if "contact.F_n" in model.output_names else "contact1.F_n"   # finger 1 at n-fingers
    steps = [(reach + 2e-3, Z[:, 0], *solve(reach + 2e-3, Z[:, 0])[1:])]
    dr = 5e-4
    while steps[-1][4]["dp"] < target or steps[-1][4][fn] < F_sq:
        r_next = steps[-1][0] + dr
        if r_next > reach + 0.06:
            raise scenes.InputError(f"scene 'long-hold': no ball up to {2e3 * r_next:.0f} mm diameter is squeezed "
                                    f"to dp_target = {target / 1e6:g} MPa at theta_hold = {math.degrees(theta):.1f} deg")
        try:
            steps.append((r_next, *solve(r_next, steps[-1][1])))
        except scenes.InputError:
            if dr < 1e-5:      # the continuation cannot follow the squeeze any further
                raise
            dr /= 2            # a smaller step from the last solution

    def crossing(key, level):
        k = next(j for j, st in enumerate(steps) if st[4][key] >= level)
        if k == 0:
            return steps[0][0], steps[0][1]
        z_lo = steps[k - 1][1]
        r = brentq(lambda rr: solve(rr, z_lo)[3][key] - level, steps[k - 1][0], steps[k][0], xtol=1e-13)
        return r, solve(r, z_lo)[0]

    r_dp, z_dp = crossing("dp", target)
    i_hold = float(solve(r_dp, z_dp)[2][act])
    r_fit, z_fit = crossing(fn, F_sq)
    _, x0, u0, _ = solve(r_fit, z_fit)
    return dict(r=r_fit, x0=x0, u0=u0, y_support=y_support, i_hold=i_hold, F_squeeze=F_sq)


def winding_steady(i, motor, thermal) -> float:
    """Steady winding temperature [K] at a constant current ``i`` [A] of the two-node network with copper's
    R(T): ``T_w = T_amb + R(T_w) i² (R_th_wh + R_th_ha)``, ``R(T) = R (1 + α (T − T_ref))``, solved in closed
    form (inf when the copper's runaway ``α R i² R_th ≥ 1`` has no steady state)."""
    Rth = thermal.R_th_wh + thermal.R_th_ha
    k = motor.R * i * i * Rth
    den = 1.0 - motor.alpha_cu * k
    return (thermal.T_amb + k * (1.0 - motor.alpha_cu * motor.T_ref)) / den if den > 0 else math.inf


def _run_body(model, a, options, t_end):
    """The body: the ball on its support, squeezed at θ_hold (:func:`fit_ball`); at ``support_off`` the
    support is removed and the current steps to the hold current of Δp = dp_target, so the pads carry the
    ball by friction with the fingers at θ_hold; then the hold."""
    from hydrogrip.object_report import object_report

    th = float(a["theta_hold"])
    fit = fit_ball(model, th, float(a["dp_target"]))
    model = PlantModel(model.fidelity, model.params.with_overrides({"ball.r": fit["r"]}))
    x0 = fit["x0"].copy()
    act = model.actuator
    i0, i_hold = float(fit["u0"][model.index("u", act)]), fit["i_hold"]
    scenes.check_start(model, x0, fit["u0"], "long-hold")
    for name in ("motor.T_w", "motor.T_h"):   # the motor starts cold (at ambient), the hydraulics at rest
        x0[model.index("x", name)] = model.params.thermal.T_amb
    t_off = float(a["support_off"])   # a run that ends before the release is the squeeze on the support only
    sched = InputSchedule({act: [(0.0, i0), (t_off, i_hold)], "F_d": 0.0, "object.y_support": fit["y_support"],
                           "object.support": [(0.0, 1.0), (t_off, 0.0)]})
    sim = getattr(options, "sim", options)
    res = simulate(model, x0, sched, t_end, sim if isinstance(sim, SimOptions) else SimOptions())
    m = scenes.open_loop_metrics(res, model=model)
    m.update(_metrics(model, a, res))
    dp, th_out = res.output("dp"), res.output("theta")
    k_set = min(int(np.searchsorted(res.t, min(t_off + _SETTLE, float(res.t[-1])))), len(res.t) - 1)
    rep = object_report(model, res)
    m.update({"ball_radius": fit["r"], "support_off": t_off, "squeeze_current_a": i0,
              "squeeze_force_n": fit["F_squeeze"], "dp_hold": float(dp[-1]),
              "dp_target_reached": bool(rep["held"] and t_off < float(res.t[-1])
                                        and abs(dp[-1] - a["dp_target"]) <= 1e-3 * a["dp_target"]),
              "theta_release_shift": float(th_out[k_set] - th_out[0]),
              "theta_creep": float(th_out[-1] - th_out[k_set]),
              "winding_steady_c": winding_steady(i_hold, model.params.motor, model.params.thermal) - 273.15,
              "held": bool(rep["held"])})
    return scenes.SceneResult(scenes.get("long-hold"), model, res, metrics=m)


def _hold_state(model, target):
    """The steady hold with the object at Δp = target, or — when the contact law cannot press that hard
    with this object at any angle within the stops — at the largest Δp it reaches (and say so)."""
    from scipy.optimize import brentq, minimize_scalar

    lo, hi = model.params.object.theta_c + 1e-3, model.params.finger.theta_max
    grid = np.linspace(lo, hi, 40)

    def dp_at(th):
        x, u = model.operating_point(th)
        return model.outputs_at(x, u)["dp"]
    vals = []
    for th in grid:
        try:
            vals.append(dp_at(th))
        except Exception:  # noqa: BLE001 - a point without a steady state is skipped
            vals.append(np.nan)
    vals = np.array(vals)
    for k in range(len(grid) - 1):
        if np.isfinite(vals[k]) and np.isfinite(vals[k + 1]) and (vals[k] - target) * (vals[k + 1] - target) <= 0:
            th = brentq(lambda t: dp_at(t) - target, grid[k], grid[k + 1], xtol=1e-12)
            return th, True
    if not np.any(np.isfinite(vals)):
        raise scenes.InputError("scene 'long-hold': no steady hold of the object at any angle")
    k = int(np.nanargmax(vals))
    a, b = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    r = minimize_scalar(lambda t: -dp_at(t), bounds=(a, b), method="bounded", options={"xatol": 1e-9})
    return float(r.x), False


def _long_hold(model, a):
    th, reached = _hold_state(model, a["dp_target"])
    x0, u0 = model.operating_point(th)
    i_hold = float(u0[model.index("u", model.actuator)])
    for name in ("motor.T_w", "motor.T_h"):   # the motor starts cold (at ambient), the hydraulics at rest
        x0[model.index("x", name)] = model.params.thermal.T_amb
    return x0, InputSchedule({model.actuator: i_hold, "F_d": 0.0}), reached


def _run(model, a, options, t_end):
    """Open loop: the hold current from the steady state at Δp = dp_target with the scene's mass."""
    if model.params.object.m != a["mass"]:
        model = PlantModel(model.fidelity, model.params.with_overrides({"object.m": float(a["mass"])}))
    if model.fidelity.object == "body":
        return _run_body(model, a, options, t_end)
    x0, sched, reached = _long_hold(model, a)
    sim = getattr(options, "sim", options)
    res = simulate(model, x0, sched, t_end, sim if isinstance(sim, SimOptions) else SimOptions())
    m = scenes.open_loop_metrics(res, model=model)
    m.update(_metrics(model, a, res))
    m["dp_target_reached"] = bool(reached)
    m["dp_hold"] = float(res.output("dp")[0])
    return scenes.SceneResult(scenes.get("long-hold"), model, res, metrics=m)


def _metrics(model, a, res: SimResult) -> dict:
    th = res.output("theta")
    Tw = res.output("motor.winding_temp")
    Tmax = model.params.thermal.T_w_max
    over = np.nonzero(Tw > Tmax)[0]
    return {"dp_target": float(a["dp_target"]), "theta_hold": float(th[0]),
            "theta_creep": float(th[-1] - th[0]),
            "winding_final_c": float(Tw[-1]) - 273.15, "winding_peak_c": float(np.max(Tw)) - 273.15,
            "winding_max_c": Tmax - 273.15, "mass": float(model.params.object.m),
            "winding_over_max_at_s": float(res.t[over[0]]) if over.size else None,
            "hold_current_a": float(res.output("motor.current")[-1]),
            "continuous_current_a": CONTINUOUS_CURRENT,
            "current_over_continuous": bool(abs(float(res.output("motor.current")[-1])) > CONTINUOUS_CURRENT)}


scenes.METRIC_UNITS.setdefault("theta_creep", "deg")
scenes.METRIC_UNITS.setdefault("dp_hold", "MPa")
scenes.METRIC_UNITS.setdefault("theta_release_shift", "deg")
scenes.METRIC_UNITS.setdefault("ball_radius", "mm")
scenes.METRIC_UNITS.setdefault("support_off", "s")
if "long-hold" not in scenes.REGISTRY:
    scenes.register(scenes.Scene(
        "long-hold", "20 kg held at the paper's 3.5 MPa for 600 s: winding temperature and angle creep",
        object="body", requires={"thermal": "two-node"}, t_end=600.0, run=_run,
        defaults={"dp_target": _TARGET, "mass": _MASS, "theta_hold": _HOLD, "support_off": 2.0}, closed_loop=False, outputs=("theta", "dp", "motor.winding_temp"),
        key_metrics=("winding_final_c", "theta_creep")))
