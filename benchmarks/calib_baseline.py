"""The calibration's Levenberg–Marquardt with exact derivatives against the derivative-free baseline
(scipy Nelder–Mead) on the same cost, at 2, 4 and 6 parameters.

Problems: those of the earlier baseline (benchmarks/optimisation.py ``BASELINE_PROBLEMS``; results in
optimisation_calibration.md): free-bending at the ``minimal`` rung, 3 s at 20 Hz, θ 0.2° and Δp 10 kPa
noise, seed 0; 2 parameters (K_leak, T_c), 4 (+ b_p, D_r), 6 (+ C_f, J_m, from a current staircase). One cost
for both methods: ½ Σ ((y − d)/σ)² with the sensors' true noise levels as σ (``noise=`` given: no
re-weighting, one pass), evaluated by single shooting through the same CVODES (rtol 1e-8) and rest state;
Nelder–Mead evaluates the states alone, Levenberg–Marquardt the states with forward sensitivities. Both start
from the nominal values, and both stop by their own tests at the same tolerance on the optimum, 1e-3
standard deviations of every parameter: Levenberg–Marquardt when its Gauss–Newton step is below it, Nelder–Mead
when its simplex is within it (xatol, in p/p_start, of the parameter with the smallest sd there) and its cost
values within the change it makes (fatol = 5e-7), or at 2000 evaluations (then its time is a lower bound). The
second measure is the time until the cost first comes within 1e-6 (relative) of Levenberg–Marquardt's final
cost — an oracle stop, which favours Nelder–Mead (it cannot know that cost). Levenberg–Marquardt's time
includes its set-up, the identifiability analysis and the integration-resolution check; both methods'
CVODES integrators are built before the timing.

Usage: ``nice python benchmarks/calib_baseline.py``; results in benchmarks/results/calib_baseline.{md,csv}.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, write_rows, write_text_atomic  # noqa: E402

PROBLEMS = {
    2: dict(truth={"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3}),
    4: dict(truth={"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3}, factor={"pump.b_p": 1.3, "pump.D_r": 0.95}),
    6: dict(truth={"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3},
            factor={"pump.C_f": 1.1, "pump.b_p": 1.3, "pump.D_r": 0.95, "motor.J_m": 1.2},
            inputs={"i_cmd": [(0.0, 0.0), (0.1, 0.6), (0.8, 1.0), (1.6, 0.4), (2.3, 0.8)]}),
}
REL = 1e-6
#: the tolerance on the optimum of both methods' own stopping tests, in standard deviations of every parameter
TOL_SD = 1e-3
#: Nelder–Mead's evaluation cap (a run that hits it has not met the tolerance: its time is a lower bound)
MAX_NM = 2000


def run(n_par: int, max_nm: int = MAX_NM):
    from scipy.optimize import minimize

    from hydrogrip import calibrate, scenes

    prob = PROBLEMS[n_par]
    sc = scenes.get("free-bending")
    _, params = scenes.resolve_args(sc, {})
    nominal = scenes.build_model(sc, "minimal", None, params)
    truth = dict(prob["truth"])
    for n, f in prob.get("factor", {}).items():
        truth[n] = f * float(nominal.p_nominal[nominal.index("p", n)])
    names = list(truth)
    model, tr, _ = calibrate.synthetic_trace("free-bending", truth, t_end=3.0, dt=0.05, seed=0, fidelity="minimal",
                                             inputs=prob.get("inputs"))
    noise = {o: calibrate.SYNTHETIC_NOISE[o] for o in ("theta", "dp")}
    rows = []
    # both methods' CVODES integrators built before the timing (cached with the model)
    warm = calibrate.Calibration(model, tr, names, noise=noise)
    warm.simulate(np.zeros(n_par))
    warm.simulate(np.zeros(n_par), rtol=1e-7, sens=False)
    warm.simulate(np.zeros(n_par), sens=False)
    # Levenberg–Marquardt (exact derivatives): set-up + identifiability + solve, until its own test (the
    # Gauss–Newton step below TOL_SD standard deviations in every parameter)
    t0, c0 = time.perf_counter(), time.process_time()
    cal = calibrate.Calibration(model, tr, names, noise=noise)
    res = cal.solve()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert cal.STEP_TOL_SD == TOL_SD
    q_opt = np.array([math.log(e.value / e.start) for e in res.estimates])
    sd_q = np.array([e.sd / e.value for e in res.estimates])
    c_opt = cal.cost(np.exp(q_opt), noise)
    hit = next((h for h in cal.history if h[1] <= c_opt * (1 + REL)), None)
    rows.append(dict(parameters=n_par, method="Levenberg-Marquardt (CVODES forward sensitivities)", cost=f"{c_opt:.10g}",
                     evaluations=res.n_evals["simulations"], wall_s=wall, cpu_s=cpu,
                     cpu_to_optimum_s=(hit[3] - c0) if hit else cpu, stop=res.status, met_tolerance=res.converged,
                     max_error_sd=0.0))
    print(rows[-1], flush=True)
    # Nelder–Mead on the same cost (states only), from the same start (θ = p/p_start = 1), stopped by its
    # own test at the same tolerance: the simplex within TOL_SD sd of the smallest-sd parameter (xatol, in
    # θ ≈ 1 + q) and the cost within the change that TOL_SD sd makes (fatol = ½ TOL_SD²)
    cal2 = calibrate.Calibration(model, tr, names, noise=noise)
    log = {"n": 0, "best": np.inf, "cpu_hit": None, "n_hit": None, "x": None}
    t0, c0 = time.perf_counter(), time.process_time()

    def f(th):
        c = cal2.cost(th, noise)
        log["n"] += 1
        if c < log["best"]:
            log["best"], log["x"] = c, np.array(th, dtype=float)
        if log["cpu_hit"] is None and c <= c_opt * (1 + REL):
            log["cpu_hit"], log["n_hit"] = time.process_time() - c0, log["n"]
        return c

    r = minimize(f, np.ones(n_par), method="Nelder-Mead",
                 options={"maxfev": max_nm, "xatol": TOL_SD * float(np.min(sd_q * np.exp(q_opt))), "fatol": 0.5 * TOL_SD ** 2,
                          "adaptive": n_par > 2})
    wall_nm, cpu_nm = time.perf_counter() - t0, time.process_time() - c0
    err_sd = float(np.max(np.abs(np.log(log["x"]) - q_opt) / sd_q))
    rows.append(dict(parameters=n_par, method="scipy Nelder-Mead (derivative-free, same cost)", cost=f"{log['best']:.10g}",
                     evaluations=log["n"], wall_s=wall_nm, cpu_s=cpu_nm,
                     cpu_to_optimum_s=log["cpu_hit"] if log["cpu_hit"] is not None else float("nan"),
                     stop=str(r.message), met_tolerance=bool(r.success), max_error_sd=err_sd))
    print(rows[-1], flush=True)
    return rows


def _ratio(nm, lm, reached):
    x = nm / lm
    s = f"{math.floor(x * 10) / 10:.1f}×"      # rounded down, never up
    return s if reached else f"> {s} (lower bound: not reached)"


def report(rows):
    lines = ["# Levenberg–Marquardt (exact derivatives) against Nelder–Mead on the calibration problem", "",
             __doc__.split("\n\n")[1].replace("\n", " "), "",
             "| parameters | method | final cost | simulations / evaluations | CPU to its own stop [s] | "
             "wall [s] | met the tolerance | farthest from LM's optimum [sd] | NM / LM CPU to own stop | "
             "CPU to the optimum ±1e-6 [s] | NM / LM CPU to the optimum |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in sorted({int(r["parameters"]) for r in rows}):
        rr = [r for r in rows if int(r["parameters"]) == n]
        lm = rr[0]
        for r in rr:
            own = float(r["cpu_s"])
            to = float(r["cpu_to_optimum_s"])
            met = str(r["met_tolerance"]) == "True"
            if r is lm:
                ra, rb = "1", "1"
            else:
                ra = _ratio(own, float(lm["cpu_s"]), met)
                rb = _ratio(to, float(lm["cpu_to_optimum_s"]), True) if to == to else \
                    _ratio(own, float(lm["cpu_to_optimum_s"]), False)
            lines.append(f"| {n} | {r['method']} | {float(r['cost']):.8g} | {r['evaluations']} | {own:.3f} | "
                         f"{float(r['wall_s']):.2f} | {r['met_tolerance']} | {float(r['max_error_sd']):.2g} | {ra} | "
                         + (f"{to:.3f}" if to == to else "not reached") + f" | {rb} |")
    lines += ["", "Goal: ≥ 10× less time than the derivative-free baseline at every size. Times are CPU seconds "
              "(time.process_time; both methods run in one thread); the machine is shared (2 cores, 8 "
              "sessions), so the wall times beside them are indicative only. Ratios are rounded down. "
              "Command: `nice python benchmarks/calib_baseline.py`.", ""]
    write_text_atomic(RESULTS / "calib_baseline.md", "\n".join(lines))
    write_rows(RESULTS / "calib_baseline.csv", rows)
    from calib_coverage import write_doc_block
    a = next(i for i, ln in enumerate(lines) if ln.startswith("| parameters"))
    write_doc_block("calib_baseline", "\n".join(lines[a:]))
    print("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="2,4,6", help="numbers of parameters (default 2,4,6); the other sizes "
                    "keep their rows of the last run (calib_baseline.csv)")
    ap.add_argument("--report", action="store_true", help="only rewrite the tables (and docs/calibration.md's "
                    "block) from calib_baseline.csv")
    a = ap.parse_args(argv)
    sizes = [] if a.report else [int(s) for s in a.sizes.split(",")]
    rows = []
    old = RESULTS / "calib_baseline.csv"
    if old.exists():   # the sizes not run now keep their rows of the last run
        import csv
        with open(old, newline="") as f:
            for r in csv.DictReader(f):
                if int(r["parameters"]) not in sizes and "cpu_to_optimum_s" in r:
                    r["parameters"] = int(r["parameters"])
                    rows.append(r)
    for n in sizes:
        rows += run(n)
    rows.sort(key=lambda r: int(r["parameters"]))
    keys = ["parameters", "method", "cost", "evaluations", "cpu_s", "wall_s", "met_tolerance", "max_error_sd",
            "cpu_to_optimum_s", "stop"]
    report([{k: r.get(k, "") for k in keys} for r in rows])
    return 0


if __name__ == "__main__":
    sys.exit(main())
