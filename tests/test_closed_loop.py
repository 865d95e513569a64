"""Closed-loop scenes (disturbance, horizontal-disturbance, step) and the tune/sweep/demo commands."""

import json
import math
import os

import numpy as np
import pytest

from hydrogrip import scenes
from hydrogrip.cli import main
from hydrogrip.dynamics.errors import InputError

THETA = math.radians(60.0)


@pytest.fixture(scope="module")
def dist():
    return scenes.run("disturbance")


@pytest.fixture(scope="module")
def dist_wall():
    """The same scene on the weight-contact object (a wall: its steady state under the push is unique; the
    ball body's, stuck by stiction, is one of a range)."""
    return scenes.run("disturbance", overrides={"object": "weight-contact"})


def test_disturbance_pressure_rises_and_angle_recovers(dist, dist_wall):
    """Source: paper — Fig. 13: under the push the pressure rises and the angle returns; during the push Δp equals the
    plant's own steady state at (θ, F_d) (on the weight-contact object), and the ball body is at rest then."""
    r, m = dist.result, dist.metrics
    t, th, dp = r.t, r.output("theta"), r.output("dp")
    a = dist.scene.defaults
    t1, t2 = a["push_start"], a["push_start"] + a["push_duration"]
    before = (t > t1 - 0.2) & (t < t1)
    during = (t > t1 + 0.05) & (t < t2)
    # the push opens the fingers a little and the pressure rises to carry it (paper Fig. 13)
    assert np.mean(dp[during]) > np.mean(dp[before]) + 0.08e6
    # the push is felt, and the default law holds it within issue 13's goal (≤ 0.5°)
    assert 0.01 < m["max_angle_deviation_deg"] <= 0.5
    # during the push the hold is quasi-static: Δp equals the plant's steady state at (θ, F_d)
    k = int(np.searchsorted(t, t2 - 0.01))
    assert abs(r.output("object.velocity")[k]) < 1e-4           # [m/s]: the ball is carried, not sliding
    rw = dist_wall.result
    x, u = dist_wall.model.operating_point(float(rw.output("theta")[k]), F_d=a["push"])
    assert rw.output("dp")[k] == pytest.approx(dist_wall.model.outputs_at(x, u)["dp"], rel=0.02)
    # the angle comes back within 0.5° of θ_ref after the push and stays there
    assert abs(m["final_angle_error_deg"]) < 0.5
    assert math.isfinite(m["recovery_time_s"]) and m["recovery_time_s"] < a["push_duration"] + 1.0
    assert np.all(np.abs(th[t > t1 + m["recovery_time_s"]] - THETA) <= math.radians(0.5) + 1e-12)
    # the pressure limit is never exceeded, neither commanded nor measured
    assert not m["pressure_limit_hit"]
    assert np.max(dist.extra["P_ref"][0]) <= 3.5e6 and m["peak_dp_mpa"] < 3.5
    assert m["min_friction_margin_n"] > 0  # the ball is held throughout
    assert m["theta_ref_deg"] == pytest.approx(60.0)
    for key in ("theta_ref", "P_ref", "F_d"):
        vals, unit = dist.extra[key]
        assert len(vals) == len(t)
    assert np.max(dist.extra["F_d"][0]) == pytest.approx(a["push"])


def test_disturbance_display_metrics_and_defaults():
    """Check: interface — the disturbance scene's defaults and display keys."""
    sc = scenes.get("disturbance")
    for k in ("kp", "ki", "theta_ref", "push", "push_start", "push_duration", "rate_hz"):
        assert k in sc.defaults and k in scenes.ARGS
    assert sc.defaults["theta_ref"] == pytest.approx(THETA)


def test_horizontal_disturbance_needs_n_fingers_and_moves_finger_one():
    """Check: consistency — a sideways push on finger 1 moves finger 1 most (the scene's default fingers are the
    mirror groups 1, {2, 4}, 3)."""
    r = scenes.run("horizontal-disturbance", t_end=2.5)
    assert r.model.fidelity.fingers == "mirror"
    assert scenes.build_model("horizontal-disturbance", "standard").fidelity.fingers == "mirror"  # required
    assert scenes.build_model("horizontal-disturbance", "full").fidelity.fingers == "n-fingers"   # acceptable
    res = r.result
    dev = {j: np.max(np.abs(res.output(f"finger{j}.angle") - THETA)) for j in (1, 2, 3)}
    # the sideways push opens finger 1 most; the mean angle is what the loop holds
    assert dev[1] > 2 * max(dev[2], dev[3])
    assert abs(r.metrics["final_angle_error_deg"]) < 0.5
    assert r.metrics["min_friction_margin_n"] > 0  # the default 2 N push does not make a tip slip
    assert np.max(r.extra["F_h"][0]) == pytest.approx(scenes.get("horizontal-disturbance").defaults["push"])


def test_step_metrics_and_the_reference_prefilter():
    """Check: consistency — the shipped step (60° → 65°, prefilter 0.3 s) rises within the run and ends at the
    reference; the paper's law without the prefilter on the same step overshoots (pump inertia, large signal);
    the prefilter removes most of it."""
    from hydrogrip.closed_loop import PAPER_LAW

    m = scenes.run("step", t_end=3.0).metrics
    assert m["theta_start_deg"] == pytest.approx(60.0) and m["theta_ref_deg"] == pytest.approx(65.0)
    assert 0 < m["rise_time_s"] < 3.0 - scenes.get("step").defaults["t_step"]
    assert m["peak_dp_mpa"] <= 3.5
    raw = scenes.run("step", t_end=3.0, ref_tau=0.0, **PAPER_LAW).metrics
    assert raw["overshoot_pct"] > 20
    shaped = scenes.run("step", t_end=3.0, ref_tau=0.5, **PAPER_LAW).metrics
    assert shaped["overshoot_pct"] < 5.0
    assert shaped["peak_dp_mpa"] < raw["peak_dp_mpa"]


def test_bad_inputs_are_clear_errors():
    """Check: interface — bad closed-loop inputs are clear errors."""
    with pytest.raises(InputError, match="unreachable"):
        scenes.run("disturbance", theta_ref=math.radians(60.0), p_limit=0.5e6, t_end=0.1)
    with pytest.raises(InputError, match="above the 4.0 MPa"):
        scenes.run("disturbance", p_limit=4.5e6, t_end=0.1)
    ok = scenes.run("disturbance", p_limit=4.5e6, allow_above_fem=1.0, t_end=0.1)
    assert ok.metrics["p_limit_mpa"] == pytest.approx(4.5)
    with pytest.raises(InputError, match="kp"):
        scenes.run("disturbance", kp=-1.0, t_end=0.1)
    # the rate check uses the closed loop's bandwidth (≈ 7.5 Hz: its highest crossover), not the plant's
    # fastest pole (45 Hz oil mode)
    with pytest.raises(InputError, match="rate 10 Hz is too slow"):
        scenes.run("disturbance", rate_hz=10.0, t_end=0.1)
    with pytest.warns(RuntimeWarning, match="less than 10x"):
        scenes.run("disturbance", rate_hz=50.0, t_end=0.1)


def test_the_rate_check_kept_on_the_model_still_refuses_and_warns_on_every_run():
    """The rate check's linearisation is kept on the model per controller and θ, so a second run with the same
    model does not redo it: it must still refuse a too-slow rate and warn on a marginal one on every run, and a
    different rate on the same model is checked on its own.

    Check: interface — the kept check gives the same verdict on each repeated run."""
    m = scenes.build_model("disturbance")
    for _ in range(2):
        with pytest.raises(InputError, match="rate 10 Hz is too slow"):
            scenes.run("disturbance", model=m, rate_hz=10.0, t_end=0.1)
        with pytest.warns(RuntimeWarning, match="less than 10x"):
            scenes.run("disturbance", model=m, rate_hz=50.0, t_end=0.1)


# ---------------------------------------------------------------------------------------------
def test_cli_tune_json(capsys, tmp_path):
    """Check: interface — tune --json."""
    rc = main(["tune", "--angle-deg", "60", "--mass-kg", "2", "--robust", "none", "--json", "--plot-dir", str(tmp_path)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    for name in ("bode.png", "nyquist.png", "step.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    for k in ("kp", "ki", "phase_margin_deg", "gain_margin_db", "crossover_hz"):
        assert k in out
    assert out["phase_margin_deg"] >= 60.0 - 1e-6 and out["gain_margin_db"] >= 10.0
    assert out["kp"] > 0 and out["ki"] > 0 and out["closed_loop_stable"]


def test_cli_sweep_writes_table_and_heatmap(tmp_path, capsys):
    """Check: interface — sweep writes its table and heat map."""
    rc = main(["sweep", "--kp", "1e6:3e6:2", "--ki", "2e5", "--scene", "disturbance", "--workers", "1",
               "--t-end-s", "1.2", "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    text = (tmp_path / "sweep.csv").read_text().splitlines()
    assert text[0].startswith("kp [Pa/rad],ki [Pa/(rad.s)],stable,ise [rad2.s]")
    assert len(text) == 3
    assert (tmp_path / "sweep.png").stat().st_size > 1000
    assert "2 runs (2 stable)" in capsys.readouterr().out


def test_cli_errors_exit_2_with_one_line(capsys, tmp_path):
    """Check: interface — CLI errors are one line, exit 2."""
    rc = main(["sweep", "--kp=-1:1e6:2", "--ki", "1", "--out", str(tmp_path / "unused-sweep")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "K_P of the angle controller = -1 Pa/rad is outside its valid range [0, 1e+10] Pa/rad" in err
    rc = main(["tune", "--rate-hz", "0.5", "--robust", "none"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--rate-hz" in err and "[1, 1e+06] Hz" in err


def test_cli_demo(tmp_path, capsys):
    """Check: interface — demo writes its plot and CSV."""
    rc = main(["demo", "--no-tune", "--out", str(tmp_path), "--json"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    m = out["metrics"]
    assert abs(m["final_angle_error_deg"]) < 0.5 and m["peak_dp_mpa"] > m["dp_before_push_mpa"]
    assert os.path.getsize(out["plot"]) > 1000
    header = open(out["csv"]).readline()
    assert "ctrl.theta_ref [deg]" in header and "ctrl.P_ref [MPa]" in header and "F_d [N]" in header


def test_scene_defaults_are_what_tune_chooses():
    """The closed-loop scenes' default gains are the tuner's design at (60°, 2 kg) for the noisy sensors over the
    default robustness set (``--component sensors=noisy``: oil temperature and sensor lag in the set, the 10 %
    current-noise spec; rounded to 3 digits), and that design meets the specs at every plant of the set
    (python-control at every point).

    Check: consistency — the scenes' default gains are the tuner's design; the specs are issue 26's."""
    from hydrogrip.closed_loop import TUNED
    from hydrogrip.cmd_control import run_tune

    _, res = run_tune(60.0, 2.0, overrides={"sensors": "noisy"})
    s = res.summary()
    assert s["feasible"] and s["closed_loop_stable"] and s["n_points"] >= 330
    assert s["n_checked_python_control"] == s["n_points"]
    assert s["phase_margin_deg"] >= 60.0 and s["gain_margin_db"] >= 10.0
    assert s["pressure_phase_margin_deg"] >= 45.0 and s["pressure_gain_margin_db"] >= 6.0
    assert s["linear_current_noise_pct_worst"] <= 10.0
    for key, val in (("kp", s["kp"]), ("ki", s["ki"]), ("kp_p", s["pressure_kp"]), ("ki_p", s["pressure_ki"])):
        assert TUNED[key] == pytest.approx(val, rel=5e-3)
