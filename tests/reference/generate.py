"""Generate the reference trajectories in this folder. Run by hand:

    python tests/reference/generate.py            # every case
    python tests/reference/generate.py free-bending_standard   # one case (file stem)

Open-loop cases: a DIFFERENT method than hydrogrip's native CVODES on the CasADi model — scipy
``solve_ivp(method="Radau", rtol=1e-12)`` on the independent plain-numpy right-hand side of
``benchmarks/numpy_rhs.py`` (imported by path), absolute tolerance 1e-12 × each state's nominal value.
Same initial state as the scene (``model.rest_state`` / ``model.operating_point``) and the same
piecewise-constant inputs, integrated segment by segment between the input breakpoints (the solver
restarts at each breakpoint, so no step straddles a jump). The output at a breakpoint is the left
limit (the input of the segment that ends there), as in :func:`hydrogrip.dynamics.simulate.simulate`.

Closed-loop case ``disturbance_standard``: the scene run with the ``stepper`` engine (CVODES per
controller sample, rtol = atol = 1e-10 on scaled states) — a different engine from the scene's default
fixed-step RK4 ``fixed`` engine that the test checks against it. Kept every 20th sample (50 Hz).

Columns (SI, units in the header): ``t [s]``, ``theta [rad]`` (mean finger bend), ``dp [Pa]``,
``omega [rad/s]`` (pump/motor shaft), ``p_high [Pa]``, ``p_low [Pa]`` (+ ``i_cmd [A]`` and
``F_d [N]`` for the closed loop / payload pulse).
"""

from __future__ import annotations

import datetime as _dt
import importlib.util
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from hydrogrip import scenes
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def _numpy_plant_class():
    """``NumpyPlant`` of benchmarks/numpy_rhs.py, imported by path (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location("_hydrogrip_numpy_rhs", ROOT / "benchmarks" / "numpy_rhs.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod.NumpyPlant


NumpyPlant = _numpy_plant_class()

RTOL = 1e-12
ATOL_SCALED = 1e-12          # × state nominal
DT = 0.01                    # output grid [s] (301 rows over 3 s)
T_END = 3.0
#: payload-hold: a downward push on the object of F_PULSE from T_PULSE[0] to T_PULSE[1]
F_PULSE = 10.0
T_PULSE = (0.5, 1.5)

#: open-loop cases: file stem -> (scene, rung)
OPEN_LOOP = {
    "free-bending_minimal": ("free-bending", "minimal"),
    "free-bending_standard": ("free-bending", "standard"),
    "free-bending_full": ("free-bending", "full"),
    "pressure-step_standard": ("pressure-step", "standard"),
    "payload-hold_standard": ("payload-hold", "standard"),
}
CLOSED_LOOP = {"disturbance_standard": ("disturbance", "standard")}
#: the closed-loop reference runs the paper's 2-DOF law over the pressure loop (the law it was generated with;
#: the scene's default structure is load-ff since issue 13, docs/control.md), with the pressure-loop gains it was
#: generated with (the scenes' default pressure gains changed with issue 26)
CL_ARGS = {"load_ff": 0.0, "k_speed": 0.0, "kp": 1.57e6, "ki": 2.21e5, "kp_p": 1.32e-6, "ki_p": 1.62e-7}
CL_T_END = 5.0
CL_EVERY = 20
CL_RTOL = 1e-10

#: the object level of the cases with an object: the weight-contact wall, which the independent numpy RHS
#: implements (the scenes' default is now the ball as a body; the references test the plant and its
#: integrators, not the object level)
OBJECT = {"object": "weight-contact"}

COLUMNS = ("t [s]", "theta [rad]", "dp [Pa]", "omega [rad/s]", "p_high [Pa]", "p_low [Pa]")


def scene_setup(scene: str, rung: str):
    """(model, x0, InputSchedule) of an open-loop case: the scene's own start and inputs, with the
    payload-hold scene's constant F_d replaced by the pulse. Shared with the test."""
    sc = scenes.get(scene)
    a, params = scenes.resolve_args(sc, {}, None)
    model = scenes.build_model(sc, rung, OBJECT, params)
    x0, sched = sc.setup(model, a)
    if scene == "payload-hold":
        spec = dict(sched.spec)
        spec["F_d"] = [(0.0, 0.0), (T_PULSE[0], F_PULSE), (T_PULSE[1], 0.0)]
        sched = InputSchedule(spec)
    return model, np.asarray(x0, dtype=float), sched


def closed_loop_options():
    from hydrogrip.controllers.loop import LoopOptions

    return LoopOptions(engine="stepper", sim=SimOptions(rtol=CL_RTOL, atol=CL_RTOL))


def reference_open_loop(scene: str, rung: str):
    """Radau on the numpy RHS; returns (columns, stats)."""
    model, x0, sched = scene_setup(scene, rung)
    npl = NumpyPlant(model.fidelity, model.params)
    assert npl.state_names == model.state_names, (npl.state_names, model.state_names)
    atol = ATOL_SCALED * np.array([v.nominal for v in model.states])
    cuts = [0.0] + [b for b in sched.breakpoints() if 0.0 < b < T_END] + [T_END]
    n_rows = int(round(T_END / DT))
    grid = np.linspace(0.0, T_END, n_rows + 1)
    for b in cuts:
        assert np.min(np.abs(grid - b)) < 1e-12, f"breakpoint {b} s is not on the output grid"
    T, X, U = [0.0], [x0], [sched.vector(model, 0.0)]
    x = x0
    nfev = njev = 0
    for a, b in zip(cuts[:-1], cuts[1:]):
        u = sched.vector(model, a)
        ts = grid[(grid > a + 1e-12) & (grid < b + 1e-12)]
        ts[-1] = b
        sol = solve_ivp(lambda t, y, u=u: npl.rhs(t, y, u), (a, b), x, method="Radau", t_eval=ts,
                        rtol=RTOL, atol=atol, dense_output=False)
        if not sol.success:
            raise RuntimeError(f"{scene}/{rung}: Radau failed on [{a}, {b}]: {sol.message}")
        nfev += sol.nfev
        njev += sol.njev
        T.extend(sol.t)
        X.extend(sol.y.T)
        U.extend([u] * len(sol.t))
        x = sol.y[:, -1]
    T, X, U = np.array(T), np.array(X), np.array(U)
    theta = npl.theta(X)
    dp = npl.dp(X, U)
    p_low = np.array([npl.membrane_pressure(v) for v in X[:, model.index("x", "reservoir.V")]])
    cols = {"t [s]": T, "theta [rad]": theta, "dp [Pa]": dp,
            "omega [rad/s]": X[:, model.index("x", "motor.omega")], "p_high [Pa]": dp + p_low,
            "p_low [Pa]": p_low}
    if scene == "payload-hold":
        cols["F_d [N]"] = U[:, model.index("u", "F_d")]
    return cols, {"nfev": nfev, "njev": njev, "states": model.n_states}


def reference_closed_loop(scene: str, rung: str):
    r = scenes.run(scene, fidelity=rung, overrides=OBJECT, options=closed_loop_options(), t_end=CL_T_END, **CL_ARGS)
    res = r.result
    k = np.arange(0, len(res.t), CL_EVERY)
    cols = {"t [s]": res.t[k]}
    for name, col in zip(("theta", "dp", "omega", "p_high", "p_low"), COLUMNS[1:]):
        cols[col] = res.output(name)[k]
    cols["i_cmd [A]"] = res.input(r.model.actuator)[k]
    cols["F_d [N]"] = res.input("F_d")[k]
    return cols, {"samples": len(res.t) - 1, "states": r.model.n_states}


def write(stem: str, cols: dict, header: list[str]):
    from hydrogrip.dynamics.simulate import write_atomic

    names = list(cols)
    data = np.column_stack([cols[n] for n in names])

    def writer(f):
        for line in header:
            f.write(f"# {line}\n")
        f.write(",".join(names) + "\n")
        for row in data:
            f.write(",".join(f"{v:.17g}" for v in row) + "\n")

    path = HERE / f"{stem}.csv"
    write_atomic(path, writer)
    os.chmod(path, 0o644)             # write_atomic's temporary file is private (0600)


def main(argv):
    want = argv or list(OPEN_LOOP) + list(CLOSED_LOOP)
    today = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d")
    for stem in want:
        t0 = time.perf_counter()
        if stem in OPEN_LOOP:
            scene, rung = OPEN_LOOP[stem]
            cols, st = reference_open_loop(scene, rung)
            inputs = "scene defaults" + (f"; F_d pulse {F_PULSE:g} N on [{T_PULSE[0]:g}, {T_PULSE[1]:g}) s"
                                         if scene == "payload-hold" else "")
            method = ("scipy solve_ivp Radau on benchmarks/numpy_rhs.py (independent numpy RHS), "
                      "segment by segment between input breakpoints")
            tol = f"rtol={RTOL:g}, atol={ATOL_SCALED:g} x state nominal"
            horizon = T_END
        elif stem in CLOSED_LOOP:
            scene, rung = CLOSED_LOOP[stem]
            cols, st = reference_closed_loop(scene, rung)
            inputs = "scene defaults (1 kHz controller, 20 N push on [1, 2) s); every 20th sample kept"
            method = "hydrogrip closed loop, engine=stepper (CVODES per controller sample, ZOH)"
            tol = f"rtol={CL_RTOL:g}, atol={CL_RTOL:g} (scaled states)"
            horizon = CL_T_END
        else:
            raise SystemExit(f"unknown case '{stem}' (known: {', '.join(list(OPEN_LOOP) + list(CLOSED_LOOP))})")
        wall = time.perf_counter() - t0
        header = [(f"hydrogrip reference trajectory: scene={scene}, rung={rung}, horizon={horizon:g} s, "
                   f"inputs: {inputs}"),
                  f"method: {method}",
                  f"tolerance: {tol}",
                  f"stats: {st}",
                  f"generated {today} by: python tests/reference/generate.py {stem}",
                  "parameter set: default; SI units in the column headers"]
        write(stem, cols, header)
        print(f"{stem}: {len(cols['t [s]'])} rows, {wall:.1f} s, {st}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
