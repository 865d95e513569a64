"""dynamics/derived.py ``jacobian_of``: Jacobians of functions built from the model (calibration's steps).

Independent source: central finite differences of the same Function.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams


def test_jacobian_of_matches_finite_differences_and_is_cached():
    """Source: independent — central finite differences (step 1e-6 relative) of the Function itself.
    The Jacobian of a function built from the model (its ODE with the leakage as a scaled parameter),
    with respect to the state and that parameter, matches the finite differences to 1e-5 relative;
    asking again with the same key returns the cached Function."""
    m = PlantModel(Fidelity.named("standard"), PlantParams())
    nx, nu, npar = m.n_states, len(m.inputs), m.p.numel()
    x, u, s = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("s", 1)
    i = m.index("p", "pump.K_leak")
    pv = ca.vertcat(*[s * m.p_nominal[i] if k == i else ca.SX(float(m.p_nominal[k])) for k in range(npar)])
    f = ca.Function("rate", [x, u, s], [m.ode(x, u, pv)], ["x", "u", "s"], ["xdot"])
    J = m.derived.jacobian_of(("test", "rate"), f, (0, 2))
    assert m.derived.jacobian_of(("test", "rate"), f, (0, 2)) is J
    x0, u0 = m.operating_point(np.radians(60.0))
    s0 = np.array([1.0])
    Jx, Js = (np.asarray(a) for a in J(x0, u0, s0))
    fd_x = np.zeros((nx, nx))
    for k in range(nx):
        h = 1e-6 * max(abs(x0[k]), 1e-3)
        e = np.zeros(nx)
        e[k] = h
        fd_x[:, k] = (np.asarray(f(x0 + e, u0, s0)) - np.asarray(f(x0 - e, u0, s0))).ravel() / (2 * h)
    fd_s = (np.asarray(f(x0, u0, s0 + 1e-6)) - np.asarray(f(x0, u0, s0 - 1e-6))).ravel() / 2e-6
    assert np.allclose(Jx, fd_x, rtol=1e-5, atol=1e-5 * np.abs(fd_x).max())
    assert np.allclose(Js.ravel(), fd_s, rtol=1e-5, atol=1e-5 * np.abs(fd_s).max())
    assert np.abs(fd_s).max() > 0
