"""``hydrogrip simulate``: JSON fields and units checked against physics, CSV units, ``--set``, errors.

The physics: payload-hold ends where it starts, so its Δp is the paper's P(θ, m, F_x); the pump
turns only to replace the leakage, ω = K_l Δp/D_r, so doubling ``pump.K_leak`` doubles the hold speed
at the same Δp; with an ideal motor the current balances the pump torque exactly,
K_t i = D_r Δp + b_p ω + (T_c + C_f D_r |Δp|) tanh(ω/ω_s); a bigger tube or a lighter object needs
less pressure.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hydrogrip import scenes
from hydrogrip.cli import main
from hydrogrip.dynamics.plant import PlantParams

RPM = 60.0 / (2.0 * math.pi)


def run_cli(capsys, *argv):
    rc = main(["simulate", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def run_json(capsys, *argv) -> dict:
    rc, out, err = run_cli(capsys, *argv, "--json", "--quiet")
    assert rc == 0, err
    assert out.count("\n") == 1  # ONE object on one line
    return json.loads(out)


@pytest.fixture(scope="module")
def hold_json():
    """payload-hold at both rungs through the CLI (module-scoped: run once)."""
    import contextlib
    import io

    out = {}
    for rung in ("minimal", "standard"):
        buf = io.StringIO()  # capsys is function-scoped
        with contextlib.redirect_stdout(buf):
            rc = main(["simulate", "payload-hold", "--fidelity", rung, "--component", "object=weight-contact",  # the wall
                       "--rtol", "1e-8", "--json", "--quiet"])
        assert rc == 0
        out[rung] = json.loads(buf.getvalue())
    return out


def test_json_fields_and_units(hold_json):
    """Check: interface — simulate --json fields and units."""
    for rung, n in (("minimal", 3), ("standard", 6)):
        d = hold_json[rung]
        assert d["scene"] == "payload-hold" and d["n_states"] == n
        assert d["fidelity"]["object"] == "weight-contact"
        assert d["fidelity"]["fingers"] == ("quasi-static" if rung == "minimal" else "lumped")
        assert d["solver"] == "cvodes" and d["rtol"] == 1e-8
        for k in ("wall_s", "wall_setup_s", "wall_solve_s"):
            assert d[k] >= 0.0
        assert d["wall_s"] >= d["wall_solve_s"]
        assert d["stats"]["steps"] > 0 and d["stats"]["rhs"] >= d["stats"]["steps"]
        f = d["final"]
        assert set(f) == {"theta_deg", "dp_mpa", "p_high_mpa", "p_low_mpa", "omega_rpm", "current_a", "slip_margin_n"}
        assert f["dp_mpa"] == pytest.approx(f["p_high_mpa"] - f["p_low_mpa"], rel=1e-12)
        # units in the keys: θ in degrees (46°, not 0.80 rad), pressures in MPa (not Pa)
        assert f["theta_deg"] == pytest.approx(46.0, abs=1e-9)
        assert 0.5 < f["dp_mpa"] < 1.0
        m = d["metrics"]
        assert m["theta_final_deg"] == pytest.approx(f["theta_deg"], abs=1e-12)
        assert m["dp_final_mpa"] == pytest.approx(f["dp_mpa"], rel=1e-14)
        assert m["min_slip_margin_n"] > 0 and m["slipping"] is None and m["mass_kg"] == 2.0


@pytest.mark.parametrize("rung,bound", [("minimal", 1e-9), ("standard", 1e-3)])
def test_hold_dp_equals_static_model(hold_json, rung, bound):
    """Check: consistency — the held Δp equals the project's static balance, eq. (25)."""
    d = hold_json[rung]
    m = d["metrics"]
    assert m["theta_drift_deg"] < 1e-7  # stays at its operating point
    S = scenes.static_model_for(scenes.build_model("payload-hold", rung, {"object": "weight-contact"}))
    P = float(np.asarray(S.pressure(math.radians(d["final"]["theta_deg"]), 2.0, m["contact_force_n"])).ravel()[0])
    assert abs(d["final"]["dp_mpa"] * 1e6 - P) <= bound * P


def test_hold_current_balances_the_pump_torque(hold_json):
    """Ideal motor (minimal): K_t i = D_r Δp + b_p ω + (T_c + C_f D_r |Δp|_s) tanh(ω/ω_s), with the
    model's smooth |Δp|_s = √(Δp² + dp_s²) − dp_s.

    Check: consistency — K_t i = D Δp + friction, the documented torque balance re-typed."""
    f = hold_json["minimal"]["final"]
    P = PlantParams()
    pp, K_t = P.pump, P.motor.K_t
    dp, w = f["dp_mpa"] * 1e6, f["omega_rpm"] / RPM
    abs_dp = math.sqrt(dp * dp + pp.dp_s ** 2) - pp.dp_s
    tau = pp.D_r * dp + pp.b_p * w + (pp.T_c + pp.C_f * pp.D_r * abs_dp) * math.tanh(w / pp.omega_s)
    assert f["current_a"] == pytest.approx(tau / K_t, rel=1e-9)


def test_set_leakage_raises_the_hold_speed(capsys, hold_json):
    """ω = K_l Δp / D_r at rest: 2× K_leak → 2× speed at the same Δp (the statics do not change).

    Source: analytic — ω = K_l Δp/D at rest: doubling K_leak doubles the hold speed.
    """
    base = hold_json["minimal"]["final"]
    k0 = PlantParams().pump.K_leak
    d = run_json(capsys, "payload-hold", "--fidelity", "minimal", "--component", "object=weight-contact", "--rtol",
                 "1e-8", "--t-end-s", "0.5", "--set", f"pump.K_leak={2 * k0!r}")
    f = d["final"]
    assert f["dp_mpa"] == pytest.approx(base["dp_mpa"], rel=1e-12)
    assert f["omega_rpm"] == pytest.approx(2.0 * base["omega_rpm"], rel=1e-9)
    assert f["current_a"] > base["current_a"]  # faster pump: more friction torque


def test_set_with_unit_and_mass_flag(capsys, hold_json):
    """Check: interface — --set with units and --mass-kg."""
    base = hold_json["minimal"]["final"]
    # a bigger tube (a = 5.5 mm instead of 5 mm) needs less pressure for the same moment
    d = run_json(capsys, "payload-hold", "--fidelity", "minimal", "--t-end-s", "0.2", "--set", "gripper.a=5.5mm")
    assert d["final"]["dp_mpa"] < base["dp_mpa"]
    # a heavier object at the same bend and squeeze: Δp rises (load term −F_y J_y·w)
    d = run_json(capsys, "payload-hold", "--fidelity", "minimal", "--t-end-s", "0.2", "--mass-kg", "3")
    assert d["metrics"]["mass_kg"] == 3.0 and d["final"]["dp_mpa"] > base["dp_mpa"]


def test_params_file_equals_set(capsys, tmp_path):
    """A TOML parameter file with units gives the same run as the same overrides on the command line.

    Check: interface — a TOML file equals the same --set overrides.
    """
    f = tmp_path / "p.toml"
    f.write_text('[pump]\nK_leak = "5e-13"\n[gripper]\na = "5.2 mm"\n')
    a = run_json(capsys, "payload-hold", "--fidelity", "minimal", "--t-end-s", "0.2", "--params", str(f))
    b = run_json(capsys, "payload-hold", "--fidelity", "minimal", "--t-end-s", "0.2",
                 "--set", "pump.K_leak=5e-13", "--set", "gripper.a=5.2mm")
    assert a["final"] == b["final"]
    rc, out, err = run_cli(capsys, "payload-hold", "--mass-kg", "3", "--set", "object.m=4", "--quiet")
    assert rc == 2 and "set the same parameter" in err


def test_csv_headers_carry_units_and_match_json(capsys, tmp_path):
    """Check: interface — CSV headers carry units and match the JSON."""
    path = tmp_path / "fb.csv"
    d = run_json(capsys, "free-bending", "--fidelity", "minimal", "--t-end-s", "1.0", "--dt-out-s", "0.01",
                 "--out", str(path))
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    for h in ("t [s]", "i_cmd [A]", "theta [deg]", "dp [MPa]", "p_high [MPa]", "omega [rpm]", "reservoir.V [cm3]"):
        assert h in head
    data = np.array(rows[1:], dtype=float)
    assert data[-1, head.index("t [s]")] == pytest.approx(1.0)
    assert len(data) == 101  # the 0.01 s grid (the step at 0.1 s lies on it)
    assert data[-1, head.index("dp [MPa]")] == pytest.approx(d["final"]["dp_mpa"], rel=1e-9)
    assert data[-1, head.index("theta [deg]")] == pytest.approx(d["final"]["theta_deg"], rel=1e-9)
    assert data[-1, head.index("i_cmd [A]")] == 1.0
    assert not list(tmp_path.glob(".tmp-*"))


def test_plot_is_written(capsys, tmp_path):
    """Check: interface — the plot is a PNG."""
    path = tmp_path / "hold.png"
    rc, out, err = run_cli(capsys, "payload-hold", "--fidelity", "minimal", "--t-end-s", "0.2", "--plot", str(path))
    assert rc == 0 and f"wrote plot: {path}" in out
    assert path.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("scene", scenes.names())
@pytest.mark.parametrize("rung", ["minimal", "standard"])
def test_every_scene_runs_at_the_requested_rung(capsys, scene, rung):
    """Check: interface — every scene runs at the rung asked for, with its state count."""
    sc = scenes.get(scene)
    # closed-loop scenes: past their disturbance/step at 1 s / 0.5 s
    t_end = 0.2 if sc.run is None else 1.5
    d = run_json(capsys, scene, "--fidelity", rung, "--t-end-s", str(t_end))
    expected = scenes.build_model(sc, rung).n_states
    assert d["n_states"] == expected
    if not sc.requires and sc.object != "body":
        assert expected == {"minimal": 3, "standard": 6}[rung]
    if sc.object == "body" and "fingers" not in sc.requires:  # lumped fingers below full (the ball needs finger
        # inertia), + 4 ball states
        thermal = 2 if sc.requires.get("thermal") == "two-node" else 0   # long-hold: winding and housing
        assert expected == 6 + 4 + thermal + {"minimal": -1, "standard": 0}[rung] and d["object"]["level"] == "body"
    assert d["final"]["theta_deg"] > 0 and math.isfinite(d["final"]["dp_mpa"])
    assert d["t_end_s"] == pytest.approx(t_end)


def test_component_override_and_solver(capsys):
    """Check: interface — --component and --solver reach the run."""
    d = run_json(capsys, "payload-hold", "--fidelity", "standard", "--component", "oil=air",
                 "--solver", "idas", "--t-end-s", "0.2")
    assert d["fidelity"]["oil"] == "air" and d["solver"] == "idas"
    assert d["metrics"]["theta_drift_deg"] < 1e-6


def test_scene_flags_of_a_closed_loop_scene(capsys):
    """Closed-loop scenes take --kp/--ki/--theta-ref-deg/--push-n through the same command.

    Check: interface — closed-loop scene flags reach the scene in SI.
    """
    seen = {}

    def run_fn(model, a, options, t_end):
        seen.update(a)
        x0, u0 = model.operating_point(a["theta_ref"])
        from hydrogrip.dynamics.simulate import simulate

        res = simulate(model, x0, {model.actuator: float(u0[model.index("u", model.actuator)])}, t_end,
                       getattr(options, "sim", options))
        return scenes.SceneResult(scenes.REGISTRY["_cli-closed"], model, res, metrics={"peak_dp_mpa": 0.7})

    scenes.register(scenes.Scene("_cli-closed", "test", object="weight-contact", run=run_fn,
                                 defaults={"kp": 1e6, "ki": 1e5, "theta_ref": math.radians(50.0), "push": 0.0,
                                           "push_start": 1.0}))
    try:
        d = run_json(capsys, "_cli-closed", "--fidelity", "minimal", "--t-end-s", "0.1", "--kp", "2e6",
                     "--theta-ref-deg", "48", "--push-n", "15", "--arg", "push_start=0.05")
        assert seen["kp"] == 2e6 and seen["ki"] == 1e5 and seen["push"] == 15.0 and seen["push_start"] == 0.05
        assert seen["theta_ref"] == pytest.approx(math.radians(48.0))
        assert d["final"]["theta_deg"] == pytest.approx(48.0, abs=1e-7)
        assert d["metrics"] == {"peak_dp_mpa": 0.7}
        rc, out, err = run_cli(capsys, "_cli-closed", "--current-a", "1")
        assert rc == 2 and "does not apply" in err
    finally:
        scenes.REGISTRY.pop("_cli-closed", None)


@pytest.mark.parametrize("argv,needle", [
    (["nope"], "unknown scene 'nope'"),
    (["payload-hold", "--set", "pump.nonsense=1"], "has no parameter 'nonsense'"),
    (["payload-hold", "--set", "nogroup.K=1"], "unknown group 'nogroup'"),
    (["payload-hold", "--set", "gripper.a=5kg"], "unit 'kg'"),
    (["payload-hold", "--set", "gripper.a=5zorkmid"], "unknown unit 'zorkmid'"),
    (["payload-hold", "--t-end-s", "-1"], "argument --t-end-s: simulation horizon = -1 s is outside its valid range (0, "),
    (["free-bending", "--current-a", "-1"], "outside its valid range [0, 100] A"),
    (["payload-hold", "--theta-hold-deg", "200"], "(0, 180] deg"),
    (["free-bending", "--theta-hold-deg", "50"], "--theta-hold-deg does not apply to scene 'free-bending'"),
    (["payload-hold", "--component", "oil=mud"], "unknown level 'mud'"),
    (["payload-hold", "--params", "missing.toml"], "does not exist"),
    (["payload-hold", "--out", "x.txt"], "must end in .csv"),
    (["free-bending", "--fidelity", "minimal", "--current-a", "2.5", "--t-end-s", "2", "--component", "relief=none",
      "--set", "finger.theta_max=4.0"], "reservoir ran empty"),   # past the stop (150° holds 12 cm³ < V0) and no relief
])
def test_bad_input_is_one_line_exit_2(capsys, argv, needle):
    """Check: interface — bad input is one line, exit 2."""
    rc, out, err = run_cli(capsys, *argv, "--quiet")
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err
    assert err.startswith("hydrogrip simulate: error: ")


def test_argparse_errors_and_a_real_process(tmp_path):
    """The installed entry point: exit code 2, one stderr line, no traceback (argparse and ours).

    Check: interface — the installed entry point: exit 2, one line, no traceback.
    """
    for argv in (["simulate", "nope"], ["simulate", "payload-hold", "--rtol", "abc"],
                 ["simulate", "payload-hold", "--fidelity", "huge"],
                 # explicit RK4 with h = 2 ms on the current loop (τ_i = 0.3 ms, hλ ≈ −6.7, outside RK4's
                 # stability region) diverges; CasADi's C++ may print a warning per failed step on fd 2:
                 # the command holds those back and reports one line
                 # (--quiet: on a loaded machine the run passes 2 s wall and would print a progress line)
                 ["simulate", "free-bending", "--solver", "rk", "--fixed-step-s", "2e-3", "--dt-out-s", "2e-3",
                  "--t-end-s", "1", "--quiet"]):   # --quiet: no progress line when a loaded machine takes > 2 s
        p = subprocess.run([sys.executable, "-m", "hydrogrip", *argv], capture_output=True, text=True, cwd=tmp_path)
        assert p.returncode == 2 and p.stdout == ""
        assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, (argv, p.stderr)


def test_list_names_every_scene_and_flag(capsys):
    """Check: interface — --list names every scene and flag."""
    rc, out, err = run_cli(capsys, "--list")
    assert rc == 0
    heads = [line.split(":")[0] for line in out.splitlines() if not line.startswith(" ")]
    assert sorted(heads) == scenes.names()
    for flag in ("--current-a", "--dp-mpa", "--theta-hold-deg", "--mass-kg", "--contact-angle-deg"):
        assert flag in out


def test_closed_loop_scene_reports_its_engine_not_unused_tolerances(capsys):
    """A closed-loop scene runs the fixed RK4 engine: the summary names it and its substeps, and gives no
    rtol/atol (the CVODES defaults were reported before, though nothing used them).

    Check: interface — closed-loop summaries name the engine, not unused tolerances.
    """
    d = run_json(capsys, "disturbance", "--t-end-s", "0.05")
    assert d["solver"].startswith("closed-loop fixed (RK4, ") and d["rtol"] is None and d["atol"] is None
    assert d["stats"]["engine"] == "fixed" and d["stats"]["substeps"] >= 1 and d["stats"]["n_samples"] == 50
    rc, out, err = run_cli(capsys, "disturbance", "--t-end-s", "0.05", "--quiet")
    assert rc == 0 and "closed-loop fixed" in out and "50 samples" in out and "rtol" not in out.splitlines()[0]


def test_closed_loop_engine_flags(capsys):
    """--engine stepper takes the tolerances; with the fixed engine they would be ignored, so they are an
    error; --engine/--substeps on an open-loop scene too.

    Check: interface — engine flags and the tolerances they take.
    """
    d = run_json(capsys, "disturbance", "--t-end-s", "0.02", "--engine", "stepper", "--rtol", "1e-7")
    assert d["solver"] == "closed-loop stepper (cvodes)" and d["rtol"] == 1e-7 and d["stats"]["engine"] == "stepper"
    d = run_json(capsys, "disturbance", "--t-end-s", "0.02", "--substeps", "3")
    assert d["stats"]["substeps"] == 3
    for argv, msg in ((("disturbance", "--rtol", "1e-9"), "--rtol would be ignored"),
                      (("step", "--solver", "idas"), "--solver would be ignored"),
                      (("free-bending", "--engine", "stepper"), "--engine applies to the closed-loop scenes"),
                      (("disturbance", "--engine", "stepper", "--substeps", "2"), "--substeps applies to --engine fixed"),
                      (("disturbance", "--substeps", "0"), "argument --substeps: RK4 steps per controller sample = 0")):
        rc, out, err = run_cli(capsys, *argv, "--t-end-s", "0.02")
        assert rc == 2 and msg in err and "\n" not in err.strip(), (argv, err)
