"""IPOPT with exact derivatives against derivative-free baselines, and the calibration coverage study.

Part ``design``: the default design problem of ``hydrogrip optimize`` (max payload over 40–70° at 2 MPa,
a, b, d varied, every constraint of docs/design.md) solved by

* IPOPT (CasADi, exact gradient, Jacobian and Hessian) from the paper's design, and
* scipy Nelder–Mead and differential evolution on the *same* objective evaluated in closed form
  (:class:`hydrogrip.design.DesignEvaluator`), infeasible designs rejected (penalty), from the same start.

Model evaluations: IPOPT's calls of f, g, ∇f, ∂g and ∇²L (each one evaluation of the model over every angle
of the grid); the baselines' objective calls. "Same optimum": the evaluations and time until a method's best
feasible value is within 1e-4 (relative) of IPOPT's optimum, if it ever gets there.

Part ``calibration-baseline``: the free-bending calibration (K_leak, T_c, ``minimal`` rung, seed 0) by IPOPT
(multiple shooting, exact first derivatives) against scipy Nelder–Mead on the same least-squares cost by
single shooting, from the same start (results in optimisation_calibration.{md,csv}).

Part ``calibration``: for three scenes (free-bending, pressure-step, payload-hold with a 10 N push) at the
``minimal`` rung, and free-bending at its default rung (standard, oil=air: the air fraction ``oil.alpha0``
with K_leak), 20 noisy synthetic traces each (seeds 0–19, θ noise 0.2°, Δp noise 10 kPa) generated with
known parameters; the share of seeds whose 95 % intervals contain the true values.

Usage: ``python benchmarks/optimisation.py [--part design|calibration|calibration-baseline|all] [--seeds 20]``;
the calibration part in parallel: ``--part calibration --scenes free-bending`` (one process per case), then
``--merge`` (results in benchmarks/results/optimisation.{md,csv} and calibration_coverage.{md,csv}). The
machine may be shared: times are ratios within one run.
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

from hydrogrip import calibrate, design  # noqa: E402


def design_part():
    prob = design.DesignProblem()
    rows = []
    t0 = time.perf_counter()
    nlp = design.DesignNLP(prob)
    t_build = time.perf_counter() - t0
    nlp.solver()  # IPOPT's derivative functions are generated here
    t_setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    z, opt, st, _ = nlp.solve()
    t_ipopt = time.perf_counter() - t1
    n_ipopt = sum(int(st.get(f"n_call_{k}", 0)) for k in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l"))
    rows.append(dict(method="IPOPT (exact derivatives)", objective_kg=opt, evals_total=n_ipopt,
                     evals_to_optimum=n_ipopt, time_s=t_ipopt, time_to_optimum_s=t_ipopt,
                     setup_s=t_setup, converged=bool(st.get("success"))))
    from scipy.optimize import differential_evolution, minimize

    names = list(prob.vary)
    base = prob.baseline()
    x0 = np.array([base[n] for n in names])
    scale = x0.copy()
    bounds = [tuple(np.array(prob.var_bounds(n)) / s) for n, s in zip(names, scale)]

    def runner(label, fn):
        ev = design.DesignEvaluator(prob)
        trace = []
        t_start = time.perf_counter()

        def f(xs):
            d = dict(base)
            for n, v, s in zip(names, xs, scale):
                d[n] = float(v) * s
            val = ev.penalised(d)
            trace.append((ev.n_evals, time.perf_counter() - t_start, val))
            return val

        fn(f)
        t_total = time.perf_counter() - t_start
        vals = np.array([v for _, _, v in trace])
        best = np.minimum.accumulate(vals)
        hit = np.nonzero(best <= -opt * (1 - 1e-4))[0]
        k = int(hit[0]) if hit.size else None
        rows.append(dict(method=label, objective_kg=-float(best[-1]), evals_total=len(trace),
                         evals_to_optimum=(trace[k][0] if k is not None else None), time_s=t_total,
                         time_to_optimum_s=(trace[k][1] if k is not None else None), setup_s=0.0,
                         converged=k is not None))

    runner("scipy Nelder-Mead", lambda f: minimize(f, np.ones(len(names)), method="Nelder-Mead",
                                                    options={"xatol": 1e-8, "fatol": 1e-10, "maxfev": 20000}))
    runner("scipy differential evolution", lambda f: differential_evolution(
        f, bounds, seed=0, tol=1e-10, maxiter=300, polish=False, init="sobol", x0=np.ones(len(names))))
    ip = rows[0]
    lines = ["# IPOPT (exact derivatives) vs derivative-free baselines on the design problem", "",
             "Problem: `hydrogrip optimize` defaults (max payload over 40–70° at 2 MPa; a, b, d varied; all "
             "constraints of docs/design.md), from the paper's design. Baselines evaluate the same objective in "
             "closed form and reject infeasible designs. Shared 2-core machine: compare ratios.", "",
             "| method | objective [kg] | evaluations (total) | evaluations to IPOPT's optimum (1e-4) | "
             "time [s] | time to optimum [s] | eval ratio | time ratio |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        er = (r["evals_to_optimum"] / ip["evals_to_optimum"]) if r["evals_to_optimum"] else None
        tr = (r["time_to_optimum_s"] / ip["time_to_optimum_s"]) if r["time_to_optimum_s"] else None
        r["eval_ratio_vs_ipopt"] = er
        r["time_ratio_vs_ipopt"] = tr
        lines.append(f"| {r['method']} | {r['objective_kg']:.6g} | {r['evals_total']} | "
                     f"{r['evals_to_optimum'] if r['evals_to_optimum'] is not None else 'never'} | "
                     f"{r['time_s']:.3g} | {r['time_to_optimum_s'] if r['time_to_optimum_s'] is None else round(r['time_to_optimum_s'], 3)} | "
                     f"{'—' if er is None else f'{er:.1f}×'} | {'—' if tr is None else f'{tr:.1f}×'} |")
    lines += ["", f"IPOPT set-up (NLP build {t_build:.2f} s + derivative generation) {t_setup:.2f} s, not in its "
              "solve time; the ratios use solve times. Paper's design: "
              f"{design.DesignEvaluator(prob).evaluate(base)[0]:.4g} kg."]
    write_rows(RESULTS / "optimisation.csv", rows)
    write_text_atomic(RESULTS / "optimisation.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


def calibration_baseline_part(dt_max: float = 1.25e-3, seed: int = 0):
    """IPOPT (multiple shooting, exact derivatives) against scipy Nelder–Mead (single shooting) on the same
    least-squares cost: the free-bending case of the coverage study (K_leak and T_c, ``minimal`` rung)."""
    from scipy.optimize import minimize

    case = CASES["free-bending"]
    names = list(case["truth"])
    model, tr, _ = calibrate.synthetic_trace("free-bending", case["truth"], t_end=3.0, dt=0.05, seed=seed,
                                             fidelity="minimal")
    t0 = time.perf_counter()
    cal = calibrate.Calibration(model, tr, names, dt_max=dt_max, max_passes=0)   # IPOPT alone: fixed weights
    t_build = time.perf_counter() - t0
    t1 = time.perf_counter()
    res = cal.solve()
    t_ipopt = time.perf_counter() - t1
    sigma = cal.passes[0]["sigma_used"]                 # the weights of its fit: the shared objective
    th_ip = res.fit["theta"]
    c_ip = cal.cost(th_ip, sigma)
    n_ip = sum(res.n_evals.values())
    rows = [dict(method="IPOPT (multiple shooting, exact derivatives)", cost=c_ip, evals_total=n_ip,
                 evals_to_optimum=n_ip, time_s=t_ipopt, time_to_optimum_s=t_ipopt,
                 **{n: float(v * s0) for n, v, s0 in zip(names, th_ip, cal.start)})]
    trace = []
    t_start = time.perf_counter()

    def f(th):
        c = cal.cost(th, sigma) if np.all(np.asarray(th) > 0) else 1e30
        trace.append((time.perf_counter() - t_start, c, np.array(th, dtype=float)))
        return c

    minimize(f, np.ones(len(names)), method="Nelder-Mead", options={"xatol": 1e-9, "fatol": 1e-9, "maxfev": 2000})
    vals = np.array([c for _, c, _ in trace])
    best = np.minimum.accumulate(vals)
    hit = np.nonzero(best <= c_ip * (1 + 1e-6))[0]
    k = int(hit[0]) if hit.size else None
    kb = int(np.argmin(vals))
    rows.append(dict(method="scipy Nelder-Mead (single shooting)", cost=float(vals[kb]), evals_total=len(trace),
                     evals_to_optimum=(k + 1 if k is not None else None), time_s=trace[-1][0],
                     time_to_optimum_s=(trace[k][0] if k is not None else None),
                     **{n: float(v * s0) for n, v, s0 in zip(names, trace[kb][2], cal.start)}))
    ip = rows[0]
    for r in rows:
        r["eval_ratio_vs_ipopt"] = r["evals_to_optimum"] / ip["evals_to_optimum"] if r["evals_to_optimum"] else None
        r["time_ratio_vs_ipopt"] = r["time_to_optimum_s"] / ip["time_to_optimum_s"] if r["time_to_optimum_s"] else None
    lines = ["# IPOPT (exact derivatives) vs Nelder–Mead on the calibration problem", "",
             f"Problem: the free-bending trace of the coverage study (seed {seed}, `minimal` rung, 3 s at 20 Hz, "
             f"θ 0.2° and Δp 10 kPa noise), K_leak and T_c from the nominal values, ROS2 step {dt_max * 1e3:g} ms. "
             "One cost for both: ½ Σ ((y − d)/σ)² with IPOPT's weights (the data's second-difference noise "
             "levels; no re-weighting). IPOPT solves it by "
             "multiple shooting (node states and parameters, exact first derivatives, L-BFGS Hessian); "
             "Nelder–Mead by single shooting (one rest state and one simulation of the same interval map per "
             "evaluation), from the same start. Model evaluations: IPOPT's calls of f, g, ∇f and ∂g (each one "
             "pass over the whole trace; ∂g costs more than one simulation), Nelder–Mead's cost calls. "
             "\"Same optimum\": cost within 1e-6 (relative) of IPOPT's. IPOPT's time includes building its "
             f"solver (derivative generation); the interval maps were built once before both ({t_build:.1f} s). "
             "Shared 2-core machine: compare the ratios.", "",
             "| method | cost | K_leak [m³/(s·Pa)] | T_c [N·m] | evaluations (total) | evaluations to the optimum | "
             "time [s] | time to optimum [s] | eval ratio | time ratio |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        er, tr_ = r["eval_ratio_vs_ipopt"], r["time_ratio_vs_ipopt"]
        tto = "—" if r["time_to_optimum_s"] is None else f"{r['time_to_optimum_s']:.3g}"
        eto = "never" if r["evals_to_optimum"] is None else str(r["evals_to_optimum"])
        lines.append(f"| {r['method']} | {r['cost']:.8g} | {r['pump.K_leak']:.6g} | {r['pump.T_c']:.6g} | "
                     f"{r['evals_total']} | {eto} | {r['time_s']:.3g} | {tto} | "
                     f"{'—' if er is None else f'{er:.1f}×'} | {'—' if tr_ is None else f'{tr_:.1f}×'} |")
    write_rows(RESULTS / "optimisation_calibration.csv", rows)
    write_text_atomic(RESULTS / "optimisation_calibration.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


CASES = {
    "free-bending": dict(truth={"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3}, push=None),
    # a 0.5 MPa step: θ peaks near 68°, the drive stays below 12 V. The scene's default 1 MPa step takes the
    # fingers to about 140° (the joint stop is at 143°) and the drive to its 24 V limit, where the fit has
    # other local minima (docs/calibration.md)
    "pressure-step": dict(truth={"pump.K_leak": 3.0e-13, "pump.C_f": 0.22}, push=None, args={"dp_target": 0.5e6}),
    # the object as a weight against a compliant wall (``object=weight-contact``; the scene's default is now the
    # ball as a body, whose contact stiffness is ball.k_n): the contact stiffness object.k_c with the leakage
    "payload-hold": dict(truth={"object.k_c": 4.0e4, "pump.K_leak": 3.0e-13}, push=(1.0, 2.0, 10.0),
                         overrides="object=weight-contact"),
    # the scene's default rung (standard, oil=air: dynamic fingers, compressible oil with entrained air, the
    # current loop), where the air fraction is a parameter. ROS2 step 1.25 ms: at 2.5 ms its step error
    # biases both estimates by −1.3 and −1.1 standard deviations (−0.30 and −0.24 at 1.25 ms)
    "free-bending-default": dict(scene="free-bending", fidelity=None, dt_max=1.25e-3,
                                 truth={"oil.alpha0": 0.008, "pump.K_leak": 3.0e-13}, push=None),
}


def _rung(case) -> str:
    return "minimal" if case.get("fidelity", "minimal") == "minimal" else "default (standard, oil=air)"


def calibration_part(seeds: int, scenes=None, t_end: float = 3.0, dt: float = 0.05, dt_max: float = 2.5e-3,
                     first_seed: int = 0):
    """The coverage study; with ``scenes``, only those, into ``calibration_coverage_<scene>.csv`` (merge the
    pieces with ``--merge``)."""
    rows = []
    todo = {k: v for k, v in CASES.items() if scenes is None or k in scenes}
    for scene, case in todo.items():
        models = None
        out = RESULTS / (f"calibration_coverage_{scene}.csv" if first_seed == 0 else
                         f"calibration_coverage_{scene}.from{first_seed}.csv")
        for seed in range(first_seed, seeds):
            t0 = time.perf_counter()
            model, tr, _ = calibrate.synthetic_trace(case.get("scene", scene), case["truth"], t_end=t_end, dt=dt,
                                                     seed=seed, fidelity=case.get("fidelity", "minimal"),
                                                     push=case["push"], models=models, args=case.get("args"),
                                                     overrides=case.get("overrides"))
            models = calibrate.synthetic_trace.last_models
            try:
                res = calibrate.calibrate(model, tr, list(case["truth"]), dt_max=case.get("dt_max", dt_max))
            except Exception as e:  # noqa: BLE001 - a failed fit is a row of the study
                rows.append(dict(scene=scene, seed=seed, parameter="*", truth=float("nan"), value=float("nan"),
                                 lo=float("nan"), hi=float("nan"), inside=False, converged=False, note=str(e)[:80],
                                 wall_s=time.perf_counter() - t0))
                continue
            for e in res.estimates:
                tv = case["truth"][e.name]
                rows.append(dict(scene=scene, seed=seed, parameter=e.name, truth=tv, value=e.value, lo=e.ci95[0],
                                 hi=e.ci95[1], inside=bool(e.ci95[0] <= tv <= e.ci95[1]), converged=res.converged,
                                 note=f"{res.passes} passes", wall_s=time.perf_counter() - t0))
            if scenes is not None:
                write_rows(out, [r for r in rows if r["scene"] == scene])   # after every seed: a stopped run keeps its seeds
            print(scene, seed, [(e.name, f"{e.value:.4g}", f"[{e.ci95[0]:.4g}, {e.ci95[1]:.4g}]") for e in res.estimates],
                  f"{time.perf_counter() - t0:.1f} s", flush=True)
    if scenes is not None:
        return
    coverage_report(rows, seeds, t_end, dt, dt_max)


def coverage_report(rows, seeds, t_end=3.0, dt=0.05, dt_max=2.5e-3):
    write_rows(RESULTS / "calibration_coverage.csv", rows)
    lines = ["# Calibration: coverage of the 95 % intervals on synthetic traces", "",
             f"{t_end:g} s traces sampled every {dt:g} s, θ noise 0.2°, Δp noise 10 kPa, seeds 0–{seeds - 1} (the "
             "seeds a case completed are counted); fit from the nominal parameters (ROS2 step "
             f"{dt_max * 1e3:g} ms at the `minimal` rung, 1.25 ms at the default rung; shooting interval = sample "
             "interval), IPOPT then re-weighted Gauss–Newton "
             "(docs/calibration.md). pressure-step: a 0.5 MPa step. payload-hold: the 2 kg object with a 10 N "
             "downward push from 1 s to 2 s. "
             "z = (estimate − truth)/σ_j with σ_j the reported standard deviation: a calibrated interval has "
             "std(z) ≈ 1.", "",
             "| case | rung | parameter | truth | seeds inside 95 % interval | median estimate | "
             "median half-width (rel.) | mean z | std z |",
             "|---|---|---|---|---|---|---|---|---|"]
    tot = {"minimal": [0, 0], "all": [0, 0]}
    for scene, case in CASES.items():
        for name, tv in case["truth"].items():
            rs = [r for r in rows if r["scene"] == scene and r["parameter"] == name]
            if not rs:
                continue
            n_in = sum(bool(r["inside"]) for r in rs)
            fails = sum(1 for r in rows if r["scene"] == scene and r["parameter"] == "*")
            med = float(np.median([r["value"] for r in rs]))
            hw = float(np.median([(r["hi"] - r["lo"]) / 2 / tv for r in rs]))
            z = np.array([(r["value"] - tv) / ((r["hi"] - r["lo"]) / 2 / 1.98) for r in rs])
            for k in (("minimal", "all") if _rung(case) == "minimal" else ("all",)):
                tot[k][0] += n_in
                tot[k][1] += len(rs) + fails
            lines.append(f"| {scene} | {_rung(case)} | {name} | {tv:g} | {n_in}/{len(rs)}"
                         f"{f' ({fails} failed fits)' if fails else ''} | {med:.4g} | {hw:.2%} | {z.mean():+.2f} | "
                         f"{z.std(ddof=1):.2f} |")
    lines += ["", f"Overall: {tot['minimal'][0]} of {tot['minimal'][1]} intervals contain the truth at the `minimal` "
              f"rung ({tot['minimal'][0] / max(tot['minimal'][1], 1):.1%}); {tot['all'][0]} of {tot['all'][1]} "
              f"({tot['all'][0] / max(tot['all'][1], 1):.1%}) with the default-rung case."]
    write_text_atomic(RESULTS / "calibration_coverage.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=("design", "calibration", "calibration-baseline", "all"), default="all")
    ap.add_argument("--seeds", type=int, default=20, help="noise seeds per scene (default 20)")
    ap.add_argument("--scenes", default=None, help="calibration: only these scenes (comma-separated), into a "
                                                   "per-scene CSV (run several at once, then --merge)")
    ap.add_argument("--first-seed", type=int, default=0, help="calibration: start at this seed (a second "
                                                                 "process on the same case; its own CSV)")
    ap.add_argument("--merge", action="store_true", help="calibration: merge the per-scene CSVs into the report")
    a = ap.parse_args(argv)
    if a.merge:
        import csv
        rows, seen, files = [], set(), []
        for scene in CASES:
            parts = sorted(RESULTS.glob(f"calibration_coverage_{scene}.csv")) + \
                sorted(RESULTS.glob(f"calibration_coverage_{scene}.from*.csv"))
            if not parts:
                print(f"no results for {scene}", file=sys.stderr)
            for path in parts:
                files.append(path)
                with open(path) as f:
                    for r in csv.DictReader(f):
                        for k in ("truth", "value", "lo", "hi", "wall_s"):
                            r[k] = float(r[k])
                        r["seed"] = int(r["seed"])
                        r["inside"] = r["inside"] == "True"
                        if (r["scene"], r["seed"], r["parameter"]) not in seen:
                            seen.add((r["scene"], r["seed"], r["parameter"]))
                            rows.append(r)
        for path in files:
            path.unlink()
        coverage_report(rows, a.seeds)
        return
    if a.part in ("design", "all"):
        design_part()
    if a.part in ("calibration-baseline", "all"):
        calibration_baseline_part()
    if a.part in ("calibration", "all"):
        calibration_part(a.seeds, a.scenes.split(",") if a.scenes else None, first_seed=a.first_seed)


if __name__ == "__main__":
    main()
