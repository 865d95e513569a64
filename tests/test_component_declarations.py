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


# ------------------------------------------------------------------------------------------------ sensors
def test_sensor_parameters_as_declared():
    """Check: interface — the sensors' declared defaults (docs/parameters.md §7.2, §9.7: RC filter 15 ms,
    pressure lag 1 ms, 0.3° and 5 kPa rms noise, a 4096-count encoder), ranges, open ends and estimate flags.
    Kills sensors.py's mutant of tau_p's default 1e-3 → 1.001 s."""
    from hydrogrip.dynamics.components import sensors

    _check_declared(sensors.SensorParams, {
        "tau_theta": (15e-3, 1e-6, 10.0, True, True), "tau_p": (1e-3, 1e-6, 10.0, True, True),
        "q_theta": (0.0, 0.0, 0.1, False, False), "q_p": (0.0, 0.0, 1e6, False, False),
        "sigma_theta": (math.radians(0.3), 0.0, 0.2, False, True), "sigma_p": (5e3, 0.0, 1e6, False, True),
        "counts_per_rev": (4096.0, 1.0, 1e7, False, True)})


def test_lagged_sensor_states_start_at_zero_with_their_scales():
    """Check: interface — sensor.theta [rad] and sensor.dp [Pa] start at 0 (the steady-state solve replaces them
    by the bend and Δp they read), sensor.dp scaled by 1 MPa. Kills the start mutant 0 → −1 rad of sensor.theta."""
    from hydrogrip.dynamics.components import sensors

    c = build_alone(sensors.Sensors, "lag", PlantParams())
    got = {v.name: (v.start, v.nominal) for v in c.builder.states}
    assert got == {"sensor.theta": (0.0, 1.0), "sensor.dp": (0.0, 1e6)}


def test_noise_table_is_the_stationary_ar1_recursion_of_the_seeded_draws():
    """Source: independent — the recursion n_0 = σ w_0, n_k = a n_(k−1) + σ √(1 − a²) w_k with a = exp(−T/τ),
    written as a plain loop over the documented draws (numpy's PCG64 default_rng(seed): the 2 × n standard
    normals, then the encoder phase), against :func:`sensors.noise_table` (scipy's lfilter). Kills sensors.py's
    ``standard_normal((2, n))`` → ``(3, n)`` (another phase) and ``w[j, 1:]`` → ``w[j, 0:]``."""
    from hydrogrip.dynamics.components import sensors

    n, dt, seed = 50, 1e-3, 7
    sig = ((math.radians(0.3), 15e-3), (5e3, 1e-3))
    N, phase = sensors.noise_table(n, dt, sig[0][0], sig[0][1], sig[1][0], sig[1][1], seed)
    rng = np.random.default_rng(seed)
    w = rng.standard_normal((2, n))
    assert phase == rng.random()
    for j, (s, tau) in enumerate(sig):
        a = math.exp(-dt / tau)
        want = [s * w[j, 0]]
        for k in range(1, n):
            want.append(a * want[-1] + s * math.sqrt(1.0 - a * a) * w[j, k])
        assert N[j] == pytest.approx(want, rel=1e-12, abs=1e-12 * s)


def test_ar1_psd_is_the_closed_form_spectrum():
    """Source: analytic — the AR(1) sequence's two-sided spectrum S(f) = σ² (1 − a²) T / (1 − 2a cos 2πfT + a²)
    (real form, written out), at frequencies up to Nyquist. Kills sensors.py's three mutants of ar1_psd
    (``2π f T`` → ``2π T / f`` and → ``π f T / 2``, the denominator's square → cube)."""
    from hydrogrip.dynamics.components import sensors

    dt, sigma, tau = 1e-3, 5e3, 15e-3
    a = math.exp(-dt / tau)
    f = np.array([0.0, 1.0, 10.0, 100.0, 250.0, 499.0])
    want = sigma ** 2 * (1 - a * a) * dt / (1 - 2 * a * np.cos(2 * np.pi * f * dt) + a * a)
    assert sensors.ar1_psd(f, dt, sigma, tau) == pytest.approx(want, rel=1e-12)


def test_encoder_speed_counts_whole_steps_of_two_pi_over_n():
    """Source: analytic — a shaft that turns exactly k counts of 2π/N over T reads ω = 2π k/(N T); a turn of less
    than a count from a count's start reads 0. Kills sensors.py's ``2π/N`` → ``3π/N`` in encoder_speed."""
    from hydrogrip.dynamics.components import sensors

    N, dt = 4096.0, 1e-3
    step = 2 * math.pi / N
    for k in (1, 7, 300):
        phi0 = (5 + 0.5) * step                      # mid-count: away from the floor's edges
        got = sensors.encoder_speed(phi0, phi0 + k * step, N, dt)
        assert got == pytest.approx(2 * math.pi * k / (N * dt), rel=1e-9)
    assert sensors.encoder_speed(5.5 * step, 5.9 * step, N, dt) == 0.0
    assert sensors.encoder_quantum(N) == pytest.approx(step, rel=1e-15)


# ------------------------------------------------------------------------------------------------ dc_motor
def _evaluate(exprs, values):
    """CasADi expressions of a component built alone, at ``values`` by symbol name; parameters (``group.name``)
    not given take their nominal values."""
    P = PlantParams()
    syms = ca.symvar(ca.vertcat(*exprs))
    vals = []
    for s in syms:
        name = s.name()
        if name in values:
            vals.append(values[name])
        else:
            g, n = name.split(".", 1)
            vals.append(float(getattr(P.sets()[g], n)))
    out = ca.Function("f", syms, list(exprs))(*vals)
    return [float(v) for v in (out if isinstance(out, (list, tuple)) else [out])]


@pytest.mark.parametrize("level", ["ideal", "current-loop", "rl"])
def test_motor_input_power_is_terminal_voltage_times_current(level):
    """Source: analytic — the electrical power into the motor is u·i with u = R i + K_t ω (steady current, inside
    the supply and the current limit), written out from the datasheet parameters. Kills dc_motor.py's
    ``u * i`` → ``u / i`` of the input power."""
    from hydrogrip.dynamics.components import dc_motor

    c = build_alone(dc_motor.Motor, level, PlantParams())
    M = PlantParams().motor
    i, w = 0.8, 50.0
    u = M.R * i + M.K_t * w
    assert u < M.V_supply - 1.0 and i < M.i_max     # inside both limits
    values = {"motor.omega": w, "winding.T": M.T_ref, "motor.i": i, "i_cmd": i, "u": u}
    terms = c.builder.energy["in"]
    (P_in,) = _evaluate([ca.sum1(ca.vertcat(*terms))], values)
    assert P_in == pytest.approx(u * i, rel=1e-9)


def test_motor_speed_state_declares_its_scale():
    """Check: interface — motor.omega [rad/s] starts at 0 and is scaled by 100 rad/s (the order of the pump's
    speeds, which the solver's absolute tolerance is relative to). Kills the nominal mutant 100 → 101 rad/s."""
    from hydrogrip.dynamics.components import dc_motor

    for level in ("ideal", "current-loop", "rl"):
        c = build_alone(dc_motor.Motor, level, PlantParams())
        v = next(s for s in c.builder.states if s.name == "motor.omega")
        assert (v.start, v.nominal) == (0.0, 100.0), level


# ------------------------------------------------------------------------------------------------ finger
def test_finger_parameters_as_declared():
    """Check: interface — the fingers' declared defaults (docs/parameters.md §7.1, §10: J 4e-3 kg·m², damping
    0.14 N·m·s/rad from tan δ = 0.2 at 5 Hz, joint stops at −5° and 150°, …), ranges, open ends and estimate
    flags. Kills finger.py's mutants b_theta 0.14 → 1.14 and eps_stop's upper bound 0.1 → 1.1 rad."""
    from hydrogrip.dynamics.components import finger

    _check_declared(finger.FingerParams, {
        "J_theta": (4e-3, 1e-7, 1.0, True, True), "b_theta": (0.14, 0.0, 100.0, False, True),
        "tau_c": (0.08, 0.0, 10.0, False, True), "thetadot_s": (0.05, 1e-5, 10.0, True, False),
        "theta_min": (math.radians(-5.0), -1.0, 0.5, False, True),
        "theta_max": (math.radians(150.0), 0.5, 4.0, False, True),
        "k_stop": (4000.0, 1e-3, 1e7, True, True), "b_stop": (6.0, 0.0, 1e4, False, True),
        "eps_stop": (1e-5, 1e-8, 0.1, True, False)})


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 8])
def test_mirror_groups_pair_the_fingers_symmetric_about_finger_one(n):
    """Source: analytic — fingers at azimuth 2π j/n mirrored about finger 1: j and n − j share a group, j = 0 and
    (even n) j = n/2 are their own mirror images. The counts are derived here from that pairing, by listing the
    fingers. Kills finger.py's ``1 if (j == 0 or 2j == n) else 2`` negated."""
    from hydrogrip.dynamics.components import finger

    groups = {}
    for j in range(n):
        groups.setdefault(min(j, n - j) if j else 0, []).append(j)
    want = [len(groups[k]) for k in sorted(groups)]
    assert finger.finger_groups(n, "mirror") == want
    assert finger.finger_groups(n, "n-fingers") == [1] * n


def test_finger_states_start_straight_and_name_each_finger():
    """Check: interface — every bend state starts at 0 rad (straight; the operating point replaces it) with a
    1 rad scale, and at the n-finger rung each finger's angle output names its finger. Kills finger.py's start
    mutant 0 → −1 rad and the description's ``pre[:-1]`` → ``pre[:-2]``."""
    from hydrogrip.dynamics.components import finger

    for level in ("lumped", "n-fingers", "mirror"):
        c = build_alone(finger.Fingers, level, PlantParams())
        bends = [(v.start, v.nominal) for v in c.builder.states if v.name.endswith(".theta")]
        assert bends and set(bends) == {(0.0, 1.0)}, level
    c = build_alone(finger.Fingers, "n-fingers", PlantParams())
    desc = {v.name: v.description for v in c.builder.outputs if v.name.endswith(".angle")}
    assert desc == {f"finger{k}.angle": f"bend angle of finger{k}" for k in (1, 2, 3, 4)}


def test_hinge_losses_are_damping_and_coulomb_friction_times_the_rate():
    """Source: analytic — away from the joint stops the fingers dissipate (b ω + τ_c tanh(ω/ω_s)) ω [W] (the
    totals over the n fingers, the smooth Coulomb sign), written out from the parameters; ≥ 0 for either sign
    of ω. Kills finger.py's ``count * friction * rate`` → ``/ rate`` of the loss."""
    from hydrogrip.dynamics.components import finger

    c = build_alone(finger.Fingers, "lumped", PlantParams())
    F = PlantParams().finger
    for w in (-0.7, 0.02, 0.3, 2.0):
        (loss,) = _evaluate([ca.sum1(ca.vertcat(*c.builder.energy["loss"]))],
                            {"finger.theta": math.radians(60.0), "finger.omega": w})
        want = (F.b_theta * w + F.tau_c * math.tanh(w / F.thetadot_s)) * w
        assert loss == pytest.approx(want, rel=1e-9)
        assert loss >= 0.0


# ------------------------------------------------------------------------------------------------ interfaces
def test_port_signature_lists_its_variables_with_units():
    """Check: interface — a port's signature (what the assembly prints when two kinds do not match) is its kind
    and its variables with their SI units, as docs/architecture.md's port table gives them. Kills interfaces.py's
    ``"kind: " + …`` → ``-`` in Port.signature."""
    from hydrogrip.dynamics.components.interfaces import Port

    assert Port("hydraulic").signature() == "hydraulic: p [Pa], q [m3/s]"
    assert Port("rotational").signature() == "rotational: omega [rad/s], tau [N.m], J [kg.m2]"


def test_bound_text_for_each_kind_of_range():
    """Check: interface — the valid range in words (the domain check's error message): one-sided ``≥``/``>``,
    ``≤``/``<``, two-sided with brackets that show open ends. Kills interfaces.py's ``lo == -inf`` → ``lo == inf``
    and ``")" if hi_open`` → ``if not hi_open`` in Variable.bound_text."""
    from hydrogrip.dynamics.components.interfaces import Variable

    inf = float("inf")
    assert Variable("v", "m3", "", lo=0.0, lo_open=True).bound_text() == "> 0 m3"
    assert Variable("v", "m3", "", lo=0.0).bound_text() == "≥ 0 m3"
    assert Variable("i", "A", "", lo=-inf, hi=5.0).bound_text() == "≤ 5 A"
    assert Variable("i", "A", "", lo=-inf, hi=5.0, hi_open=True).bound_text() == "< 5 A"
    assert Variable("x", "m", "", lo=0.0, hi=2.0, hi_open=True).bound_text() == "[0, 2) m"
    assert Variable("x", "m", "", lo=0.0, hi=2.0, lo_open=True).bound_text() == "(0, 2] m"


def test_a_state_declared_without_bounds_is_unbounded():
    """Check: interface — Context.state's default bounds are (−∞, +∞): the motor's speed may take either sign
    and is not in the domain check. Kills interfaces.py's default ``lo=-inf`` → ``lo=+inf``."""
    from hydrogrip.dynamics.components import dc_motor

    c = build_alone(dc_motor.Motor, "current-loop", PlantParams())
    v = next(s for s in c.builder.states if s.name == "motor.omega")
    assert (v.lo, v.hi, v.bounded) == (-math.inf, math.inf, False)
    assert not v.violated(-1e6) and not v.violated(1e6)


# ------------------------------------------------------------------------------------------------ ball
@pytest.fixture(scope="module")
def body_model():
    return PlantModel(Fidelity.named("standard", object="body", oil="air"))


def test_lifted_ball_rests_with_the_bristle_inside_the_cone(body_model):
    """Source: analytic — the 2 kg ball held at 46° with its support removed: the pre-sliding deflection that
    the rest closure gives, z = z_s (1 − e^(−|ds|/z_s)) sign ds, stays inside |z| < z_s, and at rest (ż = 0) the
    LuGre friction is the bristle's spring alone, F_t = μ_s F_n z/z_s (written out here from the parameters);
    the support carries nothing. Kills ball.py's rest closure ``(1 − support) * presliding`` → ``/ presliding``."""
    m = body_model
    x, u = m.operating_point(math.radians(46.0), **{"object.support": 0.0})
    y = m.outputs_at(x, u)
    z, z_s, mu_s = x[m.index("x", "contact.z")], m.params.ball.z_s, m.params.gripper.mu_f
    assert 0.0 < abs(z) < z_s
    assert y["contact.F_t"] == pytest.approx(mu_s * y["contact.F_n"] * z / z_s, rel=1e-9)
    assert y["object.support_force"] == 0.0
    assert np.max(np.abs(m.derivatives(x, u)[[m.index("x", "object.v"), m.index("x", "finger.omega")]])) < 1e-9


def test_bristle_out_of_contact_relaxes_on_its_time_constant(body_model):
    """Source: analytic — with the fingers open (10°, no pad touching the ball on its support) a bristle
    deflection z decays as ż = −z/τ_z (τ_z = 10 ms), written out here. Kills ball.py's ``-z / tau_z`` →
    ``-z * tau_z``."""
    m = body_model
    x, u = m.operating_point(math.radians(10.0), **{"object.support": 1.0, "object.y_support": 0.122})
    assert m.outputs_at(x, u)["object.contacts"] == 0.0
    x[m.index("x", "contact.z")] = 5e-5
    zd = m.derivatives(x, u)[m.index("x", "contact.z")]
    assert zd == pytest.approx(-5e-5 / m.params.ball.tau_z, rel=1e-12)


def test_ball_friction_coefficient_range_as_declared():
    """Check: interface — the ball's kinetic friction coefficient 0.7 in [0, 5] (the one declaration the CLI and
    the FMU read); every bound refuses beyond it. Kills ball.py's mutant of mu_k's upper bound 5 → 6."""
    from hydrogrip.dynamics.components import ball

    s = ball.BallParams.spec("mu_k")
    assert (ball.BallParams().mu_k, s["lo"], s["hi"]) == (0.7, 0.0, 5.0)
    assert ball.BallParams(mu_k=5.0).mu_k == 5.0
    for bad in (-1e-12, 5.0 * (1 + 1e-12)):
        with pytest.raises(ParameterError):
            ball.BallParams(mu_k=bad)


def test_closing_fingers_press_the_held_ball_harder_by_the_hunt_crossley_factor(body_model):
    """Source: independent — F_n = f_e(δ) (1 + c δ̇) (Hunt–Crossley): with the ball held still and the fingers
    closing at ω, δ̇ = (dδ/dθ) ω, where dδ/dθ is a central difference of the penetration output at θ ± h (the
    positions alone, not the model's velocity chain rule); F_n(ω)/F_n(0) − 1 is compared with c δ̇. Kills
    ball.py's relative velocity ``vcx - vpx`` → ``vcx + vpx``."""
    m = body_model
    x, u = m.operating_point(math.radians(46.0), **{"object.support": 0.0})
    ith, iw = m.index("x", "finger.theta"), m.index("x", "finger.omega")

    def at(dth=0.0, w=0.0):
        xx = x.copy()
        xx[ith] += dth
        xx[iw] = w
        return m.outputs_at(xx, u)

    h, w = 1e-6, 0.05
    ddelta = (at(h)["contact.penetration"] - at(-h)["contact.penetration"]) / (2 * h)
    assert ddelta > 0                                      # closing presses into the ball
    ratio = at(0.0, w)["contact.F_n"] / at()["contact.F_n"] - 1.0
    assert ratio == pytest.approx(m.params.ball.c_hc * ddelta * w, rel=1e-5)


def test_lifted_ball_start_guess_is_at_the_pads_not_the_support(body_model):
    """Check: interface — the steady-state solve's start for the ball's height with the support removed is at the
    pads (touching them from above, lowered by the sag), within half a radius of the rest it finds, not at the
    support's height (0 m here). Kills ball.py's guess ``support > 0.5`` → ``support > -0.5``."""
    m = body_model
    th = math.radians(46.0)
    x, u = m.operating_point(th, **{"object.support": 0.0, "object.y_support": 0.0})
    X = np.zeros((m.n_states, 1))
    X[m.index("x", "finger.theta")] = th
    U = u.reshape(-1, 1)
    guess = np.asarray(m._guess_fn(X, U, m.p_nominal)).ravel()
    y_guess = guess[m._guess_names.index("object.y")]
    y_rest = x[m.index("x", "object.y")]
    assert abs(y_guess - y_rest) < 0.5 * m.params.ball.r
    assert y_guess > 0.1 * m.params.ball.r              # the support would put it at ~3e-5 m


# ------------------------------------------------------------------------------------------------ oil_volume
def test_oil_bulk_moduli_as_declared():
    """Check: interface — ISO VG 32's bulk moduli as docs/parameters.md §4–5 give them: the pure oil's 1.6 GPa
    (air level) and the effective 1.35 GPa at 2 MPa with 0.5 % air (constant-bulk level), both in (1e5, 1e11] Pa;
    the air fraction 0.5 % in [0, 0.5]. Kills oil_volume.py's default mutant beta_L 1.6e9 → 1.6e9 + 1 Pa."""
    from hydrogrip.dynamics.components import oil_volume

    _check_declared(oil_volume.OilParams, {
        "beta": (1.35e9, 1e5, 1e11, True, True), "beta_L": (1.6e9, 1e5, 1e11, True, False),
        "alpha0": (0.005, 0.0, 0.5, False, True)})


def test_high_side_oil_state_declares_its_scale():
    """Check: interface — high.V_oil [m³] starts at 0 (the operating point replaces it) and is scaled by 1e-5 m³
    (the order of the high side's ~60 cm³, which the solver's absolute tolerance is relative to), at both
    compressible levels. Kills oil_volume.py's nominal mutant 1e-5 → 1.00001 m³."""
    from hydrogrip.dynamics.components import oil_volume

    for level in ("constant-bulk", "air"):
        c = build_alone(oil_volume.HighSideOil, level, PlantParams())
        v = next(s for s in c.builder.states if s.name == "high.V_oil")
        assert (v.start, v.nominal) == (0.0, 1e-5), level


def test_ball_bristle_damping_default_as_declared():
    """Check: interface — the bristle damping σ1 = 5 s/m per unit normal force (an estimate) in [0, 1e4] s/m.
    Kills ball.py's default mutant sigma1 5 → 6 s/m."""
    from hydrogrip.dynamics.components import ball

    s = ball.BallParams.spec("sigma1")
    assert (ball.BallParams().sigma1, s["lo"], s["hi"], s["estimate"]) == (5.0, 0.0, 1e4, True)


def test_sideways_ball_states_start_centred():
    """Check: interface — with more than one finger group the ball gets a sideways displacement object.X [m]
    (scale 1 cm) and its speed, both starting at 0 (centred, at rest). Kills ball.py's start mutant X 0 → 1 m."""
    m = PlantModel(Fidelity.named("standard", object="body", oil="air", fingers="mirror"))
    got = {v.name: (v.start, v.nominal) for v in m.states if v.name in ("object.X", "object.vX")}
    assert got == {"object.X": (0.0, 0.01), "object.vX": (0.0, 0.1)}


def test_ball_height_retries_are_the_declared_offsets(body_model):
    """Check: interface — the further Newton starts of the ball's height, in order: ±0.2, ±0.5, ±1, ±2 mm, then
    +4 and +8 mm (the native solve, rest_select and the FMU's C take them alike), scaled by the state's nominal.
    Kills ball.py's three mutants of the retry list (−0.2 mm → −1.0002 m, → +0.9998 m; 8 mm → −0.992 m)."""
    m = body_model
    mm = 1e-3
    want = (-0.2 * mm, 0.2 * mm, -0.5 * mm, 0.5 * mm, -1 * mm, 1 * mm, -2 * mm, 2 * mm, 4 * mm, 8 * mm)
    assert m._retries["object.y"] == pytest.approx(want, rel=1e-12)
    nominal = m.states[m.index("x", "object.y")].nominal
    assert [off for _, off in m.op_retries()] == pytest.approx([w / nominal for w in want], rel=1e-12)


def test_contact_geometry_stays_finite_with_the_centre_on_the_pad():
    """Check: interface — a ball centre exactly on the pad (distance 0) gives a finite, zero normal rather than
    0/0: the guard floors the distance at 1e-12 m. Kills ball.py's ``fmax(d, 1e-12)`` → ``fmax(d, −0.999…)``."""
    from hydrogrip.dynamics.components import ball

    P = PlantParams()
    th = math.radians(50.0)
    ax, ay, bx, by, _, _ = ball.pad_kinematics(th, P.w, P.gripper)
    cx, cy = 0.5 * (ax + bx), 0.5 * (ay + by)
    geo = ball.contact_geometry(th, P.w, P.gripper, cx, cy)
    vals = [float(ca.evalf(geo[k])) for k in ("d", "nx", "ny", "tx", "ty")]
    assert all(math.isfinite(v) for v in vals)
    assert abs(vals[0]) < 1e-12 and max(abs(v) for v in vals[1:]) < 1e-3


def test_finger_chamber_flow_is_the_swept_volume_rate():
    """Source: analytic — the fingers' chambers take q = n a² π d θ̇ [m³/s] (each tube's volume a² π (l0 + d θ)
    differentiated in time), written out from Table 1's a and d. Kills finger.py's ``count * A1 * rate`` →
    ``count / A1 * rate``."""
    from hydrogrip.dynamics.components import finger

    c = build_alone(finger.Fingers, "lumped", PlantParams())
    G = PlantParams().gripper
    (q,) = _evaluate([c.defined[("port", "q")]], {"finger.theta": 0.9, "finger.omega": 0.3})
    assert q == pytest.approx(G.n * G.a ** 2 * math.pi * G.d * 0.3, rel=1e-12)


def test_per_finger_angle_outputs_exist_exactly_with_several_groups():
    """Check: interface — one ``fingerK.angle`` output per finger group when there is more than one group (the
    mirror rung at n = 3 has two, n-fingers four), none for the lumped finger. Kills finger.py's three mutants of
    ``len(self.groups) > 1`` (negated, > 2, > 0)."""
    from hydrogrip.dynamics.components import finger

    def angles(level, n):
        p = PlantParams().with_overrides({"gripper.n": n})
        return sorted(v.name for v in build_alone(finger.Fingers, level, p).builder.outputs
                      if v.name.endswith(".angle"))

    assert angles("lumped", 4) == []
    assert angles("mirror", 3) == ["finger1.angle", "finger2.angle"]
    assert angles("n-fingers", 4) == [f"finger{k}.angle" for k in (1, 2, 3, 4)]


def test_motor_datasheet_parameters_as_declared():
    """Check: interface — the maxon EC 45 flat 70 W (24 V) datasheet values the motor cites: 0.573 Ω, 0.301 mH,
    40.4 mN·m/A, 181 g·cm² rotor inertia, 25 °C reference; ranges and open ends as declared. Kills dc_motor.py's
    mutant of J_m's upper bound 1 → 2 kg·m²."""
    from hydrogrip.dynamics.components import dc_motor

    _check_declared(dc_motor.MotorParams, {
        "R": (0.573, 0.0, 100.0, False, False), "L": (0.301e-3, 1e-6, 1.0, True, False),
        "K_t": (40.4e-3, 1e-4, 10.0, True, False), "J_m": (181e-7, 1e-9, 1.0, True, False),
        "T_ref": (25.0 + 273.15, 200.0, 400.0, False, False)})


def test_motor_commands_start_at_zero():
    """Check: interface — the actuator inputs (``i_cmd`` [A] at the ideal and current-loop levels, ``u`` [V] at
    the rl level) start at 0 (the FMU's start value: no drive until commanded), within ±1000. Kills dc_motor.py's
    start mutant of ``u`` 0 → 1 V."""
    from hydrogrip.dynamics.components import dc_motor

    for level, name in (("ideal", "i_cmd"), ("current-loop", "i_cmd"), ("rl", "u")):
        v = next(s for s in build_alone(dc_motor.Motor, level, PlantParams()).builder.inputs if s.name == name)
        assert (v.start, v.lo, v.hi) == (0.0, -1e3, 1e3), level
