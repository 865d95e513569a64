"""Where a scene run's time goes, at the full model and at the registry default (issue 12, item 10).

Declared parameters: the fidelity study's quick scenes and horizons (``fidelity_study.CONFIGS["quick"]``), its
options (open loop: CVODES rtol 1e-8, 1 ms grid; closed loop: the scene's engine at 1 kHz), the rungs ``full`` and
the registry default; after one warm-up run (compilation, kept rest states), REPEATS runs under cProfile.

Buckets (cumulative time of these functions, per run): ``set-up`` = steady / rest state and the open-loop scenes'
steady-input search, controller construction, its steady state and the rate check; ``engine`` = the integration
(CVODES call, or the closed loop's compiled horizon loop) without the error estimates; ``error est.`` = the closed
loop's step-doubling estimates; ``outputs`` = the output function over the grid (open loop); ``metrics`` = the
scene's metrics and object report; ``other`` = the rest of ``scenes.run`` (argument checks, arrays, Python).
Each run has its own profile and every bucket is the median over the runs (``total`` is the sum of the
medians), so one preempted run does not show; cProfile adds its own cost per Python call, and the machine may be
shared: read the shares, not the absolute times. Run: ``python benchmarks/fidelity_profile.py [--repeats N]``; writes results/fidelity_profile.md.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log  # noqa: E402
from fidelity_study import CONFIGS  # noqa: E402

from hydrogrip import scenes  # noqa: E402
from hydrogrip.dynamics.simulate import SimOptions  # noqa: E402

#: bucket -> (file suffix, function name) pairs whose cumulative time counts in it (none nests in another bucket's)
BUCKETS = {
    "set-up": [("closed_loop.py", "_check_reference"), ("closed_loop.py", "_check_rate"),
               ("closed_loop.py", "make_controller"), ("control_law.py", "steady_state"),
               ("loop.py", "sample_inputs"), ("scenes.py", "_steady_input_where"), ("plant.py", "rest_state"),
               ("scenes.py", "_payload_hold"), ("scenes.py", "resolve_args")],
    "engine": [("loop.py", "_fixed_run"), ("simulate.py", "run")],
    "error est.": [("loop.py", "_sample_errors")],
    "outputs": [("simulate.py", "_outputs")],
    "metrics": [("closed_loop.py", "_metrics"), ("scenes.py", "open_loop_metrics"), ("scenes.py", "result_warnings"),
                ("scenes.py", "_payload_hold_metrics"), ("scenes.py", "_free_bending_metrics")],
}


def profile(scene: str, rung: str | None, t_end: float, repeats: int) -> dict:
    sc = scenes.get(scene)
    model = scenes.build_model(sc, rung)
    opts = None if sc.run is not None else SimOptions(rtol=1e-8, atol=1e-10, dt_out=1e-3)
    scenes.run(sc, model=model, options=opts, t_end=t_end)
    runs = []
    for _ in range(repeats):            # one profile per run: the median per bucket drops a preempted run
        pr = cProfile.Profile()
        pr.enable()
        scenes.run(sc, model=model, options=opts, t_end=t_end)
        pr.disable()
        stats = pstats.Stats(pr).stats
        one = {b: sum(ct for (f, _, n), (_, _, _, ct, _) in stats.items()
                      if any(f.endswith(s) and n == name for s, name in fns)) for b, fns in BUCKETS.items()}
        total = next(ct for (f, _, n), (_, _, _, ct, _) in stats.items() if f.endswith("scenes.py") and n == "run")
        one["other"] = max(0.0, total - sum(one.values()))
        runs.append(one)
    out = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    out["total"] = sum(out.values())
    out["n_states"] = model.n_states
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="profiled runs per scene and rung (after one warm-up)")
    a = ap.parse_args(argv)
    if not 1 <= a.repeats <= 100:
        print(f"--repeats = {a.repeats} must be a whole number in [1, 100]", file=sys.stderr)
        return 2
    names = list(BUCKETS) + ["other"]
    lines = ["# Where a scene run's time goes: full model vs registry default", "",
             "`python benchmarks/fidelity_profile.py` (cProfile, one profile per run after a warm-up, the median of "
             "each bucket over the runs; the fidelity study's quick horizons and options; shared 2-core machine: "
             "read the shares). Buckets: see the script's docstring.", "",
             "| scene | rung | states | total [ms] | " + " | ".join(f"{n} [ms] (share)" for n in names) + " |",
             "|---|---|---|---|" + "---|" * len(names)]
    for scene, t_end in CONFIGS["quick"]["scenes"].items():
        for rung in ("full", None):
            log(f"[fidelity_profile] {scene}/{rung or 'default'}")
            r = profile(scene, rung, t_end, a.repeats)
            lines.append(f"| {scene} | {rung or 'default'} | {r['n_states']} | {1e3 * r['total']:.1f} | " + " | ".join(
                f"{1e3 * r[n]:.1f} ({r[n] / r['total']:.0%})" for n in names) + " |")
    (RESULTS / "fidelity_profile.md").write_text("\n".join(lines) + "\n")
    log("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
