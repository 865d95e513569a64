"""The parameter tables of ``docs/parameters.md``, generated from the parameter declarations.

Every parameter is declared once, with its unit, valid range, description, source and whether it is an
estimate (:func:`hydrogrip.dynamics.parameters.param`). This module renders those declarations as the
tables between the ``BEGIN``/``END`` markers of ``docs/parameters.md``, so the document cannot drift from
the code (``tests/test_docs.py`` checks it)::

    python -m hydrogrip.paramdoc            # rewrite the tables in docs/parameters.md
    python -m hydrogrip.paramdoc --check    # exit 1 if the document is out of date
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

__all__ = ["BEGIN", "END", "DOC", "render", "update", "main"]

BEGIN = "<!-- BEGIN GENERATED PARAMETER TABLES (python -m hydrogrip.paramdoc) -->"
END = "<!-- END GENERATED PARAMETER TABLES -->"
DOC = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int) or (isinstance(v, float) and v.is_integer() and abs(v) < 1e6):
        return f"{int(v)}"
    return f"{v:.4g}"


def _source(text: str) -> str:
    """A declaration's source as the document shows it: references to this document become section links."""
    text = re.sub(r"docs/parameters\.md ?§", "§", text)
    return text.replace("|", "/")


def _table(prefix: str, ps) -> list[str]:
    from hydrogrip.dynamics.parameters import describe

    rows = [f"**{prefix}** (`{type(ps).__name__}`)", "",
            "| name | value | unit | valid range | estimate | description | source |",
            "|---|---|---|---|---|---|---|"]
    for r in describe(ps):
        rows.append(f"| `{prefix}.{r['name']}` | {_fmt(r['value'])} | {r['unit']} | {r['range']} | "
                    f"{'**yes**' if r['estimate'] else 'no'} | {r['description']} | {_source(r['source'])} |")
    return rows + [""]


def render() -> str:
    """The generated block (markers included)."""
    from hydrogrip.dynamics.plant import PlantParams

    P = PlantParams()
    out = [BEGIN, ""]
    for group in P.GROUPS:
        out += _table(group, getattr(P, group))
    try:
        from hydrogrip.controllers.control_law import AngleGains, ControllerParams, PressureGains
    except ImportError:  # pragma: no cover - controllers are part of the package
        pass
    else:
        out += ["Controller parameters (set per scene, `--kp`/`--ki` on the command line):", ""]
        for name, cls in (("controller", ControllerParams), ("angle", AngleGains), ("pressure", PressureGains)):
            out += _table(name, cls())
    out.append(END)
    return "\n".join(out)


def update(text: str) -> str:
    """``text`` with its generated block replaced by :func:`render`."""
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{DOC}: the markers {BEGIN!r} … {END!r} are missing")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + render() + tail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hydrogrip.paramdoc",
                                 description="Regenerate the parameter tables of docs/parameters.md.")
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/parameters.md is out of date")
    args = ap.parse_args(argv)
    old = DOC.read_text(encoding="utf-8")
    new = update(old)
    if args.check:
        if new != old:
            print(f"{DOC.name} is out of date: run python -m hydrogrip.paramdoc", file=sys.stderr)
            return 1
        return 0
    if new != old:
        tmp = DOC.with_suffix(".md.tmp")
        tmp.write_text(new, encoding="utf-8")
        tmp.replace(DOC)
        print(f"updated {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
