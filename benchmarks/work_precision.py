"""Work-precision diagrams: error vs wall time for every hydrogrip solver and the external baselines.

Declared parameters (see CONFIGS): scenes free-bending, payload-hold, disturbance; rungs minimal,
standard, full; hydrogrip solvers cvodes/idas (rtol ladder, atol = rtol/100 on nominal-scaled
states), rk/collocation (fixed-step ladder), interpreted and ``compiled=True``; baselines in the SAME
run: scipy ``solve_ivp`` BDF/Radau/LSODA on the independent numpy RHS (``numpy_rhs.py``),
python-control ``nlsys`` + ``input_output_response`` of the same CasADi model, and the plant FMU exported by
``hydrogrip.fmu`` run through fmpy (model exchange with fmpy's CVode; co-simulation with the FMU's own
Rosenbrock solver at a 1 ms communication step; setup = export + gcc). Reference per (scene, rung): hydrogrip cvodes at rtol 1e-12,
checked against scipy Radau at 1e-12 on the numpy RHS (a different method and code).

Fixed-step runs use the case's output grid; ``simulate`` honours ``fixed_step`` over multi-point grids
since commit 02b4f04 (before it, CasADi's grid-wide ``number_of_finite_elements`` made rk/collocation take
one step per output interval — found here too; extremes.py keeps a regression check).

Self-check: the reference pair agrees to 1e-8, and the tightest cvodes run reaches err ≤ 1e-6.
Writes results/work_precision.csv, .png, .md.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import (RESULTS, errors, fmu_for, log, make_case, reference, run_closed_loop,  # noqa: E402
                    run_control, run_fmu, run_hydrogrip, run_scipy)

CONFIGS = {
    "tiny": dict(scenes=["free-bending"], rungs=["minimal"], tols=[1e-4, 1e-7], steps=[1e-3], compiled_tols=[],
                 scipy=["BDF"], control_tols=[1e-5], repeats=1, t_end={"free-bending": 1.0}, ref_tol=1e-11,
                 compiled_steps=[], collocation=False, speedup_at=("free-bending", "minimal", 1e-4),
                 substeps=[2], stepper_tols=[]),
    # quick: sized for < 10 min on 2 cores (issue #6). Cuts against the earlier ~20-min grid, each chosen so
    # that no headline number depends on what was dropped (see README, runner section):
    # * repeats stop once a run's solves took `repeat_budget_s` (median of 3 for ms runs, one timing for
    #   runs of seconds; the baselines on free-bending/full were 30 s of repeats);
    # * disturbance (the matched-error scene): cvodes at 1e-4/1e-6/1e-8 (1e-8 is the tightest needed:
    #   err 1.5e-7 ≤ 1e-6), idas at 1e-6 (err 6e-7), compiled cvodes at 1e-6, the closed-loop stepper engine at 1e-6
    #   (1e-8: 4.6 s, never the cheapest); each baseline only at the tolerances that can reach err ≤ 1e-6 there
    #   (BDF/LSODA/python-control at 1e-6 give 1e-5: not matched; Radau reaches it at 1e-4 already, so its
    #   1e-6/1e-8 runs cannot be its cheapest matched run);
    # * no rk 1e-4 (3e-4 already gives err ≤ 7e-7; 1e-4 cost 27 s over the scenes, 10 s on free-bending/full,
    #   and on disturbance its 1.8e-8 is beaten by the fixed engine at 8 substeps, 4.5e-8 in 0.2 s);
    #   collocation on free-bending/minimal only (4-7 s per panel at h = 1 ms; payload-hold is a rest state
    #   where every solver is exact; on disturbance it took 8 s at err 2.5e-5); no FMU on payload-hold (rest
    #   state, same ~ms as on free-bending, 5 s export). --full is unchanged.
    "quick": dict(scenes=["free-bending", "payload-hold", "disturbance"], rungs=["minimal", "standard", "full"],
                  rungs_for={"disturbance": ["standard"]},
                  tols=[1e-3, 1e-4, 1e-6, 1e-8, 1e-10], steps=[1e-3, 3e-4], compiled_tols=[1e-6, 1e-8],
                  scipy=["BDF", "Radau", "LSODA"], scipy_tols=[1e-4, 1e-6, 1e-8], control_tols=[1e-6, 1e-8],
                  repeats=3, t_end={"free-bending": 3.0, "payload-hold": 2.0, "disturbance": 3.0}, ref_tol=1e-12,
                  compiled_steps=[], collocation=True, speedup_at=("disturbance", "standard", 1e-6),
                  substeps=[1, 2, 3, 4, 8, 16], stepper_tols=[1e-6, 1e-8], base_repeats={"disturbance": 1},
                  refined=[(2, 4, 16), (2, 8, 16), (3, 8, 16)],
                  idas_check=("disturbance",), fmu_rungs=("standard",), fixed_repeats=1,
                  compiled_solvers=("cvodes",), collocation_rungs=("minimal",),
                  repeat_budget_s=0.5, collocation_scenes=("free-bending",), fmu_scenes=("free-bending", "disturbance"),
                  per_scene={"disturbance": dict(tols=[1e-4, 1e-6, 1e-8], solver_tols={"idas": [1e-6]},
                                                 steps=[1e-3, 3e-4], stepper_tols=[1e-6],
                                                 compiled_tols=[1e-6], control_tols=[1e-8],
                                                 scipy_tols_by={"BDF": [1e-8], "Radau": [1e-4], "LSODA": [1e-8]})}),
    "full": dict(scenes=["free-bending", "payload-hold", "disturbance"], rungs=["minimal", "standard", "full"],
                 tols=[1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10], steps=[1e-3, 3e-4, 1e-4, 3e-5],
                 compiled_tols=[1e-4, 1e-6, 1e-8, 1e-10], scipy=["BDF", "Radau", "LSODA"], coll_steps=[1e-3, 3e-4],
                 control_tols=[1e-4, 1e-5, 1e-6, 1e-7, 1e-8], repeats=3,
                 t_end={"free-bending": 10.0, "payload-hold": 5.0, "disturbance": 3.0}, ref_tol=1e-12,
                 compiled_steps=[1e-4], collocation=True, speedup_at=("disturbance", "standard", 1e-6),
                 substeps=[1, 2, 3, 4, 8, 16, 32], stepper_tols=[1e-6, 1e-8, 1e-10], base_repeats={"disturbance": 1},
                 refined=[(2, 4, 16), (2, 8, 16), (3, 8, 16)],
                 fmu_rungs=("minimal", "standard", "full"), fmu_me_tols=[1e-4, 1e-6, 1e-8, 1e-10],
                 # a run that took over a second is timed once (the median of 3 matters for ms runs; timing
                 # scipy's 1e-10 runs on the full rung three times made --full a multi-hour job)
                 repeat_budget_s=1.0),
}

FIELDS = ["scene", "rung", "n_states", "method", "compiled", "tol", "err", "theta_max", "theta_rms", "theta_final",
          "dp_max", "dp_rms", "dp_final", "setup_s", "solve_s", "total_s", "nfev", "njev", "nsteps", "status", "note"]


def _row(case, r, e, note=""):
    return dict(scene=case.name, rung=case.rung, n_states=case.model.n_states, method=r.method,
                compiled=int(r.compiled), tol=r.tol, err=e.get("err", float("nan")),
                **{k: e.get(k, float("nan")) for k in FIELDS[7:13]},
                setup_s=r.setup_s, solve_s=r.solve_s, total_s=r.setup_s + r.solve_s, nfev=r.nfev, njev=r.njev,
                nsteps=r.nsteps, status="ok" if r.ok else "error: " + r.error[:160], note=note)


def run(mode="quick", on_case=None, scenes=None, rungs=None, keep=((), ())):
    """All cases of ``mode`` (or of the named ``scenes`` / ``rungs`` only); ``on_case(rows, refs)`` is called
    after each (scene, rung) case with the rows so far (the runner writes them, so that an interrupted --full
    run keeps what it measured). ``keep = (rows, refs)`` of earlier runs: those of the cases not run now are
    carried over (a re-run of one case replaces only that case's rows)."""
    import tempfile
    cfg = dict(CONFIGS[mode])
    for key, chosen in (("scenes", scenes), ("rungs", rungs)):
        if chosen:
            unknown = set(chosen) - set(cfg[key])
            if unknown:
                raise SystemExit(f"work-precision: unknown {key[:-1]}(s) {', '.join(sorted(unknown))} "
                                 f"(valid: {', '.join(cfg[key])})")
            cfg[key] = [s for s in cfg[key] if s in chosen]
    if rungs:
        cfg["rungs_for"] = {sc: [r for r in rs if r in rungs] for sc, rs in cfg.get("rungs_for", {}).items()}
    planned = {(sc, r) for sc in cfg["scenes"] for r in cfg.get("rungs_for", {}).get(sc, cfg["rungs"])}
    rows = [r for r in keep[0] if (r["scene"], r["rung"]) not in planned]
    refs = [r for r in keep[1] if (r["scene"], r["rung"]) not in planned]
    tmp = tempfile.mkdtemp(prefix="hydrogrip_bench_fmu_")
    base = cfg
    for scene in base["scenes"]:
        cfg = dict(base, **base.get("per_scene", {}).get(scene, {}))
        budget = cfg.get("repeat_budget_s")
        for rung in cfg.get("rungs_for", {}).get(scene, cfg["rungs"]):
            case = make_case(scene, rung, t_end=cfg["t_end"].get(scene))
            log(f"[work-precision] {scene}/{rung}: {case.model.n_states} states, t_end {case.t_end:g} s {case.note}")
            against = "radau" if (mode == "full" or (rung != "full" and scene not in cfg.get("idas_check", ()))) else "idas"
            ref, agree = reference(case, tol=cfg["ref_tol"], against=against)
            refs.append(dict(scene=scene, rung=rung, check_method=agree["against"], check_vs_cvodes_err=agree["err"],
                             theta_max=agree["theta_max"], dp_max=agree["dp_max"], note=case.note))
            runs = []
            nrep = cfg.get("base_repeats", {}).get(scene, cfg["repeats"])
            for solver in ("cvodes", "idas"):
                for tol in cfg.get("solver_tols", {}).get(solver, cfg["tols"]):
                    runs.append(run_hydrogrip(case, solver, tol, repeats=nrep, budget_s=budget))
                for tol in (cfg["compiled_tols"] if solver in cfg.get("compiled_solvers", ("cvodes", "idas")) else []):
                    runs.append(run_hydrogrip(case, solver, tol, compiled=True, repeats=1))
            coll = (cfg["collocation"] and rung in cfg.get("collocation_rungs", ("minimal", "standard", "full"))
                    and scene in cfg.get("collocation_scenes", cfg["scenes"]))
            for solver in ("rk", "collocation") if coll else ("rk",):
                for h in (cfg["steps"] if solver == "rk" else cfg.get("coll_steps", [1e-3])):
                    runs.append(run_hydrogrip(case, solver, h, repeats=cfg.get("fixed_repeats", cfg["repeats"])))
                for h in cfg["compiled_steps"]:
                    if solver == "rk":
                        runs.append(run_hydrogrip(case, solver, h, compiled=True, repeats=1))
            for meth in cfg["scipy"]:
                for tol in cfg.get("scipy_tols_by", {}).get(meth, cfg.get("scipy_tols", cfg["tols"])):
                    if meth != "BDF" and tol < 1e-9:
                        continue
                    runs.append(run_scipy(case, meth, tol, repeats=nrep, budget_s=budget))
            for tol in cfg["control_tols"]:
                runs.append(run_control(case, tol))
            if rung in cfg.get("fmu_rungs", ()) and scene in cfg.get("fmu_scenes", cfg["scenes"]):
                path, export_s, why = fmu_for(case, tmp)
                if path is None:
                    log(f"[work-precision] no FMU baseline: {why}")
                else:
                    for tol in cfg.get("fmu_me_tols", [1e-6, 1e-8]):
                        runs.append(run_fmu(case, path, "ModelExchange", tol, export_s, repeats=nrep))
                    for tol in cfg.get("fmu_cs_tols", [1e-4, 1e-6, 1e-8]):
                        runs.append(run_fmu(case, path, "CoSimulation", tol, export_s, repeats=nrep))
            if "closed-loop" in case.note:
                for sub in cfg.get("substeps", [1, 2, 4, 8]):
                    runs.append(run_closed_loop(case, "fixed", sub, repeats=cfg["repeats"]))
                for sub, fine, K in cfg.get("refined", []):
                    runs.append(run_closed_loop(case, "fixed", sub, repeats=cfg["repeats"], refine=(fine, K)))
                for tol in cfg.get("stepper_tols", [1e-6, 1e-8]):
                    runs.append(run_closed_loop(case, "stepper", tol, repeats=1))
            for r in runs:
                e = errors(r, ref)
                rows.append(_row(case, r, e, case.note))
            best = min((row["err"] for row in rows[-len(runs):] if row["method"] == "hydrogrip/cvodes"
                        and row["status"] == "ok"), default=float("inf"))
            assert best <= 1e-6, f"{scene}/{rung}: tightest cvodes run only reaches err {best:.3g}"
            if on_case is not None:
                on_case(rows, refs)
    return rows, refs


def pareto(rows, levels=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8), time_key="solve_s"):
    """Per (scene, rung, level): cheapest hydrogrip run and cheapest other run with err ≤ level."""
    out = []
    keys = sorted({(r["scene"], r["rung"]) for r in rows})
    for sc, rung in keys:
        sub = [r for r in rows if r["scene"] == sc and r["rung"] == rung and r["status"] == "ok"
               and math.isfinite(r["err"])]
        for L in levels:
            hg = [r for r in sub if r["method"].startswith("hydrogrip") and r["err"] <= L]
            ot = [r for r in sub if not r["method"].startswith("hydrogrip") and r["err"] <= L]
            bh = min(hg, key=lambda r: r[time_key]) if hg else None
            bo = min(ot, key=lambda r: r[time_key]) if ot else None
            out.append(dict(scene=sc, rung=rung, level=L,
                            hydrogrip=f"{bh['method']}{'(C)' if bh['compiled'] else ''}@{bh['tol']:g}" if bh else "",
                            hydrogrip_s=bh[time_key] if bh else float("nan"),
                            other=f"{bo['method']}@{bo['tol']:g}" if bo else "",
                            other_s=bo[time_key] if bo else float("nan"),
                            on_front=bool(bh and (not bo or bh[time_key] <= bo[time_key]))))
    return out


def speedups(rows, scene="disturbance", rung="standard", level=1e-6, time_key="solve_s"):
    """Ratio of the cheapest baseline run to the cheapest hydrogrip run, both with err ≤ level."""
    sub = [r for r in rows if r["scene"] == scene and r["rung"] == rung and r["status"] == "ok" and r["err"] <= level]
    hg = [r[time_key] for r in sub if r["method"].startswith("hydrogrip")]
    res = {}
    for name, pre in (("scipy_bdf", "scipy/BDF"), ("python_control", "control/"), ("scipy_radau", "scipy/Radau"),
                      ("scipy_lsoda", "scipy/LSODA")):
        b = [r[time_key] for r in sub if r["method"].startswith(pre)]
        res[name] = (min(b) / min(hg)) if (b and hg) else float("nan")
    return res


def write(rows, refs, mode, outdir=None):
    outdir = Path(outdir or RESULTS)
    outdir.mkdir(parents=True, exist_ok=True)
    suffix = "" if mode != "tiny" else "_tiny"
    path = outdir / f"work_precision{suffix}.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    with open(outdir / f"work_precision_refs{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(refs[0]))
        w.writeheader()
        w.writerows(refs)
    if mode != "tiny":
        plot(rows, outdir / "work_precision.png")
    return path


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r["scene"], r["rung"]) for r in rows},
                    key=lambda k: (k[0], ["minimal", "standard", "full"].index(k[1])))
    labels = sorted({r["method"] + (" (compiled)" if int(r["compiled"]) else "") for r in rows})
    cmap = plt.get_cmap("tab20")
    style = {lab: dict(color=cmap(i % 20), marker="os^vDP*Xh<>p"[i % 12],
                       ls="-" if lab.startswith("hydrogrip") else "--") for i, lab in enumerate(labels)}
    ncol = 3
    nrow = (len(panels) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(15, 4.2 * nrow), squeeze=False)
    for ax, (sc, rung) in zip(axes.ravel(), panels):
        sub = [r for r in rows if r["scene"] == sc and r["rung"] == rung and r["status"] == "ok"]
        for lab in labels:
            pts = sorted([(r["tol"], r["solve_s"], max(r["err"], 1e-16)) for r in sub
                          if r["method"] + (" (compiled)" if int(r["compiled"]) else "") == lab], reverse=True)
            if pts:
                ax.loglog([p[1] for p in pts], [p[2] for p in pts], label=lab, **style[lab])
        ax.set_title(f"{sc} / {rung}")
        ax.set_xlabel("solve wall time [s] (median)")
        ax.set_ylabel("rel. max error (θ, Δp)")
        ax.grid(True, which="both", alpha=0.3)
        ax.axhline(1e-6, color="k", lw=0.6)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    handles = [plt.Line2D([], [], **style[lab]) for lab in labels]
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def read_refs(path):
    """Rows of a work_precision_refs CSV (strings; written back as they are)."""
    if not Path(path).exists():
        return []
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("check_vs_cvodes_err", "theta_max", "dp_max"):
            r[k] = float(r[k]) if r.get(k) not in (None, "", "nan") else float("nan")
    return rows


def read_csv(path):
    rows = []
    if not Path(path).exists():
        return rows
    with open(path) as f:
        for r in csv.DictReader(f):
            for k in ("tol", "err", "setup_s", "solve_s", "total_s", "theta_max", "dp_max"):
                r[k] = float(r[k]) if r[k] not in ("", "nan") else float("nan")
            r["compiled"] = int(r["compiled"])
            rows.append(r)
    return rows


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description="Work-precision study: error against cost for every engine and baseline; "
                                             "writes results/work_precision.{csv,png} and work_precision_refs.csv "
                                             "(benchmarks/run.py runs it too).")
    ap.add_argument("mode", nargs="?", default="quick", choices=sorted(CONFIGS), help="grid (CONFIGS; default quick)")
    ap.add_argument("--plot", nargs=2, metavar=("CSV", "PNG"), help="only re-draw the figure from a result CSV")
    a = ap.parse_args()
    if a.plot:   # re-draw from a CSV
        plot(read_csv(a.plot[0]), a.plot[1])
        sys.exit(0)
    mode = a.mode
    rows, refs = run(mode)
    write(rows, refs, mode)
    for k, v in speedups(rows).items():
        log(f"speedup vs {k}: {v:.3g}")
