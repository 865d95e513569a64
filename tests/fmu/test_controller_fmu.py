"""The controller FMU against the controllers' own Python law, and plant + controller FMUs in closed
loop (our Gauss–Seidel master over fmpy, and libcosim) against the native closed-loop scene.

Bounds:
* replaying the native loop's measurements through the controller FMU gives the native command to
  ≤ 1e-12 A (same law, same arithmetic; measured: identical);
* Gauss–Seidel co-simulation (1 ms, plant FMU rtol 1e-10) vs the native ``disturbance`` scene on the
  fixed-step engine with 40 RK4 substeps per sample: ≤ 1e-6 of the disturbance excursion in θ and Δp
  (measured ~1e-10);
* libcosim (fixed-step Jacobi master: one communication step of delay in each direction) vs native:
  ≤ 2 % of the excursion (measured 0.45 % in θ, 0.37 % in Δp).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from hydrogrip import scenes
from hydrogrip.controllers.loop import LoopOptions
from hydrogrip.fmu import check, cosim

ARGS = dict(push_start=0.3, push_duration=0.4)
T_END = 1.2


@pytest.fixture(scope="module")
def native_disturbance(hold_setup):
    return scenes.run(hold_setup["scene"], model=hold_setup["model"], t_end=T_END,
                      options=LoopOptions(engine="fixed", substeps=40), **ARGS)


def _push(a):
    t1, t2 = ARGS["push_start"], ARGS["push_start"] + ARGS["push_duration"]
    return lambda t: a["push"] if t1 - 1e-12 <= t < t2 - 1e-12 else 0.0


@pytest.mark.parametrize("which", ["ctrl2", "ctrl3"])
def test_controller_fmu_replays_the_native_law(which, request, hold_setup, native_disturbance):
    """Source: tool — the controller FMU, run by fmpy, replays the native law."""
    built = request.getfixturevalue(which)
    cmp = check.compare_controller(built.path, hold_setup["ctrl"], native_disturbance)
    assert cmp.max_abs_error["i_cmd"] <= 1e-12
    # the disturbance made the controller act (the command moved by more than 10 %)
    i = native_disturbance.result.input("i_cmd")
    assert np.ptp(i) > 0.1 * abs(i[0])


def test_controller_fmu_tunable_gain_changes_the_command(ctrl2, hold_setup):
    """kp is a live parameter: doubling it doubles the proportional part K_P θ_e of P_ref.

    Source: analytic — doubling K_P doubles the proportional part K_P θ_e of P_ref (eq. 30).
    """
    h = hold_setup
    ref = h["args"]["theta_ref"]
    outs = []
    for kp in (h["ctrl"].angle.kp, 2 * h["ctrl"].angle.kp):
        s = cosim.FmuSlave(ctrl2.path, "c", {"kp": kp, "theta": ref - 0.01, "dp": 1e6, "theta_ref": ref}, 0.0, None)
        try:
            outs.append(s.get(["P_ref", "theta_e"]))
        finally:
            s.close()
    (p1, e1), (p2, e2) = outs
    assert e1 == pytest.approx(0.01, rel=1e-12) and e2 == e1
    assert p2 - p1 == pytest.approx(h["ctrl"].angle.kp * e1, rel=1e-9)


def test_gauss_seidel_cosimulation_reproduces_the_native_closed_loop(hold_plant2, ctrl2, hold_setup,
                                                                      native_disturbance):
    """Source: tool — fmpy-driven FMUs in a Gauss–Seidel master reproduce the native closed loop."""
    a = hold_setup["args"]
    r = cosim.closed_loop(hold_plant2.path, ctrl2.path, T_END, 1e-3, a["theta_ref"], {"F_d": _push(a)},
                          plant_start={"solver.rtol": 1e-10})
    res = native_disturbance.result
    for n in ("theta", "dp"):
        yn = res.output(n)
        excursion = np.max(np.abs(yn - yn[0]))
        assert excursion > (1e-3 if n == "theta" else 1e4)
        assert np.max(np.abs(r.signals[n] - yn)) <= 1e-6 * excursion, n


def test_libcosim_runs_plant_and_controller_fmus(hold_plant2, ctrl2, hold_setup, native_disturbance, tmp_path):
    """Source: tool — libcosim (Open Simulation Platform) runs the plant and controller FMUs."""
    pytest.importorskip("libcosimpy")
    a = hold_setup["args"]
    cfg = dict(plant=hold_plant2.path, controller=ctrl2.path, step=1e-3, t_end=T_END, theta_ref=a["theta_ref"],
               plant_start={"solver.rtol": 1e-8},
               overrides=[[ARGS["push_start"], ARGS["push_start"] + ARGS["push_duration"], "F_d", a["push"]]])
    (tmp_path / "cfg.json").write_text(json.dumps(cfg))
    out = tmp_path / "out.json"
    # own process: libcosim aborts the process on FMUs it cannot load (FMI 3, model exchange only)
    r = subprocess.run([sys.executable, "-m", "hydrogrip.fmu.libcosim_run", str(tmp_path / "cfg.json"), str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    lc = json.loads(out.read_text())
    assert lc["ok"] and len(lc["t"]) == int(round(T_END / 1e-3))
    res = native_disturbance.result
    for n in ("theta", "dp"):
        yn = res.output(n)
        yl = np.interp(res.t, [0.0] + lc["t"], [yn[0]] + lc[n])
        excursion = np.max(np.abs(yn - yn[0]))
        assert np.max(np.abs(yl - yn)) <= 0.02 * excursion, n
    # and the loop recovers the angle after the push, as the native one does
    assert abs(lc["theta"][-1] - a["theta_ref"]) < 0.2 * np.max(np.abs(res.output("theta") - a["theta_ref"]))


def test_sample_clock_is_independent_of_the_communication_step(ctrl2, hold_setup):
    """With held inputs the law runs at t_k = k/rate whatever the communication steps are: 2.5 ms steps
    (ticks inside a step use the held inputs) end on the same controller state as 0.5 ms steps, and the
    same as iterating the Python law 10 times.

    Check: consistency — the controller samples at k/rate whatever the communication step.
    """
    h = hold_setup
    ref = h["args"]["theta_ref"]
    inputs = {"theta": ref - 0.02, "dp": 1.2e6, "theta_ref": ref}
    z_names = ["z_theta", "z_p", "i_prev"]

    def run(step, n):
        s = cosim.FmuSlave(ctrl2.path, "c", inputs, 0.0, None)
        try:
            for k in range(n):
                s.step(k * step, step)
            return np.array(s.get(z_names))
        finally:
            s.close()

    a = run(2.5e-3, 4)   # t = 10 ms: ticks 0..9 done, tick 10 pending
    b = run(0.5e-3, 20)
    np.testing.assert_array_equal(a, b)
    ctrl = h["ctrl"]
    xc = h["xc0"].vector()
    meas = np.array([inputs["theta"], inputs["dp"], 0.0])
    refv = np.array([ref, float(ctrl.f(ref)), ctrl.angle.kp, ctrl.angle.ki])
    for _ in range(10):
        xc = np.asarray(ctrl.update(xc, meas, refv)[0]).ravel()
    np.testing.assert_allclose(a, xc, rtol=1e-13, atol=1e-15)
    assert abs(xc[0] - h["xc0"].z_theta) > 1.0  # the integrator moved (θ_e = 0.02 rad for 10 ms)
