"""Throughput of the batch engine (hydrogrip.controllers.batch) from 16 to 10,000 runs.

Workload: a Monte Carlo study of the closed-loop ``disturbance`` scene (standard rung + entrained-air
oil, 1 kHz controller, tuned gains), a horizon ``--t-end-s`` (default 1.5 s) with the 20 N push over its
middle third, sampling
``pump.K_leak`` (lognormal σ_ln 0.5), ``oil.alpha0`` (uniform 0.1–2 %) and ``object.theta_c`` (uniform
42–50°), seed 1 — the same rows whatever the backend (checked: every backend's rows are identical to the
serial ones, bit for bit). Backends: ``serial`` (1 worker, this process), ``processes`` (2 local workers,
fork), ``dask`` (hydrogrip's 2-worker ``batch.local_cluster``: processes, 1 thread each, workers started
without Dask's ``MALLOC_TRIM_THRESHOLD_``; what ``--dask local:2`` runs on) and ``dask-default`` (a stock
2-worker ``LocalCluster`` with Dask's default worker environment, for comparison). Each cluster is started
for its own study and closed after it (idle Dask workers use 0.10–0.13 cores each, measured with two clusters
kept alive: they slowed the serial and process studies), its start-up time reported separately; a warm-up
run on each worker builds the plant before the clock starts, as the pool's forked workers inherit it.

Goals (issue 17): ≥ 1.8× on 2 workers at ≥ 1,000 runs; Dask within 10 % of processes at ≥ 1,000 runs;
per-run overhead ≤ 2× a single run's engine time, where the engine time is the compiled closed loop of
one run (``run_batch``, median of 20 in this process) and the overhead is the serial wall time per run
minus it (steady state, hold check, controller start, metrics, the engine's dispatch).

    python benchmarks/batch_throughput.py --sizes 16,100,1000                     # 1.5 s runs
    python benchmarks/batch_throughput.py --t-end-s 0.3 --tag short               # 16 ... 10,000 runs
    python benchmarks/batch_throughput.py --sizes 16,64 --tag tiny

Writes results/batch_throughput{_TAG}.csv, .md and .png. Timings are wall clock, with the CPU time of the
computing processes beside them; the file states the machine's load during each study, measured: the CPU
that everything else on the machine used while it ran (/proc/stat minus this benchmark's own processes) —
**quiet** below 0.3 cores on average (QUIET_OTHERS, about a 1-minute load average of 1.3 on the 2 cores with a
serial study running), else **contended** — with the 1-minute load average at its start and end and the
hypervisor's steal time beside it.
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

OBJECT = "weight-contact"
VARY = ["pump.K_leak=lognormal:nom:0.5", "oil.alpha0=uniform:0.001:0.02", "object.theta_c=uniform:0.733:0.873"]


def setup(t_end):
    from hydrogrip import montecarlo as mc

    # the weight-contact object, asked for explicitly (the scene's default object level may change): the
    # workload whose throughput is measured is the compiled batch loop's, the same since this benchmark began
    model = mc.study_model("disturbance", object=OBJECT)
    dists = mc.parse_vary(VARY, model)
    problem = mc.study_problem("disturbance", names=[d.name for d in dists], t_end=t_end, push_start=t_end / 3,
                               push_duration=t_end / 3, object=OBJECT)
    return mc, model, dists, problem


def engine_time(mc, problem, model, dists, n=20):
    """One run's cost in this process, medians over ``n`` runs: wall and CPU time of the compiled closed loop
    (``run_batch``, the engine) and of the whole run (``run_chunk``); and the CPU time of the whole run's parts
    (steady state + controller start, engine, the rest: metrics, row, dispatch inside the chunk)."""
    from hydrogrip.controllers.loop import LoopOptions, auto_substeps, run_batch

    mc.prepare(problem)
    m, ctrl = mc._setup(problem)
    S = mc.draw(dists, n, 99, model)
    b = problem.base
    eng, whole, eng_cpu, whole_cpu, op_cpu = [], [], [], [], []
    for i, s in enumerate(S):
        p = m.param_vector(dict(zip(problem.names, s)))
        c0 = time.process_time()
        x0, u0 = m.operating_point(b.theta_start, p=p)
        xc0 = ctrl.steady_state(x0, u0, b.theta_start, p=p)
        op_cpu.append(time.process_time() - c0)
        nsub = max(int(b.substeps), auto_substeps(m, x0, u0, ctrl.dt, p))
        t0, c0 = time.perf_counter(), time.process_time()
        run_batch(m, ctrl, x0, xc0, b.schedule, b.t_end, [(problem.kp, problem.ki)],
                  LoopOptions(engine="fixed", substeps=nsub), p=p)
        eng.append(time.perf_counter() - t0)
        eng_cpu.append(time.process_time() - c0)
        t0, c0 = time.perf_counter(), time.process_time()
        mc.run_chunk(problem, [[i, [float(v) for v in s]]])
        whole.append(time.perf_counter() - t0)
        whole_cpu.append(time.process_time() - c0)
    med = statistics.median
    return dict(engine_s=med(eng), whole_s=med(whole), engine_cpu_s=med(eng_cpu), whole_cpu_s=med(whole_cpu),
                steady_cpu_s=med(op_cpu))


def _tick() -> float:
    return float(os.sysconf("SC_CLK_TCK")) if hasattr(os, "sysconf") else 100.0


def own_cpu_s() -> dict:
    """CPU times [s] of this benchmark: ``main`` (the thread that runs a serial study), ``process`` (this
    process, with the Dask scheduler's thread), ``children`` (reaped children: the pool's workers) and
    ``descendants`` (live descendants: a LocalCluster's nannies and workers, read from /proc; Linux)."""
    import resource

    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = {"main": time.thread_time(), "process": time.process_time(), "children": r.ru_utime + r.ru_stime,
           "descendants": 0.0}
    parent, cpu = {}, {}
    for d in os.listdir("/proc") if os.path.isdir("/proc") else []:
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parent[int(d)] = int(fields[1])
        cpu[int(d)] = (int(fields[11]) + int(fields[12])) / _tick()    # utime, stime
    me = os.getpid()
    for pid in cpu:
        q, seen = pid, 0
        while q in parent and q != me and q > 1 and seen < 64:
            q, seen = parent[q], seen + 1
        if q == me and pid != me:
            out["descendants"] += cpu[pid]
    return out


def study_cpu_s(backend: str, a: dict, b: dict) -> tuple[float, float]:
    """(the backend's computing CPU, everything this benchmark used) [s] between two :func:`own_cpu_s`: serial —
    the main thread; processes — the main thread and the pool's workers; dask — this process (the scheduler)
    and the cluster's processes. The second also holds what the idle cluster used meanwhile."""
    d = {k: b[k] - a[k] for k in a}
    mine = {"serial": d["main"], "processes": d["main"] + d["children"],
            "dask": d["process"] + d["descendants"]}[backend.split("-")[0]]
    return mine, d["process"] + d["children"] + d["descendants"]


def machine_cpu_s() -> tuple[float, float]:
    """(busy, steal) core-seconds of the whole machine since boot (/proc/stat; nan without it): busy is every
    state but idle, iowait and steal; steal is time the hypervisor gave this VM's cores to others."""
    try:
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return float("nan"), float("nan")
    user, nice, system, idle, iowait, irq, softirq, steal = (v + [0] * 8)[:8]
    return (user + nice + system + irq + softirq) / _tick(), steal / _tick()


BACKENDS = ("serial", "processes", "dask", "dask-default")


def start_cluster(backend: str):
    """(cluster, client) of a Dask backend: hydrogrip's ``batch.local_cluster(2)`` or a stock 2-worker one."""
    from dask.distributed import Client, LocalCluster

    from hydrogrip.controllers import batch

    if backend == "dask":
        cluster = batch.local_cluster(2)
    else:
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    return cluster, Client(cluster)


def warm_worker(problem, items):
    """Run on every worker before the clock starts: builds the study's plant and compiled loop there, as the
    process pool's workers inherit them from this process (``prepare``) and the serial study has them."""
    from hydrogrip import montecarlo as mc

    mc.run_chunk(problem, items)
    return True


def canon(rows):
    return json.dumps(rows, sort_keys=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="16,100,1000,10000", help="study sizes [runs], comma-separated")
    ap.add_argument("--t-end-s", type=float, default=1.5, help="horizon of each run [s] (default 1.5)")
    ap.add_argument("--backends", default="serial,processes,dask,dask-default",
                    help="subset of serial,processes,dask,dask-default")
    ap.add_argument("--rounds", type=int, default=1,
                    help="repeat every size's studies this many times, the backends interleaved (odd rounds in reverse "
                         "order), so that a phase of the machine's speed falls on all backends alike; the goals use "
                         "the median over the rounds of the ratios within a round (default 1)")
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
    if not backends or set(backends) - set(BACKENDS):
        print(f"batch_throughput: error: --backends '{args.backends}' must list some of {', '.join(BACKENDS)}",
              file=sys.stderr)
        return 2
    if not (1 <= args.rounds <= 20):
        print(f"batch_throughput: error: --rounds {args.rounds} must be a whole number in [1, 20]", file=sys.stderr)
        return 2
    if not (0 < args.t_end_s <= 60):
        print(f"batch_throughput: error: --t-end-s {args.t_end_s:g} s must be in (0, 60] s", file=sys.stderr)
        return 2
    out = Path(args.out)
    suffix = f"_{args.tag}" if args.tag else ""
    mc, model, dists, problem = setup(args.t_end_s)
    one = engine_time(mc, problem, model, dists)
    eng, whole = one["engine_s"], one["whole_s"]
    log(f"[batch] engine {eng * 1e3:.2f} ms per run, whole run {whole * 1e3:.2f} ms (CPU: engine "
        f"{one['engine_cpu_s'] * 1e3:.2f} ms, whole {one['whole_cpu_s'] * 1e3:.2f} ms)")

    cluster_s = {}
    rows = []
    for n in sizes:
        samples = mc.draw(dists, n, 1, model)
        ref = None
        for k, be in ((k, be) for k in range(args.rounds) for be in (backends if k % 2 == 0 else backends[::-1])):
            kw = {"workers": 1} if be == "serial" else {"workers": 2}
            dask_parts = None
            if be.startswith("dask"):
                # a cluster for this study only: idle Dask workers use 0.10-0.13 cores each (measured), which
                # a cluster kept alive would take from the other backends' studies
                t0 = time.perf_counter()
                dask_parts = start_cluster(be)
                cluster_s.setdefault(be, []).append(time.perf_counter() - t0)
                dask_parts[1].run(warm_worker, problem, [[0, [float(v) for v in samples[0]]]])
                kw = {"dask_address": dask_parts[1]}
            log(f"[batch] {n} runs on {be}" + (f", round {k + 1} of {args.rounds}" if args.rounds > 1 else ""))
            load = os.getloadavg()[0]
            own0, (busy0, steal0) = own_cpu_s(), machine_cpu_s()
            t0 = time.perf_counter()
            res, info = mc.run_study(problem, samples, progress=False, **kw)
            wall = time.perf_counter() - t0
            own1, (busy1, steal1) = own_cpu_s(), machine_cpu_s()
            load_end = os.getloadavg()[0]
            # core-seconds used by the backend's computing processes, and by everything else on the machine
            # (all of this benchmark's processes taken out), over the study's wall time
            cpu, ours = study_cpu_s(be, own0, own1)
            others = max(0.0, (busy1 - busy0) - ours) / wall
            steal = (steal1 - steal0) / wall
            c = canon(res)
            if ref is None:
                ref = c
            same = c == ref
            assert same, f"{be} rows differ from {backends[0]} at {n} runs"
            if dask_parts is not None:
                dask_parts[1].close()
                dask_parts[0].close()
            rows.append(dict(runs=n, backend=be, round=k + 1, workers=info["workers"], chunks=info["chunks"], wall_s=wall,
                             runs_per_s=n / wall, per_run_ms=1e3 * wall / n, cpu_s=cpu,
                             cpu_per_run_ms=1e3 * cpu / n, cores_busy=cpu / wall, others_cores=others,
                             steal_cores=steal, dropped=sum(r["dropped"] for r in res), identical=same,
                             load_1min=load, load_1min_end=load_end, machine=machine_state(others)))
        report(rows, out, suffix, one, cluster_s, args)   # after every size: a partial table survives
    log(f"[batch] wrote {out / f'batch_throughput{suffix}.md'}")
    return 0


#: the machine counts as quiet for a study when everything else on it used less than this many cores on average
#: over the study (≈ a 1-minute load average below 1.3 on the 2 cores while a serial study runs). The load
#: average itself is reported too, but it cannot be the test: after a 2-worker study it stays near 2 for a
#: minute from this benchmark's own work.
QUIET_OTHERS = 0.3


def machine_state(others_cores: float) -> str:
    return "quiet" if others_cores < QUIET_OTHERS else "contended"


def report(rows, out, suffix, one, cluster_s, args):
    by = {(r["runs"], r["backend"], r["round"]): r for r in rows}     # ratios within a round: studies close in time
    for r in rows:
        s = by.get((r["runs"], "serial", r["round"]))
        r["speedup_vs_serial"] = s["wall_s"] / r["wall_s"] if s else float("nan")
        pr = by.get((r["runs"], "processes", r["round"]))
        r["vs_processes"] = r["runs_per_s"] / pr["runs_per_s"] if pr else float("nan")
    rows = [dict(r) for r in rows]
    write_rows(out / f"batch_throughput{suffix}.csv", [dict(r) for r in rows])
    write_md(out / f"batch_throughput{suffix}.md", rows, one, cluster_s, args)
    plot(out / f"batch_throughput{suffix}.png", rows, one["engine_s"])


def per_size(rows, backend, key, unit=""):
    """The goal's figure per study size: the median over the rounds of ``key`` (a ratio within one round), and a
    text with the rounds' values when there are several."""
    meds, parts = [], []
    for n in sorted({r["runs"] for r in rows}):
        vals = [r[key] for r in rows if r["runs"] == n and r["backend"] == backend]
        if not vals:
            continue
        med = statistics.median(vals)
        meds.append(med)
        fmt = "{:.2f}" if unit else "{:.3f}"
        txt = f"{fmt.format(med)}{unit} at {n} runs"
        if len(vals) > 1:
            txt += f" (median of {len(vals)} interleaved rounds: " + ", ".join(fmt.format(v) + unit for v in vals) + ")"
        parts.append(txt)
    return meds, "; ".join(parts)


def write_md(path, rows, one, cluster_s, args):
    eng, whole = one["engine_s"], one["whole_s"]
    big = [r for r in rows if r["runs"] >= 1000]
    sp, sp_txt = per_size(big, "processes", "speedup_vs_serial", "×")
    dk, dk_txt = per_size(big, "dask", "vs_processes")
    dk0, dk0_txt = per_size(big, "dask-default", "vs_processes")
    ser = [r for r in rows if r["backend"] == "serial"]
    over_rows = [r for r in ser if r["runs"] >= 100] or ser
    over = [(r["per_run_ms"] / 1e3 - eng) / eng for r in over_rows]
    over_cpu = [(r["cpu_per_run_ms"] / 1e3 - one["engine_cpu_s"]) / one["engine_cpu_s"] for r in over_rows]
    over_at = ", ".join(str(r["runs"]) for r in over_rows)
    oth = [r["others_cores"] for r in rows]
    n_quiet = sum(r["machine"] == "quiet" for r in rows)
    span = f"other processes used {min(oth):.2f}–{max(oth):.2f} cores on average during the studies"
    if n_quiet == len(rows):
        machine = f"**quiet** during every study ({span}; quiet = below {QUIET_OTHERS:g})"
    elif n_quiet == 0:
        machine = (f"**contended** during every study ({span}, at or above {QUIET_OTHERS:g}: other sessions "
                   "competed for the cores; compare the ratios within this run, and re-run on a quiet machine for a "
                   "verdict)")
    else:
        machine = (f"**mixed**: quiet during {n_quiet} of {len(rows)} studies, contended during the others ({span}; "
                   f"quiet = below {QUIET_OTHERS:g}; see the last columns)")
    share = {k: one[k] / one["whole_cpu_s"] for k in ("steady_cpu_s", "engine_cpu_s")}
    lines = [f"# Batch engine throughput{' (' + args.tag + ')' if args.tag else ''}", "",
             f"Command: `python benchmarks/batch_throughput.py --sizes {args.sizes} --t-end-s {args.t_end_s:g} "
             f"--backends {args.backends}{f' --rounds {args.rounds}' if args.rounds > 1 else ''}"
             f"{' --tag ' + args.tag if args.tag else ''}`", "",
             f"**Machine:** 2 cores, {machine}. `cores busy` is the core-seconds the backend's computing processes "
             "used (serial: the main thread; processes: it and the pool's workers; dask: this process with the "
             "scheduler, and the cluster's nannies and workers) over the study's wall time: 2 workers that get both "
             "cores show ≈ 2; `dask` is hydrogrip's `batch.local_cluster(2)` (the workers start without Dask's "
             "`MALLOC_TRIM_THRESHOLD_=65536`, which switches glibc's dynamic mmap threshold off; see "
             "controllers/batch.py), `dask-default` a stock `LocalCluster(n_workers=2, threads_per_worker=1)`; "
             "`others` is the same for everything else on the machine (/proc/stat less all of this "
             "benchmark's processes), `steal` the cores the hypervisor gave to other machines.", "",
             f"Workload: Monte Carlo of the `disturbance` scene with the `{OBJECT}` object (asked for explicitly), "
             f"{args.t_end_s:g} s per run ({int(round(args.t_end_s * 1000))} "
             f"controller samples, 20 N push from {args.t_end_s / 3:.3g} s to {2 * args.t_end_s / 3:.3g} s), varying "
             + ", ".join(f"`{v}`" for v in VARY) + ", seed 1.", "",
             f"Single run (medians of 20, in this process): engine (compiled closed loop, `run_batch`) "
             f"{eng * 1e3:.2f} ms wall / {one['engine_cpu_s'] * 1e3:.2f} ms CPU; whole run (`run_chunk`) "
             f"{whole * 1e3:.2f} ms wall / {one['whole_cpu_s'] * 1e3:.2f} ms CPU, of which the steady state and "
             f"controller start {one['steady_cpu_s'] * 1e3:.2f} ms ({100 * share['steady_cpu_s']:.0f} %), the engine "
             f"{100 * share['engine_cpu_s']:.0f} %, the rest (metrics, row) "
             f"{100 * (1 - share['steady_cpu_s'] - share['engine_cpu_s']):.0f} %. Dask cluster start-up "
             f"(2 workers, median over its studies): " + (", ".join(f"{k} {statistics.median(v):.2f} s" for k, v in cluster_s.items()) or "not run")
             + " (not in the table's wall times, nor is the workers' plant build: a warm-up run on each worker "
             "before the clock starts). Each Dask cluster runs only during its own studies.", "",
             "| runs | backend | round | workers | chunks | wall [s] | runs/s | per run [ms] | × serial | ÷ processes "
             "| CPU per run [ms] | cores busy | others [cores] | steal [cores] | identical rows "
             "| load avg at start → end | machine |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['runs']} | {r['backend']} | {r.get('round', 1)} | {r['workers']} | {r['chunks']} | {r['wall_s']:.3g} | "
                     f"{r['runs_per_s']:.3g} | {r['per_run_ms']:.3g} | {r['speedup_vs_serial']:.3g} | "
                     f"{r['vs_processes']:.3g} | {r['cpu_per_run_ms']:.3g} | {r['cores_busy']:.2f} | "
                     f"{r['others_cores']:.2f} | {r['steal_cores']:.2f} | {r['identical']} | "
                     f"{r['load_1min']:.2f} → {r['load_1min_end']:.2f} | {r['machine']} |")
    lines += ["", "Goals at ≥ 1,000 runs:", "",
              f"* 2 workers ≥ 1.8× serial: measured {sp_txt or 'not run'}"
              f" → {'met' if sp and min(sp) >= 1.8 else 'NOT met' if sp else 'n/a'}",
              f"* Dask within 10 % of processes: measured {dk_txt or 'not run'}"
              f" → {'met' if dk and min(dk) >= 0.9 else 'NOT met' if dk else 'n/a'}"
              + (f" (Dask's stock worker environment, `dask-default`: {dk0_txt})" if dk0 else ""),
              f"* per-run overhead ≤ 2× engine time: (serial wall per run − engine) / engine = "
              f"{', '.join(f'{v:.2f}' for v in over) or 'n/a'} (serial, at {over_at or '-'} runs)"
              f" → {'met' if over and max(over) <= 2 else 'NOT met' if over else 'n/a'}; in CPU time "
              f"{', '.join(f'{v:.2f}' for v in over_cpu) or 'n/a'}; back to back in one "
              f"process (whole run − engine) / engine = {(whole - eng) / eng:.2f}", ""]
    if not big:
        lines += ["(No study of ≥ 1,000 runs in this file: the goals are judged on the full sizes.)", ""]
    write_text_atomic(path, "\n".join(lines))


def plot(path, rows, eng):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for be, mk in (("serial", "o-"), ("processes", "s-"), ("dask", "^-"), ("dask-default", "v--")):
        rr = [r for r in rows if r["backend"] == be]
        if rr:
            ns = sorted({r["runs"] for r in rr})          # the line through the medians over rounds, every round a dot
            for a, key in ((ax[0], "runs_per_s"), (ax[1], "speedup_vs_serial")):
                med = [statistics.median(r[key] for r in rr if r["runs"] == n) for n in ns]
                line, = a.semilogx(ns, med, mk, label=be)
                if any(r.get("round", 1) > 1 for r in rr):
                    a.plot([r["runs"] for r in rr], [r[key] for r in rr], ".", color=line.get_color(), alpha=0.5)
    ax[0].axhline(1.0 / eng, color="0.5", ls=":", label="1 / engine time (1 worker)")
    ax[0].set_ylabel("throughput [runs/s]")
    ax[1].axhline(1.8, color="r", ls=":", lw=0.8, label="goal 1.8×")
    ax[1].set_ylabel("speed-up vs serial [1]")
    for a in ax:
        a.set_xlabel("study size [runs]")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=8)
    states = sorted({r["machine"] for r in rows})
    fig.suptitle(f"batch engine: disturbance Monte Carlo (2-core machine, {'/'.join(states)})")
    fig.tight_layout()
    tmp = str(path) + ".tmp.png"
    fig.savefig(tmp, dpi=90)
    os.replace(tmp, path)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
