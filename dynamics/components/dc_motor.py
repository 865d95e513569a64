"""DC motor (BLDC as an equivalent DC machine) driving the pump shaft.

Levels
------
``ideal``
    Ideal current source: ``i = clip(i_cmd, ±i_max)``, torque ``τ = K_t i`` on the rotor inertia; no
    friction, no electrical state. Input ``i_cmd`` [A].
``current-loop``
    A servo drive closes the current loop: ``di/dt = (clip(i_cmd) − i)/τ_i`` (docs/parameters.md §9.1), plus
    smooth Coulomb and viscous friction ``τ_f = b_m ω + T_c tanh(ω/ω_s)``. Input ``i_cmd`` [A].
``rl``
    Voltage-driven RL armature ``L di/dt = u − R i − K_e ω`` with friction as above. Input ``u`` [V].

Mechanics (all levels): ``(J_m + J) dω/dt = K_t i − τ_f + τ_flange`` on the rotational port ``flange``:
the motor defines the speed ω, the driven side (the pump) defines the torque ``τ_flange = −τ_pump`` and
its rotor inertia ``J``. States: ``motor.i`` (not ``ideal``), ``motor.omega``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import Component, Port, smooth_sign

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


def clip(v, lim):
    """Hard clamp of an input to ±lim (inputs are piecewise constant, so this kink is harmless)."""
    return ca.fmin(ca.fmax(v, -lim), lim)


class Motor(Component):
    """The motor on its ``flange`` (rotational port: it reads the speed it defines, the load torque and the
    inertia of what it drives)."""

    LEVELS = LEVELS
    USES = {"ideal": ("K_t", "J_m", "i_max"),
            "current-loop": ("K_t", "J_m", "i_max", "tau_i", "T_c", "b_m", "omega_s"),
            "rl": ("R", "L", "K_t", "J_m", "T_c", "b_m", "omega_s")}

    def ports(self):
        return {"flange": Port("rotational", description="the pump shaft")}

    def build(self, c):
        level = self.level
        q = c.params("motor", *self.USES[level])
        omega = c.state("motor.omega", "rad/s", "pump shaft speed", 0.0, nominal=100.0)
        if level == "ideal":
            i_cmd = c.input("i_cmd", "A", "motor current command", 0.0, -1e3, 1e3, actuator=True, limit="motor.i_max")
            i = clip(i_cmd, q.i_max)
            tau_f = 0.0
            c.power("in", q.K_t * i * omega)
        else:
            i = c.state("motor.i", "A", "motor current", 0.0, nominal=1.0)
            if level == "current-loop":
                i_cmd = c.input("i_cmd", "A", "motor current command", 0.0, -1e3, 1e3, actuator=True,
                                limit="motor.i_max")
                c.der(i, (clip(i_cmd, q.i_max) - i) / q.tau_i)
                c.power("in", q.K_t * i * omega)  # electromechanical power (the drive is not modelled)
            else:
                u = c.input("u", "V", "motor terminal voltage", 0.0, -1e3, 1e3, actuator=True)
                c.der(i, (u - q.R * i - q.K_t * omega) / q.L)
                c.power("in", u * i)
                c.power("loss", q.R * i * i)
                c.power("stored", 0.5 * q.L * i * i)
            tau_f = q.b_m * omega + q.T_c * smooth_sign(omega, q.omega_s)
            c.power("loss", tau_f * omega)
        c.output("motor.current", i, "A", "motor current")
        c.output("motor.torque", q.K_t * i, "N.m", "electromagnetic torque")
        c.output("omega", omega, "rad/s", "pump shaft speed")
        f = c.port("flange")
        c.define("flange", "omega", omega)
        J = q.J_m + f.J                      # the driven rotor's inertia rides on the shaft
        c.power("stored", 0.5 * J * omega * omega)
        c.der(omega, (q.K_t * i - tau_f + f.tau) / J)   # flange.tau = −(the pump's load torque)
