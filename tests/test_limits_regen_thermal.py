"""Issue 24, item 5: regeneration is a limit, and the winding temperature is estimated in every scene.

Independent sources: the energy pushed into the supply is integrated here from the CSV's terminal voltage and
current (∫ min(V i, 0) dt, a plain trapezoid on the samples, written in this file); the winding estimate is
checked against the closed-form first-order response of a winding on a housing pinned at ambient (constant
current, copper's R(T)), and against the two-node network's matrix exponential at a constant current.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from hydrogrip.cli import main
from hydrogrip.dynamics.components.dc_motor import MotorParams
from hydrogrip.dynamics.components.motor_thermal import ThermalParams
from hydrogrip.limits_report import REGEN_TOL_J, negative_part_integral, time_to_limit, winding_steady, winding_trace


def _run(capsys, *argv):
    rc = main(["simulate", *argv, "--json", "--quiet"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def _csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    head = rows[0]
    data = np.array([[float(v) for v in r] for r in rows[1:]])
    return {h.split(" [")[0]: data[:, k] for k, h in enumerate(head)}


def test_grasp_regenerates_and_reports_the_energy_of_v_times_i(capsys, tmp_path):
    """grasp under the former stiff law: the fingers close fast from 10° on the ball and the drive brakes the motor — power flows back into the
    supply. The JSON's energy equals ∫ max(−V i, 0) dt of the CSV's voltage and current columns (trapezoid here,
    to 2 % — the report integrates the interpolant exactly across zero crossings), and it is far above the 1 mJ
    tolerance, so "regeneration" is in limits_hit and in the warnings.

    Source: conservation — the electrical power into the drive is V·i; its negative part is energy into the supply.
    """
    out = tmp_path / "grasp.csv"
    # the former default law (17× stiffer: hydrogrip.closed_loop.FIXED_OIL_TUNED) closes fast enough to brake the
    # motor; the shipped noisy-sensor law closes gently and never regenerates (V i > 0 throughout)
    from hydrogrip.closed_loop import FIXED_OIL_TUNED as G
    d = _run(capsys, "grasp", "--out", str(out), "--kp", str(G["kp"]), "--ki", str(G["ki"]),
             "--pressure-kp", str(G["kp_p"]), "--pressure-ki", str(G["ki_p"]), "--component", "sensors=ideal")
    c = _csv(out)
    p = c["motor.voltage"] * c["motor.current"]
    neg = np.minimum(p, 0.0)
    e_test = float(np.sum(0.5 * (neg[1:] + neg[:-1]) * np.diff(c["t"])))
    e = d["regeneration"]["energy_j"]
    assert e == pytest.approx(-e_test, rel=2e-2)
    assert d["regeneration"]["peak_power_w"] == pytest.approx(float(-np.min(p)), rel=1e-6)
    assert e > 10 * REGEN_TOL_J
    assert "regeneration" in d["limits_hit"]
    assert any("into the supply" in w for w in d["warnings"])


def test_a_hold_does_not_regenerate(capsys):
    """payload-hold: the motor drives the pump against the pressure all along (V i > 0 at every sample), so the
    energy into the supply is zero and the verdict says so — the check can fail the other way.

    Source: analytic — at a hold the drive supplies the leakage make-up and friction, V i > 0.
    """
    d = _run(capsys, "payload-hold")
    assert d["regeneration"]["energy_j"] == 0.0
    assert "regeneration" not in d["limits_hit"]
    assert not any("into the supply" in w for w in d["warnings"])


def test_negative_part_integral_against_hand_values():
    """Source: analytic — a linear interpolant's negative part: triangles at the crossings, trapezoids elsewhere."""
    t = [0.0, 1.0, 2.0, 4.0]
    f = [1.0, -1.0, -3.0, 1.0]       # crossing at 0.5 s (area 0.25), trapezoid 2, crossing at 3.5 s (area 2.25)
    assert negative_part_integral(t, f) == pytest.approx(0.25 + 2.0 + 0.5 * 3.0 * 1.5, rel=1e-12)
    assert negative_part_integral(t, [1.0, 2.0, 0.0, 5.0]) == 0.0


def _first_order(t, i, m, th):
    """Winding on a housing held at ambient, constant current i, R = R0 (1 + α (T − T_ref)):
    C_w dT/dt = R0 (1 + α (T − T_ref)) i² − (T − T_a)/R1, whose solution is T∞ + (T_a − T∞) exp(−t/τ) with
    1/τ = (1/R1 − α R0 i²)/C_w and T∞ = (T_a/R1 + R0 i² (1 − α T_ref)) / (1/R1 − α R0 i²)."""
    R1, Cw = th.R_th_wh, th.tau_w / th.R_th_wh
    g = 1.0 / R1 - m.alpha_cu * m.R * i * i
    T_inf = (th.T_amb / R1 + m.R * i * i * (1.0 - m.alpha_cu * m.T_ref)) / g
    tau = Cw / g
    return T_inf + (th.T_amb - T_inf) * np.exp(-np.asarray(t) / tau), T_inf, tau


def test_winding_estimate_matches_the_first_order_closed_form():
    """6 A for 120 s with the housing pinned at ambient (R_th_ha = 2e-3 K/W, so C_h = τ_h/R_th_ha ≈ 6e4 J/K
    and the housing rises < 0.05 K): the estimate follows the first-order closed form to 0.05 K, passes 125 °C when
    the closed form does (t* = τ ln((T∞ − T_a)/(T∞ − T_max)), to 0.5 s), and its steady state is T∞ (within the housing's 0.2 K rise).

    Source: analytic — first-order response of a winding with copper's linear R(T) at a constant current.
    """
    m = MotorParams()
    th = ThermalParams(R_th_ha=2e-3)
    i = 6.0
    t = np.linspace(0.0, 120.0, 12001)
    Tw, Th = winding_trace(t, np.full(t.size, i), m, th)
    ref, T_inf, tau = _first_order(t, i, m, th)
    assert np.max(np.abs(Th - th.T_amb)) < 0.05
    assert np.max(np.abs(Tw - ref)) < 0.05
    # the steady state of the two-node network: the first-order one with R_th = R_th_wh + R_th_ha
    Rth, k = th.R_th_wh + th.R_th_ha, m.R * i * i
    assert winding_steady(i, m, th) == pytest.approx((th.T_amb + k * Rth * (1 - m.alpha_cu * m.T_ref))
                                                     / (1 - m.alpha_cu * k * Rth), rel=1e-12)
    assert winding_steady(i, m, th) == pytest.approx(T_inf, abs=0.5)
    t_star = tau * math.log((T_inf - th.T_amb) / (T_inf - th.T_w_max))
    assert t_star < 120.0 and Tw[-1] > th.T_w_max                     # the estimate passes the limit …
    assert time_to_limit((th.T_amb, th.T_amb), i, m, th) == pytest.approx(t_star, abs=0.5)
    k = int(np.argmax(Tw > th.T_w_max))
    assert t[k] == pytest.approx(t_star, abs=0.5)                      # … when the closed form does
    # below the current whose steady state is the limit, it never passes
    assert time_to_limit((th.T_amb, th.T_amb), 2.0, m, th) is None


def _two_node_constant(t, i, m, th):
    from scipy.linalg import expm

    R1, R2 = th.R_th_wh, th.R_th_ha
    Cw, Ch, Ta = th.tau_w / R1, th.tau_h / R2, th.T_amb
    k = m.R * i * i
    M = np.zeros((3, 3))
    M[:2, :2] = [[(k * m.alpha_cu - 1 / R1) / Cw, 1 / (R1 * Cw)], [1 / (R1 * Ch), -(1 / R1 + 1 / R2) / Ch]]
    M[:2, 2] = [k * (1 - m.alpha_cu * m.T_ref) / Cw, Ta / (R2 * Ch)]
    return (expm(M * t) @ np.array([Ta, Ta, 1.0]))[:2]


@pytest.mark.parametrize("t_amb_c, hit", [(124.8, True), (124.0, False)])
def test_a_scene_without_the_thermal_level_reports_its_winding(capsys, t_amb_c, hit):
    """payload-hold (thermal=off) at a hot ambient: the 5 s hold at its constant current warms the winding by the
    two-node network's matrix exponential (to 1 mK); from 124.8 °C it passes 125 °C ("winding temperature" hit, a
    warning), from 124.0 °C it does not, but holding on would (the warning gives the time, checked against the
    matrix exponential's own crossing).

    Source: analytic — the two-node network is linear at a constant current (copper's R(T)): one matrix exponential.
    """
    T_amb = t_amb_c + 273.15
    d = _run(capsys, "payload-hold", "--set", f"thermal.T_amb={T_amb}")
    w = d["winding"]
    assert w["source"].startswith("estimate")
    m, th = MotorParams(), ThermalParams(T_amb=T_amb)
    i = w["final_current_a"]
    assert d["peak"]["current_a"] == pytest.approx(i, rel=1e-9)             # a constant-current hold
    Tw5 = _two_node_constant(d["t_end_s"], i, m, th)[0]
    assert w["peak_c"] == pytest.approx(Tw5 - 273.15, abs=1e-3)
    assert ("winding temperature" in d["limits_hit"]) is hit
    assert (w["peak_c"] > 125.0) is hit
    if hit:
        assert any("passes its 125 degC limit" in x for x in d["warnings"])
    else:
        from scipy.optimize import brentq

        t_cross = brentq(lambda s: _two_node_constant(s, i, m, th)[0] - th.T_w_max, d["t_end_s"], 1e4)
        assert w["time_to_limit_s"] == pytest.approx(t_cross - d["t_end_s"], abs=0.05)
        assert any("would pass its 125 degC limit" in x for x in d["warnings"])
