"""Fidelity search: every cheaper combination of component levels a scene admits, against the full model.

``fidelity_study.py`` times a fixed list of rungs. This script asks the wider question behind issue 12's goal
(the cheapest adequate level of every scene ≥ 3× cheaper than full): is there *any* combination of levels,
at or below the scene's registry default, that stays within 1 % of the full model and runs ≥ 3× faster?

Search, per scene:
1. every single switch of one component to a cheaper level than the scene's default (the order of
   :data:`CHEAPER`), built through the scene registry (so a scene's requirements apply: a switch the scene
   turns back into its default is not a candidate);
2. every combination of two or more of the single switches that stayed within 1 % (a switch that alone takes
   the scene outside 1 % is not combined further: two simplifications do not repair each other's error, and a
   rung that relied on such a cancellation would not be a model one could trust).

Criterion and cost are the fidelity study's own (:mod:`fidelity_study`): the worst output's
``max |y − y_full| / max |y_full|`` at every output sample and the key metrics' relative errors, both within
1 %; cost = the median wall time of ``scenes.run`` over ``--repeats`` rounds (every candidate once per round,
after a warm-up run). Listed too: the model's states, the CasADi instructions of one right-hand side (with the
parameter-only part hoisted out, as the closed loop runs it) and the engine's own count of right-hand-side
evaluations (closed loop: with its error estimates; CVODES: without its Jacobians), so that the cost can be
read as arithmetic × evaluations (``Minstr``: their product in millions).

Writes results/fidelity_search.{csv,md}. Run ``python benchmarks/fidelity_search.py [--scenes a,b]
[--repeats N]`` (``--help``); the quick horizons of ``fidelity_study.CONFIGS``; about 10 minutes for all six
scenes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import fidelity_study as fs  # noqa: E402
from common import RESULTS, log, write_rows, write_text_atomic  # noqa: E402

from hydrogrip import scenes  # noqa: E402

#: each component's levels from the cheapest to the most detailed (the object is the scene's: not searched)
CHEAPER = {"motor": ("ideal", "current-loop", "rl"), "pump": ("ideal", "leakage"),
           "oil": ("incompressible", "constant-bulk", "air"), "reservoir": ("tank", "membrane"),
           "fingers": ("quasi-static", "lumped", "mirror", "n-fingers"), "sensors": ("ideal", "lag"),
           "relief": ("none", "valve"), "thermal": ("off", "two-node")}
GOAL = 3.0


def single_switches(scene: str) -> list[str]:
    """``COMP=LEVEL`` for every level cheaper than the scene's default, per component."""
    fid = scenes.fidelity_for(scenes.get(scene)).as_dict()
    out = []
    for comp, order in CHEAPER.items():
        out += [f"{comp}={lvl}" for lvl in order[:order.index(fid[comp])]]
    return out


def _within(row) -> bool:
    return row["err_vs_full"] <= fs.TOL and row["metric_err"] <= fs.TOL


def _measure(scene, rungs, t_end, repeats, full=None):
    """Prepare (build + warm-up) and time ``rungs`` of one scene in rounds; rows with errors against ``full``
    (the prepared full rung, or the first rung of ``rungs`` when it is ``"full"``)."""
    prepared, seen = {}, set()
    for rung in rungs:
        log(f"[fidelity-search] {scene}/{rung}")
        r = fs._prepare(scene, rung, t_end)
        if "na" in r:
            continue
        model = r["_run"][1]
        key = tuple(sorted(model.fidelity.as_dict().items()))
        if key in seen:             # the registry turned this switch into a model already in the list
            continue
        seen.add(key)
        r["instructions"] = model.derived.ode_hoisted[1].n_instructions()
        r["fidelity"] = model.fidelity.as_dict()
        prepared[rung] = r
    live = list(prepared.values())
    for _ in range(repeats):
        for r in live:
            fs._time_once(r)
    for r in live:
        r["wall"] = statistics.median(r["walls"])
        del r["_run"]
    ref = full if full is not None else prepared["full"]
    rows = []
    for rung, r in prepared.items():
        merr = fs.metric_errors(r, ref)
        rhs = int(r["stats"]["rhs"])     # the last timed run's count (the same every run)
        rows.append(dict(scene=scene, rung=rung, n_states=r["n_states"], instructions=r["instructions"],
                         engine=r["engine_name"], evaluations=rhs,
                         minstr=r["instructions"] * rhs / 1e6, wall_s=r["wall"],
                         err_vs_full=max(fs._error(r, ref).values()), metric_err=max(merr.values(), default=0.0)))
    return prepared, rows


def search(scene: str, t_end: float, repeats: int):
    """Stage 1 (full, default and the single switches) and stage 2 (combinations of the adequate singles)."""
    singles = single_switches(scene)
    prepared, rows = _measure(scene, ["full", "default"] + [f"default+{s}" for s in singles], t_end, repeats)
    ok = [r["rung"].partition("+")[2] for r in rows if r["rung"].startswith("default+") and _within(r)]
    combos = []
    for k in range(2, len(ok) + 1):
        for group in itertools.combinations(ok, k):
            comps = [s.partition("=")[0] for s in group]
            if len(set(comps)) == len(comps):
                combos.append("default+" + ",".join(group))
    if combos:
        # the full rung is timed again with the combinations, so that their ratios come from the same rounds
        _, more = _measure(scene, ["full"] + combos, t_end, repeats, full=prepared["full"])
        full_again = next(r for r in more if r["rung"] == "full")
        scale = next(r for r in rows if r["rung"] == "full")["wall_s"] / full_again["wall_s"]
        for r in more:
            if r["rung"] != "full":
                r["wall_s"] *= scale    # onto the first rounds' clock
                rows.append(r)
    full_wall = next(r for r in rows if r["rung"] == "full")["wall_s"]
    for r in rows:
        r["speedup"] = full_wall / r["wall_s"]
        r["within_1pct"] = _within(r)
    return rows


def write(rows, outdir: Path):
    write_rows(outdir / "fidelity_search.csv", rows)
    L = ["# Fidelity search: every cheaper combination of levels, against the full model", "",
         "`python benchmarks/fidelity_search.py` (the quick horizons of the fidelity study). Candidates: the scene's "
         "registry default with one component switched to any cheaper level, then every combination of the single "
         "switches that stayed within 1 %. Criterion and cost as in `fidelity.md`: worst output error at every "
         "sample and key-metric error both ≤ 1 %; cost = median wall time of `scenes.run` over the rounds "
         "(combinations timed in a second set of rounds with the full rung again, and put on the first rounds' "
         "clock by the full rung's ratio). `instructions` = CasADi instructions of one right-hand side (parameter-only "
         "part hoisted, as the closed loop runs it); `evaluations` = right-hand sides the engine evaluated "
         "(closed loop: with its error estimates; CVODES: without its Jacobians); `Minstr` = instructions × "
         "evaluations / 10⁶.", "",
         "| scene | cheapest within 1 % | its speed-up vs full | candidates | within 1 % | fastest candidate overall "
         "(its error) | goal ≥ 3× |", "|---|---|---|---|---|---|---|"]
    by_scene = {}
    for r in rows:
        by_scene.setdefault(r["scene"], []).append(r)
    verdict = {}
    for sc, rs in by_scene.items():
        cands = [r for r in rs if r["rung"] != "full"]
        good = [r for r in cands if r["within_1pct"]]
        best = max(good, key=lambda r: r["speedup"])
        fastest = max(cands, key=lambda r: r["speedup"])
        verdict[sc] = best["speedup"]
        L.append(f"| {sc} | {best['rung']} | **{best['speedup']:.2f}×** | {len(cands)} | {len(good)} | "
                 f"{fastest['rung']} {fastest['speedup']:.2f}× ({fastest['err_vs_full']:.2g} / {fastest['metric_err']:.2g}) | "
                 f"{'met' if best['speedup'] >= GOAL else 'not met'} |")
    L += ["", f"Smallest over the scenes of the cheapest adequate combination's speed-up: **{min(verdict.values()):.2f}×** "
          f"(goal ≥ {GOAL:g}×).", "", "## Every candidate", "",
          "| scene | rung | states | instructions / RHS | engine | evaluations | Minstr | wall [s] | speed-up | "
          "output err | key-metric err | within 1 % |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sc, rs in by_scene.items():
        for r in sorted(rs, key=lambda r: -r["speedup"]):
            L.append(f"| {sc} | {r['rung']} | {r['n_states']} | {r['instructions']} | {r['engine']} | {r['evaluations']} | "
                     f"{r['minstr']:.1f} | {r['wall_s']:.4f} | {r['speedup']:.2f}× | {r['err_vs_full']:.2g} | {r['metric_err']:.2g} | "
                     f"{'yes' if r['within_1pct'] else 'no'} |")
    write_text_atomic(outdir / "fidelity_search.md", "\n".join(L) + "\n")
    return verdict


def main(argv=None) -> int:
    cfg = fs.CONFIGS["quick"]
    ap = argparse.ArgumentParser(description="Search every cheaper combination of component levels per scene for "
                                             "the cheapest one within 1 % of the full model; writes "
                                             "results/fidelity_search.{csv,md}.")
    ap.add_argument("--scenes", default=",".join(cfg["scenes"]),
                    help=f"comma-separated scenes (default: {','.join(cfg['scenes'])})")
    ap.add_argument("--repeats", type=int, default=3, help="timed rounds per candidate (default 3, at least 1)")
    ap.add_argument("--out", default=None, help="folder for the result files (default: benchmarks/results)")
    a = ap.parse_args(argv)
    names = [s for s in a.scenes.split(",") if s]
    bad = [s for s in names if s not in cfg["scenes"]]
    if bad or a.repeats < 1:
        print(f"fidelity_search: --scenes must name scenes of the quick study ({', '.join(cfg['scenes'])}) and "
              f"--repeats must be >= 1; got {a.scenes!r}, {a.repeats}", file=sys.stderr)
        return 2
    rows = []
    for sc in names:
        rows += search(sc, cfg["scenes"][sc], a.repeats)
    verdict = write(rows, Path(a.out or RESULTS))
    for sc, v in verdict.items():
        log(f"[fidelity-search] {sc}: cheapest adequate {v:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
