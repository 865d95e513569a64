"""Fixed-displacement pump between the reservoir (low side, port a) and the fingers (high side, port b).

Levels
------
``ideal``
    ``Q = D_r ω`` from port a to port b, shaft torque ``τ = D_r Δp`` with ``Δp = p_b − p_a``.
``leakage``
    Internal laminar leakage from b back to a, ``Q = D_r ω − K_l Δp`` with ``K_l = K_leak ν_ref/ν``
    (Hagen–Poiseuille: ∝ 1/viscosity), and the Wilson-type torque
    ``τ = D_r Δp + b_v ω + (T_c + C_f D_r |Δp|) tanh(ω/ω_s)`` with the viscous term ∝ viscosity,
    ``b_v = b_p ν/ν_fric`` (Stribeck/Wilson: viscous shear ∝ μ) (docs/parameters.md §6). ν is the oil's
    viscosity at its temperature (``oil.T``, :mod:`.viscosity`).

Losses: ``K_l Δp²`` (leakage) and ``(τ − D_r Δp) ω`` (friction), both ≥ 0.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port, smooth_abs, smooth_sign
from .viscosity import viscosity

__all__ = ["LEVELS", "PumpParams", "Pump"]

LEVELS = ("ideal", "leakage")


@dataclass(frozen=True)
class PumpParams(ParamSet):
    """Komagata et al. 2019 pump: not published; estimates of docs/parameters.md §2 (class C)."""

    D_r: float = param(0.2e-6 / (2 * 3.141592653589793), "m3/rad", 1e-10, 1e-4,
                       "displacement per radian (0.2 cm³/rev)", "estimate: docs/parameters.md §2", estimate=True, lo_open=True)
    J_p: float = param(1e-6, "kg.m2", 0.0, 1.0, "pump rotor inertia", "estimate: docs/parameters.md §2", estimate=True)
    K_leak: float = param(2.5e-13, "m3/(s.Pa)", 0.0, 1e-9, "internal leakage coefficient at ν_ref",
                          "estimate: η_v = 0.9 at 4 MPa, docs/parameters.md §2", estimate=True)
    nu_ref: float = param(32e-6, "m2/s", 1e-7, 1e-2, "viscosity at which K_leak is given", "ISO VG 32 at 40 °C", lo_open=True)
    T_c: float = param(5e-3, "N.m", 0.0, 1.0, "pump Coulomb friction", "estimate: 20-sim 2 % rule, docs/parameters.md §2", estimate=True)
    b_p: float = param(2e-6, "N.m.s/rad", 0.0, 1.0, "pump viscous friction at ν_fric", "estimate: docs/parameters.md §2", estimate=True)
    nu_fric: float = param(70e-6, "m2/s", 1e-7, 1e-2, "viscosity at which b_p is given",
                           "estimate: room temperature, ISO VG 32 (docs/parameters.md §4)", estimate=True, lo_open=True)
    C_f: float = param(0.176, "1", 0.0, 2.0, "pressure-proportional torque loss (η_m = 1/(1 + C_f) = 0.85)",
                       "estimate: η_m = 0.85, docs/parameters.md §2", estimate=True)
    omega_s: float = param(1.0, "rad/s", 1e-4, 1e3, "speed scale of the smooth Coulomb friction", "numerics: smoothing", lo_open=True)
    dp_s: float = param(1e3, "Pa", 1e-3, 1e6, "pressure scale of the smooth |Δp| in the torque loss", "numerics: smoothing", lo_open=True)


class Pump(Component):
    """Ports: ``a`` (low side, hydraulic), ``b`` (high side, hydraulic), ``shaft`` (rotational). The pump
    defines the flows at a and b, the torque on its shaft and its rotor inertia ``J_p`` on the shaft; it
    reads both pressures and the shaft speed. The leakage reads the oil's viscosity ν (shared table)."""

    LEVELS = LEVELS
    USES = {"ideal": ("D_r", "J_p"),
            "leakage": ("D_r", "J_p", "K_leak", "nu_ref", "T_c", "b_p", "nu_fric", "C_f", "omega_s", "dp_s")}

    def ports(self):
        return {"a": Port("hydraulic", description="inlet (low side)"),
                "b": Port("hydraulic", description="outlet (high side)"),
                "shaft": Port("rotational", description="drive shaft")}

    def build(self, c):
        q = c.params("pump", *self.USES[self.level])
        a, b, shaft = c.port("a"), c.port("b"), c.port("shaft")
        omega = shaft.omega
        dp = b.p - a.p
        if self.level == "ideal":
            Q = q.D_r * omega
            tau = q.D_r * dp
        else:
            o = c.params("oil", "T", "nu_40", "nu_100")
            nu = viscosity(o.T, o.nu_40, o.nu_100)          # Walther curve at the oil's temperature
            c.output("oil.viscosity", nu, "m2/s", "kinematic viscosity of the oil at oil.T")
            K_l = q.K_leak * q.nu_ref / nu
            Q = q.D_r * omega - K_l * dp
            tau_loss = q.b_p * nu / q.nu_fric * omega + (q.T_c + q.C_f * q.D_r * smooth_abs(dp, q.dp_s)) * smooth_sign(omega, q.omega_s)
            tau = q.D_r * dp + tau_loss
            c.power("loss", K_l * dp * dp + tau_loss * omega)
        c.output("pump.flow", Q, "m3/s", "net pump delivery to the high side")
        c.define("a", "q", Q)          # drawn in at a …
        c.define("b", "q", -Q)         # … delivered out of b
        c.define("shaft", "tau", tau)  # the torque the shaft exerts on the pump
        c.define("shaft", "J", q.J_p)  # the rotor inertia rides on the shaft
