"""Gain sweeps over (K_P, K_I): serial, local processes, or a Dask cluster — identical tables.

A :class:`SweepProblem` is plain picklable data (fidelity, plant parameters, schedule, controller
settings); each worker process rebuilds the plant once (cached per process), compiles the closed loop
once, and runs its whole chunk of gain pairs in **one** CasADi ``map`` call of the fixed-step closed
loop (:func:`.loop.run_batch`), so a task is many simulations long — far above the scheduling overhead
of a process pool or of Dask. The chunks are dispatched by the batch engine (:mod:`.batch`: serial,
processes or Dask, a progress bar, an optional resumable result file); every pair is computed by the
same compiled code whatever the chunking, and the substep count is fixed by the problem, so serial,
process and Dask runs give identical rows.

Rows (one per pair, in grid order ``kp`` major): ``kp`` [Pa/rad], ``ki`` [Pa/(rad·s)], the metrics
of :func:`.metrics.response_metrics` of the nonlinear run, and the linear prediction at the nominal plant
(:func:`linear_columns`: angle-loop margins and the closed loop's largest pole radius).
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass, field

import numpy as np

from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

from .batch import run_study
from .control_law import AngleGains, Controller, ControllerParams, PressureGains
from .loop import LoopOptions, auto_substeps, run_batch
from .metrics import response_metrics

__all__ = ["COLUMNS", "SweepProblem", "parse_range", "resolve_substeps", "run_chunk", "sweep", "linear_columns",
           "table_csv"]

#: table columns: (key, header with unit)
COLUMNS = (("kp", "kp [Pa/rad]"), ("ki", "ki [Pa/(rad.s)]"), ("stable", "stable"),
           ("ise_rad2_s", "ise [rad2.s]"), ("overshoot_deg", "overshoot [deg]"),
           ("peak_dp_mpa", "peak_dp [MPa]"), ("recovery_time_s", "recovery_time [s]"),
           ("max_angle_deviation_deg", "max_angle_deviation [deg]"),
           ("final_angle_error_deg", "final_angle_error [deg]"),
           ("min_friction_margin_n", "min_friction_margin [N]"), ("slip_mm", "slip [mm]"),
           ("pressure_limit_hit", "pressure_limit_hit"),
           ("lin_phase_margin_deg", "lin_phase_margin [deg]"), ("lin_gain_margin_db", "lin_gain_margin [dB]"),
           ("lin_max_pole_radius", "lin_max_pole_radius [1]"))


@dataclass(frozen=True)
class SweepProblem:
    """One closed-loop scenario to sweep (SI; picklable)."""

    fidelity: Fidelity
    params: PlantParams
    schedule: dict                 # InputSchedule spec with theta_ref [rad] and F_d/F_h [N]
    theta_start: float             # steady state the run starts from [rad]
    t0: float                      # metrics from here [s] (disturbance start / step time)
    t_end: float                   # horizon [s]
    pressure: PressureGains = field(default_factory=PressureGains)
    limits: ControllerParams = field(default_factory=ControllerParams)
    anti_windup: str = "conditional"
    substeps: int | None = None
    label: str = ""
    structure: str = "pressure"    # the control law's structure (control_law.STRUCTURES)
    system: object = None          # another assembly.System than the built-in gripper (a circuit file's)


def parse_range(text: str, name: str) -> np.ndarray:
    """``A:B:N`` → N values from A to B (log-spaced when both are > 0 and B/A ≥ 10, else linear);
    a single number is a one-point range. Negative gains are an error."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            vals = np.array([float(parts[0])])
        elif len(parts) == 3:
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1:
                raise ValueError
            if a > 0 and b > 0 and b / a >= 10:
                vals = np.logspace(math.log10(a), math.log10(b), n)
            else:
                vals = np.linspace(a, b, n)
        else:
            raise ValueError
    except ValueError:
        raise InputError(f"--{name} '{text}' must be A:B:N (from, to, count) or one number") from None
    if np.any(vals < 0) or not np.all(np.isfinite(vals)):
        raise InputError(f"--{name} '{text}': gains must be finite and >= 0")
    return vals


# ---------------------------------------------------------------------------------------------
_MODELS: dict = {}


def _setup(problem: SweepProblem):
    key = (problem.fidelity, problem.params, problem.system)
    model = _MODELS.get(key)
    if model is None:
        model = PlantModel(problem.fidelity, problem.params, system=problem.system)
        _MODELS.clear()
        _MODELS[key] = model
    ctrl = Controller(model, AngleGains(), problem.pressure, problem.limits, anti_windup=problem.anti_windup,
                      structure=problem.structure)
    x0, u0 = model.operating_point(problem.theta_start)
    xc0 = ctrl.steady_state(x0, u0, problem.theta_start)
    return model, ctrl, x0, u0, xc0


def resolve_substeps(problem: SweepProblem) -> SweepProblem:
    """Fix the RK4 substep count in the problem (so that every worker integrates alike)."""
    if problem.substeps is not None:
        return problem
    model, ctrl, x0, u0, xc0 = _setup(problem)
    import dataclasses

    return dataclasses.replace(problem, substeps=auto_substeps(model, x0, u0, ctrl.dt))


def run_chunk(problem: SweepProblem, gains: list) -> list[dict]:
    """Simulate one chunk of ``[(kp, ki), ...]`` (one CasADi map call); returns its rows."""
    model, ctrl, x0, u0, xc0 = _setup(problem)
    runs = run_batch(model, ctrl, x0, xc0, problem.schedule, problem.t_end, gains,
                     LoopOptions(engine="fixed", substeps=problem.substeps))
    rows = []
    for (kp, ki), r in zip(gains, runs):
        m = response_metrics(r["t"], r["theta"], r["theta_ref"], r["dp"], r["P_unsat"], r["slip_margin"],
                             problem.t0, ctrl.params.p_limit, slip_distance=r.get("slip_distance"))
        if not r["finite"] or not r["in_domain"]:
            m["stable"] = False
        rows.append({"kp": float(kp), "ki": float(ki), **m})
    return rows


def sweep(problem: SweepProblem, kp_values, ki_values, workers: int | None = None, dask_address=None,
          chunk_size: int | None = None, progress: bool = True, stream=None,
          result_file: str | None = None) -> tuple[list[dict], dict]:
    """Run the grid ``kp_values × ki_values``.

    Parameters
    ----------
    workers : int or None
        Local worker processes (default: all cores); 1 runs serially in this process.
    dask_address : str, Client or LocalCluster, optional
        Run on a Dask cluster instead (``tcp://127.0.0.1:8786``, or a ``distributed`` object).
    chunk_size : int, optional
        Gain pairs per task (default: :func:`hydrogrip.controllers.batch.default_chunk_size`).
    result_file : str, optional
        Resumable result file of :func:`hydrogrip.controllers.batch.run_study`.

    Returns
    -------
    rows, info
        Rows in grid order; ``info`` has ``backend``, ``workers``, ``tasks``, ``wall_s``.
    """
    from hydrogrip.dynamics.quantities import QUANTITIES as Q  # the one declaration of ranges

    kp_values = np.atleast_1d(Q["kp"].check_array(kp_values, "sweep: kp_values"))
    ki_values = np.atleast_1d(Q["ki"].check_array(ki_values, "sweep: ki_values"))
    if workers is not None:
        workers = int(Q["workers"].check(workers, "sweep: workers"))
    if chunk_size is not None:
        chunk_size = int(Q["chunk"].check(chunk_size, "sweep: chunk_size"))
    pairs = [(float(kp), float(ki)) for kp in kp_values for ki in ki_values]
    if not pairs:
        raise InputError("empty gain grid")
    if dask_address is not None:
        from .batch import require_dask

        require_dask("sweep on a Dask cluster")   # before any work
    problem = resolve_substeps(problem)
    t0 = time.perf_counter()
    rows, binfo = run_study(run_chunk, problem, [list(pr) for pr in pairs], workers=workers,
                            dask_address=dask_address, chunk_size=chunk_size, progress=progress,
                            result_file=result_file, label="sweep", stream=stream, prepare=_setup)
    linear_columns(problem, rows)
    info = {"backend": binfo["backend"], "workers": binfo["workers"], "tasks": binfo["chunks"],
            "pairs": len(pairs), "substeps": problem.substeps, "wall_s": time.perf_counter() - t0}
    return rows, info


def linear_columns(problem: SweepProblem, rows: list[dict]) -> None:
    """Add the linear prediction at the final reference (nominal plant) to each row, in place:
    ``lin_phase_margin_deg``, ``lin_gain_margin_db`` of the angle loop and ``lin_max_pole_radius`` of
    the discrete closed loop (< 1: stable). Computed once in the calling process (identical for every
    backend)."""
    from .linearize import signal_name
    from .tuning import RobustSet, closed_loop_radius, margins_from_response, pi_response, plant_points

    model, ctrl, _, _, _ = _setup(problem)
    spec = problem.schedule["theta_ref"]
    th = float(spec if isinstance(spec, (int, float)) else spec[-1][1])
    f = np.logspace(-3, math.log10(0.999 / (2 * ctrl.dt)), 600)
    mass = float(model.params.object.m)
    pts, _ = plant_points(model, ctrl, RobustSet.nominal_only(math.degrees(th), mass), f)
    if not pts:
        for r in rows:
            r.update(lin_phase_margin_deg=float("nan"), lin_gain_margin_db=float("nan"),
                     lin_max_pole_radius=float("nan"))
        return
    pt = pts[0]
    kpp, kip = ctrl.pressure.kp, ctrl.pressure.ki
    Gth = pt.angle_plant(kpp, kip)
    L = np.array([pi_response(f, ctrl.dt, r["kp"], r["ki"] / r["kp"] if r["kp"] > 0 else 0.0) * Gth
                  if r["kp"] > 0 else (ctrl.dt * r["ki"] / (np.exp(2j * np.pi * f * ctrl.dt) - 1.0)) * Gth
                  for r in rows])
    pm, gm, _ = margins_from_response(L, f)
    act = signal_name(model.actuator)
    for j, r in enumerate(rows):
        r["lin_phase_margin_deg"] = float(pm[j])
        r["lin_gain_margin_db"] = float(gm[j])
        r["lin_max_pole_radius"] = closed_loop_radius(pt, act, ctrl.dt, r["kp"], r["ki"], kpp, kip)


def table_csv(rows: list[dict]) -> str:
    """The sweep table as CSV text (headers with units; numbers to 10 significant digits)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([h for _, h in COLUMNS])
    for r in rows:
        out = []
        for k, _ in COLUMNS:
            v = r.get(k, float("nan"))  # slip_mm: only with the ball as a body
            out.append(str(bool(v)).lower() if isinstance(v, (bool, np.bool_)) else f"{float(v):.10g}")
        w.writerow(out)
    return buf.getvalue()
