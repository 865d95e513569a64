"""dynamics/derived.py ``ode_hoisted`` / ``rk4_step_q``: the plant's parameter-only subexpressions computed once.

The split is an exact rewrite, so the check is bit-for-bit equality with the unsplit model Functions.
"""

from __future__ import annotations

import numpy as np
import pytest

from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams


@pytest.mark.parametrize("rung", ["standard", "full"])
def test_hoisted_ode_and_rk4_step_equal_the_model_bit_for_bit(rung):
    """Check: consistency — ``ode_q(x, u, p, params(p))`` equals ``ode(x, u, p)`` and ``rk4_step_q`` equals
    ``rk4_step`` bit for bit, at random states and inputs around the 60° operating point and at a second
    parameter set (so that ``q`` is not a constant of the nominal parameters), and the split does leave
    parameter-only values to hoist (``q`` is not empty) and removes arithmetic from the per-call part."""
    m = PlantModel(Fidelity.named(rung, object="weight-contact"), PlantParams())
    params, ode_q = m.derived.ode_hoisted
    assert ode_q.size1_in(3) > 0
    assert ode_q.n_instructions() < m.ode.n_instructions()
    x0, u0 = m.operating_point(np.radians(60.0))
    nominal = m.derived.nominal
    rng = np.random.default_rng(12)
    p2 = m.p_nominal * (1.0 + 0.05 * rng.standard_normal(m.p.numel()))
    for p in (m.p_nominal, p2):
        q = np.asarray(params(p)).ravel()
        for _ in range(20):
            x = x0 + 1e-3 * nominal * rng.standard_normal(m.n_states)
            u = u0 * (1.0 + 0.1 * rng.standard_normal(len(u0)))
            assert np.array_equal(np.asarray(ode_q(x, u, p, q)), np.asarray(m.ode(x, u, p)))
            assert np.array_equal(np.asarray(m.derived.rk4_step_q(x, u, p, q, 5e-4)),
                                  np.asarray(m.derived.rk4_step(x, u, p, 5e-4)))
