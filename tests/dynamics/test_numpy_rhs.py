"""The independent numpy RHS of benchmarks/numpy_rhs.py equals the CasADi ``PlantModel.ode``.

It is the one deliberate second copy of the equations (the scipy baselines of the benchmarks run on
it), so it must agree with the symbolic model at random states to ~1e-10 relative on every rung.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from numpy_rhs import NumpyPlant  # noqa: E402

CASES = [(rung, obj, {}) for rung in ("minimal", "standard", "full") for obj in ("none", "weight-contact")]
CASES += [("standard", "weight-contact", {"motor": "rl"}), ("standard", "none", {"pump": "ideal"}),
          ("full", "weight-contact", {"sensors": "ideal", "oil": "constant-bulk"}),
          ("full", "weight-contact", {"fingers": "mirror"})]


def _pair(rung, obj, over, params=None):
    fid = Fidelity.named(rung, overrides=over, object=obj)
    P = params or PlantParams()
    return PlantModel(fid, P), NumpyPlant(fid, P)


@pytest.mark.parametrize("rung,obj,over", CASES)
def test_rhs_equals_casadi_at_random_states(rung, obj, over):
    """Source: independent — the hand-written numpy right-hand side of benchmarks/numpy_rhs.py."""
    m, npl = _pair(rung, obj, over)
    assert npl.state_names == m.state_names
    assert npl.input_names == m.input_names
    rng = np.random.default_rng(1)
    N = np.array([v.nominal for v in m.states])
    worst = 0.0
    for theta in (0.3, 0.9, 1.6):
        x0, u0 = m.operating_point(theta)
        for _ in range(8):
            x = x0 * (1 + 0.05 * rng.standard_normal(x0.size)) + 0.02 * N * rng.standard_normal(x0.size)
            u = u0 + rng.standard_normal(u0.size) * np.r_[1.0, 20.0, 5.0][: u0.size]
            a = m.derivatives(x, u)
            b = npl.rhs(0.0, x, u)
            # relative per component, against the component's own scale (nominal / 1 s)
            worst = max(worst, float(np.max(np.abs(a - b) / (np.abs(a) + 1e-12 * N))))
            y = m.outputs_at(x, u)
            assert npl.dp(x, u)[0] == pytest.approx(y["dp"], rel=1e-10, abs=1e-6)
            assert npl.theta(x)[0] == pytest.approx(y["theta"], rel=1e-12)
    assert worst < 1e-10


def test_rhs_zero_at_operating_point():
    """At the CasADi steady state the numpy derivatives vanish (the same equilibrium).

    Source: independent — the numpy right-hand side vanishes at the CasADi steady state.
    """
    m, npl = _pair("standard", "weight-contact", {})
    x, u = m.operating_point(0.95)
    N = np.array([v.nominal for v in m.states])
    assert np.max(np.abs(npl.rhs(0.0, x, u)) / N) < 1e-6


def test_rhs_with_overridden_parameters():
    """Parameters reach the numpy copy too (air oil, 2 % air, large dead volume, 8 fingers).

    Source: independent — the numpy right-hand side with overridden parameters.
    """
    P = PlantParams().with_overrides({"oil.alpha0": 0.02, "oil.V_line": 1e-4, "gripper.n": 8})
    m, npl = _pair("full", "weight-contact", {}, P)
    x, u = m.operating_point(0.7)
    x = x.copy()
    x[m.index("x", "high.V_oil")] *= 1.0001
    a, b = m.derivatives(x, u), npl.rhs(0.0, x, u)
    assert np.max(np.abs(a - b) / (np.abs(a) + 1e-12)) < 1e-10


BODY_CASES = [("standard", {}, None), ("standard", {"sensors": "lag", "thermal": "two-node", "motor": "rl"}, None),
              ("full", {}, None), ("full", {"fingers": "mirror"}, None),
              # payload-test's stack of plates: the contact circle is the rim, off the axis (ball.x_c)
              ("standard", {}, {"ball.r": 0.01, "ball.x_c": 0.115, "object.m": 20.0}),
              ("full", {"fingers": "n-fingers"}, {"ball.r": 0.01, "ball.x_c": 0.115, "object.m": 20.0})]


@pytest.mark.parametrize("rung,over,sets", BODY_CASES)
def test_rhs_equals_casadi_with_the_ball_body(rung, over, sets):
    """ẋ of the CasADi model equals the numpy copy at random states around held balls at object=body:
    pads touching and not, bristles deflected both ways, ball moving, the support on and off, and (n fingers)
    the ball displaced sideways with the fingers at different angles.

    Source: independent — the numpy right-hand side of benchmarks/numpy_rhs.py, written from docs/model.md
    §2.6b (Hunt–Crossley normal force, LuGre friction, closest point of the pad segment).
    """
    m, npl = _pair(rung, "body", over, PlantParams().with_overrides(sets) if sets else None)
    assert npl.state_names == m.state_names
    assert npl.input_names == m.input_names
    rng = np.random.default_rng(7)
    N = np.array([v.nominal for v in m.states])
    zs = float(PlantParams().ball.z_s)
    worst, touching = 0.0, set()
    for theta in (0.75, 0.95, 1.15):
        x0, u0 = m.operating_point(theta)
        for k in range(8):
            x = x0 * (1 + 0.05 * rng.standard_normal(x0.size)) + 0.02 * N * rng.standard_normal(x0.size)
            for nm in m.state_names:
                if nm.endswith(".z"):
                    x[m.index("x", nm)] = 0.5 * zs * rng.standard_normal()
                if nm in ("object.v", "object.vX"):
                    x[m.index("x", nm)] = 0.05 * rng.standard_normal()
                if nm == "object.X":
                    x[m.index("x", nm)] = 2e-3 * rng.standard_normal()
            x[m.index("x", "object.y")] += 2e-3 * rng.standard_normal()   # in and out of contact
            u = u0.copy()
            u[0] += rng.standard_normal() * (2.0 if over.get("motor") == "rl" else 0.5)
            u[m.index("u", "F_d")] = 20.0 * rng.standard_normal()
            if "F_h" in m.input_names:
                u[m.index("u", "F_h")] = 5.0 * rng.standard_normal()
            u[m.index("u", "object.support")] = float(k % 2)
            u[m.index("u", "object.y_support")] = x[m.index("x", "object.y")] - 1e-3 * rng.random()
            a = m.derivatives(x, u)
            b = npl.rhs(0.0, x, u)
            worst = max(worst, float(np.max(np.abs(a - b) / (np.abs(a) + 1e-12 * N))))
            y = m.outputs_at(x, u)
            touching.add(bool(y["object.contacts"] > 0))
            assert npl.dp(x, u)[0] == pytest.approx(y["dp"], rel=1e-10, abs=1e-6)
    assert touching == {True, False}
    assert worst < 1e-9


def test_rhs_rl_current_limiter_equals_casadi():
    """The rl drive's current limiter in both copies: large voltage commands at currents near ±i_max, where the
    limiter's rounded clip acts.

    Source: independent — the numpy right-hand side of benchmarks/numpy_rhs.py.
    """
    m, npl = _pair("standard", "weight-contact", {"motor": "rl"})
    x0, u0 = m.operating_point(0.9)
    rng = np.random.default_rng(3)
    ki = m.index("x", "motor.i")
    worst, limited = 0.0, set()
    for i in (-8.3, -7.99, -5.0, 3.0, 7.97, 8.0, 8.02, 9.0):
        for volt in (-30.0, -5.0, 2.0, 12.0, 24.0, 40.0):
            x = x0 * (1 + 0.05 * rng.standard_normal(x0.size))    # off the equilibrium (no 0/0 in the ratio)
            x[ki] = i
            x[m.index("x", "motor.omega")] = 300.0 * rng.standard_normal()
            u = u0.copy()
            u[0] = volt
            a, b = m.derivatives(x, u), npl.rhs(0.0, x, u)
            worst = max(worst, float(np.max(np.abs(a - b) / (np.abs(a) + 1e-12))))
            limited.add(abs(a[ki] - (u[0] - m.params.motor.R * i - m.params.motor.K_t * x[m.index("x", "motor.omega")])
                            / m.params.motor.L) > 1.0)   # the limiter changed di/dt
    assert limited == {True, False}
    assert worst < 1e-10
