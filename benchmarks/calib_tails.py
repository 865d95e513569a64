"""The coverage study's worst misses, examined: is it the estimated noise level, or the problem's nonlinearity?

For the seeds of a case whose estimates lie farthest from the truth (largest |z| in
``calib_coverage_<case>.csv``), the same synthetic trace is fitted three ways: as in the study (noise levels
estimated, Wald interval with the Kenward–Roger correction); with the true noise levels given (no
small-sample effect of the weights: normal quantile); and with profile-likelihood intervals
(``profile=True``). Per seed and parameter: z = (estimate − truth)/sd of each, and whether each interval holds
the truth. If the misses came from the estimated noise level, the fit with the true one would hold the
truth; if from nonlinearity, the profile interval would.

Usage: ``nice python benchmarks/calib_tails.py --case payload-hold --worst 6``; results in
benchmarks/results/calib_tails_<case>.md.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from calib_coverage import CASES, _path  # noqa: E402
from common import RESULTS, write_text_atomic  # noqa: E402


def worst_seeds(case: str, n: int) -> list:
    with open(_path(case), newline="") as f:
        rows = [r for r in csv.DictReader(f) if r.get("z")]
    rows.sort(key=lambda r: abs(float(r["z"])), reverse=True)
    out = []
    for r in rows:
        s = int(r["seed"])
        if s not in out:
            out.append(s)
        if len(out) == n:
            break
    return out, len({r["seed"] for r in rows})


def run(case_name: str, n: int):
    from hydrogrip import calibrate

    case = CASES[case_name]
    seeds, n_all = worst_seeds(case_name, n)
    noise = {o: calibrate.SYNTHETIC_NOISE[o] for o in ("theta", "dp")}
    lines = [f"# Calibration: the worst misses of the coverage study, {case_name}", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             f"The {len(seeds)} seeds with the largest |z| among {n_all} of calib_coverage_{case_name}.csv.", "",
             "| seed | parameter | z (study) | inside (study) | z (true noise given) | inside (true noise) | "
             "profile interval in sd from the estimate | inside (profile) |", "|---|---|---|---|---|---|---|---|"]
    models = None
    counts = {"study": 0, "known": 0, "profile": 0, "n": 0}
    for seed in seeds:
        model, tr, _ = calibrate.synthetic_trace(case["scene"], case["truth"], t_end=3.0, dt=0.05, seed=seed,
                                                 fidelity="minimal", push=case.get("push"), models=models,
                                                 args=case.get("args"), overrides=case.get("overrides"))
        models = calibrate.synthetic_trace.last_models
        names = list(case["truth"])
        est = calibrate.Calibration(model, tr, names, profile=True).solve()
        known = calibrate.Calibration(model, tr, names, noise=noise).solve()
        for e, k in zip(est.estimates, known.estimates):
            tv = case["truth"][e.name]
            in_w = e.ci95_wald[0] <= tv <= e.ci95_wald[1]
            in_k = k.ci95[0] <= tv <= k.ci95[1]
            in_p = e.ci95[0] <= tv <= e.ci95[1]
            counts["study"] += in_w
            counts["known"] += in_k
            counts["profile"] += in_p
            counts["n"] += 1
            lines.append(f"| {seed} | {e.name} | {(e.value - tv) / e.sd:+.2f} | {in_w} | {(k.value - tv) / k.sd:+.2f} | "
                         f"{in_k} | [{(e.ci95[0] - e.value) / e.sd:+.2f}, {(e.ci95[1] - e.value) / e.sd:+.2f}] | "
                         f"{in_p} |")
        print(lines[-2], lines[-1], sep="\n", flush=True)
    lines += ["", f"Intervals holding the truth, of {counts['n']}: the study's {counts['study']}, with the true noise "
              f"levels given {counts['known']}, profile likelihood {counts['profile']}. A linear problem's profile "
              "interval is the estimate ± t·sd (about ±2 sd here).", "",
              f"Command: `nice python benchmarks/calib_tails.py --case {case_name} --worst {n}`.", ""]
    write_text_atomic(RESULTS / f"calib_tails_{case_name}.md", "\n".join(lines))
    print("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=tuple(CASES), default="payload-hold", help="the case (default payload-hold)")
    ap.add_argument("--worst", type=int, default=6, help="how many of the worst seeds (default 6)")
    a = ap.parse_args(argv)
    if not (1 <= a.worst <= 100):
        ap.error(f"--worst = {a.worst}: valid range [1, 100]")
    run(a.case, a.worst)
    return 0


if __name__ == "__main__":
    sys.exit(main())
