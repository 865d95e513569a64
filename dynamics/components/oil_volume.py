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

Ports: ``pump`` (hydraulic) and ``fingers`` (chamber); see :class:`HighSideOil`.

The capacitance is taken at the nominal volume V_nom (fingers straight + dead volume), a documented
simplification that keeps volume and energy balances exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import Component, Port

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


class HighSideOil(Component):
    """The high-side node: port ``pump`` (hydraulic, the pump outlet) and port ``fingers`` (chamber).

    Compressible levels: the node defines the pressure on both ports from its state and the chamber's
    geometric volume; its oil includes the chamber's, so the balance is ``dV_oil/dt = q`` of the pump
    port alone (the chamber's flow is not a flow out of the node). ``incompressible``: no state; the
    pressure is the chamber's (the quasi-static fingers define it) and the pump's flow goes on into
    the chamber.
    """

    LEVELS = LEVELS
    USES = {"incompressible": ("V_port", "V_line"),
            "constant-bulk": ("V_port", "V_line", "beta"),
            "air": ("V_port", "V_line", "beta_L", "alpha0", "p_atm", "beta_line")}

    def ports(self):
        return {"pump": Port("hydraulic", description="from the pump outlet"),
                "fingers": Port("chamber", description="to the fingers"),
                "sense": Port("pressure", description="pressure tap (to a sensor)")}

    def build(self, c):
        level = self.level
        q = c.params("oil", *self.USES[level])
        inlet, ch = c.port("pump"), c.port("fingers")
        V_dead = q.V_port + q.V_line
        V_h = V_dead + ch.V             # geometric high-side volume [m³]
        V_nom = V_dead + ch.V_nom
        if level == "incompressible":
            p_h = ch.p
            c.define("pump", "p", p_h)
            c.define("fingers", "q", -inlet.q)     # what comes in from the pump goes on into the chamber
            held = V_h
        else:
            V_oil = c.state("high.V_oil", "m3", "high-side oil volume at zero gauge pressure", 0.0, nominal=1e-5)
            p_h = pressure(level, q, V_oil - V_h, V_nom)
            c.define("pump", "p", p_h)
            c.define("fingers", "p", p_h)
            c.der(V_oil, inlet.q)
            c.power("stored", energy(level, q, p_h, V_nom))
            # the oil volume that holds the chamber at rest: the steady-state solver's start (exact)
            c.guess(V_oil, V_h + compression(level, q, ch.p_rest, V_nom))
            held = V_oil
        c.conserve("oil", held, V_nom, unit="m3", description="uncompressed oil in the circuit (conserved)")
        c.output("p_high", p_h, "Pa", "high-side (finger) gauge pressure")
        c.define("sense", "p", p_h)
