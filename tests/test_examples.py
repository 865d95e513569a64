"""Every script in examples/ runs (small sizes) and renders its figures.

Each example is executed as a user would run it (``python examples/NAME.py --small --out DIR``, a fresh
process with the Agg backend) and must exit 0 and write non-empty PNG files; the printed numbers are
checked against independent facts where the example states one (find_eqpt against the native steady
state; the Monte Carlo drop interval contains its own point estimate and lies in [0, 1]).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

CASES = {
    "disturbance_closed_loop": ["disturbance.png"],
    "pi_tuning": ["bode.png", "nyquist.png", "step.png", "sweep.png"],
    "monte_carlo": ["montecarlo_hist.png", "montecarlo_params.png"],
    "python_control": ["bode.png", "p_loop.png"],
}


def _run(script: Path, out: Path, *extra):
    env = dict(os.environ, MPLBACKEND="Agg", HYDROGRIP_EXAMPLES_SMALL="1")
    r = subprocess.run([sys.executable, str(script), "--small", "--out", str(out), *extra], env=env,
                       capture_output=True, text=True, timeout=None, cwd=str(script.parent))
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


@pytest.mark.parametrize("name", sorted(CASES))
def test_example_runs_and_plots(name, tmp_path):
    """Check: interface — the examples run and write figures."""
    out = tmp_path / name
    text = _run(EXAMPLES / f"{name}.py", out)
    for png in CASES[name]:
        data = (out / png).read_bytes()
        assert data[:4] == b"\x89PNG" and len(data) > 5000, png
    if name == "python_control":
        a, b = map(float, re.search(r"find_eqpt ([\d.]+) A, native ([\d.]+) A", text).groups())
        assert abs(a - b) <= 1e-6 * b
    if name == "monte_carlo":
        p, lo, hi = map(float, re.search(r"drop probability\s+([\d.]+) .*Wilson \[([\d.]+), ([\d.]+)\]", text).groups())
        assert 0 <= lo <= p <= hi <= 1
    if name == "disturbance_closed_loop":
        assert "push  20.0 N" in text


def test_every_example_is_tested():
    """Every example script is run here — except the FMU co-simulation one (``cosim_libcosim.py``, which takes
    an SSP archive and is run by ``tests/fmu/test_ssp.py`` with the FMU work).

    Check: interface — coverage of examples/"""
    scripts = {p.stem for p in EXAMPLES.glob("*.py") if not p.stem.startswith("_")}
    assert scripts - {"cosim_libcosim"} <= set(CASES), scripts - set(CASES)


# --- the design and calibration examples (registered here, after the table above, with their own tests) ---
CASES["design_optimisation"] = ["design_sweeps.png", "design_payload.png"]
CASES["calibration"] = ["calibration_fit.png"]


def _figures(out: Path, name: str):
    for png in CASES[name]:
        data = (out / png).read_bytes()
        assert data[:4] == b"\x89PNG" and len(data) > 5000, png


def test_design_optimisation_example(tmp_path):
    """Check: interface — examples/design_optimisation.py runs and writes its two figures; the optimum it prints
    improves on the paper's design and no restart or grid point of its verification is better."""
    text = _run(EXAMPLES / "design_optimisation.py", tmp_path)
    _figures(tmp_path, "design_optimisation")
    base, opt = map(float, re.search(r"paper's design: ([\d.]+) kg; optimum: ([\d.]+) kg", text).groups())
    assert opt > base > 0
    assert re.search(r"verification: [1-9]\d* restarts and [1-9]\d* grid slices, 0 better than the optimum", text)


def test_calibration_example(tmp_path):
    """Source: independent — the example's trace is a CVODES simulation with a known K_leak (3.0e-13 m³/(s·Pa))
    plus seeded noise. examples/calibration.py runs, writes its trace CSV and figure, and the 95 % interval it
    prints contains that true value while its estimate moved away from the 2.5e-13 start."""
    text = _run(EXAMPLES / "calibration.py", tmp_path)
    _figures(tmp_path, "calibration")
    assert (tmp_path / "trace.csv").read_text().startswith("t [s],")
    m = re.search(r"pump.K_leak: estimate ([\d.e+-]+) .*interval \[([\d.e+-]+), ([\d.e+-]+)\], truth ([\d.e+-]+)", text)
    est, lo, hi, truth = map(float, m.groups())
    assert truth == 3.0e-13
    assert lo <= truth <= hi
    assert abs(est - 2.5e-13) > 0.05 * 2.5e-13
