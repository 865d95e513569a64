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
          ("full", "weight-contact", {"sensors": "ideal", "oil": "constant-bulk"})]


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
