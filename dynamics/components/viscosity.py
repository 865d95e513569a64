"""Oil viscosity from temperature: the Walther equation of ASTM D341.

``log10(log10(ν + 0.7)) = A − B log10(T)`` with ν in cSt (mm²/s) and T in K, fitted through the two
viscosities that define the grade: ``nu_40`` at 40 °C (ISO VG 32: 32 cSt, the ISO 3448 mid-point)
and ``nu_100`` at 100 °C (5.4 cSt for a VI ≈ 100 mineral VG 32 oil). The curve feeds the pump's
leakage (∝ 1/ν, Hagen–Poiseuille) and is what ``oil.T`` changes. The default temperature,
:data:`T_ROOM`, is the one at which this curve gives 70 cSt, the room-temperature viscosity of
docs/parameters.md §4 used before temperature was a parameter (23.8 °C).

Valid (ASTM D341) for ν ≥ 2 cSt; ``oil.T`` is limited to −20 … 120 °C.
"""

from __future__ import annotations

import math

import casadi as ca

__all__ = ["NU_40", "NU_100", "T_40", "T_100", "walther_coefficients", "viscosity", "temperature_for", "T_ROOM"]

NU_40 = 32e-6     # m²/s, ISO VG 32 at 40 °C
NU_100 = 5.4e-6   # m²/s, VG 32 with VI ≈ 100 at 100 °C
T_40, T_100 = 313.15, 373.15


def _lg(x):
    return ca.log(x) / math.log(10.0) if not isinstance(x, float) else math.log10(x)


def walther_coefficients(nu_40, nu_100):
    """(A, B) of the Walther line through (40 °C, nu_40) and (100 °C, nu_100), ν in m²/s."""
    y40 = _lg(_lg(nu_40 * 1e6 + 0.7))
    y100 = _lg(_lg(nu_100 * 1e6 + 0.7))
    B = (y40 - y100) / (math.log10(T_100) - math.log10(T_40))
    A = y40 + B * math.log10(T_40)
    return A, B


def viscosity(T, nu_40=NU_40, nu_100=NU_100):
    """Kinematic viscosity [m²/s] at temperature ``T`` [K] (floats or CasADi symbols)."""
    A, B = walther_coefficients(nu_40, nu_100)
    z = A - B * _lg(T)
    if isinstance(z, float):
        return (10.0 ** (10.0 ** z) - 0.7) * 1e-6
    return (ca.power(10.0, ca.power(10.0, z)) - 0.7) * 1e-6


def temperature_for(nu, nu_40=NU_40, nu_100=NU_100):
    """Inverse: the temperature [K] at which the curve gives viscosity ``nu`` [m²/s] (floats)."""
    A, B = walther_coefficients(float(nu_40), float(nu_100))
    return 10.0 ** ((A - math.log10(math.log10(nu * 1e6 + 0.7))) / B)


#: default oil temperature [K]: where the VG 32 curve gives 70 cSt (≈ 23.8 °C, room temperature)
T_ROOM = temperature_for(70e-6)
