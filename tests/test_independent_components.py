"""Each component alone against its equations written out here with ``math`` (not the CasADi expressions).

The components are built alone (:func:`~hydrogrip.dynamics.assembly.build_alone`: a free symbol on every
port variable) at their nominal parameters and evaluated at hand-picked states; the expected values are
the documented equations (the component docstrings, docs/model.md) typed out with the parameter values.
Each test also kills mutants of the component's source (benchmarks/results/mutation.md).
"""

from __future__ import annotations

import math

import casadi as ca
import pytest

from hydrogrip.dynamics.assembly import build_alone
from hydrogrip.dynamics.components import (contact, dc_motor, hose, interfaces, limits, motor_thermal, pump,
                                           relief_valve, reservoir, sensors, viscosity)
from hydrogrip.dynamics.components.oil_volume import OilParams
from hydrogrip.dynamics.plant import PlantParams

P_PUMP = pump.PumpParams()
M = dc_motor.MotorParams()
NU = OilParams().nu                          # the oil's viscosity at its default temperature [m²/s]


class Alone:
    """A component built alone, evaluated by the names of its symbols (ports ``port.var``, states, inputs)."""

    def __init__(self, cls, level, params=None):
        self.c = build_alone(cls, level, params or PlantParams())
        b = self.c.builder
        self.syms = {}
        for pn, ns in self.c.ports.items():
            for v, s in vars(ns).items():
                self.syms[f"{pn}.{v}"] = s
        for s in b.x + b.u:
            self.syms[s.name()] = s

    def __call__(self, exprs, **values):
        names = list(self.syms)
        vals = [float(values.get(n.replace(".", "_"), 0.0)) for n in names]
        f = ca.Function("f", [ca.vertcat(*self.syms.values()), ca.vertcat(*self.c.p)], [ca.vertcat(*exprs)])
        return [float(v) for v in f(vals, self.c.p_values).full().ravel()]

    def out(self, name):
        b = self.c.builder
        return b.y[[o.name for o in b.outputs].index(name)]

    def der(self, name):
        return self.c.builder.xdot[name]

    def defined(self, port, var):
        return self.c.defined[port, var]

    def energy(self, kind):
        return sum(self.c.builder.energy[kind])


def _softplus(z):
    return max(z, 0.0) + math.log1p(math.exp(-abs(z)))


def _soft_clip(v, lo, hi, eps):
    return v - eps * _softplus((v - hi) / eps) + eps * _softplus((lo - v) / eps)


# ------------------------------------------------------------------------------------------------- pump
def test_ideal_pump_flow_is_displacement_times_speed():
    """Source: analytic — ideal pump: Q = D_r ω drawn in at a and delivered at b."""
    p = Alone(pump.Pump, "ideal")
    qa, qb = p([p.defined("a", "q"), p.defined("b", "q")], shaft_omega=314.0, a_p=1e5, b_p=3e6)
    assert qa == pytest.approx(P_PUMP.D_r * 314.0, rel=1e-14)
    assert qb == pytest.approx(-P_PUMP.D_r * 314.0, rel=1e-14)


def test_ideal_pump_torque_is_displacement_times_pressure_rise():
    """Source: analytic — ideal pump: τ = D_r (p_b − p_a), no loss."""
    p = Alone(pump.Pump, "ideal")
    (tau,) = p([p.defined("shaft", "tau")], shaft_omega=50.0, a_p=2e4, b_p=2.5e6)
    assert tau == pytest.approx(P_PUMP.D_r * (2.5e6 - 2e4), rel=1e-14)


def test_leaking_pump_at_rest_leaks_back_laminar():
    """Source: analytic — at ω = 0 the pump only leaks back, Q = −K_leak ν_ref/ν · Δp (Hagen–Poiseuille)."""
    p = Alone(pump.Pump, "leakage")
    (q,) = p([p.defined("a", "q")], shaft_omega=0.0, a_p=0.0, b_p=2e6)
    assert q == pytest.approx(-P_PUMP.K_leak * P_PUMP.nu_ref / NU * 2e6, rel=1e-12)


def test_leaking_pump_torque_without_pressure_is_friction():
    """Source: analytic — at Δp = 0 the shaft torque is b_p ν/ν_fric ω + T_c tanh(ω/ω_s)."""
    p = Alone(pump.Pump, "leakage")
    w = 120.0
    (tau,) = p([p.defined("shaft", "tau")], shaft_omega=w, a_p=1e5, b_p=1e5)
    assert tau == pytest.approx(P_PUMP.b_p * NU / P_PUMP.nu_fric * w + P_PUMP.T_c * math.tanh(w / P_PUMP.omega_s),
                                rel=1e-12)


def test_leaking_pump_torque_is_odd_in_the_pressure_rise_at_rest():
    """Source: analytic — the smooth |Δp| is even, so at ω = 0 τ(Δp) − τ(−Δp) = 2 D_r Δp."""
    p = Alone(pump.Pump, "leakage")
    (t1,) = p([p.defined("shaft", "tau")], shaft_omega=0.0, a_p=0.0, b_p=1.7e6)
    (t2,) = p([p.defined("shaft", "tau")], shaft_omega=0.0, a_p=1.7e6, b_p=0.0)
    assert t1 - t2 == pytest.approx(2 * P_PUMP.D_r * 1.7e6, rel=1e-12)


def test_leaking_pump_loss_is_leakage_plus_friction_power():
    """Source: analytic — loss = K_l Δp² + τ_loss ω, with τ_loss = b_v ω + (T_c + C_f D_r |Δp|_s) tanh(ω/ω_s)."""
    p = Alone(pump.Pump, "leakage")
    w, dp = 200.0, 3e6
    (loss,) = p([p.energy("loss")], shaft_omega=w, a_p=0.0, b_p=dp)
    K_l = P_PUMP.K_leak * P_PUMP.nu_ref / NU
    abs_dp = math.sqrt(dp * dp + P_PUMP.dp_s ** 2) - P_PUMP.dp_s
    tau_loss = P_PUMP.b_p * NU / P_PUMP.nu_fric * w + (P_PUMP.T_c + P_PUMP.C_f * P_PUMP.D_r * abs_dp) * math.tanh(
        w / P_PUMP.omega_s)
    assert loss == pytest.approx(K_l * dp * dp + tau_loss * w, rel=1e-12)


def test_pump_flow_output_is_the_net_delivery():
    """Source: analytic — pump.flow = D_r ω − K_l Δp."""
    p = Alone(pump.Pump, "leakage")
    (q,) = p([p.out("pump.flow")], shaft_omega=80.0, a_p=1e4, b_p=1e6)
    assert q == pytest.approx(P_PUMP.D_r * 80.0 - P_PUMP.K_leak * P_PUMP.nu_ref / NU * (1e6 - 1e4), rel=1e-12)


def test_pump_viscosity_output_follows_the_oil_temperature():
    """Source: analytic — the leakage reads the Walther curve at oil.T: log log(ν + 0.7) linear in log T."""
    T = 330.0
    p = Alone(pump.Pump, "leakage", PlantParams(oil=OilParams(T=T)))
    (nu,) = p([p.out("oil.viscosity")])
    o = OilParams()
    y40 = math.log10(math.log10(o.nu_40 * 1e6 + 0.7))
    y100 = math.log10(math.log10(o.nu_100 * 1e6 + 0.7))
    B = (y40 - y100) / (math.log10(373.15) - math.log10(313.15))
    A = y40 + B * math.log10(313.15)
    assert nu == pytest.approx((10 ** (10 ** (A - B * math.log10(T))) - 0.7) * 1e-6, rel=1e-12)


# ------------------------------------------------------------------------------------------------- hose
def test_hose_pressure_drop_is_resistance_times_flow():
    """Source: analytic — laminar hose: p_b = p_a − R_h q with q the flow on to the fingers (q = −b.q)."""
    h = Alone(hose.Hose, "laminar")
    R = hose.HoseParams().R_h
    pb, qa, dp = h([h.defined("b", "p"), h.defined("a", "q"), h.out("hose.dp")], a_p=2e6, b_q=-3e-6)
    assert pb == pytest.approx(2e6 - R * 3e-6, rel=1e-14)
    assert qa == pytest.approx(3e-6, rel=1e-14)
    assert dp == pytest.approx(R * 3e-6, rel=1e-14)


def test_hose_dissipates_resistance_times_flow_squared():
    """Source: analytic — the hose's loss R_h q² (≥ 0 in either direction)."""
    h = Alone(hose.Hose, "laminar")
    R = hose.HoseParams().R_h
    (l1,) = h([h.energy("loss")], a_p=1e6, b_q=-2e-6)
    (l2,) = h([h.energy("loss")], a_p=1e6, b_q=2e-6)
    assert l1 == pytest.approx(R * 2e-6 * 2e-6, rel=1e-14)
    assert l2 == pytest.approx(l1, rel=1e-14)


def test_hose_passes_the_chamber_through():
    """Check: consistency — the hose's own volume is neglected: V, V_nom, p_rest at a are the fingers' at b."""
    h = Alone(hose.Hose, "laminar")
    v, vn, pr = h([h.defined("a", "V"), h.defined("a", "V_nom"), h.defined("a", "p_rest")],
                  b_V=1.2e-5, b_V_nom=1.1e-5, b_p_rest=3e4)
    assert (v, vn, pr) == (1.2e-5, 1.1e-5, 3e4)


# ------------------------------------------------------------------------------------------------- relief valve
RV = relief_valve.ReliefParams()


def _valve_flow(dp):
    return RV.K_rv * RV.dp_rv_s * _softplus((dp - RV.p_crack) / RV.dp_rv_s)


@pytest.mark.parametrize("dp", [3.0e6, 3.99e6, 4.0e6, 4.05e6, 5.0e6])
def test_relief_flow_is_the_softplus_of_the_override(dp):
    """Source: analytic — q = K_rv dp_s log(1 + e^{(Δp − p_crack)/dp_s}), written out with math."""
    v = Alone(relief_valve.ReliefValve, "valve")
    (q,) = v([v.out("relief.flow")], high_p=dp + 1e5, low_p=1e5)
    assert q == pytest.approx(_valve_flow(dp), rel=1e-12, abs=1e-300)


def test_relief_valve_at_cracking_passes_k_dps_ln2():
    """Source: analytic — at Δp = p_crack the rounded kink passes K_rv dp_s ln 2."""
    v = Alone(relief_valve.ReliefValve, "valve")
    (q,) = v([v.out("relief.flow")], high_p=RV.p_crack, low_p=0.0)
    assert q == pytest.approx(RV.K_rv * RV.dp_rv_s * math.log(2.0), rel=1e-12)


def test_relief_valve_far_above_cracking_is_linear():
    """Source: analytic — 1 MPa above cracking (100 dp_s) the valve is the hard law K_rv (Δp − p_crack)."""
    v = Alone(relief_valve.ReliefValve, "valve")
    dp = RV.p_crack + 1e6
    (q,) = v([v.out("relief.flow")], high_p=dp, low_p=0.0)
    assert q == pytest.approx(RV.K_rv * (dp - RV.p_crack), rel=1e-12)


def test_relief_manifold_conserves_the_flows():
    """Source: conservation — what the manifold's four ports take in sums to zero: high + low + pump_a + pump_b."""
    v = Alone(relief_valve.ReliefValve, "valve")
    flows = v([v.defined("high", "q"), v.defined("low", "q")], high_p=4.1e6, low_p=1e4, pump_a_q=-2e-5,
              pump_b_q=2e-5)
    q = _valve_flow(4.1e6 - 1e4)
    assert flows[0] == pytest.approx(q - 2e-5, rel=1e-12)
    assert flows[1] == pytest.approx(2e-5 - q, rel=1e-12)
    assert sum(flows) + (-2e-5) + 2e-5 == pytest.approx(0.0, abs=1e-18)


def test_relief_valve_loss_is_flow_times_pressure():
    """Source: analytic — the valve dissipates q Δp."""
    v = Alone(relief_valve.ReliefValve, "valve")
    (loss,) = v([v.energy("loss")], high_p=4.2e6, low_p=0.0)
    assert loss == pytest.approx(_valve_flow(4.2e6) * 4.2e6, rel=1e-12)


def test_no_relief_valve_passes_the_pump_through():
    """Check: consistency — level none: the high side receives the pump's delivery, −pump_b.q; pressures pass."""
    v = Alone(relief_valve.ReliefValve, "none")
    qh, ql, pa, pb = v([v.defined("high", "q"), v.defined("low", "q"), v.defined("pump_a", "p"),
                        v.defined("pump_b", "p")], high_p=9e6, low_p=2e4, pump_a_q=-1e-5, pump_b_q=1e-5)
    assert (qh, ql) == (-1e-5, 1e-5)
    assert (pa, pb) == (2e4, 9e6)


# ------------------------------------------------------------------------------------------------- reservoir
def test_tank_reservoir_absolute_pressure_adds_the_atmosphere():
    """Source: analytic — p_low_abs = p_tank + p_atm, and dV/dt = q into the tank."""
    pt = 3e4
    r = Alone(reservoir.Reservoir, "tank", PlantParams(reservoir=reservoir.ReservoirParams(p_tank=pt)))
    pabs, dv = r([r.out("p_low_abs"), r.der("reservoir.V")], reservoir_V=1e-5, port_q=-2e-6)
    assert pabs == pytest.approx(pt + OilParams().p_atm * 1.0, rel=1e-14)
    assert dv == pytest.approx(-2e-6 * 1.0, rel=1e-14)


def test_membrane_reservoir_pressure_is_the_volume_derivative_of_its_energy():
    """Source: independent — central difference of the stored strain energy W_r(V): p = dW_r/dV."""
    r = Alone(reservoir.Reservoir, "membrane")
    V, h = 1.5e-5, 1e-9
    p, W = r([r.out("p_low"), r.energy("stored")], reservoir_V=V)
    (Wp,) = r([r.energy("stored")], reservoir_V=V + h)
    (Wm,) = r([r.energy("stored")], reservoir_V=V - h)
    assert p == pytest.approx((Wp - Wm) / (2 * h), rel=1e-6)
    assert W > 0


# ------------------------------------------------------------------------------------------------- motor
def _motor(level):
    return Alone(dc_motor.Motor, level)


T_REF = M.T_ref


def test_ideal_motor_inside_the_supply_gives_the_commanded_torque():
    """Source: analytic — ideal drive inside its limits: i = i_cmd, dω/dt = (K_t i + τ_flange)/(J_m + J)."""
    m = _motor("ideal")
    i, wd, tq = m([m.out("motor.current"), m.der("motor.omega"), m.out("motor.torque")],
                  i_cmd=3.0, motor_omega=10.0, flange_tau=-0.02, flange_J=1e-6, winding_T=T_REF)
    assert i == pytest.approx(3.0, rel=1e-12)
    assert tq == pytest.approx(M.K_t * 3.0, rel=1e-12)
    assert wd == pytest.approx((M.K_t * 3.0 - 0.02) / (M.J_m + 1e-6), rel=1e-12)


def test_ideal_motor_clips_the_command_at_the_drive_limit():
    """Source: analytic — i = clip(i_cmd, ±i_max): 20 A asks → i_max·sign."""
    m = _motor("ideal")
    (i_hi,) = m([m.out("motor.current")], i_cmd=20.0, motor_omega=0.0, winding_T=T_REF)
    (i_lo,) = m([m.out("motor.current")], i_cmd=-20.0, motor_omega=0.0, winding_T=T_REF)
    assert i_hi == pytest.approx(M.i_max * 1.0, rel=1e-12)
    assert i_lo == pytest.approx(-M.i_max * 1.0, rel=1e-12)


def test_ideal_motor_at_the_supply_gets_what_the_voltage_allows():
    """Source: analytic — far beyond the supply (u_d ≫ V): i = (V_supply − K_e ω)/R."""
    m = _motor("ideal")
    w = 500.0                                           # K_e ω = 20.2 V; R i_ref = 4.6 V → u_d = 24.8 V
    (i,) = m([m.out("motor.current")], i_cmd=8.0, motor_omega=w, winding_T=T_REF)
    u = _soft_clip(M.R * 8.0 + M.K_t * w, -M.V_supply, M.V_supply, M.dV_s)
    assert i == pytest.approx(8.0 - (M.R * 8.0 + M.K_t * w - u) / M.R, rel=1e-12)
    assert i == pytest.approx((M.V_supply - M.K_t * w) / M.R, rel=1e-3)


def test_motor_voltage_demand_is_resistive_drop_plus_back_emf():
    """Source: analytic — ideal: u_d = R i_ref + K_e ω; the applied u is its soft clip to ±V_supply."""
    m = _motor("ideal")
    ud, u = m([m.out("motor.voltage_demand"), m.out("motor.voltage")], i_cmd=2.0, motor_omega=100.0,
              winding_T=T_REF)
    assert ud == pytest.approx(M.R * 2.0 + M.K_t * 100.0, rel=1e-12)
    assert u == pytest.approx(_soft_clip(ud, -M.V_supply, M.V_supply, M.dV_s), rel=1e-12)


def test_winding_resistance_rises_with_temperature():
    """Source: analytic — R(T_w) = R (1 + α_cu (T_w − T_ref)); the winding receives R(T_w) i²."""
    m = _motor("current-loop")
    T = T_REF + 60.0
    (P,) = m([m.defined("winding", "P")], motor_i=5.0, motor_omega=0.0, i_cmd=5.0, winding_T=T)
    assert P == pytest.approx(M.R * (1 + M.alpha_cu * (T - T_REF)) * 25.0, rel=1e-12)


def test_current_loop_back_driven_at_the_supply_brakes_on_minus_supply():
    """Source: analytic — back-driven (ω < 0, K_e ω = −32 V): the demand for +8 A is below −V, so the drive
    applies −V_supply and L di/dt = −V_supply − R i − K_e ω."""
    m = _motor("current-loop")
    i, w = 1.0, -800.0                                  # u_d = 0.57 − 32.3 + 7.0 = −24.7 V
    (di,) = m([m.der("motor.i")], motor_i=i, motor_omega=w, i_cmd=8.0, winding_T=T_REF)
    ud = M.R * i + M.K_t * w + M.L * (8.0 - i) / M.tau_i
    u = _soft_clip(ud, -M.V_supply, M.V_supply, M.dV_s)
    assert di == pytest.approx((u - M.R * i - M.K_t * w) / M.L, rel=1e-9)
    assert di == pytest.approx((-M.V_supply - M.R * i - M.K_t * w) / M.L, rel=1e-6)


def test_current_loop_friction_and_inertia():
    """Source: analytic — (J_m + J) dω/dt = K_t i − b_m ω − T_c tanh(ω/ω_s) + τ_flange."""
    m = _motor("current-loop")
    (wd,) = m([m.der("motor.omega")], motor_i=2.5, motor_omega=-30.0, i_cmd=2.5, flange_tau=0.01, flange_J=2e-6,
              winding_T=T_REF)
    tau_f = M.b_m * -30.0 + M.T_c * math.tanh(-30.0 / M.omega_s)
    assert wd == pytest.approx((M.K_t * 2.5 - tau_f + 0.01) / (M.J_m + 2e-6), rel=1e-12)


def test_motor_stored_energy_is_magnetic_plus_kinetic():
    """Source: analytic — stored = ½ L i² + ½ (J_m + J) ω²; power in = u i, loss ⊇ R i²."""
    m = _motor("current-loop")
    st, pin, pout = m([m.energy("stored"), m.energy("in"), m.out("motor.power_in")], motor_i=3.0, motor_omega=40.0,
                      i_cmd=3.0, flange_J=1e-6, winding_T=T_REF)
    assert st == pytest.approx(0.5 * M.L * 9.0 + 0.5 * (M.J_m + 1e-6) * 1600.0, rel=1e-12)
    ud = M.R * 3.0 + M.K_t * 40.0
    assert pin == pytest.approx(_soft_clip(ud, -M.V_supply, M.V_supply, M.dV_s) * 3.0, rel=1e-12)
    assert pout == pytest.approx(pin, rel=1e-14)


def test_rl_motor_current_limiter_takes_over_from_a_large_command():
    """Source: analytic — rl drive, command far above what i_max allows: di/dt → (i_max − i)/τ_i."""
    m = _motor("rl")
    i = 2.0
    di, exc = m([m.der("motor.i"), m.out("motor.current_limit_excess")], motor_i=i, motor_omega=0.0, u=24.0,
                winding_T=T_REF)
    u_hi = M.R * i + M.L * (M.i_max - i) / M.tau_i
    assert exc == pytest.approx(24.0 - u_hi, rel=1e-12)
    assert di == pytest.approx((M.i_max - i) / M.tau_i, rel=1e-3)


def test_rl_motor_small_command_is_the_plain_armature():
    """Source: analytic — rl drive inside both limits: L di/dt = u − R i − K_e ω."""
    m = _motor("rl")
    (di,) = m([m.der("motor.i")], motor_i=1.0, motor_omega=100.0, u=5.0, winding_T=T_REF)
    assert di == pytest.approx((5.0 - M.R * 1.0 - M.K_t * 100.0) / M.L, rel=1e-9)


# ------------------------------------------------------------------------------------------------- thermal
def test_two_node_thermal_network_rates():
    """Source: analytic — C_w dT_w/dt = P − (T_w − T_h)/R_wh, C_h dT_h/dt = (T_w − T_h)/R_wh − (T_h − T_a)/R_ha,
    C = τ/R_th."""
    th = motor_thermal.ThermalParams()
    t = Alone(motor_thermal.MotorThermal, "two-node")
    Tw, Th, P = 340.0, 310.0, 12.0
    dw, dh = t([t.der("motor.T_w"), t.der("motor.T_h")], motor_T_w=Tw, motor_T_h=Th, winding_P=P)
    q_wh = (Tw - Th) / th.R_th_wh
    assert dw == pytest.approx((P - q_wh) * th.R_th_wh / th.tau_w, rel=1e-12)
    assert dh == pytest.approx((q_wh - (Th - th.T_amb) / th.R_th_ha) * th.R_th_ha / th.tau_h, rel=1e-12)


def test_thermal_steady_state_rises_by_power_times_resistances():
    """Source: analytic — the steady state is T_w = T_amb + P (R_wh + R_ha), T_h = T_amb + P R_ha: both rates
    vanish there, and δ more on the winding gives dT_w/dt = −δ/τ_w, dT_h/dt = δ R_ha/(R_wh τ_h)."""
    th = motor_thermal.ThermalParams()
    t = Alone(motor_thermal.MotorThermal, "two-node")
    P, d = 9.0, 0.5
    Tw = th.T_amb + P * (th.R_th_wh + th.R_th_ha)
    Th = th.T_amb + P * th.R_th_ha
    dw, dh = t([t.der("motor.T_w"), t.der("motor.T_h")], motor_T_w=Tw, motor_T_h=Th, winding_P=P)
    assert abs(dw) <= 1e-12 * P * th.R_th_wh / th.tau_w and abs(dh) <= 1e-12 * P * th.R_th_ha / th.tau_h
    dw, dh = t([t.der("motor.T_w"), t.der("motor.T_h")], motor_T_w=Tw + d, motor_T_h=Th, winding_P=P)
    assert dw == pytest.approx(-d / th.tau_w, rel=1e-9)
    assert dh == pytest.approx(d * th.R_th_ha / (th.R_th_wh * th.tau_h), rel=1e-9)


# ------------------------------------------------------------------------------------------------- sensors
def test_lagged_sensors_are_first_order():
    """Source: analytic — dθ_m/dt = (θ − θ_m)/τ_θ and d(Δp_m)/dt = (Δp − Δp_m)/τ_p."""
    sp = sensors.SensorParams()
    s = Alone(sensors.Sensors, "lag")
    d1, d2, dp = s([s.der("sensor.theta"), s.der("sensor.dp"), s.out("dp")], bend_theta=1.0, sensor_theta=0.8,
                   p_high_p=2.1e6, p_low_p=1e5, sensor_dp=1.5e6)
    assert d1 == pytest.approx((1.0 - 0.8) / sp.tau_theta, rel=1e-12)
    assert d2 == pytest.approx((2.0e6 - 1.5e6) / sp.tau_p, rel=1e-12)
    assert dp == pytest.approx(2.1e6 - 1e5, rel=1e-14)


def test_quantised_sensor_rounds_to_the_nearest_step():
    """Source: analytic — a quantised reading is step · floor(v/step + ½)."""
    q = math.radians(0.1)
    s = Alone(sensors.Sensors, "ideal", PlantParams(sensor=sensors.SensorParams(q_theta=q, q_p=1e4)))
    th, dp = s([s.out("theta_meas"), s.out("dp_meas")], bend_theta=0.52361, p_high_p=2.01234e6, p_low_p=0.0)
    assert th == pytest.approx(q * math.floor(0.52361 / q + 0.5), rel=1e-12)
    assert dp == pytest.approx(1e4 * math.floor(2.01234e6 / 1e4 + 0.5), rel=1e-12)


# ------------------------------------------------------------------------------------------------- smooth forms
def _num(fun, *args):
    return float(fun(*args))


@pytest.mark.parametrize("z", [-40.0, -2.0, 0.0, 0.3, 5.0, 50.0])
def test_softplus_is_log_one_plus_exp(z):
    """Source: analytic — softplus(z) = log(1 + e^z) (one definition, in limits; contact and the relief valve
    call that one)."""
    expected = math.log1p(math.exp(z)) if z < 30 else z + math.log1p(math.exp(-z))
    assert _num(limits.softplus, z) == pytest.approx(expected, rel=1e-14)
    assert contact.softplus is limits.softplus and relief_valve.softplus is limits.softplus
    assert not hasattr(interfaces, "softplus")


def test_smooth_sign_and_abs():
    """Source: analytic — smooth_sign = tanh(v/s), smooth_abs = √(v² + s²) − s."""
    for v in (-3.0, -0.2, 0.0, 0.7, 12.0):
        assert _num(interfaces.smooth_sign, v, 0.5) == pytest.approx(math.tanh(v / 0.5), rel=1e-14, abs=1e-300)
        assert _num(interfaces.smooth_abs, v, 0.5) == pytest.approx(math.sqrt(v * v + 0.25) - 0.5, rel=1e-14,
                                                                    abs=1e-300)


def test_soft_clip_is_written_from_two_softplus_terms():
    """Source: analytic — soft_clip(v) = v − ε sp((v − hi)/ε) + ε sp((lo − v)/ε)."""
    for v in (-30.0, -24.1, -10.0, 0.0, 23.95, 24.0, 30.0):
        assert _num(limits.soft_clip, v, -24.0, 24.0, 0.05) == pytest.approx(_soft_clip(v, -24.0, 24.0, 0.05),
                                                                             rel=1e-14, abs=1e-14)


def test_exp_ramp_slope_and_integral_are_consistent():
    """Source: independent — central differences: d/ds ∫ramp = ramp and d/ds ramp = slope."""
    h = 1e-6
    for s in (-3.0, -0.5, 0.4, 2.0):
        fd_int = (_num(limits.exp_ramp_integral, s + h) - _num(limits.exp_ramp_integral, s - h)) / (2 * h)
        fd_ramp = (_num(limits.exp_ramp, s + h) - _num(limits.exp_ramp, s - h)) / (2 * h)
        assert _num(limits.exp_ramp, s) == pytest.approx(fd_int, rel=1e-8)
        assert _num(limits.exp_ramp_slope, s) == pytest.approx(fd_ramp, rel=1e-8)


def test_sqrt_ramp_and_its_integral():
    """Source: analytic — sqrt_ramp = (z + √(z² + ε²))/2, and its antiderivative's central difference equals it."""
    eps, h = 0.3, 1e-6
    for z in (-2.0, -0.1, 0.0, 0.5, 3.0):
        assert _num(limits.sqrt_ramp, z, eps) == pytest.approx(0.5 * (z + math.sqrt(z * z + eps * eps)), rel=1e-14)
        fd = (_num(limits.sqrt_ramp_integral, z + h, eps) - _num(limits.sqrt_ramp_integral, z - h, eps)) / (2 * h)
        assert _num(limits.sqrt_ramp, z, eps) == pytest.approx(fd, rel=1e-7)


def test_smooth_floor_is_floor_plus_the_sqrt_ramp():
    """Source: analytic — smooth_floor(p) = floor + (p − floor + √((p − floor)² + ε²))/2 ≥ max(p, floor)."""
    for p in (-1e5, 2e3, 1e4, 5e5):
        f = _num(limits.smooth_floor, p, 1e4, 2e3)
        assert f == pytest.approx(1e4 + 0.5 * (p - 1e4 + math.sqrt((p - 1e4) ** 2 + 2e3 * 2e3)), rel=1e-14)
        assert f >= max(p, 1e4)


# ------------------------------------------------------------------------------------------------- viscosity
def test_walther_line_passes_through_both_grade_points():
    """Source: analytic — ASTM D341 (Walther): the line through (40 °C, ν_40) and (100 °C, ν_100), checked at a
    third temperature against log log(ν + 0.7) = A − B log T typed out here."""
    n40, n100 = 32e-6, 5.4e-6
    assert viscosity.viscosity(313.15, n40, n100) == pytest.approx(n40, rel=1e-12)
    assert viscosity.viscosity(373.15, n40, n100) == pytest.approx(n100, rel=1e-12)
    y40, y100 = (math.log10(math.log10(n * 1e6 + 0.7)) for n in (n40, n100))
    B = (y40 - y100) / (math.log10(373.15) - math.log10(313.15))
    A = y40 + B * math.log10(313.15)
    T = 293.15
    assert viscosity.viscosity(T, n40, n100) == pytest.approx((10 ** (10 ** (A - B * math.log10(T))) - 0.7) * 1e-6,
                                                              rel=1e-12)
    nu = 70e-6
    assert viscosity.temperature_for(nu, n40, n100) == pytest.approx(
        10 ** ((A - math.log10(math.log10(nu * 1e6 + 0.7))) / B), rel=1e-12)


# ------------------------------------------------------------------------------------------------- declarations
def test_reservoir_declares_its_state_and_the_oil_balance():
    """Check: interface — reservoir.V: start 0 m³ (replaced by the operating point), nominal 1e-5 m³ (the
    scale of the paper's 17.8 cm³), V > 0; it closes the oil balance with the same 1e-5 m³ scale."""
    r = Alone(reservoir.Reservoir, "membrane")
    (v,) = r.c.builder.states
    assert (v.name, v.start, v.nominal, v.lo, v.lo_open) == ("reservoir.V", 0.0, 1e-5, 0.0, True)
    oil = r.c.builder.conserved["oil"]
    assert (oil["balance"], oil["nominal"]) == ("reservoir.V", 1e-5)


def test_tank_pressure_default_and_declared_range():
    """Check: interface — the ideal tank is at gauge 0 Pa unless set; its range −1e5 … 1e7 Pa is inclusive
    and refuses anything beyond."""
    from hydrogrip.dynamics.parameters import ParameterError

    assert reservoir.ReservoirParams().p_tank == 0.0
    for ok in (-1e5, 1e7):
        assert reservoir.ReservoirParams(p_tank=ok).p_tank == ok
    for bad in (-100000.5, 10000000.5):
        with pytest.raises(ParameterError):
            reservoir.ReservoirParams(p_tank=bad)


def test_hose_resistance_default_range_and_estimate_flag():
    """Check: interface — the hose's R_h: the documented example 1e9 Pa·s/m³, flagged an estimate, range
    0 … 1e14 Pa·s/m³ inclusive (R_h = 0 is the no-hose limit), refused beyond."""
    from hydrogrip.dynamics.parameters import ParameterError

    assert hose.HoseParams().R_h == 1e9
    spec = hose.HoseParams.spec("R_h")
    assert (spec["lo"], spec["hi"], spec["estimate"]) == (0.0, 1e14, True)
    for ok in (0.0, 1e14):
        assert hose.HoseParams(R_h=ok).R_h == ok
    for bad in (-0.5, 1e14 + 0.5):
        with pytest.raises(ParameterError):
            hose.HoseParams(R_h=bad)


def _check_declared(P, want):
    """Each field of ParamSet ``P`` has the declared (default, lo, hi, lo_open, estimate); its upper end is
    accepted, its lower end accepted unless open, and every bound refuses a hair beyond it."""
    from hydrogrip.dynamics.parameters import ParameterError

    for name, (default, lo, hi, lo_open, estimate) in want.items():
        s = P.spec(name)
        assert getattr(P(), name) == pytest.approx(default, rel=1e-15), name
        assert (s["lo"], s["hi"], s["lo_open"], s["estimate"]) == (lo, hi, lo_open, estimate), name
        assert getattr(P(**{name: hi}), name) == hi
        inside = lo * (1 + 1e-9) if lo > 0 else lo + 1e-12 * max(hi, 1.0)
        assert getattr(P(**{name: inside}), name) == inside
        for bad in ([lo] if lo_open else []) + [lo * (1 - 1e-12) if lo > 0 else lo - 1e-12 * max(hi, 1.0),
                                               hi * (1 + 1e-12)]:
            with pytest.raises(ParameterError):
                P(**{name: bad})
        if not lo_open:
            assert getattr(P(**{name: lo}), name) == lo


def test_relief_valve_parameters_as_declared():
    """Check: interface — the relief valve's declared defaults, ranges, open ends and estimate flags (the one
    declaration the CLI, the FMU and the docs read): p_crack 4 MPa (the FEM-checked pressure) in (1e4, 1e8] Pa,
    K_rv 1e-10 m³/(s·Pa) in (1e-16, 1e-6], dp_rv_s 1e3 Pa (converged: benchmarks/results/smoothing_convergence.md) in (1e-3, 1e6]; every bound refuses beyond it."""
    _check_declared(relief_valve.ReliefParams, {
        "p_crack": (4.0e6, 1e4, 1e8, True, True), "K_rv": (1.0e-10, 1e-16, 1e-6, True, True),
        "dp_rv_s": (1e3, 1e-3, 1e6, True, False)})


def test_pump_parameters_as_declared():
    """Check: interface — the pump's declared defaults (docs/parameters.md §2: 0.2 cm³/rev, η_m = 1/(1 + C_f)
    = 0.85, …), ranges, open ends and estimate flags; every bound refuses beyond it."""
    _check_declared(pump.PumpParams, {
        "D_r": (0.2e-6 / (2 * math.pi), 1e-10, 1e-4, True, True), "J_p": (1e-6, 0.0, 1.0, False, True),
        "K_leak": (2.5e-13, 0.0, 1e-9, False, True), "nu_ref": (32e-6, 1e-7, 1e-2, True, False),
        "T_c": (5e-3, 0.0, 1.0, False, True), "b_p": (2e-6, 0.0, 1.0, False, True),
        "nu_fric": (70e-6, 1e-7, 1e-2, True, True), "C_f": (0.176, 0.0, 2.0, False, True),
        "omega_s": (1.0, 1e-4, 1e3, True, False), "dp_s": (1e3, 1e-3, 1e6, True, False)})
