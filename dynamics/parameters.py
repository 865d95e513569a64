"""Parameters as data: frozen dataclasses whose fields carry unit, bounds, description and source.

A component's parameters are a frozen dataclass derived from :class:`ParamSet`; each field is
declared with :func:`param`. Bounds are checked once, when the object is made; the error names the
field, its unit and its valid range. Values are SI.

Parameter sets can be overridden from a TOML/JSON file or from ``NAME=VALUE`` strings; values may
carry a unit (``"5 mm"``, ``{value = 5, unit = "mm"}``) and are converted to SI, with an error if the
unit is of the wrong dimension.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from . import units
from .errors import InputError


class ParameterError(InputError):
    """A parameter value is invalid: the message names the field, its unit and its valid range."""


def param(default: float, unit: str, lo: float, hi: float, description: str, source: str,
          *, lo_open: bool = False, integer: bool = False, estimate: bool = False):
    """Declare a parameter field.

    Parameters
    ----------
    default : float
        Default value in SI units.
    unit : str
        SI unit string (see :mod:`hydrogrip.dynamics.units`).
    lo, hi : float
        Valid range (inclusive unless ``lo_open``).
    description : str
        One line, what the parameter is.
    source : str
        Paper table, datasheet, or ``"estimate: ..."``.
    estimate : bool
        True when the value is an engineering estimate rather than a measured/published value.
    """
    units.unit(unit)  # fail early on a typo
    meta = dict(unit=unit, lo=lo, hi=hi, description=description, source=source,
                lo_open=lo_open, integer=integer, estimate=estimate)
    return field(default=default, metadata=meta)


def _fmt_range(m: dict) -> str:
    lb = "(" if m["lo_open"] else "["
    return f"{lb}{m['lo']:g}, {m['hi']:g}] {m['unit']}"


@dataclass(frozen=True)
class ParamSet:
    """Base class of all parameter dataclasses: validation, metadata, overrides."""

    def __post_init__(self):
        for f in fields(self):
            if "unit" not in f.metadata:
                continue
            v = getattr(self, f.name)
            m = f.metadata
            where = f"{type(self).__name__}.{f.name}"
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"{where} must be a number in {m['unit']}, got {v!r}")
            if not math.isfinite(v):
                raise ParameterError(f"{where} = {v} {m['unit']} is not finite; valid range {_fmt_range(m)}")
            if m["integer"] and v != int(v):
                raise ParameterError(f"{where} = {v} must be a whole number in {_fmt_range(m)}")
            bad_lo = v <= m["lo"] if m["lo_open"] else v < m["lo"]
            if bad_lo or v > m["hi"]:
                raise ParameterError(
                    f"{where} = {v:g} {m['unit']} is outside its valid range {_fmt_range(m)}")

    # --- metadata -------------------------------------------------------------------------
    @classmethod
    def spec(cls, name: str) -> dict:
        """Metadata (unit, lo, hi, description, source, estimate) of field ``name``."""
        for f in fields(cls):
            if f.name == name:
                return dict(f.metadata)
        raise ParameterError(f"{cls.__name__} has no parameter '{name}' "
                             f"(known: {', '.join(cls.names())})")

    @classmethod
    def names(cls) -> list[str]:
        """Names of the numeric parameter fields, in declaration order."""
        return [f.name for f in fields(cls) if "unit" in f.metadata]

    def values(self) -> dict[str, float]:
        """Numeric values by name (SI)."""
        return {n: float(getattr(self, n)) for n in self.names()}

    def replace(self, **changes) -> "ParamSet":
        """A copy with some fields changed (validated)."""
        for k in changes:
            self.spec(k)
        return dataclasses.replace(self, **changes)

    def with_strings(self, assignments: dict[str, Any]) -> "ParamSet":
        """A copy with fields set from values that may carry units (``"5 mm"``)."""
        changes = {}
        for k, raw in assignments.items():
            m = self.spec(k)
            try:
                changes[k] = parse_value(raw, m["unit"], f"{type(self).__name__}.{k}")
            except ParameterError as e:
                raise ParameterError(f"{e}; valid range {_fmt_range(m)}") from None
            if m["integer"]:
                changes[k] = int(round(changes[k])) if float(changes[k]).is_integer() else changes[k]
        return self.replace(**changes)


def parse_assignments(items, what: str = "assignment", form: str = "NAME=VALUE") -> dict[str, str]:
    """``NAME=VALUE`` items (a list, or one comma-separated string) as a dict of stripped strings.

    ``what`` names the flag or option in the error (``"--set"``, ``"fidelity override"``).
    """
    if isinstance(items, str):
        items = [s for s in items.split(",") if s.strip()]
    out = {}
    for item in items or ():
        if "=" not in item:
            raise InputError(f"{what} '{item}' must be {form}")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k:
            raise InputError(f"{what} '{item}' has no name")
        out[k] = v
    return out


_VALUE_RE = re.compile(r"^\s*([-+0-9.eEinfaINFA]+)\s*(\S*)\s*$")


def parse_value(raw: Any, si_unit: str, where: str) -> float:
    """Parse ``raw`` (number, ``"5 mm"`` or ``{value, unit}``) into SI ``si_unit``."""
    if isinstance(raw, dict):
        if "value" not in raw:
            raise ParameterError(f"{where}: a table value needs 'value' (and 'unit')")
        val, u = raw["value"], raw.get("unit", si_unit)
    elif isinstance(raw, str):
        mt = _VALUE_RE.match(raw)
        if not mt:
            raise ParameterError(f"{where}: cannot read '{raw}' as a number with a unit of {si_unit}")
        val, u = mt.group(1), (mt.group(2) or si_unit)
    else:
        val, u = raw, si_unit
    try:
        val = float(val)
    except (TypeError, ValueError):
        raise ParameterError(f"{where}: '{raw}' is not a number (with an optional unit of {si_unit})") from None
    try:
        return units.to_si(val, u, si_unit)
    except units.UnitError as e:
        raise ParameterError(f"{where}: {e} (expected a unit of {si_unit})") from None


def read_table(path: str | Path) -> dict:
    """Read a TOML or JSON parameter file into a dict (clear error if unreadable)."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"parameter file '{path}' does not exist")
    text = p.read_text()
    try:
        if p.suffix.lower() == ".json":
            return json.loads(text)
        import tomllib
        return tomllib.loads(text)
    except Exception as e:  # noqa: BLE001 - reported as one line
        raise ParameterError(f"parameter file '{path}' cannot be parsed: {e}") from None


def describe(ps: ParamSet) -> list[dict]:
    """Rows (name, value, unit, range, description, source, estimate) for docs and reports."""
    rows = []
    for n in ps.names():
        m = ps.spec(n)
        rows.append(dict(name=n, value=getattr(ps, n), unit=m["unit"], range=_fmt_range(m),
                         description=m["description"], source=m["source"], estimate=m["estimate"]))
    return rows
