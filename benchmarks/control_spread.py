"""Issue 26's targets with the noisy sensors over tune's spread: the push and the step at each spread variant.

``python benchmarks/control_spread.py [--laws C,C-fixed-oil] [--out benchmarks/results/control_spread]`` runs, for each
law (the columns of ``benchmarks/control_tables.py``) and each variant of the tuner's default spread at the design
point (60°, 2 kg ball), the ``disturbance`` scene (20 N for 1 s) and the ``step`` scene (60° → 65°) with
``sensors=noisy``, seed 0, and checks every figure against its target:

* push: max dip of the true angle ≤ 0.5°, back within 0.2° before the push ends (``back02_in_push_s`` < the push's
  1 s; the scenes' ``recovery_time_fine_s`` also counts the release transient and is listed beside it);
* hold: rms current noise ≤ 10 % of the hold current;
* step: overshoot ≤ 5 %, the ball's slide along the pads ``slip_mm`` ≤ 0.5 mm (the scenes' verdict bound), peak
  drive voltage ≤ 24 V.

Writes ``<out>.md`` (a table, each cell with ✓/✗ against its target) and ``<out>.json``. A variant whose rest state
does not exist (the body cannot be held there) is listed with the reason, not dropped silently.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

TARGETS = {"dip_deg": 0.5, "back02_s": 1.0, "noise_pct": 10.0, "overshoot_pct": 5.0, "step_slip_mm": 0.5,
           "step_peak_v": 24.0}


def variants():
    from hydrogrip.controllers.tuning import DEFAULT_SPREAD

    return list(DEFAULT_SPREAD)


def push_window(r) -> dict:
    """From a disturbance run: the largest |θ − θ_ref| during the push [deg], the time from the push's start after
    which |θ − θ_ref| ≤ 0.2° until the push ends (``back02_in_push_s``; 0 when it never left), and the largest
    deviation after the push ends (the release transient) [deg]."""
    import numpy as np

    sc = r.scene.defaults
    t0, t1 = float(sc["push_start"]), float(sc["push_start"]) + float(sc["push_duration"])
    t = r.result.t
    e = np.degrees(np.abs(r.result.output("theta") - r.extra["theta_ref"][0]))
    during = (t >= t0) & (t < t1)
    out = np.nonzero(during & (e > 0.2))[0]
    back = 0.0 if out.size == 0 else float(t[out[-1] + 1] - t0)
    return {"dip_in_push_deg": float(e[during].max()), "back02_in_push_s": back,
            "release_peak_deg": float(e[t >= t1].max())}


def run(laws, out_base):
    from control_tables import columns

    from hydrogrip import scenes
    from hydrogrip.controllers.tuning import spread_label, spread_values
    from hydrogrip.dynamics.simulate import write_atomic

    cols = columns()
    model = scenes.build_model("disturbance", overrides="oil=air,sensors=noisy")
    rows = []
    for law in laws:
        col = cols[law]
        for sp in variants():
            row = {"law": law, "variant": spread_label(sp)}
            try:
                ov = {k: v for k, v in spread_values(model, sp).items()}
                P = model.params.with_overrides(ov) if ov else model.params
                dr = scenes.run("disturbance", overrides="oil=air,sensors=noisy", params=P, seed=0, **col)
                d = dr.metrics
                row.update(push_window(dr))
                s = scenes.run("step", overrides="oil=air,sensors=noisy", params=P, seed=0, **col).metrics
                row.update(dip_deg=d["max_angle_deviation_deg"], back02_s=d["recovery_time_fine_s"],
                           noise_pct=d["current_noise_pct"], noise_a=d["current_noise_rms_a"],
                           p_noise_mpa=d["p_ref_noise_rms_mpa"], overshoot_pct=s["overshoot_pct"],
                           step_peak_v=s.get("peak_voltage_v"), step_slip_mm=s["slip_mm"],
                           step_verdict=s["verdict"])
                # the 0.2° target is back *before the push ends* (back02_in_push_s); recovery_time_fine_s (back02_s)
                # also counts the release transient and is listed, not judged
                row["met"] = {k: bool(row[k] <= lim) for k, lim in TARGETS.items() if k != "back02_s"}
                row["met"]["back02_in_push_s"] = bool(row["back02_in_push_s"] < TARGETS["back02_s"])
                row["all_met"] = all(row["met"].values())
            except Exception as e:  # noqa: BLE001 - a variant without a rest state is reported
                row["not_run"] = str(e).splitlines()[0][:160]
            print(row, file=sys.stderr)
            rows.append(row)
    lines = ["# Targets with the noisy sensors over tune's spread (60°, 2 kg ball, seed 0)", "",
             "`python benchmarks/control_spread.py` — disturbance (20 N, 1 s) and step (60° → 65°) scenes with "
             "`--component sensors=noisy --seed 0`, the law of each column of `benchmarks/control_tables.py`. "
             "Targets: dip ≤ 0.5°, back within 0.2° before the push ends (< 1 s), current noise ≤ 10 % of the hold "
             "current, step overshoot ≤ 5 %, step slide of the ball along the pads ≤ 0.5 mm, step peak drive voltage "
             "≤ 24 V.", "",
             "Columns: the largest deviation of the true angle over the run and during the push; the time from the "
             "push's start after which the angle stays within 0.2° until the push ends (the target) and, beside it, "
             "the scenes' `recovery_time_fine_s` (until it stays within 0.2° for good: it also counts the transient "
             "when the push is released, whose peak is the next column).", "",
             "| law | variant | dip [deg] | dip during the push [deg] | back within 0.2° in the push [s] "
             "| recovery_time_fine_s [s] | release peak [deg] | current noise [% of hold] | P_ref noise [MPa] "
             "| step overshoot [%] | step slide [mm] | step peak [V] |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def c(r, k, fmt):
        if k not in r:
            return "—"
        v = r[k]
        mark = "" if k not in r.get("met", {}) else (" ✓" if r["met"][k] else " ✗")
        return ("never" if isinstance(v, float) and math.isinf(v) else fmt.format(v)) + mark

    for r in rows:
        if "not_run" in r:
            lines.append(f"| {r['law']} | {r['variant']} | not run: {r['not_run']} | | | | | | | | | |")
            continue
        lines.append(f"| {r['law']} | {r['variant']} | {c(r, 'dip_deg', '{:.3f}')} | {r['dip_in_push_deg']:.3f} | "
                     f"{c(r, 'back02_in_push_s', '{:.3g}')} | {r['back02_s']:.3g} | {r['release_peak_deg']:.3f} | "
                     f"{c(r, 'noise_pct', '{:.1f}')} | {r['p_noise_mpa']:.4f} | {c(r, 'overshoot_pct', '{:.2f}')} | "
                     f"{c(r, 'step_slip_mm', '{:.3f}')} | {c(r, 'step_peak_v', '{:.2f}')} |")
    lines.append("")
    for law in laws:
        run_rows = [r for r in rows if r["law"] == law and "met" in r]
        lines.append(f"* {law}: {sum(r['all_met'] for r in run_rows)} of {len(run_rows)} variants meet every target"
                     + (f" ({sum(1 for r in rows if r['law'] == law) - len(run_rows)} not run)"
                        if len(run_rows) < sum(1 for r in rows if r["law"] == law) else ""))
    write_atomic(out_base + ".md", lambda fh: fh.write("\n".join(lines) + "\n"))
    write_atomic(out_base + ".json", lambda fh: fh.write(json.dumps(rows, indent=1, default=float)))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Issue 26's targets with the noisy sensors over tune's spread.")
    ap.add_argument("--laws", default="C,C-fixed-oil", help="columns of control_tables.py (default C,C-fixed-oil)")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "control_spread"), help="output path without suffix")
    args = ap.parse_args(argv)
    run([s.strip() for s in args.laws.split(",") if s.strip()], args.out)
    print(f"wrote {args.out}.md, {args.out}.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
