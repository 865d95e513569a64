"""Sensors: bend (mean angle), differential pressure and the shaft encoder.

Levels
------
``ideal``
    Measured = true value.
``lag``
    First-order lags ``τ dy/dt = x − y`` (bend: RC filter τ_θ; pressure: τ_p), states ``sensor.theta``,
    ``sensor.dp``; optional quantisation of the outputs (step 0 = none).
``noisy``
    The lags of ``lag`` and the read-out a real gripper's controller samples (docs/parameters.md §7.2): the
    bend reading carries band-limited noise of rms ``sigma_theta`` (0.3°, the low end of the flex sensor's
    0.3–1° after its RC filter), the pressure reading noise of rms ``sigma_p`` (5 kPa), each band-limited by
    the sensor's own lag (at the sample instants an AR(1) sequence ``n_k = a n_(k−1) + σ √(1 − a²) w_k``,
    ``a = exp(−T/τ)``, ``w_k`` standard normal: the lag of white noise whose stationary rms is σ), and the
    shaft speed is the encoder's count difference over one controller sample,
    ``ω_meas = 2π (c_k − c_(k−1)) / (N_c T)``, ``c = floor(φ N_c / 2π)`` of the shaft angle φ
    (``counts_per_rev`` N_c = 4096: a 1024-line quadrature encoder). The noise and the counts are sampled
    quantities: the continuous model's outputs are those of ``lag`` (the noise-free lagged readings, the true
    ω), and the sampled read-out is applied where a controller samples them (``controllers/loop.py``, seeded
    per run). :func:`noise_table` and :func:`encoder_speed` are that read-out, written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..parameters import ParamSet, param
from .interfaces import Component, Port

__all__ = ["LEVELS", "SensorParams", "Sensors", "ar1_coefficient", "noise_table", "ar1_psd", "encoder_quantum",
           "encoder_speed"]

LEVELS = ("ideal", "lag", "noisy")


@dataclass(frozen=True)
class SensorParams(ParamSet):
    """Sensor dynamics and read-out (docs/parameters.md §7.2, §9.7; estimates)."""

    tau_theta: float = param(15e-3, "s", 1e-6, 10.0, "bend-sensor filter time constant", "estimate: RC filter, docs/parameters.md §7.2", estimate=True, lo_open=True)
    tau_p: float = param(1e-3, "s", 1e-6, 10.0, "pressure-sensor time constant", "estimate: docs/parameters.md §9.7", estimate=True, lo_open=True)
    q_theta: float = param(0.0, "rad", 0.0, 0.1, "bend-sensor quantisation step (0 = none)", "assumed")
    q_p: float = param(0.0, "Pa", 0.0, 1e6, "pressure-sensor quantisation step (0 = none)", "assumed")
    sigma_theta: float = param(math.radians(0.3), "rad", 0.0, 0.2, "rms noise of the bend reading (mean bend, "
                               "after the RC filter; level noisy)",
                               "estimate: docs/parameters.md §7.2, 0.3–1° after the RC filter with a 10-bit ADC (low end)",
                               estimate=True)
    sigma_p: float = param(5e3, "Pa", 0.0, 1e6, "rms noise of the differential-pressure reading (level noisy)",
                           "estimate: docs/parameters.md §7.2, 0.05 % of a 10 MPa transducer's span", estimate=True)
    counts_per_rev: float = param(4096.0, "1", 1.0, 1e7, "encoder counts per shaft revolution (level noisy; "
                                  "the speed is the count difference over one controller sample)",
                                  "estimate: docs/parameters.md §7.2, a 1024-line quadrature encoder on the motor "
                                  "shaft (×4 = 4096); the EC 45 flat's Hall sensors alone give 48",
                                  estimate=True, integer=True)


def _quantise(v, step):
    return ca.if_else(step > 0, step * ca.floor(v / ca.fmax(step, 1e-300) + 0.5), v)


class Sensors(Component):
    """Ports ``bend`` (angle: the fingers' mean bend), ``p_high`` and ``p_low`` (pressure taps of the two
    sides); outputs the true Δp and the measured ``theta_meas`` [rad], ``dp_meas`` [Pa] (level ``noisy``:
    before the sampled noise, see the module docstring)."""

    LEVELS = LEVELS
    USES = {"ideal": ("q_theta", "q_p"), "lag": ("tau_theta", "tau_p", "q_theta", "q_p"),
            "noisy": ("tau_theta", "tau_p", "q_theta", "q_p", "sigma_theta", "sigma_p", "counts_per_rev")}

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


# ---------------------------------------------------------------------------------------------
# The sampled read-out of level ``noisy`` (numbers, not model equations: the controller's samples)
# ---------------------------------------------------------------------------------------------
def ar1_coefficient(tau: float, dt: float) -> float:
    """``a = exp(−T/τ)`` of the sampled first-order band limit (τ [s], T [s])."""
    return math.exp(-dt / tau)


def noise_table(n: int, dt: float, sigma_theta: float, tau_theta: float, sigma_p: float, tau_p: float,
                seed: int) -> tuple[np.ndarray, float]:
    """The measurement noise of one run at the sample instants and the encoder's phase.

    Returns ``(N, phase)``: ``N`` (2 × n) the bend [rad] and pressure [Pa] noise, each the stationary AR(1)
    sequence of the module docstring started in its stationary distribution; ``phase`` [0, 1) the encoder's
    sub-count position at the start. ``numpy.random.default_rng(seed)`` (PCG64): the same seed gives the
    same table on every machine.
    """
    from scipy.signal import lfilter

    rng = np.random.default_rng(int(seed))
    w = rng.standard_normal((2, n))
    phase = float(rng.random())
    out = np.empty((2, n))
    for j, (s, tau) in enumerate(((sigma_theta, tau_theta), (sigma_p, tau_p))):
        a = ar1_coefficient(tau, dt)
        x0 = s * w[j, 0]                               # stationary start
        if n > 1:
            y, _ = lfilter([s * math.sqrt(1.0 - a * a)], [1.0, -a], w[j, 1:], zi=[a * x0])
            out[j] = np.r_[x0, y]
        else:
            out[j] = [x0]
    return out, phase


def ar1_psd(f, dt: float, sigma: float, tau: float) -> np.ndarray:
    """Two-sided power spectral density [unit²/Hz] at ``f`` [Hz] of the sampled AR(1) noise of rms σ
    (its variance is the integral over (−1/2T, 1/2T))."""
    a = ar1_coefficient(tau, dt)
    z = np.exp(-1j * 2 * np.pi * np.asarray(f) * dt)
    return sigma ** 2 * (1.0 - a * a) * dt / np.abs(1.0 - a * z) ** 2


def encoder_quantum(counts_per_rev: float) -> float:
    """Shaft angle of one count [rad]."""
    return 2.0 * math.pi / counts_per_rev


def encoder_speed(phi_prev, phi, counts_per_rev, dt):
    """The encoder's speed [rad/s] over one sample from the shaft angle [rad] at its ends: the count
    difference times one count's angle over T (numbers or CasADi expressions)."""
    q = 2.0 * math.pi / counts_per_rev
    fl = ca.floor if isinstance(phi, (ca.SX, ca.MX)) else np.floor
    return (fl(phi / q) - fl(phi_prev / q)) * q / dt
