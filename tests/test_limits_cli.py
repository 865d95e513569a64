"""The physical limits at the face (issue 12, items 4–8): every scene's JSON has its peaks, floors and
the limits it hit; infeasible starts are one-line errors naming the cause; the long-hold scene.

Independent sources: the datasheet's no-load speed (5600 rpm at 24 V) and the supply voltage bound the
step scene; the static model's no-load curve f(θ) bounds the free-bending hold pressure; the oil budget
of an infeasible start is checked by hand (bend volume n a² π d θ, compression V/β Δp).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrogrip.cli import main

PEAK = {"motor_voltage_v", "omega_rpm", "current_a", "dp_mpa"}
MIN = {"p_high_abs_mpa", "p_low_abs_mpa", "reservoir_cm3"}


def _json(capsys, *argv):
    import json

    rc = main(["simulate", *argv, "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def test_step_scene_stays_within_the_supply_and_says_so(capsys):
    """The step the issue measured (30° → 60°, the paper's law, no prefilter): the drive reaches its 24 V supply
    (within 0.1 V: the soft clip's rounding is 0.05 V; measured 23.994 V), 'voltage' hit, and the speed stays
    below the back-EMF bound V_supply/K_e (5673 rpm) and the datasheet's 5600 rpm no-load speed (measured
    5508 rpm; before the drive limit it reached 5863 rpm, ≈ 26 V). The soft clip guarantees ≤ 24 V, so that
    is not asserted; reaching the supply is. The shipped step (60° → 75°, prefiltered, load feedforward)
    stays far from the limit and is checked elsewhere.

    Source: analytic — at the supply the speed is bounded by ω ≤ V_supply/K_e (K_e = K_t in SI).
    """
    from hydrogrip.dynamics.components.dc_motor import MotorParams

    M = MotorParams()
    d = _json(capsys, "step", "--theta-start-deg", "30", "--theta-ref-deg", "60", "--ref-tau-s", "0",
              "--load-ff", "0", "--speed-feedback-nms-per-rad", "0", "--kp", "1.57e6", "--ki", "2.21e5")
    assert PEAK <= set(d["peak"]) and MIN <= set(d["min"])
    assert d["peak"]["motor_voltage_v"] >= M.V_supply - 0.1            # the supply limit is reached
    assert d["peak"]["omega_rpm"] <= M.V_supply / M.K_t * 60.0 / (2.0 * math.pi)
    assert d["peak"]["omega_rpm"] < 5600.0
    assert "voltage" in d["limits_hit"]
    assert d["min"]["p_high_abs_mpa"] > 0.0


def test_payload_hold_reports_no_limits_and_absolute_pressures(capsys):
    """The default hold hits no limit; the floors are the absolute pressures of the final state.

    Check: consistency — the JSON blocks against the run's own final values.
    """
    d = _json(capsys, "payload-hold")
    assert d["limits_hit"] == []
    # no thermal level in this rung: the winding is estimated after the run (tests/test_limits_regen_thermal.py)
    assert d["winding"]["source"].startswith("estimate") and 25.0 < d["peak"]["winding_c"] < 26.0
    p_atm = 0.101325
    assert d["min"]["p_high_abs_mpa"] == pytest.approx(d["final"]["p_high_mpa"] + p_atm, rel=1e-6)
    assert d["min"]["p_low_abs_mpa"] == pytest.approx(d["final"]["p_low_mpa"] + p_atm, rel=1e-6)
    assert d["peak"]["dp_mpa"] == pytest.approx(d["metrics"]["dp_peak_mpa"], rel=1e-12)


@pytest.mark.parametrize("argv, names", [
    (["disturbance", "--set", "oil.alpha0=0.3"], "oil.alpha0"),
    (["disturbance", "--set", "oil.alpha0=0.5"], "oil.alpha0"),
    (["disturbance", "--component", "oil=constant-bulk", "--set", "oil.beta=1e6"], "oil.beta"),
    (["disturbance", "--set", "gripper.n=64"], "gripper.n"),
])
def test_infeasible_starts_are_one_line_errors_naming_the_cause(capsys, argv, names):
    """The issue's infeasible starts: one line, exit 2, the cause named, never a LinAlgError.

    Check: interface — one line, exit 2, the cause named.
    """
    rc = main(["simulate", *argv, "--quiet"])
    out, err = capsys.readouterr()
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err and "LinAlgError" not in err
    assert "infeasible start" in err and names in err
    assert "lower the command" not in err                    # the command is not the cause


def test_infeasible_start_budget_by_hand(capsys):
    """β = 1e6 Pa at 60°: the high side's ~60 cm³ compress by V/β · p ≈ 60 cm³ at ~1 MPa — more than the
    17.8 cm³ reservoir; the message's bend volume is n a² π d θ.

    Source: analytic — the bend volume n a² π d θ.
    """
    main(["simulate", "disturbance", "--component", "oil=constant-bulk", "--set", "oil.beta=1e6", "--quiet"])
    err = capsys.readouterr().err
    bend = 4 * 0.005 ** 2 * math.pi * 0.015 * math.radians(60.0) * 1e6
    assert f"bending takes {bend:.3g} cm3" in err


def _two_node_winding(t, segments, motor, thermal):
    """T_w(t) [K] of the two-node network from ambient under piecewise-constant current ``[(t0, i), ...]``:
    with copper's R(T) the network is linear at a constant current, so each piece is one matrix exponential."""
    from scipy.linalg import expm

    R1, R2 = thermal.R_th_wh, thermal.R_th_ha
    Cw, Ch, Ta = thermal.tau_w / R1, thermal.tau_h / R2, thermal.T_amb
    T, now = np.array([Ta, Ta]), 0.0
    for (t0, i), t1 in zip(segments, [s[0] for s in segments[1:]] + [np.inf]):
        dt = min(t, t1) - now
        if dt <= 0:
            break
        k = motor.R * i * i
        M = np.zeros((3, 3))
        M[:2, :2] = [[(k * motor.alpha_cu - 1 / R1) / Cw, 1 / (R1 * Cw)], [1 / (R1 * Ch), -(1 / R1 + 1 / R2) / Ch]]
        M[:2, 2] = [k * (1 - motor.alpha_cu * motor.T_ref) / Cw, Ta / (R2 * Ch)]
        T = (expm(M * dt) @ np.array([T[0], T[1], 1.0]))[:2]
        now += dt
    return T


def test_long_hold_body_reaches_the_papers_pressure_and_heats_as_the_network_says():
    """long-hold with the ball body, 20 s (the 600 s run is the CLI's): the 20 kg ball squeezed on its
    support, then carried by the pads' friction at 3.5 MPa; the fingers stay at θ_hold.

    Source: paper — at t = 0 (ball on the support) Δp is the paper's balance P(θ, 0, F_x) with the pad's
    squeeze, and after the release P(θ, m, F_x) with the weight on the tips (eq. 25, contact point s).
    Source: analytic — the winding temperature equals the two-node network's matrix-exponential solution
    under the run's piecewise-constant current (linear at constant current with copper's R(T)), and the
    model's thermal derivatives vanish at the closed-form steady state T_w = T_amb + R(T_w) i² (R_th1 + R_th2)
    found here by fixed-point iteration.
    """
    from hydrogrip import scenes
    from hydrogrip.dynamics.static_model import StaticModel

    sr = scenes.run("long-hold", t_end=20.0)
    m, res, model = sr.metrics, sr.result, sr.model
    P = model.params
    assert m["dp_target_reached"] and m["held"]
    assert m["dp_hold"] == pytest.approx(3.5e6, rel=1e-6)
    assert abs(m["theta_release_shift"]) < math.radians(0.1)
    assert m["hold_current_a"] > m["continuous_current_a"]        # 3.5 MPa needs more than the 3.29 A rating
    th, dp = res.output("theta"), res.output("dp")
    for k, mass in ((0, 0.0), (-1, float(P.object.m))):           # support carries the ball / friction does
        s = float(res.output("contact.s")[k])
        S = StaticModel.shared(P.gripper.replace(contact_fraction=s), P.w)
        p_paper = float(np.ravel(S.pressure(float(th[k]), mass, float(res.output("contact.F_x")[k])))[0])
        assert dp[k] == pytest.approx(p_paper, rel=2e-3), (k, dp[k], p_paper)
    seg = [(0.0, m["squeeze_current_a"]), (m["support_off"], m["hold_current_a"])]
    Tw = res.output("motor.winding_temp")
    for k in (len(res.t) // 4, len(res.t) // 2, -1):
        assert Tw[k] == pytest.approx(_two_node_winding(float(res.t[k]), seg, P.motor, P.thermal)[0], abs=2e-3)
    i = m["hold_current_a"]
    T = P.thermal.T_amb
    for _ in range(200):
        T = P.thermal.T_amb + P.motor.R * (1 + P.motor.alpha_cu * (T - P.motor.T_ref)) * i * i * (
            P.thermal.R_th_wh + P.thermal.R_th_ha)
    assert m["winding_steady_c"] == pytest.approx(T - 273.15, abs=1e-9)
    P_cu = P.motor.R * (1 + P.motor.alpha_cu * (T - P.motor.T_ref)) * i * i
    x = res.x[-1].copy()
    x[model.index("x", "motor.T_w")], x[model.index("x", "motor.T_h")] = T, P.thermal.T_amb + P_cu * P.thermal.R_th_ha
    xd = model.derivatives(x, res.u[-1])
    assert abs(xd[model.index("x", "motor.T_w")]) < 1e-9 and abs(xd[model.index("x", "motor.T_h")]) < 1e-9


def test_long_hold_weight_contact_says_the_target_is_out_of_reach(capsys):
    """At the weight-contact level the tip's travel turns back at 51.4°, so a 20 kg hold cannot reach 3.5 MPa:
    the scene says so and holds at the largest Δp the object allows, and the winding warms from 25 °C.

    Check: consistency — the scene's verdict against its own hold pressure and peaks.
    """
    d = _json(capsys, "long-hold", "--t-end-s", "5", "--component", "object=weight-contact")
    m = d["metrics"]
    assert d["fidelity"]["thermal"] == "two-node"
    assert 25.0 < d["peak"]["winding_c"] < 125.0
    assert m["dp_target_reached"] is False and m["dp_hold_mpa"] < 3.5
    assert abs(m["theta_creep_deg"]) < 1e-6
