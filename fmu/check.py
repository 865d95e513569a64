"""Checks of an exported FMU by tools that are not ours: fmpy's validator and simulator (model exchange
with CVODE, co-simulation with the FMU's own Rosenbrock solver), compared with the native simulation
of the same model, initial state and input schedule.

Error measure (per output): ``max_t |y_fmu(t) − y_native(t)| / max_t |y_native(t)|`` on the native
output grid (FMU results interpolated linearly onto it).

**The verdict reads the numbers.** Every comparison carries the tolerance of each error it reports
(``RunComparison.tolerance``, on ``RunComparison.measure``, with its basis); a run passes only when every
compared error is within its tolerance, and a check passes only when fmpy's validation found no problem
and every run passed (:func:`verdict`). A compared error without a tolerance, or a NaN, fails. Defaults
(:data:`TOLERANCES`):

* trajectories (model exchange, co-simulation, the closed loop of plant + controller FMUs): relative
  error ≤ ``max(1e-6, 100 × rtol)`` of the FMU's solver (the FMU suite's 1e-6 bound; measured ≤ 3.3e-8 on
  the three rungs' free bending, 1e-10 on the closed loop);
* the steady-state initialisation: each state within 1e-9 of its nominal value and the derivatives
  ≤ 1e-8 × nominal per second (measured ≤ 1.5e-14 and 4.9e-10);
* the controller replay: |i_cmd − native| ≤ 1e-10 A at every sample (measured 1.2e-14 A).
"""

from __future__ import annotations

import json
import time
import zipfile
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field

import numpy as np

from hydrogrip.dynamics.plant import PlantModel
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, SimResult, simulate

from .spec import INIT_ITEMS

__all__ = ["INIT_START_VALUES", "validate", "read_meta", "input_signal", "TOLERANCES", "trajectory_tolerance",
           "RunComparison", "verdict", "run_fmu", "errors", "compare_with_native", "report_dict",
           "compare_controller", "compare_closed_loop", "compare_initialisation"]

#: the value of the ``init`` enumeration that starts from the states' start values
INIT_START_VALUES = dict((n, v) for n, v, _ in INIT_ITEMS)["start-values"]


def validate(path) -> list[str]:
    """Problems fmpy's validator finds (empty list: valid)."""
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(path)))


def read_meta(path) -> dict:
    """hydrogrip's vendor annotation (fidelity, kind, ...) and the FMI version of an FMU."""
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    meta = {"fmiVersion": root.get("fmiVersion"), "modelName": root.get("modelName")}
    el = root.find("./VendorAnnotations/Tool[@name='hydrogrip']/hydrogrip")  # FMI 2
    if el is None:
        el = root.find("./Annotations/Annotation[@type='org.hydrogrip']/hydrogrip")  # FMI 3
    if el is not None:
        meta.update(json.loads(el.get("meta", "{}")))
    ex = root.find("DefaultExperiment")
    if ex is not None:
        meta["experiment"] = {k: float(v) for k, v in ex.attrib.items()}
    return meta


def input_signal(input_names, sched: InputSchedule, t_end: float) -> np.ndarray:
    """fmpy input table for a piecewise-constant schedule: each breakpoint appears twice (value before,
    value after), which fmpy treats as a discontinuity (a time event in model exchange)."""
    times = [0.0] + [b for b in sched.breakpoints() if 0.0 < b < t_end] + [float(t_end)]
    rows = []
    for k, t in enumerate(times):
        if 0 < k < len(times) - 1:
            rows.append((t, *[sched.value(n, t - 1e-9) for n in input_names]))
        rows.append((t, *[sched.value(n, t) for n in input_names]))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in input_names])


#: default tolerances: (measure, bound, basis); the trajectory bound also scales with the FMU solver's rtol
TOLERANCES = {
    "trajectory": ("max_rel_error", 1e-6, "max(1e-6, 100 × the FMU solver's rtol) on max|FMU − native| / "
                                          "max|native| (the FMU suite's 1e-6 bound)"),
    "initialisation": ("max_rel_error", 1e-9, "|x_fmu − x_native| ≤ 1e-9 × nominal per state; "
                                              "max |der(x)| ≤ 1e-8 × nominal per second"),
    "initialisation_der": ("max_rel_error", 1e-8, ""),
    "controller": ("max_abs_error", 1e-10, "|i_cmd − native i_cmd| ≤ 1e-10 A at every sample (the controller "
                                           "FMU is the native law, compiled)"),
}


def trajectory_tolerance(rtol: float) -> float:
    """Relative bound on a trajectory comparison for an FMU solved at relative tolerance ``rtol`` [1]."""
    return max(TOLERANCES["trajectory"][1], 100.0 * float(rtol))


@dataclass
class RunComparison:
    """One FMU run against the native trajectory, with the tolerance of every error it compares.

    ``tolerance`` maps each compared name to its bound on ``measure`` (``max_rel_error`` [1] or
    ``max_abs_error`` [the output's unit]); ``tolerance_basis`` says where the bound comes from."""

    kind: str  # ModelExchange | CoSimulation | Initialisation
    settings: dict
    max_rel_error: dict = field(default_factory=dict)
    max_abs_error: dict = field(default_factory=dict)
    final_fmu: dict = field(default_factory=dict)
    final_native: dict = field(default_factory=dict)
    wall_s: float = 0.0
    tolerance: dict = field(default_factory=dict)
    measure: str = "max_rel_error"
    tolerance_basis: str = ""

    @property
    def worst(self) -> float:
        return max(self.max_rel_error.values()) if self.max_rel_error else float("nan")

    def failures(self) -> list[str]:
        """One line per compared error outside its tolerance (or without one, or NaN); empty: passed."""
        errs = getattr(self, self.measure)
        out = []
        for n, e in errs.items():
            tol = self.tolerance.get(n)
            if tol is None:
                out.append(f"{n}: {self.measure} {e:.3g} has no tolerance")
            elif not float(e) <= float(tol):  # NaN fails
                out.append(f"{n}: {self.measure} {e:.3g} > {tol:.3g}")
        if not errs:
            out.append("nothing compared")
        return out

    @property
    def passed(self) -> bool:
        return not self.failures()

    def with_tolerance(self, bound, measure: str | None = None, basis: str | None = None) -> "RunComparison":
        """Set the tolerance: one ``bound`` for every compared name, or a dict of bounds (in place; returns self)."""
        self.measure = measure or self.measure
        errs = getattr(self, self.measure)
        self.tolerance = dict(bound) if isinstance(bound, dict) else {n: float(bound) for n in errs}
        if basis is not None:
            self.tolerance_basis = basis
        return self


def verdict(problems, comparisons) -> tuple[bool, list[str]]:
    """``(passed, failures)`` of a check: passed only when fmpy's validation found no problem and every
    compared error of every run is within its tolerance."""
    fails = [f"validation: {p}" for p in problems]
    for c in comparisons:
        label = c.kind + (f" ({c.settings['case']})" if "case" in c.settings else "")
        fails += [f"{label}: {f}" for f in c.failures()]
    if not comparisons:
        fails.append("no run compared")
    return not fails, fails


def run_fmu(path, kind: str, input_names, sched: InputSchedule, t_end: float, outputs, start_values=None,
            rtol: float = 1e-10, step: float = 1e-3, output_interval: float = 1e-3):
    """Simulate an FMU with fmpy; returns the structured result array and the wall time [s]. When
    ``start_values`` give states, the FMU starts from them (``init = start-values``)."""
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(path))
    fmu_inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    sig = input_signal([n for n in input_names if n in fmu_inputs], sched, t_end)
    starts = dict(start_values or {})
    names = {v.name for v in md.modelVariables}
    if "init" in names and "init" not in starts and any(f"der({k})" in names for k in starts):
        starts["init"] = INIT_START_VALUES  # states given: start from them (not from the steady state)
    kw = dict(fmi_type=kind, stop_time=float(t_end), input=sig, output=list(outputs), output_interval=output_interval,
              start_values=starts)
    if kind == "ModelExchange":
        kw["relative_tolerance"] = rtol
    else:
        kw["step_size"] = step
        kw["start_values"].setdefault("solver.rtol", rtol)
    t0 = time.perf_counter()
    res = simulate_fmu(str(path), **kw)
    return res, time.perf_counter() - t0


def errors(res, native: SimResult, outputs) -> tuple[dict, dict]:
    rel, ab = {}, {}
    for n in outputs:
        yn = native.output(n)
        yf = np.interp(native.t, res["time"], res[n])
        ab[n] = float(np.max(np.abs(yf - yn)))
        scale = float(np.max(np.abs(yn)))
        rel[n] = ab[n] / scale if scale > 0 else ab[n]
    return rel, ab


def compare_with_native(path, model: PlantModel, x0, sched: InputSchedule, t_end: float, *,
                        outputs=("theta", "dp", "omega"), native_options: SimOptions | None = None,
                        me_rtol: float = 1e-10, cs_step: float = 1e-3, cs_rtol: float = 1e-8,
                        kinds=("ModelExchange", "CoSimulation"), native: SimResult | None = None,
                        start_overrides: dict | None = None):
    """Run the FMU (ME and/or CS) and the native model from the same state and inputs.

    Returns ``(native_result, [RunComparison, ...])``. The FMU's states start at ``x0`` (set by name,
    with ``init = start-values``).
    """
    native_options = native_options or SimOptions(rtol=1e-10, atol=1e-12, dt_out=1e-3)
    if native is None:
        native = simulate(model, x0, sched, t_end, native_options)
    starts = {n: float(v) for n, v in zip(model.state_names, x0)}
    starts["init"] = INIT_START_VALUES
    starts.update(start_overrides or {})
    out = []
    for kind in kinds:
        if kind == "ModelExchange":
            res, wall = run_fmu(path, kind, model.input_names, sched, t_end, outputs, starts, rtol=me_rtol,
                                output_interval=native_options.dt_out)
            settings = {"solver": "fmpy CVode (BDF)", "rtol": me_rtol}
        else:
            res, wall = run_fmu(path, kind, model.input_names, sched, t_end, outputs, starts, rtol=cs_rtol,
                                step=cs_step, output_interval=cs_step)
            settings = {"solver": "FMU Rosenbrock", "rtol": cs_rtol, "communication_step": cs_step}
        rel, ab = errors(res, native, outputs)
        c = RunComparison(kind, settings, rel, ab, {n: float(res[n][-1]) for n in outputs},
                          {n: float(native.output(n)[-1]) for n in outputs}, wall)
        rtol = me_rtol if kind == "ModelExchange" else cs_rtol
        out.append(c.with_tolerance(trajectory_tolerance(rtol), "max_rel_error", TOLERANCES["trajectory"][2]))
    return native, out


def report_dict(problems, comparisons, native: SimResult | None = None) -> dict:
    """The JSON of a check: ``valid`` (fmpy's validation), each run with its errors, tolerances and
    ``passed``, and the check's ``passed`` and ``failures`` (:func:`verdict`)."""
    runs = []
    for c in comparisons:
        r = asdict(c)
        r["failures"] = c.failures()
        r["passed"] = not r["failures"]
        runs.append(r)
    passed, fails = verdict(problems, comparisons)
    d = {"valid": not problems, "problems": list(problems), "runs": runs, "passed": passed, "failures": fails}
    if native is not None:
        d["native"] = {"solver": native.stats.get("solver"), "rtol": native.stats.get("rtol"),
                       "wall_solve_s": native.stats.get("wall_solve_s")}
    return d


def compare_controller(path, ctrl, scene_result) -> RunComparison:
    """Replay a native closed-loop run through a controller FMU: at every sample feed the native
    measurements (θ_meas, Δp_meas) and θ_ref, read ``i_cmd`` and compare it with the native command.

    The FMU gets the controller's gains and limits and the bumpless start state of the run."""
    from .cosim import FmuSlave

    res = scene_result.result
    # the reference as scheduled (the FMU applies the prefilter itself)
    theta_ref = np.asarray(scene_result.extra.get("theta_ref_raw", scene_result.extra["theta_ref"])[0], dtype=float)
    x0, u0 = res.x[0], res.u[0]
    xc0 = ctrl.steady_state(x0, u0, float(theta_ref[0]))
    starts = {"kp": ctrl.angle.kp, "ki": ctrl.angle.ki, "pressure.kp": ctrl.pressure.kp,
              "pressure.ki": ctrl.pressure.ki, "p_limit": ctrl.params.p_limit, "p_min": ctrl.params.p_min,
              "i_limit": ctrl.params.i_limit, "k_relief": ctrl.params.k_relief, "rate_hz": ctrl.params.rate_hz,
              "z_theta": xc0.z_theta, "z_p": xc0.z_p, "i_prev": xc0.i_prev, "d_hat": xc0.d_hat}
    th, dp, i_nat = res.output("theta_meas"), res.output("dp_meas"), res.input(ctrl.model.actuator)
    om = res.output("omega")
    n = len(res.t) - 1
    h = ctrl.dt
    t0 = time.perf_counter()
    fmu = FmuSlave(path, "controller", starts, 0.0, n * h)
    i_fmu = np.empty(n)
    try:
        for k in range(n):
            fmu.set({"theta": th[k], "dp": dp[k], "theta_ref": theta_ref[k], "omega": om[k]})
            i_fmu[k] = fmu.get(["i_cmd"])[0]
            fmu.step(k * h, h)
    finally:
        fmu.close()
    wall = time.perf_counter() - t0
    err = float(np.max(np.abs(i_fmu - i_nat[:n])))
    scale = float(np.max(np.abs(i_nat[:n]))) or 1.0
    m, tol, basis = TOLERANCES["controller"]
    return RunComparison("CoSimulation", {"master": "replay of the native loop", "samples": n, "rate_hz": ctrl.params.rate_hz},
                         {"i_cmd": err / scale}, {"i_cmd": err}, {"i_cmd": float(i_fmu[-1])},
                         {"i_cmd": float(i_nat[n - 1])}, wall).with_tolerance(tol, m, basis)


def compare_closed_loop(plant_path, ctrl_path, native: SimResult, theta_ref: float, inputs: dict, plant_start: dict,
                        ctrl_start: dict | None = None, h: float = 1e-3, rtol: float = 1e-10,
                        outputs=("theta", "dp", "slip_margin")) -> RunComparison:
    """Plant FMU + controller FMU in the Gauss–Seidel master (:func:`hydrogrip.fmu.cosim.closed_loop`)
    against a native closed-loop trajectory on the same sample grid."""
    from .cosim import closed_loop

    starts = dict(plant_start, **{"solver.rtol": rtol})
    t_end = float(native.t[-1])
    r = closed_loop(plant_path, ctrl_path, t_end, h, theta_ref, inputs, plant_start=starts, ctrl_start=ctrl_start,
                    record=tuple(dict.fromkeys(("theta", "dp", *outputs))))
    rel, ab = {}, {}
    for n in outputs:
        yn = native.output(n)
        yf = np.interp(native.t, r.t, r.signals[n])
        ab[n] = float(np.max(np.abs(yf - yn)))
        scale = float(np.max(np.abs(yn)))
        rel[n] = ab[n] / scale if scale > 0 else ab[n]
    return RunComparison("CoSimulation", {"master": "Gauss-Seidel over fmpy, plant + controller FMUs",
                                          "communication_step": h, "rtol": rtol}, rel, ab,
                         {n: float(r.signals[n][-1]) for n in outputs}, {n: float(native.output(n)[-1]) for n in outputs},
                         r.wall_s).with_tolerance(trajectory_tolerance(rtol), "max_rel_error",
                                                  TOLERANCES["trajectory"][2])


def compare_initialisation(path, model: PlantModel, overrides: dict | None = None, label: str = "nominal") -> RunComparison:
    """The FMU's steady-state initialisation (``init = steady-state``, inputs at their start values, the
    parameters ``overrides`` set) against the native steady state for the same inputs
    (:meth:`PlantModel.rest_state`, CasADi's rootfinder in Python). Errors: per state,
    ``|x_fmu − x_native| / nominal``; ``der`` is ``max |der(x_fmu)| / nominal`` [1/s] as the FMU reports it,
    ``der_native`` the same of the native model's derivatives at the FMU's state and inputs.

    Where the plant has more than one steady state for these inputs (the ball as a body at 46° and 0.93 A
    also rests at 23°), the native scan returns the lowest; the FMU's Newton solve lands on the one nearest
    its start values. The reference is then the native steady state within 0.05 rad of the FMU's angle,
    and ``settings["other_native_steady_state_deg"]`` names the other one."""
    from fmpy import read_model_description

    from .cosim import FmuSlave

    overrides = dict(overrides or {})
    md = read_model_description(str(path))
    starts = {v.name: float(v.start) for v in md.modelVariables if v.causality == "input"}
    p = model.param_vector(overrides)
    act = model.actuator
    others = {k: v for k, v in starts.items() if k != act}
    t0 = time.perf_counter()
    x_nat, u_nat = model.rest_state(starts[act], p=p, **others)
    fmu = FmuSlave(path, "init", overrides, 0.0, None)
    try:
        x_fmu = np.array(fmu.get(model.state_names))
        dx = np.array(fmu.get([f"der({n})" for n in model.state_names]))
    finally:
        fmu.close()
    theta = model.state_names.index([n for n in model.state_names if n.endswith(".theta")][0])
    settings = {"case": label, "parameters": overrides, model.actuator: starts[act]}
    if abs(x_fmu[theta] - x_nat[theta]) > 1e-6 and np.isfinite(x_fmu[theta]):
        lo, hi = max(x_fmu[theta] - 0.05, 1e-3), min(x_fmu[theta] + 0.05, 2.5)
        try:
            x_near, u_near = model.rest_state(starts[act], theta_guess=(lo, hi), p=p, **others)
        except Exception:  # noqa: BLE001 - no native steady state near the FMU's: compare with the scan's
            x_near = None
        if x_near is not None and abs(x_near[theta] - x_fmu[theta]) < abs(x_nat[theta] - x_fmu[theta]):
            settings["other_native_steady_state_deg"] = float(np.degrees(x_nat[theta]))
            x_nat, u_nat = x_near, u_near
    nom = np.array([s.nominal for s in model.states])
    rel = {n: float(abs(a - b) / s) for n, a, b, s in zip(model.state_names, x_fmu, x_nat, nom)}
    rel["der"] = float(np.max(np.abs(dx) / nom))
    f_native = np.asarray(model.derivatives(x_fmu, u_nat, p=p), dtype=float).ravel()
    rel["der_native"] = float(np.max(np.abs(f_native) / nom))
    tol = {n: TOLERANCES["initialisation"][1] for n in model.state_names}
    tol["der"] = tol["der_native"] = TOLERANCES["initialisation_der"][1]
    return RunComparison("Initialisation", settings,
                         rel, {n: float(abs(a - b)) for n, a, b in zip(model.state_names, x_fmu, x_nat)},
                         {"theta": float(x_fmu[theta])}, {"theta": float(x_nat[theta])},
                         time.perf_counter() - t0).with_tolerance(tol, "max_rel_error", TOLERANCES["initialisation"][2])
