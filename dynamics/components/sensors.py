"""Sensors: bend (mean angle) and differential pressure.

Levels
------
``ideal``
    Measured = true value.
``lag``
    First-order lags ``τ dy/dt = x − y`` (bend: RC filter τ_θ; pressure: τ_p), states ``sensor.theta``,
    ``sensor.dp``; optional quantisation of the outputs (step 0 = none).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import Component, Port

LEVELS = ("ideal", "lag")


@dataclass(frozen=True)
class SensorParams(ParamSet):
    """Sensor dynamics (docs/parameters.md §7.2, §9.7; estimates)."""

    tau_theta: float = param(15e-3, "s", 1e-6, 10.0, "bend-sensor filter time constant", "estimate: RC filter, docs/parameters.md §7.2", estimate=True, lo_open=True)
    tau_p: float = param(1e-3, "s", 1e-6, 10.0, "pressure-sensor time constant", "estimate: docs/parameters.md §9.7", estimate=True, lo_open=True)
    q_theta: float = param(0.0, "rad", 0.0, 0.1, "bend-sensor quantisation step (0 = none)", "assumed")
    q_p: float = param(0.0, "Pa", 0.0, 1e6, "pressure-sensor quantisation step (0 = none)", "assumed")


def _quantise(v, step):
    return ca.if_else(step > 0, step * ca.floor(v / ca.fmax(step, 1e-300) + 0.5), v)


class Sensors(Component):
    """Ports ``bend`` (angle: the fingers' mean bend), ``p_high`` and ``p_low`` (pressure taps of the two
    sides); outputs the true Δp and the measured ``theta_meas`` [rad], ``dp_meas`` [Pa]."""

    LEVELS = LEVELS
    USES = {"ideal": ("q_theta", "q_p"), "lag": ("tau_theta", "tau_p", "q_theta", "q_p")}

    def ports(self):
        return {"bend": Port("angle"), "p_high": Port("pressure"), "p_low": Port("pressure")}

    def build(self, c):
        q = c.params("sensor", *self.USES[self.level])
        theta = c.port("bend").theta
        dp = c.port("p_high").p - c.port("p_low").p
        if self.level == "ideal":
            th_m, dp_m = theta, dp
        else:
            th_m = c.state("sensor.theta", "rad", "bend-sensor reading", 0.0)
            dp_m = c.state("sensor.dp", "Pa", "differential-pressure reading", 0.0, nominal=1e6)
            c.guess(th_m, theta)   # at rest the reading is the bend
            c.der(th_m, (theta - th_m) / q.tau_theta)
            c.der(dp_m, (dp - dp_m) / q.tau_p)
        c.output("theta_meas", _quantise(th_m, q.q_theta), "rad", "measured mean bend angle")
        c.output("dp_meas", _quantise(dp_m, q.q_p), "Pa", "measured differential pressure")
        c.output("dp", dp, "Pa", "pump differential pressure p_high − p_low")
