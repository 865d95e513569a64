"""Run a plant FMU and a controller FMU connected in libcosim (Open Simulation Platform, via libcosimpy).

Meant to run in its own process (libcosim aborts the process on FMUs it cannot load, e.g. FMI 3 or
model-exchange-only FMUs)::

    python -m hydrogrip.fmu.libcosim_run CONFIG.json RESULT.json
    python -m hydrogrip.fmu.libcosim_run --ssp LOOP.ssp T_END RESULT.json

CONFIG: ``{"plant": path, "controller": path, "step": s, "t_end": s, "plant_start": {name: v},
"controller_start": {name: v}, "theta_ref": rad, "overrides": [[t_on, t_off, name, value], ...]}``.
Connections: plant ``theta``, ``dp`` → controller ``theta``, ``dp``; controller ``i_cmd`` → plant
``i_cmd``. ``overrides`` set a plant input (``F_d``) from ``t_on`` until ``t_off`` (libcosim's override
manipulator). RESULT: ``{"t": [...], "theta": [...], "dp": [...], "i_cmd": [...], "ok": bool}``, the
values after each step (libcosim's fixed-step algorithm: Jacobi, i.e. each FMU sees the others'
outputs of the previous communication point).
"""

from __future__ import annotations

import json
import sys
import xml.etree.ElementTree as ET
import zipfile

__all__ = ["run", "main"]


def _vrs(path) -> dict:
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for el in root.iter():
        if el.get("valueReference") is not None and el.get("name") is not None:
            out[el.get("name")] = int(el.get("valueReference"))
    return out


def run(cfg: dict) -> dict:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    ns = 1_000_000_000
    step_ns = int(round(cfg["step"] * ns))
    n = int(round(cfg["t_end"] / cfg["step"]))
    ex = CosimExecution.from_step_size(step_ns)
    vp, vc = _vrs(cfg["plant"]), _vrs(cfg["controller"])
    ip = ex.add_local_slave(CosimLocalSlave(cfg["plant"], "plant"))
    ic = ex.add_local_slave(CosimLocalSlave(cfg["controller"], "controller"))
    for name, v in cfg.get("plant_start", {}).items():
        ex.real_initial_value(ip, vp[name], float(v))
    for name, v in cfg.get("controller_start", {}).items():
        ex.real_initial_value(ic, vc[name], float(v))
    ex.real_initial_value(ic, vc["theta_ref"], float(cfg["theta_ref"]))
    ex.connect_real_variables(ip, vp["theta"], ic, vc["theta"])
    ex.connect_real_variables(ip, vp["dp"], ic, vc["dp"])
    ex.connect_real_variables(ip, vp["omega"], ic, vc["omega"])
    ex.connect_real_variables(ic, vc["i_cmd"], ip, vp["i_cmd"])
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    res = {"t": [], "theta": [], "dp": [], "i_cmd": [], "ok": True}
    active = set()
    for k in range(n):
        t = k * cfg["step"]
        for j, (t_on, t_off, name, value) in enumerate(cfg.get("overrides", [])):
            on = t_on - 1e-12 <= t < t_off - 1e-12
            if on and j not in active:
                man.slave_real_values(ip, [vp[name]], [float(value)])
                active.add(j)
            elif not on and j in active:
                man.reset_variables(ip, CosimVariableType.REAL, [vp[name]])
                active.discard(j)
        if not ex.step():
            res["ok"] = False
            break
        th, dp = obs.last_real_values(ip, [vp["theta"], vp["dp"]])
        (i_cmd,) = obs.last_real_values(ic, [vc["i_cmd"]])
        res["t"].append((k + 1) * cfg["step"])
        res["theta"].append(th)
        res["dp"].append(dp)
        res["i_cmd"].append(i_cmd)
    return res


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--ssp":  # --ssp LOOP.ssp T_END RESULT.json: the SSP archive as libcosim loads it
        from .ssp import simulate_libcosim

        res = simulate_libcosim(argv[1], float(argv[2]))
        with open(argv[3], "w") as f:
            json.dump(res, f)
        return 0 if res["ok"] else 1
    with open(argv[0]) as f:
        cfg = json.load(f)
    res = run(cfg)
    with open(argv[1], "w") as f:  # libcosim writes its log to stdout
        json.dump(res, f)
    return 0 if res["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
