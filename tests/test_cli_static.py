"""``hydrogrip static`` and ``hydrogrip figures`` run as a user runs them (a subprocess).

Numbers are checked against :class:`StaticModel`; bad input must give exit code 2 and exactly one line on
stderr naming the flag or field, its unit and its valid range, without a traceback.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from hydrogrip.dynamics.static_model import StaticModel

DEG = math.pi / 180.0
MPA = 1e6


def hydrogrip(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "hydrogrip", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


def static_json(*args):
    r = hydrogrip("static", *args, "--json")
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)           # exactly one JSON object, nothing else on stdout


@pytest.fixture(scope="module")
def fem():
    return StaticModel("paper", "fem")


def test_static_json_without_mass(fem):
    """Source: paper — f(θ) at the paper's angles from the CLI equals the independent numpy static model."""
    out = static_json("--angle-deg", "40", "--pressure-mpa", "2.0")
    assert out["angle_deg"] == 40.0 and out["pressure_mpa"] == 2.0 and out["mass_kg"] is None
    assert out["params"] == "paper" and out["w"] == [-0.2, 0.0, 0.1, 0.3, 0.8]
    assert out["free_bending_pressure_mpa"] == pytest.approx(float(fem.f(40 * DEG)) / MPA, rel=1e-12)
    lo, hi = (float(v) for v in fem.payload_window(2 * MPA, 40 * DEG))
    assert out["max_payload_kg"] == pytest.approx(hi, rel=1e-12)
    assert out["payload_window_kg"] == pytest.approx([lo, hi], rel=1e-12)
    assert abs(out["max_payload_kg"] - 27.0) / 27.0 < 0.10                 # the paper's Fig. 8: 27 kg at 40°
    assert "grasp_window_mpa" not in out and "friction_margin_n" not in out


def test_static_json_with_a_held_mass(fem):
    """Source: analytic — the reported window ends satisfy the paper's friction condition, eq. (29), with equality."""
    # paper: 20 kg held at 2.0 MPa; our window at 70° contains 2.0 MPa
    out = static_json("--angle-deg", "70", "--pressure-mpa", "2.0", "--mass-kg", "20")
    lo, hi = out["grasp_window_mpa"]
    assert lo < 2.0 < hi
    assert [lo, hi] == pytest.approx([v / MPA for v in map(float, fem.grasp_window(20.0, 70 * DEG))], rel=1e-12)
    Fx = float(fem.contact_force(70 * DEG, 20.0, 2 * MPA))
    assert out["contact_force_n"] == pytest.approx(Fx, rel=1e-12)
    assert out["friction_margin_n"] == pytest.approx(float(fem.friction_margin(70 * DEG, 20.0, Fx)), rel=1e-12)
    assert out["friction_margin_n"] > 0 and out["holds"] is True
    # the tip-frame forces satisfy the friction margin's definition
    assert out["friction_margin_n"] == pytest.approx(0.7 * out["normal_force_n"] - abs(out["tangential_force_n"]))
    assert out["vertical_tip_force_n"] == pytest.approx(20 * 9.81 / 4)


def test_static_json_with_a_mass_that_slips():
    """Source: analytic — outside the window the tangential force exceeds μ_f times the normal force (eq. 29)."""
    # 6 kg at 40° is held only for 0.84–1.00 MPa; at 2 MPa the fingers push too hard (F_u > μ_f F_v)
    out = static_json("--angle-deg", "40", "--pressure-mpa", "2", "--mass-kg", "6")
    assert out["grasp_window_mpa"][1] < 2.0
    assert out["friction_margin_n"] < 0 and out["holds"] is False
    assert out["tangential_force_n"] > 0.7 * out["normal_force_n"]


def test_static_json_reports_empty_windows_as_null():
    """Check: interface — empty windows are null in the JSON."""
    out = static_json("--angle-deg", "40", "--pressure-mpa", "0.3", "--mass-kg", "1000")
    # 0.3 MPa is below f(40°) = 0.53 MPa: no mass is held at 40°
    assert out["max_payload_kg"] is None and out["payload_window_kg"] is None
    assert out["grasp_window_mpa"] is not None and out["grasp_window_mpa"][0] > 20.0


def test_weights_and_sets_from_the_command_line():
    """Check: interface — --w and --params reach the model."""
    a = static_json("--angle-deg", "60", "--pressure-mpa", "3.5", "--w", "uniform")
    b = static_json("--angle-deg", "60", "--pressure-mpa", "3.5", "--w=0.2,0.2,0.2,0.2,0.2")
    assert a["max_payload_kg"] == pytest.approx(b["max_payload_kg"], rel=1e-14)
    assert a["max_payload_kg"] > 20.0                                   # paper: > 20 kg at 3.5 MPa
    t = static_json("--angle-deg", "40", "--pressure-mpa", "2", "--params", "table1")
    ref = StaticModel("table1", "fem").max_payload(2 * MPA, 40 * DEG)
    assert t["params"] == "table1" and t["max_payload_kg"] == pytest.approx(float(ref), rel=1e-12)


def test_parameter_file_from_the_command_line(tmp_path):
    """Check: interface — a parameter file reaches the model."""
    f = tmp_path / "p.toml"
    f.write_text('set = "paper"\nmu_f = "0.5"\n')
    out = static_json("--angle-deg", "40", "--pressure-mpa", "2", "--params", str(f))
    ref = StaticModel(str(f), "fem").max_payload(2 * MPA, 40 * DEG)
    assert out["max_payload_kg"] == pytest.approx(float(ref), rel=1e-12)
    assert out["max_payload_kg"] < 28.0              # less friction, smaller payload


def test_unbounded_payload_is_reported_as_such(tmp_path):
    """Check: interface — an unbounded payload is reported as such."""
    # the literal friction angle θ − θ0 of the printed paper leaves the window open above at 70°
    f = tmp_path / "literal.toml"
    f.write_text("tip_angle_sign = -1\n")
    out = static_json("--angle-deg", "70", "--pressure-mpa", "2", "--params", str(f))
    assert out["max_payload_kg"] is None and out["max_payload_unbounded"] is True
    assert out["payload_window_kg"][0] == pytest.approx(16.704, abs=1e-3) and out["payload_window_kg"][1] is None
    assert static_json("--angle-deg", "70", "--pressure-mpa", "2")["max_payload_unbounded"] is False


def test_static_table_has_units():
    """Check: interface — the text table carries units."""
    r = hydrogrip("static", "--angle-deg", "70", "--pressure-mpa", "2", "--mass-kg", "20")
    assert r.returncode == 0 and r.stderr == ""
    text = r.stdout
    for needle in ("70 deg", "2 MPa", "0.9373 MPa", "20.83 kg", "1.958 … 2.534 MPa", " N", "yes"):
        assert needle in text, needle
    with pytest.raises(json.JSONDecodeError):
        json.loads(text)


@pytest.mark.parametrize("args, needles", [
    (["--angle-deg", "-5", "--pressure-mpa", "2"], ["--angle-deg", "deg", "(0, 180] deg"]),
    (["--angle-deg", "0", "--pressure-mpa", "2"], ["--angle-deg", "(0, 180] deg"]),
    (["--angle-deg", "181", "--pressure-mpa", "2"], ["--angle-deg", "(0, 180] deg"]),
    (["--angle-deg", "nan", "--pressure-mpa", "2"], ["--angle-deg", "not a finite number", "(0, 180] deg"]),
    (["--angle-deg", "40", "--pressure-mpa", "-1"], ["--pressure-mpa", "MPa", "[0, 20] MPa"]),
    (["--angle-deg", "40", "--pressure-mpa", "25"], ["--pressure-mpa", "[0, 20] MPa"]),
    (["--angle-deg", "40", "--pressure-mpa", "inf"], ["--pressure-mpa", "[0, 20] MPa"]),
    (["--angle-deg", "40", "--pressure-mpa", "2", "--mass-kg", "-3"], ["--mass-kg", "kg", "[0, 1000] kg"]),
    (["--angle-deg", "40", "--pressure-mpa", "2", "--mass-kg", "nan"], ["--mass-kg", "[0, 1000] kg"]),
    (["--angle-deg", "40", "--pressure-mpa", "2", "--w", "0.3,0.3,0.3,0.3,0.3"], ["w [1]", "must sum to 1"]),
    (["--angle-deg", "40", "--pressure-mpa", "2", "--params", "papr"], ["unknown parameter set 'papr'",
                                                                        "paper, table1"]),
    (["--angle-deg", "forty", "--pressure-mpa", "2"], ["--angle-deg", "invalid float value"]),
    (["--pressure-mpa", "2"], ["--angle-deg"]),
])
def test_bad_input_gives_one_line_and_exit_2(args, needles):
    """Check: interface — bad input is one line, exit 2."""
    r = hydrogrip("static", *args)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


@pytest.mark.parametrize("text, needles", [
    ('a = "5 MPa"\n', ["GripperParams.a", "MPa", "[0.0005, 0.05] m"]),
    ('[gripper]\nV0 = "2 cm3"\nmu_f = 9\n', ["GripperParams.mu_f = 9", "[0, 5]"]),
])
def test_bad_parameter_file_gives_one_line_and_exit_2(tmp_path, text, needles):
    """Check: interface — a bad parameter file is one line, exit 2."""
    f = tmp_path / "bad.toml"
    f.write_text(text)
    r = hydrogrip("static", "--angle-deg", "40", "--pressure-mpa", "2", "--params", str(f))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    lines = r.stderr.splitlines()
    assert len(lines) == 1 and str(f) in lines[0]
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


# --------------------------------------------------------------------------------------------
# figures (same command-line conventions; kept here with the static command they draw)
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def figures_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs") / "nested"
    r = hydrogrip("figures", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, r.stdout.splitlines()


def _read_csv(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_figures_writes_png_and_csv_and_prints_the_paths(figures_dir):
    """Check: interface — figures writes PNG and CSV."""
    out, printed = figures_dir
    names = [f"{n}.{e}" for n in ("free_bending", "max_payload", "grasp_area") for e in ("png", "csv")]
    assert sorted(printed) == sorted(str(out / n) for n in names)
    for n in names:
        assert (out / n).stat().st_size > 1000
        if n.endswith(".png"):
            assert (out / n).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]      # atomic writes left no temp file


def test_figure_csvs_carry_units_and_the_model_numbers(figures_dir, fem):
    """Check: interface — figure CSVs carry units and the model's numbers."""
    out, _ = figures_dir
    header, rows = _read_csv(out / "free_bending.csv")
    assert header == ["theta [deg]", "f paper [MPa]", "f table1 [MPa]"]
    row70 = next(r for r in rows if float(r[0]) == 70.0)
    assert float(row70[1]) == pytest.approx(0.93733, abs=1e-5) and float(row70[2]) == pytest.approx(1.71917, abs=1e-5)

    header, rows = _read_csv(out / "max_payload.csv")
    assert header == ["w", "theta [deg]", "P [MPa]", "m_low [kg]", "m_max [kg]"]
    pick = {(r[0], float(r[1]), float(r[2])): r for r in rows}
    assert float(pick[("fem", 40.0, 2.0)][4]) == pytest.approx(float(fem.max_payload(2 * MPA, 40 * DEG)), rel=1e-9)
    assert float(pick[("uniform", 70.0, 3.5)][4]) == pytest.approx(19.737, abs=1e-3)
    assert {r[0] for r in rows} == {"uniform", "fem"} and {float(r[1]) for r in rows} == {40.0, 50.0, 60.0, 70.0}

    header, rows = _read_csv(out / "grasp_area.csv")
    assert header[:4] == ["m [kg]", "theta [deg]", "P_low [MPa]", "P_high [MPa]"]
    assert all("[" in h for h in header)
    assert {float(r[0]) for r in rows} == {2.0, 6.0, 10.0, 20.0}
    r = min((r for r in rows if float(r[0]) == 20.0), key=lambda r: abs(float(r[1]) - 70.0))
    lo, hi = fem.grasp_window(20.0, float(r[1]) * DEG)
    assert float(r[2]) == pytest.approx(float(lo) / MPA, rel=1e-9)
    assert float(r[3]) == pytest.approx(min(float(hi) / MPA, 4.0), rel=1e-9)
    Fv = np.array([float(r[5]), float(r[6])])
    assert np.all(Fv > 0)                                      # a held object is pressed, not pulled


def test_figures_bad_params_gives_one_line(tmp_path):
    """Check: interface — bad figure parameters are one line."""
    r = hydrogrip("figures", "--out", str(tmp_path / "x"), "--params", "nope")
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "nope" in r.stderr
    assert not (tmp_path / "x").exists()
