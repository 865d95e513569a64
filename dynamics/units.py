"""Unit strings and conversions: SI inside, display units at the edges — with pint's dimension algebra.

Every unit string of hydrogrip (parameter metadata, CSV headers, CLI flags, the FMU's ``UnitDefinitions``,
``displayUnit`` and the units of its derivatives) is read here, by one parser: the project's notation —
factors joined by ``.``, an exponent written after its unit, one ``/`` with an optional parenthesised
denominator (``Pa``, ``m3/(s.Pa)``, ``N.m.s/rad``, ``Pa/m3``, ``cm3/rev``) — is handed to pint
(https://pint.readthedocs.io), whose definitions give each unit its dimension and its factor to SI. Any unit
pint knows parses, derived or not; nothing here lists factors by hand. One change to pint's defaults: the
radian is a base dimension (``[angle]``), as in FMI's ``BaseUnit rad`` — so ``rad/s`` is not ``Hz``.

A :class:`Unit` is a spelling with its SI factor (``value_SI = factor * value``), the exponents of its SI base
units (kg, m, s, A, K, mol, cd, rad) and its coherent SI spelling. What pint resolved is kept in memory and in
a small file beside the compiled-code cache (``HYDROGRIP_JIT_CACHE``; ``off`` disables it), so a command
that meets only known spellings does not import pint (about 2 s) at all.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass

__all__ = ["Unit", "UNITS", "DISPLAY", "UnitError", "unit", "to_si", "from_si", "display_unit", "BASE", "spell", "registry", "same_dimension", "rate_unit", "NAMED"]

#: the SI base units, in FMI's ``BaseUnit`` order, and pint's dimension names for them
BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_DIMS = {"[mass]": "kg", "[length]": "m", "[time]": "s", "[current]": "A", "[temperature]": "K",
         "[substance]": "mol", "[luminosity]": "cd", "[angle]": "rad"}
#: hydrogrip's spellings pint does not have under that name, as pint definitions
_ALIASES = ("rev = revolution", "Ohm = ohm")
_PINT_NAME = {"kg": "kilogram", "m": "meter", "s": "second", "A": "ampere", "K": "kelvin", "mol": "mole",
              "cd": "candela", "rad": "radian"}
#: the version of this module's reading of pint (part of the cache file's key)
_SCHEME = 2


@dataclass(frozen=True)
class Unit:
    """A unit: its spelling, the factor from it to coherent SI and its SI base-unit exponents."""

    name: str
    factor: float
    exponents: tuple  # ((base unit, exponent), ...) in BASE order, zeros left out

    @property
    def si(self) -> str:
        """The coherent SI unit of the same dimension, spelled from base units (``kg/(m.s2)`` for Pa)."""
        return spell(dict(self.exponents))


class UnitError(ValueError):
    """A unit string is unknown or of the wrong dimension."""


# ---------------------------------------------------------------------------------------------
# the project's notation
# ---------------------------------------------------------------------------------------------
_TOKEN = re.compile(r"^([A-Za-z_]+|1)(-?\d+)?$")


def _factors(text: str, name: str) -> list[tuple[str, int]]:
    out = []
    for tok in [t for t in text.split(".") if t]:
        m = _TOKEN.match(tok)
        if not m:
            raise UnitError(f"unknown unit '{name}': cannot read '{tok}' (write units like m3/(s.Pa) or N.m/A)")
        out.append((m.group(1), int(m.group(2) or 1)))
    return out


def _parse(name: str) -> tuple[list, list]:
    """``(numerator, denominator)`` factor lists of a spelling (``m3/(s.Pa)``: [(m, 3)], [(s, 1), (Pa, 1)])."""
    s = str(name).strip()
    if not s:
        raise UnitError("empty unit")
    num, slash, den = s.partition("/")
    if "/" in den:
        raise UnitError(f"unknown unit '{name}': one '/' at most (write a/(b.c))")
    den = den.strip()
    if den.startswith("(") and den.endswith(")"):
        den = den[1:-1]
    if slash and not den:
        raise UnitError(f"unknown unit '{name}': nothing after '/'")
    n, d = _factors(num, name), _factors(den, name)
    if not n:
        raise UnitError(f"unknown unit '{name}'")
    return n, d


def _pint_expr(name: str) -> str:
    n, d = _parse(name)

    def join(fs):
        return " * ".join(f + (f" ** {e}" if e != 1 else "") for f, e in fs if f != "1") or "1"

    return join(n) + (f" / ({join(d)})" if d else "")


def spell(exponents: dict) -> str:
    """The project's spelling of base-unit exponents: ``{kg: 1, m: -1, s: -2}`` → ``kg/(m.s2)``."""
    def part(items):
        return ".".join(b + (str(e) if e != 1 else "") for b, e in items)

    num = [(b, e) for b in BASE if (e := exponents.get(b, 0)) > 0]
    den = [(b, -e) for b in BASE if (e := exponents.get(b, 0)) < 0]
    top = part(num) or "1"
    if not den:
        return top
    return f"{top}/{part(den)}" if len(den) == 1 else f"{top}/({part(den)})"


# ---------------------------------------------------------------------------------------------
# pint, on first need
# ---------------------------------------------------------------------------------------------
_REG = []


def registry():
    """pint's registry with hydrogrip's two changes (the radian a base dimension; the aliases)."""
    if _REG:
        return _REG[0]
    import importlib.resources as res

    import pint

    files = res.files("pint")
    text = (files / "default_en.txt").read_text(encoding="utf-8")
    text = text.replace("@import constants_en.txt", (files / "constants_en.txt").read_text(encoding="utf-8"))
    if "radian = [] = rad" not in text:  # pragma: no cover - a pint that changed its definition file
        raise RuntimeError("pint's definitions changed: 'radian = [] = rad' not found")
    text = text.replace("radian = [] = rad", "radian = [angle] = rad")
    ureg = pint.UnitRegistry(None)
    ureg.load_definitions(text.splitlines() + list(_ALIASES))
    _REG.append(ureg)
    return ureg


def _resolve_with_pint(name: str) -> Unit:
    ureg = registry()
    try:
        q = ureg.Quantity(1.0, ureg.parse_units(_pint_expr(name)))
    except UnitError:
        raise
    except Exception as e:  # noqa: BLE001 - pint's UndefinedUnitError, DefinitionSyntaxError, ...
        raise UnitError(f"unknown unit '{name}' ({type(e).__name__}: {e})") from None
    dims = dict(q.dimensionality)
    unknown = [d for d in dims if d not in _DIMS]
    if unknown:
        raise UnitError(f"unit '{name}' has a dimension outside SI ({', '.join(unknown)})")
    exps = {_DIMS[d]: int(e) if float(e).is_integer() else float(e) for d, e in dims.items() if e}
    coherent = " * ".join(f"{_PINT_NAME[b]} ** {e}" for b, e in exps.items()) or "dimensionless"
    try:
        factor = float(q.to(ureg.parse_units(coherent)).magnitude)
    except Exception as e:  # noqa: BLE001 - an offset unit (degC) has no factor
        raise UnitError(f"unit '{name}' cannot be converted by a factor ({e})") from None
    short = float(f"{factor:.6g}")
    if abs(short - factor) <= 1e-14 * abs(factor):  # a decimal factor pint's float arithmetic rounded ((0.01)**3 =
        factor = short                              # 1.0000000000000002e-06): the exact decimal, so 20 cm3 is 2e-05
    return Unit(name, factor, tuple((b, exps[b]) for b in BASE if b in exps))


# ---------------------------------------------------------------------------------------------
# what pint resolved: in memory and on disk
# ---------------------------------------------------------------------------------------------
_MEMO: dict[str, Unit] = {}
_DISK: dict = {"loaded": False, "path": None, "data": {}}


def _disk_path() -> str | None:
    env = os.environ.get("HYDROGRIP_JIT_CACHE")
    if env is not None and env.strip().lower() in ("off", "0", "no", ""):
        return None
    base = env or os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hydrogrip", "jit")
    try:
        from importlib.metadata import version

        pv = version("pint")
    except Exception:  # noqa: BLE001
        pv = "unknown"
    return os.path.join(base, f"units-pint{pv}-v{_SCHEME}.json")


def _load_disk():
    if _DISK["loaded"]:
        return
    _DISK["loaded"] = True
    path = _DISK["path"] = _disk_path()
    if path is None:
        return
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
        for k, (factor, exps) in data.items():
            _MEMO.setdefault(k, Unit(k, float(factor), tuple((b, e) for b, e in exps)))
        _DISK["data"] = data
    except (OSError, ValueError, TypeError):
        pass


def _save_disk(u: Unit):
    path = _DISK["path"]
    if path is None:
        return
    _DISK["data"][u.name] = [u.factor, [list(p) for p in u.exponents]]
    try:
        os.makedirs(os.path.dirname(path), exist_ok=True)
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump(_DISK["data"], f)
        os.replace(tmp, path)
    except OSError:
        pass


def unit(name: str) -> Unit:
    """Look a unit up by its spelling (any unit pint knows, in the project's notation); UnitError if unknown."""
    u = _MEMO.get(name)
    if u is not None:
        return u
    _load_disk()
    u = _MEMO.get(name)
    if u is None:
        u = _MEMO[name] = _resolve_with_pint(name)
        _save_disk(u)
    return u


# ---------------------------------------------------------------------------------------------
# conversions
# ---------------------------------------------------------------------------------------------
def same_dimension(a: str, b: str) -> bool:
    """Whether units ``a`` and ``b`` measure the same quantity (equal SI base-unit exponents)."""
    return unit(a).exponents == unit(b).exponents


def to_si(value: float, from_unit: str, si_unit: str) -> float:
    """Convert ``value`` given in ``from_unit`` to ``si_unit``; UnitError if the dimensions differ."""
    u, s = unit(from_unit), unit(si_unit)
    if u.exponents != s.exponents:
        raise UnitError(f"unit '{from_unit}' is not a unit of {si_unit}")
    return float(value) * (u.factor / s.factor)


def from_si(value, to_unit: str):
    """Convert an SI value (scalar or array, in the coherent SI unit of ``to_unit``'s dimension) to ``to_unit``."""
    return value / unit(to_unit).factor


def rate_unit(name: str) -> str:
    """The unit of the time derivative of a quantity in ``name``, in the project's notation: ``K`` → ``K/s``,
    ``rad/s`` → ``rad/s2``, ``m3/(s.Pa)`` → ``m3/(s2.Pa)``, ``1`` → ``1/s``."""
    num, den = _parse(name)
    if any(f == "s" for f, _ in den):
        den = [(f, e + 1) if f == "s" else (f, e) for f, e in den]
    else:
        den = [("s", 1)] + den
    top = ".".join(f + (str(e) if e != 1 else "") for f, e in num)
    bot = ".".join(f + (str(e) if e != 1 else "") for f, e in den)
    out = f"{top}/{bot}" if len(den) == 1 else f"{top}/({bot})"
    unit(out)  # it parses, with one more 1/s than name (tests/test_units.py)
    return out


#: The display unit hydrogrip shows for each SI unit (plots, CSV, FMU displayUnit).
DISPLAY: dict[str, str] = {
    "rad": "deg",
    "Pa": "MPa",
    "rad/s": "rpm",
    "m3": "cm3",
}

#: the spellings hydrogrip uses at its edges besides SI (flags, CSV headers, design variables, docs); their
#: factors come from pint like every other unit's — this is a list of names for docs/ranges.md, not a table
NAMED = ("mm", "cm", "cm3", "mm3", "deg", "MPa", "kPa", "GPa", "bar", "ms", "rpm", "deg/s", "g.cm2", "mN.m",
         "mN.m/A", "mH", "cm3/rev", "cSt", "kHz", "MPa/rad", "MPa/(rad.s)")


def display_unit(si_unit: str) -> str:
    """The display unit for an SI unit (itself when none is defined)."""
    return DISPLAY.get(si_unit, si_unit)


def __getattr__(name):
    if name == "UNITS":  # the named spellings, resolved (docs/ranges.md, tests)
        return {n: unit(n) for n in NAMED}
    raise AttributeError(name)

