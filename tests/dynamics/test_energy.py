"""Energy balance of the assembled plant: ∫(P_in − P_loss − P_object) dt = ΔE_stored, for every rung.

The power terms are integrated as quadratures by the same CVODES run that integrates the states
(:func:`hydrogrip.dynamics.simulate.energy_audit`, quadrature error control on), so the balance is
checked to solver accuracy: ≤ 1e-6 of the energy throughput ∫(|P_in| + P_loss + |P_object|) dt.
Each scene drives the motor through steps (acceleration, pressure build-up, back-driving when the
command drops), and with an object the tips press on it while a vertical force F_d (and on the
n-finger rung a sideways force F_h) does work on the fingers.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import SimOptions, energy_audit

OPTS = SimOptions(rtol=1e-10, atol=1e-12, dt_out=1e-2)
T_END = 1.5

CASES = [
    # rung, component overrides, object level
    ("minimal", {}, "none"),
    ("minimal", {}, "weight-contact"),
    ("minimal", {"motor": "rl"}, "weight-contact"),
    ("minimal", {"motor": "current-loop", "reservoir": "tank"}, "none"),
    ("standard", {}, "none"),
    ("standard", {}, "weight-contact"),
    ("standard", {"motor": "ideal"}, "weight-contact"),
    ("standard", {"motor": "rl"}, "none"),
    ("standard", {"motor": "rl"}, "weight-contact"),
    ("standard", {"reservoir": "tank"}, "none"),
    ("standard", {"oil": "air"}, "none"),
    ("standard", {"oil": "air", "pump": "ideal"}, "weight-contact"),
    ("full", {}, "none"),
    ("full", {}, "weight-contact"),
]


def _scene(rung, overrides, obj):
    fid = Fidelity.named(rung, object=obj, **overrides)
    params = PlantParams().with_overrides({"object.m": 5.0, "object.theta_c": math.radians(40.0)})
    m = PlantModel(fid, params)
    x0, _ = m.rest_state(0.0)
    if m.actuator == "i_cmd":
        drive = [(0.0, 0.0), (0.05, 1.0), (1.0, 0.3)]
    else:  # voltage
        drive = [(0.0, 0.0), (0.05, 4.0), (1.0, 1.2)]
    spec = {m.actuator: drive, "F_d": [(0.0, 0.0), (0.6, 20.0)]}
    if "F_h" in m.input_names:
        spec["F_h"] = [(0.0, 0.0), (0.8, 3.0)]
    return m, x0, spec


@pytest.mark.parametrize("rung, overrides, obj", CASES,
                         ids=[f"{r}-{'-'.join(f'{k}={v}' for k, v in o.items()) or 'preset'}-{ob}" for r, o, ob in CASES])
def test_energy_balance_closes(rung, overrides, obj):
    """Source: conservation — energy in = losses + stored + work on the object, to 1e-6 of the throughput, on every rung."""
    m, x0, spec = _scene(rung, overrides, obj)
    a = energy_audit(m, x0, spec, T_END, OPTS)
    assert a.throughput > 0.5                               # a real scene: ≥ 0.5 J moved
    assert a.relative_error <= 1e-6, (a.relative_error, a.throughput)
    # the loss terms are a sizeable part of the budget, so a dropped or mis-signed term could not
    # hide inside the tolerance; and the losses are dissipative at every output time
    assert a.E_loss[-1] > 1e-2 * a.throughput
    assert np.all(np.diff(a.E_loss) >= -1e-9 * a.throughput)
    if obj == "weight-contact":
        # work is exchanged with the object (weight lifted, F_d pushing, contact spring)
        assert np.max(np.abs(a.E_object)) > 1e-3 * a.throughput
    # the fingers moved: this is not a rest-state check
    th = a.result.output("theta")
    assert np.ptp(th) > 0.1


def test_energy_terms_have_physical_signs_at_a_hold():
    """Holding pressure costs power (leakage make-up and friction), all of it lost; nothing is stored.

    Source: analytic — at a hold all input power is lost and the pump turns at the leakage flow ω = K_l Δp/D.
    """
    m = PlantModel(Fidelity.named("standard", object="none"))
    x, u = m.operating_point(math.radians(60.0))
    P_in, P_loss, P_obj, E = (float(v) for v in m.energy_fn(x, u, m.p_nominal))
    assert P_in > 0
    assert P_loss == pytest.approx(P_in, rel=1e-9)
    assert P_obj == 0.0
    # the leakage make-up alone: K_l Δp² (the pump keeps turning, docs/parameters.md: ~150 rpm at 2 MPa)
    y = m.outputs_at(x, u)
    pp = m.params.pump
    K_l = pp.K_leak * pp.nu_ref / m.params.oil.nu
    assert y["omega"] == pytest.approx(K_l * y["dp"] / pp.D_r, rel=1e-9)
    assert P_loss > K_l * y["dp"] ** 2


def test_the_audit_sees_a_missing_loss_term():
    """The check can fail: the same run audited with the finger friction loss left out (a typical
    assembly bug) violates the balance by orders of magnitude more than the tolerance.

    Source: conservation — leaving the finger friction out of the audit breaks the balance by orders of magnitude (the
    check can fail).
    """
    m, x0, spec = _scene("standard", {}, "weight-contact")
    good = energy_audit(m, x0, spec, T_END, OPTS)
    F = m.params.finger
    i_rate = m.index("x", "finger.omega")
    rate = m.x[i_rate]
    b, c = (m.p[m.index("p", k)] for k in ("finger.b_theta", "finger.tau_c"))
    s = m.p[m.index("p", "finger.thetadot_s")]
    fin_loss = b * rate * rate + c * ca.tanh(rate / s) * rate          # total over the n fingers
    P_in, P_loss, P_obj, E = m.energy_fn(m.x, m.u, m.p)
    broken = ca.Function("energy", [m.x, m.u, m.p], [P_in, P_loss - fin_loss, P_obj, E],
                         ["x", "u", "p"], ["P_in", "P_loss", "P_object", "E_stored"])
    saved = m.energy_fn
    try:
        m.energy_fn = broken
        bad = energy_audit(m, x0, spec, T_END, OPTS)
    finally:
        m.energy_fn = saved
    assert good.relative_error <= 1e-6
    assert bad.relative_error > 1e-3
    assert F.b_theta > 0 and F.tau_c > 0
