"""The body FMU's rest states against the native rule's, the table of docs/cosimulation.md
(``python benchmarks/fmu_body_rest.py --help``).

The plant FMU with the ball body (``export_fmu`` of the 2 kg ball held at 60°, FMI 2) is initialised in fmpy,
co-simulation and model exchange, with ``object.m`` (and ``i_cmd``) set before Initialization Mode; θ is read in
Initialization Mode (the FMU computes it there) and compared with the native rule's rest
(:meth:`PlantModel.rest_state`, :mod:`hydrogrip.dynamics.rest_select`). Each row also gives the friction margin
μ_s F_n + F_t [N] and the bristle deflection |z| relative to its pre-sliding limit ball.z_s at the rest (a
sticking grasp has margin > 0 and |z|/z_s < 1), and the C's Newton solves (from its log). The worst differences
are over the reads in Initialization Mode and after ExitInitializationMode.

``--write`` records every figure at full precision in ``benchmarks/results/fmu_body_rest.json`` and rewrites the
table between the markers of docs/cosimulation.md; ``--check`` re-runs and exits 1 when a rest differs from the
record by more than 1e-9 rad or the table differs from the record's rendering. Below the table: the 60 N push on
the 2 kg hold in model exchange and co-simulation against the native run, of the excursion.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RECORD = os.path.join(HERE, "results", "fmu_body_rest.json")
DOC = os.path.join(ROOT, "docs", "cosimulation.md")
BEGIN = "<!-- fmu_body_rest: begin (written by benchmarks/fmu_body_rest.py --write; do not edit) -->"
END = "<!-- fmu_body_rest: end -->"

#: (ball mass [kg], current: "2 kg" = the exported 2 kg ball's 60° hold current, "own" = the mass's own 60° one)
CASES = ((0.5, "2 kg"), (2.0, "2 kg"), (3.0, "2 kg"), (5.0, "2 kg"), (10.0, "2 kg"), (5.0, "own"), (10.0, "own"))
#: a re-run rest may differ from the record by this much [rad] (deterministic solves; last bits of another libm)
ATOL_RAD = 1e-9


def _fmu_rest(path, kind, starts):
    """(θ [rad] read in Initialization Mode or NaN, θ after ExitInitializationMode or NaN, Newton solves or None)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unz = extract(path)
    msgs = []
    cb = fmi2CallbackFunctions()
    log = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: msgs.append(msg.decode()))
    cb.logger = log
    f = (FMU2Slave if kind == "CS" else FMU2Model)(guid=md.guid, unzipDirectory=unz, modelIdentifier="hydrogrip_plant",
                                                    instanceName="rest")
    f.instantiate(callbacks=cb)
    try:
        f.setDebugLogging(True, ["logEvents"])
        f.setupExperiment(startTime=0.0)
        f.setReal([vr[k] for k in starts], [float(v) for v in starts.values()])
        f.enterInitializationMode()
        try:
            th_init = float(f.getReal([vr["finger.theta"]])[0])
            f.exitInitializationMode()
            th_run = float(f.getReal([vr["finger.theta"]])[0])
        except FMICallException:
            th_init = th_run = math.nan
    finally:
        f.freeInstance()
    solves = None
    for m in msgs:
        g = re.search(r"(\d+) Newton solves", m)
        if g:
            solves = int(g.group(1))
    return th_init, th_run, solves


def measure_push(path, model, x0, u0) -> dict:
    """The 2 kg ball held at 60°, a 60 N downward push on [0.1, 0.6) s, 1 s: model exchange (fmpy CVode, rtol
    1e-10) and co-simulation (the FMU's Rosenbrock, 1 ms, rtol 1e-8) against the native run
    (``check.compare_with_native``, as tests/fmu/test_body_fmu.py); per output max |FMU − native| divided by the
    native run's excursion max |native − native(0)|."""
    import numpy as np

    from hydrogrip.dynamics.simulate import InputSchedule
    from hydrogrip.fmu import check

    outs = ("theta", "dp", "omega", "slip_margin")
    sched = InputSchedule({"i_cmd": float(u0[model.index("u", "i_cmd")]), "F_d": [(0.0, 0.0), (0.1, 60.0), (0.6, 0.0)]})
    native, runs = check.compare_with_native(path, model, x0, sched, 1.0, outputs=outs)
    exc = {n: float(np.max(np.abs(native.output(n) - native.output(n)[0]))) for n in outs}
    return {"excursion": exc, "runs": {r.kind: {n: r.max_abs_error[n] / exc[n] for n in outs} for r in runs}}


def measure() -> dict:
    from hydrogrip.dynamics.errors import InputError
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
    from hydrogrip.fmu.export import export_fmu
    from hydrogrip.fmu.spec import plant_spec

    model = PlantModel(Fidelity.named("standard", object="body"), PlantParams())
    x0, u0 = model.operating_point(math.radians(60.0))
    act = model.index("u", "i_cmd")
    with tempfile.TemporaryDirectory() as tmp:
        path = str(export_fmu(plant_spec(model, x0, u0), os.path.join(tmp, "body.fmu"), 2))
        rows = []
        for mass, current in CASES:
            p = model.param_vector({"object.m": mass})
            i = float(u0[act]) if current == "2 kg" else \
                float(model.operating_point(math.radians(60.0), p=p)[1][act])
            try:
                x, u = model.rest_state(i, p=p)
                th_nat = float(x[model.index("x", "finger.theta")])
                y = model.outputs_at(x, u, p)
                margin = float(y["contact.margin_slide"])
                z_rel = float(abs(x[model.index("x", "contact.z")]) / p[model.index("p", "ball.z_s")])
            except InputError:
                th_nat = margin = z_rel = math.nan
            row = dict(mass_kg=mass, current=current, i_cmd_A=i, native_rad=th_nat, margin_N=margin, z_over_zs=z_rel)
            for kind in ("CS", "ME"):
                th_init, th_run, solves = _fmu_rest(path, kind, {"object.m": mass, "i_cmd": i})
                row[f"{kind}_init_rad"], row[f"{kind}_run_rad"], row[f"{kind}_solves"] = th_init, th_run, solves
            rows.append(row)
        push = measure_push(path, model, x0, u0)
    return {"rests": rows, "push": push}


def _deg(v):
    return "none" if not math.isfinite(v) else f"{math.degrees(v):.6f}"


def _diff(a, b):
    if not (math.isfinite(a) and math.isfinite(b)):
        return "both refuse" if not (math.isfinite(a) or math.isfinite(b)) else "**one refuses**"
    return f"{abs(a - b):.1e}"


def render(rows) -> str:
    head = ("| m [kg] | i_cmd [A] | native rest [°] | FMU CS, in Initialization Mode [°] | CS − native, worst [rad] | "
            "ME − native, worst [rad] | friction margin [N] | bristle z / z_s | C Newton solves |")
    out = [head, "|" + "---|" * 9]
    for r in rows:
        worst_cs = max((abs(r["CS_init_rad"] - r["native_rad"]), abs(r["CS_run_rad"] - r["native_rad"]))) \
            if math.isfinite(r["native_rad"]) and math.isfinite(r["CS_init_rad"]) else math.nan
        worst_me = max((abs(r["ME_init_rad"] - r["native_rad"]), abs(r["ME_run_rad"] - r["native_rad"]))) \
            if math.isfinite(r["native_rad"]) and math.isfinite(r["ME_init_rad"]) else math.nan
        cs = _diff(r["CS_init_rad"], r["native_rad"]) if not math.isfinite(worst_cs) else f"{worst_cs:.1e}"
        me = _diff(r["ME_init_rad"], r["native_rad"]) if not math.isfinite(worst_me) else f"{worst_me:.1e}"
        cur = f"{r['i_cmd_A']:.4f} ({'the 2 kg 60° hold' if r['current'] == '2 kg' else 'its own 60° hold'})"
        margin = "–" if not math.isfinite(r["margin_N"]) else f"{r['margin_N']:.2f}"
        zr = "–" if not math.isfinite(r["z_over_zs"]) else f"{r['z_over_zs']:.3f}"   # |z| / z_s
        out.append(f"| {r['mass_kg']:g} | {cur} | {_deg(r['native_rad'])} | {_deg(r['CS_init_rad'])} | {cs} | {me} | "
                   f"{margin} | {zr} | {r['CS_solves'] if r['CS_solves'] is not None else '–'} |")
    return "\n".join(out)


def render_push(push) -> str:
    e = push["excursion"]
    names = (("theta", "θ"), ("dp", "Δp"), ("omega", "ω"), ("slip_margin", "friction margin"))
    runs = "; ".join(f"{'model exchange (fmpy CVode, rtol 1e-10)' if k == 'ModelExchange' else 'co-simulation (the FMU’s Rosenbrock, 1 ms, rtol 1e-8)'}"
                     f" {', '.join(f'{lab} {v[n]:.1e}' for n, lab in names)}" for k, v in push["runs"].items())
    return (f"A 60 N downward push on [0.1, 0.6) s on the 2 kg ball held at 60° (excursion θ {math.degrees(e['theta']):.3f}°, "
            f"Δp {e['dp'] / 1e6:.4f} MPa, ω {e['omega']:.4f} rad/s, friction margin {e['slip_margin']:.3f} N), max |FMU − native| "
            f"of the excursion: {runs}.")


def doc_block(rec) -> str:
    return f"{BEGIN}\n{render(rec['rests'])}\n\n{render_push(rec['push'])}\n{END}"


def write_doc(rec, doc=DOC):
    text = open(doc, encoding="utf-8").read()
    new = re.sub(re.escape(BEGIN) + r".*?" + re.escape(END), lambda _: doc_block(rec), text, flags=re.S)
    if new == text and doc_block(rec) not in text:
        raise SystemExit(f"{doc}: markers {BEGIN!r} … {END!r} not found")
    tmp = doc + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(new)
    os.replace(tmp, doc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--write", action="store_true", help="measure, record benchmarks/results/fmu_body_rest.json and "
                   "rewrite the table of docs/cosimulation.md")
    g.add_argument("--render", action="store_true", help="rewrite the table of docs/cosimulation.md from the "
                   "record, without measuring")
    g.add_argument("--check", action="store_true", help="measure and exit 1 if a rest differs from the record by "
                   f"more than {ATOL_RAD:g} rad or the table is not the record's")
    a = ap.parse_args(argv)
    if a.render:
        write_doc(json.load(open(RECORD, encoding="utf-8")))
        return 0
    got = measure()
    if a.write:
        os.makedirs(os.path.dirname(RECORD), exist_ok=True)
        with open(RECORD, "w", encoding="utf-8") as fh:
            json.dump(got, fh, indent=1)
        write_doc(got)
    print(render(got["rests"]) + "\n\n" + render_push(got["push"]))
    if a.check:
        rec = json.load(open(RECORD, encoding="utf-8"))
        bad = []
        for r, q in zip(got["rests"], rec["rests"]):
            for k in ("native_rad", "CS_init_rad", "ME_init_rad"):
                a_, b_ = r[k], q[k]
                if math.isfinite(a_) != math.isfinite(b_) or (math.isfinite(a_) and abs(a_ - b_) > ATOL_RAD):
                    bad.append(f"m = {r['mass_kg']:g} kg ({r['current']}): {k} {a_!r} against the record's {b_!r}")
        if doc_block(rec) not in open(DOC, encoding="utf-8").read():
            bad.append("docs/cosimulation.md: the table is not the record's (run --write)")
        for b in bad:
            print(b, file=sys.stderr)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
