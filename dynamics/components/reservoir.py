"""Low-side reservoir: the rubber-membrane oil store of the paper (or an ideal tank).

State: ``reservoir.V`` [m³], oil volume in the reservoir; ``dV/dt = q`` (flow into the reservoir).

Levels
------
``tank``
    Ideal tank at constant gauge pressure ``p_tank``.
``membrane``
    The paper's NBR sheet: ``p_low = p_m(V) = dW_r/dV`` from the same biaxial neo-Hookean strain energy
    ``W_r(V)`` and Ramanujan stretch as the static model (:func:`static_model.membrane_pressure`), so
    ``−n a² π d · p_m(V0 − n a² π d θ) = μ_sr ζ_r(θ)`` exactly. With the paper's half-ellipsoid cap of fixed
    base radius the stretch grows about linearly with V, so p_m(V) rises monotonically: there is no
    balloon-like pressure peak (docs/model.md; checked up to 1 litre in the tests).

Bound: ``reservoir.V > 0`` (declared with the state; the domain check, its message and the FMU's min
come from that declaration).
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import static_model as sm
from ..parameters import ParamSet, param
from .interfaces import Component, Port

__all__ = ["LEVELS", "ReservoirParams", "Reservoir"]

LEVELS = ("tank", "membrane")


@dataclass(frozen=True)
class ReservoirParams(ParamSet):
    """Reservoir parameters beyond the paper's Table 1 (R, t, V0, μ_sr live in GripperParams)."""

    p_tank: float = param(0.0, "Pa", -1e5, 1e7, "gauge pressure of the ideal tank (tank level)", "assumed")


class Reservoir(Component):
    """Port ``port`` (hydraulic, to the pump inlet) and ``sense`` (pressure tap). State ``reservoir.V`` with
    its hard bound V > 0: an empty reservoir is outside the model (the pump would draw air)."""

    LEVELS = LEVELS
    USES = {"tank": ("p_tank",), "membrane": ()}
    GRIPPER = {"tank": ("V0",), "membrane": ("R", "t", "V0", "mu_sr")}

    def ports(self):
        return {"port": Port("hydraulic", description="to the pump inlet"),
                "sense": Port("pressure", description="pressure tap (to a sensor)")}

    def build(self, c):
        q = c.params("reservoir", *self.USES[self.level])
        g = c.params("gripper", *self.GRIPPER[self.level])
        V = c.state("reservoir.V", "m3", "oil volume in the reservoir", 0.0, nominal=1e-5, lo=0.0, lo_open=True,
                    bound_message="the reservoir ran empty (its oil is all in the fingers); lower the command",
                    bound_reason="reservoir empty")
        if self.level == "tank":
            p = q.p_tank
        else:
            p = sm.membrane_pressure(V, g)
            c.power("stored", sm.reservoir_strain_energy(V, g))
        port = c.port("port")
        c.define("port", "p", p)
        c.define("sense", "p", p)
        c.der(V, port.q)
        if self.level == "tank":  # hydraulic power delivered into the ideal tank (environment)
            c.power("object", p * port.q)
        # this state closes the oil balance in the steady-state solve
        c.conserve("oil", V, g.V0, balance=V, nominal=1e-5)
        c.output("p_low", p, "Pa", "low-side (reservoir) gauge pressure")
        c.output("p_low_abs", p + c.params("oil", "p_atm").p_atm, "Pa", "low-side absolute pressure")
        c.output("reservoir.volume", V, "m3", "oil volume in the reservoir")
