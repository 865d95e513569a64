"""Every study in ``benchmarks/`` imports and answers ``--help`` without running.

Two defects this guards against, both found by hand: ``fidelity_bound.py`` failed on import for a whole round
(it imported a function the fidelity study had renamed), and four studies ignored ``--help`` and ran, overwriting
their committed results. The studies themselves are too long for the suite (``run.py --tiny`` is tested in
``test_benchmarks.py``); this only starts each one.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
#: modules the studies import, not studies
LIBRARIES = {"common.py", "numpy_rhs.py"}
STUDIES = sorted(p.name for p in BENCH.glob("*.py") if p.name not in LIBRARIES)


def _results_state():
    res = BENCH / "results"
    return {p: p.stat().st_mtime_ns for p in res.rglob("*") if p.is_file()} if res.is_dir() else {}


@pytest.mark.parametrize("script", STUDIES)
def test_study_answers_help_without_running(script):
    """Check: interface — ``python benchmarks/<study> --help`` exits 0 with a usage line, and no result file
    changes; an unknown option exits 2."""
    before = _results_state()
    env = dict(os.environ, MPLBACKEND="Agg")
    p = subprocess.run([sys.executable, str(BENCH / script), "--help"], capture_output=True, text=True, cwd=ROOT,
                       timeout=120, env=env)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.lstrip().startswith("usage:"), p.stdout[:500]
    assert _results_state() == before, f"{script} --help wrote to benchmarks/results"
    bad = subprocess.run([sys.executable, str(BENCH / script), "--no-such-option"], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, env=env)
    assert bad.returncode == 2, (bad.returncode, bad.stderr[-1000:])
    assert _results_state() == before, f"{script} with a bad option wrote to benchmarks/results"
