"""The object body in the plant and the scenes: consistency with the paper's static balance, convergence as the
regularisation lengths shrink, the drop event, and the JSON report.

Independent sources: the static model's eq. (25) with the contact forces the law gives
(dynamics/static_model.py, its own Jacobians at contact_fraction = s*); Newton's second law for the ball at
rest (vertical contact forces = m g + F_d); the paper frame's friction condition for the two failure modes;
successive differences of a converging sequence.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrogrip import scenes
from hydrogrip.closed_loop import make_controller
from hydrogrip.controllers.loop import LoopOptions, run_closed_loop
from hydrogrip.dynamics import static_model as sm
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.object_report import drop_event, object_report


@pytest.fixture(scope="module")
def body():
    return PlantModel(Fidelity.named("standard", object="body"))


@pytest.mark.parametrize("deg", [46.0, 60.0, 70.0])
@pytest.mark.parametrize("mass", [0.5, 2.0, 4.0])
def test_rest_equals_static_balance(body, deg, mass):
    """At rest (op point) with the contact forces the law gives: (1) the pads carry the ball, n F_y = m g;
    (2) Δp equals the static model's P(θ, m, F_x) at the contact point's fraction s* along the last link, within
    the compressible rung's bound (constant-bulk oil shifts p_low by ≤ 1e-3 relative, tests/test_scenes.py).
    Check: consistency — the static model's eq. (25) at contact_fraction = s* (its own Jacobians)
    """
    p = body.param_vector({"object.m": mass})
    x, u = body.operating_point(math.radians(deg), p=p)
    o = body.outputs_at(x, u, p)
    n = body.params.gripper.n
    th = math.radians(deg)
    q = body.params.gripper
    s = o["contact.s"]
    static = sm.StaticModel(q.replace(contact_fraction=float(s)), body.params.w)
    _, _, Jx, Jy = static.tip(th)
    Fx = o["contact.F_x"]
    # the static balance takes F_y = m g / n: equal pressures mean the pads carry exactly the ball's weight
    P = float(static.pressure(th, mass, Fx))
    assert o["dp"] == pytest.approx(P, rel=1e-3)
    # and the ball is at rest with the pads carrying exactly its weight (the op point solved v̇ = 0)
    xd = body.derivatives(x, u, p)
    assert abs(xd[body.index("x", "object.v")]) < 1e-9
    assert o["object.contacts"] == n


def test_rest_on_the_pad_face_equals_static_balance_at_its_contact_fraction():
    """A 600 mm ball rests on the pad faces (s* < 1, not the tip edge): Δp equals the static model's
    P(θ, m, F_x) with contact_fraction = s* (its own forward kinematics of that material point), within 1e-3.
    Check: consistency — the static model's eq. (25) at contact_fraction = s*
    """
    P = PlantParams().with_overrides({"ball.r": 0.3})
    m = PlantModel(Fidelity.named("standard", object="body"), P)
    th = math.radians(46.0)
    x, u = m.operating_point(th)
    o = m.outputs_at(x, u)
    assert 0.0 < o["contact.s"] < 0.99
    static = sm.StaticModel(P.gripper.replace(contact_fraction=float(o["contact.s"])), P.w)
    assert o["dp"] == pytest.approx(float(static.pressure(th, 2.0, o["contact.F_x"])), rel=1e-3)
    # the default contact fraction (the tip end) would be off by far more than that bound
    assert abs(o["dp"] - float(sm.StaticModel(P.gripper, P.w).pressure(th, 2.0, o["contact.F_x"]))) > 1e-2 * o["dp"]


def test_no_force_at_0149_mm_separation(body):
    """The tried case 'the tip 0.149 mm outside the object still pushes 2.33 N': with the ball lifted until the
    pads are 0.149 mm away (gap from the plant's own geometry output, found by brentq), every contact force
    is exactly zero.
    Source: analytic — a unilateral law gives exactly zero force when separated
    """
    from scipy.optimize import brentq

    x, u = body.operating_point(math.radians(60.0))
    iy = body.index("x", "object.y")

    def gap(dy):
        xx = x.copy()
        xx[iy] -= dy
        return body.outputs_at(xx, u)["contact.penetration"] + 0.149e-3
    dy = brentq(gap, 0.0, 0.01, xtol=1e-12)
    xx = x.copy()
    xx[iy] -= dy
    o = body.outputs_at(xx, u)
    assert o["contact.penetration"] == pytest.approx(-0.149e-3, abs=1e-9)
    assert o["contact.F_n"] == 0.0 and o["contact.F_t"] == 0.0 and o["contact.F_x"] == 0.0
    assert o["object.contacts"] == 0


def test_paper_frame_margins_name_the_failure():
    """The tried case '6 kg at 2 MPa and m = 0 both slipping': both are the palm failure (the pads squeeze so
    hard that F_u > μ_f F_v, the object is pushed towards the palm), not a slide off the tips — the two margins
    say so: margin_palm < 0 < margin_slide in both, from the paper's condition −μ_f F_v ≤ F_u ≤ μ_f F_v written
    out by hand (F_v, F_u from F_x of the static balance); and the plant's margins at the weight-contact level
    agree with that hand computation at m = 0, 46°.
    Check: consistency — eq. (29) written out by hand from F_x of the static balance
    """
    st = sm.StaticModel.shared(sm.PAPER, "fem")
    mu = sm.PAPER.mu_f

    def margins(th, mass, Fx):
        al = th + sm.PAPER.theta0
        Fy = mass * sm.PAPER.g / sm.PAPER.n
        Fv, Fu = Fx * math.cos(al) + Fy * math.sin(al), Fx * math.sin(al) - Fy * math.cos(al)
        return mu * Fv + Fu, mu * Fv - Fu
    th = math.radians(40.0)
    slide, palm = margins(th, 6.0, float(st.contact_force(th, 6.0, 2.0e6)))
    assert palm < 0 < slide
    m = PlantModel(Fidelity.named("standard", object="weight-contact"))
    p = m.param_vector({"object.m": 0.0})
    x, u = m.operating_point(math.radians(46.0), p=p)
    o = m.outputs_at(x, u, p)
    slide, palm = margins(math.radians(46.0), 0.0, o["contact.F_x"])
    assert o["margin_palm"] == pytest.approx(palm, rel=1e-9) and o["margin_slide"] == pytest.approx(slide, rel=1e-9)
    assert o["margin_palm"] < 0 < o["margin_slide"]
    assert o["slip_margin"] == pytest.approx(o["margin_palm"], rel=1e-12)


def _hold_run(model, p, push, t_end=1.5, opts=None):
    from hydrogrip.closed_loop import PAPER_LAW

    sc = scenes.get("disturbance")
    # the paper's law these figures were measured with (the scene's default is load-ff since issue 13)
    a, _ = scenes.resolve_args(sc, dict(PAPER_LAW))
    ctrl = make_controller(model, a)
    th = a["theta_ref"]
    x0, u0 = model.operating_point(th, p=p)
    xc0 = ctrl.steady_state(x0, u0, th)
    r = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": th, "F_d": [(0.0, 0.0), (0.3, push)]}, t_end,
                        opts or LoopOptions(), p=p)
    return r.result


@pytest.fixture(scope="module")
def body_air():
    return PlantModel(Fidelity.named("standard", object="body", oil="air"))


def test_converges_as_regularisation_lengths_shrink(body_air):
    """Hold at 60° with a 100 N push: the ball's sag and the θ dip at the end, for ε_n and z_s halved three
    times (×1, ½, ¼, ⅛): successive differences shrink (each ≤ 0.9 × the one before, or below 1e-7 relative),
    the whole spread is ≤ 1 % of the value, and the verdict (held) is the same for all.
    Check: consistency — convergence study (successive differences shrink as ε_n, z_s halve)
    """
    base = body_air.params.ball
    out = []
    for k in range(4):
        f = 0.5 ** k
        p = body_air.param_vector({"ball.eps_n": base.eps_n * f, "ball.z_s": base.z_s * f})
        res = _hold_run(body_air, p, 100.0)
        y = res.output("object.height")
        out.append((float(y[-1] - y[0]), float(res.output("theta")[-1])))
        assert object_report(body_air, res)["held"]
    out = np.array(out)
    # measured (sag [m], friction-carrying rest, issue 24): differences 1.2e-4, 9.4e-5, 4.2e-5 (ratios 0.79, 0.45) on
    # an 8.7 mm sag. The sag includes the pads' pre-sliding displacement, which is of the order of z_s and vanishes
    # with it, so the spread is bounded by 1 % of the value plus 3 z_s (the default's)
    for j in range(out.shape[1]):
        d = np.abs(np.diff(out[:, j]))
        scale = np.max(np.abs(out[:, j]))
        for a, b in zip(d[:-1], d[1:]):
            assert b <= 0.9 * a or b <= 1e-7 * scale, (j, d)
        assert np.ptp(out[:, j]) <= 1e-2 * scale + (3 * base.z_s if j == 0 else 0.0)


@pytest.mark.parametrize("f", [1.0, 0.125])
def test_held_and_dropped_verdicts_do_not_flip_over_the_documented_range(body_air, f):
    """At both ends of the documented regularisation range (defaults and ⅛ of them): a 150 N push is held, a
    400 N push drops the ball (the staircase drop-test drops it at 240 N).
    Check: consistency — same verdicts at both ends of the documented regularisation range
    """
    base = body_air.params.ball
    p = body_air.param_vector({"ball.eps_n": base.eps_n * f, "ball.z_s": base.z_s * f})
    assert object_report(body_air, _hold_run(body_air, p, 150.0, 1.2))["held"]
    rep = object_report(body_air, _hold_run(body_air, p, 400.0, 1.2))
    assert not rep["held"] and 0.3 < rep["dropped_at_s"] < 1.2


def test_tried_cases_payload_hold_verdict_across_the_ball_contact_length():
    """payload-hold's verdict comes from the body (``--component object=body``; the default weight-contact level
    gives none), whose contact regularisation length is ball.eps_n (the old wall's object.eps_c does not enter
    the body, so varying it tested nothing). With eps_n halved, nominal and doubled (5, 10, 20 µm) the ball is
    held with a positive slide margin; the margin moves with eps_n (so the parameter is used: measured on the
    friction-carrying rest 24.1913 / 24.1181 / 23.9718 N) and linearly, a first-order regularisation error
    (successive differences in ratio 2.0 for a doubling; accepted 1.7–2.3), by at most 1.5e-2 of itself
    (measured 9.1e-3: the grasp's squeeze δ0 = 1 mm is measured from a penalty whose first ε_n is rounded).
    Check: consistency — the verdict and its margin converge as the body's contact length shrinks
    """
    eps_n = PlantParams().ball.eps_n
    margins = []
    for f in (0.5, 1.0, 2.0):
        r = scenes.run("payload-hold", params=PlantParams().with_overrides({"ball.eps_n": eps_n * f}), t_end=0.5,
                       overrides={"object": "body"})
        assert r.metrics["slipping"] is False
        rp = object_report(r.model, r.result)
        assert rp["held"]
        margins.append(rp["min_margin_slide_n"])
    assert min(margins) > 0
    d1, d2 = margins[1] - margins[0], margins[2] - margins[1]
    assert abs(d1) > 1e-6 * margins[1]                       # eps_n reaches the verdict's numbers
    assert 1.7 < d2 / d1 < 2.3
    assert abs(margins[2] - margins[0]) <= 1.5e-2 * margins[1]


def test_drop_event_definition():
    """Synthetic trajectory: contact lost at t = 1 s, centre a radius below the tips at t = 1.5 s ⇒ dropped at 1 s;
    a ball that stays touching is held.
    Source: analytic — a synthetic free-fall trajectory with a known contact-loss time
    """
    t = np.linspace(0, 2, 201)
    contacts = np.where(t < 1.0, 4.0, 0.0)
    below = np.where(t < 1.0, -0.03, -0.03 + 0.5 * 9.81 * (t - 1.0) ** 2)
    v = np.where(t < 1.0, 0.0, 9.81 * (t - 1.0))
    dropped, t_drop = drop_event(t, below, contacts, v, 0.12)
    assert dropped and t_drop == pytest.approx(1.0, abs=0.011)
    assert drop_event(t, np.full_like(t, -0.03), np.full_like(t, 4.0), 0 * t, 0.12) == (False, None)


def test_grasp_scene_rejects_a_start_touching_the_ball():
    """theta_start where the pads already press the ball on its support is refused before the run.
    Check: interface — a start with the pads already pressing is refused before the run
    """
    with pytest.raises(InputError, match="already touch"):
        scenes.run("grasp", theta_start=math.radians(58.0), t_end=0.1)


def test_body_needs_dynamic_fingers():
    """object=body with quasi-static fingers is refused, naming the reason.
    Check: interface — the fidelity refuses object=body with quasi-static fingers
    """
    with pytest.raises(InputError, match="object=body needs dynamic fingers"):
        Fidelity.named("minimal", object="body")


def test_drop_test_scene_reports_the_push_and_the_ball_then_falls_freely():
    """Coarse staircase (100 N every 0.4 s): the ball is held up to 400 N (the friction-carrying grasp holds to
    460 N at the default staircase, benchmarks/results/contact_convergence.md) and drops at the reported push; the
    scene's push is the F_d acting when the last pad let go; after that the ball is in free fall under the push,
    dv/dt = g + F_d/m (Newton's second law, no contact), measured on the output within 0.1 %.
    Source: analytic — Newton's second law in free fall, dv/dt = g + F_d/m
    """
    sr = scenes.run("drop-test", push_step=100.0, step_duration=0.4, push_max=600.0, t_end=3.6)
    m, res = sr.metrics, sr.result
    assert m["drop_push_n"] in (500.0, 600.0) and m["held_push_n"] == m["drop_push_n"] - 100.0
    k = int(np.searchsorted(res.t, m["dropped_at_s"]))
    assert res.input("F_d")[k] == m["drop_push_n"]
    rep = object_report(sr.model, res)
    assert rep["held"] is False and rep["dropped_at_s"] == m["dropped_at_s"]
    free = (res.t > m["dropped_at_s"] + 0.05) & (res.output("object.contacts") < 0.5)
    free &= np.r_[np.diff(res.input("F_d")) == 0, False] & np.r_[False, np.diff(res.input("F_d")) == 0]
    t, v, F = res.t[free], res.output("object.velocity")[free], res.input("F_d")[free]
    a = np.diff(v) / np.diff(t)
    same = np.diff(F) == 0
    expected = 9.81 + F[:-1][same] / 2.0
    assert a[same].size > 10 and np.allclose(a[same], expected, rtol=1e-3)


def test_grasp_scene_holds_the_ball_after_the_support_goes():
    """Fingers close from 10° onto the ball on its support, the support goes at 1.2 s: at the end the ball is at
    rest on the pads (held), the support pushes no more, and the pads carry exactly its weight: the vertical
    acceleration m dv/dt ≈ 0 while m g is carried (velocity below 1 mm/s at the end).
    Check: consistency — at rest the pads carry the weight (no acceleration, no support force). 3 s after the
    support goes: the grasp runs the closed-loop scenes' default law, whose softer noisy-sensor gains (issue 26)
    bring the ball to rest more slowly (upward 3.0 mm/s 1 s after, 0.24 mm/s 3 s after).
    """
    sr = scenes.run("grasp", support_off=1.2, t_end=4.2)
    res = sr.result
    assert sr.metrics["held"] is True
    assert res.output("object.support_force")[-1] == 0.0
    assert abs(res.output("object.velocity")[-1]) < 1e-3
    assert res.output("object.contacts")[-1] == 4


def test_closed_loop_error_control_comes_back_down_and_meets_a_converged_run():
    """Check: consistency — the closed loop's error control (estimates on a subset of samples, chunks, substeps
    that grow at the stiff moment and come back down): a 500 N push on the 2 kg ball (the relief valve opens,
    the ball is torn out) against the same run at a fixed 64 RK4 substeps per sample (converged: 32 → 64 moves
    θ by 4.3e-8 and Δp by 8.1e-8 of their ranges); θ and Δp within 1e-3 of their ranges (the extremes matrix's
    criterion; measured 1.9e-4 / 5.3e-5), the substeps grew (16) and came back down (8 by 2.2 s), and fewer
    than half the samples were estimated (527 of 2200)."""
    from hydrogrip.controllers.loop import LoopOptions

    auto = scenes.run("disturbance", push=500.0, t_end=2.2, options=LoopOptions())
    fine = scenes.run("disturbance", push=500.0, t_end=2.2, options=LoopOptions(substeps=64))
    st = auto.result.stats
    assert st["substeps_max"] >= 8 and st["substeps"] < st["substeps_max"]
    assert st["estimated_samples"] < st["n_samples"] / 2
    for k in ("theta", "dp"):
        a, f = auto.result.output(k), fine.result.output(k)
        assert np.max(np.abs(a - f)) <= 1e-3 * np.ptp(f), k


# ------------------------------------------------------------------------------------------------
# friction-carrying rest states (issue 24)
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("mass,deg", [(8.0, 46.0), (10.0, 60.0), (20.0, 60.0)])
def test_friction_grasp_rest_carries_the_load_inside_the_cone(body, mass, deg):
    """The masses the old rest refused (8 kg, 10 kg: "the pads must carry the ball by normal force alone") have a
    rest: Newton's second law for the ball, n (F_n n_y + F_t t_y) = m g written out from the contact geometry, and
    every pad's friction inside the Coulomb cone |F_t| ≤ μ_s F_n (μ_s = 0.7, the paper's coefficient), and the
    bristle holds the pre-sliding deflection of the ball's displacement since the grasp, |z| < z_s.
    Source: analytic — Newton's law at rest and the Coulomb cone with the paper's μ = 0.7
    """
    p = body.param_vector({"object.m": mass})
    x, u = body.operating_point(math.radians(deg), p=p)
    o = body.outputs_at(x, u, p)
    q = body.params.ball
    assert o["object.contacts"] == body.params.gripper.n
    Fn, Ft = o["contact.F_n"], o["contact.F_t"]
    assert abs(Ft) <= 0.7 * Fn * (1 + 1e-9)
    assert abs(x[body.index("x", "contact.z")]) < q.z_s
    # the ball's vertical balance from the geometry: the pad edge B, the ball's centre C, n = (C - B)/|C - B|
    from hydrogrip.dynamics.components.ball import pad_kinematics
    import casadi as ca
    _, _, bx, by, _, _ = pad_kinematics(math.radians(deg), body.params.w, body.params.gripper)
    bx, by = float(ca.evalf(bx)), float(ca.evalf(by))
    assert o["contact.s"] == pytest.approx(1.0)          # on the tip edge at this geometry
    cx, cy = -q.R_g, x[body.index("x", "object.y")]
    d = math.hypot(cx - bx, cy - by)
    nx, ny = (cx - bx) / d, (cy - by) / d
    tx, ty = -ny, nx
    # t points towards the palm (up the pad): the pad runs from the last hinge A down to B
    ax, ay, *_ = pad_kinematics(math.radians(deg), body.params.w, body.params.gripper)
    if tx * (float(ca.evalf(ax)) - bx) + ty * (float(ca.evalf(ay)) - by) < 0:
        tx, ty = -tx, -ty
    # forces on the ball: F_n along n, and -F_t along t (F_t is the force on the pad, + towards the palm)
    Fy_ball = body.params.gripper.n * (Fn * ny - Ft * ty)
    assert Fy_ball == pytest.approx(-mass * body.params.gripper.g, rel=1e-8)


def test_friction_grasp_rest_equals_the_simulated_release():
    """Both ways give the same state: the 10 kg ball rests on its support at the grasp height (the pads δ0 deep at
    60°, no bristle deflection), the support is lowered away over 2 s (400 steps) under the angle controller, and
    3.5 s later the ball, the bristle and the pressure equal the rest state the closure gives (operating_point at
    60°): height within 5 µm of a 155 µm displacement, bristle within 0.5 % of z_s, Δp within 2e-4. Measured:
    3.4 µm, 0.1 %, 8.6e-5 (a 1 s release in 200 steps: 8.5 µm, 0.3 %, 2.2e-4 — the gap closes as the release
    becomes quasi-static). The closure is the exact LuGre pre-sliding integral of a slow monotonic release; the
    simulation integrates the bristle law along the actual path.
    Source: independent — the closed-loop simulation of the grasp sequence (RK4 on the LuGre law) against the
    closed-form pre-sliding closure of the steady-state solve
    """
    import casadi as ca

    from hydrogrip import closed_loop as cl
    from hydrogrip.dynamics.components.ball import touch_height

    model = PlantModel(Fidelity.named("standard", object="body", oil="air"), PlantParams().with_overrides(
        {"object.m": 10.0}))
    sc = scenes.get("disturbance")
    a, _ = scenes.resolve_args(sc, {})
    ctrl = make_controller(model, a)
    th = math.radians(60.0)
    q, g = model.params.ball, model.params.gripper
    y_grasp = float(ca.evalf(touch_height(th, model.params.w, g, -q.R_g, q.r - q.delta0)))
    # the support height that puts the ball at y_grasp (its compression carries what the pads do not)
    from scipy.optimize import brentq

    def height(ys):
        x, _ = model.operating_point(th, **{"object.support": 1.0, "object.y_support": ys})
        return x[model.index("x", "object.y")] - y_grasp
    ys = brentq(height, y_grasp - 2e-3, y_grasp + 1e-3, xtol=1e-12)
    x0, u0 = model.operating_point(th, **{"object.support": 1.0, "object.y_support": ys})
    assert abs(x0[model.index("x", "contact.z")]) < 1e-12 * q.z_s
    xc0 = ctrl.steady_state(x0, u0, th)
    ramp = [(0.0, 1.0)] + [(0.5 + 2.0 * k / 400, 1.0 - k / 400) for k in range(1, 401)]
    run = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": th, "object.support": ramp, "object.y_support": ys},
                          6.0, cl._loop_options(LoopOptions()))
    res = run.result
    x1, u1 = model.operating_point(th)
    z_end = res.state("contact.z")[-1]
    assert x1[model.index("x", "object.y")] - y_grasp == pytest.approx(155e-6, abs=5e-6)   # the ball settled
    assert res.state("object.y")[-1] == pytest.approx(x1[model.index("x", "object.y")], abs=5e-6)
    assert abs(z_end - x1[model.index("x", "contact.z")]) <= 0.005 * q.z_s
    assert res.output("dp")[-1] == pytest.approx(model.outputs_at(x1, u1)["dp"], rel=2e-4)


def test_payload_test_holds_the_papers_20_kg_at_two_mpa():
    """The paper's payload test (section 4.3: "grasped a dumbbells whose total weight is 20 kg and held it for 10 s by
    the 2.0 MPa pressure control"): payload-test's default object, a stack of plates standing on the pads, is held
    for the whole 10 s at Δp = 2.0 MPa within 0.2 %, and settles where the paper's static model, loaded where the
    body's contact sits on the pad, admits 20 kg; 80 kg — far beyond the static model's largest payload at 2.0 MPa
    at any bend from 1° to 150° (computed here: 47.8 kg at 1°) — drops. The 240 mm sphere, pinched at its equator by the tip edges, is
    not held at 20 kg (docs/paper_reproduction.md says why); the test pins that too.
    Source: paper — the printed 20 kg / 2.0 MPa / 10 s; the static model's window as the second reference
    """
    S = sm.StaticModel.shared("paper", "fem")
    r = scenes.run("payload-test")
    rep = object_report(r.model, r.result)
    assert r.model.params.object.m == 20.0 and rep["held"] and rep["dropped_at_s"] is None
    assert r.metrics["verdict"] == "held"         # and at rest at the end of the hold
    assert r.result.output("dp")[-1] == pytest.approx(2.0e6, rel=2e-3)
    assert r.metrics["hold_s"] == pytest.approx(10.0)
    th, s_c = float(r.result.output("theta")[-1]), float(r.result.output("contact.s")[-1])
    P = r.model.params
    Ss = sm.StaticModel.shared(P.gripper.replace(contact_fraction=s_c), P.w)
    lo, hi = (float(np.ravel(v)[0]) for v in Ss.payload_window(2.0e6, th))
    assert lo <= 20.0 <= hi
    assert rep["min_clearance_mm"] > -0.5            # no link passes into the plates: the pads carry them
    top = max(float(np.ravel(S.payload_window(2.0e6, math.radians(d))[1])[0]) for d in range(1, 151, 2))
    assert top < 0.7 * 80.0
    heavy = scenes.run("payload-test", mass=80.0)
    rep = object_report(heavy.model, heavy.result)
    assert not rep["held"] and rep["dropped_at_s"] is not None
    sphere = scenes.run("payload-test", params=PlantParams.named().with_overrides({"ball.r": 0.12, "ball.x_c": 0.0}),
                        theta_c=math.radians(45.0))
    rep = object_report(sphere.model, sphere.result)
    assert not rep["held"]


def test_committed_contact_convergence_table():
    """benchmarks/results/contact_convergence.csv (``python benchmarks/contact_convergence.py``: ε_n and z_s halved
    together three times) shows no verdict that depends on a smoothing length: per scene, ``held`` and the drop push
    are the same at every factor, ``dropped_at_s`` moves by < 0.01 s, the gross sliding's successive changes shrink
    (each below the one before: measured ratios 0.37–0.77) and the last is below 5 % of it (measured 0.07–4.2 %: the
    held plates' 0.69 mm moves by 0.029 mm at the last halving; its geometric limit is 0.72 mm, against 0.54 mm at
    the defaults — the slip the bristle stores at z_s = 0.1 mm is counted as pre-sliding there), and the
    pre-sliding part scales with z_s (ratios 0.50 ± 0.12 per halving: measured 0.51–0.61).
    Check: consistency — convergence study of the committed table (no outside reference)
    """
    import csv
    from pathlib import Path

    rows = list(csv.DictReader(open(Path(__file__).resolve().parents[1] / "benchmarks" / "results"
                                    / "contact_convergence.csv")))
    by = {}
    for r in rows:
        by.setdefault((r["scene"], r["args"]), []).append(r)
    assert len(by) == 3 and all(len(v) == 4 for v in by.values())
    for key, rs in by.items():
        rs.sort(key=lambda r: -float(r["factor"]))
        assert len({r["held"] for r in rs}) == 1, key
        assert len({r["drop_push_n"] for r in rs}) == 1, key
        drops = [float(r["dropped_at_s"]) for r in rs if r["dropped_at_s"]]
        assert not drops or max(drops) - min(drops) < 0.01, key
        g = np.array([float(r["gross_slip_mm"]) for r in rs])
        d = np.abs(np.diff(g))
        assert np.all(d[1:] < d[:-1]) and d[-1] <= 0.05 * np.max(g), (key, d)
        pre = np.array([float(r["presliding_mm"]) for r in rs])
        assert np.all(np.abs(pre[1:] / pre[:-1] - 0.5) <= 0.12), (key, pre)


def test_payload_test_through_the_cli(tmp_path, capsys):
    """``hydrogrip simulate payload-test --mass-kg 22 --out F.csv --json``: exit 0, the JSON's object block says held
    with no drop, the final Δp is the requested 2.0 MPa within 0.2 %, and the CSV has the run's rows with θ in deg;
    ``--contact-angle-deg`` takes effect there (it sets the support's height) and is refused, in one line, on a
    body scene that does not use it.
    Check: interface — the command's happy path, its outputs read back, and the request rule
    """
    import csv
    import json

    from hydrogrip.cli import main

    out = tmp_path / "pt.csv"
    assert main(["simulate", "payload-test", "--mass-kg", "22", "--out", str(out), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["object"]["held"] is True and d["object"]["dropped_at_s"] is None
    assert d["final"]["dp_mpa"] == pytest.approx(2.0, rel=2e-3)
    rows = list(csv.reader(open(out)))
    assert any(h.startswith("theta [deg]") for h in rows[0]) and len(rows) > 1000
    # the support height follows the contact angle (the metrics report it)
    assert main(["simulate", "payload-test", "--mass-kg", "22", "--contact-angle-deg", "40", "--t-end-s", "0.2",
                 "--json", "--quiet"]) == 0
    h40 = json.loads(capsys.readouterr().out)["metrics"]["support_height_mm"]
    assert h40 != pytest.approx(d["metrics"]["support_height_mm"], abs=1e-3)
    assert main(["simulate", "disturbance", "--contact-angle-deg", "40", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--contact-angle-deg" in err[0]


def test_a_start_above_the_relief_is_refused():
    """long-hold with a 10× stiffer pad contact (ball.k_n = 3e5 N/m) fits a squeeze whose start needs 8.2 MPa, above
    the relief valve's 4 MPa cracking pressure: refused before the run with both numbers (it was run and reported
    as a clean hold); the default long-hold starts below it.
    Check: interface — the shared start check (scenes.check_start) must refuse this case
    """
    with pytest.raises(InputError, match=r"dp = 8\.1\d* MPa.*relief\.p_crack = 4 MPa"):
        scenes.run("long-hold", t_end=0.5, params=PlantParams().with_overrides({"ball.k_n": 3e5}))
    sr = scenes.run("long-hold", t_end=0.5)
    assert sr.result.output("dp")[0] < sr.model.params.relief.p_crack


def test_paper_reproduction_quotes_the_committed_payload_limit_table():
    """docs/paper_reproduction.md's payload-window table is the one ``python benchmarks/payload_limit.py`` wrote into
    benchmarks/results/payload_limit.md (the script writes both), and in it the plates' upper edge at 2.0, 3.0 and
    3.5 MPa is within 5 % of the static model's maximum at the body's contact point (the issue's bound), the
    paper's 20 kg lies inside the 2.0 MPa window, and the sphere holds nothing at 2.0 MPa.
    Check: consistency — the doc against the committed benchmark table, and the table against its bounds
    """
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / "benchmarks"))
    import payload_limit

    md = (root / "benchmarks" / "results" / "payload_limit.md").read_text().splitlines()
    table = md[md.index(next(x for x in md if x.startswith("| object |"))):]
    assert payload_limit.doc_table((root / "docs" / "paper_reproduction.md").read_text()) == \
        [x for x in table if x.startswith("|")]
    rows = {(c[0], c[1]): c for c in ([v.strip() for v in x.strip("|").split("|")] for x in table[2:])}
    for P in ("2.0", "3.0", "3.5"):
        c = rows[("plates", P)]
        held_lo, held_hi = (float(v) for v in c[2].split("–"))
        static_s_max = float(c[6].split("/")[1].split("–")[1])
        assert abs(held_hi - static_s_max) <= 0.05 * static_s_max, (P, held_hi, static_s_max)
        if P == "2.0":
            assert held_lo <= 20.0 <= held_hi
    assert rows[("sphere", "2.0")][2].startswith("none of")


def test_payload_test_verdict_follows_its_printed_numbers(capsys):
    """payload-test's ``verdict`` is computed from the numbers printed beside it: ``held`` only when the object is not
    dropped and its final speed is at most ``rest_speed_mm_per_s``. Cut during the release (t_end 3.3 s, the support
    half lowered), the 20 kg plates are still moving down (0.21 mm/s > 0.1 mm/s): ``sliding``, not held — the case
    where the verdict must not pass.
    Check: interface — the verdict against the JSON's own figures, both ways
    """
    import json

    from hydrogrip.cli import main

    for t_end, want in (("3.3", "sliding"), ("14.5", "held")):
        assert main(["simulate", "payload-test", "--t-end-s", t_end, "--json", "--quiet"]) == 0
        d = json.loads(capsys.readouterr().out)
        m = d["metrics"]
        rest = m["final_speed_mm_per_s"] <= m["rest_speed_mm_per_s"]
        assert m["verdict"] == ("dropped" if not d["object"]["held"] else "held" if rest else "sliding") == want
