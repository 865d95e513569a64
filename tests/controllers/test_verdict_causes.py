"""The closed-loop verdict follows its numbers: ``ok`` only when every bound the JSON names beside it holds
(:func:`hydrogrip.controllers.metrics.response_metrics`), otherwise it names the cause — slip (a negative
friction margin, or the body sliding more than 0.5 mm along the pads), drop, limit, limit cycle, unstable —
with the number and its bound. Cases that must fail, on hand-made signals and on the shipped ``step``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hydrogrip.controllers.metrics import SLIP_LIMIT_M, response_metrics

T = np.linspace(0.0, 10.0, 1001)
REF = np.full_like(T, 1.0)
DP = np.full_like(T, 1e6)
MARGIN = np.full_like(T, 2.0)


def _m(theta=REF, dp=DP, margin=MARGIN, **kw):
    return response_metrics(T, theta, REF, dp, dp, margin, 1.0, 3.5e6, **kw)


def test_a_quiet_held_run_is_ok_with_its_bounds_named():
    """Check: interface — a run inside every bound is ok, and the JSON names the bounds it read."""
    m = _m(slip_distance=0.1e-3)
    assert m["verdict"] == "ok" and m["stable"] and m["held"] and m["verdict_causes"] == []
    assert m["verdict_tolerances"] == {"oscillation_deg_peak_to_peak": pytest.approx(0.1), "friction_margin_min_n": 0.0,
                                       "slip_max_mm": pytest.approx(0.5), "limit_slack": 0.01}
    assert m["slip_mm"] == pytest.approx(0.1)


@pytest.mark.parametrize("slid_mm, ok", [(0.49, True), (0.51, False), (7.7, False)])
def test_a_body_that_slides_more_than_the_bound_is_not_ok(slid_mm, ok):
    """A run otherwise quiet whose object slid ``slid_mm`` along the pads: ok below 0.5 mm, not held and the
    cause "slip" with the distance and the bound above it (the shipped step slides 7.7 mm).

    Check: interface — the slide bound of the verdict on hand-made numbers."""
    m = _m(slip_distance=slid_mm * 1e-3)
    assert m["held"] is ok and m["stable"] is ok and (m["verdict"] == "ok") is ok
    if not ok:
        assert m["verdict_causes"] == ["slip"]
        assert f"slid {slid_mm:.3g} mm" in m["verdict"] and "bound 0.5 mm" in m["verdict"]
    assert SLIP_LIMIT_M == 0.5e-3


def test_a_negative_margin_a_drop_and_a_limit_are_named():
    """Check: interface — each cause is named with its number: slip (margin < 0 N), drop (time), limit (Δp)."""
    margin = MARGIN.copy()
    margin[300] = -0.3
    dp = DP.copy()
    dp[500] = 3.7e6
    m = _m(dp=dp, margin=margin, slip_distance=0.2e-3, dropped_at=4.25)
    assert not m["stable"] and not m["held"] and not m["within_limits"]
    assert m["verdict_causes"] == ["slip", "drop", "limit"]
    assert "friction margin -0.3 N at t = 3 s" in m["verdict"]
    assert "drop: the object left the fingers at t = 4.25 s" in m["verdict"]
    assert "limit: pressure 3.7 MPa above the 3.5 MPa limit at t = 5 s" in m["verdict"]


def test_a_sustained_oscillation_is_a_limit_cycle_and_a_growing_one_unstable():
    """θ swinging 0.6° peak-to-peak to the end (bound 0.1°) is a limit cycle; one that grows e-fold per 2 s over
    the tail is unstable; one that dies out (e-fold decay per 0.2 s) is settled.

    Check: interface — the oscillation causes of the verdict on hand-made signals."""
    cyc = _m(theta=REF + math.radians(0.3) * np.sin(2 * np.pi * 2.0 * T))
    assert not cyc["settled"] and cyc["verdict_causes"] == ["limit cycle"]
    # 0.617: the residual about the tail's straight-line fit (the fit takes a small slope out of the sine)
    assert cyc["oscillation_deg_peak_to_peak"] == pytest.approx(0.6, rel=5e-2)
    grow = _m(theta=REF + math.radians(0.01) * np.exp(T / 2.0) * np.sin(2 * np.pi * 2.0 * T))
    assert not grow["settled"] and grow["verdict_causes"] == ["unstable"] and "growing" in grow["verdict"]
    dying = _m(theta=REF + math.radians(5.0) * np.exp(-(T - 7.5).clip(0) / 0.2) * np.sin(2 * np.pi * 2.0 * T) * (T > 7.5))
    assert dying["settled"]


def test_a_step_is_not_ok_while_the_ball_slides(capsys):
    """``simulate step --theta-ref-deg 75`` (the former shipped step, its 5 s horizon: at 2 s the softer default law
    is still closing, which the verdict would read as a swing): the ball as a body slides along the
    pads while the fingers close from 60° to 75° (past ≈ 68° the pads' tangential load is on the friction cone);
    the JSON's verdict is not ok, names "slip" with the distance, and the distance it reads is the object block's
    own slip_mm above the 0.5 mm bound it names.

    Check: consistency — the scene's verdict against the body's own slide distance beside it."""
    from hydrogrip.cli import main

    capsys.readouterr()
    assert main(["simulate", "step", "--theta-ref-deg", "75", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    m = d["metrics"]
    assert d["object"]["slip_mm"] == pytest.approx(m["slip_mm"]) and m["slip_mm"] > m["verdict_tolerances"]["slip_max_mm"]
    assert m["verdict"] != "ok" and m["verdict_causes"] == ["slip"] and not m["held"] and not m["stable"]
    assert m["overshoot_pct"] <= 5.0 and m["within_limits"]   # the other targets hold: slip is the cause


def test_tune_feasible_reads_the_margins_printed_beside_it():
    """``tune``'s ``feasible`` is the printed margins against the printed specs: a design whose reported
    (verified) phase margin falls below the spec, or whose pressure loop's gain margin does, is not feasible,
    whatever the fast search's own flag said.

    Check: interface — the tuner's verdict on its own printed numbers."""
    import copy

    from hydrogrip.controllers.tuning import RobustSet, tune
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    model = PlantModel(Fidelity.named("standard", {"object": "weight-contact"}))
    res = tune(model, math.radians(60.0), 2.0, robust=RobustSet(theta_deg=(60.0,), mass_kg=(2.0,), spread=((),)))
    s = res.summary()
    assert s["feasible"] and s["phase_margin_deg"] >= s["spec_phase_margin_deg"]
    for key, spec in (("phase_margin_deg", "spec_phase_margin_deg"), ("pressure_gain_margin_db", "spec_gain_margin_db")):
        bad = copy.copy(res)
        bad.verified = dict(res.verified or {}, **{key: s[spec] - 0.5})
        assert bad.angle.feasible and bad.pressure.feasible     # the search's own flags still say yes
        b = bad.summary()
        assert b[key] == s[spec] - 0.5 and b["feasible"] is False
