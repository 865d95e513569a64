"""The native-log summariser (hydrogrip/cmdutil.py ``native_log``) holds CasADi's warnings back also when a
program points ``sys.stderr`` at the stream it yields (what ``benchmarks/run.py`` does for its progress lines):
in Python, CasADi writes its warnings through ``sys.stderr``, not to file descriptor 2."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = r"""
import sys
import casadi as ca
from hydrogrip.cmdutil import native_log

z, p = ca.MX.sym("z"), ca.MX.sym("p")
rf = ca.rootfinder("op", "newton", ca.Function("g", [z, p], [ca.sqrt(z - p)]), {"error_on_fail": False})
with native_log("probe") as (stream, held):
    saved, sys.stderr = sys.stderr, stream
    try:
        for _ in range(200):
            rf(0.0, 1.0)          # Newton from outside the square root's domain: "NaN detected" each call
        print("python line", file=sys.stderr)
    finally:
        sys.stderr = saved
"""


def test_casadi_warnings_through_the_yielded_stream_are_summarised():
    """Check: interface — 200 CasADi "NaN detected" warnings written while ``sys.stderr`` is the yielded stream
    give one summary line with the count 200; Python's own line still reaches stderr."""
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    lines = r.stderr.splitlines()
    assert "python line" in lines
    assert sum("NaN detected" in ln for ln in lines) == 1, r.stderr
    assert any(ln.startswith("probe: native solver log: 200 line(s) held back") for ln in lines), r.stderr
    assert any(ln.strip().startswith("200 × CasADi") for ln in lines), r.stderr
