"""Fidelity study: each rung's cost and its error against the full model, for every registered scene.

Declared parameters: every scene of the registry over a shortened horizon (``CONFIGS``); rungs minimal,
standard, the registry's own default (rung + per-component overrides), the default with one of issue 12's
levels switched (relief valve off, thermal network on, weight-contact object) and full; open-loop scenes with
cvodes rtol 1e-8 and a 1 ms output grid, closed-loop scenes with their own engine (1 kHz samples).

Error: on each scene's judged outputs (``Scene.outputs``) at **every output sample** (both runs share the
grid), ``max |y_rung − y_full| / max |y_full|`` per output; the worst output counts. A coarser comparison
grid hides fast transients: on ``disturbance`` a 10 ms grid saw 0.7 % for the standard rung where the
1 ms grid sees 4.1 % (the Δp spike when the push ends), which is why the grid is the samples themselves.
Key metrics (``Scene.key_metrics``: the θ dip, peak Δp, friction margin, overshoot, ...): ``|m − m_full| /
|m_full|``. Both must be within 1 %: 1 % of θ's size is a lenient bound on a 1.3° dip (the ideal motor passes
it on ``disturbance`` with a dip 6 % too deep), the metrics catch that.

Cost (the study's main figure): the median wall time of ``scenes.run`` — everything a user waits for
(operating point, controller set-up and rate check, integration, outputs, metrics) — over ``repeats`` runs
after one warm-up run that pays the one-off compilations (listed separately as ``first_run_s``). The repeats
go in rounds, every rung of the scene once per round, so that a change of a shared machine's load falls on
every rung alike. Listed too: the median CPU time of the same runs (``cpu_s``, this process) and the engine's
own set-up + solve time. The recommended default is the cheapest rung within 1 % of full on both; speedup =
cost(full) / cost(recommended). Issue 12's figure (:func:`goal`) is the smallest of those speedups over every
scene; the summary's ``fidelity_speedup`` (:func:`headline`) is the registry default's over three scenes.

Self-checks: the full rung's error against itself is 0, every error is finite, and the registry's default is
within 1 % of the full model on its scene (the promise the registry makes). A rung a scene cannot use (its
``requires`` contradicts the rung) is listed as not applicable.
Run: ``python benchmarks/fidelity_study.py [tiny|quick|full] [--out DIR]`` (``--help``); ``benchmarks/run.py``
calls it too. Writes results/fidelity.csv and results/fidelity.md.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log, write_rows  # noqa: E402

from hydrogrip import scenes  # noqa: E402
from hydrogrip.dynamics.errors import InputError  # noqa: E402
from hydrogrip.dynamics.simulate import SimOptions  # noqa: E402

#: the named rungs, and "default": the scene registry's own default (rung + per-component overrides);
#: "full" stays last (the reference)
#: "default+COMP=LEVEL": the registry default with one of issue 12's levels switched, to say which scenes need
#: it: the relief valve off, the motor's two-node thermal network on, the ball as the weight-contact wall
#: instead of a body (scenes with an object only)
#: "default+motor=ideal", "default+motor=ideal,relief=none": the drive's current loop (τ_i) is the mode that
#: sets the closed loop's RK4 substeps (h·ρ ≤ 1.7 at 1 kHz gives 2); without it one substep is stable and within
#: the error control's tolerance, so these rungs are the candidates that can halve a closed-loop run
#: "default+fingers=n-fingers": every finger on its own; for horizontal-disturbance, whose default is the mirror
#: groups (fingers 1, {2, 4}, 3: exact by symmetry), it is what that reduction saves
RUNGS = ("minimal", "standard", "default", "default+relief=none", "default+thermal=two-node",
         "default+object=weight-contact", "default+motor=ideal", "default+motor=ideal,relief=none",
         "default+fingers=n-fingers", "full")
#: the switches of issue 12's own levels (the "which scenes need it" table)
ISSUE12_SWITCHES = ("relief=none", "thermal=two-node", "object=weight-contact")
TOL = 0.01
CONFIGS = {"tiny": dict(scenes={"free-bending": 1.0}, repeats=1),
           "quick": dict(scenes={"free-bending": 5.0, "pressure-step": 2.0, "payload-hold": 2.0,
                                 "disturbance": 3.0, "horizontal-disturbance": 3.0, "step": 2.0}, repeats=5),
           "full": dict(scenes={"free-bending": 10.0, "pressure-step": 5.0, "payload-hold": 5.0,
                                "disturbance": 5.0, "horizontal-disturbance": 5.0, "step": 5.0}, repeats=5),
           # the grasp scenes on the object body (issue 24, item 9): payload-test through the release into the hold,
           # grasp through the support's removal, drop-test to its drop; one timed repeat (they are long)
           "grasp": dict(scenes={"payload-test": 6.0, "grasp": 4.0, "drop-test": 16.0}, repeats=1,
                         rungs=("default+sensors=lag",))}
#: the scenes the issue names; ``fidelity_speedup`` in the summary is the smallest speedup over these
HEADLINE = ("free-bending", "payload-hold", "disturbance")


def _prepare(scene, rung, t_end):
    """Build the rung's model and run it once (the warm-up: one-off compilations, the kept rest states)."""
    sc = scenes.get(scene)
    base, _, switch = rung.partition("+")
    if switch.startswith("object=") and sc.object == "none":
        return dict(label=rung, na="the scene has no object")
    try:
        model = scenes.build_model(sc, None if base == "default" else base, switch or None)
    except InputError as e:
        return dict(label=rung, na=str(e))
    if base == "default" and switch and model.fidelity == scenes.fidelity_for(sc):
        return dict(label=rung, na="the registry default already has this level")
    opts = None if sc.run is not None else SimOptions(rtol=1e-8, atol=1e-10, dt_out=1e-3)
    t0 = time.perf_counter()
    try:
        r = scenes.run(sc, model=model, options=opts, t_end=t_end)
    except InputError as e:     # the scene refuses the level (payload-test without the body)
        return dict(label=rung, na=str(e))
    first = time.perf_counter() - t0
    res = r.result
    out = {name: np.asarray(res.output(name)) for name in sc.outputs}
    metrics = {k: r.metrics[k] for k in sc.key_metrics}
    allm = _all_numbers(r)
    fid = model.fidelity.as_dict()
    label = rung if rung != "default" else "default (" + ",".join(f"{k}={v}" for k, v in fid.items() if k != "object") + ")"
    if switch:
        label = f"default + {switch}"
    return dict(t=np.asarray(res.t), out=out, metrics=metrics, allm=allm, first=first, label=label, n_states=model.n_states,
                engine_name=res.stats.get("engine", res.stats.get("solver")),
                substeps=res.stats.get("substeps_max", ""), steps=res.stats.get("steps", ""),
                walls=[], cpus=[], engines=[], _run=(sc, model, opts, t_end))


#: numbers of the JSON that are not results of the model: the run's own timing
SKIP_NUMBERS = ("wall", "engine")
#: final rates and speeds, zero at rest: a relative error of two numbers near 0 says nothing (the final state's
#: *values* are compared instead)
RATE_WORDS = ("rate_final", "velocity_final", "final_speed")


def _all_numbers(sr) -> dict:
    """Every number the scene's JSON reports about the run: its metrics (peaks included) and, with an object, the
    object block (held, dropped_at_s, slip, margins, ...); booleans as 0/1, None left out."""
    from hydrogrip.object_report import object_report

    out = {}
    blocks = [("", sr.metrics or {})]
    rep = object_report(sr.model, sr.result)
    if rep:
        blocks.append(("object.", rep))
    for pre, blk in blocks:
        for k, v in blk.items():
            if k.startswith(SKIP_NUMBERS) or any(w in k for w in RATE_WORDS):
                continue
            if isinstance(v, bool):
                out[pre + k] = float(v)
            elif isinstance(v, (int, float)) and v is not None and np.isfinite(v):
                out[pre + k] = float(v)
    return out


def all_metric_errors(r, full) -> dict:
    """Relative error of every number of the JSON (:func:`_all_numbers`) against the full rung's, for the numbers
    both report; a number whose full value is 0 is compared absolutely."""
    ref = full["allm"]
    return {k: abs(v - ref[k]) / (abs(ref[k]) if ref[k] != 0 else 1.0) for k, v in r["allm"].items() if k in ref}


def _time_once(r):
    """One timed ``scenes.run`` of a prepared rung: wall time, CPU time of this process, engine time."""
    sc, model, opts, t_end = r["_run"]
    t0, c0 = time.perf_counter(), time.process_time()
    out = scenes.run(sc, model=model, options=opts, t_end=t_end)
    r["walls"].append(time.perf_counter() - t0)
    r["cpus"].append(time.process_time() - c0)
    r["engines"].append(out.result.stats["wall_solve_s"] + out.result.stats["wall_setup_s"])
    r["stats"] = out.result.stats


def _run_scene(scene, t_end, repeats, extra=()):
    """Every rung of one scene, timed in rounds: each round runs every rung once, in turn, so that a change of
    the machine's load during the study falls on all rungs alike rather than on the rungs timed at that moment."""
    runs = {}
    for rung in RUNGS[:-1] + tuple(extra) + RUNGS[-1:]:
        log(f"[fidelity] {scene}/{rung}")
        runs[rung] = _prepare(scene, rung, t_end)
    live = [r for r in runs.values() if "na" not in r]
    for _ in range(repeats):
        for r in live:
            _time_once(r)
    for r in live:
        r["wall"], r["cpu"], r["engine"] = (statistics.median(r[k]) for k in ("walls", "cpus", "engines"))
        del r["_run"]
    return runs


def _error(r, full, scale="size"):
    """Per output: max |y − y_full| over the samples, relative to the output's size (``max |y_full|``, the
    criterion) or to its excursion (``ptp(y_full)``, how well the *response* is reproduced)."""
    if r["t"].shape != full["t"].shape or np.max(np.abs(r["t"] - full["t"])) > 1e-9:
        raise AssertionError("fidelity: a rung's output grid differs from the full model's")
    out = {}
    for k, yf in full["out"].items():
        s = np.max(np.abs(yf)) if scale == "size" else np.ptp(yf)
        out[k] = float(np.max(np.abs(r["out"][k] - yf)) / max(s, 1e-300))
    return out


def metric_errors(r, full) -> dict:
    """Relative error of each key metric against the full rung's; an angle metric also passes within 1e-4 deg
    (the criterion of tests/test_scene_defaults.py): the load-feedforward law holds the sideways push to a
    0.0018 deg dip, where 1 % would be 2e-5 deg, far below anything the scene can mean."""
    ref = full["metrics"]
    return {k: abs(v - ref[k]) / max(abs(ref[k]), 1e-300) if not (k.endswith("_deg") and abs(v - ref[k]) <= 1e-4)
            else 0.0 for k, v in r["metrics"].items()}


def run(mode="quick"):
    cfg = CONFIGS[mode]
    rows, recs = [], {}
    for scene, t_end in cfg["scenes"].items():
        extra = tuple(cfg.get("rungs", ()))
        runs = _run_scene(scene, t_end, cfg["repeats"], extra)
        full = runs["full"]
        mine = []
        order = RUNGS[:-1] + extra + RUNGS[-1:]
        for rung in order:
            r = runs[rung]
            if "na" in r:
                mine.append(dict(all_metric_err=None, worst_metric="",
                                 scene=scene, rung=rung, n_states="", engine="", substeps="", steps="",
                                 first_run_s=None, wall_s=None, cpu_s=None,
                                 engine_s=None, err_vs_full=None, metric_err=None, per_metric="",
                                 per_output="not applicable: " + r["na"],
                                 per_output_of_excursion=""))
                continue
            errs, exc = _error(r, full), _error(r, full, "excursion")
            merr = metric_errors(r, full)
            aerr = all_metric_errors(r, full)
            worst = max(aerr, key=aerr.get) if aerr else ""
            mine.append(dict(all_metric_err=aerr.get(worst), worst_metric=worst, scene=scene, rung=r["label"], n_states=r["n_states"], engine=r["engine_name"],
                             substeps=r["substeps"], steps=r["steps"],
                             first_run_s=r["first"], wall_s=r["wall"], cpu_s=r["cpu"], engine_s=r["engine"],
                             err_vs_full=max(errs.values()), metric_err=max(merr.values(), default=0.0),
                             per_metric=";".join(f"{k}={v:.3g}" for k, v in merr.items()),
                             per_output=";".join(f"{k}={v:.3g}" for k, v in errs.items()),
                             per_output_of_excursion=";".join(f"{k}={v:.3g}" for k, v in exc.items())))
        rows += mine
        assert mine[-1]["err_vs_full"] == 0.0
        assert all(np.isfinite(row["err_vs_full"]) for row in mine if row["err_vs_full"] is not None)
        # the registry's default must itself be within 1 % of the full model (what the scene promises)
        default = mine[order.index("default")]
        if mode != "grasp":
            assert default["err_vs_full"] <= TOL and default["metric_err"] <= TOL, \
                f"{scene}: registry default is {default['err_vs_full']:.3g} / {default['metric_err']:.3g} from full"
        cands = [row for row in mine if row["err_vs_full"] is not None and row["err_vs_full"] <= TOL
                 and row["metric_err"] <= TOL]
        best = min(cands, key=lambda row: row["wall_s"]) if cands else mine[-1]
        # which of issue 12's levels the scene needs: the default with the level switched, within 1 % or not
        needs = {}
        for rung, row in zip(order, mine):
            if "+" in rung and rung.partition("+")[2] in ISSUE12_SWITCHES:
                comp = rung.partition("+")[2]
                needs[comp] = None if row["err_vs_full"] is None else dict(
                    err=row["err_vs_full"], metric_err=row["metric_err"], per_metric=row["per_metric"],
                    within=bool(row["err_vs_full"] <= TOL and row["metric_err"] <= TOL),
                    wall_vs_default=row["wall_s"] / default["wall_s"])
        recs[scene] = dict(recommended=best["rung"], registry_default=default["rung"],
                           speedup_vs_full=mine[-1]["wall_s"] / best["wall_s"],
                           default_speedup_vs_full=mine[-1]["wall_s"] / default["wall_s"],
                           engine_speedup_vs_full=mine[-1]["engine_s"] / max(best["engine_s"], 1e-9),
                           cpu_speedup_vs_full=mine[-1]["cpu_s"] / max(best["cpu_s"], 1e-9),
                           default_engine_speedup_vs_full=mine[-1]["engine_s"] / max(default["engine_s"], 1e-9),
                           err=best["err_vs_full"], default_err=default["err_vs_full"],
                           default_metric_err=default["metric_err"], needs=needs)
    return rows, recs


def headline(recs, key="default_speedup_vs_full") -> float:
    """The smallest speedup of the registry default over the full model on the named scenes (end to end;
    ``key="default_engine_speedup_vs_full"``: the integrator's set-up + solve only)."""
    vals = [recs[s][key] for s in HEADLINE if s in recs]
    return min(vals) if vals else float("nan")


def goal(recs, key="speedup_vs_full") -> float:
    """Issue 12's figure: the smallest, over every scene of the study, of the cheapest adequate rung's speedup
    over the full model (``key="cpu_speedup_vs_full"``: on CPU time; ``"engine_speedup_vs_full"``: engine)."""
    vals = [rec[key] for rec in recs.values()]
    return min(vals) if vals else float("nan")


def write(rows, recs, mode, outdir=None):
    outdir = Path(outdir or RESULTS)
    suffix = {"tiny": "_tiny", "grasp": "_grasp"}.get(mode, "")
    write_rows(outdir / f"fidelity{suffix}.csv", rows)
    if mode == "tiny":
        return
    g = lambda v, f=".3g": "–" if v is None else format(v, f)  # noqa: E731
    lines = [f"# Fidelity study ({mode})", "",
             "Error = max over the scene's outputs of max|y_rung − y_full| / max|y_full| at every output sample "
             "(open loop: cvodes rtol 1e-8, 1 ms grid; closed loop: the scene's engine, 1 kHz). **Cost = median wall "
             "time of `scenes.run`** (everything a user waits for: operating point, controller set-up and rate check, "
             "the run, outputs, metrics) over the repeats, after a warm-up run (`first run` includes one-off "
             "compilation). The repeats go in rounds, every rung once per round, so a change of the machine's load "
             "falls on all rungs alike. Second figures: `CPU` = the median CPU time of the same runs (this "
             "process; less sensitive to a shared machine), `engine` = the integrator's own set-up + solve. "
             "`substeps` = the closed loop's largest RK4 substeps per sample; `steps` = CVODES steps (open loop).", "",
             "Key metrics error = max over the scene's key metrics of |m − m_full| / |m_full|; a rung counts as within "
             "1 % when both errors are. The column 'of its excursion' divides the output error by the output's "
             "peak-to-peak instead of its size: pointwise, every rung without the sensors' lags is ~5 % of the θ dip "
             "off on the hold-and-push scenes (a slight shift in time), while the dip itself (a key metric) agrees "
             "to 0.1 % with entrained-air oil. **What the 1 % covers**: the scene's judged outputs (`Scene.outputs`, "
             "pointwise) and its key metrics (`Scene.key_metrics`). Every other number of the scene's JSON — its "
             "metrics, peaks included, and the object block — is compared too (`all JSON numbers`: the worst "
             "relative error and which number), reported but not part of the criterion.", "",
             "| scene | rung | states | engine | substeps / steps | first run [s] | wall [s] | CPU [s] | engine [s] | "
             "err vs full | key metrics err | all JSON numbers: worst err (which) | per output (of its size) | "
             "per output (of its excursion) | per key metric |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['rung']} | {r['n_states']} | {r['engine']} | "
                     f"{r['substeps'] if r['substeps'] != '' else r['steps']} | {g(r['first_run_s'])} | "
                     f"{g(r['wall_s'])} | {g(r['cpu_s'])} | {g(r['engine_s'])} | {g(r['err_vs_full'], '.2g')} | "
                     f"{g(r['metric_err'], '.2g')} | {g(r['all_metric_err'], '.2g')} ({r['worst_metric']}) | "
                     f"{r['per_output']} | {r['per_output_of_excursion']} | "
                     f"{r['per_metric']} |")
    lines += ["", f"## Recommendation (cheapest model within {TOL:.0%} of full on the outputs and on the scene's key "
              "metrics, by wall time)", "",
              "| scene | cheapest within 1 % | err | speedup vs full (wall) | CPU | engine only | registry default | "
              "its err | its speedup (wall) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for sc, rec in recs.items():
        lines.append(f"| {sc} | **{rec['recommended']}** | {rec['err']:.2g} | {rec['speedup_vs_full']:.3g}× | "
                     f"{rec['cpu_speedup_vs_full']:.3g}× | {rec['engine_speedup_vs_full']:.3g}× | "
                     f"{rec['registry_default']} | {rec['default_err']:.2g} | {rec['default_speedup_vs_full']:.3g}× |")
    lines += ["", f"Issue 12's goal (the cheapest adequate level of every scene ≥ 3× cheaper than full, on the wall "
              f"time above): the smallest speedup over the {len(recs)} scenes is **{goal(recs):.3g}×** "
              f"({'met' if goal(recs) >= 3.0 else 'not met'}; on CPU time {goal(recs, 'cpu_speedup_vs_full'):.3g}×, "
              f"on engine time {goal(recs, 'engine_speedup_vs_full'):.3g}×).", "",
              f"`fidelity_speedup` (summary) = smallest registry-default speedup over {', '.join(HEADLINE)}: "
              f"{headline(recs):.3g}× (the registry default, not the cheapest adequate rung)."]
    switches = list(ISSUE12_SWITCHES)
    lines += ["", "## Which scenes need issue 12's levels (the registry default with one level switched, against full)",
              "", "A level is *needed* when switching it takes the default outside 1 % of the full model on the outputs "
              "or the key metrics. Cell: needed / not needed, output err, key-metric err, wall time vs the default.", "",
              "| scene | " + " | ".join(switches) + " |", "|---|" + "---|" * len(switches)]
    for sc, rec in recs.items():
        cells = []
        for sw in switches:
            n = rec["needs"].get(sw)
            cells.append("n/a" if n is None else
                         f"{'not needed' if n['within'] else '**needed**'} ({n['err']:.2g}, {n['metric_err']:.2g}; "
                         f"{n['wall_vs_default']:.2f}×)")
        lines.append(f"| {sc} | " + " | ".join(cells) + " |")
    lines += ["", "Hose, viscosity and joint stops have one level each (the laminar hose; viscosity from `oil.T` by "
              "the Walther curve, a parameter; the smooth stops at −5° and 150°, a part of every finger level): "
              "always on, nothing to skip."]
    (outdir / f"fidelity{suffix}.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Fidelity study: each rung's cost and error against the full model, "
                                             "for every scene; writes results/fidelity.{csv,md} (tiny: fidelity_tiny.csv).")
    ap.add_argument("mode", nargs="?", default="quick", choices=sorted(CONFIGS),
                    help="horizons and repeats (CONFIGS): tiny (free-bending 1 s), quick (default), full, grasp "
                         "(payload-test, grasp, drop-test on the body; writes fidelity_grasp.{csv,md})")
    ap.add_argument("--out", default=None, help="folder for the result files (default: benchmarks/results)")
    a = ap.parse_args(argv)
    rows, recs = run(a.mode)
    write(rows, recs, a.mode, a.out)
    if recs:
        log(f"issue 12's figure (cheapest adequate, every scene, wall): {goal(recs):.3g}x; "
            f"CPU {goal(recs, 'cpu_speedup_vs_full'):.3g}x; summary fidelity_speedup {headline(recs):.3g}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
