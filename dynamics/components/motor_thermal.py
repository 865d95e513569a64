"""The motor's thermal network (winding and housing), on the motor's ``winding`` heat port.

Levels
------
``off``
    No thermal state: the winding sits at the ambient temperature ``T_amb`` (so the motor's ``R`` is
    its datasheet value when ``T_amb`` = the motor's ``T_ref``, 25 °C). Nothing is added to the model.
``two-node``
    maxon's two-node network: ``C_w dT_w/dt = P_cu − (T_w − T_h)/R_th_wh``,
    ``C_h dT_h/dt = (T_w − T_h)/R_th_wh − (T_h − T_amb)/R_th_ha`` with ``C_w = tau_w/R_th_wh`` and
    ``C_h = tau_h/R_th_ha`` (the catalogue's thermal time constants of winding and motor, defined so),
    ``P_cu = R(T_w) i²`` from the motor (its R rises 0.39 %/K with the winding temperature). States
    ``motor.T_w``, ``motor.T_h`` [K] (start at ambient); outputs ``motor.winding_temp``,
    ``motor.housing_temp`` [K]. Steady state: ``T_w = T_amb + P_cu (R_th_wh + R_th_ha)``.

The heat is already a loss in the energy balance (the motor's ``R i²``); the thermal states store it
as heat and are not part of the mechanical/electrical balance. Datasheet (maxon EC 45 flat 70 W,
24 V): 6.64 K/W winding–housing, 2.55 K/W housing–ambient, 43.1 s and 127 s, 125 °C maximum.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..parameters import ParamSet, param
from .interfaces import Component, Port

__all__ = ["LEVELS", "ThermalParams", "MotorThermal"]

LEVELS = ("off", "two-node")


@dataclass(frozen=True)
class ThermalParams(ParamSet):
    """maxon EC 45 flat 70 W thermal data (catalogue page of the 24 V winding)."""

    R_th_wh: float = param(6.64, "K/W", 1e-3, 1e3, "thermal resistance winding–housing", "datasheet [S16]", lo_open=True)
    R_th_ha: float = param(2.55, "K/W", 1e-3, 1e3, "thermal resistance housing–ambient", "datasheet [S16]", lo_open=True)
    tau_w: float = param(43.1, "s", 1e-3, 1e5, "thermal time constant of the winding",
                         "maxon catalogue, EC 45 flat 70 W", lo_open=True)
    tau_h: float = param(127.0, "s", 1e-3, 1e6, "thermal time constant of the motor (housing)",
                         "maxon catalogue, EC 45 flat 70 W", lo_open=True)
    T_amb: float = param(298.15, "K", 200.0, 400.0, "ambient temperature", "datasheet rating condition: 25 °C")
    T_w_max: float = param(398.15, "K", 250.0, 600.0, "maximum permissible winding temperature",
                           "datasheet [S16]: 125 °C")


class MotorThermal(Component):
    """Port ``winding`` (heat): reads the copper loss, defines the winding temperature."""

    LEVELS = LEVELS
    PARAMS = {"thermal": ThermalParams}
    USES = {"off": ("T_amb",), "two-node": ("R_th_wh", "R_th_ha", "tau_w", "tau_h", "T_amb")}

    def ports(self):
        return {"winding": Port("heat", description="the motor winding")}

    def build(self, c):
        q = c.params("thermal", *self.USES[self.level])
        w = c.port("winding")
        if self.level == "off":
            c.define("winding", "T", q.T_amb)
            return
        T_amb0 = float(self.plant_params.sets()["thermal"].T_amb)
        T_w = c.state("motor.T_w", "K", "winding temperature", T_amb0, nominal=300.0, lo=0.0,
                      bound_message="the winding temperature went below absolute zero")
        T_h = c.state("motor.T_h", "K", "housing temperature", T_amb0, nominal=300.0, lo=0.0,
                      bound_message="the housing temperature went below absolute zero")
        q_wh = (T_w - T_h) / q.R_th_wh
        c.der(T_w, (w.P - q_wh) * q.R_th_wh / q.tau_w)
        c.der(T_h, (q_wh - (T_h - q.T_amb) / q.R_th_ha) * q.R_th_ha / q.tau_h)
        c.define("winding", "T", T_w)
        c.output("motor.winding_temp", T_w, "K", "winding temperature")
        c.output("motor.housing_temp", T_h, "K", "housing temperature")
