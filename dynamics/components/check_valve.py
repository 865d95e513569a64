"""A check valve in the pump's suction line, with the small cavity between its seat and the pump inlet.

It lets oil from the reservoir side (port ``a``) to the pump inlet (port ``b``) and not back: when the motor
stops, the fingers cannot push their oil back through the pump into the reservoir (the grip holds without
power). Flow ``q = K_cv ε softplus((p_a − p_c − p_crack)/ε)`` from a to the cavity (the rounded kink of
:mod:`.limits`, ``ε = dp_cv_s``); the cavity's pressure ``p_c`` (state ``NAME.p`` [Pa]) follows
``dp_c/dt = β/V_c (q + q_b)`` with ``q_b`` the flow into the valve at b (minus the pump's intake); ``β`` is the
oil's bulk modulus (``oil.beta``). Loss ``q (p_a − p_c)``, stored ``V_c p_c² / (2β)``; the cavity's oil
``V_c (1 + p_c/β)`` counts in the conserved oil.

At rest no oil moves through the valve, so the cavity's derivative vanishes for any ``p_c`` below the opening
(a statically indeterminate state): the level says how the rest fixes it (:meth:`Context.rest_closure`):

``cavity``
    homotopy: the cavity at the inlet pressure, the rest of the valve just open (as without the valve; the
    same rest as the plant with a plain line);
``cavity-held``
    declared: the cavity at ``check.p_hold`` (a pressure the pump's leakage left trapped).

Causality: the reservoir side gives the pressure at a and reads the flow; the valve gives the cavity's pressure
at b and reads the pump's intake (no algebraic loop with the leaking pump: the cavity is a state).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port
from .limits import softplus


@dataclass(frozen=True)
class CheckParams(ParamSet):
    """A small poppet check valve (example values)."""

    K_cv: float = param(1e-10, "m3/(s.Pa)", 1e-16, 1e-6, "flow gain once open",
                        "example: the pump's full delivery at 0.2 MPa over cracking", estimate=True, lo_open=True)
    p_crack: float = param(2e4, "Pa", 0.0, 1e6, "cracking pressure (a − cavity)", "example: 0.2 bar spring",
                           estimate=True)
    dp_cv_s: float = param(500.0, "Pa", 1e-3, 1e5, "rounding length of the opening kink (p_crack/40 by default: "
                           "at rest, Δp = 0, the flow is e^-40 of the open valve's scale, ~1e-24 m3/s)",
                           "numerics: smoothing", lo_open=True)
    V_c: float = param(1e-6, "m3", 1e-9, 1e-3, "cavity volume between the seat and the pump inlet",
                       "example: 1 cm³", estimate=True, lo_open=True)
    p_hold: float = param(0.0, "Pa", -1e5, 1e7, "cavity gauge pressure at rest (level cavity-held)",
                          "declared: what the pump's leakage left trapped", estimate=True)


class CheckValve(Component):
    """Ports ``a`` (from the reservoir side) and ``b`` (to the pump inlet), both ``hydraulic``."""

    LEVELS = ("cavity", "cavity-held")
    PARAMS = {"check": CheckParams}

    def ports(self):
        return {"a": Port("hydraulic", description="from the reservoir side"),
                "b": Port("hydraulic", description="to the pump inlet (the cavity)")}

    def build(self, c):
        q = c.params("check", "K_cv", "p_crack", "dp_cv_s", "V_c")
        beta = c.params("oil", "beta").beta
        a, b = c.port("a"), c.port("b")
        n = self.name
        p_c = c.state(f"{n}.p", "Pa", "gauge pressure in the check valve's cavity", 0.0, nominal=1e6)
        Q = q.K_cv * q.dp_cv_s * softplus((a.p - p_c - q.p_crack) / q.dp_cv_s)
        c.define("a", "q", Q)
        c.define("b", "p", p_c)
        c.der(p_c, beta / q.V_c * (Q + b.q))
        if self.level == "cavity":
            c.rest_closure(p_c, p_c - a.p, f"{n}: the cavity at the inlet pressure, the valve just open "
                                           "(as without the valve)", how="homotopy")
            c.guess(p_c, a.p)
        else:
            hold = c.params("check", "p_hold").p_hold
            c.rest_closure(p_c, p_c - hold, f"{n}: the cavity at check.p_hold", how="declared")
            c.guess(p_c, hold)
        c.conserve("oil", q.V_c * (1 + p_c / beta), q.V_c, unit="m3")
        c.power("loss", Q * (a.p - p_c))
        c.power("stored", 0.5 * q.V_c * p_c * p_c / beta)
        c.output(f"{n}.flow", Q, "m3/s", "flow through the check valve")
        c.output(f"{n}.p_cavity", p_c, "Pa", "gauge pressure in the check valve's cavity")


__all__ = ["CheckParams", "CheckValve"]
