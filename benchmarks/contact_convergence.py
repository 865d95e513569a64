"""No verdict depends on a smoothing length: the ball body's outputs as both contact lengths shrink (issue 24, item 4).

The two regularisation lengths of the contact are halved three times each, together (ε_n, the normal penalty's
smoothing; z_s, the friction's pre-sliding length): ×1, ½, ¼, ⅛ of the defaults. Scenes:

* ``payload-test`` at its defaults (the paper's 20 kg on the stack of plates, 2.0 MPa: held) and at 80 kg (beyond
  every static window: dropped): held, dropped_at_s, gross sliding and pre-sliding, the worst margins;
* ``drop-test`` (the 2 kg ball at 60°, push raised 20 N every 0.5 s): the push at which it drops.

Run: ``python benchmarks/contact_convergence.py`` (project installed; 12 runs, a few minutes). Writes
``benchmarks/results/contact_convergence.csv`` and ``contact_convergence.md``.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

from hydrogrip import scenes
from hydrogrip.dynamics.plant import PlantParams
from hydrogrip.object_report import object_report

FACTORS = (1.0, 0.5, 0.25, 0.125)
OUT = Path(__file__).resolve().parent / "results"


def run(scene: str, f: float, **args) -> dict:
    base = PlantParams().ball
    P = PlantParams().with_overrides({"ball.eps_n": base.eps_n * f, "ball.z_s": base.z_s * f})
    r = scenes.run(scene, params=P, **args)
    rep = object_report(r.model, r.result)
    row = {"scene": scene, "args": " ".join(f"{k}={v:g}" for k, v in args.items()), "factor": f,
           "eps_n_m": base.eps_n * f, "z_s_m": base.z_s * f, "held": rep["held"], "dropped_at_s": rep["dropped_at_s"],
           "gross_slip_mm": rep["gross_slip_mm"], "presliding_mm": rep["presliding_mm"],
           "min_margin_slide_n": rep["min_margin_slide_n"], "min_margin_palm_n": rep["min_margin_palm_n"],
           "drop_push_n": r.metrics.get("drop_push_n")}
    print(row, file=sys.stderr, flush=True)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-drop-test", action="store_true", help="skip the (slower) drop-test rows")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = []
    for f in FACTORS:
        rows.append(run("payload-test", f))
        rows.append(run("payload-test", f, mass=80.0))
        if not a.no_drop_test:
            rows.append(run("drop-test", f))
    OUT.mkdir(exist_ok=True)
    with open(OUT / "contact_convergence.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fmt = lambda v: "—" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))  # noqa: E731
    lines = ["# Contact smoothing lengths: convergence of the body's verdicts", "",
             f"`python benchmarks/contact_convergence.py` — {len(rows)} runs, {time.perf_counter() - t0:.0f} s wall. "
             "ε_n and z_s scaled together by the factor (defaults 1e-5 m and 1e-4 m).", "",
             "| scene | args | factor | held | dropped at [s] | gross slip [mm] | pre-sliding [mm] | margin slide [N] "
             "| margin palm [N] | drop push [N] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r[k]) for k in ("scene", "args", "factor", "held", "dropped_at_s",
                                                            "gross_slip_mm", "presliding_mm", "min_margin_slide_n",
                                                            "min_margin_palm_n", "drop_push_n")) + " |")
    (OUT / "contact_convergence.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
