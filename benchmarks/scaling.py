"""Scaling: cost vs horizon, vs number of fingers, and gain-sweep throughput vs workers.

Declared parameters:

* horizon: free-bending, standard rung, cvodes rtol 1e-8 (atol 1e-10), dt_out 0.1 s, t_end = 1, 10, 100, 600 s;
  self-check: the final Δp is the static model's rest pressure (``rest_state``) to 1e-6 relative for t_end = 600 s (the slowest mode, leakage
  against the membrane, has a time constant of ~22 s).
* fingers: free-bending 3 s, full rung (n-fingers), gripper.n = 1, 4, 8, 16, reservoir V0 scaled by n/4 so
  that the same bend fits; cvodes rtol 1e-8; self-check: all fingers bend alike (spread ≤ 1e-9 rad, the
  load is symmetric).
* sweep: ``hydrogrip.controllers.sweep.sweep`` of the closed-loop ``disturbance`` scene (standard rung,
  2 s), a kp × ki grid, 1 and 2 local processes and a Dask ``LocalCluster`` (2 workers, if dask is
  installed); self-check: the three tables are identical.

Writes results/scaling.csv, results/scaling.md and results/scaling.png.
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
from hydrogrip.dynamics.plant import PlantParams  # noqa: E402
from hydrogrip.dynamics.simulate import SimOptions  # noqa: E402

CONFIGS = {
    "tiny": dict(horizons=[1.0, 10.0], fingers=[1, 4], sweep=None, repeats=1),
    "quick": dict(horizons=[1.0, 10.0, 100.0, 600.0], fingers=[1, 4, 8, 16], sweep=(4, 4, 2.0), repeats=3),
    "full": dict(horizons=[1.0, 10.0, 100.0, 600.0], fingers=[1, 4, 8, 16], sweep=(6, 6, 3.0), repeats=3),
}


def horizon_scaling(horizons, repeats):
    rows = []
    sc = scenes.get("free-bending")
    model = scenes.build_model(sc, "standard")
    x_rest, _ = model.rest_state(sc.defaults["current"])
    dp_rest = model.outputs_at(x_rest, model.input_vector(i_cmd=sc.defaults["current"]))["dp"]
    for T in horizons:
        log(f"[scaling] horizon {T:g} s")
        opts = SimOptions(rtol=1e-8, atol=1e-10, dt_out=0.1)
        ts = []
        for _ in range(repeats):
            r = scenes.run(sc, model=model, options=opts, t_end=T)
            ts.append(r.result.stats["wall_solve_s"])
        dp_end = float(r.result.output("dp")[-1])
        if T >= 600:
            assert abs(dp_end - dp_rest) <= 1e-6 * abs(dp_rest), (T, dp_end, dp_rest)
        st = r.result.stats
        rows.append(dict(study="horizon", x=T, n_states=model.n_states, solve_s=statistics.median(ts),
                         setup_s=st["wall_setup_s"], nfev=st["rhs"], nsteps=st["steps"],
                         check=f"dp_end/dp_rest-1={dp_end / dp_rest - 1:.2g}"))
    return rows


def finger_scaling(ns, repeats):
    rows = []
    sc = scenes.get("free-bending")
    for n in ns:
        log(f"[scaling] n = {n} fingers")
        P = PlantParams().with_overrides({"gripper.n": n, "gripper.V0": 17.8e-6 * n / 4})
        model = scenes.build_model(sc, "full", params=P)
        opts = SimOptions(rtol=1e-8, atol=1e-10, dt_out=1e-2)
        ts, ss = [], []
        for _ in range(repeats):
            r = scenes.run(sc, model=model, options=opts, t_end=3.0)
            ts.append(r.result.stats["wall_solve_s"])
            ss.append(r.result.stats["wall_setup_s"])
        ths = [r.result.state(nm) for nm in model.state_names if nm.startswith("finger") and nm.endswith(".theta")]
        spread = float(np.max(np.ptp(np.vstack(ths), axis=0))) if len(ths) > 1 else 0.0
        assert spread <= 1e-9, (n, spread)
        st = r.result.stats
        rows.append(dict(study="fingers", x=n, n_states=model.n_states, solve_s=statistics.median(ts),
                         setup_s=statistics.median(ss), nfev=st["rhs"], nsteps=st["steps"],
                         check=f"finger spread {spread:.1e} rad; theta_end {r.result.output('theta')[-1]:.4f} rad"))
    return rows


def sweep_scaling(spec):
    if spec is None:
        return []
    nkp, nki, T = spec
    from hydrogrip.closed_loop import sweep_problem
    from hydrogrip.controllers.sweep import sweep

    prob = sweep_problem("disturbance", t_end=T)
    kp = np.linspace(0.8e6, 2.4e6, nkp)
    ki = np.linspace(0.5e5, 3e5, nki)
    rows, tables = [], {}
    backends = [("processes", 1), ("processes", 2)]
    try:
        import dask.distributed  # noqa: F401
        backends.append(("dask LocalCluster", 2))
    except ImportError:
        log("[scaling] dask not installed: no Dask row")
    for name, w in backends:
        log(f"[scaling] sweep {nkp}x{nki}: {name}, {w} worker(s)")
        t0 = time.perf_counter()
        if name.startswith("dask"):
            from dask.distributed import LocalCluster
            with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
                t0 = time.perf_counter()
                table, info = sweep(prob, kp, ki, dask_address=cl, progress=False)
        else:
            table, info = sweep(prob, kp, ki, workers=w, progress=False)
        wall = time.perf_counter() - t0
        tables[(name, w)] = table
        rows.append(dict(study="sweep", x=f"{name} x{w}", n_states="", solve_s=wall, setup_s="",
                         nfev="", nsteps="", check=f"{len(table)} runs, {len(table) / wall:.3g} runs/s"))
    ref = tables[("processes", 1)]
    for k, t in tables.items():
        assert [sorted(r.items()) for r in t] == [sorted(r.items()) for r in ref], f"sweep table differs: {k}"
    return rows


def run(mode="quick"):
    cfg = CONFIGS[mode]
    return (horizon_scaling(cfg["horizons"], cfg["repeats"]) + finger_scaling(cfg["fingers"], cfg["repeats"])
            + sweep_scaling(cfg["sweep"]))


def write(rows, mode, outdir=None):
    outdir = Path(outdir or RESULTS)
    suffix = "_tiny" if mode == "tiny" else ""
    write_rows(outdir / f"scaling{suffix}.csv", rows)
    if mode == "tiny":
        return
    lines = [f"# Scaling ({mode})", "", "| study | x | states | solve [s] | setup [s] | RHS evals | steps | check |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        f = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
        lines.append("| " + " | ".join(f(r[k]) for k in ("study", "x", "n_states", "solve_s", "setup_s", "nfev",
                                                          "nsteps", "check")) + " |")
    (outdir / "scaling.md").write_text("\n".join(lines) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    h = [r for r in rows if r["study"] == "horizon"]
    ax[0].loglog([r["x"] for r in h], [r["solve_s"] for r in h], "o-")
    ax[0].set_xlabel("horizon [s]")
    ax[0].set_ylabel("solve wall time [s]")
    ax[0].set_title("free-bending, standard, cvodes 1e-8")
    fg = [r for r in rows if r["study"] == "fingers"]
    ax[1].plot([r["x"] for r in fg], [r["solve_s"] for r in fg], "s-")
    ax[1].set_xlabel("number of fingers n (n-fingers rung)")
    ax[1].set_ylabel("solve wall time [s]")
    ax[1].set_title("free-bending 3 s, full rung")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(outdir / "scaling.png", dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="Scaling study: cost against horizon, finger count and gain-sweep size; "
                                             "writes results/scaling.{csv,md,png} (benchmarks/run.py runs it too).")
    ap.add_argument("mode", nargs="?", default="quick", choices=sorted(CONFIGS), help="sizes (CONFIGS; default quick)")
    mode = ap.parse_args().mode
    rows = run(mode)
    write(rows, mode)
