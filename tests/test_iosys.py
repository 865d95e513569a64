"""hydrogrip.plant_iosys: the plant as a python-control NonlinearIOSystem.

Independent references: the native CVODES simulation (``hydrogrip.dynamics.simulate``) against
python-control's ``input_output_response`` (scipy LSODA) at the same tolerance; central finite
differences of the system's own update function (numpy, here) against its exact ``linearize``; the native
Newton steady state against ``find_eqpt`` (scipy root); a hand-written closed-loop right-hand side
integrated by scipy against the same loop built with ``interconnect``.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

control = pytest.importorskip("control")

from hydrogrip import plant_iosys  # noqa: E402
from hydrogrip.controllers.linearize import jacobians, linearize  # noqa: E402
from hydrogrip.dynamics.plant import PlantParams  # noqa: E402


@pytest.fixture(scope="module")
def free():
    return plant_iosys(fidelity="standard", object="none")


@pytest.fixture(scope="module")
def held():
    return plant_iosys(fidelity="standard", object="weight-contact")


def test_names_units_and_params(free):
    """Check: interface — signal names, units, parameters."""
    m = free.model
    for labels in (free.state_labels, free.input_labels, free.output_labels):
        assert all("." not in s for s in labels)
    assert free.state_labels == [n.replace(".", "_") for n in m.state_names]
    assert free.units["i_cmd"] == "A" and free.units["dp"] == "Pa" and free.units["theta"] == "rad"
    assert free.units["high_V_oil"] == "m3" and free.model_names["motor_omega"] == "motor.omega"
    assert free.params["pump.K_leak"] == PlantParams().pump.K_leak
    assert set(free.params) == set(m.param_names)


def test_free_bending_matches_native_simulation(free):
    """A 1 A current step from rest, no object, 0.3 s: python-control (LSODA, rtol 1e-12) and the native CVODES
    run (rtol 1e-12) agree to ≤ 1e-8 of each output's largest magnitude and of each state's nominal scale.

    Check: consistency — scipy LSODA through python-control vs CVODES"""
    from hydrogrip.dynamics.simulate import SimOptions, simulate

    m = free.model
    x0, _ = m.rest_state(0.0)
    u = m.input_vector(i_cmd=1.0)
    T = np.linspace(0.0, 0.3, 31)
    nom = np.array([v.nominal for v in m.states])
    rtol = 1e-12
    r = control.input_output_response(
        free, T, np.tile(u[:, None], (1, T.size)), x0, solve_ivp_method="LSODA",
        solve_ivp_kwargs=dict(rtol=rtol, atol=1e-2 * rtol * nom, jac=lambda t, x: jacobians(m, x, u)[0]))
    res = simulate(m, x0, {"i_cmd": 1.0}, 0.3, SimOptions(rtol=rtol, atol=1e-2 * rtol, dt_out=0.01))
    assert np.allclose(res.t, T, rtol=0, atol=1e-12)
    assert float(res.output("theta")[-1]) > 0.4  # it did bend (0.49 rad after 0.3 s)
    for name in ("theta", "dp", "omega", "p_high", "motor_current"):
        a = r.outputs[free.output_labels.index(name)]
        b = res.output(free.model_names[name])
        assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(b)), name
    assert np.max(np.abs(r.states.T - res.x) / nom) <= 1e-8


def test_linearize_is_exact(held):
    """control.linearize uses the exact Jacobians: equal to the native (full-state) linearisation to
    round-off, and to central finite differences of the update/output functions to their truncation error.

    Source: independent — central finite differences (numpy, here)"""
    m = held.model
    th = math.radians(60)
    x, u = m.operating_point(th)
    lin = control.linearize(held, x, u, copy_names=True)
    assert lin.state_labels == held.state_labels and lin.output_labels == held.output_labels
    nat = linearize(m, th, reduce=False)
    for M, N in ((lin.A, nat.A), (lin.B, nat.B), (lin.C, nat.C), (lin.D, nat.D)):
        assert np.allclose(M, N, rtol=1e-13, atol=0)
    # central differences on states scaled by their nominal values
    nom = np.array([v.nominal for v in m.states])
    f = lambda xx, uu: held.dynamics(0, xx, uu)  # noqa: E731
    h = lambda xx, uu: held.output(0, xx, uu)  # noqa: E731
    A_fd = np.empty_like(lin.A)
    C_fd = np.empty_like(lin.C)
    for j in range(m.n_states):
        e = np.zeros(m.n_states)
        e[j] = 1e-6 * nom[j]
        A_fd[:, j] = (f(x + e, u) - f(x - e, u)) / (2 * e[j])
        C_fd[:, j] = (h(x + e, u) - h(x - e, u)) / (2 * e[j])
    scale_A = np.max(np.abs(lin.A * nom[None, :]), axis=1, keepdims=True)
    assert np.max(np.abs((A_fd - lin.A) * nom[None, :]) / scale_A) <= 1e-6
    # rows below 1e-30 (the shut relief valve's e^-300 leak) are zero for any purpose and far steeper
    # than the difference step
    scale_C = np.maximum(np.max(np.abs(lin.C * nom[None, :]), axis=1, keepdims=True), 1e-30)
    assert np.max(np.abs((C_fd - lin.C) * nom[None, :]) / scale_C) <= 1e-6
    # parameters per call: the same as a model built with the override
    p2 = control.linearize(held, x, u, params={"pump.K_leak": 5e-13})
    from hydrogrip.iosys import plant_iosys as build

    other = build(fidelity="standard", object="weight-contact",
                  params=PlantParams().with_overrides({"pump.K_leak": 5e-13}))
    assert np.allclose(p2.A, control.linearize(other, x, u).A, rtol=1e-14, atol=0)
    assert not np.allclose(p2.A, lin.A, rtol=1e-6, atol=0)


def test_find_eqpt_matches_native_steady_state(held):
    """Hold the ball at 60°: find_eqpt (output θ = 60°, the reservoir volume fixed — the oil invariant —
    and its rate, a duplicate of the high side's, left free; i_cmd free, F_d = 0) finds the native Newton
    steady state and its current.

    Check: consistency — scipy root (find_eqpt) vs the native Newton solve"""
    m = held.model
    th = math.radians(60)
    x, u = m.operating_point(th)
    ir = held.state_labels.index("reservoir_V")
    guess = x * (1 + 1e-3)
    guess[ir] = x[ir]
    y0 = np.zeros(held.noutputs)
    y0[held.output_labels.index("theta")] = th
    xe, ue = control.find_eqpt(held, guess, np.array([0.9 * u[0], 0.0]), y0=y0, ix=[ir],
                               iu=[held.input_labels.index("F_d")], iy=[held.output_labels.index("theta")],
                               idx=[j for j in range(held.nstates) if j != ir])
    nom = np.array([v.nominal for v in m.states])
    assert np.max(np.abs(xe - x) / nom) <= 1e-9
    assert abs(ue[0] - u[0]) <= 1e-9 * abs(u[0])


def test_interconnect_closed_loop_matches_scipy(free):
    """A proportional angle loop i_cmd = i_ff + k (θ_ref − θ) built with interconnect, against the same loop's
    right-hand side written here and integrated by scipy (Radau).

    Check: consistency — the loop's right-hand side written here, scipy Radau"""
    m = free.model
    k, i_ff, th_ref = 2.0, 0.5, 0.8
    ctrl = control.nlsys(None, lambda t, x, u, p: np.array([u[2] + k * (u[0] - u[1])]),
                         inputs=["theta_ref", "theta", "i_ff"], outputs=["i_cmd"], name="ctrl")
    cl = control.interconnect([free, ctrl], inputs=["theta_ref", "i_ff", "F_d"], outputs=["theta", "dp"],
                              name="loop", check_unused=False)
    x0, _ = m.rest_state(0.0)
    T = np.linspace(0, 0.1, 11)
    U = np.vstack([np.full(T.size, th_ref), np.full(T.size, i_ff), np.zeros(T.size)])
    ith = m.index("y", "theta")
    opts = dict(rtol=1e-9, atol=1e-14)
    r = control.input_output_response(cl, T, U, x0, solve_ivp_method="LSODA", solve_ivp_kwargs=opts)

    def rhs(t, x):
        th = float(np.asarray(m.out(x, [0.0, 0.0], m.p_nominal))[ith, 0])  # θ does not feed through from i_cmd
        return np.asarray(m.ode(x, [i_ff + k * (th_ref - th), 0.0], m.p_nominal)).ravel()

    ref = solve_ivp(rhs, (0, 0.1), x0, method="Radau", t_eval=T, **opts)
    th_ref_run = np.array([float(np.asarray(m.out(xx, [0.0, 0.0], m.p_nominal))[ith, 0]) for xx in ref.y.T])
    assert np.max(np.abs(r.outputs[0] - th_ref_run)) <= 1e-6 * np.max(np.abs(th_ref_run))
    assert th_ref_run[-1] > 0.05  # it moved


def test_find_eqpt_without_output_constraint(held):
    """A user who gives every input (the native holding current at 60°, no push) and wants the steady state with
    no output held: ``iy=[]`` fails inside python-control 0.10 (its index check calls ``min()`` on the empty
    list; the system is never evaluated), and the documented way — constrain the conserved oil ``oil_total`` to
    the start's, drop the reservoir's repeated rate — finds the native Newton steady state.

    Check: consistency — scipy root (find_eqpt) vs the native Newton solve"""
    m = held.model
    x, u = m.operating_point(math.radians(60))
    iv = held.state_labels.index("reservoir_V")
    io = held.output_labels.index("oil_total")
    idx = [j for j in range(held.nstates) if j != iv]
    guess = x * (1 + 1e-3)
    calls = {"n": 0}
    real = held.updfcn

    def counting(*a):
        calls["n"] += 1
        return real(*a)
    held.updfcn = counting
    try:
        with pytest.raises(ValueError, match="empty"):
            control.find_eqpt(held, guess, u, iu=list(range(held.ninputs)), iy=[], idx=idx)
    finally:
        held.updfcn = real
    assert calls["n"] == 0          # python-control's argument check, before our update function runs
    y0 = np.zeros(held.noutputs)
    y0[io] = float(m.outputs_at(x, u)[held.model_names["oil_total"]])
    xe, ue = control.find_eqpt(held, guess, u, y0=y0, iu=list(range(held.ninputs)), iy=[io], idx=idx)
    nom = np.array([v.nominal for v in m.states])
    assert np.max(np.abs(xe - x) / nom) <= 1e-9
    assert np.array_equal(ue, u)
    assert abs(float(m.outputs_at(xe, ue)["theta"]) - math.radians(60)) <= 1e-9
