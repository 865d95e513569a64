"""The scene's SSP archive (``hydrogrip export-ssp disturbance``) in three masters against
``hydrogrip simulate disturbance``, for docs/cosimulation.md.

Masters: libcosim (``CosimExecution.from_ssp_file``, its fixed-step algorithm; the push's time table through its
override manipulator), fmpy's SSP master (``fmpy.ssp.simulation.simulate_ssp``: the table as its input function)
and hydrogrip's own master (``hydrogrip.fmu.cosim.closed_loop``) in Gauss–Seidel order (the native loop's) and in
Jacobi order (libcosim's), each at communication steps of 0.25 ms (the archive's default, a quarter of the
controller's sample period) and 1 ms (the sample period). Native: the scene as ``hydrogrip simulate`` runs it
(ball body, air-laden oil, load-ff law with speed feedback, 20 N push 1–2 s, 5 s). Error: max |co-sim −
native| / max |native − native(0)| (of the excursion), on θ and Δp.

    python benchmarks/ssp_cosim.py [--t-end-s 5] [--json]
    python benchmarks/ssp_cosim.py --write     # record benchmarks/results/ssp_cosim.json, rewrite the doc's table
    python benchmarks/ssp_cosim.py --render    # rewrite the doc's table from the record (no runs)

The table of docs/cosimulation.md (between its ``ssp_cosim`` markers) is written from the record: the errors are
deterministic, the wall times are one run's on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time
import zipfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
RECORD = os.path.join(HERE, "results", "ssp_cosim.json")
DOC = os.path.join(os.path.dirname(HERE), "docs", "cosimulation.md")
BEGIN = "<!-- ssp_cosim: begin (written by benchmarks/ssp_cosim.py --write; do not edit) -->"
END = "<!-- ssp_cosim: end -->"
#: how each master gets the push's time table
HOW = {"libcosim (SSP archive)": "the push by its override manipulator",
       "fmpy SSP master (SSP archive)": "the push as its input function"}


#: the other closed-loop scenes whose archives are measured at their default step (0.25 ms) by --scenes
OTHER_SCENES = ("horizontal-disturbance", "step")


def measure_other(name: str) -> dict:
    """``hydrogrip export-ssp NAME`` (defaults: the scene's horizon, 0.25 ms) in libcosim and fmpy's SSP master
    against ``hydrogrip simulate NAME``: max |co-sim − native| of the excursion on θ and Δp (the plant's outputs)."""
    from hydrogrip import scenes
    from hydrogrip.cmd_ssp import export_scene
    from hydrogrip.fmu import ssp

    nat = scenes.run(name).result
    tn = nat.t

    def err(t, y, n):
        yn = nat.output(n)
        k = (tn >= t[0]) & (tn <= t[-1])
        return float(np.max(np.abs(np.interp(tn[k], t, y) - yn[k])) / np.max(np.abs(yn - yn[0])))

    T = float(tn[-1])
    out = {"scene": name, "t_end_s": T,
           "excursion": {"theta_deg": math.degrees(float(np.max(np.abs(nat.output("theta") - nat.output("theta")[0])))),
                         "dp_mpa": float(np.max(np.abs(nat.output("dp") - nat.output("dp")[0]))) / 1e6},
           "rows": []}
    with tempfile.TemporaryDirectory() as d:
        path, info = export_scene(name, os.path.join(d, "s.ssp"))
        h = float(info.get("step_s", 2.5e-4)) if isinstance(info, dict) else 2.5e-4
        lc_out = os.path.join(d, "lc.json")
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "hydrogrip.fmu.libcosim_run", "--ssp", path, str(T), lc_out],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"libcosim on {name}: {r.stderr.strip()[-300:]}")
        lc = json.load(open(lc_out))
        w = time.perf_counter() - t0
        t = np.array(lc["t"])
        out["rows"].append({"master": "libcosim (SSP archive)", "step_ms": h * 1e3, "wall_s": w,
                            "theta": err(t, np.array(lc["plant.theta"]), "theta"),
                            "dp": err(t, np.array(lc["plant.dp"]), "dp"), "signals": ["theta", "dp"]})
        t0 = time.perf_counter()
        f = ssp.simulate_fmpy(path)
        w = time.perf_counter() - t0
        t = f["time"] + h
        names = f.dtype.names
        # fmpy records the connectors: the plant's measured outputs where the scene's sensors lag (step)
        th_n, dp_n = [n if f"plant.{n}" in names else f"{n}_meas" for n in ("theta", "dp")]
        out["rows"].append({"master": "fmpy SSP master (SSP archive)", "step_ms": h * 1e3, "wall_s": w,
                            "theta": err(t, f[f"plant.{th_n}"], th_n), "dp": err(t, f[f"plant.{dp_n}"], dp_n),
                            "signals": [th_n, dp_n]})
    return out


def render_other(others) -> str:
    lines = ["| scene's archive | master | step | θ, of the excursion | Δp, of the excursion | native excursion θ / Δp |",
             "|---|---|---|---|---|---|"]
    for o in others:
        e = o["excursion"]
        for r in o["rows"]:
            sig = "" if r.get("signals", ["theta", "dp"]) == ["theta", "dp"] else f" (on {', '.join(r['signals'])})"
            lines.append(f"| `{o['scene']}` ({o['t_end_s']:g} s) | {r['master']}{sig} | {r['step_ms']:g} ms | "
                         f"{r['theta'] * 100:.3g} % | {r['dp'] * 100:.3g} % | {e['theta_deg']:.4f}° / "
                         f"{e['dp_mpa']:.4f} MPa |")
    return "\n".join(lines)


def render(out) -> str:
    """The masters' table (markdown) of a record, with the native run's excursion."""
    e = out["excursion"]
    lines = [f"Excursion of the native run ({out['t_end_s']:g} s): θ {e['theta_deg']:.4f}°, Δp {e['dp_mpa']:.4f} MPa.",
             "", "| master | step | θ, of the excursion | Δp, of the excursion | wall [s] |", "|---|---|---|---|---|"]
    seen = set()
    for r in out["rows"]:
        m = r["master"]
        if m in HOW and m not in seen:
            m = f"{m[:-1]}; {HOW[m]})"
        seen.add(r["master"])
        lines.append(f"| {m} | {r['step_ms']:g} ms | {r['theta'] * 100:.3g} % | {r['dp'] * 100:.3g} % | "
                     f"{r['wall_s']:.1f} |")
    if out.get("other"):
        lines += ["", "The other closed-loop scenes' archives at their default step, the same measure "
                  "(`python benchmarks/ssp_cosim.py --write --scenes`; a row on the measured outputs divides by their own "
                  "excursion):", "", render_other(out["other"])]
    return "\n".join(lines)


def write_doc(out, doc=DOC):
    import re

    text = open(doc, encoding="utf-8").read()
    block = f"{BEGIN}\n{render(out)}\n{END}"
    new = re.sub(re.escape(BEGIN) + r".*?" + re.escape(END), lambda _: block, text, flags=re.S)
    if block not in new:
        raise SystemExit(f"{doc}: markers {BEGIN!r} … {END!r} not found")
    with open(doc + ".tmp", "w", encoding="utf-8") as fh:
        fh.write(new)
    os.replace(doc + ".tmp", doc)


def with_step(path, step: float, out) -> str:
    """A copy of the archive whose libcosim annotation (baseStepSize) is ``step`` [s]."""
    with zipfile.ZipFile(path) as zi, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zo:
        for n in zi.namelist():
            data = zi.read(n)
            if n == "SystemStructure.ssd":
                data = re.sub(rb'baseStepSize="[^"]+"', f'baseStepSize="{step!r}"'.encode(), data)
            zo.writestr(n, data)
    return str(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--t-end-s", type=float, default=5.0, help="horizon [s] (default 5, the scene's)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--write", action="store_true", help="record benchmarks/results/ssp_cosim.json and rewrite the "
                    "table of docs/cosimulation.md")
    ap.add_argument("--scenes", action="store_true", help="also measure the other closed-loop scenes' archives "
                    f"({', '.join(OTHER_SCENES)}) in libcosim and fmpy")
    ap.add_argument("--scenes-only", action="store_true", help="with --write: measure only the other scenes, keep "
                    "the disturbance rows of the record")
    ap.add_argument("--render", action="store_true", help="rewrite the table of docs/cosimulation.md from the record")
    a = ap.parse_args(argv)
    if a.render:
        write_doc(json.load(open(RECORD, encoding="utf-8")))
        return 0
    if a.write and a.t_end_s != 5.0:
        ap.exit(2, "--write records the scene's full 5 s run: leave --t-end-s at 5\n")
    if a.scenes_only:
        if not a.write:
            ap.exit(2, "--scenes-only goes with --write\n")
        out = json.load(open(RECORD, encoding="utf-8"))
        out["other"] = [measure_other(n) for n in OTHER_SCENES]
        with open(RECORD, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)
        write_doc(out)
        print(render(out))
        return 0
    from hydrogrip import scenes
    from hydrogrip.cmd_ssp import export_scene
    from hydrogrip.fmu import cosim, ssp

    if not (math.isfinite(a.t_end_s) and 0 < a.t_end_s <= 5):
        ap.exit(2, "--t-end-s must be in (0, 5] s\n")
    T = a.t_end_s
    nat = scenes.run("disturbance", t_end=T).result
    tn = nat.t

    def err(t, y, n):
        yn = nat.output(n)
        k = (tn >= t[0]) & (tn <= t[-1])
        return float(np.max(np.abs(np.interp(tn[k], t, y) - yn[k])) / np.max(np.abs(yn - yn[0])))

    out = {"t_end_s": T, "case": "hydrogrip export-ssp disturbance vs hydrogrip simulate disturbance",
           "excursion": {"theta_deg": math.degrees(float(np.max(np.abs(nat.output("theta") - nat.output("theta")[0])))),
                         "dp_mpa": float(np.max(np.abs(nat.output("dp") - nat.output("dp")[0]))) / 1e6},
           "rows": []}
    with tempfile.TemporaryDirectory() as d:
        path, info = export_scene("disturbance", os.path.join(d, "d.ssp"), stop_time=T)
        with zipfile.ZipFile(path) as z:
            z.extractall(os.path.join(d, "x"))
        pf, cf = os.path.join(d, "x", "resources", "plant.fmu"), os.path.join(d, "x", "resources", "controller.fmu")
        rows = ssp.read_tables(path)["F_d"]
        cv = {k: float(v) for k, v in ssp.read_parameter_sets(path)["controller"].items()
              if k not in ("theta", "dp", "omega", "theta_ref")}
        for h in (2.5e-4, 1e-3):
            arch = with_step(path, h, os.path.join(d, f"s{h}.ssp"))
            t0 = time.perf_counter()
            lc_out = os.path.join(d, "lc.json")
            subprocess.run([sys.executable, "-m", "hydrogrip.fmu.libcosim_run", "--ssp", arch, str(T), lc_out],
                           capture_output=True)
            lc = json.load(open(lc_out))
            w_lc = time.perf_counter() - t0
            t = np.array(lc["t"])
            out["rows"].append({"master": "libcosim (SSP archive)", "step_ms": h * 1e3, "wall_s": w_lc,
                                "theta": err(t, np.array(lc["plant.theta"]), "theta"),
                                "dp": err(t, np.array(lc["plant.dp"]), "dp")})
            t0 = time.perf_counter()
            r = ssp.simulate_fmpy(arch)
            w = time.perf_counter() - t0
            t = r["time"] + h
            out["rows"].append({"master": "fmpy SSP master (SSP archive)", "step_ms": h * 1e3, "wall_s": w,
                                "theta": err(t, r["plant.theta"], "theta"), "dp": err(t, r["plant.dp"], "dp")})
            for order in ("gauss-seidel", "jacobi"):
                t0 = time.perf_counter()
                g = cosim.closed_loop(pf, cf, T, h, info["theta_ref_rad"],
                                      {"F_d": lambda tt: ssp.table_value(rows, tt)},
                                      plant_start={"i_cmd": info["holding_current_a"]}, ctrl_start=cv,
                                      record=("theta", "dp"), order=order)
                w = time.perf_counter() - t0
                out["rows"].append({"master": f"hydrogrip master, {order}", "step_ms": h * 1e3, "wall_s": w,
                                    "theta": err(g.t, g.signals["theta"], "theta"),
                                    "dp": err(g.t, g.signals["dp"], "dp"),
                                    "theta_start_deg": math.degrees(g.signals["theta"][0])})
    if a.scenes:
        out["other"] = [measure_other(n) for n in OTHER_SCENES]
    if a.write:
        os.makedirs(os.path.dirname(RECORD), exist_ok=True)
        with open(RECORD, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1)
        write_doc(out)
    if a.json:
        print(json.dumps(out))
    else:
        print(render(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
