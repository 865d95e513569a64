"""Tests written against the survivors of the mutation runs on dynamics/components/ (benchmarks/mutation.py,
benchmarks/results/mutation.md): the declarations the CLI, the FMU and the docs read (parameter defaults and
ranges, input and state declarations), and the equations the first test subsets did not pin down.

Each test names the mutant it kills in its docstring (file, line of the run, what the mutant changed).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from hydrogrip.dynamics import static_model as sm
from hydrogrip.dynamics.assembly import build_alone
from hydrogrip.dynamics.components import contact, motor_thermal
from hydrogrip.dynamics.parameters import ParameterError
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams


def _check_declared(P, want):
    """Each field of ParamSet ``P`` has the declared (default, lo, hi, lo_open, estimate); its upper end is
    accepted, its lower end accepted unless open, and every bound refuses a hair beyond it."""
    for name, (default, lo, hi, lo_open, estimate) in want.items():
        s = P.spec(name)
        assert getattr(P(), name) == pytest.approx(default, rel=1e-15), name
        assert (s["lo"], s["hi"], s["lo_open"], s["estimate"]) == (lo, hi, lo_open, estimate), name
        assert getattr(P(**{name: hi}), name) == hi
        for bad in ([lo] if lo_open else []) + [lo * (1 - 1e-12) if lo > 0 else lo - 1e-12 * max(hi, 1.0),
                                               hi * (1 + 1e-12)]:
            with pytest.raises(ParameterError):
                P(**{name: bad})
        if not lo_open:
            assert getattr(P(**{name: lo}), name) == lo


# ------------------------------------------------------------------------------------------------ motor_thermal
def test_thermal_parameters_are_the_datasheet_values():
    """Check: interface — the maxon EC 45 flat 70 W (24 V) catalogue values the module cites: 6.64 K/W
    winding–housing, 2.55 K/W housing–ambient, 43.1 s and 127 s, 25 °C rating ambient, 125 °C winding maximum;
    ranges and open ends as declared. Kills motor_thermal.py's default mutants (R_th_wh 6.64 → 7.64, tau_w 43.1 →
    44.1, tau_h 127 → 126) and range mutants (tau_h's lo 1e-3 → −0.999, T_amb's lo 200 → 201 K)."""
    _check_declared(motor_thermal.ThermalParams, {
        "R_th_wh": (6.64, 1e-3, 1e3, True, False), "R_th_ha": (2.55, 1e-3, 1e3, True, False),
        "tau_w": (43.1, 1e-3, 1e5, True, False), "tau_h": (127.0, 1e-3, 1e6, True, False),
        "T_amb": (25.0 + 273.15, 200.0, 400.0, False, False), "T_w_max": (125.0 + 273.15, 250.0, 600.0, False, False)})


def test_thermal_states_declare_their_scale_start_and_bound():
    """Check: interface — motor.T_w and motor.T_h: start at the ambient, nominal 300 K (the scale of room
    temperature in kelvin, which the solver's absolute tolerance is relative to), bounded below by 0 K. Kills
    the nominal mutant 300 → 301 K of motor.T_h (and of motor.T_w)."""
    amb = 310.0
    c = build_alone(motor_thermal.MotorThermal, "two-node",
                    PlantParams().with_overrides({"thermal.T_amb": amb}))
    got = {v.name: (v.start, v.nominal, v.lo) for v in c.builder.states}
    assert got == {"motor.T_w": (amb, 300.0, 0.0), "motor.T_h": (amb, 300.0, 0.0)}


# ------------------------------------------------------------------------------------------------ contact
def test_object_parameters_as_declared():
    """Check: interface — the object's mass 2 kg (the paper's medicine ball) in [0, 1000] kg, the contact angle
    45° (an estimate) in [0, π], stiffness 3e4 N/m (an estimate) in [1, 1e8], smoothing 0.2 mm in (1e-7, 1e-2] m. Kills
    contact.py's mutant of m's lower bound 0 → −1 kg."""
    _check_declared(contact.ObjectParams, {
        "m": (2.0, 0.0, 1000.0, False, False), "theta_c": (math.radians(45.0), 0.0, math.pi, False, True),
        "k_c": (3e4, 1.0, 1e8, False, True), "eps_c": (2e-4, 1e-7, 1e-2, True, False)})


def test_object_inputs_declare_zero_start_and_symmetric_range():
    """Check: interface — F_d and F_h [N] start at 0 (no push unless scheduled: the FMU's start value) and are
    bounded to ±1e5 N. Kills the mutants F_h start 0 → 1 N, F_h's lower bound −1e5 → +1e5 N and F_d's upper bound
    1e5 → 100001 N."""
    m = PlantModel(Fidelity.named("full", object="weight-contact"))
    got = {v.name: (v.start, v.lo, v.hi) for v in m.inputs if v.name in ("F_d", "F_h")}
    assert got == {"F_d": (0.0, -1e5, 1e5), "F_h": (0.0, -1e5, 1e5)}


def test_sideways_push_acts_on_finger_one_only():
    """Source: analytic — F_h is an outward force on finger 1's tip: it adds F_h·(∂x/∂θ) of the tip to finger 1's
    torque balance (J ω̇ = … + F_x ∂x/∂θ …) and nothing to the other fingers'. The change of each finger's
    acceleration for F_h = 1 N is compared with (∂x/∂θ)·1 N / J_θ per finger written out here (the tip
    Jacobian from the static model's kinematics, J_θ from the parameters). Kills contact.py's ``j == 0`` → ``j != 0``."""
    m = PlantModel(Fidelity.named("full", object="weight-contact"))
    th = math.radians(50.0)
    x, u = m.operating_point(th)
    u1 = u.copy()
    u1[m.index("u", "F_h")] = 1.0
    dxd = m.derivatives(x, u1) - m.derivatives(x, u)
    P = m.params
    _, _, Jx, _ = sm.tip_kinematics(th, P.w, P.gripper)
    dxdth = float(np.dot(np.asarray(ca.evalf(Jx), dtype=float).ravel(), P.w))
    J = P.finger.J_theta / P.gripper.n
    acc = [dxd[m.index("x", f"finger{k}.omega")] for k in (1, 2, 3, 4)]
    assert acc[0] == pytest.approx(dxdth / J, rel=1e-6)
    assert acc[1:] == [0.0, 0.0, 0.0]


def test_tip_forces_without_an_object_are_the_sideways_force_alone():
    """Source: analytic — with no object the only tip force is the extra sideways one: F_x = F_extra, F_y = 0
    (not its negative). Kills contact.py's ``0.0 + F_extra`` → ``0.0 - F_extra`` in :func:`contact.tip_forces`."""
    q = contact.ObjectParams()
    Fx, Fy, *_ = contact.tip_forces("none", q, sm.PAPER, 0.7, sm.WEIGHTS["fem"], 5.0, F_extra=3.0)
    assert (float(Fx), float(Fy)) == (3.0, 0.0)
