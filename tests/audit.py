"""Audit of the test suite: which tests compare with a source independent of the code they test.

Every test function states in its docstring what it checks against, on a line of its own:

``Source: <kind> — <what>``
    a physics or numerics test checked against an **independent** source. ``<kind>`` is one of
    ``analytic`` (a closed-form result or limit), ``paper`` (a number printed in Yamamoto et al. 2026,
    within a stated band), ``conservation`` (a conservation law or balance that the code does not impose
    by construction), ``independent`` (a second implementation written apart from the one tested: the
    numpy right-hand side, scipy, python-control, fmpy, a brute-force or finite-difference computation),
    ``tool`` (a tool the project did not write judges the artefact: fmpy's validator, valgrind).
``Check: consistency — <what>``
    a physics or numerics test that compares the code with itself (two paths through it, a regression
    band, a convergence study without an outside reference). Counted as physics, not independent.
``Check: interface — <what>``
    not a physics test: errors and messages, files and formats, the command line, determinism, caching.

A test without either line counts as a physics/numerics test **without** an independent source, so the
share this prints can only be pessimistic. Run ``python tests/audit.py`` (``--list`` names every test and
its tag, ``--untagged`` only those without one).
"""

from __future__ import annotations

import argparse
import ast
import pathlib
import re
import sys

KINDS = ("analytic", "paper", "conservation", "independent", "tool")
CHECKS = ("consistency", "interface")
_SOURCE = re.compile(r"^\s*Source:\s*([a-z-]+)\b", re.M)
_CHECK = re.compile(r"^\s*Check:\s*([a-z-]+)\b", re.M)


def classify(doc: str) -> str:
    """``independent:<kind>``, ``consistency``, ``interface``, ``untagged`` or ``bad:<text>``."""
    m = _SOURCE.search(doc)
    if m:
        return f"independent:{m.group(1)}" if m.group(1) in KINDS else f"bad:Source: {m.group(1)}"
    m = _CHECK.search(doc)
    if m:
        return m.group(1) if m.group(1) in CHECKS else f"bad:Check: {m.group(1)}"
    return "untagged"


def collect(root: pathlib.Path) -> list[tuple[str, str]]:
    """``(test id, class)`` for every ``test_*`` function in ``root``'s ``test_*.py`` files."""
    rows = []
    for f in sorted(root.rglob("test_*.py")):
        tree = ast.parse(f.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test"):
                rows.append((f"{f.relative_to(root.parent)}::{node.name}", classify(ast.get_docstring(node) or "")))
    return rows


def summary(rows) -> dict:
    physics = [c for _, c in rows if c != "interface"]
    indep = [c for c in physics if c.startswith("independent:")]
    by_kind = {k: sum(c == f"independent:{k}" for c in physics) for k in KINDS}
    return {
        "tests": len(rows),
        "interface": len(rows) - len(physics),
        "physics_numerics": len(physics),
        "independent": len(indep),
        "consistency": sum(c == "consistency" for c in physics),
        "untagged": sum(c == "untagged" for c in physics),
        "bad_tags": sum(c.startswith("bad:") for c in physics),
        "share_independent": len(indep) / len(physics) if physics else float("nan"),
        "by_kind": by_kind,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Share of physics/numerics tests checked against an independent source.")
    ap.add_argument("--list", action="store_true", help="print every test with its tag")
    ap.add_argument("--untagged", action="store_true", help="print the tests without a Source:/Check: line")
    args = ap.parse_args(argv)
    rows = collect(pathlib.Path(__file__).resolve().parent)
    if args.list or args.untagged:
        for tid, c in rows:
            if args.list or c in ("untagged",) or c.startswith("bad:"):
                print(f"{c:26s} {tid}")
    s = summary(rows)
    print(f"test functions: {s['tests']}  (interface: {s['interface']}, physics/numerics: {s['physics_numerics']})")
    print(f"physics/numerics against an independent source: {s['independent']} of {s['physics_numerics']} "
          f"= {100 * s['share_independent']:.1f} %  (consistency: {s['consistency']}, untagged: {s['untagged']}, "
          f"bad tags: {s['bad_tags']})")
    print("by kind: " + ", ".join(f"{k} {v}" for k, v in s["by_kind"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
