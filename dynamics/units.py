"""Unit strings and conversions: SI inside, display units at the edges.

Every unit string used anywhere in hydrogrip (parameter metadata, CSV headers,
CLI flags, FMU ``UnitDefinitions``/``displayUnit``) is defined here once.
A unit maps to its SI base unit and a factor: ``value_SI = factor * value``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Unit", "UNITS", "DISPLAY", "UnitError", "unit", "to_si", "from_si", "display_unit"]


@dataclass(frozen=True)
class Unit:
    """A unit: its SI base unit and the factor from this unit to SI."""

    name: str
    si: str
    factor: float


_UNITS = [
    # SI base/derived units (factor 1)
    Unit("1", "1", 1.0),
    Unit("m", "m", 1.0),
    Unit("m2", "m2", 1.0),
    Unit("m3", "m3", 1.0),
    Unit("kg", "kg", 1.0),
    Unit("s", "s", 1.0),
    Unit("rad", "rad", 1.0),
    Unit("Pa", "Pa", 1.0),
    Unit("N", "N", 1.0),
    Unit("N.m", "N.m", 1.0),
    Unit("A", "A", 1.0),
    Unit("V", "V", 1.0),
    Unit("W", "W", 1.0),
    Unit("J", "J", 1.0),
    Unit("Ohm", "Ohm", 1.0),
    Unit("H", "H", 1.0),
    Unit("rad/s", "rad/s", 1.0),
    Unit("rad/s2", "rad/s2", 1.0),
    Unit("m/s2", "m/s2", 1.0),
    Unit("m/s", "m/s", 1.0),
    Unit("s/m", "s/m", 1.0),
    Unit("N/m", "N/m", 1.0),
    Unit("N.m/A", "N.m/A", 1.0),
    Unit("V.s/rad", "V.s/rad", 1.0),
    Unit("kg.m2", "kg.m2", 1.0),
    Unit("N.m.s/rad", "N.m.s/rad", 1.0),
    Unit("N.m/rad", "N.m/rad", 1.0),
    Unit("m3/rad", "m3/rad", 1.0),
    Unit("m3/s", "m3/s", 1.0),
    Unit("m3/(s.Pa)", "m3/(s.Pa)", 1.0),
    Unit("m3/Pa", "m3/Pa", 1.0),
    Unit("Pa.s", "Pa.s", 1.0),
    Unit("Pa.s/m3", "Pa.s/m3", 1.0),
    Unit("kg/m3", "kg/m3", 1.0),
    Unit("m2/s", "m2/s", 1.0),
    Unit("Hz", "Hz", 1.0),
    Unit("Pa/rad", "Pa/rad", 1.0),
    Unit("Pa/(rad.s)", "Pa/(rad.s)", 1.0),
    Unit("A/Pa", "A/Pa", 1.0),
    Unit("A/(Pa.s)", "A/(Pa.s)", 1.0),
    Unit("K", "K", 1.0),
    Unit("K/W", "K/W", 1.0),
    Unit("1/K", "1/K", 1.0),
    # display units
    Unit("mm", "m", 1e-3),
    Unit("cm", "m", 1e-2),
    Unit("cm3", "m3", 1e-6),
    Unit("mm3", "m3", 1e-9),
    Unit("deg", "rad", math.pi / 180.0),
    Unit("MPa", "Pa", 1e6),
    Unit("kPa", "Pa", 1e3),
    Unit("GPa", "Pa", 1e9),
    Unit("bar", "Pa", 1e5),
    Unit("ms", "s", 1e-3),
    Unit("rpm", "rad/s", 2.0 * math.pi / 60.0),
    Unit("deg/s", "rad/s", math.pi / 180.0),
    Unit("g.cm2", "kg.m2", 1e-7),
    Unit("mN.m", "N.m", 1e-3),
    Unit("mH", "H", 1e-3),
    Unit("cm3/rev", "m3/rad", 1e-6 / (2.0 * math.pi)),
    Unit("cSt", "m2/s", 1e-6),
    Unit("kHz", "Hz", 1e3),
    Unit("MPa/rad", "Pa/rad", 1e6),
    Unit("MPa/(rad.s)", "Pa/(rad.s)", 1e6),
]

UNITS: dict[str, Unit] = {u.name: u for u in _UNITS}

#: The display unit hydrogrip shows for each SI unit (plots, CSV, FMU displayUnit).
DISPLAY: dict[str, str] = {
    "rad": "deg",
    "Pa": "MPa",
    "rad/s": "rpm",
    "m3": "cm3",
}


class UnitError(ValueError):
    """A unit string is unknown or of the wrong dimension."""


def unit(name: str) -> Unit:
    """Look a unit up by name, with a clear error if unknown."""
    try:
        return UNITS[name]
    except KeyError:
        raise UnitError(f"unknown unit '{name}' (known: {', '.join(sorted(UNITS))})") from None


def to_si(value: float, from_unit: str, si_unit: str) -> float:
    """Convert ``value`` given in ``from_unit`` to ``si_unit``; error if dimensions differ."""
    u = unit(from_unit)
    if u.si != si_unit:
        raise UnitError(f"unit '{from_unit}' is not a unit of {si_unit}")
    return float(value) * u.factor


def from_si(value, to_unit: str):
    """Convert an SI value (scalar or array) to ``to_unit``."""
    return value / unit(to_unit).factor


def display_unit(si_unit: str) -> str:
    """The display unit for an SI unit (itself when none is defined)."""
    return DISPLAY.get(si_unit, si_unit)
