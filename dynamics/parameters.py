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
from .quantities import Quantity

__all__ = ["ParameterError", "param", "param_of", "ParamSet", "parse_assignments", "parse_value", "read_table",
           "describe", "SET_NAMES", "SET_ALIASES", "canonical_set", "is_parameter_file", "read_parameter_file"]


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
    quantity = Quantity("", unit, lo, hi, description, lo_open=lo_open, integer=integer)  # fails on a typo
    meta = dict(unit=unit, lo=lo, hi=hi, description=description, source=source,
                lo_open=lo_open, integer=integer, estimate=estimate, quantity=quantity)
    return field(default=default, metadata=meta)


def param_of(q: Quantity, default: float, source: str, description: str | None = None, *,
             estimate: bool = False):
    """A parameter field whose unit and range are those of a declared :class:`Quantity`.

    For a number that is both a parameter and a command-line or API argument (the controller's gains):
    its range is written once, in :mod:`hydrogrip.dynamics.quantities`, and the field takes it from there.
    """
    if q.hi_open:
        raise ValueError(f"{q.name}: a parameter range is closed above")
    return param(default, q.unit, q.lo, q.hi, description or q.description, source, lo_open=q.lo_open,
                 integer=q.integer, estimate=estimate)


def _fmt_range(m: dict) -> str:
    return m["quantity"].range_text(display=False)


@dataclass(frozen=True)
class ParamSet:
    """Base class of all parameter dataclasses: validation, metadata, overrides."""

    def __post_init__(self):
        for f in fields(self):
            if "unit" not in f.metadata:
                continue
            # the field's Quantity (declared by param()) is the one validator
            f.metadata["quantity"].check(getattr(self, f.name), f"{type(self).__name__}.{f.name}",
                                         describe=False, error=ParameterError)

    # --- metadata -------------------------------------------------------------------------
    @classmethod
    def spec(cls, name: str) -> dict:
        """Metadata (unit, lo, hi, description, source, estimate) of field ``name``."""
        for f in fields(cls):
            if f.name == name:
                return dict(f.metadata)
        raise ParameterError(f"{cls.__name__} has no parameter '{name}'{_nearest(name, cls.names())} "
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
    """Read a TOML or JSON parameter file into a dict (one-line error if unreadable, not UTF-8, not a table;
    :func:`hydrogrip.dynamics.fileio.read_table_file`: a byte-order mark and CRLF line ends are accepted)."""
    from .fileio import read_table_file

    try:
        return read_table_file(path, "--params")
    except ParameterError:
        raise
    except InputError as e:
        raise ParameterError(str(e)) from None


def describe(ps: ParamSet) -> list[dict]:
    """Rows (name, value, unit, range, description, source, estimate) for docs and reports."""
    rows = []
    for n in ps.names():
        m = ps.spec(n)
        rows.append(dict(name=n, value=getattr(ps, n), unit=m["unit"], range=_fmt_range(m),
                         description=m["description"], source=m["source"], estimate=m["estimate"]))
    return rows


# ---------------------------------------------------------------------------------------------
# Parameter files: one format for every command
# ---------------------------------------------------------------------------------------------
#: Names of the built-in parameter sets, for every command (``default`` is an alias of ``paper``).
SET_NAMES = ("paper", "table1")
SET_ALIASES = {"default": "paper"}


def canonical_set(name: str, what: str = "parameter set") -> str:
    """``paper`` / ``table1`` (``default`` → ``paper``); an unknown name names the nearest valid one."""
    if name in SET_NAMES:
        return name
    if name in SET_ALIASES:
        return SET_ALIASES[name]
    near = _nearest(name, SET_NAMES + tuple(SET_ALIASES)).strip()[1:-1]
    raise ParameterError(f"unknown {what} '{name}' (known: {', '.join(SET_NAMES)}, or a .toml/.json file"
                         + (f"; {near})" if near else ")"))


def _nearest(name: str, valid) -> str:
    import difflib

    near = difflib.get_close_matches(str(name), list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{near[0]}'?)" if near else ""


def is_parameter_file(spec) -> bool:
    """Whether ``spec`` names a parameter file (``.toml`` or ``.json``) rather than a set."""
    return isinstance(spec, (str, Path)) and str(spec).lower().endswith((".toml", ".json"))


def read_parameter_file(path, groups: dict, shorthand: str = "gripper") -> tuple[str, Any, dict]:
    """Read a parameter file (TOML or JSON), the one format of every command.

    The file may hold ``set = "paper" | "table1"`` (the base set; default ``paper``), ``w`` (joint
    weights: ``"fem"``, ``"uniform"`` or a list), one table per parameter group (``[pump]``,
    ``[gripper]`` …) and, as a shorthand, fields of the ``gripper`` group at the top level. Values may
    carry units (``"5 mm"``, ``{value = 5, unit = "mm"}``).

    Every name is checked: an unknown table, an unknown key in a table, or an unknown top-level key is
    an error naming the nearest valid name; every value is checked for its unit and range (the
    message names the file, the field, its unit and valid range).

    Parameters
    ----------
    path : str or Path
    groups : dict
        Group name → :class:`ParamSet` class (e.g. ``{"gripper": GripperParams, "pump": PumpParams}``).

    Returns
    -------
    (base, w, per_group)
        The base set's canonical name, the joint weights (None if not given) and
        ``{group: {field: raw value}}``.
    """
    table = dict(read_table(path))
    base = table.pop("set", "paper")
    if not isinstance(base, str):
        raise ParameterError(f"{path}: set = {base!r} must be a set name (known: {', '.join(SET_NAMES)})")
    try:
        base = canonical_set(base, "base set")
    except ParameterError as e:
        raise ParameterError(f"{path}: {e}") from None
    w = table.pop("w", None)
    per_group: dict[str, dict] = {}
    for key, val in table.items():
        if isinstance(val, dict) and "value" not in val:
            if key not in groups:
                raise ParameterError(f"{path}: unknown table [{key}]{_nearest(key, groups)} "
                                     f"(tables: {', '.join(groups)})")
            per_group.setdefault(key, {}).update(val)
        else:
            cls = groups[shorthand]
            if key not in cls.names():
                hint = _nearest(key, list(cls.names()) + list(groups))
                raise ParameterError(f"{path}: {cls.__name__} has no parameter '{key}'{hint} (top-level keys are "
                                     f"set, w and {shorthand} fields; known: {', '.join(cls.names())}; other "
                                     f"groups go in tables: {', '.join(f'[{g}]' for g in groups)})")
            per_group.setdefault(shorthand, {})[key] = val
    for g, values in per_group.items():
        cls = groups[g]
        for name, raw in values.items():
            if name not in cls.names():
                raise ParameterError(f"{path}: [{g}] {cls.__name__} has no parameter '{name}'"
                                     f"{_nearest(name, cls.names())} (known: {', '.join(cls.names())})")
            m = cls.spec(name)
            try:
                parse_value(raw, m["unit"], f"{cls.__name__}.{name}")
            except ParameterError as e:
                raise ParameterError(f"{path}: {e}; valid range {_fmt_range(m)}") from None
    return base, w, per_group
