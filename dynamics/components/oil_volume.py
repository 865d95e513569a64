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

Vapour floor (both compressible levels): the absolute pressure cannot fall below the oil's
vapour/air-release pressure ``p_vap``: a void (vapour and released air) opens instead. The oil law's
pressure ``p_lin = G⁻¹(ΔV)`` is floored smoothly, ``p = f + r(p_lin − f)`` with ``f = p_vap − p_atm``
(gauge) and the sqrt ramp ``r(z) = (z + √(z² + ε²))/2`` of length ``ε = eps_vap``
(:mod:`.limits`), so ``p ≥ f`` always and ``p = p_lin`` to within ``ε²/(4 (p_lin − f))`` above the
floor (≤ 3e-4 Pa at the default ε = 10 Pa for any p_lin ≥ 0). The stored energy stays exact:
``E = ∫ p dG(p_lin) = E_lin(p_lin) + ∫ r(f − t) G'(t) dt`` (closed form, :func:`floor_energy`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..parameters import ParameterError, ParamSet, param
from .interfaces import Component, Port
from .limits import smooth_floor, sqrt_ramp_integral
from .viscosity import NU_40, NU_100, T_ROOM, viscosity

__all__ = ["LEVELS", "OilParams", "compression", "pressure", "pressure_linear", "floor_energy", "energy",
           "HighSideOil"]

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
    T: float = param(T_ROOM, "K", 253.15, 393.15, "oil temperature (sets the viscosity, Walther/ASTM D341)",
                     "estimate: room temperature, 70 cSt for ISO VG 32 (docs/parameters.md §4)", estimate=True)
    nu_40: float = param(NU_40, "m2/s", 1e-6, 1e-2, "kinematic viscosity at 40 °C (the ISO VG grade)",
                         "ISO 3448: VG 32 mid-point, docs/parameters.md §4", lo_open=True)
    nu_100: float = param(NU_100, "m2/s", 1e-7, 1e-3, "kinematic viscosity at 100 °C",
                          "VG 32 with viscosity index ≈ 100 (docs/parameters.md §4: VI ≈ 100)", estimate=True, lo_open=True)
    rho: float = param(860.0, "kg/m3", 100.0, 3000.0, "oil density", "docs/parameters.md §4")
    p_vap: float = param(2e3, "Pa", 1.0, 9e4, "absolute vapour/air-release pressure (the oil's pressure floor)",
                         "estimate: mineral oil air release, order 1–10 kPa abs", estimate=True)
    eps_vap: float = param(10.0, "Pa", 1e-3, 1e4, "smoothing length of the vapour floor", "numerics: smoothing",
                           lo_open=True)

    def __post_init__(self):
        super().__post_init__()
        if not self.nu_100 < self.nu_40:
            raise ParameterError(f"OilParams.nu_100 = {self.nu_100:g} m2/s must be below OilParams.nu_40 = "
                                 f"{self.nu_40:g} m2/s (oil thins as it warms)")

    @property
    def nu(self) -> float:
        """Kinematic viscosity [m²/s] at ``T`` (Walther curve through ``nu_40``, ``nu_100``)."""
        return viscosity(self.T, self.nu_40, self.nu_100)


def compression(level, q, p, V_nom):
    """Compression volume G(p) [m³] stored in the high side at gauge pressure p."""
    if level == "constant-bulk":
        return V_nom / q.beta * p
    c1 = V_nom / q.beta_L + q.V_line / q.beta_line
    c2 = q.alpha0 * V_nom
    return c1 * p + c2 * p / (q.p_atm + p)


def pressure(level, q, dV, V_nom):
    """Gauge pressure p_h [Pa] for compression volume dV [m³]: the oil law floored at the vapour pressure."""
    return smooth_floor(pressure_linear(level, q, dV, V_nom), q.p_vap - q.p_atm, q.eps_vap)


def pressure_linear(level, q, dV, V_nom):
    """Inverse of :func:`compression` (no vapour floor): gauge pressure [Pa] for compression volume dV [m³]."""
    if level == "constant-bulk":
        return dV * q.beta / V_nom
    c1 = V_nom / q.beta_L + q.V_line / q.beta_line
    c2 = q.alpha0 * V_nom
    pa = q.p_atm
    B = c1 * pa + c2 - dV
    disc = ca.sqrt(B * B + 4.0 * c1 * dV * pa)
    # two algebraically equal forms of the positive root, each free of cancellation on its side
    return ca.if_else(B > 0, 2.0 * dV * pa / (B + disc), (disc - B) / (2.0 * c1))


def floor_energy(level, q, p_lin, V_nom):
    """Energy of the vapour floor, ``∫_0^{p_lin} r(f − t) G'(t) dt`` [J] (closed form).

    ``G' = c1`` (+ ``c2 p_a/(p_a + t)²`` at the air level); with ``u = p_a + t``, ``a = p_vap``
    (the floor, absolute), ``S = √((u − a)² + ε²)`` and ``γ = a² + ε²``:
    ``∫ r(a − u)/u² du = ½ (−a/u − ln u − S/u + asinh((u − a)/ε) + (a/√γ) ln((2γ − 2au + 2√γ S)/u))``.
    """
    f, e = q.p_vap - q.p_atm, q.eps_vap
    if level == "constant-bulk":
        c1, c2 = V_nom / q.beta, 0.0
    else:
        c1 = V_nom / q.beta_L + q.V_line / q.beta_line
        c2 = q.alpha0 * V_nom
    W = c1 * (sqrt_ramp_integral(f, e) - sqrt_ramp_integral(f - p_lin, e))
    if level == "constant-bulk":
        return W
    a, pa = q.p_vap, q.p_atm
    g = a * a + e * e
    sg = ca.sqrt(g)

    def prim(u):
        S = ca.sqrt((u - a) * (u - a) + e * e)
        return 0.5 * (-a / u - ca.log(u) - S / u + ca.asinh((u - a) / e)
                      + a / sg * ca.log((2.0 * g - 2.0 * a * u + 2.0 * sg * S) / u))
    return W + c2 * pa * (prim(pa + p_lin) - prim(pa))


def energy(level, q, p, V_nom):
    """Elastic energy ∫ p dG stored in the compressed oil and hose at the oil law's pressure ``p`` [J]
    (without the vapour floor's part, :func:`floor_energy`)."""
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
    USES = {"incompressible": ("V_port", "V_line", "p_atm"),
            "constant-bulk": ("V_port", "V_line", "beta", "p_atm", "p_vap", "eps_vap"),
            "air": ("V_port", "V_line", "beta_L", "alpha0", "p_atm", "beta_line", "p_vap", "eps_vap")}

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
            p_lin = pressure_linear(level, q, V_oil - V_h, V_nom)
            p_h = smooth_floor(p_lin, q.p_vap - q.p_atm, q.eps_vap)     # the vapour floor
            c.define("pump", "p", p_h)
            c.define("fingers", "p", p_h)
            c.der(V_oil, inlet.q)
            c.power("stored", energy(level, q, p_lin, V_nom) + floor_energy(level, q, p_lin, V_nom))
            c.output("p_high_unfloored", p_lin, "Pa",
                     "the oil law's gauge pressure before the vapour floor (below p_vap − p_atm: cavitating)")
            # the oil volume that holds the chamber at rest: the steady-state solver's start (exact)
            c.guess(V_oil, V_h + compression(level, q, ch.p_rest, V_nom))
            held = V_oil
        c.conserve("oil", held, V_nom, unit="m3", description="uncompressed oil in the circuit (conserved)")
        c.output("p_high", p_h, "Pa", "high-side (finger) gauge pressure")
        c.output("p_high_abs", p_h + q.p_atm, "Pa", "high-side absolute pressure")
        c.define("sense", "p", p_h)
