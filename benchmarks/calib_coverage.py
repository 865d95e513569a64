"""Coverage of the calibration's nominal-95 % intervals over many noise seeds, with Clopper–Pearson intervals.

For each case (a scene, the parameters estimated and their true values), seed s makes a synthetic trace
(:func:`hydrogrip.calibrate.synthetic_trace`: CVODES rtol 1e-10 with the true parameters, θ noise 0.2°, Δp
noise 10 kPa, 3 s sampled every 0.05 s, noise seeded by s) and runs the full fit from the nominal
parameters (:class:`hydrogrip.calibrate.Calibration`: identifiability, Levenberg–Marquardt, re-weighting,
intervals). A row per estimated parameter records the estimate, its interval, z = (estimate − truth)/sd and
whether the interval holds the truth. The coverage of each parameter (and of the case, all its intervals
pooled) is reported with its exact binomial (Clopper–Pearson) 95 % interval; the goal is ≥ 94 % for the
nominal 95 %.

Cases: free-bending (K_leak, T_c), pressure-step (a 0.5 MPa step; K_leak, C_f), payload-hold (the 2 kg
object as a weight against a compliant wall, ``object=weight-contact``, with a 10 N push from 1 s to 2 s;
object.k_c, K_leak) — the cases of the earlier 20-seed study (benchmarks/optimisation.py) — all at the
``minimal`` rung.

Usage::

    nice python benchmarks/calib_coverage.py --case free-bending --seeds 1000      # appends rows per seed
    python benchmarks/calib_coverage.py --report                                   # the tables

Rows go to ``benchmarks/results/calib_coverage_<case>.csv`` (one line per parameter and seed, appended and
flushed after every seed, so that a stopped run keeps what it did; a restart continues after the last seed
found, and a seed another run has written meanwhile is skipped: ``--reverse`` runs a second process from
the other end). ``--report`` writes ``calib_coverage.md``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, write_text_atomic  # noqa: E402

CASES = {
    "free-bending": dict(scene="free-bending", truth={"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3}),
    "pressure-step": dict(scene="pressure-step", truth={"pump.K_leak": 3.0e-13, "pump.C_f": 0.22},
                          args={"dp_target": 0.5e6}),
    "payload-hold": dict(scene="payload-hold", truth={"object.k_c": 4.0e4, "pump.K_leak": 3.0e-13},
                         push=(1.0, 2.0, 10.0), overrides="object=weight-contact"),
}
FIELDS = ["case", "seed", "parameter", "truth", "value", "lo", "hi", "sd", "dof", "quantile", "interval", "z",
          "inside", "converged", "misfit", "p_chi2", "p_ljung_box", "iterations", "wall_s"]


def _path(case):
    return RESULTS / f"calib_coverage_{case}.csv"


def _done_seeds(case):
    p = _path(case)
    if not p.exists():
        return set()
    with open(p, newline="") as f:
        return {int(r["seed"]) for r in csv.DictReader(f) if (r.get("seed") or "").isdigit()}


def run_case(name: str, seeds: int, first_seed: int = 0, reverse: bool = False):
    from hydrogrip import calibrate

    case = CASES[name]
    done = _done_seeds(name)
    path = _path(name)
    new = not path.exists()
    models = None
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        order = range(first_seed, first_seed + seeds)
        for seed in (reversed(order) if reverse else order):
            if seed in done or seed in _done_seeds(name):    # another run may be filling the same file
                continue
            t0 = time.perf_counter()
            model, tr, _ = calibrate.synthetic_trace(case["scene"], case["truth"], t_end=3.0, dt=0.05, seed=seed,
                                                     fidelity="minimal", push=case.get("push"), models=models,
                                                     args=case.get("args"), overrides=case.get("overrides"))
            models = calibrate.synthetic_trace.last_models
            try:
                res = calibrate.calibrate(model, tr, list(case["truth"]))
            except Exception as e:  # noqa: BLE001 - a failed fit is a row of the study (never inside)
                for n, tv in case["truth"].items():
                    w.writerow(dict(case=name, seed=seed, parameter=n, truth=tv, value="", lo="", hi="", sd="", dof="",
                                    quantile="", interval="", z="",
                                    inside=False, converged=False, misfit="", p_chi2="", p_ljung_box="",
                                    iterations=0, wall_s=f"{time.perf_counter() - t0:.3f}"))
                print(name, seed, "failed:", str(e)[:100], flush=True)
                f.flush()
                continue
            wall = time.perf_counter() - t0
            for e in res.estimates:
                tv = case["truth"][e.name]
                ok = all(math.isfinite(v) for v in e.ci95)
                sd = e.sd if ok else float("nan")
                w.writerow(dict(case=name, seed=seed, parameter=e.name, truth=tv, value=f"{e.value:.8g}",
                                lo=f"{e.ci95[0]:.8g}", hi=f"{e.ci95[1]:.8g}", sd=f"{sd:.6g}", dof=f"{e.dof:.4g}",
                                quantile=f"{e.quantile:.5g}", interval=e.interval,
                                z=f"{(e.value - tv) / sd:.4f}" if ok and sd > 0 else "",
                                inside=bool(ok and e.ci95[0] <= tv <= e.ci95[1]), converged=res.converged,
                                misfit=res.misfit.get("misfit", ""), p_chi2=f"{res.misfit.get('p_value_chi2', 0):.4g}",
                                p_ljung_box=f"{res.misfit.get('ljung_box', {}).get('p_value', 0):.4g}",
                                iterations=res.iterations, wall_s=f"{wall:.3f}"))
            f.flush()
            if seed % 25 == 0:
                print(name, seed, [(e.name, f"{e.value:.4g}") for e in res.estimates], f"{wall:.2f} s", flush=True)


DOC = Path(__file__).resolve().parent.parent / "docs" / "calibration.md"


def write_doc_block(name: str, text: str) -> bool:
    """Replace the block between ``<!-- NAME: begin … -->`` and ``<!-- NAME: end -->`` in docs/calibration.md
    (the figures the doc quotes, from the script that measured them). False when the markers are missing."""
    begin = f"<!-- {name}: begin (written by benchmarks/{name}.py --report; do not edit) -->"
    end = f"<!-- {name}: end -->"
    doc = DOC.read_text(encoding="utf-8")
    if begin not in doc or end not in doc:
        return False
    a, b = doc.index(begin), doc.index(end) + len(end)
    write_text_atomic(DOC, doc[:a] + begin + "\n\n" + text.strip() + "\n\n" + end + doc[b:])
    return True


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple:
    """The exact binomial interval of k successes in n trials."""
    from scipy.stats import beta
    a = (1 - level) / 2
    lo = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lo, hi


GOAL = 0.94


def _pct_down(x: float) -> str:
    """A share in percent to 2 decimals, rounded down (a coverage is never reported above what it reached)."""
    return f"{math.floor(x * 1e4 + 1e-9) / 100:.2f}"


def report():
    import numpy as np

    head = ["| case | parameter | seeds | inside | coverage | Clopper–Pearson 95 % | ≥ 94 % | mean z | std z | "
            "excess kurtosis z | median dof | false misfit | median fit [s] | seeds 0–999 alone |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    table, summary, verdicts = [], [], []
    for name in CASES:
        p = _path(name)
        if not p.exists():
            continue
        with open(p, newline="") as f:
            uniq = {}
            for r in csv.DictReader(f):   # two runs over overlapping seeds: the fit is deterministic, keep one
                if (r.get("seed") or "").isdigit():
                    uniq.setdefault((int(r["seed"]), r["parameter"]), r)
            rows = list(uniq.values())
        seeds = sorted({int(r["seed"]) for r in rows})
        k_all = n_all = 0
        for par in CASES[name]["truth"]:
            rr = [r for r in rows if r["parameter"] == par]
            n = len(rr)
            k = sum(r["inside"] == "True" for r in rr)
            z = np.array([float(r["z"]) for r in rr if r["z"]])
            dof = np.array([float(r["dof"]) for r in rr if r.get("dof")])
            mis = sum(r["misfit"] == "True" for r in rr)
            first = [r for r in rr if int(r["seed"]) < 1000]
            k1, n1 = sum(r["inside"] == "True" for r in first), len(first)
            lo, hi = clopper_pearson(k, n)
            met = k >= GOAL * n
            verdicts.append((name, par, met, k, n))
            wall = float(np.median([float(r["wall_s"]) for r in rr])) if rr else float("nan")
            table.append(f"| {name} | {par} | {n} | {k} | {_pct_down(k / n)} % | [{_pct_down(lo)}, {_pct_down(hi)}] % | "
                         f"{'yes' if met else 'no'} | {z.mean():+.3f} | {z.std(ddof=1):.3f} | "
                         f"{float(np.mean(((z - z.mean()) / z.std()) ** 4) - 3.0):+.2f} | "
                         f"{float(np.median(dof)) if dof.size else float('nan'):.1f} | {100 * mis / n:.1f} % | {wall:.2f} | "
                         f"{_pct_down(k1 / n1) + ' %' if n1 else '—'} |")
            k_all += k
            n_all += n
        lo, hi = clopper_pearson(k_all, n_all)
        ranges, a = [], seeds[0]
        for x, y in zip(seeds, seeds[1:] + [None]):
            if y != x + 1:
                ranges.append(f"{a}–{x}" if x > a else f"{a}")
                a = y
        summary.append(f"- **{name}**: {k_all} of {n_all} intervals ({len(seeds)} seeds: "
                       f"{', '.join(ranges)}) hold the truth: {_pct_down(k_all / n_all)} % "
                       f"[{_pct_down(lo)}, {_pct_down(hi)}] % (pooled over the case's parameters, which are not "
                       "independent within a seed: the interval is indicative)")
    n_met = sum(v[2] for v in verdicts)
    short = [f"{c} {p} ({_pct_down(k / n)} %)" for c, p, met, k, n in verdicts if not met]
    verdict = (f"**{n_met} of {len(verdicts)} parameters reach the goal of ≥ 94 %**"
               + (f"; short: {', '.join(short)}." if short else "."))
    method = ("Intervals: Wald with the Kenward–Roger correction for the estimated noise levels (Student-t on "
              "Satterthwaite's degrees of freedom, `median dof`); see docs/calibration.md, Intervals.")
    lines = ["# Calibration: coverage of the nominal-95 % intervals over many seeds", "",
             "Full fits (`hydrogrip.calibrate`: single shooting, CVODES forward sensitivities, Levenberg–Marquardt, "
             "re-weighting to the residuals' noise levels) of synthetic traces: 3 s sampled "
             "every 0.05 s at the `minimal` rung, θ noise 0.2°, Δp noise 10 kPa, one noise seed per row, fit from "
             "the nominal parameters. Coverage = share of seeds whose interval holds the truth (rounded down), with "
             "its Clopper–Pearson 95 % interval; goal ≥ 94 %. z = (estimate − truth)/sd (a calibrated interval has "
             "mean z ≈ 0, std z ≈ 1, or the t distribution's √(ν/(ν−2)) ≈ 1.02 at ν ≈ 60, and excess kurtosis "
             "6/(ν−4) ≈ 0.1). Misfit: the share of "
             "seeds whose χ² or Ljung–Box p-value fell below 0.01 (a false alarm here: every model is right; "
             "expected about 2 %). " + method, "",
             "Command: `nice python benchmarks/calib_coverage.py --case CASE --seeds N` per case, then "
             "`python benchmarks/calib_coverage.py --report`.", "", *head, *table, "", *summary, "", verdict, "",
             "The machine was shared (2 cores, 8 engineers) while this ran: fit times are indicative only.", ""]
    write_text_atomic(RESULTS / "calib_coverage.md", "\n".join(lines))
    write_doc_block("calib_coverage", "\n".join([*head, *table, "", *summary, "", verdict]))
    print("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=tuple(CASES), action="append", help="the case(s) to run (repeatable)")
    ap.add_argument("--seeds", type=int, default=1000, help="number of seeds (default 1000)")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed (default 0)")
    ap.add_argument("--reverse", action="store_true", help="the seeds in descending order (a second run "
                    "filling the same file from the other end)")
    ap.add_argument("--report", action="store_true", help="write calib_coverage.md from the CSVs")
    a = ap.parse_args(argv)
    for c in a.case or []:
        run_case(c, a.seeds, a.first_seed, a.reverse)
    if a.report:
        report()
    return 0


if __name__ == "__main__":
    sys.exit(main())
