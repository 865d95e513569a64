"""Throughput of the batch engine (hydrogrip.controllers.batch) from 16 to 10,000 runs.

Workload: a Monte Carlo study of the closed-loop ``disturbance`` scene (standard rung + entrained-air
oil, 1 kHz controller, tuned gains), a horizon ``--t-end-s`` (default 1.5 s) with the 20 N push over its
middle third, sampling
``pump.K_leak`` (lognormal σ_ln 0.5), ``oil.alpha0`` (uniform 0.1–2 %) and ``object.theta_c`` (uniform
42–50°), seed 1 — the same rows whatever the backend (checked: every backend's rows are identical to the
serial ones, bit for bit). Backends: ``serial`` (1 worker, this process), ``processes`` (2 local workers,
fork), ``dask`` (a 2-worker ``LocalCluster``, processes, 1 thread each; started once before the sizes,
its start-up time reported separately; the workers build the plant on their first task, inside the
first, smallest study).

Goals (issue 17): ≥ 1.8× on 2 workers at ≥ 1,000 runs; Dask within 10 % of processes at ≥ 1,000 runs;
per-run overhead ≤ 2× a single run's engine time, where the engine time is the compiled closed loop of
one run (``run_batch``, median of 20 in this process) and the overhead is the serial wall time per run
minus it (steady state, hold check, controller start, metrics, the engine's dispatch).

    python benchmarks/batch_throughput.py --sizes 16,100,1000                     # 1.5 s runs
    python benchmarks/batch_throughput.py --t-end-s 0.3 --tag short               # 16 ... 10,000 runs
    python benchmarks/batch_throughput.py --sizes 16,64 --tag tiny

Writes results/batch_throughput{_TAG}.csv, .md and .png. Timings are wall clock: on a shared machine they
are contended, and the file says so.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log, write_rows, write_text_atomic  # noqa: E402

VARY = ["pump.K_leak=lognormal:nom:0.5", "oil.alpha0=uniform:0.001:0.02", "object.theta_c=uniform:0.733:0.873"]


def setup(t_end):
    from hydrogrip import montecarlo as mc
    from hydrogrip import scenes

    model = scenes.build_model(scenes.get("disturbance"))
    dists = mc.parse_vary(VARY, model)
    problem = mc.study_problem("disturbance", names=[d.name for d in dists], t_end=t_end, push_start=t_end / 3,
                               push_duration=t_end / 3)
    return mc, model, dists, problem


def engine_time(mc, problem, model, dists, n=20):
    """Median wall time of the compiled closed loop of one run (run_batch), and of one whole run (run_chunk)."""
    from hydrogrip.controllers.loop import LoopOptions, auto_substeps, run_batch

    mc.prepare(problem)
    m, ctrl = mc._setup(problem)
    S = mc.draw(dists, n, 99, model)
    b = problem.base
    eng, whole = [], []
    for i, s in enumerate(S):
        p = m.param_vector(dict(zip(problem.names, s)))
        x0, u0 = m.operating_point(b.theta_start, p=p)
        xc0 = ctrl.steady_state(x0, u0, b.theta_start, p=p)
        nsub = max(int(b.substeps), auto_substeps(m, x0, u0, ctrl.dt, p))
        t0 = time.perf_counter()
        run_batch(m, ctrl, x0, xc0, b.schedule, b.t_end, [(problem.kp, problem.ki)],
                  LoopOptions(engine="fixed", substeps=nsub), p=p)
        eng.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        mc.run_chunk(problem, [[i, [float(v) for v in s]]])
        whole.append(time.perf_counter() - t0)
    return statistics.median(eng), statistics.median(whole)


def canon(rows):
    return json.dumps(rows, sort_keys=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="16,100,1000,10000", help="study sizes [runs], comma-separated")
    ap.add_argument("--t-end-s", type=float, default=1.5, help="horizon of each run [s] (default 1.5)")
    ap.add_argument("--backends", default="serial,processes,dask", help="subset of serial,processes,dask")
    ap.add_argument("--tag", default="", help="suffix of the result files (e.g. tiny)")
    ap.add_argument("--out", default=str(RESULTS), help="results folder")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
        assert all(s >= 1 for s in sizes)
    except (ValueError, AssertionError):
        print(f"batch_throughput: error: --sizes '{args.sizes}' must be whole numbers >= 1 [runs]", file=sys.stderr)
        return 2
    backends = [b for b in args.backends.split(",") if b]
    if not backends or set(backends) - {"serial", "processes", "dask"}:
        print(f"batch_throughput: error: --backends '{args.backends}' must list serial, processes, dask",
              file=sys.stderr)
        return 2
    if not (0 < args.t_end_s <= 60):
        print(f"batch_throughput: error: --t-end-s {args.t_end_s:g} s must be in (0, 60] s", file=sys.stderr)
        return 2
    out = Path(args.out)
    suffix = f"_{args.tag}" if args.tag else ""
    mc, model, dists, problem = setup(args.t_end_s)
    eng, whole = engine_time(mc, problem, model, dists)
    log(f"[batch] engine {eng * 1e3:.2f} ms per run, whole run {whole * 1e3:.2f} ms")
    import contextlib

    cluster_s = float("nan")
    rows = []
    with contextlib.ExitStack() as stack:
        client = None
        if "dask" in backends:
            from dask.distributed import Client, LocalCluster

            t0 = time.perf_counter()
            cluster = stack.enter_context(LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                                       dashboard_address=":0"))
            client = stack.enter_context(Client(cluster))
            cluster_s = time.perf_counter() - t0
        for n in sizes:
            samples = mc.draw(dists, n, 1, model)
            ref = None
            for be in backends:
                kw = {"workers": 1} if be == "serial" else ({"workers": 2} if be == "processes" else
                                                             {"dask_address": client})
                log(f"[batch] {n} runs on {be}")
                load = os.getloadavg()[0]
                t0 = time.perf_counter()
                res, info = mc.run_study(problem, samples, progress=False, **kw)
                wall = time.perf_counter() - t0
                c = canon(res)
                if ref is None:
                    ref = c
                same = c == ref
                assert same, f"{be} rows differ from {backends[0]} at {n} runs"
                rows.append(dict(runs=n, backend=be, workers=info["workers"], chunks=info["chunks"], wall_s=wall,
                                 runs_per_s=n / wall, per_run_ms=1e3 * wall / n,
                                 dropped=sum(r["dropped"] for r in res), identical=same, load_1min=load))
            report(rows, out, suffix, eng, whole, cluster_s, args)   # after every size: a partial table survives
    log(f"[batch] wrote {out / f'batch_throughput{suffix}.md'}")
    return 0


def report(rows, out, suffix, eng, whole, cluster_s, args):
    by = {(r["runs"], r["backend"]): r for r in rows}
    for r in rows:
        s = by.get((r["runs"], "serial"))
        r["speedup_vs_serial"] = s["wall_s"] / r["wall_s"] if s else float("nan")
        pr = by.get((r["runs"], "processes"))
        r["vs_processes"] = r["runs_per_s"] / pr["runs_per_s"] if pr else float("nan")
    rows = [dict(r) for r in rows]
    write_rows(out / f"batch_throughput{suffix}.csv", [dict(r) for r in rows])
    write_md(out / f"batch_throughput{suffix}.md", rows, eng, whole, cluster_s, args)
    plot(out / f"batch_throughput{suffix}.png", rows, eng)


def write_md(path, rows, eng, whole, cluster_s, args):
    big = [r for r in rows if r["runs"] >= 1000]
    sp = [r["speedup_vs_serial"] for r in big if r["backend"] == "processes"]
    dk = [r["vs_processes"] for r in big if r["backend"] == "dask"]
    ser = [r for r in rows if r["backend"] == "serial"]
    over_rows = [r for r in ser if r["runs"] >= 100] or ser
    over = [(r["per_run_ms"] / 1e3 - eng) / eng for r in over_rows]
    over_at = ", ".join(str(r["runs"]) for r in over_rows)
    lines = [f"# Batch engine throughput{' (' + args.tag + ')' if args.tag else ''}", "",
             f"Command: `python benchmarks/batch_throughput.py --sizes {args.sizes} --t-end-s {args.t_end_s:g} "
             f"--backends {args.backends}{' --tag ' + args.tag if args.tag else ''}`", "",
             "**Machine:** 2 cores, **shared** with other sessions while this ran (wall-clock timings are contended; "
             "the last column is the 1-minute load average when each study started — above 2 the studies competed "
             "for the cores; compare the ratios within this run, and re-run on a quiet machine for absolute numbers).",
             "",
             f"Workload: Monte Carlo of the `disturbance` scene, {args.t_end_s:g} s per run ({int(round(args.t_end_s * 1000))} "
             f"controller samples, 20 N push from {args.t_end_s / 3:.3g} s to {2 * args.t_end_s / 3:.3g} s), varying " + ", ".join(f"`{v}`" for v in VARY) + ", seed 1.", "",
             f"Single run: engine (compiled closed loop) {eng * 1e3:.2f} ms, whole run in this process "
             f"{whole * 1e3:.2f} ms (medians of 20). Dask LocalCluster start-up (2 workers): {cluster_s:.2f} s "
             "(not in the table's wall times; the workers' first plant build is).", "",
             "| runs | backend | workers | chunks | wall [s] | runs/s | per run [ms] | × serial | ÷ processes | identical rows "
             "| load avg at start |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['runs']} | {r['backend']} | {r['workers']} | {r['chunks']} | {r['wall_s']:.3g} | "
                     f"{r['runs_per_s']:.3g} | {r['per_run_ms']:.3g} | {r['speedup_vs_serial']:.3g} | "
                     f"{r['vs_processes']:.3g} | {r['identical']} | {r['load_1min']:.1f} |")
    lines += ["", "Goals at ≥ 1,000 runs:", "",
              f"* 2 workers ≥ 1.8× serial: measured {', '.join(f'{v:.2f}×' for v in sp) or 'not run'}"
              f" → {'met' if sp and min(sp) >= 1.8 else 'NOT met' if sp else 'n/a'}",
              f"* Dask within 10 % of processes: measured {', '.join(f'{v:.3f}' for v in dk) or 'not run'}"
              f" → {'met' if dk and min(dk) >= 0.9 else 'NOT met' if dk else 'n/a'}",
              f"* per-run overhead ≤ 2× engine time: (serial wall per run − engine) / engine = "
              f"{', '.join(f'{v:.2f}' for v in over) or 'n/a'} (serial, at {over_at or '-'} runs)"
              f" → {'met' if over and max(over) <= 2 else 'NOT met' if over else 'n/a'}; back to back in one "
              f"process (whole run − engine) / engine = {(whole - eng) / eng:.2f}", ""]
    write_text_atomic(path, "\n".join(lines))


def plot(path, rows, eng):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for be, mk in (("serial", "o-"), ("processes", "s-"), ("dask", "^-")):
        rr = [r for r in rows if r["backend"] == be]
        if rr:
            ax[0].semilogx([r["runs"] for r in rr], [r["runs_per_s"] for r in rr], mk, label=be)
            ax[1].semilogx([r["runs"] for r in rr], [r["speedup_vs_serial"] for r in rr], mk, label=be)
    ax[0].axhline(1.0 / eng, color="0.5", ls=":", label="1 / engine time (1 worker)")
    ax[0].set_ylabel("throughput [runs/s]")
    ax[1].axhline(1.8, color="r", ls=":", lw=0.8, label="goal 1.8×")
    ax[1].set_ylabel("speed-up vs serial [1]")
    for a in ax:
        a.set_xlabel("study size [runs]")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle("batch engine: disturbance Monte Carlo (2-core machine, shared)")
    fig.tight_layout()
    tmp = str(path) + ".tmp.png"
    fig.savefig(tmp, dpi=90)
    os.replace(tmp, path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
