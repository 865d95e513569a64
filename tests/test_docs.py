"""The shipped documents stand alone: generated tables are current, nothing cites files outside the
repository, the paper is cited by its published numbers, and no committed file carries a machine path."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tracked_text_files():
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the list of shipped files is unknown")
    for rel in out.split():
        p = ROOT / rel
        if p.suffix in {".py", ".md", ".c", ".h", ".toml", ".csv", ".txt", ".xml"} and p.is_file():
            yield rel, p.read_text(encoding="utf-8", errors="replace")


def test_parameter_tables_are_generated_from_the_declarations():
    """Check: interface — docs/parameters.md's tables equal what the parameter declarations generate."""
    from hydrogrip import paramdoc

    text = paramdoc.DOC.read_text(encoding="utf-8")
    assert paramdoc.update(text) == text, "docs/parameters.md is out of date: run python -m hydrogrip.paramdoc"


def test_every_parameter_is_documented():
    """Check: interface — every declared plant parameter appears, with its unit, in docs/parameters.md."""
    from hydrogrip import paramdoc
    from hydrogrip.dynamics.plant import PlantParams

    text = paramdoc.DOC.read_text(encoding="utf-8")
    P = PlantParams()
    for group in P.GROUPS:
        ps = getattr(P, group)
        for name in ps.names():
            assert f"| `{group}.{name}` |" in text, f"{group}.{name}"


# names of files outside the repository that only the developers have, and the paper's LaTeX labels
_OUTSIDE = re.compile(r"\.\./shared|PARAMETERS\.md|DESIGN\.md|STYLE\.md")
_LABEL = re.compile(r"\b(?:eqs?|Eq|Fig|Figs)\. \(?[a-z]+_[a-z_0-9]+\)?")
# written with character classes so that this file does not itself carry the paths it looks for
_MACHINE = re.compile(r"(?<![\w.])/(?:w[o]rk|r[o]ot|h[o]me)/\w|/t[m]p/v[e]nv")


def test_shipped_files_cite_nothing_outside_the_repository():
    """Check: interface — no shipped file cites ../shared or the developers' design notes."""
    bad = [f"{rel}:{i + 1}" for rel, text in _tracked_text_files() if rel != "tests/test_docs.py"
           for i, line in enumerate(text.splitlines()) if _OUTSIDE.search(line)]
    assert not bad, bad[:20]


def test_the_paper_is_cited_by_its_published_numbers():
    """Check: interface — equations and figures are cited by number (eq. (25), Fig. 13), not by LaTeX labels."""
    bad = [f"{rel}:{i + 1}: {m.group(0)}" for rel, text in _tracked_text_files() if rel != "tests/test_docs.py"
           for i, line in enumerate(text.splitlines()) for m in [_LABEL.search(line)] if m]
    assert not bad, bad[:20]


def test_no_machine_paths_in_committed_files():
    """Check: interface — no committed file carries a path of the machine it was made on."""
    bad = [f"{rel}:{i + 1}" for rel, text in _tracked_text_files() if rel != "tests/test_docs.py"
           for i, line in enumerate(text.splitlines()) if _MACHINE.search(line)]
    assert not bad, bad[:20]
