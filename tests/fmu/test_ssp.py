"""``hydrogrip export-ssp``: the SSP archive runs in two tools that are not ours — libcosim
(``CosimExecution.from_ssp_file``, in its own process) and fmpy's SSP master — and each matches the
native closed loop (the independent reference: hydrogrip's discrete loop with the controller sampling
at 1 kHz and the plant integrated between samples) within the documented effect of its master's step
ordering (docs/cosimulation.md, measured on this 40° → 60° step over 1 s: libcosim 0.27 % on θ and
0.27 % on Δp; fmpy 0.27 % / 0.35 %, the latter including its first step with zero-initialised
connectors); hydrogrip's own master in libcosim's order reproduces libcosim's trajectory. Bounds here: 0.6 % on θ and 1.5 % on Δp, max |co-sim − native| / max |native|."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from hydrogrip.cli import main
from hydrogrip.cmd_ssp import build_loop, export_loop
from hydrogrip.controllers.loop import LoopOptions, run_closed_loop
from hydrogrip.dynamics.plant import Fidelity, PlantModel

T_END = 1.0
TH0, TH1 = math.radians(40.0), math.radians(60.0)


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    model = PlantModel(Fidelity.named("standard", {"object": "weight-contact"}))
    path, info = export_loop(model, {"fidelity": model.fidelity.as_dict()}, TH0, TH1,
                             tmp_path_factory.mktemp("ssp") / "loop.ssp", stop_time=T_END)
    ctrl, x0, u0, xc0 = build_loop(model, TH0, TH1)
    nat = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": TH1}, T_END, LoopOptions(engine="fixed", substeps=40))
    return path, info, nat


def _rel(t, y, native, name):
    tn, yn = native.result.t, native.result.output(name)
    keep = (tn >= t[0]) & (tn <= t[-1])
    return float(np.max(np.abs(np.interp(tn[keep], t, y) - yn[keep])) / np.max(np.abs(yn)))


def test_archive_layout_and_connections(loop):
    """Check: interface — the archive's files, connections and parameter set."""
    path, info, _ = loop
    with zipfile.ZipFile(path) as z:
        names = set(z.namelist())
        ssd = z.read("SystemStructure.ssd").decode()
        ssv = z.read("resources/plant.ssv").decode()
    assert {"SystemStructure.ssd", "resources/plant.fmu", "resources/controller.fmu", "resources/plant.ssv",
            "resources/controller.ssv"} <= names
    for a, b in (('startConnector="theta"', 'endConnector="theta"'), ('startConnector="i_cmd"', 'endConnector="i_cmd"')):
        assert a in ssd and b in ssd
    assert f'value="{info["holding_current_a"]!r}"' in ssv


def test_fmpy_ssp_master_matches_the_native_loop(loop):
    """Source: tool — fmpy's SSP master (not ours) runs the archive; compared with the native loop within the measured band of its ordering."""
    from hydrogrip.fmu.ssp import simulate_fmpy

    path, info, nat = loop
    r = simulate_fmpy(path)
    t = r["time"] + info["step_s"]  # fmpy records the connector values after each step
    e_th, e_dp = _rel(t, r["plant.theta"], nat, "theta"), _rel(t, r["plant.dp"], nat, "dp")
    assert e_th <= 6e-3 and e_dp <= 1.5e-2, (e_th, e_dp)
    assert r["plant.theta"][-1] - TH0 > math.radians(15.0)  # the step was followed
    assert r["plant.theta"][-1] == pytest.approx(nat.result.output("theta")[-1], rel=6e-3)


def test_libcosim_runs_the_ssp_and_matches_the_native_loop(loop, tmp_path):
    """Source: tool — libcosim loads and runs the archive; compared with the native loop within the measured band of its ordering."""
    pytest.importorskip("libcosimpy")
    path, info, nat = loop
    out = tmp_path / "lc.json"
    r = subprocess.run([sys.executable, "-m", "hydrogrip.fmu.libcosim_run", "--ssp", str(path), str(T_END), str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    res = json.loads(out.read_text())
    assert res["ok"] and len(res["t"]) == round(T_END / info["step_s"])
    t = np.array(res["t"])
    e_th, e_dp = _rel(t, np.array(res["plant.theta"]), nat, "theta"), _rel(t, np.array(res["plant.dp"]), nat, "dp")
    assert e_th <= 6e-3 and e_dp <= 1.5e-2, (e_th, e_dp)
    # libcosim initialised the plant at the held 40° (steady state for the holding current of the parameter set)
    assert math.degrees(res["plant.theta"][0]) == pytest.approx(40.0, abs=0.01)
    # the deviation is the master's ordering: hydrogrip's own master in that order (measurement one step
    # late, start outputs passed on before the first step) gives libcosim's trajectory
    from hydrogrip.fmu import cosim
    from hydrogrip.fmu.ssp import read_parameter_sets

    with zipfile.ZipFile(path) as z:
        z.extractall(tmp_path / "ssp")
    cv = {k: v for k, v in read_parameter_sets(path)["controller"].items() if k != "theta_ref"}
    g = cosim.closed_loop(str(tmp_path / "ssp/resources/plant.fmu"), str(tmp_path / "ssp/resources/controller.fmu"),
                          T_END, info["step_s"], TH1, {}, plant_start={"i_cmd": info["holding_current_a"]},
                          ctrl_start=cv, record=("theta", "dp"), order="jacobi")
    th_j = np.interp(t, g.t, g.signals["theta"])
    assert np.max(np.abs(th_j - np.array(res["plant.theta"]))) <= 1e-6 * np.max(np.abs(th_j))


@pytest.mark.parametrize("argv, msg", [
    (["export-ssp", "--out", "x.zip"], "must end in .ssp"),
    (["export-ssp", "--out", "x.ssp", "--theta-ref-deg", "400"], "--theta-ref-deg"),
    (["export-ssp", "--out", "x.ssp", "--step-s", "0"], "--step-s"),
])
def test_export_ssp_user_errors_are_one_line_exit_2(argv, msg, capsys):
    """Check: interface — bad flags: one line, exit 2."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and msg in err


def test_example_cosim_libcosim_runs(loop):
    """examples/cosim_libcosim.py (the guide's example) on the archive: it runs, and the angle it prints
    at 0.2 s is the native loop's within the libcosim band.

    Source: tool — libcosim runs the guide's example; its printed angle against the native loop.
    """
    pytest.importorskip("libcosimpy")
    from pathlib import Path

    path, _, nat = loop
    ex = Path(__file__).resolve().parents[2] / "examples" / "cosim_libcosim.py"
    r = subprocess.run([sys.executable, str(ex), str(path), "--t-end-s", "0.2"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    last = [ln.split() for ln in r.stdout.splitlines() if ln.strip() and ln.split()[0].replace(".", "").isdigit()][-1]
    t, th = float(last[0]), math.radians(float(last[1]))
    assert t == pytest.approx(0.2)
    th_nat = float(np.interp(t, nat.result.t, nat.result.output("theta")))
    assert abs(th - th_nat) <= 6e-3 * np.max(np.abs(nat.result.output("theta")))
