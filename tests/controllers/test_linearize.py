"""Linearisation of the CasADi plant: exact Jacobians vs central differences, the oil invariant, ZOH
discretisation, and the linear model against the nonlinear response to a small step."""

import math

import control
import numpy as np
import pytest

from hydrogrip.controllers.linearize import bandwidth_hz, discretize, jacobians, linearize, reduce_conserved
from hydrogrip.dynamics.plant import Fidelity, PlantModel
from hydrogrip.dynamics.simulate import SimOptions, simulate

THETA = math.radians(60.0)


@pytest.fixture(scope="module")
def standard():
    return PlantModel(Fidelity.named("standard", object="weight-contact"))


@pytest.fixture(scope="module")
def minimal():
    return PlantModel(Fidelity.named("minimal", object="weight-contact"))


def _central(fun, z, h):
    cols = []
    for j in range(z.size):
        e = np.zeros_like(z)
        e[j] = h[j]
        cols.append((fun(z + e) - fun(z - e)) / (2 * h[j]))
    return np.column_stack(cols)


@pytest.mark.parametrize("rung", ["standard", "minimal"])
def test_jacobians_match_central_differences(rung, standard, minimal):
    """Source: independent — central differences of the ode."""
    m = standard if rung == "standard" else minimal
    x, u = m.operating_point(THETA, F_d=5.0)
    A, B, C, D = jacobians(m, x, u)
    nom = np.array([v.nominal for v in m.states])
    hx = 1e-6 * np.maximum(np.abs(x), nom)
    hu = 1e-6 * np.maximum(np.abs(u), 1.0)
    f = lambda xx: m.derivatives(xx, u)  # noqa: E731
    Afd = _central(f, x, hx)
    Bfd = _central(lambda uu: m.derivatives(x, uu), u, hu)
    Cfd = _central(lambda xx: np.asarray(m.out(xx, u, m.p_nominal)).ravel(), x, hx)
    Dfd = _central(lambda uu: np.asarray(m.out(x, uu, m.p_nominal)).ravel(), u, hu)
    for exact, fd in ((A, Afd), (B, Bfd), (C, Cfd), (D, Dfd)):
        # relative to the size of each row (entries of one equation share units); rows below 1e-30 in
        # SI (the shut relief valve's exp(−300) leak) are zero for any purpose, and their exponential is
        # far steeper than the difference step
        scale = np.maximum(np.max(np.abs(exact), axis=1, keepdims=True), 1e-30)
        assert np.max(np.abs(exact - fd) / scale) <= 1e-6


def test_oil_invariant_gives_one_zero_eigenvalue_and_reduction_keeps_the_rest(standard):
    """Source: conservation — the conserved oil volume gives exactly one zero eigenvalue; the reduction keeps the others."""
    x, u = standard.operating_point(THETA)
    A, B, C, D = jacobians(standard, x, u)
    c = C[standard.index("y", "oil.total")]
    # conservation: c·A = 0 and c·B = 0 exactly (to rounding, relative to the row scales)
    assert np.max(np.abs(c @ A)) <= 1e-12 * np.max(np.abs(c)) * np.max(np.abs(A))
    assert np.max(np.abs(c @ B)) <= 1e-12 * np.max(np.abs(c)) * np.max(np.abs(B))
    ev = np.linalg.eigvals(A)
    k0 = np.argmin(np.abs(ev))
    assert abs(ev[k0]) < 1e-6
    Ar, Br, Cr, Dr, snames, ynames = reduce_conserved(standard, A, B, C, D)
    assert "reservoir.V" not in snames and "oil.total" not in ynames
    rest = np.sort_complex(np.delete(ev, k0))
    evr = np.sort_complex(np.linalg.eigvals(Ar))
    assert np.allclose(evr, rest, rtol=1e-8, atol=1e-8)
    sys = linearize(standard, THETA)
    # transfer functions of the reduced and the full model agree (the removed mode is invisible)
    full = control.ss(A, B, C[[standard.index("y", "theta")]], D[[standard.index("y", "theta")]])
    red = sys[sys.output_labels.index("theta"), :]
    for w in (0.1, 1.0, 10.0, 100.0):
        assert np.allclose(full(1j * w), red(1j * w), rtol=1e-8)


def test_named_signals(standard):
    """Check: interface — linear systems carry python-control-legal signal names."""
    sys = linearize(standard, THETA)
    assert sys.state_labels == ["finger_theta", "finger_omega", "high_V_oil", "motor_omega", "motor_i"]
    assert sys.input_labels == ["i_cmd", "F_d"]
    assert {"theta", "dp", "theta_meas", "dp_meas", "motor_current"} <= set(sys.output_labels)


def test_discretisation_matches_control_c2d(standard):
    """Source: independent — python-control's c2d."""
    sys = linearize(standard, THETA)
    dt = 1e-3
    mine = discretize(sys, dt, sys.nominals)
    ref = control.c2d(control.ss(sys.A, sys.B, sys.C, sys.D), dt, "zoh")
    z = np.exp(1j * 2 * np.pi * np.array([0.01, 0.5, 20.0]) * dt)
    io = sys.output_labels.index("theta")
    for zz in z:
        a = mine(zz)[io, 0]
        b = ref(zz)[io, 0]
        assert abs(a - b) <= 1e-7 * abs(b)


def test_linear_model_predicts_the_nonlinear_small_step(standard):
    """Current steps at the 60° hold: the linear θ(t) matches the nonlinear one, and the mismatch is
    second order (10× smaller step → 10× smaller relative error).

    Source: analytic — the linearisation error is second order: 10× smaller step, 10× smaller relative error.
    """
    x0, u0 = standard.operating_point(THETA)
    sys = linearize(standard, THETA)
    rel = []
    for di in (1e-4, 1e-5):
        res = simulate(standard, x0, {"i_cmd": float(u0[0]) + di}, 1.0,
                       SimOptions(rtol=1e-11, atol=1e-13, dt_out=1e-2))
        U = np.vstack([np.full(res.t.size, di), np.zeros(res.t.size)])
        lin = np.asarray(control.forced_response(sys, res.t, U).outputs)[sys.output_labels.index("theta")]
        nl = res.output("theta") - THETA
        rel.append(np.max(np.abs(nl - lin)) / np.max(np.abs(nl)))
    assert rel[0] <= 5e-3
    assert 7.0 <= rel[0] / rel[1] <= 13.0
    # the DC gain of i → Δp is the torque constant over the pump's torque per Δp (plus the leak/friction path)
    G = sys[sys.output_labels.index("dp"), 0]
    P = standard.params
    dc = float(np.real(G(1e-6j)))
    assert dc == pytest.approx(P.motor.K_t / (P.pump.D_r * (1 + P.pump.C_f)), rel=0.15)


def test_bandwidth_is_the_oil_mode(standard, minimal):
    """Check: consistency — the fastest mode is the oil spring (tens of Hz) and vanishes with incompressible oil."""
    bw = bandwidth_hz(standard, THETA)
    assert 20.0 < bw < 150.0  # oil/pump-inertia mode (docs/parameters.md: tens of Hz)
    assert bandwidth_hz(minimal, THETA) < bw  # no oil spring at the incompressible rung


def test_bandwidth_equals_the_python_control_system_it_skips(standard):
    """``bandwidth_hz`` works on the Jacobians directly; the same reduction through ``linearize`` (a
    python-control system) gives the same number.

    Source: independent — the same bandwidth through python-control.
    """
    sys_ = linearize(standard, THETA)
    A = np.asarray(sys_.A)
    fast = [i for i, n in enumerate(sys_.state_labels) if n in ("motor_i", "sensor_theta", "sensor_dp")]
    slow = [i for i in range(A.shape[0]) if i not in fast]
    Ar = A[np.ix_(slow, slow)] - A[np.ix_(slow, fast)] @ np.linalg.solve(A[np.ix_(fast, fast)], A[np.ix_(fast, slow)])
    assert fast and bandwidth_hz(standard, THETA) == pytest.approx(np.max(np.abs(np.linalg.eigvals(Ar))) / (2 * np.pi),
                                                                   rel=1e-12)


def test_a_closed_loop_scene_does_not_import_python_control():
    """python-control (and through it scipy.signal and matplotlib: ~2.7 s) loads only for linearisation and
    tuning, not for simulating a closed-loop scene.

    Check: interface — a closed-loop scene does not import python-control.
    """
    import subprocess
    import sys

    code = ("import sys; from hydrogrip import scenes; scenes.run('disturbance', t_end=0.02); "
            "print('control.statesp' in sys.modules)")          # a submodule: loaded only when control runs
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[-1] == "False"


def test_conserved_modes_of_the_ball_body_are_not_a_closed_loop_instability():
    """Check: consistency — with the ball as a body the plant has modes at z = 1 that the feedback cannot move
    (the accumulated slip distance feeds nothing back; LuGre's pre-sliding state at rest is an invariant):
    the sampled loop's stability radius leaves them out and is the same as on the weight-contact object to
    1e-5 (it was 1.0000 and the disturbance scene warned "unstable")."""
    import math

    from hydrogrip import closed_loop, scenes
    from hydrogrip.controllers.linearize import closed_loop_bandwidth_hz, jacobians

    th = math.radians(60.0)
    sc = scenes.get("disturbance")
    radius = {}
    for obj in ("weight-contact", "body"):
        model = scenes.build_model(sc, "standard", {"object": obj, "oil": "air"})
        ctrl = closed_loop.make_controller(model, dict(sc.defaults))
        radius[obj] = closed_loop_bandwidth_hz(model, ctrl, th)[1]
        if obj == "body":
            x, u = model.operating_point(th)
            A = jacobians(model, x, u, model.p_nominal)[0]
            slip = model.index("x", "contact.slip")
            assert np.all(A[:, slip] == 0.0)               # nothing depends on the slip distance
    assert radius["body"] < 1.0
    assert radius["body"] == pytest.approx(radius["weight-contact"], abs=1e-5)
