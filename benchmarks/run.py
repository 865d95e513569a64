"""Run the hydrogrip solver benchmarks (issue #6) and write a summary.

Usage::

    python benchmarks/run.py [--quick | --tiny | --full] [--json] [--out DIR] [--only work,extremes,fidelity,scaling,profile]
                             [--scenes free-bending,payload-hold,disturbance] [--rungs minimal,standard,full]

``--scenes`` / ``--rungs`` restrict the work-precision study to some cases and keep the other cases' rows
already in ``DIR`` (a re-run of one case replaces only that case).

``--quick`` (default) is sized to finish in under ~10 minutes on 2 cores; ``--full`` runs the whole
declared matrix; ``--tiny`` (seconds; used by tests/test_benchmarks.py) runs a token version of every
study and writes ``*_tiny`` files. ``--json`` prints one JSON object (also written to
``DIR/summary.json``, or ``summary_tiny.json``) with ``speedup_vs_scipy_bdf``, ``speedup_vs_python_control``
(ratios of solve wall time at matched error ≤ 1e-6 on the disturbance scene, standard rung, all in this
run), ``silent_failures`` (hydrogrip, extremes matrix), ``fidelity_speedup`` (the smallest over free-bending,
payload-hold and disturbance of wall(full)/wall(registry default), end to end; ``fidelity_speedup_engine``: the
same on the integrator's set-up + solve time) and more. Progress goes to stderr. Every study asserts its own
correctness (reference agreement, steady states, identical sweep tables).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import platform
import pstats
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import common  # noqa: E402
import extremes  # noqa: E402
import fidelity_study  # noqa: E402
import scaling  # noqa: E402
import work_precision  # noqa: E402
from common import log  # noqa: E402



def _relative_paths(line: str) -> str:
    """A profiler line with file paths made relative (the repository, or site-packages): no machine paths."""
    import re

    root = str(Path(__file__).resolve().parents[1]) + "/"
    line = line.replace(root, "")
    return re.sub(r"\S*/site-packages/", "site-packages/", line)

def profile_summary(mode, outdir):
    """Where the time goes: cProfile of the hydrogrip replay (cvodes), the native closed loop and scipy BDF."""
    from common import make_case, run_closed_loop, run_hydrogrip, run_scipy
    scene = "disturbance" if mode != "tiny" else "free-bending"
    rung = "standard" if mode != "tiny" else "minimal"
    case = make_case(scene, rung, t_end=3.0 if mode != "tiny" else 1.0)
    jobs = [("hydrogrip cvodes rtol 1e-6 (replay)", lambda: run_hydrogrip(case, "cvodes", 1e-6, repeats=1)),
            ("scipy BDF rtol 1e-6 on the numpy RHS", lambda: run_scipy(case, "BDF", 1e-6, repeats=1))]
    if "closed-loop" in case.note:
        jobs.insert(1, ("hydrogrip closed loop, fixed engine, 4 substeps",
                        lambda: run_closed_loop(case, "fixed", 4, repeats=1)))
    lines = [f"# Where the time goes ({scene}/{rung}, {case.t_end:g} s; {case.note})", ""]
    for name, fn in jobs:
        pr = cProfile.Profile()
        t0 = time.perf_counter()
        pr.enable()
        fn()
        pr.disable()
        wall = time.perf_counter() - t0
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(8)
        body = [_relative_paths(ln) for ln in s.getvalue().splitlines() if ln.strip()]
        start = next((i for i, ln in enumerate(body) if ln.strip().startswith("ncalls")), 0)
        lines += [f"## {name}: {wall:.3g} s under the profiler", "", "```", *body[start:start + 9], "```", ""]
    if mode != "tiny":
        (Path(outdir) / "profile.md").write_text("\n".join(lines) + "\n")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_const", dest="mode", const="quick")
    g.add_argument("--full", action="store_const", dest="mode", const="full")
    g.add_argument("--tiny", action="store_const", dest="mode", const="tiny")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    ap.add_argument("--out", default=str(common.RESULTS), help="results folder (default benchmarks/results)")
    ap.add_argument("--only", default="work,extremes,fidelity,scaling,profile")
    ap.add_argument("--scenes", default=None,
                    help="work-precision on these scenes only (comma-separated; default all of the mode); the "
                         "results of the other cases already in --out are kept")
    ap.add_argument("--rungs", default=None,
                    help="work-precision on these fidelity rungs only (minimal,standard,full); as --scenes")
    a = ap.parse_args(argv)
    from hydrogrip.cmdutil import native_log

    # CasADi's C++ warnings (one "F:step failed: NaN detected for output xf" per RK4 step once a fixed-step run
    # of the extremes matrix diverges: ~15 000 lines per such run) go to file descriptor 2: held back and
    # summarised once at the end, with counts; Python's own progress lines still reach stderr
    with native_log("benchmarks/run.py") as (stream, held):
        saved = sys.stderr
        if stream is not None:
            sys.stderr = stream
        try:
            return _run(a, held)
        finally:
            sys.stderr = saved


def _run(a, held):
    mode = a.mode or "quick"
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    only = set(a.only.split(","))
    from hydrogrip.cmdutil import progress

    bar = progress(len(only & {"work", "extremes", "fidelity", "scaling", "profile"}), "benchmarks", unit="study")
    started = []

    def study(name):  # the bar counts the studies done; the postfix names the one running
        if started:
            bar.update()
        started.append(name)
        bar.set_postfix_str(name)
    t_start = time.perf_counter()
    summary = dict(mode=mode, machine=f"{platform.machine()} {platform.python_version()}",
                   started=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    name = "summary_tiny.json" if mode == "tiny" else "summary.json"
    nan = float("nan")
    if "work" in only:
        log(f"== work-precision ({mode})")
        study("work-precision")
        sfx = "_tiny" if mode == "tiny" else ""
        keep = ((work_precision.read_csv(out / f"work_precision{sfx}.csv"),
                 work_precision.read_refs(out / f"work_precision_refs{sfx}.csv")) if (a.scenes or a.rungs) else ((), ()))
        rows, refs = work_precision.run(mode, on_case=lambda r, f: work_precision.write(r, f, mode, out),
                                        scenes=a.scenes.split(",") if a.scenes else None,
                                        rungs=a.rungs.split(",") if a.rungs else None, keep=keep)
        sc, rung, level = work_precision.CONFIGS[mode]["speedup_at"]
        sp = work_precision.speedups(rows, sc, rung, level)
        sp_tot = work_precision.speedups(rows, sc, rung, level, time_key="total_s")
        front = work_precision.pareto(rows)
        summary.update(speedup_vs_scipy_bdf=sp["scipy_bdf"], speedup_vs_python_control=sp["python_control"],
                       speedup_vs_scipy_radau=sp["scipy_radau"], speedup_vs_scipy_lsoda=sp["scipy_lsoda"],
                       speedup_total_time=sp_tot, speedup_at=dict(scene=sc, rung=rung, err_level=level,
                                                                 disturbance_note=_note(refs, sc, rung)),
                       pareto_levels_on_front=sum(p["on_front"] for p in front if p["scene"] == sc and p["rung"] == rung),
                       pareto_levels=sum(1 for p in front if p["scene"] == sc and p["rung"] == rung),
                       pareto=[p for p in front if p["hydrogrip"] or p["other"]],
                       reference_checks=refs)
    else:
        summary.setdefault("speedup_vs_scipy_bdf", nan)
        summary.setdefault("speedup_vs_python_control", nan)
    if "extremes" in only:
        log(f"== extremes ({mode})")
        study("extremes")
        xrows = extremes.run_cases(mode)
        extremes.write(xrows, mode, out)
        summary.update(extremes.summarize(xrows))
        summary["silent_failure_list"] = [r for r in xrows if r["status"] == "SILENT"]
    else:
        summary.setdefault("silent_failures", nan)
    if "fidelity" in only:
        log(f"== fidelity ({mode})")
        study("fidelity")
        frows, recs = fidelity_study.run(mode)
        fidelity_study.write(frows, recs, mode, out)
        summary["fidelity"] = recs
        summary["fidelity_speedup"] = fidelity_study.headline(recs)
        summary["fidelity_speedup_engine"] = fidelity_study.headline(recs, "default_engine_speedup_vs_full")
    else:
        summary.setdefault("fidelity_speedup", nan)
    if "scaling" in only:
        log(f"== scaling ({mode})")
        study("scaling")
        srows = scaling.run(mode)
        scaling.write(srows, mode, out)
        summary["scaling"] = srows
    if "profile" in only:
        log(f"== profile ({mode})")
        study("profile")
        profile_summary(mode, out)
    if started:
        bar.update()
    bar.close()
    wall = time.perf_counter() - t_start
    if len(only) == 5:
        summary["wall_s"] = wall
    else:
        # a partial run adds its studies to what is there (read now, not at the start, so that two partial
        # runs of the same mode in parallel both land) and records its own wall time
        part = dict(only=",".join(sorted(only)), started=summary.pop("started"), wall_s=wall)
        old = json.loads((out / name).read_text()) if (out / name).exists() else {}
        if old.get("mode") == mode:
            mine = {k: v for k, v in summary.items() if not (isinstance(v, float) and math.isnan(v))}
            summary = dict(old, **mine)
        # an earlier partial run whose studies this one re-ran in full is superseded (work-precision re-runs of
        # some scenes only keep the earlier entry: the other scenes' rows came from it)
        mine = set(part["only"].split(","))
        narrowed = bool(a.scenes or a.rungs)
        summary["partial_runs"] = [p for p in summary.get("partial_runs", [])
                                   if (narrowed and p["only"] == "work") or not set(p["only"].split(",")) <= mine] + [part]
        summary.setdefault("started", part["started"])
        for k in ("wall_s", "speedup_vs_scipy_bdf", "speedup_vs_python_control", "silent_failures", "fidelity_speedup"):
            summary.setdefault(k, nan)
    text = json.dumps(_clean(summary), indent=1, default=str)
    common.write_text_atomic(out / name, text + "\n")
    if mode != "tiny":
        common.write_text_atomic(out / "summary.md", summary_md(summary))
    if a.json:
        print(json.dumps(_clean(summary), default=str))
    g = lambda k: "n/a" if not isinstance(summary.get(k), (int, float)) or not math.isfinite(summary[k]) \
        else f"{summary[k]:.3g}"  # noqa: E731
    log(f"done in {wall:.1f} s: speedup vs scipy BDF {g('speedup_vs_scipy_bdf')}, vs python-control "
        f"{g('speedup_vs_python_control')}, silent failures {g('silent_failures')}, fidelity speedup "
        f"{g('fidelity_speedup')}")
    return 0


def summary_md(s):
    f = lambda v: "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3g}"  # noqa: E731
    at = s.get("speedup_at", {})
    tot = s.get("speedup_total_time") or {}
    s = dict({k: float("nan") for k in ("speedup_vs_scipy_radau", "speedup_vs_scipy_lsoda")}, **s)
    s["speedup_total_time"] = {k: tot.get(k, float("nan")) for k in ("scipy_bdf", "python_control", "scipy_radau",
                                                                     "scipy_lsoda")}
    parts = "; ".join(f"{p['only']} from {p['started']}, {p['wall_s']:.0f} s" for p in s.get("partial_runs", []))
    L = [f"# Benchmark summary ({s['mode']}, {s['started']}, {s['machine']}, "
         f"{f(s.get('wall_s'))} s{'; partial runs: ' + parts if parts else ''})", "",
         f"Matched error ≤ {at.get('err_level')} on {at.get('scene')}/{at.get('rung')} ({at.get('disturbance_note')}), "
         "ratio of the cheapest run of the baseline to the cheapest hydrogrip run reaching it, solve wall time "
         "(median of repeats; same run):", "",
         "| baseline | speedup (solve) | speedup (setup + solve) | goal |", "|---|---|---|---|",
         f"| scipy BDF, numpy RHS | {f(s['speedup_vs_scipy_bdf'])}× | {f(s['speedup_total_time']['scipy_bdf'])}× | ≥ 50× |",
         f"| python-control nlsys | {f(s['speedup_vs_python_control'])}× | {f(s['speedup_total_time']['python_control'])}× | ≥ 100× |",
         f"| scipy Radau | {f(s['speedup_vs_scipy_radau'])}× | {f(s['speedup_total_time']['scipy_radau'])}× | |",
         f"| scipy LSODA | {f(s['speedup_vs_scipy_lsoda'])}× | {f(s['speedup_total_time']['scipy_lsoda'])}× | |", "",
         f"Pareto front ({at.get('scene')}/{at.get('rung')}): hydrogrip cheapest at {s.get('pareto_levels_on_front')} of "
         f"{s.get('pareto_levels')} error levels 1e-2…1e-8.", "",
         "| scene | rung | err ≤ | cheapest hydrogrip | [s] | cheapest other | [s] | hydrogrip on front |",
         "|---|---|---|---|---|---|---|---|"]
    for p in s.get("pareto", []):
        L.append(f"| {p['scene']} | {p['rung']} | {p['level']:g} | {p['hydrogrip'] or '—'} | {f(p['hydrogrip_s'])} | "
                 f"{p['other'] or '—'} | {f(p['other_s'])} | {'yes' if p['on_front'] else 'NO'} |")
    L += ["", f"Extremes: {s.get('cases')} cases, {s.get('runs')} runs: {s.get('passed')} passed, "
          f"{s.get('failed_clear')} failed with a clear error, **{s.get('silent_failures')} silent failures** "
          f"(hydrogrip); scipy baseline silent: {s.get('baseline_silent')}. See extremes.md.", "",
          "Fidelity (the registry's default and the cheapest rung within 1 % of full; see fidelity.md):", "",
          "| scene | registry default | err vs full | speedup vs full (wall) | (engine) | cheapest within 1 % | speedup |",
          "|---|---|---|---|---|---|---|"]
    for sc, r in (s.get("fidelity") or {}).items():
        L.append(f"| {sc} | {r.get('registry_default', '')} | {f(r.get('default_err'))} | "
                 f"{f(r.get('default_speedup_vs_full'))}× | {f(r.get('default_engine_speedup_vs_full'))}× | "
                 f"{r['recommended']} | {f(r['speedup_vs_full'])}× |")
    L += ["", "Reference checks (cvodes at the reference tolerance vs an independent method):", "",
          "| scene | rung | check method | err |", "|---|---|---|---|"]
    for r in s.get("reference_checks", []):
        L.append(f"| {r['scene']} | {r['rung']} | {r['check_method']} | {f(r['check_vs_cvodes_err'])} |")
    return "\n".join(L) + "\n"


def _note(refs, sc, rung):
    return next((r["note"] for r in refs if r["scene"] == sc and r["rung"] == rung), "")


def _clean(o):
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, float) and not math.isfinite(o):
        return None if math.isnan(o) else ("inf" if o > 0 else "-inf")
    if hasattr(o, "item"):
        return o.item()
    return o


if __name__ == "__main__":
    sys.exit(main())
