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


# ------------------------------------------------------------------------------------------------
# The whole grasp with the ball as a body (issue 24, item 8): the body's contact dissipation (Hunt–Crossley
# damping and pad friction), gravity's work, the push's work and the support's work in the balance; and runs
# that hit the drive's supply limit and open the relief valve.
# ------------------------------------------------------------------------------------------------
BODY_OPTS = SimOptions(rtol=1e-10, atol=1e-12, dt_out=1e-3)
BODY_TERMS = ("object.damping_power", "object.friction_power", "object.gravity_power", "object.push_power",
              "object.support_power", "object.pad_power")


def _payload_grasp(**overrides):
    """The payload-test's grasp of a 20 kg ball, open loop: close on it on its support under the pressure's
    current, lower the support away at ``support_off``, raise the pressure; ``overrides`` replace input schedules."""
    from hydrogrip import scenes

    from hydrogrip.dynamics.plant import PlantParams

    sc = scenes.get("payload-test")
    # the 240 mm sphere (not the scene's plates: the sphere's pads slide, so friction is a sizeable term), closed at
    # 1.0 MPa with the pads touching at 45°
    sphere = PlantParams.named().with_overrides({"ball.r": 0.12, "ball.x_c": 0.0})
    a, params = scenes.resolve_args(sc, {"mass": 20.0, "support_off": 2.2, "dp_close": 1.0e6,
                                         "theta_c": math.radians(45.0)}, sphere)
    model = scenes.build_model(sc, None, None, params)
    x0, sched = sc.setup(model, a)
    spec = dict(sched.spec)
    spec.update(overrides)
    return model, x0, spec


def _cum(t, f):
    f = np.asarray(f, dtype=float)
    return np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])


def _body_balance(a):
    """The ball's own balance from its outputs, trapezoid on the output grid: work of the pads (through their
    motion), gravity, push and support = its stored energy's change + damping + friction. Returns the worst
    residual over its throughput."""
    r = a.result
    W = {k: _cum(r.t, r.output(k)) for k in BODY_TERMS}
    E = np.asarray(r.output("object.energy"), dtype=float)
    res = (W["object.pad_power"] + W["object.gravity_power"] + W["object.push_power"] + W["object.support_power"]
           - (E - E[0]) - W["object.damping_power"] - W["object.friction_power"])
    thr = sum(_cum(r.t, np.abs(r.output(k)))[-1] for k in BODY_TERMS)
    return float(np.max(np.abs(res)) / thr), W


def test_energy_balance_of_a_body_grasp_with_gravity_push_and_contact_dissipation():
    """The 20 kg ball: closed on on its support, the support lowered away, the pressure raised to 2 MPa, then a
    50 N downward push for 0.5 s. The whole plant's balance (the ball's kinetic and contact energy stored, its
    contact damping and friction lost, the work of gravity, push and support on the environment's side) closes to
    1e-6 of the throughput (quadratures with the states, rtol 1e-10); each of the body's terms is a sizeable part of
    the budget (friction ≥ 1 %, gravity ≥ 1 %, push > 0, damping > 0); and the ball's own balance, from its outputs
    on the 1 ms grid (trapezoid), closes to 1e-3 of its throughput. Leaving the body's dissipation out of the
    audit breaks it by more than 1e-3: the check can fail.

    Source: conservation — energy in = losses + stored + work on the environment; and the ball's work–energy
    theorem (Σ forces · velocity = d/dt kinetic + contact energy + contact dissipation).
    """
    model, x0, spec = _payload_grasp(F_d=[(0.0, 0.0), (4.0, 50.0), (4.5, 0.0)])
    a = energy_audit(model, x0, spec, 5.0, BODY_OPTS)
    r = a.result
    assert r.output("object.contacts")[-1] == 4                        # held at the end: a grasp, not a drop
    assert a.relative_error <= 1e-6, (a.relative_error, a.throughput)
    err_body, W = _body_balance(a)
    assert err_body <= 1e-3, err_body
    assert W["object.friction_power"][-1] >= 1e-2 * a.throughput
    assert W["object.damping_power"][-1] > 0 and np.all(np.diff(W["object.damping_power"]) >= -1e-12)
    assert abs(W["object.gravity_power"][-1]) >= 1e-2 * a.throughput
    assert W["object.push_power"][-1] > 0                              # the push pulls the ball down: work on it
    # without the body's dissipation the audit fails
    P_in, P_loss, P_obj, E = model.energy_fn(model.x, model.u, model.p)
    y = model.out(model.x, model.u, model.p)
    names = [v.name for v in model.outputs]
    body_loss = y[names.index("object.damping_power")] + y[names.index("object.friction_power")]
    broken = ca.Function("energy", [model.x, model.u, model.p], [P_in, P_loss - body_loss, P_obj, E],
                         ["x", "u", "p"], ["P_in", "P_loss", "P_object", "E_stored"])
    saved = model.energy_fn
    try:
        model.energy_fn = broken
        bad = energy_audit(model, x0, spec, 5.0, BODY_OPTS)
    finally:
        model.energy_fn = saved
    assert bad.relative_error > 1e-3


def test_energy_balance_at_the_supply_limit_through_the_relief_with_the_body():
    """8 A on the ball held on its support: the drive runs into its 24 V supply (|u_d| > V_supply), the fingers
    squeeze the ball until the relief valve passes oil (Δp > p_crack, > 1 cm³ returned) and the pads slide over it
    (friction work ≥ 0.5 % of the budget). The balance still closes to 1e-6 of the throughput.

    Source: conservation — energy in = losses (relief included) + stored + work on the environment.
    """
    model, x0, spec = _payload_grasp(i_cmd=None, **{"object.support": 1.0})
    spec["i_cmd"] = [(0.0, float(np.asarray(x0)[model.index("x", "motor.i")])), (0.05, 8.0), (0.4, 5.0)]
    a = energy_audit(model, x0, spec, 1.2, BODY_OPTS)
    r, P = a.result, model.params
    assert np.max(np.abs(r.output("motor.voltage_demand"))) > P.motor.V_supply
    assert np.max(r.output("dp")) > P.relief.p_crack
    assert _cum(r.t, r.output("relief.flow"))[-1] > 1e-6
    assert a.relative_error <= 1e-6, (a.relative_error, a.throughput)
    _, W = _body_balance(a)
    assert W["object.friction_power"][-1] >= 5e-3 * a.throughput


@pytest.mark.parametrize("current, limit", [(8.0, "supply"), (5.0, "relief")])
def test_energy_balance_at_the_supply_limit_and_through_the_relief(current, limit):
    """No object: a current step of 8 A takes the drive to its supply (the motor accelerates to the back-EMF
    bound); 5 A bends the fingers to their stop and pushes the oil through the relief valve. Either way the balance
    closes to 1e-6 of the throughput and the limit was really reached.

    Source: conservation — energy in = losses (relief and joint stop included) + stored.
    """
    m = PlantModel(Fidelity.named("standard", object="none"))
    x0, _ = m.rest_state(0.0)
    a = energy_audit(m, x0, {"i_cmd": [(0.0, 0.0), (0.05, current)]}, 1.5, OPTS)
    r, P = a.result, m.params
    if limit == "supply":
        assert np.max(np.abs(r.output("motor.voltage_demand"))) > P.motor.V_supply
    else:
        assert np.max(r.output("dp")) > P.relief.p_crack and _cum(r.t, r.output("relief.flow"))[-1] > 1e-7
    assert a.relative_error <= 1e-6, (a.relative_error, a.throughput)


@pytest.mark.slow
def test_energy_balance_of_the_closed_loop_grasp_scene():
    """The `grasp` scene (closed loop, ball body): its recorded inputs (the controller's current command, held
    over each 1 ms sample, and the support) replayed through the audit's integrator close the balance to 1e-6 of
    the throughput, and the replay follows the closed loop's own run (θ to 1e-5 rad). The closed loop's sampled
    trace alone (trapezoid on the 1 ms samples, where the current loop's 0.3 ms time constant is not resolved)
    closes to 5e-3.

    Source: conservation — energy in = losses + stored + work on the environment, over the grasp's own inputs.
    """
    from hydrogrip import scenes

    sr = scenes.run("grasp")
    m, r = sr.model, sr.result
    spec = {}
    for j, v in enumerate(m.inputs):
        col = r.u[:, j]
        ch = np.flatnonzero(np.diff(col) != 0) + 1
        spec[v.name] = [(0.0, float(col[0]))] + [(float(r.t[k]), float(col[k])) for k in ch]
    a = energy_audit(m, r.x[0], spec, float(r.t[-1]), SimOptions(rtol=1e-8, atol=1e-10, dt_out=1e-3))
    assert a.relative_error <= 1e-6, a.relative_error
    assert np.max(np.abs(np.interp(r.t, a.result.t, a.result.output("theta")) - r.output("theta"))) < 1e-5
    assert sr.metrics["held"]
    emap = m.derived.map("energy", r.t.size, reduce_in=(2,))
    Pin, Ploss, Pobj, E = (np.asarray(v).ravel() for v in emap(r.x.T, r.u.T, m.p_nominal))
    res = _cum(r.t, Pin) - _cum(r.t, Ploss) - _cum(r.t, Pobj) - (E - E[0])
    thr = _cum(r.t, np.abs(Pin) + Ploss + np.abs(Pobj))[-1]
    assert np.max(np.abs(res)) / thr <= 5e-3


def test_energy_balance_of_the_disturbance_scene_on_its_samples():
    """The `disturbance` scene (closed loop at 1 kHz, the 2 kg ball body, the 20 N push on [1, 2) s): its sampled
    trace closes the balance to 5e-4 of the throughput with the trapezoid on the 1 ms samples (measured 4.0e-5; the
    current loop's 0.3 ms time constant is below the sample step, so this is the grid's error, not the model's), and
    the push does positive work on the ball while it acts.

    Source: conservation — energy in = losses + stored + work on the environment.
    """
    from hydrogrip import scenes

    sr = scenes.run("disturbance")
    m, r = sr.model, sr.result
    emap = m.derived.map("energy", r.t.size, reduce_in=(2,))
    Pin, Ploss, Pobj, E = (np.asarray(v).ravel() for v in emap(r.x.T, r.u.T, m.p_nominal))
    res = _cum(r.t, Pin) - _cum(r.t, Ploss) - _cum(r.t, Pobj) - (E - E[0])
    thr = _cum(r.t, np.abs(Pin) + Ploss + np.abs(Pobj))[-1]
    assert thr > 1.0
    assert np.max(np.abs(res)) / thr <= 5e-4
    assert _cum(r.t, r.output("object.push_power"))[-1] > 0
