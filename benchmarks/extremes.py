"""Extremes matrix: every case × solver is PASSED, FAILED (clear error) or SILENT (wrong result, no error).

Declared cases (CASES below; "disturbance" cases here are the OPEN-LOOP push stand-in — payload-hold + F_d pulse —
because the matrix tests the plant's solvers): bulk modulus 1e7…2e9 Pa (constant-bulk) and entrained air 0…2 % (air rung),
dead volume oil.V_line 0.1…100 cm³, payload up to and past slip, θ near 0 and near the reservoir's limit,
current limit saturating, low/high reservoir fill (the membrane p_m(V); see the note on its "peak"),
horizons up to 600 s, discrete co-simulation steps 1e-6…0.1 s (``Stepper``, and the plant FMU through fmpy), and the
fixed-step honouring check (a fixed-step run must not depend on dt_out; regression check for SF-1, found
by this matrix and fixed in simulate.py by 02b4f04).

A fourth outcome, HANG, is recorded when a case's setup never returns (checked in a forked child with a
60 s limit; a hang inside CasADi's C code cannot be interrupted from Python).

The object body (``object=body``) adds open-loop cases (scipy skipped: the numpy RHS has no body) and a
closed-loop section: the ``fixed`` engine with error control on the body scenes against the CVODES stepper.

Judging: a reference per case (hydrogrip cvodes at rtol 1e-10, checked against scipy Radau on the numpy RHS
a different integrator; the Radau-on-numpy cross-check is done in work_precision.py); each solver's run is PASSED if its err (max of the relative max-abs errors
of θ and Δp, see common.errors) is within the solver's bound, FAILED if it raised a clear HydrogripError
(SolverError / InputError) — or, for scipy, returned a failure status — and SILENT otherwise (a result
outside its bound, or non-finite, without an error). If the reference itself fails with a clear error (e.g.
the reservoir runs empty), any solver that returns a result without error is SILENT.

Only hydrogrip solvers count in ``silent_failures``; scipy-on-numpy is listed for information.
Writes results/extremes.csv and results/extremes.md.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, errors, log, make_case, run_hydrogrip, run_scipy  # noqa: E402

from hydrogrip.dynamics.errors import HydrogripError  # noqa: E402
from hydrogrip.dynamics.plant import PlantParams  # noqa: E402
from hydrogrip.dynamics.simulate import SimOptions, Stepper  # noqa: E402

#: solver → (tolerance or step, error bound on err)
SOLVERS = {
    "hydrogrip/cvodes": (1e-6, 1e-3),
    "hydrogrip/idas": (1e-6, 1e-3),
    "hydrogrip/rk": (1e-4, 1e-3),
    "hydrogrip/collocation": (1e-3, 1e-2),
    "scipy/BDF": (1e-6, 1e-3),
}


@dataclass
class X:
    name: str
    scene: str
    rung: str
    overrides: dict
    args: dict
    t_end: float | None = None
    dt_out: float | None = None
    skip: tuple = ()
    tiny: bool = False
    quick: bool = True
    fid: dict | None = None     # component-level overrides (object=body …)


CASES = [
    X("bulk beta=1e7 Pa", "free-bending", "standard", {"oil.beta": 1e7}, {}, 3.0, quick=True, tiny=True),
    X("bulk beta=1e8 Pa", "free-bending", "standard", {"oil.beta": 1e8}, {}, 3.0),
    X("bulk beta=2e9 Pa", "free-bending", "standard", {"oil.beta": 2e9}, {}, 3.0),
    X("air alpha0=0", "free-bending", "full", {"oil.alpha0": 0.0}, {}, 2.0),
    X("air alpha0=2%", "free-bending", "full", {"oil.alpha0": 0.02}, {}, 2.0),
    X("dead volume 0.1 cm3", "free-bending", "standard", {"oil.V_line": 0.1e-6, "oil.V_port": 0.0}, {}, 3.0),
    X("dead volume 100 cm3", "free-bending", "standard", {"oil.V_line": 100e-6}, {}, 3.0),
    X("payload 10 kg + push (open loop)", "disturbance", "standard", {"object.m": 10.0}, {}, 3.0),
    X("payload 25 kg (near slip)", "disturbance", "standard", {"object.m": 25.0}, {}, 3.0),
    X("payload 60 kg (past slip)", "disturbance", "standard", {"object.m": 60.0}, {}, 3.0),
    X("theta near 0 (0.05 A)", "free-bending", "standard", {}, {"current": 0.05}, 3.0, tiny=True),
    X("theta near max (1.9 A)", "free-bending", "standard", {}, {"current": 1.9}, 5.0),
    X("reservoir runs empty (3 A)", "free-bending", "standard", {}, {"current": 3.0}, 5.0),
    X("current limit saturating (50 A cmd)", "free-bending", "minimal", {}, {"current": 50.0}, 2.0),
    X("current limit saturating, i_max=1 A", "free-bending", "standard", {"motor.i_max": 1.0}, {"current": 5.0}, 3.0),
    X("current limit saturating (50 A cmd), standard", "free-bending", "standard", {}, {"current": 50.0}, 2.0),
    X("membrane low fill V0=5 cm3 (lambda<1 side)", "free-bending", "standard", {"gripper.V0": 5e-6}, {"current": 0.6}, 3.0),
    X("membrane high fill V0=60 cm3", "free-bending", "standard", {"gripper.V0": 60e-6}, {"current": 1.2}, 3.0),
    X("horizon 600 s minimal", "free-bending", "minimal", {}, {}, 600.0, 0.5, skip=("hydrogrip/rk", "hydrogrip/collocation"),
      quick=False),
    X("horizon 600 s standard", "free-bending", "standard", {}, {}, 600.0, 0.5, skip=("hydrogrip/rk", "hydrogrip/collocation"),
      quick=False),
    X("horizon 120 s push (open loop) standard", "disturbance", "standard", {}, {}, 120.0, 0.1,
      skip=("hydrogrip/rk", "hydrogrip/collocation")),
    # the object as a body (no numpy RHS for it: scipy skipped; judged against the cvodes/idas references)
    X("body: 2 kg + 20 N push (open loop)", "disturbance", "standard", {}, {}, 3.0, fid={"object": "body"},
      skip=("scipy/BDF",)),
    X("body: 10 kg + 20 N push (open loop)", "disturbance", "standard", {"object.m": 10.0}, {}, 3.0,
      fid={"object": "body"}, skip=("scipy/BDF",)),
    X("body: 2 kg, 400 N push drops it (open loop)", "disturbance", "standard", {}, {"push": 400.0}, 2.0,
      fid={"object": "body"}, skip=("scipy/BDF",)),
    X("body: n fingers + air, 2 kg + push (open loop)", "disturbance", "full", {}, {}, 3.0, fid={"object": "body"},
      skip=("scipy/BDF",)),
    X("body: eps_n = 1e-7 m, z_s = 1e-6 m (stiff)", "disturbance", "standard", {"ball.eps_n": 1e-7, "ball.z_s": 1e-6},
      {}, 3.0, fid={"object": "body"}, skip=("scipy/BDF",)),
]

#: closed-loop body scenes: the fixed engine with error control (automatic substeps) against the CVODES stepper
CLOSED_LOOP = [("disturbance", {"object": "body"}, {}, 5.0), ("grasp", None, {}, 4.0),
               ("drop-test", None, {"push_max": 300.0}, 8.0)]

COSIM_STEPS = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1]
#: --quick: shorter windows for the small steps, still across the push at 0.5 s and ending on the 10 ms grid
COSIM_WINDOWS_QUICK = {1e-6: (0.499, 0.51), 1e-5: (0.49, 0.51), 1e-4: (0.49, 0.69)}
HANG_S = 60.0
HANG_S_QUICK = 30.0   # --quick: a normal setup returns in ~1 s; 30 s still separates a hang from a slow setup


def _setup_returns(xc, params, limit=HANG_S) -> bool:
    """Build the case's initial state in a forked child first: a setup that never returns (a hang in C code,
    where no Python signal can interrupt it) is recorded as HANG instead of stalling the matrix."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    p = ctx.Process(target=make_case, args=(xc.scene, xc.rung),
                    kwargs=dict(params=params, t_end=xc.t_end, dt_out=xc.dt_out, open_loop=True, overrides=xc.fid,
                                **xc.args))
    p.start()
    p.join(limit)
    if p.is_alive():
        p.kill()
        p.join()
        return False
    return True


def _classify(run, ref, ref_err, bound):
    if not run.ok:
        return "FAILED", run.error, float("nan")
    if ref_err:
        return "SILENT", f"returned a result but the reference failed clearly: {ref_err}", float("nan")
    e = errors(run, ref)
    if not math.isfinite(e["err"]):
        return "SILENT", "non-finite result without an error", e["err"]
    if e["err"] > bound:
        return "SILENT", f"err {e['err']:.3g} > bound {bound:g}", e["err"]
    return "PASSED", "", e["err"]


def _ref(case):
    ref = run_hydrogrip(case, "cvodes", 1e-10, repeats=1, atol_factor=1.0)
    if ref.ok:
        chk = run_hydrogrip(case, "idas", 1e-10, repeats=1, atol_factor=1.0)
        if chk.ok:
            e = errors(chk, ref)["err"]
            assert e < 1e-6, f"{case.name}: cvodes and idas references disagree (err {e:.3g})"
        return ref, ""
    return ref, ref.error


def run_cases(mode="quick"):
    rows = []
    for xc in CASES:
        if (mode == "tiny" and not xc.tiny) or (mode == "quick" and not xc.quick):
            continue
        params = PlantParams().with_overrides(xc.overrides) if xc.overrides else PlantParams()
        limit = HANG_S_QUICK if mode == "quick" else HANG_S
        t0 = time.perf_counter()
        if not _setup_returns(xc, params, limit):
            rows.append(dict(case=xc.name, solver="(setup: scene initial state)", status="HANG", err="",
                             detail=f"make_case did not return within {limit:g} s (PlantModel.rest_state → "
                                    "operating_point Newton never returns when the holding current exceeds "
                                    "motor.i_max; bug reported to the dynamics owner)"))
            log(f"[extremes] {xc.name}: setup HANG")
            continue
        try:
            case = make_case(xc.scene, xc.rung, params=params, t_end=xc.t_end, dt_out=xc.dt_out, open_loop=True,
                             overrides=xc.fid, **xc.args)
        except HydrogripError as e:
            rows.append(dict(case=xc.name, solver="(setup)", status="FAILED", err="", detail=f"{type(e).__name__}: {e}"))
            continue
        log(f"[extremes] {xc.name}")
        ref, ref_err = _ref(case)
        solvers = ["hydrogrip/cvodes", "scipy/BDF"] if mode == "tiny" else list(SOLVERS)
        if mode == "quick":  # collocation costs ~14 s per case at h = 1 ms (CasADi VM): full mode only
            solvers.remove("hydrogrip/collocation")
        for s in solvers:
            if s in xc.skip:
                why = "no numpy RHS for the object body" if xc.fid and s.startswith("scipy") else "cost (long horizon)"
                rows.append(dict(case=xc.name, solver=s, status="SKIPPED", err="", detail=why))
                continue
            tol, bound = SOLVERS[s]
            if s.startswith("hydrogrip"):
                solver = s.split("/")[1]
                r = run_hydrogrip(case, solver, tol, repeats=1)
            else:
                r = run_scipy(case, "BDF", tol, repeats=1)
            st, det, e = _classify(r, ref, ref_err, bound)
            rows.append(dict(case=xc.name, solver=s, status=st, err=e, detail=det[:200]))
        log(f"[extremes] {xc.name}: {time.perf_counter() - t0:.1f} s")
    for name, fn in (("closed-loop error control", closed_loop_error_control),
                     ("fixed-step check", fixed_step_check), ("Stepper co-sim steps", cosim_steps),
                     ("FMU co-sim steps", fmu_cosim_steps)):
        if mode == "tiny" and fn is fmu_cosim_steps:
            continue
        t0 = time.perf_counter()
        rows += fn(mode)
        log(f"[extremes] {name}: {time.perf_counter() - t0:.1f} s")
    return rows


def closed_loop_error_control(mode):
    """The closed loop's ``fixed`` engine with automatic substeps (error control by step doubling) on the body
    scenes, against the CVODES stepper at rtol 1e-9: PASSED if θ and Δp agree within 1e-3 (relative max-abs,
    as ``errors``), FAILED on a clear error, SILENT otherwise. The detail says what the error control did."""
    from hydrogrip import scenes
    from hydrogrip.controllers.loop import LoopOptions

    if mode == "tiny":
        return []
    rows = []
    for scene, fid, args, t_end in CLOSED_LOOP:
        name = f"closed loop {scene}" + (" (object=body)" if fid else "")
        try:
            ref = scenes.run(scene, overrides=fid, t_end=t_end,
                             options=LoopOptions(engine="stepper", sim=SimOptions(rtol=1e-9, atol=1e-11)), **args).result
        except HydrogripError as e:
            rows.append(dict(case=name, solver="(reference: stepper)", status="FAILED", err="", detail=str(e)[:200]))
            continue
        try:
            res = scenes.run(scene, overrides=fid, t_end=t_end, options=LoopOptions(), **args).result
        except HydrogripError as e:
            rows.append(dict(case=name, solver="hydrogrip/closed-loop fixed (auto)", status="FAILED", err="",
                             detail=f"{type(e).__name__}: {e}"[:200]))
            continue
        err = max(float(np.max(np.abs(res.output(k) - ref.output(k))) / max(float(np.max(np.abs(ref.output(k)))), 1e-300))
                  for k in ("theta", "dp"))
        st = res.stats
        what = (f"substeps {st.get('substeps_start')} -> {st.get('substeps')} (max {st.get('substeps_max')}; "
                f"{st.get('estimated_samples')} of {st.get('n_samples')} samples estimated) at "
                f"{[round(t, 3) for t, _ in st.get('substep_changes', [])]} s, error estimate max "
                f"{st.get('error_estimate_max', float('nan')):.2g} x tol")
        status = "PASSED" if np.isfinite(err) and err <= 1e-3 else "SILENT"
        rows.append(dict(case=name, solver="hydrogrip/closed-loop fixed (auto)", status=status, err=err, detail=what))
        log(f"[extremes] {name}: err {err:.3g}; {what}")
    return rows


def _with_dt(case, h):
    return _Grid(case, h)


class _Grid:
    def __init__(self, case, h):
        self._c, self.dt_out = case, h

    def __getattr__(self, k):
        return getattr(self._c, k)

    @property
    def grid(self):
        return self._c.grid


def fixed_step_check(mode):
    """A fixed-step run's result must not depend on the output grid (same requested step, same steps)."""
    rows = []
    combos = [("rk", "free-bending", "minimal", 1e-4)] if mode == "tiny" else [
        ("rk", "free-bending", "minimal", 1e-4), ("rk", "free-bending", "standard", 1e-4),
        ("collocation", "free-bending", "minimal", 1e-3)]
    for solver, scene, rung, h in combos:
        case = make_case(scene, rung, t_end=0.3 if mode == "tiny" else 1.0, dt_out=1e-2)
        a = run_hydrogrip(_with_dt(case, h), solver, h, repeats=1)    # dt_out = step
        b = run_hydrogrip(case, solver, h, repeats=1)                 # dt_out = 100 steps
        name = f"fixed step honoured: {solver} h={h:g} s, dt_out 1e-2 vs h ({scene}/{rung})"
        if not b.ok:
            # a clear error is still a failure of the requested configuration: the same request with
            # dt_out = h succeeds, so the error comes from the step not being honoured
            det = ("dt_out=h run succeeds, dt_out=1e-2 run raises: " + b.error[:120] +
                   " (the error is real but its cause is the step actually taken: (segment length)/ceil(dt_out/h))")
            rows.append(dict(case=name, solver=f"hydrogrip/{solver}", status="FAILED",
                             err="", detail=det))
            continue
        e = errors(b, a)
        st = "PASSED" if e["err"] <= 1e-9 else "SILENT"
        rows.append(dict(case=name, solver=f"hydrogrip/{solver}", status=st, err=e["err"],
                         detail="" if st == "PASSED" else
                         f"results differ by {e['err']:.3g}: with dt_out=1e-2 CasADi takes steps of "
                         "(segment length)/ceil(dt_out/h), not h (SF-1, fixed in 02b4f04)"))
    return rows


def cosim_steps(mode):
    """Discrete co-simulation steps (``Stepper``, ZOH) from 1e-6 to 0.1 s on the disturbance case: the state
    after the last communication interval must match the continuous reference. Steps < 1 ms run a window
    of at most 20 000 steps from t = 0.49 s (across the push at 0.5 s); the others the whole 3 s."""
    rows = []
    case = make_case("disturbance", "standard", t_end=3.0, open_loop=True)
    ref = run_hydrogrip(case, "cvodes", 1e-10, repeats=1)
    steps = [1e-2] if mode == "tiny" else COSIM_STEPS
    for dt in steps:
        t_start = 0.0 if dt >= 1e-3 else 0.49
        nsteps = min(int(round((case.t_end - t_start) / dt)), 20000)
        if mode == "quick" and dt in COSIM_WINDOWS_QUICK:   # ~1 ms per Stepper step: 63 000 steps were 60 s
            a, b = COSIM_WINDOWS_QUICK[dt]
            t_start, nsteps = a, int(round((b - a) / dt))
        t_end = t_start + nsteps * dt
        name = f"co-sim step {dt:g} s (Stepper, {nsteps} steps, t = {t_start:g} to {t_end:.4g} s)"
        try:
            x = _state_at(case, t_start)
            st = Stepper(case.model, dt, SimOptions(rtol=1e-9, atol=1e-11))
            for k in range(nsteps):
                t = t_start + k * dt
                x = st.step(x, case.sched.vector(case.model, t), t)
            y = case.model.outputs_at(x, case.sched.vector(case.model, t_end))
        except HydrogripError as ex:
            rows.append(dict(case=name, solver="hydrogrip/Stepper(cvodes)", status="FAILED", err="",
                             detail=f"{type(ex).__name__}: {ex}"[:200]))
            continue
        k = int(round(t_end / case.dt_out))
        assert abs(ref.t[k] - t_end) < 1e-9
        e = max(abs(y["theta"] - ref.theta[k]) / np.ptp(ref.theta), abs(y["dp"] - ref.dp[k]) / np.ptp(ref.dp))
        bound = 1e-5
        status = "PASSED" if e <= bound else "SILENT"
        rows.append(dict(case=name, solver="hydrogrip/Stepper(cvodes)", status=status, err=float(e),
                         detail="" if status == "PASSED" else f"err {e:.3g} > {bound:g}"))
    return rows


FMU_STEPS = [(0.1, 3.0), (1e-2, 3.0), (1e-3, 3.0), (1e-4, 1.0), (1e-5, 0.6), (1e-6, 0.52)]
#: --quick: the 1 µs step runs 30 000 steps on the same push moved to t = 0.01 s (the state before the push is
#: the hold rest state, so this is the same transient as 0.49…0.52 s), not 520 000 steps from t = 0 (40 s)
FMU_STEPS_QUICK = [(0.1, 3.0), (1e-2, 3.0), (1e-3, 3.0), (1e-4, 1.0), (1e-5, 0.6), (1e-6, 0.03)]


def fmu_cosim_steps(mode="full"):
    """The plant FMU (``hydrogrip.fmu``, FMI 2 co-simulation, its own Rosenbrock solver at rtol 1e-8) through
    fmpy at communication steps 1e-6…0.1 s on the open-loop push case (standard rung); horizons shortened for
    the small steps (≤ 520 000 steps) but always past the push start at 0.5 s. The state at the horizon must
    match the continuous reference within 1e-5 of the output ranges."""
    import tempfile

    from common import fmu_for
    rows = []
    case = make_case("disturbance", "standard", t_end=3.0, open_loop=True)
    ref = run_hydrogrip(case, "cvodes", 1e-10, repeats=1, atol_factor=1.0)
    path, _, why = fmu_for(case, tempfile.mkdtemp(prefix="hydrogrip_extremes_fmu_"))
    if path is None:
        return [dict(case="FMU co-simulation steps", solver="fmpy/CS", status="SKIPPED", err="", detail=why[:200])]
    from hydrogrip.fmu.check import run_fmu as _run
    starts = {n: float(v) for n, v in zip(case.model.state_names, case.x0)}
    early = None   # the push moved to t = 0.01 s (quick, 1 µs step only); judged on the 3 s case's output ranges
    for h, T in (FMU_STEPS_QUICK if mode == "quick" else FMU_STEPS):
        c, r = case, ref
        if T < 0.5:
            if early is None:
                ce = make_case("disturbance", "standard", t_end=0.1, open_loop=True, start=0.01)
                assert np.allclose(ce.x0, case.x0)
                early = (ce, run_hydrogrip(ce, "cvodes", 1e-10, repeats=1, atol_factor=1.0))
            c, r = early
        name = (f"FMU co-sim step {h:g} s (fmpy CS, to t = {T:g} s, {int(round(T / h))} steps"
                + (", push at 0.01 s)" if c is not case else ")"))
        try:
            res, wall = _run(path, "CoSimulation", case.model.input_names, c.sched, T, ["theta", "dp"], starts,
                             rtol=1e-8, step=h, output_interval=h)
        except Exception as ex:  # noqa: BLE001 - fmpy raises plain exceptions with the FMU's status
            rows.append(dict(case=name, solver="fmpy/CS (hydrogrip FMU)", status="FAILED", err="",
                             detail=f"{type(ex).__name__}: {ex}"[:200]))
            continue
        k = int(round(T / case.dt_out))
        th, dp = float(res["theta"][-1]), float(res["dp"][-1])
        if not (np.isfinite(th) and np.isfinite(dp)):
            rows.append(dict(case=name, solver="fmpy/CS (hydrogrip FMU)", status="SILENT", err=float("nan"),
                             detail="non-finite outputs without an error"))
            continue
        e = max(abs(th - r.theta[k]) / np.ptp(ref.theta), abs(dp - r.dp[k]) / np.ptp(ref.dp))
        st = "PASSED" if e <= 1e-5 else "SILENT"
        rows.append(dict(case=name, solver="fmpy/CS (hydrogrip FMU)", status=st, err=float(e),
                         detail=f"{wall:.3g} s wall" if st == "PASSED" else f"err {e:.3g} > 1e-5"))
    return rows


def _divides(dt, times):
    return all(abs(t / dt - round(t / dt)) < 1e-6 for t in times)


def _state_at(case, t):
    from hydrogrip.dynamics.simulate import simulate
    if t <= 0:
        return case.x0.copy()
    r = simulate(case.model, case.x0, case.sched, t, SimOptions(rtol=1e-10, atol=1e-12, dt_out=t / 10))
    return r.x[-1]


def summarize(rows):
    hg = [r for r in rows if r["solver"].startswith("hydrogrip") or "hydrogrip FMU" in r["solver"]]
    return dict(cases=len({r["case"] for r in rows}), runs=len(rows),
                passed=sum(r["status"] == "PASSED" for r in rows),
                failed_clear=sum(r["status"] == "FAILED" for r in rows),
                silent_failures=sum(r["status"] == "SILENT" for r in hg),
                hangs=sum(r["status"] == "HANG" for r in rows),
                baseline_silent=sum(r["status"] == "SILENT" for r in rows if not r["solver"].startswith("hydrogrip")))


def write(rows, mode, outdir=None):
    outdir = Path(outdir or RESULTS)
    outdir.mkdir(parents=True, exist_ok=True)
    suffix = "_tiny" if mode == "tiny" else ""
    with open(outdir / f"extremes{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["case", "solver", "status", "err", "detail"])
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in r.items()})
    if mode == "tiny":
        return
    s = summarize(rows)
    lines = [f"# Extremes matrix ({mode})", "",
             f"{s['cases']} cases, {s['runs']} runs: {s['passed']} passed, {s['failed_clear']} failed with a clear error, "
             f"{s['hangs']} HANG (no result, no error: a bug), "
             f"**{s['silent_failures']} silent failures (hydrogrip)**, {s['baseline_silent']} silent (scipy baseline, "
             "informational).", "", "| case | solver | status | err | detail |", "|---|---|---|---|---|"]
    for r in rows:
        e = f"{r['err']:.2g}" if isinstance(r["err"], float) and math.isfinite(r["err"]) else ""
        lines.append(f"| {r['case']} | {r['solver']} | {r['status']} | {e} | {r['detail']} |")
    (outdir / "extremes.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", nargs="?", default="quick", choices=("tiny", "quick", "full"),
                    help="case set: tiny (a smoke run, CSV only), quick (default) or full")
    args = ap.parse_args(argv)
    rows = run_cases(args.mode)
    write(rows, args.mode)
    log(summarize(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
