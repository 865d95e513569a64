"""The body's payload window under pressure control against the paper's static model (issue 24, item 3).

For each differential pressure P (2.0, 3.0, 3.5 MPa, the paper's), the ``payload-test`` scene (the fingers close at
P on the object on its support — the scene's stack of dumbbell plates, the paper's 20 kg object — the support
is lowered away, the hold lasts 10 s) is run over a coarse grid of masses; at 2.0 MPa the
240 mm sphere too (``--set ball.r=0.12 --set ball.x_c=0 --contact-angle-deg 45``), then the edges of the held set are bisected to ``TOL_KG``. A pressure-
controlled friction grasp has a *two-sided* window, as the static model's: a light ball cannot resist the
pressure and the pads slide over it, a
heavy one slides out (docs/paper_reproduction.md, "The payload window is two-sided"). Beside each edge: the
angle the body settled at (the last held mass's final bend) and the
static model's window [m_min, m_max] at that angle and P (FEM joint weights; the paper's eq. (29) friction
condition in the tip frame), and the same static model with its load point moved to where the body's contact sits
on the pad (``contact_fraction`` = the contact's s): the paper loads the tip end, the plates' rim bears a little
short of it.

Run: ``python benchmarks/payload_limit.py [--quick]`` (project installed; ~80 payload-test runs, 3–6 s each;
``--quick`` scans 2.0 MPa only). Writes ``benchmarks/results/payload_limit.csv`` and ``payload_limit.md``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from hydrogrip import scenes
from hydrogrip.dynamics.plant import PlantParams
from hydrogrip.dynamics.static_model import StaticModel, friction_bounds
from hydrogrip.object_report import object_report

PRESSURES_MPA = (2.0, 3.0, 3.5)
GRID_KG = (2.0, 5.0, 10.0, 15.0, 18.0, 20.0, 22.0, 24.0, 26.0, 30.0, 35.0, 40.0, 45.0, 50.0, 60.0, 80.0, 100.0, 130.0)
TOL_KG = 0.25
OUT = Path(__file__).resolve().parent / "results"


#: the objects: the scene's own (the plates) and the 240 mm sphere of the paper's FEM
PLATES_SETS = {"ball.r": 0.010, "ball.x_c": 0.115}   # payload-test's default object (hydrogrip.scenes_grasp.PLATES)
OBJECTS = {"plates": ({}, None),
           "sphere": ({"ball.r": 0.12, "ball.x_c": 0.0}, math.radians(45.0))}


def trial(mass: float, dp_mpa: float, obj: str = "plates") -> dict:
    """One payload-test run: held, the final bend [deg], Δp [MPa] and contact point s, the drop time [s] or None."""
    sets, theta_c = OBJECTS[obj]
    params = PlantParams.named().with_overrides(sets) if sets else None
    kw = {"theta_c": theta_c} if theta_c is not None else {}
    r = scenes.run("payload-test", params=params, mass=float(mass), dp_target=dp_mpa * 1e6, **kw)
    rep = object_report(r.model, r.result)
    # held = not dropped, and at rest at the end of the 10 s hold (a slowly sliding object is not a static hold)
    return {"object": obj, "mass_kg": float(mass), "dp_mpa": dp_mpa, "held": r.metrics["verdict"] == "held",
            "verdict": r.metrics["verdict"], "final_speed_mm_per_s": r.metrics["final_speed_mm_per_s"],
            "theta_deg": math.degrees(float(r.result.output("theta")[-1])),
            "contact_s": float(r.result.output("contact.s")[-1]),
            "height_mm": float(r.result.output("object.height")[-1]) * 1e3,
            "dp_final_mpa": float(r.result.output("dp")[-1]) / 1e6, "dropped_at_s": rep["dropped_at_s"],
            "slip_mm": rep["slip_mm"], "gross_slip_mm": rep["gross_slip_mm"],
            "min_clearance_mm": rep.get("min_clearance_mm")}


def body_frame_window(dp_mpa: float, t: dict) -> tuple[float, float]:
    """The paper's static balance (eq. (25), loaded at the body's contact point s) with its friction check (eq. (29))
    taken in the body's own contact frame — the normal from the contact point to the contact circle's centre, which
    on the pad face is the pad's normal (the paper's α = θ + θ0) and on the tip edge is not: the window [kg] at the
    trial's final bend and height, scanned at 0.01 kg."""
    import casadi as ca

    from hydrogrip.dynamics.components import ball

    sets, _ = OBJECTS[t["object"]]
    P = PlantParams.named().with_overrides(sets or PLATES_SETS)
    q, g = P.ball, P.gripper
    th = math.radians(t["theta_deg"])
    geo = ball.contact_geometry(th, P.w, g, -q.R_g + q.x_c, t["height_mm"] / 1e3)
    nx, ny = (float(ca.evalf(geo[k])) for k in ("nx", "ny"))
    ca_, sa = -nx, -ny                               # (cos α_b, sin α_b): the direction of F_v on the finger
    S = StaticModel.shared(g.replace(contact_fraction=t["contact_s"]), P.w)
    m = np.arange(0.0, 150.0, 0.01)
    Fx = np.ravel(S.contact_force(np.full_like(m, th), m, np.full_like(m, dp_mpa * 1e6)))
    Fy = m * g.g / g.n
    Fv, Fu = Fx * ca_ + Fy * sa, Fx * sa - Fy * ca_
    ok = np.minimum(*friction_bounds(Fv, Fu, g.mu_f)) >= 0
    return (float(m[ok].min()), float(m[ok].max())) if ok.any() else (float("nan"), float("nan"))


def edge(lo: float, hi: float, dp_mpa: float, held_at_lo: bool, log: list, obj: str) -> tuple[float, dict]:
    """Bisect between a mass ``lo`` whose verdict is ``held_at_lo`` and ``hi`` with the other verdict; returns the
    held side's mass within TOL_KG and its trial."""
    best = None
    while abs(hi - lo) > TOL_KG:      # (the lower edge bisects downwards: lo > hi)
        mid = 0.5 * (lo + hi)
        t = trial(mid, dp_mpa, obj)
        log.append(t)
        if t["held"] == held_at_lo:
            lo = mid
        else:
            hi = mid
        if t["held"]:
            best = t
    held_mass = lo if held_at_lo else hi
    return held_mass, best


def window(dp_mpa: float, log: list, obj: str = "plates") -> dict:
    grid = [trial(m, dp_mpa, obj) for m in GRID_KG]
    log.extend(grid)
    held = [t for t in grid if t["held"]]
    if not held:
        return {"object": obj, "dp_mpa": dp_mpa, "held_min_kg": None, "held_max_kg": None}
    i0 = grid.index(held[0])
    i1 = grid.index(held[-1])
    lo_mass, hi_mass = held[0]["mass_kg"], held[-1]["mass_kg"]
    lo_trial, hi_trial = held[0], held[-1]
    if i0 > 0:
        lo_mass, t = edge(grid[i0]["mass_kg"], grid[i0 - 1]["mass_kg"], dp_mpa, True, log, obj)
        lo_trial = t or lo_trial
    if i1 < len(grid) - 1:
        hi_mass, t = edge(grid[i1]["mass_kg"], grid[i1 + 1]["mass_kg"], dp_mpa, True, log, obj)
        hi_trial = t or hi_trial
    P = PlantParams.named()
    S = StaticModel.shared("paper", "fem")
    out = {"object": obj, "dp_mpa": dp_mpa, "held_min_kg": min(lo_mass, hi_mass), "held_max_kg": max(lo_mass, hi_mass)}
    for name, t in (("min", lo_trial), ("max", hi_trial)):
        th = math.radians(t["theta_deg"])
        s_lo, s_hi = (float(np.ravel(v)[0]) for v in S.payload_window(dp_mpa * 1e6, th))
        out[f"theta_at_{name}_deg"] = t["theta_deg"]
        out[f"s_at_{name}"] = t["contact_s"]
        out[f"static_min_at_{name}_kg"], out[f"static_max_at_{name}_kg"] = s_lo, s_hi
        Ss = StaticModel.shared(P.gripper.replace(contact_fraction=t["contact_s"]), P.w)
        c_lo, c_hi = (float(np.ravel(v)[0]) for v in Ss.payload_window(dp_mpa * 1e6, th))
        out[f"static_s_min_at_{name}_kg"], out[f"static_s_max_at_{name}_kg"] = c_lo, c_hi
        out[f"static_b_min_at_{name}_kg"], out[f"static_b_max_at_{name}_kg"] = body_frame_window(dp_mpa, t)
    return out


DOC = Path(__file__).resolve().parents[1] / "docs" / "paper_reproduction.md"
BEGIN, END = "<!-- payload_limit:begin -->", "<!-- payload_limit:end -->"


def doc_table(text: str) -> list[str]:
    """The table lines between the markers of docs/paper_reproduction.md (or of any text holding them)."""
    body = text.split(BEGIN, 1)[1].split(END, 1)[0]
    return [x for x in body.splitlines() if x.startswith("|")]


def write_doc_table(table: list[str]) -> None:
    """Put the table between the markers of docs/paper_reproduction.md (atomically: a temporary file, renamed)."""
    text = DOC.read_text()
    head, rest = text.split(BEGIN, 1)
    tail = rest.split(END, 1)[1]
    tmp = DOC.with_suffix(".md.tmp")
    tmp.write_text(head + BEGIN + "\n" + "\n".join(table) + "\n" + END + tail)
    tmp.replace(DOC)


def render(rows: list[dict], n_runs: int, wall: float) -> list[str]:
    """The markdown page of the windows ``rows`` (the dicts :func:`window` returns)."""
    lines = ["# Payload window of the object body under pressure control (payload-test) vs the static model", "",
             f"`python benchmarks/payload_limit.py` — {n_runs} payload-test runs, {wall:.0f} s wall "
             f"(bisection to {TOL_KG} kg). Every run: `benchmarks/results/payload_limit.csv`; the windows: "
             "`payload_limit.json` (`--render` rewrites this page and the docs' table from it). Held: not dropped, "
             "and at rest at the end of the 10 s hold (slower than 0.1 mm/s; a slowly sliding object counts as not "
             "held). Static windows: the paper's model at the bend the body settled at, loaded at the tip end (as "
             "printed), at the body's contact point s on the pad, and with its friction check in the body's contact "
             "frame (the normal from the contact point to the contact circle's centre).", "",
             "| object | Δp [MPa] | body holds [kg] | settled at [deg] (lower, upper edge) | contact s (lower, upper) | "
             "static window at the lower edge [kg]: tip / at s / body frame | static window at the upper edge [kg]: "
             "tip / at s / body frame | lower edge vs static min: tip / at s / body frame | upper edge vs static max: "
             "tip / at s / body frame |",
             "|---|---|---|---|---|---|---|---|---|"]
    pct = lambda a, b: (a - b) / b * 100 if b else float("nan")  # noqa: E731
    for w in rows:
        if w["held_min_kg"] is None:
            lines.append(f"| {w['object']} | {w['dp_mpa']:.1f} | none of {GRID_KG} | | | | | | |")
            continue
        lo = " / ".join(f"{pct(w['held_min_kg'], w[f'static{k}_min_at_min_kg']):+.1f} %" for k in ("", "_s", "_b"))
        hi = " / ".join(f"{pct(w['held_max_kg'], w[f'static{k}_max_at_max_kg']):+.1f} %" for k in ("", "_s", "_b"))
        win = lambda e: " / ".join(f"{w[f'static{k}_min_at_{e}_kg']:.2f} – {w[f'static{k}_max_at_{e}_kg']:.2f}"  # noqa: E731
                                   for k in ("", "_s", "_b"))
        lines.append(f"| {w['object']} | {w['dp_mpa']:.1f} | {w['held_min_kg']:.2f} – {w['held_max_kg']:.2f} | "
                     f"{w['theta_at_min_deg']:.1f}, {w['theta_at_max_deg']:.1f} | "
                     f"{w['s_at_min']:.3f}, {w['s_at_max']:.3f} | {win('min')} | {win('max')} | {lo} | {hi} |")
    return lines


def publish(rows: list[dict], n_runs: int, wall: float) -> list[str]:
    """Write payload_limit.json, payload_limit.md and the docs' table."""
    import json

    (OUT / "payload_limit.json").write_text(json.dumps({"runs": n_runs, "wall_s": wall, "windows": rows}, indent=1))
    lines = render(rows, n_runs, wall)
    (OUT / "payload_limit.md").write_text("\n".join(lines) + "\n")
    write_doc_table(lines[lines.index(next(x for x in lines if x.startswith("| object |"))):])
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2.0 MPa only")
    ap.add_argument("--render", action="store_true", help="rewrite the page and the docs' table from payload_limit.json")
    args = ap.parse_args(argv)
    if args.render:
        import json

        d = json.loads((OUT / "payload_limit.json").read_text())
        print("\n".join(publish(d["windows"], d["runs"], d["wall_s"])))
        return 0
    t0 = time.perf_counter()
    log, rows = [], []
    cases = [(P, "plates") for P in (PRESSURES_MPA[:1] if args.quick else PRESSURES_MPA)] + [(2.0, "sphere")]
    for P, obj in cases:
        w = window(P, log, obj)
        rows.append(w)
        print(w, file=sys.stderr, flush=True)
    wall = time.perf_counter() - t0
    OUT.mkdir(exist_ok=True)
    with open(OUT / "payload_limit.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=list(log[0]))
        wr.writeheader()
        wr.writerows(log)
    print("\n".join(publish(rows, len(log), wall)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
