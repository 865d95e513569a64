"""The benchmark runner works and checks itself (``benchmarks/run.py --tiny``, seconds).

The tiny mode runs a token version of every study (work-precision on free-bending/minimal with the
scipy BDF and python-control baselines, a few extremes cases, the fidelity study on free-bending, the
horizon and finger scaling); each study asserts its own answers (reference agreement, steady states).
Here we check the JSON contract and the numbers that must hold in any mode.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--tiny", "--json", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    assert len(lines) == 1, p.stdout[-2000:]
    return json.loads(lines[0]), out, p.stderr


def test_json_has_the_numbers(tiny):
    """Check: interface — the benchmark summary carries its headline numbers."""
    s, out, _ = tiny
    for key in ("speedup_vs_scipy_bdf", "speedup_vs_python_control", "silent_failures", "fidelity_speedup"):
        assert isinstance(s[key], (int, float)) and not isinstance(s[key], bool), key
        assert math.isfinite(s[key]), key
    # the same object is written to the summary file
    assert json.loads((out / "summary_tiny.json").read_text())["silent_failures"] == s["silent_failures"]


def test_speedups_and_fidelity_are_physical(tiny):
    """Check: consistency — every Pareto entry's verdict follows from its own two times, and the recommended rung is
    never dearer than full."""
    s, _, _ = tiny
    # every Pareto verdict follows from its own two measured times (the bookkeeping is not a rubber stamp)
    assert s["pareto"], "no Pareto entries"
    for row in s["pareto"]:
        h, o = row["hydrogrip_s"], row["other_s"]
        assert row["on_front"] == (h is not None and (o is None or h <= o)), row
    at = s["speedup_at"]
    assert s["pareto_levels_on_front"] == sum(r["on_front"] for r in s["pareto"]
                                              if r["scene"] == at["scene"] and r["rung"] == at["rung"])
    assert s["fidelity_speedup"] >= 1.0      # the recommended rung is never dearer than full


def test_no_silent_failures(tiny):
    """No case × solver of the extremes matrix returns a wrong result without an error (the tiny matrix
    includes the fixed-step regression check for SF-1, fixed in simulate.py by 02b4f04).

    Source: independent — every extremes case is judged against its own tight reference or a clear error; none returns
    a wrong result silently.
    """
    s, _, _ = tiny
    assert s["silent_failures"] == 0, s["silent_failure_list"]
    assert s["silent_failure_list"] == []


def test_reference_pair_agrees(tiny):
    """The reference (cvodes 1e-11) and the independent check (scipy Radau on the numpy RHS) agree.

    Source: independent — scipy Radau on the hand-written numpy RHS against the CVODES reference, to 1e-8.
    """
    s, _, _ = tiny
    assert s["reference_checks"] and all(r["check_vs_cvodes_err"] <= 1e-8 for r in s["reference_checks"])


def test_outputs_written(tiny):
    """Check: interface — the benchmark writes its result files."""
    _, out, err = tiny
    for name in ("work_precision_tiny.csv", "extremes_tiny.csv", "fidelity_tiny.csv", "scaling_tiny.csv"):
        assert (out / name).stat().st_size > 100, name
    assert "work-precision" in err      # progress on stderr
