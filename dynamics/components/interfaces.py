"""Ports, variables and the model builder shared by every component.

Sign conventions (written once, here):

* :class:`HydraulicPort` pairs the gauge pressure ``p`` [Pa] (across) with the volume flow ``q`` [m³/s]
  (through), ``q > 0`` *into* the component at that port. At a node all pressures are equal and the
  flows sum to zero.
* :class:`Flange` pairs the angular speed ``omega`` [rad/s] with the torque ``tau`` [N·m] that the
  connection exerts *on* the component; the two sides of a shaft see opposite torques.
* Volumes in the hydraulic balance are *uncompressed* oil volumes (oil volume at zero gauge pressure),
  so that the total oil in the closed circuit is a linear invariant of the state.

Components never run their own time loop: they declare named states, inputs, outputs and parameters
on a :class:`ModelBuilder` and return CasADi expressions; :mod:`hydrogrip.dynamics.plant` assembles them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from ..errors import InputError
from ..parameters import ParamSet
from ..symbolic import symbols


@dataclass
class HydraulicPort:
    """Hydraulic port: gauge pressure p [Pa], flow q [m³/s] into the component."""

    p: ca.SX
    q: ca.SX


@dataclass
class Flange:
    """Rotational flange: speed omega [rad/s], torque tau [N·m] acting on the component."""

    omega: ca.SX
    tau: ca.SX


@dataclass
class Variable:
    """A named model variable with its unit, description and start value (SI)."""

    name: str
    unit: str
    description: str
    start: float = 0.0
    nominal: float = 1.0
    lo: float = -float("inf")
    hi: float = float("inf")


def softplus(z):
    """Smooth max(z, 0): log(1 + e^z), written to avoid overflow (C∞ in z)."""
    return ca.fmax(z, 0) + ca.log1p(ca.exp(-ca.fabs(z)))


def smooth_sign(v, scale):
    """tanh(v/scale): the smooth Coulomb-friction sign used instead of sign(v) (CVODES-friendly)."""
    return ca.tanh(v / scale)


def smooth_abs(v, scale):
    """√(v² + scale²) − scale: smooth |v|, exact at 0 and within ``scale`` elsewhere."""
    return ca.sqrt(v * v + scale * scale) - scale


@dataclass
class ModelBuilder:
    """Collects named states, inputs, parameters, equations and outputs of an assembled model."""

    states: list[Variable] = field(default_factory=list)
    inputs: list[Variable] = field(default_factory=list)
    outputs: list[Variable] = field(default_factory=list)
    x: list = field(default_factory=list)
    u: list = field(default_factory=list)
    xdot: dict = field(default_factory=dict)
    y: list = field(default_factory=list)
    p_syms: list = field(default_factory=list)
    p_names: list = field(default_factory=list)
    p_values: list = field(default_factory=list)
    p_meta: list = field(default_factory=list)
    energy: dict = field(default_factory=lambda: {"in": [], "loss": [], "stored": [], "object": []})

    def _check_new(self, name):
        taken = {v.name for v in self.states + self.inputs + self.outputs} | set(self.p_names)
        if name in taken:
            raise InputError(f"model variable '{name}' declared twice")

    def state(self, name, unit, description, start=0.0, nominal=1.0) -> ca.SX:
        """Declare a state; returns its symbol. Its derivative must be given with :meth:`der`."""
        self._check_new(name)
        s = ca.SX.sym(name)
        self.states.append(Variable(name, unit, description, float(start), float(nominal)))
        self.x.append(s)
        return s

    def input(self, name, unit, description, start=0.0, lo=-float("inf"), hi=float("inf")) -> ca.SX:
        """Declare an input; returns its symbol."""
        self._check_new(name)
        s = ca.SX.sym(name)
        self.inputs.append(Variable(name, unit, description, float(start), 1.0, lo, hi))
        self.u.append(s)
        return s

    def params(self, prefix: str, ps: ParamSet):
        """Declare every numeric field of ``ps`` as a model parameter ``prefix.field``; returns the namespace."""
        sp = symbols(ps, prefix + ".")
        for name, sym, val in zip(sp.names, [sp.vector[i] for i in range(sp.vector.numel())], sp.values):
            self._check_new(name)
            self.p_syms.append(sym)
            self.p_names.append(name)
            self.p_values.append(val)
            self.p_meta.append(ps.spec(name.split(".", 1)[1]))
        return sp.ns

    def der(self, state: ca.SX, expr):
        """Set d(state)/dt = expr."""
        key = state.name()
        if key in self.xdot:
            raise InputError(f"derivative of '{key}' given twice")
        self.xdot[key] = expr

    def output(self, name, expr, unit, description):
        """Declare an output y = expr."""
        self._check_new(name)
        self.outputs.append(Variable(name, unit, description))
        self.y.append(expr)

    def add_power(self, kind: str, expr):
        """Register an energy-balance term: kind ∈ in [W], loss [W], object [W] (power delivered to the
        object/environment), stored [J]."""
        self.energy[kind].append(expr)
