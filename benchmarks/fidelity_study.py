"""Fidelity study: each rung's cost and its error against the full model, per scene.

Declared parameters: scenes free-bending (10 s), payload-hold (5 s), disturbance (closed loop, 5 s, the
scene's own engine); rungs minimal, standard, full; solver cvodes rtol 1e-8 for the open-loop scenes
(median of 3 solves); error on each scene's judged outputs (``Scene.outputs``) on a 10 ms grid:
``max |y_rung − y_full| / max |y_full|`` per output, the worst output counts. The recommended default is
the cheapest rung within 1 %; cost = setup + solve wall time (what a user waits for; a rest state's solve
alone can round to 0), speedup = cost(full) / cost(recommended); the solve-only ratio is listed too.

Self-check: the full rung's error against itself is 0 and every error is finite (the steady-state
agreement of the rungs with the static model is tested in tests/dynamics; free-bending's slowest mode has a
~22 s time constant, so the scenes' horizons are transients).
Writes results/fidelity.csv and results/fidelity.md.
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log, write_rows  # noqa: E402

from hydrogrip import scenes  # noqa: E402
from hydrogrip.dynamics.simulate import SimOptions  # noqa: E402

#: the named rungs, and "default": the scene registry's own default (rung + per-component overrides);
#: "full" stays last (the reference)
RUNGS = ("minimal", "standard", "default", "full")
CONFIGS = {"tiny": dict(scenes={"free-bending": 1.0}, repeats=1),
           "quick": dict(scenes={"free-bending": 5.0, "payload-hold": 2.0, "disturbance": 3.0}, repeats=3),
           "full": dict(scenes={"free-bending": 10.0, "payload-hold": 5.0, "disturbance": 5.0}, repeats=3)}


def _run(scene, rung, t_end, repeats):
    sc = scenes.get(scene)
    model = scenes.build_model(sc, None if rung == "default" else rung)
    opts = None if sc.run is not None else SimOptions(rtol=1e-8, atol=1e-10, dt_out=1e-2)
    solves, setups = [], []
    for _ in range(repeats):
        r = scenes.run(sc, model=model, options=opts, t_end=t_end)
        solves.append(r.result.stats["wall_solve_s"])
        setups.append(r.result.stats["wall_setup_s"])
    res = r.result
    g = np.round(np.arange(0.0, t_end + 1e-9, 1e-2), 9)
    idx = np.searchsorted(np.round(res.t, 9), g)
    out = {name: np.asarray(res.output(name))[np.minimum(idx, len(res.t) - 1)] for name in sc.outputs}
    fid = model.fidelity.as_dict()
    label = rung if rung != "default" else "default (" + ",".join(f"{k}={v}" for k, v in fid.items() if k != "object") + ")"
    return dict(model=model, out=out, solve=statistics.median(solves), setup=statistics.median(setups), label=label,
                n_states=model.n_states, engine=res.stats.get("engine", res.stats.get("solver")))


def run(mode="quick"):
    cfg = CONFIGS[mode]
    rows, recs = [], {}
    for scene, t_end in cfg["scenes"].items():
        runs = {}
        for rung in RUNGS:
            log(f"[fidelity] {scene}/{rung}")
            runs[rung] = _run(scene, rung, t_end, cfg["repeats"])
        full = runs["full"]
        for rung in RUNGS:
            r = runs[rung]
            errs = {k: float(np.max(np.abs(r["out"][k] - full["out"][k])) / max(np.max(np.abs(full["out"][k])), 1e-300))
                    for k in full["out"]}
            worst = max(errs.values())
            rows.append(dict(scene=scene, rung=r["label"], n_states=r["n_states"], engine=r["engine"],
                             setup_s=r["setup"], solve_s=r["solve"], err_vs_full=worst,
                             per_output=";".join(f"{k}={v:.3g}" for k, v in errs.items())))
        assert rows[-1]["err_vs_full"] == 0.0
        mine = rows[-len(RUNGS):]
        # the registry's default must itself be within 1 % of the full model (what the scene promises)
        assert mine[RUNGS.index("default")]["err_vs_full"] <= 0.01, f"{scene}: registry default is not within 1 %"
        cands = [row for row in mine if row["err_vs_full"] <= 0.01]
        cost = lambda row: row["setup_s"] + row["solve_s"]  # noqa: E731 - what a user waits for
        best = min(cands, key=cost)
        recs[scene] = dict(recommended=best["rung"], speedup_vs_full=cost(rows[-1]) / max(cost(best), 1e-9),
                           speedup_solve_only=rows[-1]["solve_s"] / max(best["solve_s"], 1e-9),
                           err=best["err_vs_full"])
        assert all(np.isfinite(row["err_vs_full"]) for row in mine)
    return rows, recs


def write(rows, recs, mode, outdir=None):
    outdir = Path(outdir or RESULTS)
    suffix = "_tiny" if mode == "tiny" else ""
    write_rows(outdir / f"fidelity{suffix}.csv", rows)
    if mode == "tiny":
        return
    lines = [f"# Fidelity study ({mode})", "",
             "Error = max over the scene's outputs of max|y_rung − y_full| / max|y_full| (10 ms grid); cost = "
             "median solve wall time (open loop: cvodes rtol 1e-8; disturbance: the scene's closed-loop engine).", "",
             "| scene | rung | states | engine | setup [s] | solve [s] | err vs full | per output |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['rung']} | {r['n_states']} | {r['engine']} | {r['setup_s']:.3g} | "
                     f"{r['solve_s']:.3g} | {r['err_vs_full']:.2g} | {r['per_output']} |")
    lines += ["", "## Recommendation (cheapest model within 1 % of full; `default` is the scene registry's own default)", "",
              "| scene | recommended default_fidelity | err vs full | speedup vs full (setup+solve) | solve only |",
              "|---|---|---|---|---|"]
    for sc, rec in recs.items():
        lines.append(f"| {sc} | **{rec['recommended']}** | {rec['err']:.2g} | {rec['speedup_vs_full']:.3g}× | "
                     f"{rec['speedup_solve_only']:.3g}× |")
    (outdir / "fidelity.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    mode = sys.argv[1] if len(sys.argv) > 1 else "quick"
    rows, recs = run(mode)
    write(rows, recs, mode)
    log(recs)
