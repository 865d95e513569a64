"""``hydrogrip export-fmu`` / ``check-fmu`` at the command line."""

from __future__ import annotations

import json
import math
import zipfile

import pytest
from fmpy import read_model_description

from hydrogrip.cli import main


def test_export_minimal_rung_and_check_it(tmp_path, capsys):
    """The minimal rung (3 states, incompressible oil, quasi-static fingers) through the CLI, checked
    against its native free-bending run.

    Source: tool — fmpy's validator and simulator run the exported FMU against the native run.
    """
    out = tmp_path / "min.fmu"
    assert main(["export-fmu", "--fidelity", "minimal", "--component", "object=none", "--out", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_states"] == 3 and info["fidelity"]["oil"] == "incompressible"
    assert set(info["outputs"]) == {"theta", "p_high", "p_low", "dp", "omega", "slip_margin"}
    rc = main(["check-fmu", str(out), "--json", "--t-end", "1.0", "--tolerance", "1e-6"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["valid"] and rep["passed"]
    assert {r["kind"] for r in rep["runs"]} == {"ModelExchange", "CoSimulation"}
    for r in rep["runs"]:
        assert max(r["max_rel_error"].values()) <= 1e-6
        # the run is a real transient: θ moved by more than 10°
        assert r["final_native"]["theta"] > math.radians(10.0)


def test_export_start_at_a_bend_and_set_a_parameter(tmp_path, capsys):
    """Check: interface — export at a bend and with a parameter set."""
    out = tmp_path / "hold.fmu"
    assert main(["export-fmu", "--start-theta-deg", "50", "--set", "object.m=5", "--out", str(out)]) == 0
    capsys.readouterr()
    md = read_model_description(str(out))
    v = {x.name: x for x in md.modelVariables}
    assert float(v["m"].start) == 5.0
    assert float(v["finger.theta"].start) == pytest.approx(math.radians(50.0), abs=1e-12)
    assert float(v["i_cmd"].start) > 0.0  # the holding current
    with zipfile.ZipFile(out) as z:
        meta = z.read("modelDescription.xml").decode()
    assert "object.m" in meta  # the override is recorded for check-fmu


def test_check_fmu_of_a_controller(ctrl2, capsys):
    """Source: tool — fmpy runs the controller FMU."""
    rc = main(["check-fmu", ctrl2.path, "--json", "--t-end", "1.5"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["valid"]
    assert rep["runs"][0]["max_abs_error"]["i_cmd"] <= 1e-12


@pytest.mark.parametrize("argv, msg", [
    (["export-fmu", "--out", "x.zip"], "must end in .fmu"),
    (["export-fmu", "--component", "oil=nonsense", "--out", "x.fmu"], "oil"),
    (["check-fmu", "/nonexistent.fmu"], "no such file"),
])
def test_user_errors_are_one_line_exit_2(argv, msg, capsys):
    """Check: interface — user errors are one line, exit 2."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and msg in err


def test_check_fmu_on_a_file_that_is_not_an_fmu(tmp_path, capsys):
    """Check: interface — a file that is not an FMU is a clear error."""
    p = tmp_path / "bad.fmu"
    p.write_bytes(b"not a zip")
    assert main(["check-fmu", str(p)]) == 2
    assert "is not an FMU" in capsys.readouterr().err


def test_check_fmu_runs_a_plant_in_the_closed_loop_disturbance_scene(hold_plant2, capsys):
    """check-fmu --scene disturbance: plant FMU + a controller FMU exported on the fly, against the
    native closed loop (θ, Δp and the slip margin, which has direct feedthrough from F_d).

    Source: tool — fmpy co-simulates plant and controller FMUs against the native closed loop.
    """
    rc = main(["check-fmu", hold_plant2.path, "--scene", "disturbance", "--t-end", "1.5", "--json",
               "--tolerance", "1e-8"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["passed"]
    (run,) = rep["runs"]
    assert set(run["max_rel_error"]) == {"theta", "dp", "slip_margin"}
    assert max(run["max_rel_error"].values()) <= 1e-8
