"""The interface tables of docs/cosimulation.md, generated from the FMUs' modelDescription.xml so that the
guide cannot drift from what the FMUs declare.

The tables (inputs, outputs, continuous states, integer parameters of the default plant FMU, i.e.
``hydrogrip export-fmu`` with its defaults; inputs, outputs and discrete states of the default controller FMU)
are rendered from the modelDescription text itself (parsed with ElementTree), not from the spec, and go
between the markers ``<!-- BEGIN generated: ... -->`` and ``<!-- END generated -->`` of the guide::

    python -m hydrogrip.fmu.doc_tables              # print the tables
    python -m hydrogrip.fmu.doc_tables --write      # rewrite them in docs/cosimulation.md (atomically)
    python -m hydrogrip.fmu.doc_tables --check      # exit 1 if the guide's tables differ

No compiler is needed: the modelDescription is written from the spec as the exporter writes it.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["BEGIN", "END", "DOC", "tables", "default_model_descriptions", "replace_section", "current_section",
           "main"]

BEGIN = "<!-- BEGIN generated: python -m hydrogrip.fmu.doc_tables --write (from the modelDescription; do not edit) -->"
END = "<!-- END generated -->"
DOC = Path(__file__).resolve().parents[1] / "docs" / "cosimulation.md"


def _rows(md_xml: str):
    """``(kind, name, unit, causality, variability, start, description)`` of every variable of an FMI 2
    modelDescription; kind ∈ input, output, state, local, parameter, integer, discrete."""
    root = ET.fromstring(md_xml)
    svs = root.find("ModelVariables").findall("ScalarVariable")
    derivs = root.find("ModelStructure").find("Derivatives")
    states = set()
    if derivs is not None:
        for u in derivs.findall("Unknown"):
            der = svs[int(u.get("index")) - 1]
            states.add(int(der[0].get("derivative")))
    out = []
    for k, sv in enumerate(svs, start=1):
        t = sv[0]
        caus, var = sv.get("causality", "local"), sv.get("variability", "continuous")
        if t.tag in ("Integer", "Enumeration"):
            kind = "integer"
        elif k in states:
            kind = "state"
        elif caus in ("input", "output", "parameter"):
            kind = caus
        elif var == "discrete":
            kind = "discrete"
        else:
            kind = "local"
        out.append((kind, sv.get("name"), t.get("unit") or ("" if t.tag != "Real" else "1"), caus, var,
                    t.get("start", ""), sv.get("description", "")))
    return out


def _table(rows, head=("name", "unit", "start", "description")) -> str:
    def cell(s):
        return str(s).replace("|", "\\|").replace("\n", " ")

    L = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        L.append("| " + " | ".join(cell(c) for c in r) + " |")
    return "\n".join(L)


def tables(plant_md: str, controller_md: str) -> str:
    """The generated section (markdown) from the two modelDescriptions (FMI 2 text)."""
    P, C = _rows(plant_md), _rows(controller_md)

    def fmt(v):
        try:
            return f"{float(v):.4g}"
        except ValueError:
            return v

    def pick(rows, kind, start=True):
        return [(f"`{n}`", u, fmt(s) if start else "", d) for k, n, u, _, _, s, d in rows if k == kind]

    def nostart(rows):
        return [r[:2] + r[3:] for r in rows]

    parts = [BEGIN, "", "**Plant FMU** (`hydrogrip export-fmu` with its defaults: standard rung, object "
             "weight-contact, rest at zero command). Inputs:", "",
             _table(nostart(pick(P, "input", False)), ("name", "unit", "description")), "",
             "Outputs (start values are not declared: they are computed):", "",
             _table(nostart(pick(P, "output", False)), ("name", "unit", "description")), "",
             "Continuous states (with `init = steady-state` computed in initialisation mode; their start values "
             "are the exported start):", "",
             _table(nostart(pick(P, "state", False)), ("name", "unit", "description")), "", "Integer parameters (the initialisation mode):", "",
             _table([(n, s, d) for n, _, s, d in pick(P, "integer")], ("name", "start", "description")), "",
             f"Parameters: {sum(1 for r in P if r[0] == 'parameter')} (the model's, under its names, and "
             "`solver.*`); see the FMU's modelDescription for each one's unit, range and source.", "",
             "**Controller FMU** (`hydrogrip export-fmu --what controller`). Inputs:", "",
             _table(pick(C, "input")), "", "Outputs:", "",
             _table(nostart(pick(C, "output", False)), ("name", "unit", "description")), "",
             "Discrete states:", "", _table(pick(C, "discrete") + pick(C, "state")), "", END]
    return "\n".join(parts)


def default_model_descriptions() -> tuple[str, str]:
    """FMI 2 modelDescriptions of the default plant and controller FMUs (as ``hydrogrip export-fmu`` writes
    them with its defaults), without compiling."""
    from types import SimpleNamespace

    from hydrogrip.cmd_fmu import _model
    from hydrogrip.fmu import model_description as md
    from hydrogrip.fmu.spec import plant_spec

    args = SimpleNamespace(component=[], fidelity="standard", params="paper", sets=[], what="plant")
    model, meta = _model(args)
    ps = plant_spec(model, meta=meta)
    cs = _default_controller_spec(model)
    return md.model_description(ps, 2, []), md.model_description(cs, 2, [])


def _default_controller_spec(model):
    from hydrogrip import closed_loop, scenes
    from hydrogrip.fmu.controller import controller_spec

    sc = scenes.get("disturbance")
    a, _ = scenes.resolve_args(sc, {}, None)
    ctrl = closed_loop.make_controller(model, a)
    return controller_spec(ctrl, None)


def replace_section(text: str, section: str) -> str:
    if BEGIN not in text or END not in text:
        raise ValueError(f"{DOC} has no generated section (markers {BEGIN!r} … {END!r})")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + section + tail


def current_section(text: str) -> str:
    head, rest = text.split(BEGIN, 1)
    return BEGIN + rest.split(END, 1)[0] + END


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hydrogrip.fmu.doc_tables", description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help=f"rewrite the tables in {DOC.name}")
    g.add_argument("--check", action="store_true", help=f"exit 1 if the tables in {DOC.name} differ")
    a = ap.parse_args(argv)
    section = tables(*default_model_descriptions())
    if a.write:
        from hydrogrip.dynamics.simulate import write_atomic

        new = replace_section(DOC.read_text(), section)
        write_atomic(DOC, lambda f: f.write(new.encode()), mode="wb")
        print(f"wrote the interface tables into {DOC}")
        return 0
    if a.check:
        same = current_section(DOC.read_text()) == section
        print("the tables match the modelDescription" if same else f"the tables in {DOC} differ: run --write")
        return 0 if same else 1
    print(section)
    return 0


if __name__ == "__main__":
    sys.exit(main())
