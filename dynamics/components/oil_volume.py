"""High-side oil volume: the node between the pump outlet and the fingers.

State (compressible levels): ``high.V_oil`` [m³], the high-side oil volume *at zero gauge pressure*
(oil mass / ρ0). The node's continuity is ``dV_oil/dt = Σ q_in`` and the pressure follows from the
compression volume ``ΔV = V_oil − V_h(θ)`` stored in the geometric volume V_h (fingers + hose + port):
``ΔV = G(p_h)``. The total oil ``V_r + V_oil`` is then a linear invariant (exact conservation).

Levels
------
``incompressible``
    No state; ``V_oil ≡ V_h``. The pressure is set by the (quasi-static) fingers.
``constant-bulk``
    ``G(p) = C p`` with ``C = V_nom/β``; ``p_h = ΔV/C``; stored energy ``C p²/2``.
``air``
    Pressure-dependent bulk modulus from entrained air (isothermal, n = 1), liquid compressibility and
    hose compliance: ``G(p) = c1 p + c2 p/(p_a + p)``, ``c1 = V_nom/β_L + V_line/β_line``,
    ``c2 = α0 V_nom``, so ``β_e(p) = V_nom/G'(p)`` (docs/parameters.md §5.2 with n = 1, no dissolution). The
    quadratic is inverted in closed form. Stored energy ``∫ p dG = p G − c1 p²/2 − c2 (p − p_a ln(1 + p/p_a))``.

The capacitance is taken at the nominal volume V_nom (fingers straight + dead volume), a documented
simplification that keeps volume and energy balances exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import ModelBuilder

LEVELS = ("incompressible", "constant-bulk", "air")


@dataclass(frozen=True)
class OilParams(ParamSet):
    """ISO VG 32 mineral oil and the high-side lines (docs/parameters.md §4, §5, §10)."""

    beta: float = param(1.35e9, "Pa", 1e5, 1e11, "effective bulk modulus (constant-bulk level)",
                        "docs/parameters.md §5.2: β_e at 2 MPa with α0 = 0.5 %", estimate=True, lo_open=True)
    beta_L: float = param(1.6e9, "Pa", 1e5, 1e11, "pure-oil isothermal bulk modulus (air level)",
                          "typical mineral oil, docs/parameters.md §4", lo_open=True)
    alpha0: float = param(0.005, "1", 0.0, 0.5, "entrained air volume fraction at atmospheric pressure",
                          "Simscape default, docs/parameters.md §4", estimate=True)
    p_atm: float = param(101325.0, "Pa", 1e3, 1e6, "atmospheric pressure (absolute)", "standard", lo_open=True)
    V_line: float = param(3e-6, "m3", 0.0, 1e-3, "high-side hose/line volume", "estimate: docs/parameters.md §10", estimate=True)
    beta_line: float = param(0.5e9, "Pa", 1e5, 1e12, "hose wall bulk modulus (air level)",
                             "estimate: nylon/rubber hose, docs/parameters.md §5.4", estimate=True, lo_open=True)
    V_port: float = param(1e-6, "m3", 0.0, 1e-3, "pump port dead volume (high side)", "estimate: docs/parameters.md §2", estimate=True)
    nu: float = param(70e-6, "m2/s", 1e-7, 1e-2, "kinematic viscosity at operating temperature",
                      "ISO VG 32 at ~22 °C, docs/parameters.md §4", estimate=True, lo_open=True)
    rho: float = param(860.0, "kg/m3", 100.0, 3000.0, "oil density", "docs/parameters.md §4")


def compression(level, q, p, V_nom):
    """Compression volume G(p) [m³] stored in the high side at gauge pressure p."""
    if level == "constant-bulk":
        return V_nom / q.beta * p
    c1 = V_nom / q.beta_L + q.V_line / q.beta_line
    c2 = q.alpha0 * V_nom
    return c1 * p + c2 * p / (q.p_atm + p)


def pressure(level, q, dV, V_nom):
    """Inverse of :func:`compression`: gauge pressure p_h [Pa] for compression volume dV [m³]."""
    if level == "constant-bulk":
        return dV * q.beta / V_nom
    c1 = V_nom / q.beta_L + q.V_line / q.beta_line
    c2 = q.alpha0 * V_nom
    pa = q.p_atm
    B = c1 * pa + c2 - dV
    disc = ca.sqrt(B * B + 4.0 * c1 * dV * pa)
    # two algebraically equal forms of the positive root, each free of cancellation on its side
    return ca.if_else(B > 0, 2.0 * dV * pa / (B + disc), (disc - B) / (2.0 * c1))


def energy(level, q, p, V_nom):
    """Elastic energy ∫ p dG stored in the compressed oil and hose [J]."""
    if level == "constant-bulk":
        return 0.5 * V_nom / q.beta * p * p
    c1 = V_nom / q.beta_L + q.V_line / q.beta_line
    c2 = q.alpha0 * V_nom
    G = compression(level, q, p, V_nom)
    return p * G - 0.5 * c1 * p * p - c2 * (p - q.p_atm * ca.log1p(p / q.p_atm))


def declare(b: ModelBuilder, level: str, ps: OilParams, V_total0):
    """Declare the oil volume's parameters and state.

    ``V_total0`` is the uncompressed high-side volume at the start (used as the state's start value).
    Returns ``(q, V_oil)`` with ``V_oil`` the state symbol (None for ``incompressible``).
    """
    q = b.params("oil", ps)
    if level == "incompressible":
        return q, None
    V_oil = b.state("high.V_oil", "m3", "high-side oil volume at zero gauge pressure", V_total0, nominal=1e-5)
    return q, V_oil


def finish(b: ModelBuilder, level: str, q, V_oil, V_h, V_nom, q_in):
    """Write the node equation dV_oil/dt = q_in; returns p_h (None for ``incompressible``)."""
    if level == "incompressible":
        return None
    b.der(V_oil, q_in)
    p_h = pressure(level, q, V_oil - V_h, V_nom)
    b.add_power("stored", energy(level, q, p_h, V_nom))
    return p_h
