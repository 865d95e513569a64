"""Bridge between parameter dataclasses and CasADi symbols.

The physics is written once as functions of a parameter namespace ``q`` whose attributes are either
numbers or CasADi ``SX`` symbols. :func:`symbols` makes such a namespace for a parameter set, so the
same equations serve numeric evaluation, the assembled ODE (parameters as inputs) and C code
generation (tunable FMU parameters).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca

from .parameters import ParamSet

__all__ = ["SymbolicParams", "symbols", "numeric"]


@dataclass
class SymbolicParams:
    """A namespace of SX symbols for one parameter set, with the vector and names behind it."""

    ns: SimpleNamespace
    vector: ca.SX
    names: list[str]
    values: list[float]


def symbols(ps: ParamSet, prefix: str = "", *, numeric: tuple[str, ...] = ()) -> SymbolicParams:
    """SX symbols for every numeric field of ``ps`` except integer fields and those in ``numeric``.

    Integer (structural) fields such as the number of fingers stay plain numbers in ``ns``.
    Symbol names are ``prefix + field`` (for example ``"finger.mu_sf"``).
    """
    ns = SimpleNamespace()
    syms, names, vals = [], [], []
    for n in ps.names():
        v = getattr(ps, n)
        if ps.spec(n)["integer"] or n in numeric:
            setattr(ns, n, v)
            continue
        s = ca.SX.sym(prefix + n)
        setattr(ns, n, s)
        syms.append(s)
        names.append(prefix + n)
        vals.append(float(v))
    vec = ca.vertcat(*syms) if syms else ca.SX(0, 1)
    return SymbolicParams(ns=ns, vector=vec, names=names, values=vals)


def numeric(ps: ParamSet) -> SimpleNamespace:
    """A namespace of the plain numeric values of ``ps``."""
    return SimpleNamespace(**{n: getattr(ps, n) for n in ps.names()})
