"""Low-side reservoir: the rubber-membrane oil store of the paper (or an ideal tank).

State: ``reservoir.V`` [m³], oil volume in the reservoir; ``dV/dt = q`` (flow into the reservoir).

Levels
------
``tank``
    Ideal tank at constant gauge pressure ``p_tank``.
``membrane``
    The paper's NBR sheet: ``p_low = p_m(V) = dW_r/dV`` from the same biaxial neo-Hookean strain energy
    ``W_r(V)`` and Ramanujan stretch as the static model (:func:`static_model.membrane_pressure`), so
    ``−n a² π d · p_m(V0 − n a² π d θ) = μ_sr ζ_r(θ)`` exactly. p_m(V) has a peak (balloon behaviour).
"""

from __future__ import annotations

from dataclasses import dataclass

from .. import static_model as sm
from ..parameters import ParamSet, param
from .interfaces import HydraulicPort, ModelBuilder

LEVELS = ("tank", "membrane")


@dataclass(frozen=True)
class ReservoirParams(ParamSet):
    """Reservoir parameters beyond the paper's Table 1 (R, t, V0, μ_sr live in GripperParams)."""

    p_tank: float = param(0.0, "Pa", -1e5, 1e7, "gauge pressure of the ideal tank (tank level)", "assumed")


def build(b: ModelBuilder, level: str, ps: ReservoirParams, g, V_start):
    """Declare the reservoir; ``g`` is the gripper parameter namespace. Returns (port, V, finish)."""
    q = b.params("reservoir", ps)
    V = b.state("reservoir.V", "m3", "oil volume in the reservoir", V_start, nominal=1e-5)
    if level == "tank":
        p = q.p_tank
    elif level == "membrane":
        p = sm.membrane_pressure(V, g)
        b.add_power("stored", sm.reservoir_strain_energy(V, g))
    else:
        raise ValueError(level)

    def finish(q_in):
        b.der(V, q_in)
        if level == "tank":  # hydraulic power delivered into the ideal tank (environment)
            b.add_power("object", p * q_in)

    return HydraulicPort(p=p, q=None), V, finish
