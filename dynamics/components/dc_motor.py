"""DC motor (BLDC as an equivalent DC machine) driving the pump shaft.

Levels
------
``ideal``
    Ideal current source within the supply: ``i_ref = clip(i_cmd, ±i_max)``, and the current its
    voltage allows, ``i = (sat(R i_ref + K_e ω) − K_e ω)/R`` (the drive cannot apply more than
    ±V_supply, so the speed saturates at the no-load speed); torque ``τ = K_t i`` on the rotor
    inertia; no friction, no electrical state. Input ``i_cmd`` [A].
``current-loop``
    A servo drive closes the current loop through the armature ``L di/dt = u − R i − K_e ω``: it
    applies the voltage ``u = sat(u_d)`` of the demand ``u_d = R i + K_e ω + L (i_ref − i)/τ_i`` that
    gives ``di/dt = (i_ref − i)/τ_i`` (docs/parameters.md §9.1) whenever ``|u_d| < V_supply``; at the supply
    the current is what the voltage allows (back-EMF + R i ≤ V_supply; back-driven, the drive cannot
    apply less than −V_supply either, so the back-EMF brakes). Smooth Coulomb and viscous friction
    ``τ_f = b_m ω + T_c tanh(ω/ω_s)``. Input ``i_cmd`` [A].
``rl``
    Voltage-driven RL armature ``L di/dt = u − R i − K_e ω`` with friction as above; the terminal
    voltage is the input clamped to the supply, ``u_c = clip(u_cmd, ±V_supply)``, and held within the
    drive's current limit: ``u = clip(sat_i(u_c), ±V_supply)`` with ``sat_i`` the smooth clip to
    ``[u_−, u_+]`` (rounding length ``L di_s/τ_i``: exact more than ~40 di_s = 40 mA inside the limit),
    ``u_± = R i + K_e ω + L (±i_max − i)/τ_i`` — the voltage at which the drive's
    current limiter (its current loop, time constant ``τ_i``) takes over and drives the current to
    ``±i_max`` (so ``|i| → i_max`` when the command asks for more; e.g. a locked rotor settles at
    ``min(|u_c|/R, i_max)``). Input ``u`` [V].

``sat`` is the smooth clip to ``±V_supply`` of :func:`.limits.soft_clip` (length ``dV_s``; exactly the
identity more than ~2 V inside the supply). Outputs ``motor.voltage`` [V] (terminal voltage),
``motor.voltage_demand`` [V] (what the drive would need; > V_supply: the voltage limit is hit),
``motor.power_in`` [W] (electrical input ``u i``, copper loss ``R i²`` included).

Thermal level (component ``thermal``, :mod:`.motor_thermal`, on the motor's ``winding`` port): the maxon two-node network, winding
and housing, ``C_w dT_w/dt = P_cu − (T_w − T_h)/R_th_wh``, ``C_h dT_h/dt = (T_w − T_h)/R_th_wh −
(T_h − T_amb)/R_th_ha`` with ``C_w = tau_w/R_th_wh``, ``C_h = tau_h/R_th_ha`` (maxon's definition of
the two time constants) and ``P_cu = R(T_w) i²``, ``R(T_w) = R (1 + α_cu (T_w − T_ref))``; output
``motor.winding_temp`` [K]. With ``off`` the winding stays at ``T_ref`` (R constant) and nothing is added.

Mechanics (all levels): ``(J_m + J) dω/dt = K_t i − τ_f + τ_flange`` on the rotational port ``flange``:
the motor defines the speed ω, the driven side (the pump) defines the torque ``τ_flange = −τ_pump`` and
its rotor inertia ``J``. States: ``motor.i`` (not ``ideal``), ``motor.omega``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import Component, Port, smooth_sign
from .limits import soft_clip

__all__ = ["LEVELS", "MotorParams", "clip", "Motor"]

LEVELS = ("ideal", "current-loop", "rl")


@dataclass(frozen=True)
class MotorParams(ParamSet):
    """maxon EC 45 flat 70 W, 24 V (assumed motor; docs/parameters.md §3)."""

    R: float = param(0.573, "Ohm", 0.0, 100.0, "terminal resistance (phase-phase)", "maxon EC 45 flat 70 W datasheet [S16]")
    L: float = param(0.301e-3, "H", 1e-6, 1.0, "terminal inductance (phase-phase)", "datasheet [S16]", lo_open=True)
    K_t: float = param(40.4e-3, "N.m/A", 1e-4, 10.0, "torque constant (= back-EMF constant in SI)", "datasheet [S16]", lo_open=True)
    J_m: float = param(181e-7, "kg.m2", 1e-9, 1.0, "rotor inertia", "datasheet [S16]", lo_open=True)
    i_max: float = param(8.0, "A", 0.01, 1000.0, "current limit of the drive", "estimate: ~2.5× nominal, drive setting", estimate=True)
    tau_i: float = param(3e-4, "s", 1e-6, 1.0, "current-loop time constant", "estimate: ESCON-class drive, docs/parameters.md §3", estimate=True, lo_open=True)
    T_c: float = param(4e-3, "N.m", 0.0, 1.0, "motor Coulomb friction", "estimate from no-load current, docs/parameters.md §6", estimate=True)
    b_m: float = param(1.2e-5, "N.m.s/rad", 0.0, 1.0, "motor viscous friction", "estimate, docs/parameters.md §6", estimate=True)
    omega_s: float = param(1.0, "rad/s", 1e-4, 1e3, "speed scale of the smooth Coulomb friction tanh(ω/ω_s)", "numerics: smoothing", lo_open=True)
    V_supply: float = param(24.0, "V", 0.1, 1000.0, "supply voltage of the drive (largest terminal voltage)",
                            "datasheet [S16]: 24 V winding, nominal voltage")
    dV_s: float = param(0.05, "V", 1e-6, 1.0, "rounding length of the drive's voltage limit", "numerics: smoothing",
                        lo_open=True)
    di_s: float = param(1e-3, "A", 1e-9, 1.0, "rounding length of the drive's current limit (rl level)",
                        "numerics: smoothing", lo_open=True)
    T_ref: float = param(298.15, "K", 200.0, 400.0, "winding temperature at which R is given", "datasheet: 25 °C")
    alpha_cu: float = param(0.0039, "1/K", 0.0, 0.01, "temperature coefficient of the copper winding's resistance",
                            "copper: 0.39 %/K")


def clip(v, lim):
    """Hard clamp of an input to ±lim (inputs are piecewise constant, so this kink is harmless)."""
    return ca.fmin(ca.fmax(v, -lim), lim)


class Motor(Component):
    """The motor on its ``flange`` (rotational port: it reads the speed it defines, the load torque and the
    inertia of what it drives)."""

    LEVELS = LEVELS
    ELEC = ("R", "K_t", "J_m", "V_supply", "T_ref", "alpha_cu")
    USES = {"ideal": ELEC + ("i_max", "dV_s"),
            "current-loop": ELEC + ("i_max", "L", "tau_i", "T_c", "b_m", "omega_s", "dV_s"),
            "rl": ELEC + ("i_max", "L", "tau_i", "T_c", "b_m", "omega_s", "di_s")}

    def ports(self):
        return {"flange": Port("rotational", description="the pump shaft"),
                "winding": Port("heat", description="copper loss out, winding temperature in (thermal component)")}

    def build(self, c):
        level = self.level
        q = c.params("motor", *self.USES[level])
        omega = c.state("motor.omega", "rad/s", "pump shaft speed", 0.0, nominal=100.0)
        wnd = c.port("winding")
        R = q.R * (1.0 + q.alpha_cu * (wnd.T - q.T_ref))     # copper resistance at the winding temperature
        emf = q.K_t * omega
        if level == "ideal":
            i_cmd = c.input("i_cmd", "A", "motor current command", 0.0, -1e3, 1e3, actuator=True, limit="motor.i_max")
            i_ref = clip(i_cmd, q.i_max)
            u_d = R * i_ref + emf
            u = soft_clip(u_d, -q.V_supply, q.V_supply, q.dV_s)
            i = i_ref - (u_d - u) / R          # the current the supply allows (= i_ref inside the limit)
            tau_f = 0.0
            c.power("in", u * i)
            c.power("loss", R * i * i)
        else:
            i = c.state("motor.i", "A", "motor current", 0.0, nominal=1.0)
            if level == "current-loop":
                i_cmd = c.input("i_cmd", "A", "motor current command", 0.0, -1e3, 1e3, actuator=True,
                                limit="motor.i_max")
                loop = (clip(i_cmd, q.i_max) - i) / q.tau_i
                u_d = R * i + emf + q.L * loop
                u = soft_clip(u_d, -q.V_supply, q.V_supply, q.dV_s)
                c.der(i, loop + (u - u_d) / q.L)   # = loop exactly inside the supply
            else:
                u_cmd = c.input("u", "V", "motor terminal voltage command", 0.0, -1e3, 1e3, actuator=True)
                u_d = u_cmd
                u_c = clip(u_cmd, q.V_supply)
                # the drive's current limiter: the voltage that takes the current to ±i_max at its loop's rate
                u_hi = R * i + emf + q.L * (q.i_max - i) / q.tau_i
                u_lo = R * i + emf + q.L * (-q.i_max - i) / q.tau_i
                u = clip(soft_clip(u_c, u_lo, u_hi, q.L * q.di_s / q.tau_i), q.V_supply)   # rounded over ~di_s
                c.der(i, (u - R * i - emf) / q.L)
                c.output("motor.current_limit_excess", ca.fmax(u_c - u_hi, u_lo - u_c), "V",
                         "how far the command's voltage is beyond what the current limit allows (> 0: limiting)")
            c.power("in", u * i)
            c.power("loss", R * i * i)
            c.power("stored", 0.5 * q.L * i * i)
            tau_f = q.b_m * omega + q.T_c * smooth_sign(omega, q.omega_s)
            c.power("loss", tau_f * omega)
        c.define("winding", "P", R * i * i)
        c.output("motor.current", i, "A", "motor current")
        c.output("motor.torque", q.K_t * i, "N.m", "electromagnetic torque")
        c.output("motor.voltage", u, "V", "terminal voltage applied by the drive")
        c.output("motor.voltage_demand", u_d, "V",
                 "terminal voltage the command needs (|·| > V_supply: the supply limits the current)")
        c.output("motor.power_in", u * i, "W", "electrical input power u·i (copper loss included)")
        c.output("omega", omega, "rad/s", "pump shaft speed")
        f = c.port("flange")
        c.define("flange", "omega", omega)
        J = q.J_m + f.J                      # the driven rotor's inertia rides on the shaft
        c.power("stored", 0.5 * J * omega * omega)
        c.der(omega, (q.K_t * i - tau_f + f.tau) / J)   # flange.tau = −(the pump's load torque)
