"""A release valve from the high side to the low side, opened by a command (an optional component).

Level ``linear``: an on/off solenoid valve with a laminar opening, flow ``q = K_rel u (p_high − p_low)`` from
high to low side, ``u`` ∈ [0, 1] the input ``u_NAME`` (``u_release``; no dot: python-control reads a dot as SYSTEM.SIGNAL) (0 shut, the default; 1 open). Loss ``q (p_high −
p_low)``. Ports ``high`` and ``low`` (hydraulic) join the nodes they tap: each is one more port on the
connection set of the high-side line (relief.high, oil.pump) and of the low side (reservoir.port, relief.low),
reading the node's pressure and giving its flow.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port


@dataclass(frozen=True)
class ReleaseParams(ParamSet):
    """The release valve's gain (an example value)."""

    K_rel: float = param(2e-11, "m3/(s.Pa)", 1e-16, 1e-6, "flow gain when open",
                         "example: 20 cm³/s at 1 MPa, the fingers empty in ~0.1 s", estimate=True, lo_open=True)


class ReleaseValve(Component):
    """Ports ``high`` and ``low`` (hydraulic); input ``u_NAME`` [1]."""

    LEVELS = ("linear",)
    PARAMS = {"release": ReleaseParams}

    def ports(self):
        return {"high": Port("hydraulic", description="tap on the high-side line"),
                "low": Port("hydraulic", description="tap on the low side")}

    def build(self, c):
        k = c.params("release", "K_rel").K_rel
        hi, lo = c.port("high"), c.port("low")
        u = c.input(f"u_{self.name}", "1", "release valve command (0 shut, 1 open)", 0.0, 0.0, 1.0)
        dp = hi.p - lo.p
        Q = k * u * dp
        c.define("high", "q", Q)
        c.define("low", "q", -Q)
        c.power("loss", Q * dp)
        c.output(f"{self.name}.flow", Q, "m3/s", "flow through the release valve, high to low side")


__all__ = ["ReleaseParams", "ReleaseValve"]
