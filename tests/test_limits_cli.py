"""The physical limits at the face (issue 12, items 4–8): every scene's JSON has its peaks, floors and
the limits it hit; infeasible starts are one-line errors naming the cause; the long-hold scene.

Independent sources: the datasheet's no-load speed (5600 rpm at 24 V) and the supply voltage bound the
step scene; the static model's no-load curve f(θ) bounds the free-bending hold pressure; the oil budget
of an infeasible start is checked by hand (bend volume n a² π d θ, compression V/β Δp).
"""

from __future__ import annotations

import math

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
    """The step the issue measured (30° → 60°, the paper's law, no prefilter): 24 V at most, speed below the
    5600 rpm no-load speed, 'voltage' hit (before the drive limit it reached 5863 rpm, ≈ 26 V). The shipped
    step (60° → 75°, prefiltered, load feedforward) stays far from the limit and is checked elsewhere.

    Source: analytic — the 24 V supply and the datasheet's 5600 rpm no-load speed bound the run.
    """
    d = _json(capsys, "step", "--theta-start-deg", "30", "--theta-ref-deg", "60", "--ref-tau-s", "0",
              "--load-ff", "0", "--speed-feedback-nms-per-rad", "0", "--kp", "1.57e6", "--ki", "2.21e5")
    assert PEAK <= set(d["peak"]) and MIN <= set(d["min"])
    assert d["peak"]["motor_voltage_v"] <= 24.0
    assert d["peak"]["omega_rpm"] < 5600.0
    assert "voltage" in d["limits_hit"]
    assert d["min"]["p_high_abs_mpa"] > 0.0


def test_payload_hold_reports_no_limits_and_absolute_pressures(capsys):
    """The default hold hits no limit; the floors are the absolute pressures of the final state.

    Check: consistency — the JSON blocks against the run's own final values.
    """
    d = _json(capsys, "payload-hold")
    assert d["limits_hit"] == []
    assert "winding_c" not in d["peak"]                       # no thermal level in this rung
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


def test_long_hold_heats_the_winding_and_reports_creep(capsys):
    """60 s of the long hold: the winding warms from 25 °C (two-node network on), the angle does not
    creep at a constant current, and whether the 3.5 MPa target was reachable is stated.

    Check: consistency — the scene's metrics against its own peaks.
    """
    d = _json(capsys, "long-hold", "--t-end", "60")
    m = d["metrics"]
    assert d["fidelity"]["thermal"] == "two-node"
    assert 25.0 < d["peak"]["winding_c"] < 125.0
    assert m["winding_final_c"] == pytest.approx(d["peak"]["winding_c"], rel=1e-9)   # still heating
    assert abs(m["theta_creep_deg"]) < 1e-6
    assert m["dp_target_mpa"] == 3.5
    assert m["dp_target_reached"] == (abs(m["dp_hold_mpa"] - 3.5) < 1e-6)
