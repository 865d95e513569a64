"""Shared machinery of the solver benchmarks: cases, runners (hydrogrip, scipy, python-control, FMU) and errors.

A :class:`Case` is one open-loop simulation problem: a model (scene + fidelity rung + parameter
overrides), an initial state and a piecewise-constant input schedule, a horizon and an output grid.
Closed-loop scenes are benchmarked by *replaying* the input record of one closed-loop run open loop
(the plant integration is what is compared; the controller's sample-and-hold makes the record
piecewise constant, so the replay is exact).

Every runner returns a :class:`Run`: the trajectory of the two judged outputs θ [rad] and Δp [Pa] on
the case's output grid, setup and solve wall times (median of repeats), and RHS/Jacobian counts.
Errors are measured against a reference trajectory of the same case: max-abs and RMS (the L2 norm over
the grid divided by √N) of θ and Δp, and at the final time; the scalar ``err`` used for the diagrams is
the larger of the two max-abs errors, each relative to the output's range over the reference.
"""

from __future__ import annotations

import math
import statistics
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrogrip import scenes
from hydrogrip.dynamics.errors import HydrogripError
from hydrogrip.dynamics.plant import PlantModel, PlantParams
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, simulate, write_atomic

sys.path.insert(0, str(Path(__file__).resolve().parent))
from numpy_rhs import NumpyPlant  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


def write_rows(path, rows):
    """Rows (dicts with the same keys) as CSV; floats with 4 significant digits. Written atomically (a
    temporary file renamed over the target), so an interrupted run never leaves half a table."""
    import csv
    import io

    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in r.items()})
    write_text_atomic(path, buf.getvalue())


def write_text_atomic(path, text: str):
    """``text`` to ``path`` atomically (hydrogrip's own ``write_atomic``)."""
    write_atomic(path, lambda f: f.write(text))


def cold_start(model):
    """Forget every compiled or cached Function of ``model`` (integrators, JIT code, the closed loop's
    compiled pieces), so that the next run's set-up time is what a fresh process pays on a machine that has
    run hydrogrip before: the on-disk cache of compiled code (``simulate.compile_function``) stays, so the
    closed loop's set-up is code generation + loading (~0.06 s), not the first-ever gcc compile (~0.5 s,
    listed in the README)."""
    model.derived.clear()


def log(*a):
    print(*a, file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
@dataclass
class Case:
    """One open-loop problem: model, x0, inputs, horizon, output grid."""

    name: str
    scene: str
    rung: str
    model: PlantModel
    x0: np.ndarray
    sched: InputSchedule
    t_end: float
    dt_out: float
    params: PlantParams
    note: str = ""
    scene_args: dict = field(default_factory=dict)

    @property
    def grid(self) -> np.ndarray:
        n = int(round(self.t_end / self.dt_out))
        return np.linspace(0.0, self.t_end, n + 1)

    def segments(self):
        """[(t_a, t_b, u)] of constant input."""
        cuts = [0.0] + [b for b in self.sched.breakpoints() if 0.0 < b < self.t_end] + [self.t_end]
        return [(a, b, self.sched.vector(self.model, a)) for a, b in zip(cuts[:-1], cuts[1:])]

    @property
    def nominal(self) -> np.ndarray:
        return np.array([v.nominal for v in self.model.states])


def stand_in_disturbance(model: PlantModel, theta_hold=math.radians(50.0), push=20.0, start=0.5, duration=1.0):
    """OPEN-LOOP STAND-IN for the closed-loop ``disturbance`` scene: payload-hold at θ_hold with the holding
    current, plus a downward push F_d = ``push`` [N] on the object for ``duration`` s from ``start``."""
    x0, u0 = model.operating_point(theta_hold)
    i_hold = u0[model.index("u", model.actuator)]
    return x0, InputSchedule({model.actuator: i_hold,
                              "F_d": [(0.0, 0.0), (start, push), (start + duration, 0.0)]})


def replay_schedule(model: PlantModel, t: np.ndarray, u: np.ndarray, rel=1e-12) -> InputSchedule:
    """A piecewise-constant schedule reproducing a closed-loop input record: row ``u[k]`` is held over
    ``[t[k], t[k+1])`` (the controllers' ZOH convention). Changes smaller than ``rel`` × the input's range
    (rounding noise of the controller, ~1e-15 A) are merged so that only real changes restart the solvers."""
    spec = {}
    for j, nm in enumerate(model.input_names):
        col = u[:, j]
        tolj = rel * max(float(np.ptp(col)), float(np.max(np.abs(col))), 1e-300)
        pairs = [(float(t[0]), float(col[0]))]
        for k in range(1, len(t) - 1):
            if abs(col[k] - pairs[-1][1]) > tolj:
                pairs.append((float(t[k]), float(col[k])))
        spec[nm] = pairs
    return InputSchedule(spec)


_CLOSED_LOOP_CASES: dict = {}

#: the object level of the benchmark cases with an object. The scenes' default is the ball as a body; the
#: committed work-precision and extremes figures (results/summary.md, 2026-12-17 17:08) are on the
#: weight-contact object, because their independent baseline, the numpy RHS of ``numpy_rhs.py``, had no body
#: when they were run (it has one since; "body" measures the body, not run yet).
BENCH_OBJECT = "weight-contact"


def _with_object(sc, overrides):
    """``overrides`` with the benchmark's object level for a scene with an object (unless it names one)."""
    if sc.object == "none":
        return overrides
    if overrides is None:
        return {"object": BENCH_OBJECT}
    pairs = dict(overrides) if isinstance(overrides, dict) else scenes.parse_assignments(overrides, "overrides", "C=L")
    pairs.setdefault("object", BENCH_OBJECT)
    return pairs


def make_case(scene: str, rung: str, params: PlantParams | None = None, t_end=None, dt_out=None,
              overrides=None, open_loop=False, **scene_args) -> Case:
    """A benchmark case for a scene at a rung. ``disturbance`` uses the closed-loop scene (replayed) when
    it is registered and ``open_loop`` is False, else the open-loop stand-in (the case's ``note`` says which;
    the extremes matrix uses the stand-in: it tests the plant's solvers, not the controller)."""
    key = (rung, t_end, dt_out, tuple(sorted(scene_args.items()))) if params is None and overrides is None else None
    params = params or PlantParams()
    if scene == "disturbance":
        if "disturbance" in scenes.names() and not open_loop:
            if key in _CLOSED_LOOP_CASES:   # the recording run costs seconds; work-precision and profile share it
                return _CLOSED_LOOP_CASES[key]
            from hydrogrip.controllers.loop import LoopOptions
            sc = scenes.get("disturbance")
            model = scenes.build_model(sc, rung, _with_object(sc, overrides), params)
            # the input record of a tight closed-loop run (CVODES stepper at rtol 1e-10)
            opts = LoopOptions(engine="stepper", sim=SimOptions(rtol=1e-10, atol=1e-12))
            res = scenes.run(sc, model=model, options=opts, t_end=t_end, **scene_args).result
            sched = replay_schedule(model, res.t, res.u)
            horizon = float(res.t[-1])
            case = Case("disturbance", scene, rung, model, res.x[0].copy(), sched, horizon,
                        dt_out or 1e-2, params, note="closed-loop scene; plant replayed open loop on its input record",
                        scene_args=dict(scene_args))
            if key is not None:
                _CLOSED_LOOP_CASES[key] = case
            return case
        sc = scenes.get("payload-hold")
        model = scenes.build_model(sc, rung, _with_object(sc, overrides), params)
        x0, sched = stand_in_disturbance(model, **scene_args)
        return Case("disturbance", scene, rung, model, x0, sched, t_end or 3.0, dt_out or 1e-2, params,
                    note="open-loop stand-in: payload-hold + 20 N F_d pulse at 0.5-1.5 s")
    sc = scenes.get(scene)
    model = scenes.build_model(sc, rung, _with_object(sc, overrides), params)
    a = dict(sc.defaults, **scene_args)
    x0, sched = sc.setup(model, a)
    return Case(scene, scene, rung, model, x0, sched, t_end or sc.t_end, dt_out or 1e-2, params)


# ---------------------------------------------------------------------------------------------
@dataclass
class Run:
    method: str          # e.g. "hydrogrip/cvodes", "scipy/BDF", "control/BDF", "fmpy/cvode"
    tol: float           # rtol, or the fixed step [s]
    compiled: bool
    t: np.ndarray | None
    theta: np.ndarray | None
    dp: np.ndarray | None
    setup_s: float = float("nan")
    solve_s: float = float("nan")
    nfev: int = 0
    njev: int = 0
    nsteps: int = 0
    error: str = ""      # a clear failure (SolverError/InputError/...): type and message
    extra: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.error


def _median(xs):
    return float(statistics.median(xs))


def _enough(solves, budget_s):
    """Stop repeating once the solves so far took ``budget_s`` (None: always run all repeats). A run that
    takes seconds is timed once; the median of repeats matters for the millisecond runs."""
    return budget_s is not None and sum(solves) >= budget_s


def run_hydrogrip(case: Case, solver: str, tol: float, compiled=False, repeats=3, p=None, atol_factor=1e-2,
                  budget_s=None) -> Run:
    """hydrogrip's own ``simulate`` (variable-step: rtol = tol, atol = tol·atol_factor on scaled states;
    fixed-step: step = tol). ``budget_s``: stop repeating once the solves took that long (see _enough)."""
    if solver in ("cvodes", "idas"):
        opts = SimOptions(solver=solver, rtol=tol, atol=tol * atol_factor, dt_out=case.dt_out, compiled=compiled,
                          max_num_steps=1_000_000)
    else:
        opts = SimOptions(solver=solver, fixed_step=tol, dt_out=case.dt_out, compiled=compiled)
    setups, solves, res = [], [], None
    cold_start(case.model)
    try:
        for _ in range(repeats):
            res = simulate(case.model, case.x0, case.sched, case.t_end, opts, p=p)
            setups.append(res.stats["wall_setup_s"])
            solves.append(res.stats["wall_solve_s"])
            if _enough(solves, budget_s):
                break
    except HydrogripError as e:
        return Run(f"hydrogrip/{solver}", tol, compiled, None, None, None, error=f"{type(e).__name__}: {e}")
    th, dp = _on_grid(case, res.t, res.output("theta"), res.output("dp"))
    st = res.stats
    return Run(f"hydrogrip/{solver}", tol, compiled, case.grid, th, dp, setups[0], _median(solves),
               st["rhs"], st["jac"], st["steps"])


def run_closed_loop(case: Case, engine: str, tol, repeats=3, refine=None) -> Run:
    """The closed-loop ``disturbance`` scene run natively by hydrogrip (controller in the loop):
    ``engine="fixed"`` (the compiled RK4 loop with the error control off, ``tol`` = substeps per sample;
    ``refine = (m, K)``: m substeps over the K samples after each input change, ``LoopOptions.refine``, method
    ``hydrogrip/closed-loop-fixed+mxK``) or ``"stepper"`` (CVODES, rtol = tol). Judged against the replayed
    reference like every other run (the record came from a tight stepper run)."""
    from hydrogrip.controllers.loop import LoopOptions

    name = f"hydrogrip/closed-loop-{engine}" + (f"+{refine[0]}x{refine[1]}" if refine else "")
    if engine == "fixed":
        opts = LoopOptions(engine="fixed", substeps=int(tol), refine=tuple(refine) if refine else None)
    else:
        opts = LoopOptions(engine="stepper", sim=SimOptions(rtol=tol, atol=tol * 1e-2))
    setups, solves = [], []
    cold_start(case.model)
    try:
        for _ in range(repeats):
            res = scenes.run("disturbance", model=case.model, options=opts, t_end=case.t_end, **case.scene_args).result
            setups.append(res.stats["wall_setup_s"])
            solves.append(res.stats["wall_solve_s"])
    except HydrogripError as e:
        return Run(name, tol, engine == "fixed", None, None, None, error=f"{type(e).__name__}: {e}")
    # the loop's rows are the outputs with the input held before each sample (the left limit), as every
    # replay of the record reports them (it matters where Δp feeds through from the current: minimal rung)
    th, dp = _on_grid(case, res.t, res.output("theta"), res.output("dp"))
    st = res.stats
    return Run(name, tol, bool(st.get("compiled", False)), case.grid, th, dp,
               setups[0], _median(solves), int(st.get("rhs", 0)), int(st.get("jac", 0)), int(st.get("steps", 0)))


def _on_grid(case, t, *ys):
    """Values at the case grid (simulate's grid contains it, plus input breakpoints)."""
    g = case.grid
    idx = np.searchsorted(t, g - 1e-9)
    idx = np.minimum(idx, len(t) - 1)
    if np.max(np.abs(t[idx] - g)) > 1e-9:
        return tuple(np.interp(g, t, y) for y in ys)
    return tuple(np.asarray(y)[idx] for y in ys)


class _TooMuchWork(ArithmeticError):
    pass


def run_scipy(case: Case, method: str, rtol: float, repeats=3, atol_factor=1e-2, max_nfev=2_000_000,
              budget_s=None) -> Run:
    """scipy ``solve_ivp`` on the independent numpy RHS, restarted at every input breakpoint; atol = rtol/100
    times each state's nominal value (the same scaling as hydrogrip)."""
    from scipy.integrate import solve_ivp

    npl = NumpyPlant(case.model.fidelity, case.params)
    budget = {"left": max_nfev}

    def rhs(t, x, u):
        budget["left"] -= 1
        if budget["left"] < 0:
            raise _TooMuchWork(f"more than {max_nfev} RHS evaluations (too much work)")
        return npl.rhs(t, x, u)

    atol = rtol * atol_factor * case.nominal
    grid = case.grid
    solves = []
    out = None
    for _ in range(repeats):
        budget["left"] = max_nfev
        t0 = time.perf_counter()
        x = case.x0.copy()
        ts, xs, us = [grid[:1]], [x[None, :]], [case.sched.vector(case.model, 0.0)[None, :]]
        nfev = njev = 0
        for a, b, u in case.segments():
            te = grid[(grid > a + 1e-12) & (grid <= b + 1e-12)]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    sol = solve_ivp(rhs, (a, b), x, method=method, t_eval=te if te.size else None, args=(u,),
                                    rtol=rtol, atol=atol, dense_output=False)
                except (ValueError, ArithmeticError) as e:   # the plain RHS left its domain (e.g. V_r < 0)
                    return Run(f"scipy/{method}", rtol, False, None, None, None,
                               error=f"the numpy RHS raised {type(e).__name__}: {e} in [{a:g}, {b:g}] s")
            if sol.status != 0 or not np.all(np.isfinite(sol.y)):
                return Run(f"scipy/{method}", rtol, False, None, None, None,
                           error=f"solve_ivp failed at t = {sol.t[-1]:.6g} s: {sol.message}")
            nfev += sol.nfev
            njev += sol.njev
            x = sol.y[:, -1] if te.size == 0 or abs(te[-1] - b) > 1e-12 else sol.y[:, -1]
            if te.size:
                ts.append(sol.t)
                xs.append(sol.y.T)
                us.append(np.tile(u, (te.size, 1)))
        solves.append(time.perf_counter() - t0)
        out = (np.concatenate(ts), np.vstack(xs), np.vstack(us), nfev, njev)
        if _enough(solves, budget_s):
            break
    t, X, U, nfev, njev = out
    th, dp = npl.theta(X), npl.dp(X, U)
    th, dp = _on_grid(case, t, th, dp)
    return Run(f"scipy/{method}", rtol, False, grid, th, dp, 0.0, _median(solves), nfev, njev)


def run_control(case: Case, rtol: float, method="BDF", repeats=1) -> Run:
    """python-control ``nlsys`` of the same CasADi model (``model.ode`` as updfcn) and
    ``input_output_response`` with ``solve_ivp_method=method``, restarted at every input breakpoint."""
    import control

    m = case.model
    p = m.p_nominal
    ode, out = m.ode, m.out
    iy = [m.index("y", "theta"), m.index("y", "dp")]
    counter = {"n": 0}

    def upd(t, x, u, params):
        counter["n"] += 1
        return np.asarray(ode(x, u, p)).ravel()

    def outf(t, x, u, params):
        return np.asarray(out(x, u, p)).ravel()[iy]

    t0 = time.perf_counter()
    sys_ = control.nlsys(upd, outf, states=m.state_names, inputs=m.input_names, outputs=["theta", "dp"],
                         name="hydrogrip")
    setup = time.perf_counter() - t0
    grid = case.grid
    atol = rtol * 1e-2 * case.nominal
    solves = []
    for _ in range(repeats):
        counter["n"] = 0
        t0 = time.perf_counter()
        x = case.x0.copy()
        ts, ys = [grid[:1]], [np.asarray(out(x, case.sched.vector(m, 0.0), p)).ravel()[iy][None, :]]
        for a, b, u in case.segments():
            te = np.concatenate([[a], grid[(grid > a + 1e-12) & (grid < b - 1e-12)], [b]])
            U = np.tile(u[:, None], (1, te.size))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    r = control.input_output_response(sys_, te, U, x, return_states=True,
                                                      solve_ivp_method=method,
                                                      solve_ivp_kwargs=dict(rtol=rtol, atol=atol))
                except (RuntimeError, ValueError) as e:
                    return Run(f"control/{method}", rtol, False, None, None, None,
                               error=f"input_output_response failed in [{a:g}, {b:g}] s: {e}")
            xs = np.asarray(r.states)
            x = xs[:, -1]
            keep = (te > a + 1e-12) & np.isin(np.round(te, 9), np.round(grid, 9))
            ts.append(te[keep])
            ys.append(np.asarray(r.outputs).T[keep])
        solves.append(time.perf_counter() - t0)
    t, Y = np.concatenate(ts), np.vstack(ys)
    th, dp = _on_grid(case, t, Y[:, 0], Y[:, 1])
    return Run(f"control/{method}", rtol, False, grid, th, dp, setup, _median(solves), counter["n"], 0)


def fmu_for(case: Case, folder) -> tuple[Path | None, float, str]:
    """Export the case's plant as an FMI 2 FMU (ME + CS) with ``hydrogrip.fmu``; (path, export seconds, error)."""
    try:
        from hydrogrip.fmu.export import export_fmu
        from hydrogrip.fmu.spec import plant_spec
    except ImportError as e:
        return None, 0.0, f"hydrogrip.fmu not available: {e}"
    t0 = time.perf_counter()
    try:
        u0 = case.sched.vector(case.model, 0.0)
        path = export_fmu(plant_spec(case.model, case.x0, u0, stop_time=case.t_end),
                          Path(folder) / f"{case.name}_{case.rung}.fmu")
    except Exception as e:  # noqa: BLE001 - report any export failure as a missing baseline
        return None, 0.0, f"{type(e).__name__}: {e}"
    return path, time.perf_counter() - t0, ""


def run_fmu(case: Case, path, kind: str, tol: float, export_s: float, repeats=1) -> Run:
    """The FMU through fmpy: ``ModelExchange`` (fmpy's CVode, rtol = tol) or ``CoSimulation`` (the FMU's own
    Rosenbrock solver, internal rtol = tol, communication step 1 ms). Setup = the export (one-off)."""
    from hydrogrip.fmu.check import run_fmu as _run

    starts = {n: float(v) for n, v in zip(case.model.state_names, case.x0)}
    walls = []
    try:
        for _ in range(repeats):
            if kind == "ModelExchange":
                res, wall = _run(path, kind, case.model.input_names, case.sched, case.t_end, ["theta", "dp"], starts,
                                 rtol=tol, output_interval=case.dt_out)
            else:
                res, wall = _run(path, kind, case.model.input_names, case.sched, case.t_end, ["theta", "dp"], starts,
                                 rtol=tol, step=1e-3, output_interval=case.dt_out)
            walls.append(wall)
    except Exception as e:  # noqa: BLE001 - fmpy raises plain exceptions on solver failure
        return Run(f"fmpy/{'ME-CVode' if kind == 'ModelExchange' else 'CS'}", tol, True, None, None, None,
                   error=f"{type(e).__name__}: {e}"[:300])
    t = np.asarray(res["time"])
    # fmpy repeats event times (before and after the event); keep the first, the left limit that the
    # reference (simulate) reports at an input change
    keep = np.r_[True, np.diff(t) > 0]
    th, dp = np.asarray(res["theta"])[keep], np.asarray(res["dp"])[keep]
    th, dp = _on_grid(case, t[keep], th, dp)
    return Run(f"fmpy/{'ME-CVode' if kind == 'ModelExchange' else 'CS'}", tol, True, case.grid, th, dp,
               export_s, _median(walls))


# ---------------------------------------------------------------------------------------------
def errors(run: Run, ref: Run) -> dict:
    """max-abs, RMS and final-time errors of θ [rad] and Δp [Pa] vs the reference; ``err`` = the larger
    max-abs error relative to each output's range over the reference (dimensionless)."""
    if not run.ok:
        return {}
    d_th, d_dp = run.theta - ref.theta, run.dp - ref.dp
    s_th = max(np.ptp(ref.theta), 1e-3 * max(np.max(np.abs(ref.theta)), 1e-12))
    s_dp = max(np.ptp(ref.dp), 1e-3 * max(np.max(np.abs(ref.dp)), 1.0))
    e = dict(theta_max=float(np.max(np.abs(d_th))), theta_rms=float(np.sqrt(np.mean(d_th ** 2))),
             theta_final=float(abs(d_th[-1])), dp_max=float(np.max(np.abs(d_dp))),
             dp_rms=float(np.sqrt(np.mean(d_dp ** 2))), dp_final=float(abs(d_dp[-1])))
    finite = np.all(np.isfinite(run.theta)) and np.all(np.isfinite(run.dp))
    e["err"] = float(max(e["theta_max"] / s_th, e["dp_max"] / s_dp)) if finite else float("inf")
    return e


def reference(case: Case, tol=1e-12, check=1e-7, against="radau") -> tuple[Run, dict]:
    """Reference = hydrogrip cvodes at ``tol``, checked against a *different* method: scipy Radau at ``tol``
    on the numpy RHS (different method and code; ``against="radau"``) or hydrogrip idas (``"idas"``, a
    different integrator on the same model, much cheaper). Raises AssertionError if they disagree by more
    than ``check`` (relative err). The agreement itself is reported (``work_precision_refs.csv``): where it
    is above 1e-9 the finest error levels of that case are resolved only to it (disturbance/minimal in
    --full: 1.2e-8, the quasi-static rung's Δp against Radau)."""
    # atol = tol on nominal-scaled states (not tol/100): at 1e-12 a tighter atol only chases rounding noise
    # (a rest state then costs CVODES ~80 000 RHS calls)
    ref = run_hydrogrip(case, "cvodes", tol, repeats=1, atol_factor=1.0)
    if not ref.ok:
        raise AssertionError(f"reference run failed for {case.name}/{case.rung}: {ref.error}")
    other = run_scipy(case, "Radau", tol, repeats=1, atol_factor=1.0) if against == "radau" else \
        run_hydrogrip(case, "idas", tol, repeats=1, atol_factor=1.0)
    if not other.ok:
        raise AssertionError(f"Radau reference check failed for {case.name}/{case.rung}: {other.error}")
    agree = dict(errors(other, ref), against=other.method)
    assert agree["err"] <= check, f"references disagree for {case.name}/{case.rung}: {agree}"
    return ref, agree
