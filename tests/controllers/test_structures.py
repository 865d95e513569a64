"""Control structures under the real limits: the load-pressure feedforward against the issue's goal, the
anti-windup against hand-computed saturated integrators, the law's exact linearisation against finite
differences and the linear closed loop (python-control) against the nonlinear loop, the metrics' one
settling definition and the honest verdict."""

import math

import numpy as np
import pytest

from hydrogrip import scenes
from hydrogrip.controllers.control_law import AngleGains, Controller, ControllerParams, PressureGains
from hydrogrip.controllers.linearize import linear_law
from hydrogrip.controllers.loop import run_closed_loop
from hydrogrip.controllers.metrics import response_metrics, time_to_band
from hydrogrip.dynamics.plant import Fidelity, PlantModel

THETA = math.radians(60.0)


@pytest.fixture(scope="module")
def model():
    return PlantModel(Fidelity.named("standard", object="weight-contact"))


def _ctrl(model, structure="pressure", **params):
    return Controller(model, AngleGains(kp=1.57e6, ki=2.21e5), PressureGains(kp=1.32e-6, ki=1.62e-7),
                      ControllerParams(**params), structure=structure)


def test_default_law_meets_the_issue_goal_on_the_demo_push():
    """Issue 13's goal on the demo scene (20 N push on the 2 kg ball at 60°): max dip ≤ 0.5° and θ back
    within 0.2° of θ_ref before the push ends, friction margin ≥ 0, within 24 V and the current limit.
    The default law is load-ff + speed feedback; the paper's structure over the pressure loop misses it
    (dip > 1°: the pressure loop cuts the current as the load raises Δp).
    Check: consistency — the goal is issue 13's spec (dip ≤ 0.5°, back within 0.2°), not a program output."""
    from hydrogrip.closed_loop import PAPER_LAW

    sc = scenes.get("disturbance")
    assert sc.defaults["load_ff"] == 1.0 and sc.defaults["k_speed"] > 0
    lff = scenes.run("disturbance").metrics
    assert lff["max_angle_deviation_deg"] <= 0.5
    assert lff["recovery_time_fine_s"] < sc.defaults["push_duration"]
    assert lff["held"] and lff["within_limits"] and lff["stable"]
    assert lff["peak_voltage_v"] <= 24.0
    old = scenes.run("disturbance", **PAPER_LAW).metrics
    assert old["max_angle_deviation_deg"] > 1.0


def test_shipped_step_meets_its_goal():
    """Issue 13's goal for the shipped ``step``: overshoot ≤ 5 %, within the drive's limits (24 V, 8 A, 3.5 MPa),
    and the verdict reading the body's slide (issue 26: slip_mm ≤ 0.5 mm).
    Check: consistency — the bounds are issue 13's spec (overshoot ≤ 5 %, no slip, the drive's limits)."""
    m = scenes.run("step").metrics
    assert m["overshoot_pct"] <= 5.0
    assert m["within_limits"] and m["peak_voltage_v"] <= 24.0 and m["peak_current_a"] <= 8.0
    assert m["peak_dp_mpa"] <= 3.5
    assert m["held"] == (m["slip_mm"] <= m["verdict_tolerances"]["slip_max_mm"])
    assert m["stable"] == (m["held"] and m["settled"] and m["within_limits"])


def test_shipped_step_does_not_slide():
    """Issue 26's step target: no gross sliding of the body (slip_mm ≤ 0.5 mm), so the verdict is ok, with the
    scene's sensors and with the noisy ones (seed 0).
    Check: consistency — the bound is issue 26's spec (slip_mm ≤ 0.5 mm, ≤ 5 % overshoot, 24 V), not a program
    output."""
    for ov in (None, {"oil": "air", "sensors": "noisy"}):
        m = scenes.run("step", overrides=ov, seed=0).metrics
        assert m["slip_mm"] <= 0.5 and m["held"] and m["stable"] and m["verdict"] == "ok", (ov, m["verdict"])
        assert m["min_friction_margin_n"] >= 0.0 and m["overshoot_pct"] <= 5.0 and m["peak_voltage_v"] <= 24.0


def test_the_old_step_to_75_degrees_crosses_the_friction_cone_whatever_the_law():
    """Why the shipped step ends at 65°: closing on the ball grasped at 60° raises the tangential load on the pads
    until, near 68°, it reaches the friction cone μ_s F_n (margin_slide = μ_s F_n + F_t → 0) and the ball slides,
    with the default law and with a 5× slower prefilter alike: a limit of the grasp, not of the law.
    Check: consistency — Coulomb's cone: once sliding, the pad's tangential force sits on μ_s F_n (margin ≈ 0 against
    μ_s F_n ≈ 50 N); the slide exceeds issue 26's 0.5 mm bound in both runs."""
    onsets = []
    for kw in ({}, {"ref_tau": 1.5}):
        r = scenes.run("step", theta_ref=math.radians(75.0), **kw)
        m = r.metrics
        assert m["slip_mm"] > 0.5 and "slip" in m["verdict_causes"]
        res = r.result
        cone = r.model.params.gripper.mu_f * res.output("contact.F_n")
        on = np.nonzero(res.output("contact.margin_slide") <= 0.01 * cone)[0]   # within 1 % of the cone
        assert on.size
        k = int(on[0])
        # the slide starts there: the slip path grows by more than the bristles' pre-sliding length after it
        slip = res.state("contact.slip")
        assert slip[-1] - slip[k] > 5 * r.model.params.ball.z_s
        onsets.append(math.degrees(res.output("theta")[k]))
    assert all(66.0 < th < 70.0 for th in onsets), onsets


def test_a_step_through_a_slipping_hold_is_not_a_success():
    """The old default step 30° → 60° crosses angles where even the static hold slips (friction margin at
    rest < 0 at 30° and near 53°, from the plant's own steady states): reported stable = False with the
    slip in the verdict. On the weight-contact wall, asked for explicitly: the scenes hold the ball as a body,
    which holds at those angles (the pads touch it where the geometry puts it).
    Check: consistency — the plant's own steady states against the verdict."""
    wall = {"object": "weight-contact"}
    model = scenes.build_model("step", None, wall)
    for deg in (30.0, 53.0):
        x, u = model.operating_point(math.radians(deg))
        assert model.outputs_at(x, u)["slip_margin"] < 0
    m = scenes.run("step", overrides=wall, theta_start=math.radians(30.0), theta_ref=math.radians(60.0)).metrics
    assert not m["held"] and not m["stable"] and "slip" in m["verdict"]


def test_conditional_anti_windup_holds_the_integrators_at_the_limits(model):
    """Hand-computed saturated integrators. A 30° error with K_P = 1e7 Pa/rad asks P_ref = f + K_P e + z
    far above 3.5 MPa:
    P_ref is clamped, z_θ holds (it would move by T K_I e otherwise). With the error reversed the
    integrator moves by exactly T K_I e. Over the voltage cap (ω = 580 rad/s: (24 V − K_e ω)/R = 0.99 A, below the 1.9 A the law asks)
    the current is that cap and z_p holds too.
    Source: analytic — saturated integrators and the voltage cap (24 V − K_e ω)/R computed by hand."""
    c = _ctrl(model)
    T, ki = c.dt, 2.21e5
    ref = np.array([THETA, float(c.f(THETA)), 1.57e6, ki])
    xc = np.array([1e5, 0.5, 1.0, 0.0])
    e = math.radians(30.0)
    big = ref.copy()
    big[2] = 1e7
    xn, i, log = (np.asarray(v).ravel() for v in c.update(xc, [THETA - e, 0.9e6, 0.0], big))
    assert log[0] == pytest.approx(3.5e6) and xn[0] == xc[0]
    xn, i, log = (np.asarray(v).ravel() for v in c.update(xc, [THETA + math.radians(0.1), 0.9e6, 0.0], ref))
    assert xn[0] == pytest.approx(xc[0] + T * ki * (-math.radians(0.1)), rel=1e-12)
    mp = model.params.motor
    w = 580.0
    cap = (24.0 - mp.K_t * w) / mp.R
    xn, i, log = (np.asarray(v).ravel() for v in c.update(xc, [THETA - math.radians(5.0), 0.9e6, w], ref))
    assert float(i[0]) == pytest.approx(cap, rel=1e-12) and xn[1] == xc[1]


def test_law_linearisation_matches_central_differences(model):
    """The tuner's linear controller is CasADi's exact Jacobian of the law; independent check: central
    differences of the numeric update, for both structures.
    Source: independent — central finite differences of the numeric law."""
    x, u = model.operating_point(THETA)
    for st in ("pressure", "load-ff"):
        c = _ctrl(model, st)
        lw = linear_law(c, x, u, THETA)
        y = np.asarray(model.out(x, u, model.p_nominal)).ravel()
        meas = c.measure(y)
        xc = c.steady_state(x, u, THETA).vector()
        ref = np.array([THETA, float(c.f(THETA)), 1.57e6, 2.21e5])
        for j, h in enumerate((1e-7, 1.0, 1e-3)):
            dm = np.zeros(3)
            dm[j] = h
            ip = float(c.update(xc, meas + dm, ref)[1])
            im = float(c.update(xc, meas - dm, ref)[1])
            assert lw.Dm[0, j] == pytest.approx((ip - im) / (2 * h), rel=1e-5, abs=1e-12)
        hf = 1e-6
        fd = (float(c.f(THETA + hf)) - float(c.f(THETA - hf))) / (2 * hf)
        assert lw.f_slope == pytest.approx(fd, rel=1e-6)


def test_linear_closed_loop_predicts_the_nonlinear_small_step(model):
    """python-control's step response of the linear closed loop (plant + the law's exact linearisation)
    vs the nonlinear closed loop for a 0.05° reference step (load-ff structure): within 3 % of the step over
    the first 0.1 s (later the pump's Coulomb friction, smoothed over ω_s = 1 rad/s, makes a step this small
    nonlinear: the pump slows into its friction band).
    Source: independent — python-control's forced response of the linear closed loop."""
    import control

    from hydrogrip.controllers.linearize import loops

    c = _ctrl(model, "load-ff")
    lp = loops(model, c, THETA)
    x0, u0 = model.operating_point(THETA)
    d = math.radians(0.05)
    cl = run_closed_loop(model, c, x0, c.steady_state(x0, u0, THETA), {"theta_ref": [(0.0, THETA), (0.1, THETA + d)]},
                         1.5)
    t = cl.result.t
    th = cl.result.output("theta") - THETA
    sysc = lp.closed
    k0 = int(round(0.1 / c.dt))
    T = t[k0:] - t[k0]
    r = control.forced_response(sysc, T, np.vstack([np.full(T.size, d), np.zeros((sysc.ninputs - 1, T.size))]))
    lin = np.asarray(r.outputs)[sysc.output_labels.index("theta")]
    err = np.abs(th[k0:] - lin)
    assert err[T <= 0.1].max() <= 0.03 * d


def test_time_to_band_is_the_one_settling_definition():
    """Hand-made signal: outside the band until t = 0.3 s, inside after → 0.3 s − t0; never outside → 0;
    outside at the end → inf. The open-loop scenes' settling time is the same function.
    Source: analytic — a hand-made signal with a known settling time."""
    t = np.linspace(0.0, 1.0, 11)
    y = np.array([5, 4, 3, 0.1, 0, 0, 0, 0, 0, 0, 0.0])
    assert time_to_band(t, y, 0.0, 0.5, 0.1) == pytest.approx(0.2)
    assert time_to_band(t, np.zeros(11), 0.0, 0.5) == 0.0
    assert time_to_band(t, np.r_[np.zeros(10), 1.0], 0.0, 0.5) == math.inf
    assert scenes.settling_time(t, 1.0 - y / 5.0, 0.0, 0.02) == pytest.approx(0.4)


def test_a_negative_friction_margin_is_not_a_success():
    """A settled run whose friction margin is negative at one sample is reported stable = False with the
    margin and the time in the verdict; the same run with the margin positive is a success.
    Check: interface — the verdict's fields and message on synthetic arrays."""
    t = np.linspace(0, 1, 101)
    th = np.full(101, 1.0)
    slip = np.full(101, 1.0)
    slip[40] = -0.2
    m = response_metrics(t, th, th, np.full(101, 1e6), np.full(101, 1e6), slip, 0.0, 3.5e6)
    assert m["settled"] and not m["held"] and not m["stable"]
    assert "-0.2 N at t = 0.4 s" in m["verdict"]
    m = response_metrics(t, th, th, np.full(101, 1e6), np.full(101, 1e6), np.abs(slip), 0.0, 3.5e6,
                         voltage=np.full(101, 30.0), v_supply=24.0)
    assert m["held"] and not m["within_limits"] and not m["stable"] and "30 V" in m["verdict"]


def test_rate_check_counts_crossovers_not_stable_fast_poles():
    """10× sharper hinge-friction smoothing (finger.thetadot_s 0.05 → 0.005 rad/s) adds a stable plant pole
    at ≈ 640 Hz (the old check refused 1 kHz: below 2 × 640 Hz). The closed loop's crossovers stay near
    10 Hz and its poles inside the unit circle, so 1 kHz is accepted; independent check of stability: the
    nonlinear run stays within 0.5° of the reference after the push.
    Check: consistency — the linear check against the nonlinear run's stability."""
    from hydrogrip.controllers.linearize import bandwidth_hz
    from hydrogrip.dynamics.plant import PlantParams

    P = PlantParams().with_overrides({"finger.thetadot_s": 0.005})
    sc = scenes.get("disturbance")
    a, params = scenes.resolve_args(sc, {}, P)
    model = scenes.build_model(sc, None, None, params)
    assert bandwidth_hz(model, THETA) > 500.0
    r = scenes.run("disturbance", params=P, t_end=2.5)
    assert r.metrics["stable"] and r.metrics["max_angle_deviation_deg"] < 0.5
