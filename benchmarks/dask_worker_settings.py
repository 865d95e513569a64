"""What a Dask worker's settings cost the batch engine: CPU per run measured inside the worker.

The same Monte Carlo chunks (the ``batch_throughput`` workload: the closed-loop ``disturbance`` scene,
``--t-end-s`` per run, chunks of ``--chunk`` runs) are computed, in interleaved rounds, on

* ``hydrogrip``  — ``batch.local_cluster(2)``: workers without Dask's ``MALLOC_TRIM_THRESHOLD_``, without
  the statistical profiler, and with rarer event-loop housekeeping (``batch.QUIET_WORKER_LOOP``; what
  ``--dask local:2`` runs on);
* ``busy-loop``  — the same with Dask's default housekeeping intervals;
* ``no-trim``    — the same as ``busy-loop`` with the profiler on;
* ``no-profile`` — a stock ``LocalCluster`` with only the profiler off;
* ``stock``      — a stock ``LocalCluster(n_workers=2, threads_per_worker=1)``;
* ``fork``       — a 2-process ``ProcessPoolExecutor`` (fork), the ``processes`` backend's pool.

Each chunk reports the process CPU time its worker spent in ``run_chunk`` (``time.process_time``, all of the
worker's threads: the computing thread and whatever the worker's event loop did meanwhile); the figure is
CPU per run, the median over rounds. CPU time is less sensitive than wall time to other load on the
machine, but not immune (caches, GIL hand-overs when a thread is descheduled): the load is reported.

    python benchmarks/dask_worker_settings.py                      # 1000 runs x 5 rounds, 0.3 s runs
    python benchmarks/dask_worker_settings.py --runs 200 --rounds 2

Writes results/dask_worker_settings.md (atomically).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log, write_text_atomic  # noqa: E402

VARIANTS = ("hydrogrip", "busy-loop", "no-trim", "no-profile", "stock", "fork")


def timed_chunk(problem, items):
    """``run_chunk`` on one chunk, with the worker process's CPU and wall time it took [s]."""
    from hydrogrip import montecarlo as mc

    c0, w0 = time.process_time(), time.perf_counter()
    rows = mc.run_chunk(problem, items)
    return time.process_time() - c0, time.perf_counter() - w0, len(rows)


def dd_local(opts):
    from dask.distributed import LocalCluster

    return LocalCluster(**opts)


def clusters():
    """The four Dask clusters of :data:`VARIANTS` (started once)."""
    import dask
    from dask.distributed import LocalCluster

    from hydrogrip.controllers import batch

    stock = dict(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    dask_loop = {k: dask.config.get(k) for k in batch.QUIET_WORKER_LOOP}
    out = {"hydrogrip": batch.local_cluster(2)}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": batch.worker_environ(),
                          "distributed.worker.profile.enabled": False, **dask_loop}):
        out["busy-loop"] = dd_local(stock)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": batch.worker_environ(), **dask_loop}):
        out["no-trim"] = dd_local(stock)
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        out["no-profile"] = LocalCluster(**stock)
    out["stock"] = LocalCluster(**stock)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="runs per round, >= 10 (default 1000)")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds, >= 1 (default 5)")
    ap.add_argument("--chunk", type=int, default=100, help="runs per chunk, >= 1 (default 100)")
    ap.add_argument("--t-end-s", type=float, default=0.3, help="horizon of each run [s], in (0, 60] (default 0.3)")
    ap.add_argument("--out", default=str(RESULTS), help="results folder")
    args = ap.parse_args(argv)
    for name, v, ok, rng in (("--runs", args.runs, args.runs >= 10, ">= 10 runs"),
                             ("--rounds", args.rounds, args.rounds >= 1, ">= 1"),
                             ("--chunk", args.chunk, args.chunk >= 1, ">= 1 runs"),
                             ("--t-end-s", args.t_end_s, 0 < args.t_end_s <= 60, "(0, 60] s")):
        if not ok:
            print(f"dask_worker_settings: error: {name} {v:g} is outside its valid range {rng}", file=sys.stderr)
            return 2
    from concurrent.futures import ProcessPoolExecutor

    from dask.distributed import Client

    import batch_throughput as bt
    from hydrogrip.controllers import batch

    mc, model, dists, problem = bt.setup(args.t_end_s)
    S = mc.draw(dists, args.runs, 1, model)
    chunks = batch.make_chunks([[i, [float(v) for v in s]] for i, s in enumerate(S)], args.chunk)
    mc.prepare(problem)   # the fork pool's workers inherit the compiled loop
    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork"))
    cls = clusters()
    clients = {k: Client(c) for k, c in cls.items()}
    try:
        warm = chunks[0][:5]
        for cl in clients.values():   # every worker builds the plant before the measured rounds
            cl.gather([cl.submit(timed_chunk, problem, warm, pure=False) for _ in range(4)])
        list(pool.map(timed_chunk, [problem] * 4, [warm] * 4))
        res = {k: [] for k in VARIANTS}
        loads = []
        for rnd in range(args.rounds):
            for name in VARIANTS:
                loads.append(os.getloadavg()[0])
                w0 = time.perf_counter()
                if name == "fork":
                    out = list(pool.map(timed_chunk, [problem] * len(chunks), chunks))
                else:
                    cl = clients[name]
                    out = cl.gather([cl.submit(timed_chunk, problem, c, pure=False) for c in chunks])
                wall = time.perf_counter() - w0
                n = sum(o[2] for o in out)
                res[name].append((sum(o[0] for o in out) / n, wall / n))
                log(f"[dask-settings] round {rnd} {name}: {1e3 * res[name][-1][0]:.3f} ms CPU per run in the worker")
    finally:
        for c in clients.values():
            c.close()
        for c in cls.values():
            c.close()
        pool.shutdown()
    med = {k: statistics.median(a for a, _ in v) for k, v in res.items()}
    lines = ["# Dask worker settings: CPU per run inside the worker", "",
             f"Command: `python benchmarks/dask_worker_settings.py --runs {args.runs} --rounds {args.rounds} "
             f"--chunk {args.chunk} --t-end-s {args.t_end_s:g}`", "",
             f"Workload: the batch-throughput Monte Carlo (`disturbance`, {args.t_end_s:g} s per run, "
             f"{args.runs} runs in chunks of {args.chunk}), the same chunks on each variant, {args.rounds} "
             f"interleaved rounds. 1-minute load average at the rounds' starts: {min(loads):.1f}–{max(loads):.1f} "
             "on 2 cores (this benchmark's two workers make 2).", "",
             "| variant | workers | CPU per run, median [ms] | per round [ms] | ÷ fork | study wall per run, median [ms] |",
             "|---|---|---|---|---|---|"]
    desc = {"hydrogrip": "batch.local_cluster(2): no trim setting, no profiler, rarer loop housekeeping",
            "busy-loop": "no trim setting, no profiler, Dask's housekeeping intervals",
            "no-trim": "no trim setting only", "no-profile": "stock, profiler off",
            "stock": "LocalCluster(n_workers=2, threads_per_worker=1)", "fork": "ProcessPoolExecutor(2), fork"}
    for k in VARIANTS:
        lines.append(f"| {k} | {desc[k]} | {1e3 * med[k]:.3f} | "
                     f"{', '.join(f'{1e3 * a:.2f}' for a, _ in res[k])} | {med[k] / med['fork']:.3f} | "
                     f"{1e3 * statistics.median(b for _, b in res[k]):.3f} |")
    lines.append("")
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out_dir / "dask_worker_settings.md", "\n".join(lines))
    log(f"[dask-settings] wrote {out_dir / 'dask_worker_settings.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
