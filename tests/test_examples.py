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
