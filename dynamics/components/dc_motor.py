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

Mechanics (all levels): ``(J_m + J_p) dω/dt = K_t i − τ_f − τ_pump`` where ``τ_pump`` is the pump's
load torque on the shaft (``flange.tau = −τ_pump``). States: ``motor.i`` (not ``ideal``), ``motor.omega``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import Flange, ModelBuilder, smooth_sign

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


def build(b: ModelBuilder, level: str, ps: MotorParams):
    """Declare the motor on ``b``.

    Returns
    -------
    flange : Flange
        The shaft (speed state ``motor.omega``); the caller sets ``flange.tau`` (pump load, on the motor).
    finish : callable
        ``finish(tau_load, J_load)`` writes the shaft equation once the load torque [N·m] and the
        inertia of what the shaft drives (pump rotor) [kg·m²] are known.
    """
    q = b.params("motor", ps)
    omega = b.state("motor.omega", "rad/s", "pump shaft speed", 0.0, nominal=100.0)
    if level == "ideal":
        i_cmd = b.input("i_cmd", "A", "motor current command", 0.0, -1e3, 1e3)
        i = clip(i_cmd, q.i_max)
        tau_f = 0.0
        b.add_power("in", q.K_t * i * omega)
    elif level in ("current-loop", "rl"):
        i = b.state("motor.i", "A", "motor current", 0.0, nominal=1.0)
        if level == "current-loop":
            i_cmd = b.input("i_cmd", "A", "motor current command", 0.0, -1e3, 1e3)
            b.der(i, (clip(i_cmd, q.i_max) - i) / q.tau_i)
            b.add_power("in", q.K_t * i * omega)  # electromechanical power (the drive is not modelled)
        else:
            u = b.input("u", "V", "motor terminal voltage", 0.0, -1e3, 1e3)
            b.der(i, (u - q.R * i - q.K_t * omega) / q.L)
            b.add_power("in", u * i)
            b.add_power("loss", q.R * i * i)
            b.add_power("stored", 0.5 * q.L * i * i)
        tau_f = q.b_m * omega + q.T_c * smooth_sign(omega, q.omega_s)
        b.add_power("loss", tau_f * omega)
    else:
        raise ValueError(level)
    b.output("motor.current", i, "A", "motor current")
    b.output("motor.torque", q.K_t * i, "N.m", "electromagnetic torque")

    def finish(tau_load, J_load):
        J = q.J_m + J_load
        b.add_power("stored", 0.5 * J * omega * omega)
        b.der(omega, (q.K_t * i - tau_f - tau_load) / J)

    return Flange(omega=omega, tau=None), finish
