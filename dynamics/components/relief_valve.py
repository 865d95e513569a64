"""Pressure-relief valve from the high side (fingers) to the low side (reservoir).

Levels
------
``none``
    No valve: nothing guards the fingers against over-pressure.
``valve``
    A direct-acting relief valve with a linear flow characteristic above its cracking pressure:
    ``q = K_rv · max(Δp − p_crack, 0)`` from high to low side, ``Δp = p_high − p_low``. The kink is
    rounded with the softplus of :mod:`.limits` (length ``dp_rv_s``, numerics: within
    ``K_rv dp_rv_s ln 2`` of the hard law, and exactly zero flow ~40 ``dp_rv_s`` below cracking).
    The pressure above cracking needed to pass a flow is the *override* ``q/K_rv``: the default gain
    passes the pump's full no-load delivery (D_r · V_supply/K_e ≈ 1.9e-5 m³/s) at 0.19 MPa above
    cracking (a 500 N push that crushes the fingers at ~50 cm³/s needs ~0.5 MPa). The valve's time
    constant against the oil's capacitance, C/K_rv ≈ 0.4 ms, is kept above the closed loop's RK4 substep. Loss ``q Δp ≥ 0``.

Cracking pressure default 4.0 MPa: the pressure at which the paper's FEM check of the fingertip
parts was made (235 MPa in the A5052 cap against 260 MPa strength) — the valve keeps the structure
within what was checked.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port
from .limits import softplus

__all__ = ["LEVELS", "ReliefParams", "flow", "ReliefValve"]

LEVELS = ("none", "valve")


@dataclass(frozen=True)
class ReliefParams(ParamSet):
    """Relief valve (an estimate: the paper has no valve; sized to guard the FEM-checked 4 MPa)."""

    p_crack: float = param(4.0e6, "Pa", 1e4, 1e8, "cracking pressure (differential, high − low side)",
                           "paper: FEM check of the fingertip parts at 4 MPa", estimate=True, lo_open=True)
    K_rv: float = param(1.0e-10, "m3/(s.Pa)", 1e-16, 1e-6, "flow gain above cracking",
                        "estimate: full pump delivery at 0.19 MPa override", estimate=True, lo_open=True)
    dp_rv_s: float = param(1e3, "Pa", 1e-3, 1e6, "rounding length of the cracking kink",
                           "numerics: smoothing, converged (benchmarks/results/smoothing_convergence.md)", lo_open=True)


def flow(q, dp):
    """Flow through the valve from high to low side [m³/s] at differential pressure ``dp`` [Pa]."""
    return q.K_rv * q.dp_rv_s * softplus((dp - q.p_crack) / q.dp_rv_s)


class ReliefValve(Component):
    """The manifold between the pump and the two sides, with the relief valve across it.

    Ports: ``low`` (to the reservoir), ``pump_a`` (to the pump inlet), ``pump_b`` (to the pump outlet),
    ``high`` (to the high-side oil). The pressures pass through (the pump sees the reservoir's and the
    high side's); the flows pass through too, less the valve's flow ``q`` from high to low:
    the high side receives the pump's delivery − q, the reservoir gives the pump's intake − q.
    ``none``: a plain pass-through.
    """

    LEVELS = LEVELS
    PARAMS = {"relief": ReliefParams}
    USES = {"none": (), "valve": ("p_crack", "K_rv", "dp_rv_s")}

    def ports(self):
        return {"low": Port("hydraulic", description="to the reservoir"),
                "pump_a": Port("hydraulic", description="to the pump inlet"),
                "pump_b": Port("hydraulic", description="to the pump outlet"),
                "high": Port("hydraulic", description="to the high-side oil")}

    def build(self, c):
        low, a, b, high = c.port("low"), c.port("pump_a"), c.port("pump_b"), c.port("high")
        c.define("pump_a", "p", low.p)
        c.define("pump_b", "p", high.p)
        if self.level == "valve":
            q = c.params("relief", *self.USES["valve"])
            dp = high.p - low.p
            Q = flow(q, dp)
            c.power("loss", Q * dp)
            c.output("relief.flow", Q, "m3/s", "flow through the relief valve, high to low side")
            # the steady-state solve searches with the valve shut; a hold at or above cracking is not a rest
            # (exactly zero flow only ~40 rounding lengths below it)
            c.steady_value("relief.K_rv", 0.0)
            c.rest_check(dp, q.p_crack - 40.0 * q.dp_rv_s, lambda th, v, crack: (
                f"holding theta = {th:.3f} deg needs dp = {v / 1e6:.4g} MPa, at or above the relief valve's cracking "
                f"pressure relief.p_crack = {crack / 1e6:g} MPa (the valve would open: no steady hold)"),
                shown=q.p_crack)
        else:
            Q = 0.0
        # flows into this component: at pump_b the pump's delivery comes in, at pump_a its intake goes out
        c.define("high", "q", Q - b.q)        # the high side receives b.q − Q
        c.define("low", "q", -a.q - Q)        # the reservoir gives −a.q (the intake) less the returned Q
