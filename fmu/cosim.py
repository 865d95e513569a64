"""A minimal co-simulation master over fmpy (FMI 2 or 3 co-simulation): plant FMU + controller FMU.

Gauss–Seidel order at every communication point ``t_k``: read the plant's outputs, set them (and the
reference) on the controller, read the controller's command (direct feedthrough at sample
instants), set it on the plant, then step both FMUs to ``t_{k+1}``. This is the native discrete
loop's timing (:mod:`hydrogrip.controllers.loop`), so the two should agree to the plant solver's
tolerance.
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CosimResult", "FmuSlave", "closed_loop"]


@dataclass
class CosimResult:
    t: np.ndarray
    signals: dict = field(default_factory=dict)  # name -> array over t
    wall_s: float = 0.0
    statuses: list = field(default_factory=list)


class FmuSlave:
    """One instantiated co-simulation FMU (fmpy), addressed by variable names."""

    def __init__(self, path, instance_name: str = "inst", start_values: dict | None = None, t0: float = 0.0,
                 t_stop: float | None = None, logger=None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self._cache: dict = {}
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        ident = self.md.coSimulation.modelIdentifier
        self.fmi3 = self.md.fmiVersion.startswith("3")
        if self.fmi3:
            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident,
                                 instanceName=instance_name)
            self.fmu.instantiate(loggingOn=False, logMessage=logger) if logger else self.fmu.instantiate()
        else:
            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=ident,
                                 instanceName=instance_name)
            self.fmu.instantiate(loggingOn=False, callbacks=None)
            self.fmu.setupExperiment(startTime=t0, stopTime=t_stop)
        if start_values:
            self.set(start_values)
        if self.fmi3:
            self.fmu.enterInitializationMode(startTime=t0, stopTime=t_stop)
        else:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def _refs(self, names):
        """ctypes arrays (value references, values) for a tuple of names, made once."""
        key = tuple(names)
        r = self._cache.get(key)
        if r is None:
            n = len(key)
            r = ((ctypes.c_uint32 * n)(*[self.vr[k] for k in key]), (ctypes.c_double * n)(), n)
            self._cache[key] = r
        return r

    def set(self, values: dict):
        vr, buf, n = self._refs(values.keys())
        for i, v in enumerate(values.values()):
            buf[i] = float(v)
        if self.fmi3:
            self.fmu.fmi3SetFloat64(self.fmu.component, vr, n, buf, n)
        else:
            self.fmu.fmi2SetReal(self.fmu.component, vr, n, buf)

    def get(self, names) -> list[float]:
        vr, buf, n = self._refs(names)
        if self.fmi3:
            self.fmu.fmi3GetFloat64(self.fmu.component, vr, n, buf, n)
        else:
            self.fmu.fmi2GetReal(self.fmu.component, vr, n, buf)
        return list(buf)

    def step(self, t: float, h: float):
        return self.fmu.doStep(t, h)

    def close(self):
        try:
            self.fmu.terminate()
        finally:
            self.fmu.freeInstance()


def closed_loop(plant_path, ctrl_path, t_end: float, h: float, theta_ref, inputs: dict | None = None,
                plant_start: dict | None = None, ctrl_start: dict | None = None,
                record=("theta", "dp", "omega", "slip_margin"), order: str = "gauss-seidel") -> CosimResult:
    """Run plant + controller FMUs in a Gauss–Seidel loop with communication step ``h``.

    ``order="jacobi"``: the ordering of libcosim's fixed-step algorithm instead (outputs are read after
    each step, then copied to the inputs): the controller's inputs are set only after its output at
    ``t_k`` has been read, so the command the plant gets at ``t_k`` uses the measurement of ``t_{k-1}``
    (one communication step of delay); the start outputs are passed on before the first step, as
    libcosim's initialisation does.

    ``theta_ref`` and every entry of ``inputs`` (plant inputs such as ``F_d``) are callables of t or
    constants.
    """
    fn = lambda v: v if callable(v) else (lambda t, c=float(v): c)  # noqa: E731
    ref = fn(theta_ref)
    record = tuple(dict.fromkeys(("theta", "dp", "omega", *record)))
    ins = {k: fn(v) for k, v in (inputs or {}).items()}
    n = int(round(t_end / h))
    plant = FmuSlave(plant_path, "plant", plant_start, 0.0, n * h)
    ctrl = FmuSlave(ctrl_path, "controller", ctrl_start, 0.0, n * h)
    rec = {k: np.empty(n + 1) for k in (*record, "i_cmd", "theta_ref", *ins)}
    t0 = time.perf_counter()
    try:
        if order == "jacobi":  # as libcosim's initialisation: the start outputs reach the controller first
            y0 = plant.get(("theta", "dp"))
            ctrl.set({"theta": y0[0], "dp": y0[1], "theta_ref": ref(0.0)})
        for k in range(n + 1):
            t = k * h
            # outputs at t_k with the inputs held before (the left limit): what the controller measures,
            # and the native loop's row convention (it matters for direct feedthrough: the slip margin from F_d)
            y = plant.get(record)
            th, dp, om = y[record.index("theta")], y[record.index("dp")], y[record.index("omega")]
            meas = {"theta": th, "dp": dp, "theta_ref": ref(t), "omega": om}
            if order == "jacobi":
                i_cmd = ctrl.get(["i_cmd"])[0]
                ctrl.set(meas)
            else:
                ctrl.set(meas)
                i_cmd = ctrl.get(["i_cmd"])[0]
            plant.set({"i_cmd": i_cmd, **{nme: f(t) for nme, f in ins.items()}})
            for j, nme in enumerate(record):
                rec[nme][k] = y[j]
            rec["i_cmd"][k], rec["theta_ref"][k] = i_cmd, ref(t)
            for nme, f in ins.items():
                rec[nme][k] = f(t)
            if k < n:
                plant.step(t, h)
                ctrl.step(t, h)
    finally:
        plant.close()
        ctrl.close()
    return CosimResult(np.arange(n + 1) * h, rec, time.perf_counter() - t0)
