"""Wall time of each fidelity rung: hydrogrip's CVODES run vs scipy's BDF on the same CasADi model.

Declared parameters (edit here):

* scene ``free-bending`` (1.0 A step at 0.1 s, no object), horizon 10 s, output grid 10 ms;
* rungs ``minimal`` (3 states), ``standard`` (6), ``full`` (14);
* tolerance rtol = 1e-6 for both solvers; absolute tolerance 1e-8 on the states scaled by their
  nominal values (hydrogrip's convention; scipy gets ``atol = 1e-8 · nominal`` per state);
* hydrogrip: ``simulate`` with ``SimOptions(solver="cvodes")`` (CasADi CVODES, symbolic Jacobian);
* scipy: ``solve_ivp(method="BDF")`` with the RHS and the Jacobian evaluated through the model's CasADi
  Functions (``PlantModel.ode`` and its exact Jacobian), restarted at each input breakpoint,
  ``t_eval`` on the same grid;
* median wall time of REPEATS runs in this process (each run includes building its integrator, not the
  model); the model itself is built once per rung and its build time is reported separately.

Self-check: both trajectories must match a tight reference (CVODES rtol 1e-10) and each other, θ within
1e-3 rad on the whole grid, or the script fails (a wrong answer does not count).

Run: ``python benchmarks/rung_timing.py`` (project installed; ~1 min on one core). Writes
``benchmarks/results/rung_timing.csv``, ``rung_timing.md`` and ``rung_timing.png``.
"""

from __future__ import annotations

import csv
import statistics
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from hydrogrip import scenes
from hydrogrip.dynamics.plant import PlantModel
from hydrogrip.dynamics.simulate import SimOptions, simulate

SCENE = "free-bending"
RUNGS = ("minimal", "standard", "full")
T_END = 10.0
DT_OUT = 0.01
RTOL = 1e-6
ATOL = 1e-8
REPEATS = 5
THETA_TOL = 1e-3          # rad, both solvers vs the reference and vs each other
RESULTS = Path(__file__).resolve().parent / "results"


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def hydrogrip_run(model, x0, sched):
    t0 = time.perf_counter()
    r = simulate(model, x0, sched, T_END, SimOptions(solver="cvodes", rtol=RTOL, atol=ATOL, dt_out=DT_OUT))
    wall = time.perf_counter() - t0
    return r.t, r.output("theta"), wall, dict(steps=r.stats["steps"], rhs=r.stats["rhs"], jac=r.stats["jac"])


class ScipyBDF:
    """solve_ivp BDF on the CasADi model: RHS and exact Jacobian from CasADi Functions."""

    def __init__(self, model):
        self.model = model
        self.f = model.ode
        self.J = model.derived.state_jacobian      # the model's exact ∂ẋ/∂x
        self.theta = ca.Function("theta", [model.x, model.u, model.p], [model.y[model.index("y", "theta")]])
        self.N = np.array([v.nominal for v in model.states])

    def run(self, x0, sched, grid):
        m, p = self.model, self.model.p_nominal
        cuts = [0.0] + [b for b in sched.breakpoints() if 0.0 < b < T_END] + [T_END]
        counts = dict(steps="", rhs=0, jac=0)
        t0 = time.perf_counter()
        ts, xs = [0.0], [np.asarray(x0, float)]
        x = np.asarray(x0, float)
        for a, b in zip(cuts[:-1], cuts[1:]):
            u = sched.vector(m, a)
            f = lambda t, xx, u=u: np.asarray(self.f(xx, u, p)).ravel()  # noqa: E731
            jac = lambda t, xx, u=u: np.asarray(self.J(xx, u, p))        # noqa: E731
            t_eval = grid[(grid > a + 1e-12) & (grid <= b + 1e-12)]
            sol = solve_ivp(f, (a, b), x, method="BDF", rtol=RTOL, atol=ATOL * self.N, jac=jac,
                            t_eval=t_eval)
            if not sol.success:
                raise RuntimeError(f"scipy BDF failed in [{a}, {b}]: {sol.message}")
            counts["rhs"] += sol.nfev
            counts["jac"] += sol.njev
            ts.extend(sol.t)
            xs.extend(sol.y.T)
            x = sol.y[:, -1]
        wall = time.perf_counter() - t0
        X = np.array(xs)
        th = np.array([float(self.theta(xx, sched.vector(m, 0.0), p)) for xx in X])
        counts["steps"] = ""   # solve_ivp does not report its step count
        return np.array(ts), th, wall, counts


def main():
    import argparse

    # --help (this study takes no options; anything else is an error, not ignored)
    argparse.ArgumentParser(description=" ".join(__doc__.strip().split("\n\n")[0].split())).parse_args()
    rows = []
    for rung in RUNGS:
        sc = scenes.get(SCENE)
        fid = scenes.fidelity_for(sc, rung)
        PlantModel(fid)                                   # warm-up (imports, CasADi first use)
        builds = []
        for _ in range(3):
            tb = time.perf_counter()
            model = PlantModel(fid)
            builds.append(time.perf_counter() - tb)
        build = statistics.median(builds)
        a, _ = scenes.resolve_args(sc, {}, None)
        x0, sched = sc.setup(model, a)
        ref = simulate(model, x0, sched, T_END, SimOptions(rtol=1e-10, atol=1e-12, dt_out=DT_OUT))
        grid, th_ref = ref.t, ref.output("theta")
        sp = ScipyBDF(model)
        out = {}
        for name, fn in (("hydrogrip cvodes", lambda: hydrogrip_run(model, x0, sched)),
                         ("scipy BDF (CasADi RHS+Jac)", lambda: sp.run(x0, sched, grid))):
            walls, last = [], None
            for k in range(REPEATS):
                t, th, wall, counts = fn()
                walls.append(wall)
                last = (t, th, counts)
            t, th, counts = last
            assert t.shape == grid.shape and np.allclose(t, grid, atol=1e-9), f"{rung} {name}: output grid differs"
            err = float(np.max(np.abs(th - th_ref)))
            assert err < THETA_TOL, f"{rung} {name}: θ error {err:.3g} rad ≥ {THETA_TOL} — does not count"
            out[name] = th
            rows.append(dict(rung=rung, n_states=model.n_states, solver=name, rtol=RTOL,
                             wall_median_s=statistics.median(walls), wall_min_s=min(walls), wall_max_s=max(walls),
                             repeats=REPEATS, model_build_s=build, steps=counts["steps"], rhs=counts["rhs"],
                             jac=counts["jac"], theta_final_deg=float(np.degrees(th[-1])),
                             err_theta_vs_ref_rad=err))
            log(f"{rung:8s} {name:28s} median {statistics.median(walls):.3f} s  θ err {err:.2e} rad  "
                f"rhs {counts['rhs']} jac {counts['jac']}")
        d = float(np.max(np.abs(out["hydrogrip cvodes"] - out["scipy BDF (CasADi RHS+Jac)"])))
        assert d < THETA_TOL, f"{rung}: the two solvers differ by {d:.3g} rad"
        for r in rows[-2:]:
            r["theta_diff_between_solvers_rad"] = d
    RESULTS.mkdir(exist_ok=True)
    keys = list(rows[0])
    with (RESULTS / "rung_timing.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_md(rows)
    write_png(rows)


def write_md(rows):
    import platform
    lines = ["# Rung timing: free-bending 10 s, rtol 1e-6", "",
             f"`python benchmarks/rung_timing.py` — median of {REPEATS} runs in one process "
             f"({platform.processor() or platform.machine()}, shared 2-core machine; absolute numbers move "
             "with the load, ratios less). Each run includes building its integrator, not the model "
             "(model build time is its own column). Both solvers use the same CasADi model; scipy's "
             "RHS/Jacobian go through CasADi Function calls from Python. θ error is against CVODES at "
             "rtol 1e-10 on the 10 ms grid; a run with error ≥ 1e-3 rad would have failed the script.", "",
             "| rung | states | solver | wall median [s] | min–max [s] | model build [s] | steps | RHS evals | Jac evals | θ final [deg] | max θ error [rad] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['rung']} | {r['n_states']} | {r['solver']} | {r['wall_median_s']:.3f} | "
                     f"{r['wall_min_s']:.3f}–{r['wall_max_s']:.3f} | {r['model_build_s']:.2f} | {r['steps'] or 'n/a'} | {r['rhs']} | "
                     f"{r['jac']} | {r['theta_final_deg']:.3f} | {r['err_theta_vs_ref_rad']:.1e} |")
    lines += ["", "The rungs do not simulate the same physics: `minimal` has an ideal motor (no motor friction), so "
              "the same 1.0 A step bends it further (114° vs 81° at 10 s) along a longer path; it is not "
              "cheaper than `standard` under CVODES here. `model build` is the median of 3 "
              "`PlantModel(...)` constructions after a warm-up.", "", "Speed-up of hydrogrip's CVODES over scipy BDF on the same model: " + ", ".join(
        f"{rung} {sp['wall_median_s'] / hg['wall_median_s']:.1f}×"
        for rung in RUNGS
        for hg in [next(r for r in rows if r['rung'] == rung and r['solver'].startswith('hydrogrip'))]
        for sp in [next(r for r in rows if r['rung'] == rung and r['solver'].startswith('scipy'))]) + ".", ""]
    (RESULTS / "rung_timing.md").write_text("\n".join(lines))


def write_png(rows):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 3.5))
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    xs = np.arange(len(RUNGS))
    for k, s in enumerate(solvers):
        vals = [next(r["wall_median_s"] for r in rows if r["rung"] == rung and r["solver"] == s) for rung in RUNGS]
        ax.bar(xs + (k - 0.5) * 0.38, vals, 0.38, label=s)
    ax.set_xticks(xs, [f"{rung}\n({next(r['n_states'] for r in rows if r['rung'] == rung)} states)" for rung in RUNGS])
    ax.set_ylabel("wall time, median [s]")
    ax.set_yscale("log")
    ax.set_title("free-bending 10 s, rtol 1e-6")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(RESULTS / "rung_timing.png", dpi=120)


if __name__ == "__main__":
    main()
