"""The component interface: ports, port kinds, the component base class and the build context.

A component (one file in this folder) declares, for its chosen level,

* its **ports** (:meth:`Component.ports`): named connection points of a :data:`PORT_KINDS` kind;
* its **parameters**, only those it uses (:meth:`Context.params`);
* its **states** with unit, nominal value and hard bounds (:meth:`Context.state`), its inputs and outputs;
* its **equations** (:meth:`Context.der`, :meth:`Context.define`) and **energy terms** (:meth:`Context.power`).

The assembly (:mod:`hydrogrip.dynamics.assembly`) connects ports by name from a connection list, checks
that every port is connected exactly once and that kinds and units match, and builds the one CasADi model.

Port variables and causality
----------------------------
Every variable of a port is a symbol the component may use in its equations. Across a connection, each
variable is *defined* (given an expression, :meth:`Context.define`) by exactly one of the two sides and
*read* by the other; the assembly substitutes the definitions, so a component never needs to know who
is on the other side. Across variables (pressure, speed, …) are equal on both sides; through variables
(flow, torque) are opposite: ``q`` is the flow *into* the component at that port, ``tau`` the torque the
connection exerts *on* the component, so what one side pushes in the other receives.

Sign conventions (written once, here):

* ``hydraulic``: gauge pressure ``p`` [Pa] (across), volume flow ``q`` [m³/s] into the component (through).
* ``chamber``: a hydraulic port of a component that holds oil in a variable geometric volume (the fingers):
  ``p`` [Pa], ``q`` [m³/s] as above, plus the chamber's geometric volume ``V`` [m³], its volume at the
  nominal configuration ``V_nom`` [m³] and the pressure ``p_rest`` [Pa] that holds the chamber at rest in
  its present configuration (the static balance; the steady-state solver's starting point).
* ``rotational``: speed ``omega`` [rad/s] (across), torque ``tau`` [N·m] on the component (through), and
  the rotor inertia ``J`` [kg·m²] of the driven side, which rides on the connection to the driving side.
* ``tip``: the fingertip contact, one entry per finger group: bend ``theta`` [rad], tip position ``x``,
  ``y`` [m] and the number of fingers the entry stands for ``count`` [1] (from the finger), and the force of
  the object on the tip ``F_x``, ``F_y`` [N] (from the object).
* ``heat``: a heat source's loss ``P`` [W] (from the source) and the temperature ``T`` [K] it sits at
  (from the thermal network): the motor winding and its thermal component.
* ``signal`` ports carry one measured quantity: ``pressure`` (``p`` [Pa]) and ``angle`` (``theta`` [rad]).

Volumes in the hydraulic balance are *uncompressed* oil volumes (oil volume at zero gauge pressure),
so that the total oil in the closed circuit is a linear invariant of the state.

Components never run their own time loop, never import each other, and never read another component's
parameters: what one needs from another rides on a port. Shared tables are the exception: the paper's
gripper geometry and materials (group ``gripper``) and the oil's fluid properties (group ``oil``) may be
read by any component by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca

from ..errors import InputError

__all__ = ["PORT_KINDS", "Port", "Variable", "Component", "ModelBuilder", "Context", "smooth_sign", "smooth_abs"]

#: port kinds: variable name -> (SI unit, "across" | "through")
PORT_KINDS: dict[str, dict[str, tuple[str, str]]] = {
    "hydraulic": {"p": ("Pa", "across"), "q": ("m3/s", "through")},
    "chamber": {"p": ("Pa", "across"), "q": ("m3/s", "through"), "V": ("m3", "across"),
                "V_nom": ("m3", "across"), "p_rest": ("Pa", "across")},
    "rotational": {"omega": ("rad/s", "across"), "tau": ("N.m", "through"), "J": ("kg.m2", "across")},
    "tip": {"theta": ("rad", "across"), "omega": ("rad/s", "across"), "x": ("m", "across"), "y": ("m", "across"),
            "F_x": ("N", "across"), "F_y": ("N", "across"), "s": ("1", "across"),
            "F_n": ("N", "across"), "F_t": ("N", "across"), "count": ("1", "across")},
    "pressure": {"p": ("Pa", "across")},
    "angle": {"theta": ("rad", "across")},
    "heat": {"P": ("W", "across"), "T": ("K", "across")},
}


@dataclass(frozen=True)
class Port:
    """A port declaration: its kind (:data:`PORT_KINDS`) and size (entries per variable; ``None`` takes
    the size of the port it is connected to, e.g. the object's tip port takes one entry per finger group)."""

    kind: str
    size: int | None = 1
    description: str = ""

    def __post_init__(self):
        if self.kind not in PORT_KINDS:
            raise ValueError(f"unknown port kind '{self.kind}' (known: {', '.join(PORT_KINDS)})")

    def signature(self) -> str:
        return f"{self.kind}: " + ", ".join(f"{v} [{u}]" for v, (u, _) in PORT_KINDS[self.kind].items())


@dataclass
class Variable:
    """A named model variable with its unit, description and start value (SI).

    ``lo``/``hi`` are hard bounds (a state outside them is outside the model's valid domain, an input
    outside them is refused); ``lo_open``/``hi_open`` make a bound exclusive; ``bound_message`` says
    what it means physically when a state leaves its bounds, ``bound_reason`` in a few words (the
    :class:`~hydrogrip.dynamics.errors.SolverError` reason).
    """

    name: str
    unit: str
    description: str
    start: float = 0.0
    nominal: float = 1.0
    lo: float = -float("inf")
    hi: float = float("inf")
    lo_open: bool = False
    hi_open: bool = False
    bound_message: str = ""
    bound_reason: str = ""
    #: ``group.name`` of the parameter a bound is (``""``: the bound is the number ``lo``/``hi``); ``lo``/``hi``
    #: then hold its value in the parameters the model was built with, and a run with other parameter values
    #: checks the bound at those (:func:`hydrogrip.dynamics.simulate.state_bounds`, the FMU's C)
    lo_param: str = ""
    hi_param: str = ""

    def violated(self, value, lo: float | None = None, hi: float | None = None):
        """True where ``value`` (number or numpy array) breaks a bound (numpy bool array); ``lo``/``hi``: the
        bounds' values at the run's parameters (default: at the model's)."""
        import numpy as np

        lo = self.lo if lo is None else lo
        hi = self.hi if hi is None else hi
        v = np.asarray(value)
        bad = (v <= lo) if self.lo_open else (v < lo)
        return bad | ((v >= hi) if self.hi_open else (v > hi))

    @property
    def bounded(self) -> bool:
        return self.lo > -float("inf") or self.hi < float("inf") or bool(self.lo_param or self.hi_param)

    def bound_text(self, lo: float | None = None, hi: float | None = None) -> str:
        """The valid range in words: ``> 0 m3``, ``≤ 5 A``, ``[a, b] unit``; a bound that is a parameter is
        named: ``≤ accumulator.V_max = 2e-06 m3``. The FMU's C writes the same text (fmu/c/hg_solver.c)."""
        inf = float("inf")
        lo = self.lo if lo is None else lo
        hi = self.hi if hi is None else hi
        lo_t = f"{self.lo_param} = {lo:g}" if self.lo_param else f"{lo:g}"
        hi_t = f"{self.hi_param} = {hi:g}" if self.hi_param else f"{hi:g}"
        if hi == inf and lo > -inf:
            return f"{'>' if self.lo_open else '≥'} {lo_t} {self.unit}"
        if lo == -inf and hi < inf:
            return f"{'<' if self.hi_open else '≤'} {hi_t} {self.unit}"
        lb = "(" if self.lo_open else "["
        rb = ")" if self.hi_open else "]"
        return f"{lb}{lo_t}, {hi_t}{rb} {self.unit}"


class Component:
    """Base class of every component.

    Subclasses set :attr:`LEVELS` (the first is not a default: the fidelity picks one) and implement
    :meth:`ports` and :meth:`build`. An instance is made with its name in the plant (the prefix of its
    states and the owner of its ports), its level, and the plant's parameter sets
    (:class:`~hydrogrip.dynamics.plant.PlantParams`), of which it reads only what it declares.
    """

    LEVELS: tuple[str, ...] = ()
    #: parameter groups of its own with their default sets (``{"hose": HoseParams}``), used when the
    #: plant's parameters have no set of that group (:meth:`PlantParams.with_group` adds one)
    PARAMS: dict = {}

    def __init__(self, name: str, level: str, params):
        if level not in self.LEVELS:
            raise InputError(f"fidelity: unknown level '{level}' for component '{name}' "
                             f"(valid: {', '.join(self.LEVELS)})")
        self.name, self.level, self.plant_params = name, level, params

    #: the causality the assembly chose for this instance (one of :meth:`causalities`), set before :meth:`build`
    causality: str = ""

    def ports(self) -> dict[str, Port]:
        """The ports of this component at its level."""
        return {}

    def causalities(self) -> tuple[str, ...]:
        """The causalities this component can be built in at its level (default: one, ``""``). A pass-through
        (a hose, an in-line accumulator) offers two: ``("forward", "backward")``, reading the pressure on its
        first or on its second port; :func:`~hydrogrip.dynamics.assembly.assemble` picks the one under which
        every connection set has each variable defined once, and sets :attr:`causality` before
        :meth:`build`."""
        return ("",)

    def build(self, c: "Context") -> None:
        """Declare parameters, states, inputs, equations, outputs and energy terms on ``c``."""
        raise NotImplementedError


@dataclass
class _Param:
    sym: ca.SX
    value: float
    meta: dict


@dataclass
class ModelBuilder:
    """Collects what every component declares (the assembly's bookkeeping; components use :class:`Context`)."""

    states: list[Variable] = field(default_factory=list)
    inputs: list[Variable] = field(default_factory=list)
    outputs: list[Variable] = field(default_factory=list)
    x: list = field(default_factory=list)
    u: list = field(default_factory=list)
    xdot: dict = field(default_factory=dict)
    y: list = field(default_factory=list)
    params: dict = field(default_factory=dict)          # "group.name" -> _Param (first-request order)
    energy: dict = field(default_factory=lambda: {"in": [], "loss": [], "stored": [], "object": []})
    guesses: dict = field(default_factory=dict)         # state name -> steady-state starting expression
    retries: dict = field(default_factory=dict)         # state name -> offsets of further starting values
    steady: dict = field(default_factory=dict)          # state name -> role in the steady-state solve
    conserved: dict = field(default_factory=dict)       # quantity -> dict(held=[...], reference=[...], ...)
    steady_values: dict = field(default_factory=dict)   # "group.name" -> its value while the steady solve searches
    bend_range: tuple | None = None                      # ("group.name" of the lowest, of the highest) steady bend
    rest_checks: list = field(default_factory=list)     # (value, limit, shown, message) checked on every steady state
    actuator: str | None = None
    actuator_limit: str | None = None                   # "group.name" of the actuator's limit

    def _check_new(self, name):
        taken = {v.name for v in self.states + self.inputs + self.outputs} | set(self.params)
        if name in taken:
            raise InputError(f"model variable '{name}' declared twice")


class Context:
    """What a component sees while it builds: its ports' variables and the declarations it may make.

    One context per component; names of states are given in full (``"motor.omega"``).
    """

    def __init__(self, builder: ModelBuilder, comp: Component, port_vars: dict[str, SimpleNamespace],
                 definitions: dict):
        self._b, self._comp, self._ports, self._defs = builder, comp, port_vars, definitions

    # --- ports ----------------------------------------------------------------------------------
    def port(self, name: str) -> SimpleNamespace:
        """The variables of port ``name`` (attributes named as in :data:`PORT_KINDS`; SX columns of the
        port's size), as symbols to use in equations."""
        try:
            return self._ports[name]
        except KeyError:
            raise RuntimeError(f"component '{self._comp.name}' has no port '{name}' "
                               f"(it declares: {', '.join(self._ports)})") from None

    def port_size(self, name: str) -> int:
        pv = self.port(name)
        return next(iter(vars(pv).values())).numel()

    def define(self, port: str, var: str, expr):
        """This component gives port variable ``var`` of ``port`` (its side of the connection) as ``expr``."""
        pv = self.port(port)
        if not hasattr(pv, var):
            raise RuntimeError(f"port '{self._comp.name}.{port}' has no variable '{var}'")
        key = (self._comp.name, port, var)
        if key in self._defs:
            raise RuntimeError(f"'{self._comp.name}.{port}.{var}' defined twice")
        sym = getattr(pv, var)
        if isinstance(expr, (list, tuple)):
            expr = ca.vertcat(*expr)
        expr = ca.SX(expr)
        if expr.numel() != sym.numel():
            raise RuntimeError(f"'{self._comp.name}.{port}.{var}' has {sym.numel()} entries, got {expr.numel()}")
        self._defs[key] = expr

    # --- parameters -----------------------------------------------------------------------------
    def params(self, group: str, *names: str) -> SimpleNamespace:
        """The parameters ``names`` of ``group`` as symbols (integer fields stay numbers).

        Only these become model parameters (``group.name``); a declared parameter that reaches no
        equation is an error of the component (its declaration is stale).
        """
        sets = self._comp.plant_params.sets()
        if group in sets:
            ps = sets[group]
        elif group in self._comp.PARAMS:
            ps = self._comp.PARAMS[group]()
        else:
            raise RuntimeError(f"component '{self._comp.name}': no parameter group '{group}' "
                               f"(known: {', '.join(sets)}; declare a default in PARAMS)")
        ns = SimpleNamespace()
        for n in names:
            m = ps.spec(n)
            v = getattr(ps, n)
            if m["integer"]:
                setattr(ns, n, v)
                continue
            key = f"{group}.{n}"
            par = self._b.params.get(key)
            if par is None:
                self._b._check_new(key)
                par = self._b.params[key] = _Param(ca.SX.sym(key), float(v), m)
            setattr(ns, n, par.sym)
        return ns

    # --- variables ------------------------------------------------------------------------------
    def state(self, name, unit, description, start=0.0, nominal=1.0, *, lo=-float("inf"), hi=float("inf"),
              lo_open=False, hi_open=False, bound_message="", bound_reason="", steady=None) -> ca.SX:
        """Declare a state; returns its symbol. Its derivative must be given with :meth:`der`.

        ``lo``/``hi`` are its hard bounds (checked on every trajectory, by the FMU's C and exported as the
        FMU's min/max): a number, or the name ``group.name`` of a parameter (``"accumulator.V_max"``: the bound
        follows the parameter's value in every run and in the FMU), ``bound_message`` what leaving them means
        (a clause: "the reservoir ran empty (…)"),
        ``bound_reason`` the same in a few words. ``steady`` is its role in the steady-state
        solve: ``None`` (its derivative is a residual, divided by ``nominal``), ``"bend"`` (fixed to the
        requested bend angle), or ``("symmetric", scale)`` (one residual ``ẋ·scale`` for all the
        states of this role — identical fingers —, the others checked after the solve).
        """
        self._b._check_new(name)
        s = ca.SX.sym(name)
        (lo, lo_p), (hi, hi_p) = self._bound_value(name, lo, unit), self._bound_value(name, hi, unit)
        if not lo < hi:
            raise RuntimeError(f"state '{name}': lower bound {lo:g} is not below the upper bound {hi:g} {unit}")
        self._b.states.append(Variable(name, unit, description, float(start), float(nominal), lo, hi,
                                       lo_open, hi_open, bound_message, bound_reason, lo_p, hi_p))
        self._b.x.append(s)
        if steady is not None:
            self._b.steady[name] = steady
        return s

    def _bound_value(self, state: str, bound, unit: str) -> tuple[float, str]:
        """``(value, parameter name or "")`` of a state's bound: a number, or ``group.name`` of a parameter in
        the state's unit (its value in this model's parameters)."""
        if not isinstance(bound, str):
            return float(bound), ""
        group, _, field = bound.partition(".")
        sets = self._comp.plant_params.sets()
        ps = sets.get(group) or (self._comp.PARAMS[group]() if group in self._comp.PARAMS else None)
        if ps is None or field not in ps.names():
            raise RuntimeError(f"state '{state}': bound '{bound}' names no parameter (group.name)")
        m = ps.spec(field)
        from .. import units as _units

        if not _units.same_dimension(m["unit"], unit):
            raise RuntimeError(f"state '{state}' [{unit}]: bound '{bound}' is in {m['unit']}")
        return float(_units.to_si(getattr(ps, field), m["unit"], unit)), bound

    def input(self, name, unit, description, start=0.0, lo=-float("inf"), hi=float("inf"), *,
              actuator=False, limit: str | None = None) -> ca.SX:
        """Declare an input; returns its symbol. ``actuator``: the input that drives the plant (the
        steady-state solve finds its value); ``limit``: ``group.name`` of the parameter clipping it."""
        self._b._check_new(name)
        s = ca.SX.sym(name)
        self._b.inputs.append(Variable(name, unit, description, float(start), 1.0, lo, hi))
        self._b.u.append(s)
        if actuator:
            self._b.actuator, self._b.actuator_limit = name, limit
        return s

    def der(self, state: ca.SX, expr):
        """Set d(state)/dt = expr."""
        key = state.name()
        if key in self._b.xdot:
            raise InputError(f"derivative of '{key}' given twice")
        self._b.xdot[key] = expr

    def output(self, name, expr, unit, description):
        """Declare an output y = expr."""
        self._b._check_new(name)
        self._b.outputs.append(Variable(name, unit, description))
        self._b.y.append(expr)

    def power(self, kind: str, expr):
        """Register an energy-balance term: kind ∈ in [W], loss [W], object [W] (power delivered to the
        object/environment), stored [J]."""
        self._b.energy[kind].append(expr)

    # --- steady state ---------------------------------------------------------------------------
    def guess(self, state: ca.SX, expr, retry=()):
        """Starting value of ``state`` for the steady-state solve (an expression of the ports, parameters
        and the bend states). ``retry``: offsets [the state's unit] added to it for further starts where the
        first does not converge (a contact whose point jumps between a face and an edge)."""
        self._b.guesses[state.name()] = expr
        if retry:
            self._b.retries[state.name()] = tuple(float(v) for v in retry)

    #: how a rest closure fixes its state (:meth:`rest_closure`)
    REST_HOW = ("history", "declared", "homotopy")

    def rest_closure(self, state: ca.SX, residual, description: str, how: str = "history"):
        """How ``state`` is fixed at rest when its derivative vanishes for any value (a statically indeterminate
        state: the bristle deflection of a sticking contact, a closed check valve's cavity). ``residual`` (zero
        at the chosen rest, an expression of the states, inputs and parameters) replaces the state's
        derivative row in the steady-state solve; ``description`` says the choice in words (it is reported by
        :attr:`PlantModel.rest_choices`). ``how`` is the kind of choice: ``history`` (what the state's past
        leaves: the pre-sliding deflection since the fingers closed), ``declared`` (a value the component's
        parameters declare), ``homotopy`` (the rest of the neighbouring case the state's indeterminacy is the
        limit of: a closed check valve's cavity at the pressure it had with the valve just open)."""
        if how not in self.REST_HOW:
            raise RuntimeError(f"rest_closure of '{state.name()}': how = {how!r} is not one of {', '.join(self.REST_HOW)}")
        name = state.name()
        self._b.steady[name] = ("closure", residual, description, how)

    def steady_value(self, param: str, value: float):
        """While the steady-state solver searches, parameter ``param`` (``group.name``, one this component declared)
        takes ``value`` (the relief valve shut: its exponential opening would throw far-off Newton iterates off);
        whether the true value allows the result is this component's :meth:`rest_check`."""
        if param not in self._b.params:
            raise RuntimeError(f"component '{self._comp.name}': steady_value of '{param}', a parameter it did not declare")
        self._b.steady_values[param] = float(value)

    def bend_range(self, lo: str, hi: str):
        """The bends a steady state may have lie within parameters ``lo`` and ``hi`` (``group.name``, declared by
        this component: the joint stops); the steady-state solvers scan and refuse by them."""
        for k in (lo, hi):
            if k not in self._b.params:
                raise RuntimeError(f"component '{self._comp.name}': bend_range names '{k}', a parameter it did not declare")
        self._b.bend_range = (lo, hi)

    def rest_check(self, value, limit, message, shown=None):
        """A feasibility check of every steady state (``operating_point``, ``rest_state``): it is refused, with
        ``message(theta_deg, value, shown)`` (numbers; ``shown`` defaults to ``limit``), when ``value > limit``
        (expressions of the ports, states, inputs and parameters)."""
        self._b.rest_checks.append((value, limit, limit if shown is None else shown, message))

    def conserve(self, quantity: str, held, reference, *, balance: ca.SX | None = None, nominal=None,
                 unit="", description=""):
        """This component holds ``held`` of a conserved ``quantity`` (e.g. oil, m³) and ``reference`` of its
        total at the nominal configuration. The assembly sums them into the output ``quantity.total``.

        ``balance`` (one state per quantity) is the state whose steady-state residual is replaced by the
        conservation constraint, scaled by ``nominal``; its starting value is what the others leave.
        """
        d = self._b.conserved.setdefault(quantity, {"held": [], "reference": [], "balance": None,
                                                    "nominal": 1.0, "unit": unit, "description": description})
        d["held"].append(held)
        d["reference"].append(reference)
        if balance is not None:
            d["balance"], d["nominal"] = balance.name(), float(nominal or 1.0)
        d["unit"], d["description"] = d["unit"] or unit, d["description"] or description


def smooth_sign(v, scale):
    """tanh(v/scale): the smooth Coulomb-friction sign used instead of sign(v) (CVODES-friendly)."""
    return ca.tanh(v / scale)


def smooth_abs(v, scale):
    """√(v² + scale²) − scale: smooth |v|, exact at 0 and within ``scale`` elsewhere."""
    return ca.sqrt(v * v + scale * scale) - scale
