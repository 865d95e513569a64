"""Effect of a co-simulation master's step ordering on the hydrogrip closed loop (plant FMU + controller
FMU), for docs/cosimulation.md.

Runs the SSP archive of ``hydrogrip export-ssp`` (hold 40° → reference 60°, standard rung, 2 kg ball) in
libcosim and in fmpy's SSP master, and the same two FMUs in hydrogrip's own master in Gauss–Seidel
order and in Jacobi order (libcosim's) at communication steps of 1, 2, 5 and 10 ms, each against the
native discrete loop (controller at 1 kHz, 40 RK4 substeps). Error: max |co-sim − native| / max |native|.

    python benchmarks/ssp_cosim.py [--t-end-s 1.0] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import zipfile

import numpy as np

from hydrogrip.cmd_ssp import build_loop, export_loop
from hydrogrip.controllers.loop import LoopOptions, run_closed_loop
from hydrogrip.dynamics.plant import Fidelity, PlantModel
from hydrogrip.fmu import cosim, ssp


def _disturbance() -> dict:
    """The disturbance scene (hold 60°, push on the object 0.3-0.7 s, 1.2 s) with plant + controller FMUs in
    libcosim (hydrogrip.fmu.libcosim_run): max |libcosim − native| / excursion of the native run."""
    from hydrogrip import closed_loop, scenes
    from hydrogrip.fmu.controller import controller_spec
    from hydrogrip.fmu.export import export_fmu
    from hydrogrip.fmu.spec import plant_spec

    sc = scenes.get("disturbance")
    a, params = scenes.resolve_args(sc, {}, None)
    model = scenes.build_model(sc, "standard", None, params)
    ctrl = closed_loop.make_controller(model, a)
    th = float(a["theta_ref"])
    x0, u0 = model.operating_point(th)
    xc0 = ctrl.steady_state(x0, u0, th)
    args = dict(push_start=0.3, push_duration=0.4)
    t_end = 1.2
    nat = scenes.run(sc, model=model, t_end=t_end, options=LoopOptions(engine="fixed", substeps=40), **args).result
    with tempfile.TemporaryDirectory() as d:
        pf = export_fmu(plant_spec(model, x0, u0), os.path.join(d, "p.fmu"), 2)
        cf = export_fmu(controller_spec(ctrl, xc0), os.path.join(d, "c.fmu"), 2)
        cfg = dict(plant=str(pf), controller=str(cf), step=1e-3, t_end=t_end, theta_ref=th,
                   plant_start={"solver.rtol": 1e-8},
                   overrides=[[0.3, 0.7, "F_d", float(a["push"])]])
        with open(os.path.join(d, "cfg.json"), "w") as f:
            json.dump(cfg, f)
        subprocess.run([sys.executable, "-m", "hydrogrip.fmu.libcosim_run", os.path.join(d, "cfg.json"),
                        os.path.join(d, "out.json")], capture_output=True)
        lc = json.load(open(os.path.join(d, "out.json")))
    res = {}
    for n in ("theta", "dp"):
        yn = nat.output(n)
        yl = np.interp(nat.t, [0.0] + lc["t"], [yn[0]] + lc[n])
        res[n] = float(np.max(np.abs(yl - yn)) / np.max(np.abs(yn - yn[0])))
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end-s", type=float, default=1.0, help="horizon [s] (default 1)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    if not (math.isfinite(a.t_end_s) and 0 < a.t_end_s <= 10):
        ap.exit(2, "--t-end-s must be in (0, 10] s\n")
    T = a.t_end_s
    model = PlantModel(Fidelity.named("standard", {"object": "weight-contact"}))
    th0, th1 = math.radians(40.0), math.radians(60.0)
    out = {"t_end_s": T, "case": "hold 40 deg -> reference 60 deg, standard rung, weight-contact object"}
    with tempfile.TemporaryDirectory() as d:
        path, info = export_loop(model, {"fidelity": model.fidelity.as_dict()}, th0, th1, os.path.join(d, "loop.ssp"),
                                 stop_time=T)
        ctrl, x0, u0, xc0 = build_loop(model, th0, th1)
        nat = run_closed_loop(model, ctrl, x0, xc0, {"theta_ref": th1}, T, LoopOptions(engine="fixed", substeps=40))
        tn = nat.result.t

        def rel(t, y, n):
            yn = nat.result.output(n)
            k = (tn >= t[0]) & (tn <= t[-1])
            return float(np.max(np.abs(np.interp(tn[k], t, y) - yn[k])) / np.max(np.abs(yn)))

        r = ssp.simulate_fmpy(path)
        t = r["time"] + info["step_s"]
        out["fmpy_ssp"] = {"theta": rel(t, r["plant.theta"], "theta"), "dp": rel(t, r["plant.dp"], "dp")}
        lc_out = os.path.join(d, "lc.json")
        subprocess.run([sys.executable, "-m", "hydrogrip.fmu.libcosim_run", "--ssp", str(path), str(T), lc_out],
                       capture_output=True)
        lc = json.load(open(lc_out))
        t = np.array(lc["t"])
        out["libcosim_ssp"] = {"theta": rel(t, np.array(lc["plant.theta"]), "theta"),
                               "dp": rel(t, np.array(lc["plant.dp"]), "dp")}
        with zipfile.ZipFile(path) as z:
            z.extractall(d)
        pf, cf = os.path.join(d, "resources", "plant.fmu"), os.path.join(d, "resources", "controller.fmu")
        cv = {k: v for k, v in ssp.read_parameter_sets(path)["controller"].items() if k != "theta_ref"}
        starts = {"i_cmd": info["holding_current_a"], "solver.rtol": 1e-10}
        for order, steps in (("gauss-seidel", (1e-3,)), ("jacobi", (1e-3, 2e-3, 5e-3, 1e-2))):
            for h in steps:
                g = cosim.closed_loop(pf, cf, T, h, th1, {}, plant_start=starts, ctrl_start=cv, record=("theta", "dp"),
                                      order=order)
                out[f"{order}_{h * 1e3:g}ms"] = {"theta": rel(g.t, g.signals["theta"], "theta"),
                                                  "dp": rel(g.t, g.signals["dp"], "dp"),
                                                  "theta_final_deg": math.degrees(g.signals["theta"][-1])}
    out["native_theta_final_deg"] = math.degrees(nat.result.output("theta")[-1])
    out["libcosim_disturbance_of_excursion"] = _disturbance()
    if a.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k}: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
