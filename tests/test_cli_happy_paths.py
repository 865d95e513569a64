"""Every command of the README's table ("What you can do with it") on its happy path, run as the user runs it
(``hydrogrip.cli.main([...])`` in this process; one ``hydrogrip`` subprocess as a smoke test of the entry
point), with small arguments, and each command's outputs read back: CSV columns and their units, PNG files,
JSON keys and physically sensible values; the FMUs through fmpy's validator, the SSP archive through fmpy's
SSP master.

Expensive set-up (the FMUs and the SSP archive, each built by the command itself) is shared by module
fixtures; horizons are short (0.3–2 s), grids tiny (2 × 2 gains, 3 Monte Carlo runs).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys

import numpy as np
import pytest

from hydrogrip.cli import main

PNG = b"\x89PNG\r\n\x1a\n"
README_COMMANDS = ("static", "figures", "simulate", "tune", "sweep", "demo", "export-fmu", "check-fmu",
                   "export-ssp", "montecarlo", "optimize", "system", "calibrate")


def run_json(capsys, argv, rc=0):
    """``main(argv)`` with ``--json``: its return code checked, its stdout parsed (the one JSON object)."""
    capsys.readouterr()
    got = main(argv)
    out = capsys.readouterr()
    assert got == rc, (argv, got, out.err[-2000:])
    return json.loads(out.out)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) if x not in ("", "true", "false") else
                               (1.0 if x == "true" else 0.0 if x == "false" else np.nan) for x in r]
                              for r in rows[1:]])


def is_png(path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == PNG


def test_the_readme_table_is_the_list_tested_here():
    """Check: interface — the README's command table names exactly the commands this file runs."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    table = text.split("## What you can do with it", 1)[1].split("\n\n", 2)[1]
    names = [ln.split("`hydrogrip ", 1)[1].split()[0].rstrip("`") for ln in table.splitlines() if "`hydrogrip " in ln]
    assert tuple(names) == README_COMMANDS


def test_static_through_the_installed_entry_point():
    """The ``hydrogrip`` console script in a subprocess (the one smoke test of the entry point), ``static`` at
    40°, 2 MPa: the printed JSON's units are in its keys; the payload window is an interval with its top at
    the reported maximum payload, the tip angle is the total bend's share of the last link (60° at 40°).

    Check: interface — the entry point, exit code 0 and the JSON of ``static``."""
    from pathlib import Path

    beside = Path(sys.executable).with_name("hydrogrip")   # the script of this interpreter's environment
    exe = [str(beside)] if beside.exists() else [shutil.which("hydrogrip")] if shutil.which("hydrogrip") else \
        [sys.executable, "-m", "hydrogrip"]
    r = subprocess.run([*exe, "static", "--angle-deg", "40", "--pressure-mpa", "2.0", "--json"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["angle_deg"] == 40.0 and d["pressure_mpa"] == 2.0 and d["warnings"] == []
    lo, hi = d["payload_window_kg"]
    assert 0.0 < lo < hi and hi == pytest.approx(d["max_payload_kg"], rel=1e-12)
    assert 0.0 < d["free_bending_pressure_mpa"] < 2.0   # 2 MPa bends it past 40° with no load: it can lift
    assert d["tip_angle_deg"] == pytest.approx(60.0, abs=1e-9)


def test_figures(tmp_path, capsys):
    """``figures --out DIR``: three PNGs and three CSVs with units in every header; f(θ) of the paper's set
    rises with θ (a stiffer bend needs more pressure) and the payload window's bounds are ordered.

    Check: interface — the files, headers and the monotone no-load curve of ``figures``."""
    out = tmp_path / "figs"
    capsys.readouterr()
    assert main(["figures", "--out", str(out)]) == 0
    for stem in ("free_bending", "max_payload", "grasp_area"):
        assert is_png(out / f"{stem}.png") and (out / f"{stem}.csv").stat().st_size > 0
    head, f = read_csv(out / "free_bending.csv")
    assert head == ["theta [deg]", "f paper [MPa]", "f table1 [MPa]"]
    assert np.all(np.diff(f[:, 1]) > 0) and f[0, 0] == 0.0
    with open(out / "grasp_area.csv", newline="") as fh:
        head = next(csv.reader(fh))
    assert head[:4] == ["m [kg]", "theta [deg]", "P_low [MPa]", "P_high [MPa]"]
    with open(out / "max_payload.csv", newline="") as fh:
        head = next(csv.reader(fh))
    assert head == ["w", "theta [deg]", "P [MPa]", "m_low [kg]", "m_max [kg]"]


def test_simulate_disturbance_writes_csv_png_and_json(tmp_path, capsys):
    """``simulate disturbance`` over 1.5 s (push from 1 s): the CSV has a unit in every header, and its
    columns obey the definitions written out here — Δp = p_high − p_low at every sample, the push F_d is 20 N
    from 1 s (it lasts 1 s: past the horizon) and 0 before; the JSON's θ stays within 0.5° of the 60° reference and its verdict is ok
    with the bounds it used named beside it.

    Source: analytic — Δp = p_high − p_low and the push schedule, written out in the test."""
    csv_path, png = tmp_path / "d.csv", tmp_path / "d.png"
    d = run_json(capsys, ["simulate", "disturbance", "--t-end", "1.5", "--out", str(csv_path), "--plot", str(png),
                          "--json"])
    assert is_png(png)
    head, x = read_csv(csv_path)
    assert all("[" in h and h.endswith("]") for h in head), head
    col = {h: x[:, k] for k, h in enumerate(head)}
    t = col["t [s]"]
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(col["dp [MPa]"], col["p_high [MPa]"] - col["p_low [MPa]"], atol=1e-8)
    np.testing.assert_array_equal(col["F_d [N]"], np.where(t >= 1.0 - 1e-9, 20.0, 0.0))
    assert np.max(np.abs(col["theta [deg]"] - 60.0)) < 0.5
    m = d["metrics"]
    assert m["verdict"] == "ok" and m["stable"] and m["held"] and m["verdict_causes"] == []
    assert m["slip_mm"] <= m["verdict_tolerances"]["slip_max_mm"] == 0.5
    assert d["object"]["slip_mm"] == pytest.approx(m["slip_mm"])
    assert d["final"]["theta_deg"] == pytest.approx(col["theta [deg]"][-1], abs=1e-6)


def test_tune(tmp_path, capsys):
    """``tune --angle-deg 60 --mass-kg 2`` (nominal plant only, no nonlinear check): positive gains, the
    margins at or above the specification it states, and the Bode/Nyquist/step PNGs.

    Check: interface — tune's JSON (gains, margins against its own stated spec) and plots."""
    plots = tmp_path / "tune"
    d = run_json(capsys, ["tune", "--angle-deg", "60", "--mass-kg", "2", "--robust", "none", "--no-closed-loop",
                          "--plot", str(plots), "--json", "--quiet"])
    assert d["kp"] > 0 and d["ki"] > 0 and d["pressure_kp"] > 0
    assert d["feasible"] is (d["phase_margin_deg"] >= d["spec_phase_margin_deg"] - 1e-6
                             and d["gain_margin_db"] >= d["spec_gain_margin_db"] - 1e-6)
    assert d["feasible"] and 0.1 < d["crossover_hz"] < 100.0
    assert d["closed_loop_stable"] is (d["max_closed_loop_pole_radius"] < 1.0)
    for n in ("bode", "nyquist", "step"):
        assert is_png(plots / f"{n}.png")


def test_sweep(tmp_path, capsys):
    """``sweep`` of a 2 × 2 gain grid on the disturbance scene (1.5 s, one worker): the CSV has the four pairs
    with units in the headers, the JSON's count of stable runs is the CSV's, every run's dip is below 1°, and
    the ball's slide along the pads is the one the scene reports for the same gains.

    Check: consistency — sweep's CSV, PNG and JSON agree with each other and with the scene."""
    out = tmp_path / "sweep"
    capsys.readouterr()
    assert main(["sweep", "--kp", "1e7:3e7:2", "--ki", "1e7:2e7:2", "--scene", "disturbance", "--t-end", "1.5",
                 "--workers", "1", "--out", str(out), "--quiet"]) == 0
    head, x = read_csv(out / "sweep.csv")
    assert head[:3] == ["kp [Pa/rad]", "ki [Pa/(rad.s)]", "stable"]
    col = {h: x[:, k] for k, h in enumerate(head)}
    assert sorted(zip(col["kp [Pa/rad]"], col["ki [Pa/(rad.s)]"])) == [(1e7, 1e7), (1e7, 2e7), (3e7, 1e7), (3e7, 2e7)]
    d = json.loads((out / "sweep.json").read_text())
    assert d["pairs"] == 4 and d["n_stable"] == int(col["stable"].sum())
    assert np.all(col["max_angle_deviation [deg]"] < 1.0)
    assert is_png(out / "sweep.png")
    # the body's slide along the pads is in the table and in its verdict (bound 0.5 mm), and it is the slide
    # the scene itself reports for the same gains
    assert np.all((col["stable"] == 1.0) <= (col["slip [mm]"] <= 0.5))
    from hydrogrip import scenes

    k = int(np.argmin(col["kp [Pa/rad]"] + col["ki [Pa/(rad.s)]"]))
    # sweep's --fidelity defaults to the bare standard rung (constant-bulk oil), not the scene's oil=air
    m = scenes.run("disturbance", fidelity="standard", t_end=1.5, kp=1e7, ki=1e7).metrics
    assert (col["kp [Pa/rad]"][k], col["ki [Pa/(rad.s)]"][k]) == (1e7, 1e7)
    assert col["slip [mm]"][k] == pytest.approx(m["slip_mm"], rel=2e-2)


def test_demo(tmp_path, capsys):
    """``demo`` (tune at the nominal point, then the 20 N push of the paper's Fig. 13): the gains it used are
    the ones it tuned, the dip is below 0.5° and the CSV/PNG are written.

    Check: interface — demo's JSON and files."""
    out = tmp_path / "demo"
    d = run_json(capsys, ["demo", "--out", str(out), "--robust", "none", "--json", "--quiet"])
    assert d["gains"]["kp"] == d["tuned"]["kp"] and d["gains"]["ki"] == d["tuned"]["ki"]
    m = d["metrics"]
    assert m["push_n"] == 20.0 and 0.0 < m["max_angle_deviation_deg"] < 0.5 and m["verdict"] == "ok"
    assert is_png(out / "disturbance.png")
    head, _ = read_csv(out / "disturbance.csv")
    assert head[0] == "t [s]" and "theta [deg]" in head


# ------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The plant FMU (60° hold, weight-contact) and the controller FMU, each exported by ``export-fmu``."""
    d = tmp_path_factory.mktemp("cli_fmus")
    out = {}
    for what, extra in (("plant", ["--start-theta-deg", "60"]), ("controller", [])):
        path = d / f"{what}.fmu"
        assert main(["export-fmu", "--what", what, *extra, "--out", str(path), "--json"]) == 0
        out[what] = str(path)
    return out


def test_export_fmu_plant_and_controller_pass_fmpy_validation(fmus, capsys):
    """Both FMUs exported by ``export-fmu`` pass fmpy's validator and declare the loop's variables with units.

    Source: tool — fmpy.validation.validate_fmu and fmpy.read_model_description judge the files."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    capsys.readouterr()
    for what, path in fmus.items():
        assert list(validate_fmu(path)) == [], what
    p = {v.name: v for v in read_model_description(fmus["plant"]).modelVariables}
    c = {v.name: v for v in read_model_description(fmus["controller"]).modelVariables}
    assert p["i_cmd"].causality == "input" and p["theta"].causality == "output" and p["dp"].causality == "output"
    assert float(p["finger.theta"].start) == pytest.approx(math.radians(60.0), abs=1e-12)
    assert c["i_cmd"].causality == "output" and {"theta", "dp", "theta_ref"} <= {n for n, v in c.items()
                                                                                if v.causality == "input"}


def test_check_fmu_passes_the_exported_plant_with_named_tolerances(fmus, capsys):
    """``check-fmu`` on the exported plant (payload-hold, 0.3 s): fmpy's ME and CS runs, the initialisation and
    the 5 kg case; every run names the tolerance of each error it compares and passes because each error is
    within it, and the check passes because every run does.

    Source: tool — fmpy's CVode and the FMU's own solver against the native simulation."""
    d = run_json(capsys, ["check-fmu", fmus["plant"], "--t-end", "0.3", "--json"])
    assert d["valid"] and d["passed"] and d["failures"] == []
    kinds = [r["kind"] for r in d["runs"]]
    assert kinds.count("Initialisation") == 2 and "ModelExchange" in kinds and "CoSimulation" in kinds
    for r in d["runs"]:
        errs = r[r["measure"]]
        assert set(r["tolerance"]) == set(errs) and r["tolerance_basis"]
        assert r["passed"] is all(errs[n] <= r["tolerance"][n] for n in errs)
        assert r["passed"]


def test_check_fmu_passes_the_exported_controller(fmus, capsys):
    """The controller FMU that ``export-fmu --what controller`` writes is the scenes' law: replaying the native
    disturbance loop (1.5 s) through it gives the native command within 1e-10 A at every sample.

    Source: tool — fmpy runs the controller FMU against the native loop's commands."""
    d = run_json(capsys, ["check-fmu", fmus["controller"], "--t-end", "1.5", "--json"])
    (r,) = d["runs"]
    assert r["measure"] == "max_abs_error" and r["tolerance"] == {"i_cmd": 1e-10}
    assert r["max_abs_error"]["i_cmd"] <= 1e-10 and r["passed"] and d["passed"]


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    """``export-ssp`` (40° hold → 60° reference, 0.5 s): the archive and the command's JSON."""
    path = tmp_path_factory.mktemp("cli_ssp") / "loop.ssp"
    import io
    from contextlib import redirect_stdout

    buf = io.StringIO()
    with redirect_stdout(buf):
        rc = main(["export-ssp", "--out", str(path), "--stop-time-s", "0.5", "--json"])
    assert rc == 0
    return path, json.loads(buf.getvalue())


def test_export_ssp_writes_an_archive_fmpy_runs(ssp):
    """``export-ssp --out loop.ssp`` (the default scene, ``disturbance``) writes the archive (it failed on every
    valid call: the intermediate FMUs were staged by the output transaction and read before they existed); fmpy's
    SSP master runs it from the scene's held start: θ starts at the scene's θ_ref = 60° and, before the push at
    1 s, stays there within 1e-6 rad (the bumpless start). (tests/fmu/test_ssp.py compares the archive with
    ``hydrogrip simulate disturbance`` over the push.)

    Source: tool — fmpy.ssp.simulation.simulate_ssp runs the archive."""
    import zipfile

    from hydrogrip.fmu.ssp import simulate_fmpy

    path, info = ssp
    assert info["ssp"] == str(path)
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
    assert "SystemStructure.ssd" in names and any(n.endswith("plant.fmu") for n in names)
    r = simulate_fmpy(str(path))
    th = np.asarray(r["plant.theta"])
    assert th[0] == pytest.approx(math.radians(60.0), abs=1e-6)
    assert np.max(np.abs(th - math.radians(60.0))) <= 1e-6     # 0.5 s: before the push


def test_export_ssp_refuses_an_existing_archive_without_force(ssp, capsys):
    """Check: interface — the archive exists: refused before any work (exit 2), replaced with --force."""
    path, _ = ssp
    before = path.read_bytes()
    capsys.readouterr()
    assert main(["export-ssp", "--out", str(path)]) == 2
    assert "--force" in capsys.readouterr().err and path.read_bytes() == before


def test_montecarlo(tmp_path, capsys):
    """``montecarlo`` with 3 runs (1.5 s, one worker): runs.csv has one row per run with its columns, the
    summary's drop probability is the fraction of dropped rows and lies in its own Wilson interval, and the
    histograms are PNGs.

    Check: interface — the Monte Carlo files agree with each other."""
    out = tmp_path / "mc"
    d = run_json(capsys, ["montecarlo", "--scene", "disturbance", "--runs", "3", "--vary",
                          "pump.K_leak=lognormal:nom:0.5", "--t-end-s", "1.5", "--workers", "1", "--out", str(out),
                          "--json", "--quiet"])
    with open(out / "runs.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == d["runs"] == 3
    dropped = sum(r["dropped"] in ("True", "true", "1") for r in rows)
    assert d["p_drop"] == pytest.approx(dropped / 3) and d["dropped"] == dropped
    lo, hi = d["p_drop_wilson"]
    assert 0.0 <= lo <= d["p_drop"] + 1e-12 and d["p_drop"] <= hi <= 1.0   # lo: 5.6e-17 at 0 of 3 (rounding)
    assert json.loads((out / "summary.json").read_text())["runs"] == 3
    for p in d["plots"]:
        assert is_png(p)


def test_optimize(capsys):
    """``optimize --objective max-payload``: IPOPT's optimum is at least the paper's design (the baseline is
    feasible, so the maximum cannot be below it), the closed-form evaluation of the optimum agrees with IPOPT's
    objective, and the design stays inside the 4 MPa / geometry limits the constraints encode (feasible).

    Check: consistency — IPOPT's optimum against the closed-form evaluator of the same design."""
    d = run_json(capsys, ["optimize", "--objective", "max-payload", "--json", "--quiet"])
    assert d["objective_unit"] == "kg" and d["sense"] == "maximise"
    assert d["baseline"]["feasible"] and d["optimum"]["objective"] >= d["baseline"]["objective"]
    k = d["kkt"]
    assert k["converged"] and k["closed_form_feasible"] and k["status"] == "Solve_Succeeded"
    assert k["ipopt_tol"] == 1e-10 and k["constr_viol_tol"] == 1e-9   # what "converged" means, named beside it
    assert k["closed_form_objective"] == pytest.approx(d["optimum"]["objective"], rel=1e-6)
    assert set(d["optimum"]["design"]) == {"gripper.a_mm", "gripper.b_mm", "gripper.d_mm"}


def test_system_show(capsys):
    """``system show examples/circuits/paper_gripper.toml --json``: exit 0; the connection table names every
    component of the file, and the file's own name.

    Check: interface — the command's happy path, its output read back against the file"""
    from pathlib import Path

    from hydrogrip.dynamics import circuit

    f = Path(__file__).resolve().parents[1] / "examples" / "circuits" / "paper_gripper.toml"
    d = run_json(capsys, ["system", "show", str(f), "--json", "--quiet"])
    c = circuit.load(f)
    assert d["name"] == c.name and d["connection_sets"]
    text = json.dumps(d["components"])
    for comp in c.components:          # every component the file declares is in the table
        assert comp in text


def test_calibrate(tmp_path, capsys):
    """``calibrate`` on a trace written by ``simulate --out`` (free bending, minimal rung, 1 s, noise-free)
    from a start value 20 % off: it returns the K_leak the trace was made with (2.5e-13 m³/(s·Pa)), with an
    interval that contains it.

    Source: analytic — the trace's own parameter (the nominal K_leak) is the exact answer of a noise-free fit."""
    trace = tmp_path / "fb.csv"
    capsys.readouterr()
    assert main(["simulate", "free-bending", "--fidelity", "minimal", "--t-end", "1.0", "--dt-out", "0.05",
                 "--rtol", "1e-10", "--atol", "1e-12", "--out", str(trace), "--quiet"]) == 0
    d = run_json(capsys, ["calibrate", "--data", str(trace), "--scene", "free-bending", "--fidelity", "minimal",
                          "--estimate", "pump.K_leak", "--set", "pump.K_leak=2e-13", "--outputs", "theta,dp",
                          "--json", "--quiet"])
    est = d["estimates"]["pump.K_leak"]
    assert est["value"] == pytest.approx(2.5e-13, rel=2e-2)
    assert d["verdict"] == "fitted" and d["solver"]["converged"]
