"""The PI tuner: golden plant 1/(s+1)³, margins against python-control, the gripper design, and the
margins checked on the nonlinear closed loop with a small sinusoid at the crossover."""

import math

import control
import numpy as np
import pytest

from hydrogrip.controllers.control_law import AngleGains, Controller, PressureGains
from hydrogrip.controllers.linearize import loop_margins, loops
from hydrogrip.controllers.loop import _want_compiled, auto_substeps, loop_function
from hydrogrip.controllers.tuning import (RobustSet, Specs, freq_response, margins_from_response, tune,
                                          tune_siso)
from hydrogrip.dynamics.plant import Fidelity, PlantModel

THETA = math.radians(60.0)


def test_golden_third_order_meets_the_margins_it_claims():
    """Source: independent — python-control's margins on a textbook third-order plant."""
    G = control.tf([1.0], [1.0, 3.0, 3.0, 1.0])  # 1/(s+1)^3
    d = tune_siso(G)
    assert d.feasible
    L = control.tf([d.kp, d.ki], [1.0, 0.0]) * G
    gm, pm, _, _, wgc, _ = control.stability_margins(L)
    # what python-control measures is what the tuner claimed, and it meets the specs
    assert pm == pytest.approx(d.phase_margin_deg, abs=0.05)
    assert 20 * math.log10(gm) == pytest.approx(d.gain_margin_db, abs=0.05)
    assert wgc / (2 * math.pi) == pytest.approx(d.crossover_hz, rel=2e-3)
    assert pm >= 60.0 and 20 * math.log10(gm) >= 10.0
    # the fastest such PI: a P-only loop at 60° PM crosses at tan(40°)… ; a PI must be slower than that
    w180 = math.sqrt(3.0)  # phase −180° of the plant at ω = √3
    assert wgc < w180
    # the closed loop is stable
    assert np.all(np.real(control.poles(control.feedback(L, 1))) < 0)


def test_margins_from_response_agree_with_python_control():
    """Source: independent — python-control's stability_margins."""
    G = control.tf([2.0, 1.0], [1.0, 2.0, 3.0, 1.0, 0.0]) * control.tf([5.0], [1.0, 5.0])
    f = np.logspace(-3, 2, 4000)
    H = np.asarray(control.frequency_response(G, 2 * np.pi * f).complex).ravel()
    pm, gm, wc = margins_from_response(H[None, :], f)
    gm_pc, pm_pc, _, _, wgc, _ = control.stability_margins(G)
    assert pm[0] == pytest.approx(pm_pc, abs=0.02)
    assert gm[0] == pytest.approx(20 * math.log10(gm_pc), abs=0.02)
    assert wc[0] == pytest.approx(wgc / (2 * math.pi), rel=1e-3)


@pytest.fixture(scope="module")
def standard():
    return PlantModel(Fidelity.named("standard", object="weight-contact"))


@pytest.fixture(scope="module")
def design(standard):
    robust = RobustSet(theta_deg=(40.0, 80.0), mass_kg=(0.0, 10.0),
                       spread=((), (("pump.K_leak", 2.0), ("oil.beta", 0.3))))
    return tune(standard, theta=THETA, mass=2.0, robust=robust)


def test_gripper_design_meets_specs_everywhere_and_python_control_agrees(standard, design):
    """Source: independent — python-control's margins (interconnect + stability_margins) on every plant of the
    robustness set; the reported worst case is their minimum."""
    s = design.summary()
    assert s["feasible"] and s["closed_loop_stable"]
    assert s["phase_margin_deg"] >= 60.0 - 1e-9 and s["gain_margin_db"] >= 10.0
    assert s["pressure_phase_margin_deg"] >= 60.0 - 1e-9 and s["pressure_gain_margin_db"] >= 10.0
    # python-control checked every point, and the reported worst margins are the minima of its margins
    v = design.verified
    assert v["n_checked_python_control"] == v["n_points"] == len(design.per_point)
    assert all("python_control" in r for r in design.per_point)
    for key, loop, m in (("phase_margin_deg", "angle", "phase_margin_deg"), ("gain_margin_db", "angle", "gain_margin_db"),
                         ("pressure_phase_margin_deg", "pressure", "phase_margin_deg"),
                         ("pressure_gain_margin_db", "pressure", "gain_margin_db")):
        assert v[key] == min(r["python_control"][loop][m] for r in design.per_point)
    # on this structure the tuner's fast margins agree with python-control's
    assert v["fast_phase_margin_deg"] == pytest.approx(v["phase_margin_deg"], abs=0.3)
    for r in design.per_point:
        assert r["fast_phase_margin_deg"] == pytest.approx(r["phase_margin_deg"], abs=0.3)
        assert r["fast_gain_margin_db"] == pytest.approx(r["gain_margin_db"], abs=0.3)
    # every point of the set meets the specs
    for r in design.per_point:
        assert r["phase_margin_deg"] >= 60.0 - 0.3 and r["gain_margin_db"] >= 10.0 - 0.3
        assert r["max_pole_radius"] < 1.0
    assert design.angle.crossover_hz > 0.05


def test_faster_design_would_violate_the_specs(standard, design):
    """Scaling both angle gains by 1.5 (crossover up) breaks the phase or gain margin at some plant.

    Check: consistency — 1.5× gains break a margin (the design is at the edge).
    """
    ctrl = design.controller(standard)
    fast = ctrl.replace(angle=AngleGains(kp=1.5 * design.angle.kp, ki=1.5 * design.angle.ki))
    worst_pm = min(loop_margins(loops(standard, fast, math.radians(th), p=standard.param_vector({"object.m": m})).angle_loop,
                                fast.dt)["phase_margin_deg"]
                   for th in (40.0, 80.0) for m in (0.0, 10.0))
    assert worst_pm < 60.0


def test_margins_agree_with_a_nonlinear_sinusoid_at_crossover(standard, design):
    """Inject a small sinusoid d into P_ref on the nonlinear closed loop at the design crossover; the
    loop transfer measured as L = −P_c/(P_c + d) has |L| ≈ 1 and ∠L ≈ −180° + PM of the linear model.

    Source: independent — a sinusoid injected into the nonlinear closed loop measures |L| ≈ 1 and the phase margin.
    """
    ctrl = design.controller(standard)
    lp = loops(standard, ctrl, THETA)
    m = lp.margins("angle")
    fc, pm = m["crossover_hz"], m["phase_margin_deg"]
    x0, u0 = standard.operating_point(THETA)
    xc0 = ctrl.steady_state(x0, u0, THETA)
    periods = 6
    N = int(round(periods / fc / ctrl.dt))
    t = np.arange(N) * ctrl.dt
    amp = 2e3  # Pa (≈ 0.2 % of the holding pressure)
    d = amp * np.sin(2 * np.pi * fc * t)
    ref = ctrl.reference_table(np.full(N, THETA)).T
    ref[1] += d  # the feedforward column adds to P_ref: an input disturbance at the loop's break point
    nsub = auto_substeps(standard, x0, u0, ctrl.dt)
    F = loop_function(standard, ctrl, N, nsub, _want_compiled("auto"))
    LOG = F(x0, xc0.vector(), ref, np.zeros((1, N)), np.zeros((1, N)), standard.p_nominal)[2]
    LOG = np.asarray(LOG)
    P_ref = LOG[0]
    P_c = P_ref - ref[1]                     # the angle PI's own output (deviation + constant)
    u = P_ref - ref[1] + d                   # what enters the pressure loop, minus the constant f(θ_ref)
    keep = t >= t[-1] - 3.0 / fc             # last three periods
    X = np.column_stack([np.sin(2 * np.pi * fc * t), np.cos(2 * np.pi * fc * t), np.ones_like(t), t])[keep]
    cp = np.linalg.lstsq(X, P_c[keep], rcond=None)[0]
    cu = np.linalg.lstsq(X, u[keep], rcond=None)[0]
    Pc_hat = cp[0] + 1j * cp[1]
    u_hat = cu[0] + 1j * cu[1]
    L = -Pc_hat / u_hat
    assert abs(L) == pytest.approx(1.0, abs=0.03)
    phase = math.degrees(np.angle(L))
    assert (phase + 180.0) == pytest.approx(pm, abs=2.0)


def test_schedule_when_one_pair_cannot_meet_the_specs(standard):
    """With a much tighter phase-margin spec over a wide θ range, ``always`` builds a θ schedule whose
    gains differ with θ and meet the spec at each θ's own plants.

    Check: consistency — a θ schedule meets a tighter spec at each θ.
    """
    robust = RobustSet(theta_deg=(40.0, 80.0), mass_kg=(2.0,), spread=((),))
    res = tune(standard, theta=THETA, mass=2.0, robust=robust, schedule="always", specs=Specs(70.0, 12.0))
    assert res.schedule is not None
    assert len(res.schedule.theta) == 2 and res.schedule.kp[0] != res.schedule.kp[1]
    ctrl = res.controller(standard)
    for th in (40.0, 80.0):
        lp = loops(standard, ctrl, math.radians(th))
        m = lp.margins("angle")
        assert m["phase_margin_deg"] >= 70.0 - 0.5 and m["gain_margin_db"] >= 12.0


def test_freq_response_matches_python_control(standard):
    """Source: independent — python-control's frequency response."""
    ctrl = Controller(standard, AngleGains(kp=1e6, ki=2e5), PressureGains(kp=1e-6, ki=1e-7))
    lp = loops(standard, ctrl, THETA)
    f = np.array([0.01, 0.3, 7.0])
    mine = freq_response(lp.angle_loop, f)
    ref = np.asarray(control.frequency_response(lp.angle_loop, 2 * np.pi * f).complex).ravel()
    assert np.allclose(mine, ref, rtol=1e-9)


def test_tune_checks_the_rate_against_the_closed_loop_not_a_stable_fast_pole():
    """10× sharper hinge-friction smoothing (finger.thetadot_s 0.05 → 0.005 rad/s) adds a stable plant pole
    near 640 Hz, above the 500 Hz Nyquist frequency of a 1 kHz controller. The design works on the exact ZOH
    discretisation, so that pole needs no sampling: tune accepts 1 kHz (it refused it before, "below twice
    the plant bandwidth"), and what it designs meets its margins at a crossover far below Nyquist, with the
    closed loop's poles inside the unit circle.
    Check: consistency — tune's rate check agrees with the closed-loop scenes' (the same sampled-loop poles and
    crossovers)."""
    from hydrogrip.controllers.linearize import bandwidth_hz, closed_loop_bandwidth_hz
    from hydrogrip.dynamics.plant import PlantParams

    P = PlantParams().with_overrides({"finger.thetadot_s": 0.005})
    m = PlantModel(Fidelity.named("standard", object="weight-contact"), P)
    assert bandwidth_hz(m, THETA) > 500.0                       # the fast pole is above Nyquist
    res = tune(m, theta=THETA, mass=2.0, robust=RobustSet(theta_deg=(60.0,), mass_kg=(2.0,), spread=((),)),
               verify=False, n_freq=300)
    bw, radius = closed_loop_bandwidth_hz(m, res.controller(m), THETA)
    assert radius < 1.0 and bw < 50.0                           # stable, crossing far below 500 Hz
    assert res.angle.phase_margin_deg >= 60.0 - 0.5 and res.angle.gain_margin_db >= 10.0 - 0.1


def test_tune_text_states_the_nonlinear_dip_beside_the_linear_one_and_the_slow_pole_tau():
    """Issue 26 item 6: where tune reports the linear push dip, the nonlinear dip on the same plant stands beside
    it; the slowest pole's |z| comes with its time constant.
    Source: analytic — a pole at |z| = exp(−T/τ) with T = 1 ms has the time constant τ (14.5 s here)."""
    from hydrogrip.cmd_control import _tune_text

    o = {"angle_deg": 60.0, "mass_kg": 2.0, "fidelity": "standard", "rate_hz": 1000.0, "robust": "default",
         "n_points": 1, "n_skipped": 0, "kp": 1.0, "ki": 1.0, "phase_margin_deg": 60.0, "gain_margin_db": 10.0,
         "spec_phase_margin_deg": 60.0, "spec_gain_margin_db": 10.0, "crossover_hz": 1.0,
         "crossover_range_hz": [1.0, 1.0], "worst_point": "θ=60°", "pressure_kp": 1.0, "pressure_ki": 1.0,
         "pressure_phase_margin_deg": 60.0, "pressure_gain_margin_db": 10.0, "pressure_crossover_hz": 1.0,
         "closed_loop_stable": True, "max_closed_loop_pole_radius": math.exp(-1e-3 / 14.5), "feasible": True,
         "wall_s": 1.0,
         "closed_loop": {"design_point": {"linear_dip_deg": 0.0766, "nonlinear_dip_same_plant_deg": 0.168,
                                          "dip_deg": 0.2245}}}
    text = _tune_text(o)
    line = next(x for x in text.splitlines() if x.startswith("push dip"))
    assert "0.0766 deg linear" in line and "0.168 deg nonlinear on the same plant" in line and "0.2245" in line
    assert "τ 14.5 s" in text
    o["closed_loop"] = {"skipped": "schedule"}
    assert "push dip" not in _tune_text(o)
