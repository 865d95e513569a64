"""Co-simulation through FMUs (fmpy) vs the native closed loop, same process.

Declared parameters (edit here):

* scene ``disturbance`` (2 kg ball held at 60°, 20 N push at 1 s for 1 s), horizon T_END = 5 s,
  standard rung, controller at 1 kHz with the scene's tuned gains;
* FMU run: plant FMU (FMI 2, co-simulation, its Rosenbrock solver at solver.rtol = PLANT_RTOL) and
  controller FMU (FMI 2), our Gauss–Seidel master over fmpy (:mod:`hydrogrip.fmu.cosim`) at a
  communication step of 1 ms = the controller period; FMUs are exported once (export time reported
  separately, not counted);
* native runs: ``scenes.run("disturbance")`` with its default engine (``fixed``: RK4 substeps per
  sample in one compiled CasADi loop; its JIT setup is counted in ``wall_total`` and left out of
  ``wall_solve``), and the ``stepper`` engine (CVODES per sample, rtol 1e-8);
* median wall time of REPEATS runs in this process.

Self-check (a wrong fast answer does not count): θ and Δp of every FMU run within 1e-3 of the
disturbance excursion of the native ``fixed`` run with 40 substeps (its converged trajectory), or the
script fails.

Run: ``python benchmarks/fmu_cosim.py`` (project installed; about a minute). Writes
``benchmarks/results/fmu_cosim.csv``, ``fmu_cosim.md`` and ``fmu_cosim.png``.
"""

from __future__ import annotations

import csv
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hydrogrip import closed_loop, scenes
from hydrogrip.controllers.loop import LoopOptions
from hydrogrip.dynamics.simulate import SimOptions
from hydrogrip.fmu import cosim
from hydrogrip.fmu.controller import controller_spec
from hydrogrip.fmu.export import export_fmu
from hydrogrip.fmu.spec import plant_spec

SCENE = "disturbance"
T_END = 5.0
H = 1e-3
PLANT_RTOLS = (1e-6, 1e-8)
REPEATS = 3
TOL_EXCURSION = 1e-3
RESULTS = Path(__file__).resolve().parent / "results"


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def median_run(fn):
    """(median wall time, the output of that run)."""
    runs = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = fn()
        runs.append((time.perf_counter() - t0, out))
    runs.sort(key=lambda r: r[0])
    return runs[len(runs) // 2]


def main() -> int:
    import argparse

    # --help (this study takes no options; anything else is an error, not ignored)
    argparse.ArgumentParser(description=" ".join(__doc__.strip().split("\n\n")[0].split())).parse_args()
    sc = scenes.get(SCENE)
    a, params = scenes.resolve_args(sc, {}, None)
    model = scenes.build_model(sc, None, None, params)
    ctrl = closed_loop.make_controller(model, a)
    th = float(a["theta_ref"])
    x0, u0 = model.operating_point(th)
    xc0 = ctrl.steady_state(x0, u0, th)
    tmp = Path(tempfile.mkdtemp(prefix="fmu_cosim_"))
    t0 = time.perf_counter()
    plant = export_fmu(plant_spec(model, x0, u0), tmp / "plant.fmu", 2)
    ctrl_fmu = export_fmu(controller_spec(ctrl, xc0), tmp / "controller.fmu", 2)
    t_export = time.perf_counter() - t0
    log(f"exported both FMUs in {t_export:.1f} s")

    ref = scenes.run(sc, t_end=T_END, options=LoopOptions(engine="fixed", substeps=40)).result
    rows = []

    def native(opts, label):
        wall, sr = median_run(lambda: scenes.run(sc, t_end=T_END, options=opts))
        st = sr.result.stats
        rows.append(dict(run=label, wall_total_s=wall, wall_solve_s=float(st.get("wall_solve_s", wall)),
                         result=sr.result.output("theta"), dp=sr.result.output("dp")))
        log(f"{label}: {wall:.3f} s (solve {st.get('wall_solve_s', float('nan')):.3f} s)")

    native(None, "native fixed (default engine)")
    native(LoopOptions(engine="stepper", sim=SimOptions(rtol=1e-8, atol=1e-10)), "native stepper (CVODES per sample)")
    t1, t2 = a["push_start"], a["push_start"] + a["push_duration"]
    push = lambda t: a["push"] if t1 - 1e-12 <= t < t2 - 1e-12 else 0.0  # noqa: E731
    for rtol in PLANT_RTOLS:
        wall, r = median_run(lambda: cosim.closed_loop(str(plant), str(ctrl_fmu), T_END, H, th, {"F_d": push},
                                                       plant_start={"solver.rtol": rtol}))
        rows.append(dict(run=f"FMU co-simulation, fmpy, plant rtol {rtol:g}", wall_total_s=wall,
                         wall_solve_s=r.wall_s, result=r.signals["theta"], dp=r.signals["dp"]))
        log(f"FMU rtol {rtol:g}: {wall:.3f} s")

    exc_th = float(np.max(np.abs(ref.output("theta") - th)))
    exc_dp = float(np.max(np.abs(ref.output("dp") - ref.output("dp")[0])))
    base = rows[0]["wall_total_s"]
    ok = True
    for r in rows:
        r["err_theta_rel_exc"] = float(np.max(np.abs(r.pop("result") - ref.output("theta")))) / exc_th
        r["err_dp_rel_exc"] = float(np.max(np.abs(r.pop("dp") - ref.output("dp")))) / exc_dp
        r["ratio_vs_native_default"] = r["wall_total_s"] / base
        if r["run"].startswith("FMU") and max(r["err_theta_rel_exc"], r["err_dp_rel_exc"]) > TOL_EXCURSION:
            ok = False
    RESULTS.mkdir(exist_ok=True)
    cols = ["run", "wall_total_s", "wall_solve_s", "ratio_vs_native_default", "err_theta_rel_exc", "err_dp_rel_exc"]
    with open(RESULTS / "fmu_cosim.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    md = ["# FMU co-simulation vs native closed loop", "",
          f"Scene `{SCENE}` ({T_END:g} s, 1 kHz controller, push {a['push']:g} N at {t1:g}–{t2:g} s), standard rung; "
          f"median of {REPEATS} runs in one process; FMU export {t_export:.1f} s (not counted). Errors: max |Δ| over "
          f"the run relative to the disturbance excursion (θ {math.degrees(exc_th):.3f}°, Δp {exc_dp / 1e6:.3f} MPa) "
          "against the native fixed engine with 40 substeps.", "",
          "| run | wall [s] | solve [s] | × native default | θ err | Δp err |", "|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['run']} | {r['wall_total_s']:.3f} | {r['wall_solve_s']:.3f} | "
                  f"{r['ratio_vs_native_default']:.2f} | {r['err_theta_rel_exc']:.1e} | {r['err_dp_rel_exc']:.1e} |")
    md.append("")
    md.append("Self-check " + ("passed" if ok else "FAILED") + f" (FMU errors ≤ {TOL_EXCURSION:g} of the excursion).")
    (RESULTS / "fmu_cosim.md").write_text("\n".join(md) + "\n")
    _plot(rows, RESULTS / "fmu_cosim.png")
    print("\n".join(md))
    return 0 if ok else 1


def _plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3.2))
    names = [r["run"].replace(", ", "\n") for r in rows]
    ax.barh(names, [r["wall_total_s"] for r in rows], color="C0", label="wall (total)")
    ax.barh(names, [r["wall_solve_s"] for r in rows], color="C1", alpha=0.7, label="solve only")
    ax.set_xlabel("wall time [s] for 5 s of simulated time")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
