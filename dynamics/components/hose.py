"""A laminar hose resistance in the line from the high-side oil to the fingers (an optional component).

Not part of the default plant: it shows (and tests) how a component is added — this file and two
connection lines, no change to the assembly::

    system = GRIPPER.extend(components={"hose": Hose}, levels={"hose": "laminar"},
                            remove=[("oil.fingers", "fingers.port")],
                            connections=[("oil.fingers", "hose.a"), ("hose.b", "fingers.port")])

Level ``laminar``: ``p_b = p_a − R_h q`` with ``q`` the flow through the hose towards the fingers (Hagen–
Poiseuille: the drop is proportional to the flow); dissipated power ``R_h q²``. Both ports are ``chamber``
ports: the chamber's volume, nominal volume and rest pressure pass through unchanged (the hose's own oil
volume is neglected). Causality: the hose reads the node's pressure at ``a`` and the fingers' flow at
``b`` next to compressible oil (causality ``forward``), and the fingers' pressure at ``b`` and the node's
flow at ``a`` next to quasi-static fingers (``backward``); the assembly picks the one that fits
(:func:`~hydrogrip.dynamics.assembly.choose_causality`), so the hose works at every rung.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port

__all__ = ["LEVELS", "HoseParams", "Hose"]

LEVELS = ("laminar",)


@dataclass(frozen=True)
class HoseParams(ParamSet):
    """The hose's laminar resistance (an example value, not a measurement)."""

    R_h: float = param(1e9, "Pa.s/m3", 0.0, 1e14, "laminar resistance of the hose (Δp per flow)",
                       "example: 1 m of 4 mm bore with ISO VG 32 at 22 °C is ~1e10", estimate=True)


class Hose(Component):
    """Ports ``a`` (node side) and ``b`` (fingers side), both ``chamber``."""

    LEVELS = LEVELS
    PARAMS = {"hose": HoseParams}

    def ports(self):
        return {"a": Port("chamber", description="from the high-side node"),
                "b": Port("chamber", description="to the fingers")}

    def causalities(self):
        return ("forward", "backward")

    def build(self, c):
        q = c.params("hose", "R_h")
        a, b = c.port("a"), c.port("b")
        if self.causality == "backward":             # the fingers side gives the pressure (quasi-static fingers)
            flow = a.q                               # what comes in at a goes on to the fingers
            c.define("a", "p", b.p + q.R_h * flow)
            c.define("b", "q", -flow)
        else:                                        # the node side gives the pressure (compressible oil)
            flow = -b.q                              # on towards the fingers (b.q is into the hose at b)
            c.define("b", "p", a.p - q.R_h * flow)
            c.define("a", "q", flow)                 # what goes on to the fingers comes in at a
        for var in ("V", "V_nom", "p_rest"):
            c.define("a", var, getattr(b, var))
        c.power("loss", q.R_h * flow * flow)
        c.output("hose.dp", q.R_h * flow, "Pa", "pressure drop along the hose")
