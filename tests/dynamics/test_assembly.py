"""The assembly: components connected by name from a connection list (dynamics/assembly.py).

Independent sources: the standard plant itself in the limit R_h → 0 of an added hose (exact), the hand-
solved pressure drop and dissipation of a laminar resistance, the energy balance (conservation law) of a
simulated transient, and permutation invariance (the equations cannot depend on the order in which the
components are listed). The connection checks are asserted on their messages.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrogrip.dynamics.assembly import AssemblyError, System
from hydrogrip.dynamics.components.hose import Hose, HoseParams
from hydrogrip.dynamics.plant import GRIPPER, Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import SimOptions, energy_audit

#: the hose between the high-side oil and the fingers: one new file (components/hose.py) and two lines
WITH_HOSE = GRIPPER.extend(components={"hose": Hose}, levels={"hose": "laminar"},
                           remove=[("oil.fingers", "fingers.port")],
                           connections=[("oil.fingers", "hose.a"), ("hose.b", "fingers.port")])


def _state(m: PlantModel, seed=3):
    """A generic state: the steady state at 50° moved by a few per cent, and a moving finger."""
    x, u = m.operating_point(math.radians(50.0))
    rng = np.random.default_rng(seed)
    x = x * (1 + 0.02 * rng.standard_normal(x.size))
    x[m.index("x", "finger.omega")] = 0.7
    return x, u + 0.2


def test_a_hose_with_no_resistance_is_the_standard_plant_exactly():
    """R_h = 0: same states, inputs and derivatives, bit for bit; the outputs add only hose.dp = 0.

    Check: consistency — the R → 0 limit of the hose is the plant without it, bit for bit.
    """
    base = PlantModel(Fidelity.named("standard"))
    hose = PlantModel(Fidelity.named("standard"), PlantParams().with_group("hose", HoseParams(R_h=0.0)),
                      system=WITH_HOSE)
    assert hose.state_names == base.state_names and hose.input_names == base.input_names
    assert set(hose.param_names) == set(base.param_names) | {"hose.R_h"}
    x, u = _state(base)
    p = np.array([base.p_nominal[base.index("p", n)] if n != "hose.R_h" else 0.0 for n in hose.param_names])
    assert np.array_equal(hose.derivatives(x, u, p), base.derivatives(x, u))
    yh, yb = hose.outputs_at(x, u, p), base.outputs_at(x, u)
    assert yh.pop("hose.dp") == 0.0
    assert yh == yb


def test_hose_pressure_drop_and_dissipation_by_hand():
    """R_h > 0: the fingers see p_high − R_h q with q = n A1 θ̇ (their displacement flow); the hose
    dissipates R_h q²; a steady state (no flow) is the standard plant's.

    Source: analytic — the laminar drop R_h q with q = n A1 θ̇ and the dissipation R_h q².
    """
    R = 4e10
    base = PlantModel(Fidelity.named("standard"))
    m = PlantModel(Fidelity.named("standard"), PlantParams().with_group("hose", HoseParams(R_h=R)), system=WITH_HOSE)
    x, u = _state(base)
    y = m.outputs_at(x, u)
    g = base.params.gripper
    A1 = g.a ** 2 * math.pi * g.d                          # finger displacement per radian [m³/rad]
    q = g.n * A1 * x[base.index("x", "finger.omega")]        # flow into the fingers [m³/s]
    assert y["hose.dp"] == pytest.approx(R * q, rel=1e-12)
    # the finger's acceleration is the standard plant's with p_high lowered by R q: A1 R q / (J/n) less
    J = base.params.finger.J_theta / g.n
    k = base.index("x", "finger.omega")
    assert m.derivatives(x, u)[k] - base.derivatives(x, u)[k] == pytest.approx(-A1 * R * q / J, rel=1e-7)
    loss_h = float(m.energy_fn(x, u, m.p_nominal)[1])
    loss_b = float(base.energy_fn(x, u, base.p_nominal)[1])
    assert loss_h - loss_b == pytest.approx(R * q * q, rel=1e-9)
    # at rest nothing flows: the same steady state
    xs_h, us_h = m.operating_point(math.radians(40.0))
    xs_b, us_b = base.operating_point(math.radians(40.0))
    assert np.allclose(xs_h, xs_b, rtol=1e-12, atol=1e-15)   # bend rates of ~1e-17 rad/s are round-off zeros and us_h == pytest.approx(us_b, rel=1e-12)


def test_energy_balance_closes_with_the_hose():
    """Conservation law: over a transient with the hose, E_in − E_loss − E_object = ΔE_stored (the
    hose's R q² counted in E_loss) to the integration tolerance.

    Source: conservation — E_in − E_loss − E_object = ΔE_stored with the hose.
    """
    m = PlantModel(Fidelity.named("standard", object="none"),
                   PlantParams().with_group("hose", HoseParams(R_h=2e11)), system=WITH_HOSE)
    x0, _ = m.rest_state(0.0)
    audit = energy_audit(m, x0, {"i_cmd": [(0.0, 0.0), (0.02, 1.5)]}, 0.3,
                         SimOptions(rtol=1e-10, atol=1e-12, dt_out=0.01))
    assert audit.relative_error < 1e-6
    assert float(np.max(audit.result.output("hose.dp"))) > 1e3     # the hose did drop pressure


def test_component_order_sets_only_the_vector_order():
    """Listing the components backwards gives the same equations, variable by variable.

    Check: consistency — the component order changes only the vector order.
    """
    rev = System(tuple(reversed(GRIPPER.components)), GRIPPER.connections)
    a = PlantModel(Fidelity.named("full"))
    b = PlantModel(Fidelity.named("full"), system=rev)
    assert sorted(a.state_names) == sorted(b.state_names) and a.state_names != b.state_names
    assert sorted(a.param_names) == sorted(b.param_names)
    x, u = a.operating_point(math.radians(45.0))
    x = x * 1.01
    xi = [a.index("x", n) for n in b.state_names]
    ui = [a.index("u", n) for n in b.input_names]
    pi = [a.index("p", n) for n in b.param_names]
    da = a.derivatives(x, u)
    db = b.derivatives(x[xi], u[ui], a.p_nominal[pi])
    assert np.array_equal(db, da[xi])


@pytest.mark.parametrize("conns, message", [
    (lambda c: c[1:], "not connected: motor.flange, pump.shaft"),
    # a port on two connections joins them into one connection set: two pressure taps on one node both define p
    (lambda c: c + (("oil.sense", "reservoir.sense"),), "oil.sense.p, reservoir.sense.p [Pa] on one node: 2 ports define it"),
    (lambda c: c + (("motor.flange", "oil.sense"),), "cannot connect 'motor.flange' (rotational"),
    (lambda c: tuple(x for x in c if x not in (("motor.flange", "pump.shaft"), ("oil.sense", "sensors.p_high")))
     + (("motor.flange", "oil.sense"), ("pump.shaft", "sensors.p_high")),
     "cannot connect 'motor.flange' (rotational: omega [rad/s], tau [N.m], J [kg.m2]) to 'oil.sense' (pressure: p [Pa])"),
    (lambda c: c + (("pump.c", "oil.pump"),), "has no port 'c'"),
])
def test_connection_errors_name_the_ports(conns, message):
    """Check: interface — connection errors name the ports."""
    bad = System(GRIPPER.components, conns(GRIPPER.connections))
    with pytest.raises(AssemblyError) as e:
        PlantModel(Fidelity.named("standard"), system=bad)
    assert message in str(e.value)


def test_a_variable_defined_by_both_sides_is_refused():
    """Two pressure taps wired to each other: both define the pressure (and the sensor's two inputs, wired to
    each other, are read and defined by neither).

    Check: interface — a variable defined by both sides of a connection is refused.
    """
    conns = tuple(c for c in GRIPPER.connections if c not in (("oil.sense", "sensors.p_high"),
                                                               ("reservoir.sense", "sensors.p_low")))
    bad = System(GRIPPER.components, conns + (("oil.sense", "reservoir.sense"), ("sensors.p_high", "sensors.p_low")))
    with pytest.raises(AssemblyError, match="'oil.sense.p' \\[Pa\\] / 'reservoir.sense.p': both sides define it"):
        PlantModel(Fidelity.named("standard"), system=bad)


def test_the_hose_finds_its_causality_and_names_its_loop():
    """The hose reads the node's pressure next to compressible oil (standard, full: causality forward); with no
    resistance it is the plant without it, bit for bit. Next to quasi-static fingers (minimal) it would read their
    pressure (backward), but then the pump's leakage depends on its outlet pressure, which depends on the hose's
    drop, which depends on the pump's flow: an algebraic loop, named in the error.

    Check: consistency — the R → 0 limit of the hose is the plant without it; interface — the loop is named.
    """
    for rung in ("standard", "full"):
        base = PlantModel(Fidelity.named(rung))
        hose = PlantModel(Fidelity.named(rung), PlantParams().with_group("hose", HoseParams(R_h=0.0)), system=WITH_HOSE)
        assert hose.causality == {"hose": "forward"}
        assert hose.state_names == base.state_names
        x, u = base.operating_point(math.radians(40.0))
        x = x * 1.01
        p = np.array([base.p_nominal[base.index("p", n)] if n != "hose.R_h" else 0.0 for n in hose.param_names])
        assert np.array_equal(hose.derivatives(x, u + 0.1, p), base.derivatives(x, u + 0.1))
    with pytest.raises(AssemblyError, match="algebraic loop: .*hose.a"):
        PlantModel(Fidelity.named("minimal"), system=WITH_HOSE)


def test_unused_parameters_are_not_model_parameters():
    """Only what reaches an equation is a parameter: oil.rho nowhere, the drive's current-loop time
    constant not at the ideal motor (the voltage-driven rl motor's current limiter has it), the thermal network only at its level, the oil
    stiffness by oil level. (Since the drive's voltage limit, the current-loop level uses the armature's
    R and L too: the voltage it needs is R i + K_e ω + L di/dt.)

    Check: interface — only parameters that reach an equation are model parameters.
    """
    std = PlantModel(Fidelity.named("standard"))
    assert "oil.rho" not in std.param_names and "thermal.tau_w" not in std.param_names
    assert {"motor.L", "motor.R", "motor.V_supply"} <= set(std.param_names)
    assert "motor.tau_i" not in PlantModel(Fidelity.named("standard", motor="ideal")).param_names
    assert "thermal.tau_w" in PlantModel(Fidelity.named("standard", thermal="two-node")).param_names
    assert "oil.beta" in std.param_names and "oil.beta_L" not in std.param_names
    rl = PlantModel(Fidelity.named("standard", motor="rl"))
    assert {"motor.L", "motor.R", "motor.i_max", "motor.tau_i"} <= set(rl.param_names)   # its current limiter
    air = PlantModel(Fidelity.named("standard", oil="air"))
    assert "oil.beta" not in air.param_names and "oil.beta_L" in air.param_names
    with pytest.raises(Exception, match="no parameter 'oil.rho'"):
        std.param_vector({"oil.rho": 900.0})
