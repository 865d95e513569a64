"""Each component at a hand-computed state: derivatives, port flows, torques, pressures, energies.

Components are built alone (:func:`~hydrogrip.dynamics.assembly.build_alone`: a free symbol on every port
variable) and evaluated at their nominal parameters; the expected values are written out from the
equations in the component docstrings (and docs/model.md) with the parameter values, independently of the
CasADi expressions.
"""

from __future__ import annotations

import functools
import math

import casadi as ca
import numpy as np
import pytest

from hydrogrip.dynamics import static_model as sm
from hydrogrip.dynamics.assembly import build_alone
from hydrogrip.dynamics.components import contact, dc_motor, oil_volume, pump, reservoir
from hydrogrip.dynamics.components.interfaces import smooth_abs
from hydrogrip.dynamics.components.limits import softplus
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.symbolic import numeric

G = sm.PAPER
A1 = sm.finger_area(G)                      # a² π d per finger [m³/rad]
OIL = oil_volume.OilParams()
V_NOM = OIL.V_port + OIL.V_line + G.n * G.a ** 2 * math.pi * G.l0


# ----------------------------------------------------------------------------------------------
# pump
# ----------------------------------------------------------------------------------------------
def test_pump_flow_torque_and_losses_at_a_hand_state():
    """Source: analytic — flow, torque and loss written out by hand from the pump's equations."""
    P = pump.PumpParams()
    c = build_alone(pump.Pump, "leakage", PlantParams())
    omega, p_a, p_b = c.ports["shaft"].omega, c.ports["a"].p, c.ports["b"].p
    loss = sum(c.builder.energy["loss"])
    w, pa, pb, nuv = 100.0, 1.0e5, 2.1e6, 70e-6
    # the leakage reads the oil's viscosity (Walther curve at oil.T; default: the temperature of 70 cSt)
    assert oil_volume.OilParams().nu == pytest.approx(nuv, rel=1e-13)
    d = c.defined
    Q, qb, t, L = c.evaluate([omega, p_a, p_b], [d["a", "q"], d["b", "q"], d["shaft", "tau"], loss], [w, pa, pb])
    dp = pb - pa
    K_l = P.K_leak * P.nu_ref / nuv                              # 1.142857e-13 m³/(s·Pa)
    assert K_l == pytest.approx(2.5e-13 * 32 / 70, rel=1e-13)
    Q_hand = P.D_r * w - K_l * dp                                 # 3.183e-6 − 2.286e-7 m³/s
    abs_dp = math.sqrt(dp ** 2 + P.dp_s ** 2) - P.dp_s
    tau_loss = P.b_p * w + (P.T_c + P.C_f * P.D_r * abs_dp) * math.tanh(w / P.omega_s)
    assert Q == pytest.approx(Q_hand, rel=1e-13)
    assert qb == pytest.approx(-Q_hand, rel=1e-13)               # what leaves port a arrives at port b
    assert t == pytest.approx(P.D_r * dp + tau_loss, rel=1e-13)
    # the losses are what the shaft puts in minus the hydraulic power delivered
    assert L == pytest.approx(t * w - Q * dp, rel=1e-12)
    assert L > 0
    # mechanical efficiency tends to η_m = 1/(1 + C_f) = 0.85 (docs/parameters.md §2) once Δp dominates T_c
    (t_hi,) = c.evaluate([omega, p_a, p_b], [d["shaft", "tau"]], [w, 0.0, 1e9])
    # the rotor inertia rides on the shaft to the motor
    assert c.evaluate([omega], [d["shaft", "J"]], [0.0])[0] == P.J_p
    assert P.D_r * 1e9 / t_hi == pytest.approx(1 / (1 + P.C_f), rel=1e-3)


def test_pump_ideal_has_no_leakage_and_no_loss():
    """Source: analytic — an ideal pump: Q = D ω, τ = D Δp."""
    c = build_alone(pump.Pump, "ideal", PlantParams())
    omega, p_a, p_b = c.ports["shaft"].omega, c.ports["a"].p, c.ports["b"].p
    Q, t = c.evaluate([omega, p_a, p_b], [c.defined["a", "q"], c.defined["shaft", "tau"]], [-50.0, 3e4, 1.5e6])
    D_r = pump.PumpParams().D_r
    assert Q == pytest.approx(-50.0 * D_r, rel=1e-15)
    assert t == pytest.approx(D_r * (1.5e6 - 3e4), rel=1e-15)
    assert not c.builder.energy["loss"]
    # the ideal pump uses neither leakage nor friction parameters (nor the oil's viscosity)
    assert sorted(c.builder.params) == ["pump.D_r", "pump.J_p"]


def test_pump_volumetric_efficiency_of_the_estimate():
    """K_leak is chosen for η_v = 0.9 at 4 MPa and ν_ref (docs/parameters.md §2) at the rated 3000 rpm.

    Source: analytic — η_v = 1 − K_leak Δp/(D ω) = 0.90 at 4 MPa and 3000 rpm, the design target of the leakage
    estimate.
    """
    P = pump.PumpParams()
    w = 3000 * 2 * math.pi / 60
    eta_v = 1 - P.K_leak * 4e6 / (P.D_r * w)
    assert eta_v == pytest.approx(0.90, abs=0.005)


# ----------------------------------------------------------------------------------------------
# motor
# ----------------------------------------------------------------------------------------------
class _MotorAlone:
    """The motor built alone, its shaft loaded by a torque ``tau_load`` (the pump's, on the pump) and an
    inertia of 1e-6 kg m² (the pump rotor): the flange sees ``tau = −tau_load``."""

    def __init__(self, level):
        self.c = build_alone(dc_motor.Motor, level, PlantParams())
        f = self.c.ports["flange"]
        self.x, self.u = self.c.builder.x, self.c.builder.u
        self.tau_load = f.tau
        T = self.c.ports["winding"].T       # the winding at its reference temperature (thermal level off)
        T_ref = PlantParams().motor.T_ref
        sub = lambda e: ca.substitute(ca.substitute(e, f.J, ca.SX(1e-6)), T, ca.SX(T_ref))  # noqa: E731
        self.xdot = [sub(e) for e in self.c.xdot()]
        self.energy = {k: [sub(e) for e in v] for k, v in self.c.builder.energy.items()}

    def evaluate(self, syms, exprs, values):
        # syms end with the load torque on the pump; the flange carries minus that
        vals = list(values[:-1]) + [-values[-1]]
        return self.c.evaluate(syms, exprs, vals)


def _motor(level):
    m = _MotorAlone(level)
    return m, dc_motor.MotorParams(), m.tau_load, m.xdot


@pytest.mark.parametrize("i_cmd, i_expected", [(3.0, 3.0), (10.0, 8.0), (-12.0, -8.0)])
def test_current_loop_first_order_lag_and_clip(i_cmd, i_expected):
    """Check: consistency — the first-order current lag and the clipped command re-typed from the documented equation."""
    b, M, tau_load, xdot = _motor("current-loop")
    i, w = 2.0, 50.0
    vals = [w, i, i_cmd, 0.03]          # states motor.omega, motor.i; input i_cmd; load torque
    syms = b.x + b.u + [tau_load]
    wdot, idot = b.evaluate(syms, xdot, vals)
    assert idot == pytest.approx((i_expected - i) / M.tau_i, rel=1e-14)
    tau_f = M.b_m * w + M.T_c * math.tanh(w / M.omega_s)
    assert wdot == pytest.approx((M.K_t * i - tau_f - 0.03) / (M.J_m + 1e-6), rel=1e-13)


def test_rl_armature_and_back_emf():
    """Source: analytic — L di/dt = u − R i − K_e ω, stall current u/R, and P_in = u i written out by hand."""
    b, M, tau_load, xdot = _motor("rl")
    i, w, u = 1.5, 200.0, 12.0
    syms = b.x + b.u + [tau_load]
    wdot, idot = b.evaluate(syms, xdot, [w, i, u, 0.0])
    assert idot == pytest.approx((u - M.R * i - M.K_t * w) / M.L, rel=1e-13)
    # stall: back-EMF zero, steady current u/R (3 V: 5.2 A, inside the drive's 8 A current limit)
    _, idot0 = b.evaluate(syms, xdot, [0.0, 3.0 / M.R, 3.0, 0.0])
    assert abs(idot0) < 1e-9
    # no-load speed: u = K_e ω + R i with friction current
    P_in, P_loss = (sum(b.energy[k]) for k in ("in", "loss"))
    pin, ploss = b.evaluate(syms, [P_in, P_loss], [w, i, u, 0.0])
    assert pin == pytest.approx(u * i)
    assert ploss == pytest.approx(M.R * i * i + (M.b_m * w + M.T_c * math.tanh(w / M.omega_s)) * w)


@functools.lru_cache(maxsize=1)
def _rl_rhs():
    """(ẋ(omega, i, u, load) as one CasADi function, its parameter values, MotorParams) of the rl motor alone."""
    b, M, tau_load, xdot = _motor("rl")
    syms = b.x + b.u + [tau_load]
    return ca.Function("f", [ca.vertcat(*syms), ca.vertcat(*b.c.p)], [ca.vertcat(*xdot)]), b.c.p_values, M


@pytest.mark.parametrize("u", [2.0, 4.5, 24.0, -24.0, 100.0])
def test_rl_locked_rotor_settles_at_the_drive_current_limit(u):
    """A locked rotor (ω = 0) under a constant terminal-voltage command: the armature alone settles at
    u_c/R (u_c = the command within the 24 V supply); the drive's current limiter caps it at ±i_max = 8 A,
    reached on the limiter's first-order lag τ_i once the armature's own rise has got there.

    Source: analytic — locked rotor, i(∞) = sign(u) min(|clip(u, ±V_supply)|/R, i_max); integrated by scipy.
    """
    from scipy.integrate import solve_ivp

    f, p_values, M = _rl_rhs()
    didt = lambda t, y: [float(f([0.0, y[0], u, 0.0], p_values)[1])]  # noqa: E731  (load torque 0: the
    #                                     locked rotor's speed is held at 0, only the current is integrated)
    sol = solve_ivp(didt, (0.0, 0.02), [0.0], method="Radau", rtol=1e-10, atol=1e-12)   # 38 L/R, 67 τ_i
    u_c = max(-M.V_supply, min(M.V_supply, u))
    expected = math.copysign(min(abs(u_c) / M.R, M.i_max), u)
    assert sol.y[0, -1] == pytest.approx(expected, rel=1e-9)
    if abs(u_c) / M.R > M.i_max:   # inside the limit the limiter's loop, di/dt = (i_max − i)/τ_i, exactly
        i = 0.9 * expected
        assert didt(0.0, [i])[0] == pytest.approx((expected - i) / M.tau_i, rel=1e-12)


def test_ideal_motor_zero_input_is_a_rest_state():
    """Check: consistency — zero torque, zero acceleration; the clipped current gives K_t i_max/J."""
    b, M, tau_load, xdot = _motor("ideal")
    (wdot,) = b.evaluate(b.x + b.u + [tau_load], xdot, [0.0, 0.0, 0.0])
    assert wdot == 0.0
    (wdot,) = b.evaluate(b.x + b.u + [tau_load], xdot, [0.0, 20.0, 0.0])   # clipped to 8 A
    assert wdot == pytest.approx(M.K_t * M.i_max / (M.J_m + 1e-6), rel=1e-14)


# ----------------------------------------------------------------------------------------------
# oil
# ----------------------------------------------------------------------------------------------
def _oil_fns(level, ps=OIL):
    sp = ca.SX.sym("p")
    dv = ca.SX.sym("dV")
    q = numeric(ps)
    Gp = oil_volume.compression(level, q, sp, V_NOM)
    return (ca.Function("G", [sp], [Gp]), ca.Function("p", [dv], [oil_volume.pressure_linear(level, q, dv, V_NOM)]),
            ca.Function("beta", [sp], [V_NOM / ca.jacobian(Gp, sp)]),
            ca.Function("E", [sp], [oil_volume.energy(level, q, sp, V_NOM)]),
            ca.Function("dEdp", [sp], [ca.jacobian(oil_volume.energy(level, q, sp, V_NOM), sp) - sp * ca.jacobian(Gp, sp)]))


@pytest.mark.parametrize("level", ["constant-bulk", "air"])
@pytest.mark.parametrize("p", [-5e4, -1.0, 0.0, 1e-3, 1e3, 5e5, 2e6, 4e6, 2e7])
def test_oil_pressure_inverts_the_compression_volume(level, p):
    """Check: consistency — p(G(p)) = p and dE/dp = p G'(p) (stored energy is ∫ p dG)."""
    Gf, pf, _, Ef, dEf = _oil_fns(level)
    dV = float(Gf(p))
    assert float(pf(dV)) == pytest.approx(p, rel=1e-12, abs=1e-9)
    # the stored energy is ∫ p dG: dE/dp = p G'(p); E(0) = 0
    assert float(dEf(p)) == pytest.approx(0.0, abs=1e-9 * max(1.0, abs(p)) * V_NOM / 1e8)
    assert float(Ef(0.0)) == 0.0
    assert float(Ef(p)) >= 0.0


def test_constant_bulk_capacitance():
    """Source: analytic — β_e = β and E = V p²/(2β) for a constant bulk modulus."""
    Gf, pf, bf, Ef, _ = _oil_fns("constant-bulk")
    assert float(bf(2e6)) == pytest.approx(OIL.beta, rel=1e-15)
    assert float(Ef(2e6)) == pytest.approx(0.5 * V_NOM / OIL.beta * 4e12, rel=1e-14)


@pytest.mark.parametrize("p_gauge, table_MPa", [(0.5e6, 494.0), (2.0e6, 1352.0)])
def test_air_bulk_modulus_against_the_simscape_table(p_gauge, table_MPa):
    """docs/parameters.md §5.2 (E_L = 1.6 GPa, α0 = 0.005, n = 1): 494 MPa at 0.5 MPa, 1352 MPa at 2 MPa.

    The hose term is switched off (V_line = 0) to compare the oil alone. Our G(p) counts the air volume
    in the compression but not in the mixture volume, so β_e differs from the Simscape mixture formula by
    the factor 1 + α0 p_a/(p_a + p) ≤ 1.0011 here; the table is rounded to 1 MPa.

    Source: independent — the published Simscape mixture-model values 494 MPa at 0.5 MPa and 1352 MPa at 2 MPa.
    """
    ps = OIL.replace(V_line=0.0)
    global V_NOM
    saved = V_NOM
    try:
        V_NOM = ps.V_port + G.n * G.a ** 2 * math.pi * G.l0
        _, _, bf, _, _ = _oil_fns("air", ps)
        beta = float(bf(p_gauge))
    finally:
        V_NOM = saved
    pa, a0, EL = ps.p_atm, ps.alpha0, ps.beta_L
    simscape = EL * (1 + a0 * pa / (pa + p_gauge)) / (1 + a0 * pa * EL / (pa + p_gauge) ** 2)
    assert simscape / 1e6 == pytest.approx(table_MPa, abs=1.0)
    assert beta == pytest.approx(simscape / (1 + a0 * pa / (pa + p_gauge)), rel=1e-12)
    assert beta / 1e6 == pytest.approx(table_MPa, rel=2e-3)


def test_air_bulk_modulus_rises_with_pressure_towards_the_series_limit():
    """Source: analytic — the series-compliance limits at p → 0 and p → ∞."""
    _, _, bf, _, _ = _oil_fns("air")
    betas = [float(bf(p)) for p in (0.0, 1e5, 5e5, 2e6, 4e6, 1e8)]
    assert all(b2 > b1 for b1, b2 in zip(betas, betas[1:]))
    c1 = V_NOM / OIL.beta_L + OIL.V_line / OIL.beta_line
    assert betas[-1] == pytest.approx(V_NOM / c1, rel=1e-3)          # air fully compressed
    assert betas[0] == pytest.approx(V_NOM / (c1 + OIL.alpha0 * V_NOM / OIL.p_atm), rel=1e-12)


# ----------------------------------------------------------------------------------------------
# reservoir
# ----------------------------------------------------------------------------------------------
def _membrane():
    V = ca.SX.sym("V")
    return (ca.Function("pm", [V], [sm.membrane_pressure(V, G)]),
            ca.Function("W", [V], [sm.reservoir_strain_energy(V, G)]),
            ca.Function("lam", [V], [sm.reservoir_stretch(V, G)]))


def _v_unstretched():
    """Volume at which the sheet's stretch is 1 (p_m = 0): below it Ramanujan's perimeter makes λ_r < 1."""
    from scipy.optimize import brentq
    _, _, lam = _membrane()
    return brentq(lambda v: float(lam(v)) - 1.0, 1e-9, 5e-6, xtol=1e-18)


@pytest.mark.parametrize("V_cm3", [0.05, 0.5, 2.0, 8.0, 17.8, 40.0, 200.0, 800.0])
def test_membrane_pressure_is_the_derivative_of_the_strain_energy(V_cm3):
    """Source: independent — central differences of the membrane strain energy W_r(V)."""
    pm, W, _ = _membrane()
    V = V_cm3 * 1e-6
    h = V * 1e-5
    fd = (float(W(V + h)) - float(W(V - h))) / (2 * h)
    assert float(pm(V)) == pytest.approx(fd, rel=1e-6, abs=1e-3)


def test_membrane_pressure_on_both_sides_of_the_unstretched_volume_and_no_peak():
    """p_m < 0 below V(λ_r = 1) (a Ramanujan-perimeter artefact, λ_r(0) = 0.9959), > 0 above, and rising.

    A balloon-like pressure peak might be expected. With the paper's half-ellipsoid cap of fixed base
    radius (V = 2πR²h/3, λ_r = L(h)/2R) the stretch grows linearly in V for large V, so
    p_m = μ_sr (2λ − 2λ⁻⁵) πR²t dλ/dV keeps rising: there is no peak at any volume (checked up to
    1 litre, 56 × V0). A sphere (V ∝ λ³) would have one.

    Source: analytic — λ_r(0) = π(3 − √3)/4 and the monotone rise of the paper's reservoir model.
    """
    pm, _, lam = _membrane()
    v1 = _v_unstretched()
    assert float(lam(0.0)) == pytest.approx(math.pi / 4 * (3 - math.sqrt(3)), rel=1e-12)
    assert v1 == pytest.approx(0.950e-6, rel=1e-3)          # 0.95 cm³, 5 % of V0
    assert float(pm(0.5 * v1)) < 0 < float(pm(2 * v1))
    assert abs(float(pm(v1))) < 1e-6
    V = np.linspace(v1, 1e-3, 4000)
    p = np.array([float(pm(v)) for v in V])
    assert np.all(np.diff(p) > 0)
    # operating range (V0 = 17.8 cm³ down to empty): 0 … 98 kPa
    assert float(pm(G.V0)) == pytest.approx(98.4e3, rel=0.01)


@pytest.mark.parametrize("theta_deg", [0.0, 10.0, 40.0, 70.0, 120.0, 200.0])
def test_membrane_pressure_consistent_with_zeta_r(theta_deg):
    """−n a²π d · p_m(V0 − n a²π d θ) = μ_sr ζ_r(θ) (the paper's ΔW_r term, eq. (18)).

    Source: analytic — −n a²πd · p_m(V(θ)) = μ_sr ζ_r(θ) (chain rule with the paper's eq. 15).
    """
    th = math.radians(theta_deg)
    pm, _, _ = _membrane()
    ths = ca.SX.sym("th")
    zr = float(ca.Function("zr", [ths], [sm.zeta_r(ths, G)])(th))
    V = G.V0 - G.n * A1 * th
    assert -G.n * A1 * float(pm(V)) == pytest.approx(G.mu_sr * zr, rel=1e-12)


def test_tank_reservoir_holds_its_pressure():
    """Source: analytic — an ideal tank keeps its pressure and receives the power p q."""
    c = build_alone(reservoir.Reservoir, "tank", PlantParams(reservoir=reservoir.ReservoirParams(p_tank=2e4)))
    V, q = c.builder.x[0], c.ports["port"].q
    dV, pt, Pobj = c.evaluate([V, q], [c.builder.xdot["reservoir.V"], c.defined["port", "p"],
                                       sum(c.builder.energy["object"])], [1e-5, 3e-6])
    assert (dV, pt) == (3e-6, 2e4)
    assert Pobj == pytest.approx(2e4 * 3e-6)      # the tank receives p q
    # its hard bound is declared with the state: V > 0
    v = c.builder.states[0]
    assert (v.lo, v.lo_open) == (0.0, True) and bool(v.violated(0.0)) and not bool(v.violated(1e-12))


# ----------------------------------------------------------------------------------------------
# contact
# ----------------------------------------------------------------------------------------------
def test_contact_is_smooth_unilateral_and_shares_the_weight():
    """Check: consistency — the softplus penalty re-typed from the documented law; F_y = (m g + F_d)/n (the paper's eq.
    24)."""
    ob = contact.ObjectParams(m=8.0, theta_c=math.radians(40))
    q = numeric(ob)
    th = ca.SX.sym("th")
    Fd = ca.SX.sym("Fd")
    Fx, Fy, x, y, Jx, Jy = contact.tip_forces("weight-contact", q, G, th, sm.WEIGHTS["fem"], Fd)
    f = ca.Function("f", [th, Fd], [Fx, Fy, x])
    xc = float(f(ob.theta_c, 0)[2])
    for deg in (20.0, 39.0, 40.0, 41.0, 45.0, 60.0):
        fx, fy, x_tip = (float(v) for v in f(math.radians(deg), 12.0))
        delta = xc - x_tip                               # penetration (tip inside the object surface)
        assert fy == pytest.approx((8.0 * G.g + 12.0) / G.n, rel=1e-15)
        assert fx == pytest.approx(ob.k_c * ob.eps_c * math.log1p(math.exp(delta / ob.eps_c)), rel=1e-12)
        if delta > 20 * ob.eps_c:
            assert fx == pytest.approx(ob.k_c * delta, rel=1e-6)        # linear spring when pressed
        if delta < -20 * ob.eps_c:
            assert 0 < fx < 1e-8 * ob.k_c * ob.eps_c * 1e3              # separated: no force
    assert float(f(ob.theta_c, 0)[0]) == pytest.approx(ob.k_c * ob.eps_c * math.log(2), rel=1e-12)
    # no object: no forces
    Fx0, Fy0, *_ = contact.tip_forces("none", q, G, 0.7, sm.WEIGHTS["fem"], 5.0)
    assert (Fx0, Fy0) == (0.0, 0.0)


def test_smooth_helpers():
    """Source: analytic — log1p/hypot closed forms of softplus and the smooth |·|."""
    z = ca.SX.sym("z")
    f = ca.Function("f", [z], [softplus(z), smooth_abs(z, 2.0)])
    for v in (-800.0, -3.0, 0.0, 3.0, 800.0):
        sp, sa = (float(o) for o in f(v))
        assert sp == pytest.approx(math.log1p(math.exp(-abs(v))) + max(v, 0.0), rel=1e-15)
        assert sa == pytest.approx(math.hypot(v, 2.0) - 2.0, rel=1e-15)


# ----------------------------------------------------------------------------------------------
# fingers (through the assembled plant: the finger equations need the high node)
# ----------------------------------------------------------------------------------------------
def test_lumped_finger_acceleration_at_a_hand_state():
    """(J/n) θ̈ = A1 p_h − μ_sf ζ_f(θ) + L − (b/n) θ̇ − (τ_c/n) tanh(θ̇/θ̇_s), with the static model's ζ_f.

    Check: consistency — the finger torque balance re-typed from the documented equation, with the static model's ζ_f.
    """
    m = PlantModel(Fidelity.named("standard", object="none"))
    S = sm.StaticModel()
    F = m.params.finger
    th, rate, p_h = math.radians(55.0), 0.3, 1.1e6
    V_h = OIL.V_port + OIL.V_line + G.n * G.a ** 2 * math.pi * (G.l0 + G.d * th)
    x = np.zeros(m.n_states)
    x[m.index("x", "finger.theta")] = th
    x[m.index("x", "finger.omega")] = rate
    x[m.index("x", "high.V_oil")] = V_h + V_NOM / OIL.beta * p_h      # compression volume C p_h
    x[m.index("x", "reservoir.V")] = 1.2e-5
    xd = m.derivatives(x, m.input_vector())
    n = G.n
    torque = A1 * p_h - G.mu_sf * float(S.zeta_f(th)) - F.b_theta / n * rate - F.tau_c / n * math.tanh(rate / F.thetadot_s)
    assert xd[m.index("x", "finger.theta")] == rate
    assert xd[m.index("x", "finger.omega")] == pytest.approx(torque / (F.J_theta / n), rel=1e-9)
    assert m.outputs_at(x, m.input_vector())["p_high"] == pytest.approx(p_h, rel=1e-9)


def test_quasi_static_finger_pressure_is_the_static_balance():
    """Minimal rung: p_high − p_low = P(θ, m, F_x) of eq. (25) at any state, and
    θ̇ = q_pump/(n A1).

    Source: paper — the minimal rung's Δp is the paper's balance, eq. (25), at any state; θ̇ = Q/(n A1) from eq. (2).
    """
    P = PlantParams().with_overrides({"object.m": 6.0, "object.theta_c": math.radians(50)})
    m = PlantModel(Fidelity.named("minimal", object="weight-contact"), P)
    S = sm.StaticModel()
    D_r = m.params.pump.D_r
    for deg, w in ((30.0, 0.0), (52.0, 80.0), (75.0, -40.0)):
        x = np.zeros(m.n_states)
        x[m.index("x", "finger.theta")] = math.radians(deg)
        x[m.index("x", "reservoir.V")] = G.V0 - G.n * A1 * math.radians(deg)
        x[m.index("x", "motor.omega")] = w
        u = m.input_vector(i_cmd=1.0, F_d=0.0)
        y = m.outputs_at(x, u)
        assert y["dp"] == pytest.approx(float(S.pressure(math.radians(deg), 6.0, y["contact.F_x"])), rel=1e-12)
        K_l = m.params.pump.K_leak * m.params.pump.nu_ref / m.params.oil.nu
        xd = m.derivatives(x, u)
        assert xd[m.index("x", "finger.theta")] == pytest.approx((D_r * w - K_l * y["dp"]) / (G.n * A1), rel=1e-12)
        assert xd[m.index("x", "reservoir.V")] == pytest.approx(-(D_r * w - K_l * y["dp"]), rel=1e-12)
