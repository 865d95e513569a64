"""The test-suite audit (tests/audit.py) reads the Source:/Check: lines the way its docstring says."""

from __future__ import annotations

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import audit  # noqa: E402


def test_classify_reads_the_tags():
    """Check: interface — the audit's tag parser: independent kinds, consistency, interface, untagged, malformed."""
    assert audit.classify("Text.\n\nSource: paper — Fig. 8, 27 kg at 40°.") == "independent:paper"
    assert audit.classify("Source: analytic — closed form") == "independent:analytic"
    assert audit.classify("Check: consistency — two paths") == "consistency"
    assert audit.classify("Check: interface — errors") == "interface"
    assert audit.classify("no tag here") == "untagged"
    assert audit.classify("Source: vibes — trust me").startswith("bad:")
    s = audit.summary([("a", "independent:paper"), ("b", "consistency"), ("c", "interface"), ("d", "untagged")])
    assert (s["physics_numerics"], s["independent"], s["interface"]) == (3, 1, 1)
    assert abs(s["share_independent"] - 1 / 3) < 1e-15


def test_no_malformed_tags_in_the_suite():
    """Check: interface — every Source:/Check: line in the suite names a known kind."""
    rows = audit.collect(pathlib.Path(audit.__file__).resolve().parent)
    bad = [tid for tid, c in rows if c.startswith("bad:")]
    assert not bad, bad
