"""A spring-loaded piston accumulator in the line to the fingers (an optional in-line component).

Level ``spring``: a piston on a linear spring without preload holds ``V`` [m³] of oil at the pressure
``V / C_a`` (``C_a`` [m³/Pa], the compliance: the piston area squared over the spring rate), behind an inlet
orifice with a laminar resistance ``R_a`` [Pa·s/m³]: ``dV/dt = (p − V/C_a) / R_a`` with ``p`` the line's
pressure. Stored energy ``V² / (2 C_a)``, loss ``R_a (dV/dt)²``. Its stroke ends at ``V_max`` (the state's
upper bound: beyond it the piston is on its stop, outside this model).

Both ports are ``chamber`` ports: the oil behind the piston is part of the chamber the high-side node sees
(``a.V = b.V + V``), the nominal volume and rest pressure pass through, and the flow at ``a`` is the flow on to
the fingers plus what the piston takes. Causality: next to compressible oil the pressure comes from ``a``
(``forward``), next to quasi-static fingers from ``b`` (``backward``); the assembly picks (so it works at every
rung, and beside a hose on the same line).

The default values are an example (1 cm³ per MPa behind a 2 ms inlet), not a catalogue accumulator.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port


@dataclass(frozen=True)
class AccumulatorParams(ParamSet):
    """A small spring accumulator (example values)."""

    C_a: float = param(1e-12, "m3/Pa", 1e-16, 1e-8, "compliance: oil volume taken per pressure (A²/k)",
                       "example: 1 cm³ per MPa", estimate=True, lo_open=True)
    R_a: float = param(2e9, "Pa.s/m3", 1e6, 1e14, "laminar resistance of the inlet orifice",
                       "example: time constant R_a C_a = 2 ms", estimate=True, lo_open=True)
    V_max: float = param(5e-6, "m3", 1e-9, 1e-3, "stroke: the largest oil volume the piston takes",
                         "example: 5 cm³", estimate=True, lo_open=True)


class Accumulator(Component):
    """Ports ``a`` (node side) and ``b`` (fingers side), both ``chamber``. State ``NAME.V`` [m³]."""

    LEVELS = ("spring",)
    PARAMS = {"accumulator": AccumulatorParams}

    def ports(self):
        return {"a": Port("chamber", description="from the high-side node"),
                "b": Port("chamber", description="on to the fingers")}

    def causalities(self):
        return ("forward", "backward")

    def build(self, c):
        q = c.params("accumulator", "C_a", "R_a")
        a, b = c.port("a"), c.port("b")
        n = self.name
        # the stroke is a bound, not a term of an equation: a number from the parameter set (not a model parameter)
        ps = self.plant_params.sets().get("accumulator") or AccumulatorParams()
        V = c.state(f"{n}.V", "m3", "oil in the accumulator", 0.0, nominal=1e-6, hi=float(ps.V_max),
                    bound_message=f"the accumulator '{n}' is full (its piston on its stop at accumulator.V_max)",
                    bound_reason="accumulator full")
        if self.causality == "backward":
            p = b.p
            c.define("a", "p", p)
        else:
            p = a.p
            c.define("b", "p", p)
        rate = (p - V / q.C_a) / q.R_a
        c.der(V, rate)
        if self.causality == "backward":
            c.define("b", "q", rate - a.q)
        else:
            c.define("a", "q", rate - b.q)
        c.define("a", "V", b.V + V)
        c.define("a", "V_nom", b.V_nom)
        c.define("a", "p_rest", b.p_rest)
        c.guess(V, q.C_a * b.p_rest)                 # at rest the piston holds the line's rest pressure
        c.power("stored", 0.5 * V * V / q.C_a)
        c.power("loss", q.R_a * rate * rate)
        c.output(f"{n}.p", V / q.C_a, "Pa", "pressure behind the accumulator's piston")
        c.output(f"{n}.volume", V, "m3", "oil in the accumulator")


__all__ = ["AccumulatorParams", "Accumulator"]
