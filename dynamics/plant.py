"""The gripper plant at a chosen fidelity: its components, their connections, and the one CasADi model.

The chain: motor → pump (with leakage) → high-side oil (hose + fingers) ← low side (reservoir
membrane); fingers carry the object. :data:`GRIPPER` lists the components and the connection list
(Modelica-style ``connect``); :func:`~.assembly.assemble` builds them into one model, and
:class:`PlantModel` holds it (``ode``, ``out``, ``energy`` CasADi Functions of ``(x, u, p)``) with every
function derived from it (:class:`~.derived.DerivedFunctions`: Jacobians, RK4 step, maps, compiled
variants), consumed by simulation, linearisation, the closed loop and the FMU's C code.

A different plant (an extra hose, a valve, another object) is another :class:`~.assembly.System`:
``GRIPPER.extend(components={...}, connections=[...], remove=[...])`` passed as ``system=``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property
from types import SimpleNamespace

import casadi as ca
import numpy as np

from . import static_model as sm
from .assembly import System, assemble
from .components import ball, contact, dc_motor, finger, motor_thermal, oil_volume, pump, relief_valve, reservoir, sensors
from .derived import DerivedFunctions
from .errors import InputError, SolverError
from .parameters import ParameterError, ParamSet, parse_assignments, read_table

__all__ = ["GRIPPER", "COMPONENT_LEVELS", "PRESETS", "Fidelity", "PlantParams", "PlantModel"]

#: the gripper: components (instance name → class; this order is the order of the state, input and
#: output vectors, nothing else) and the connection list
GRIPPER = System(
    components=(("fingers", finger.Fingers), ("oil", oil_volume.HighSideOil), ("reservoir", reservoir.Reservoir),
                ("motor", dc_motor.Motor), ("pump", pump.Pump), ("object", contact.GraspedObject),
                ("sensors", sensors.Sensors), ("relief", relief_valve.ReliefValve),
                ("thermal", motor_thermal.MotorThermal)),
    connections=(
        ("motor.flange", "pump.shaft"),        # shaft: speed from the motor, torque and rotor inertia from the pump
        ("reservoir.port", "relief.low"),      # low side, through the manifold with the relief valve …
        ("relief.pump_a", "pump.a"),
        ("pump.b", "relief.pump_b"),           # high side: pump outlet through the manifold …
        ("relief.high", "oil.pump"),           # … into the high-side oil
        ("motor.winding", "thermal.winding"),  # copper loss to the thermal network, winding temperature back
        ("oil.fingers", "fingers.port"),       # the fingers' chambers on the high-side node
        ("fingers.tip", "object.tip"),         # fingertips on the object
        ("fingers.bend", "sensors.bend"),      # bend sensor
        ("oil.sense", "sensors.p_high"),       # differential-pressure sensor, high tap
        ("reservoir.sense", "sensors.p_low"),  # … low tap
    ))

_CLASSES = dict(GRIPPER.components)
#: the levels of each component of the gripper, in the order of :class:`Fidelity`'s fields
COMPONENT_LEVELS: dict[str, tuple[str, ...]] = {name: _CLASSES[name].LEVELS for name in
                                                ("motor", "pump", "oil", "reservoir", "fingers", "object", "sensors",
                                                 "relief", "thermal")}

#: Named fidelity rungs. ``object`` is set by the scene (what it needs), not by the rung.
PRESETS: dict[str, dict[str, str]] = {
    "minimal": dict(motor="ideal", pump="leakage", oil="incompressible", reservoir="membrane",
                    fingers="quasi-static", sensors="ideal"),
    "standard": dict(motor="current-loop", pump="leakage", oil="constant-bulk", reservoir="membrane",
                     fingers="lumped", sensors="ideal"),
    "full": dict(motor="current-loop", pump="leakage", oil="air", reservoir="membrane",
                 fingers="n-fingers", sensors="lag"),
}


@dataclass(frozen=True)
class Fidelity:
    """The level of every component. Validated on creation.

    Constraints: quasi-static fingers need incompressible oil (otherwise θ would be an algebraic
    unknown), and dynamic fingers need compressible oil (finger inertia against incompressible oil
    is a higher-index DAE).
    """

    motor: str = "current-loop"
    pump: str = "leakage"
    oil: str = "constant-bulk"
    reservoir: str = "membrane"
    fingers: str = "lumped"
    object: str = "weight-contact"
    sensors: str = "ideal"
    relief: str = "valve"
    thermal: str = "off"

    def __post_init__(self):
        for comp, levels in COMPONENT_LEVELS.items():
            v = getattr(self, comp)
            if v not in levels:
                raise InputError(f"fidelity: unknown level '{v}' for component '{comp}' "
                                 f"(valid: {', '.join(levels)})")
        if self.object == "body" and self.fingers == "quasi-static":
            raise InputError("fidelity: object=body needs dynamic fingers (lumped, n-fingers or mirror): quasi-static "
                             "fingers have no inertia to carry a moving ball; got fingers=quasi-static")
        if (self.fingers == "quasi-static") != (self.oil == "incompressible"):
            raise InputError("fidelity: fingers=quasi-static goes with oil=incompressible, and dynamic fingers "
                             f"(lumped, n-fingers, mirror) with compressible oil; got fingers={self.fingers}, oil={self.oil}")

    @classmethod
    def named(cls, name: str = "standard", overrides=None, **kw) -> "Fidelity":
        """A preset (``minimal``, ``standard``, ``full``) with per-component overrides.

        ``overrides`` is a dict or a string ``"oil=air,fingers=n-fingers"``.
        """
        if name not in PRESETS:
            raise InputError(f"fidelity: unknown rung '{name}' (valid: {', '.join(PRESETS)})")
        levels = dict(PRESETS[name], **kw)
        if isinstance(overrides, str):
            overrides = parse_assignments(overrides, "fidelity override", "COMPONENT=LEVEL")
        for k, v in (overrides or {}).items():
            if k not in COMPONENT_LEVELS:
                raise InputError(f"fidelity: unknown component '{k}' (valid: {', '.join(COMPONENT_LEVELS)})")
            levels[k] = v
        return cls(**levels)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    def replace(self, **kw) -> "Fidelity":
        return dataclasses.replace(self, **kw)


@dataclass(frozen=True)
class PlantParams:
    """All parameters of the plant, one frozen set per component (SI)."""

    gripper: sm.GripperParams = sm.PAPER
    w: tuple = sm.WEIGHTS["fem"]
    motor: dc_motor.MotorParams = field(default_factory=dc_motor.MotorParams)
    pump: pump.PumpParams = field(default_factory=pump.PumpParams)
    oil: oil_volume.OilParams = field(default_factory=oil_volume.OilParams)
    reservoir: reservoir.ReservoirParams = field(default_factory=reservoir.ReservoirParams)
    finger: finger.FingerParams = field(default_factory=finger.FingerParams)
    object: contact.ObjectParams = field(default_factory=contact.ObjectParams)
    ball: ball.BallParams = field(default_factory=ball.BallParams)
    sensor: sensors.SensorParams = field(default_factory=sensors.SensorParams)
    relief: relief_valve.ReliefParams = field(default_factory=relief_valve.ReliefParams)
    thermal: motor_thermal.ThermalParams = field(default_factory=motor_thermal.ThermalParams)

    #: parameter sets of components beyond the gripper's own: ``(("hose", HoseParams()), ...)``
    extra: tuple = ()
    #: the ``"group.name"`` parameters set by :meth:`with_overrides` (a user's ``--set``): scene defaults leave them be
    given: frozenset = field(default=frozenset(), compare=False)

    GROUPS = ("gripper", "motor", "pump", "oil", "reservoir", "finger", "object", "ball", "sensor", "relief", "thermal")

    def __post_init__(self):
        object.__setattr__(self, "w", tuple(sm.joint_weights(self.w, self.gripper.n_s)))

    def with_group(self, name: str, ps: ParamSet) -> "PlantParams":
        """A copy with the parameter set of an added component's group (replacing one of that name)."""
        if name in self.GROUPS:
            return dataclasses.replace(self, **{name: ps})
        extra = tuple((g, v) for g, v in self.extra if g != name) + ((name, ps),)
        return dataclasses.replace(self, extra=extra)

    @classmethod
    def named(cls, name: str = "paper", w="fem") -> "PlantParams":
        """``paper`` (alias ``default``: the paper's reading + the estimates of docs/parameters.md), ``table1``
        (gripper as printed),
        or a .toml/.json file (:func:`~hydrogrip.dynamics.parameters.read_parameter_file`)."""
        from .parameters import canonical_set, is_parameter_file

        if is_parameter_file(name):
            return cls.from_file(name, w=w)
        if not isinstance(name, str):
            raise InputError(f"parameter set {name!r} must be a name (paper, table1) or a .toml/.json file")
        return cls(gripper=sm.PARAMETER_SETS[canonical_set(name)], w=w)

    @classmethod
    def group_classes(cls) -> dict:
        """Group name → its parameter class (the tables of a parameter file)."""
        return {f.name: f.type if isinstance(f.type, type) else type(getattr(cls(), f.name))
                for f in dataclasses.fields(cls) if f.name in cls.GROUPS}

    @classmethod
    def from_file(cls, path, w="fem") -> "PlantParams":
        """Read a parameter file: ``set``, ``w``, one table per group (``[pump] K_leak = "2e-13"``)."""
        from .parameters import read_parameter_file

        base, fw, per_group = read_parameter_file(path, cls.group_classes())
        flat = {f"{g}.{k}": v for g, vals in per_group.items() for k, v in vals.items()}
        try:
            return cls.named(base, w=w if fw is None else fw).with_overrides(flat)
        except ParameterError as e:
            raise ParameterError(f"{path}: {e}") from None

    def with_overrides(self, assignments: dict) -> "PlantParams":
        """A copy with ``{"group.name": value}`` overrides (values may carry units, ``"5 mm"``)."""
        per_group: dict[str, dict] = {}
        for key, val in assignments.items():
            if "." not in key:
                raise ParameterError(f"parameter '{key}': use GROUP.NAME (groups: {', '.join(self.GROUPS)})")
            g, n = key.split(".", 1)
            groups = list(self.sets())
            if g not in groups:
                raise ParameterError(f"parameter '{key}': unknown group '{g}' (groups: {', '.join(groups)})")
            per_group.setdefault(g, {})[n] = val
        out = self
        for g, v in per_group.items():
            out = out.with_group(g, self.sets()[g].with_strings(v))
        return dataclasses.replace(out, given=self.given | frozenset(assignments))

    def sets(self) -> dict[str, ParamSet]:
        d = {g: getattr(self, g) for g in self.GROUPS}
        d.update(dict(self.extra))
        return d


class PlantModel:
    """The assembled plant: named states, inputs, outputs and parameters, and its CasADi Functions.

    Functions (all of ``(x, u, p)``, SI): :attr:`ode` → ẋ, :attr:`out` → y, :attr:`energy_fn` →
    ``(P_in, P_loss, P_object, E_stored)`` [W, W, W, J]. Everything derived from them (Jacobians,
    directional derivatives, the RK4 step, maps, compiled variants, the closed-loop sample) is built
    lazily, once, by :attr:`derived` (:class:`~.derived.DerivedFunctions`), which the model owns.
    :meth:`operating_point` gives the steady state at a bend angle, :meth:`rest_state` the one an actuator
    input holds; :func:`hydrogrip.controllers.linearize.linearize` linearises the model there.

    Parameters
    ----------
    fidelity : Fidelity, optional
        Component levels (default ``Fidelity()``: the ``standard`` rung with the weight contact); only
        the components and states those levels need are built.
    params : PlantParams, optional
        Parameter values, one set per component (default ``PlantParams()``: the paper's reading).
    system : System, optional
        Components and connections (default :data:`GRIPPER`).

    Attributes
    ----------
    states, inputs, outputs : list of Variable
        Named, with units (``state_names`` etc. give the names); vectors follow this order.
    param_names : list of str
        The parameters that reach an equation (``group.name``), in the order of ``p``; ``p_nominal`` their
        values [SI].

    Raises
    ------
    InputError
        A level, component or connection the assembly refuses (the message names it).

    Examples
    --------
    >>> from hydrogrip.dynamics.plant import Fidelity, PlantModel
    >>> model = PlantModel(Fidelity.named("minimal", object="none"))
    >>> model  # doctest: +NORMALIZE_WHITESPACE
    PlantModel(motor=ideal, pump=leakage, oil=incompressible, reservoir=membrane, fingers=quasi-static,
               object=none, sensors=ideal, relief=valve, thermal=off; 3 states, 2 inputs, 25 outputs,
               43 parameters)
    >>> model.state_names, model.input_names
    (['finger.theta', 'reservoir.V', 'motor.omega'], ['i_cmd', 'F_d'])
    >>> model.unit("x", "reservoir.V")
    'm3'
    """

    def __init__(self, fidelity: Fidelity | None = None, params: PlantParams | None = None, *,
                 system: System | None = None):
        self.fidelity = fidelity or Fidelity()
        self.params = params or PlantParams()
        self.system = system or GRIPPER
        fid = self.fidelity
        A = assemble(self.system, lambda name: getattr(fid, name) if name in COMPONENT_LEVELS else None, self.params)
        b = A.builder
        self.components = A.components
        #: the connection sets (lists of ``(component, port)``), who defines each of their variables
        #: (``{(set index, var): [ends]}``), and the causality chosen for components that offer several
        self.connection_sets, self.set_definers, self.causality = A.sets, A.definer, dict(A.causality)
        self.states, self.inputs, self.outputs = b.states, b.inputs, b.outputs
        self.x = ca.vertcat(*b.x)
        self.u = ca.vertcat(*b.u)
        self.p = ca.vertcat(*A.param_syms) if A.param_syms else ca.SX(0, 1)
        self.xdot = ca.vertcat(*[b.xdot[v.name] for v in b.states])
        self.y = ca.vertcat(*b.y)
        self.param_names = list(A.param_names)
        self.param_meta = list(A.param_meta)
        self.p_nominal = np.array(A.param_values, dtype=float)
        en = b.energy

        def tot(terms):
            if not terms:
                return ca.SX(0)
            acc = terms[0]
            for t in terms[1:]:
                acc = acc + t
            return acc

        self.ode = ca.Function("ode", [self.x, self.u, self.p], [self.xdot], ["x", "u", "p"], ["xdot"])
        self.out = ca.Function("out", [self.x, self.u, self.p], [self.y], ["x", "u", "p"], ["y"])
        self.energy_fn = ca.Function("energy", [self.x, self.u, self.p],
                                     [tot(en["in"]), tot(en["loss"]), tot(en["object"]), tot(en["stored"])],
                                     ["x", "u", "p"], ["P_in", "P_loss", "P_object", "E_stored"])
        self._actuator = b.actuator
        self._actuator_limit = b.actuator_limit
        #: parameter values while the steady-state solver searches (declared by components: Context.steady_value)
        self.steady_values = {k: v for k, v in b.steady_values.items() if k in self.param_names}
        #: ("group.name" of the lowest, of the highest) bend of a steady state (the fingers' joint stops)
        self.bend_range = b.bend_range
        # the components' feasibility checks of a steady state (Context.rest_check): value, limit, shown; messages
        self._rest_check_fn = (ca.Function("rest_checks", [self.x, self.u, self.p],
                                           [ca.vertcat(*[ca.vertcat(*r[:3]) for r in b.rest_checks])])
                               if b.rest_checks else None)
        self._rest_check_messages = [r[3] for r in b.rest_checks]
        self._steady = dict(b.steady)
        self._conserved = b.conserved
        # steady-state starting values: declared guesses, and for a conserved quantity's balancing
        # state what the others leave of its reference total
        guess = dict(b.guesses)
        gsyms = [self.x[self.state_names.index(k)] for k in guess]
        for q, d in b.conserved.items():
            if d["balance"] is None:
                continue
            k = self.state_names.index(d["balance"])
            others = [h for h in d["held"] if not (h.is_symbolic() and ca.is_equal(h, self.x[k]))]
            held = ca.substitute(others, gsyms, list(guess.values())) if guess else others
            acc = held[0] if held else ca.SX(0)
            for h in held[1:]:
                acc = acc + h
            guess[d["balance"]] = d["reference_total"] - acc
        names = [k for k in guess if k in self.state_names]
        self._guess_names = names
        self._retries = {k: v for k, v in b.retries.items() if k in self.state_names}
        self._guess_fn = ca.Function("op_guess", [self.x, self.u, self.p], [ca.vertcat(*[guess[k] for k in names])])
        #: owner of every function derived from ode/out/energy (built lazily, cached here)
        self.derived = DerivedFunctions(self)

    def __repr__(self) -> str:
        levels = ", ".join(f"{k}={v}" for k, v in self.fidelity.as_dict().items())
        system = "" if self.system is GRIPPER else f", system of {len(self.components)} components"
        return (f"PlantModel({levels}; {self.n_states} states, {len(self.inputs)} inputs, {len(self.outputs)} "
                f"outputs, {len(self.param_names)} parameters{system})")

    # --- names ------------------------------------------------------------------------------------
    @property
    def state_names(self) -> list[str]:
        return [v.name for v in self.states]

    @property
    def input_names(self) -> list[str]:
        return [v.name for v in self.inputs]

    @property
    def output_names(self) -> list[str]:
        return [v.name for v in self.outputs]

    @property
    def n_states(self) -> int:
        return len(self.states)

    def index(self, kind: str, name: str) -> int:
        """Position of a named state/input/output/param."""
        names = {"x": self.state_names, "u": self.input_names, "y": self.output_names,
                 "p": self.param_names}[kind]
        try:
            return names.index(name)
        except ValueError:
            raise InputError(f"the model has no {dict(x='state', u='input', y='output', p='parameter')[kind]} "
                             f"'{name}' (it has: {', '.join(names)})") from None

    def unit(self, kind: str, name: str) -> str:
        seq = {"x": self.states, "u": self.inputs, "y": self.outputs}[kind]
        return seq[self.index(kind, name)].unit

    @property
    def actuator(self) -> str:
        """The input that drives the motor: ``i_cmd`` [A] or ``u`` [V] (declared by the motor component)."""
        return self._actuator

    def input_vector(self, **values) -> np.ndarray:
        """Input vector from named values (others 0)."""
        u = np.zeros(len(self.inputs))
        for k, v in values.items():
            u[self.index("u", k)] = v
        return u

    def param_vector(self, overrides: dict | None = None) -> np.ndarray:
        """Nominal parameter vector, with ``{"group.name": SI value}`` overrides.

        Only parameters this model uses are in the vector; overriding one it does not use (``oil.rho``,
        ``motor.L`` at the current-loop motor) is an InputError naming it.
        """
        p = self.p_nominal.copy()
        for k, v in (overrides or {}).items():
            p[self.index("p", k)] = float(v)
        return p

    def has_param(self, name: str) -> bool:
        """Whether parameter ``group.name`` reaches this model's equations."""
        return name in self.param_names

    # --- evaluation ------------------------------------------------------------------------------
    def derivatives(self, x, u, p=None) -> np.ndarray:
        return np.asarray(self.ode(x, u, self.p_nominal if p is None else p)).ravel()

    def outputs_at(self, x, u, p=None) -> dict[str, float]:
        y = np.asarray(self.out(x, u, self.p_nominal if p is None else p)).ravel()
        return dict(zip(self.output_names, y))

    @property
    def state_jacobian(self) -> ca.Function:
        """``(x, u, p) -> ∂ẋ/∂x`` (exact; :attr:`derived`)."""
        return self.derived.state_jacobian

    def out_map(self, n: int) -> ca.Function:
        """``(X [n_x × n], U [n_u × n], p) -> Y [n_y × n]`` (:meth:`DerivedFunctions.map` of ``out``)."""
        return self.derived.map("out", n, reduce_in=(2,))

    # --- state bounds ------------------------------------------------------------------------------
    @property
    def bounded_states(self) -> list[tuple[int, object]]:
        """``(index, Variable)`` of every state with a declared hard bound."""
        return [(i, v) for i, v in enumerate(self.states) if v.bounded]

    # --- steady state ------------------------------------------------------------------------------
    def _symmetric(self) -> list[int]:
        return [i for i, v in enumerate(self.states)
                if isinstance(self._steady.get(v.name), tuple) and self._steady[v.name][0] == "symmetric"]

    @cached_property
    def _symmetric_scale(self) -> ca.Function:
        idx = self._symmetric()
        return ca.Function("op_scale", [self.p], [ca.vertcat(*[self._steady[self.states[i].name][1] for i in idx])])

    def _closure(self, i: int) -> bool:
        role = self._steady.get(self.states[i].name)
        return isinstance(role, tuple) and role[0] == "closure"

    @property
    def rest_choices(self) -> dict[str, str]:
        """``{state: how it is fixed at rest}`` for the states whose derivative vanishes at rest for any value
        (statically indeterminate: the friction grasp's bristle deflections, a closed check valve's cavity), as their
        components declare: ``"how: description"`` with ``how`` one of ``history``, ``declared``, ``homotopy``
        (:meth:`~.components.interfaces.Context.rest_closure`)."""
        return {v.name: f"{self._steady[v.name][3]}: {self._steady[v.name][2]}"
                for i, v in enumerate(self.states) if self._closure(i)}

    @cached_property
    def _op_solver(self):
        """Newton solver for the steady state at a given bend angle (all bend states fixed).

        Rows: the derivative of every free state (divided by its nominal value) except the balancing
        state of each conserved quantity (replaced by its conservation constraint) and the symmetric
        states (identical fingers: one residual, the first, as declared, e.g. a torque); then
        ``d(bend)/dt = 0`` for each bend state.
        """
        theta_idx = [i for i, v in enumerate(self.states) if self._steady.get(v.name) == "bend"]
        # "held" states (the object body's slip distances) keep their start value: at rest their derivative
        # vanishes for any value; states with a rest closure (the bristle deflections) are unknowns whose row
        # is the closure their component declares (rest_choices)
        held = [i for i, v in enumerate(self.states) if self._steady.get(v.name) == "held"]
        free = [i for i in range(self.n_states) if i not in theta_idx and i not in held]
        act = self.index("u", self.actuator)
        other_u = [i for i in range(len(self.inputs)) if i != act]
        z = ca.SX.sym("z", len(free) + 1)
        theta = ca.SX.sym("theta")
        uo = ca.SX.sym("uo", len(other_u))
        x = [None] * self.n_states
        for k, i in enumerate(free):
            x[i] = z[k] * self.states[i].nominal  # unknowns scaled by the states' nominal values
        for i in theta_idx:
            x[i] = theta
        for i in held:
            x[i] = self.states[i].start
        u = [None] * len(self.inputs)
        u[act] = z[len(free)]
        for k, i in enumerate(other_u):
            u[i] = uo[k]
        xv, uv = ca.vertcat(*x), ca.vertcat(*u)
        quantities = [d for d in self._conserved.values() if d["balance"] is not None]
        f = ca.substitute([self.xdot] + [d["total"] for d in quantities], [self.x, self.u], [xv, uv])
        balance_idx = [self.index("x", d["balance"]) for d in quantities]
        sym_idx = self._symmetric()
        scale = [v.nominal for v in self.states]
        closures = {i: ca.substitute([self._steady[self.states[i].name][1]], [self.x, self.u], [xv, uv])[0]
                    for i in free if self._closure(i)}
        rows = [(closures[i] if i in closures else f[0][i]) / scale[i]
                for i in free if i not in balance_idx and i not in sym_idx]
        for d, tot in zip(quantities, f[1:]):
            rows.append((tot - d["reference_total"]) / d["nominal"])
        rows += [f[0][i] for i in theta_idx]
        if sym_idx:
            rows.append(f[0][sym_idx[0]] * self._steady[self.states[sym_idx[0]].name][1])
        resid = ca.vertcat(*rows)
        G = ca.Function("op_residual", [z, ca.vertcat(theta, uo, self.p)], [resid])
        rf = ca.rootfinder("op", "newton", G, {"abstol": 1e-13, "abstolStep": 1e-15, "max_iter": 60,
                                              "error_on_fail": False, "show_eval_warnings": False})
        return rf, G, free, theta_idx, act, other_u

    def operating_point(self, theta: float, p=None, **inputs) -> tuple[np.ndarray, np.ndarray]:
        """Steady state with every finger at bend ``theta`` [rad] and the actuator input that holds it.

        One Newton solve of ẋ = 0 with the bend fixed, the oil balance closed by conservation and the actuator
        input (``i_cmd`` [A] or ``u`` [V]) as the unknown; kept per model for the same angle, parameters and
        inputs.

        Parameters
        ----------
        theta : float
            Bend angle of every finger [rad], in [0, π].
        p : array, optional
            Parameter vector in the order of :attr:`param_names` (default: :attr:`p_nominal`).
        **inputs : float
            The other inputs by name, SI (``F_d`` [N], ``F_h`` [N]); missing ones are 0.

        Returns
        -------
        x : ndarray
            The steady state, in the order of :attr:`state_names` (SI).
        u : ndarray
            The inputs, in the order of :attr:`input_names`, the actuator's the one that holds ``theta``.

        Raises
        ------
        InputError
            ``theta`` outside [0, π] rad or beyond a joint stop, a start that needs more oil than the reservoir
            holds, or an actuator input beyond its limit (the message names the number and the limit).
        SolverError
            No steady state found.

        Examples
        --------
        At no load the held pressure is the paper's free-bending curve f(θ) (eq. (26)):

        >>> import math
        >>> from hydrogrip.dynamics.plant import Fidelity, PlantModel
        >>> from hydrogrip.dynamics.static_model import StaticModel
        >>> model = PlantModel(Fidelity.named("minimal", object="none"))
        >>> x, u = model.operating_point(math.radians(40.0))
        >>> dp = model.outputs_at(x, u)["dp"]
        >>> f = float(StaticModel().f(math.radians(40.0)))
        >>> bool(abs(dp - f) <= 1e-9 * f)
        True
        >>> bool(abs(model.derivatives(x, u)).max() < 1e-9)
        True
        """
        from .quantities import QUANTITIES  # the one declaration of ranges: θ in [0, π] rad

        theta = QUANTITIES["theta"].check(theta, "PlantModel.operating_point: theta")
        return self._remembered(("op", float(theta)), p, inputs,
                                lambda: self._operating_point(theta, p, True, **inputs))

    #: steady states kept per model (the last few: a scene's run asks for the same one three times, and a second
    #: run of a scene for all of them again)
    _STEADY_MEMO = 32

    def _remembered(self, key, p, inputs, solve):
        """``solve()`` → ``(x, u)``, kept for the same key, parameter vector and inputs (copies handed out; an
        error is not kept, it is raised again by the next call's solve)."""
        memo = self.__dict__.setdefault("_steady_memo", {})
        pv = self.p_nominal if p is None else np.asarray(p, dtype=float)
        full = key + (pv.tobytes(), tuple(sorted((k, float(v)) for k, v in inputs.items())))
        hit = memo.get(full)
        if hit is None:
            hit = solve()
            if len(memo) >= self._STEADY_MEMO:
                memo.pop(next(iter(memo)))
            memo[full] = (np.array(hit[0], dtype=float), np.array(hit[1], dtype=float))
            hit = memo[full]
        return hit[0].copy(), hit[1].copy()

    def _op_columns(self, thetas: np.ndarray, p: np.ndarray, uo: np.ndarray):
        """Newton solves at every θ of ``thetas`` in one call: scaled unknowns Z (one column per θ) and
        the largest residual per column."""
        rf, G, free, theta_idx, act, other_u = self._op_solver
        n = thetas.size
        Xg = np.zeros((self.n_states, n))
        Xg[theta_idx, :] = thetas
        Ug = np.zeros((len(self.inputs), n))
        Ug[other_u, :] = uo[:, None]
        guess = np.asarray(self.derived.map("guess", n, f=self._guess_fn)(Xg, Ug, p)).reshape(len(self._guess_names), n)
        Z0 = np.zeros((len(free) + 1, n))
        for k, i in enumerate(free):
            nme = self.state_names[i]
            if nme in self._guess_names:
                Z0[k] = guess[self._guess_names.index(nme)] / self.states[i].nominal
        par = np.vstack([thetas[None, :], np.repeat(uo[:, None], n, axis=1), np.repeat(p[:, None], n, axis=1)])
        Z, res = self._newton_columns(Z0, par)
        # columns that did not converge: again from the components' further starting values (all at once)
        bad = np.flatnonzero(~(np.isfinite(res) & (res <= 1e-6)))
        retries = self.op_retries()
        if bad.size and retries:
            starts = []
            for k, off in retries:
                Zr = Z0[:, bad].copy()
                Zr[k] += off
                starts.append(Zr)
            Zs, rs = self._newton_columns(np.hstack(starts), np.tile(par[:, bad], (1, len(retries))))
            rs = np.where(np.isfinite(rs), rs, np.inf).reshape(len(retries), bad.size)
            best = np.argmin(rs, axis=0)         # the first start (smallest offset) among the converged
            for c, j in enumerate(bad):
                ok = np.flatnonzero(rs[:, c] <= 1e-6)
                r = ok[0] if ok.size else best[c]
                if rs[r, c] < (res[j] if np.isfinite(res[j]) else np.inf):
                    Z[:, j], res[j] = Zs[:, r * bad.size + c], rs[r, c]
        return Z, res

    def op_retries(self) -> list[tuple[int, float]]:
        """The further starts of the fixed-angle steady-state solve, in order: ``(k, offset)`` with ``k`` the index
        of the unknown in the solve's scaled unknowns and ``offset`` scaled as it (the components' declared retries,
        :meth:`Context.guess`; the native solve, :mod:`.rest_select` and the FMU's C take them alike)."""
        _, _, free, _, _, _ = self._op_solver
        out = []
        for name, offs in self._retries.items():
            i = self.state_names.index(name)
            if i in free:
                out += [(free.index(i), float(off) / float(self.states[i].nominal)) for off in offs]
        return out

    def _newton_columns(self, Z0, par):
        rf, G, _, _, _, _ = self._op_solver
        n = Z0.shape[1]
        Z = np.asarray(self.derived.map("rf", n, f=rf)(Z0, par)).reshape(Z0.shape[0], n)
        res = np.asarray(self.derived.map("G", n, f=G)(Z, par)).reshape(-1, n)
        return Z, np.max(np.abs(res), axis=0)

    def _lifted(self, p):
        """(parameters with the actuator's limit lifted, the limit or None): a clipped actuator has
        zero slope, which makes the Newton matrix singular; whether the limit allows the result is
        checked afterwards."""
        p = self.p_nominal if p is None else np.asarray(p, dtype=float)
        if self.steady_values:
            # values the components declare for the search (the relief valve shut: its exponential opening would
            # throw the Newton iterates off, far-off starts, e.g. the ball body); their rest checks come afterwards
            p = p.copy()
            for k, v in self.steady_values.items():
                p[self.index("p", k)] = v
        if self._actuator_limit is not None and self._actuator_limit in self.param_names:
            k = self.index("p", self._actuator_limit)
            q = p.copy()
            q[k] = 1e12
            return q, float(p[k])
        return p, None

    def _other_input_values(self, inputs) -> np.ndarray:
        _, _, _, _, _, other_u = self._op_solver
        return np.array([inputs.get(self.input_names[i], 0.0) for i in other_u], dtype=float)

    #: how far into a joint stop a steady state may sit [rad] (the stop's compliance: 0.57° is ~8 MPa at
    #: the default stiffness); a start further in is refused
    STOP_DEPTH = 0.01

    def _stop_range(self, p=None) -> tuple[float, float]:
        """The joint stops ``(θ_min, θ_max)`` [rad] in parameter vector ``p``, widened by :attr:`STOP_DEPTH`."""
        p = self.p_nominal if p is None else np.asarray(p, dtype=float)
        if self.bend_range is None:
            return -math.inf, math.inf
        lo, hi = self.bend_range
        return (float(p[self.index("p", lo)]) - self.STOP_DEPTH, float(p[self.index("p", hi)]) + self.STOP_DEPTH)

    def _check_within_stops(self, theta: float, p=None):
        lo, hi = self._stop_range(p)
        if not lo <= theta <= hi:
            lo, hi = lo + self.STOP_DEPTH, hi - self.STOP_DEPTH
            name, lim = (self.bend_range[1], hi) if theta > hi else (self.bend_range[0], lo)
            raise InputError(f"theta = {np.degrees(theta):.3f} deg is beyond the joint stop {name} = "
                             f"{np.degrees(lim):.3f} deg: no steady state with the fingers there")

    def _operating_point(self, theta: float, p, check_limit: bool, **inputs):
        self._check_within_stops(float(theta), p)
        rf, G, free, theta_idx, act, other_u = self._op_solver
        p_true = self.p_nominal if p is None else np.asarray(p, dtype=float)
        p, limit = self._lifted(p)
        uo = self._other_input_values(inputs)
        self._check_oil_budget(float(theta), p, uo)
        Z, res = self._op_columns(np.array([float(theta)]), p, uo)
        z = Z[:, 0]
        if not np.all(np.isfinite(z)) or res[0] > 1e-6:
            hint = ("; with object=body: no grasp made at this bend (squeeze ball.delta0, then the support "
                    "removed) carries the ball: it slides off the pads"
                    if self.fidelity.object == "body" else "")
            raise SolverError(f"no steady state found at theta = {np.degrees(theta):.3f} deg "
                              f"(residual {res[0]:.3g}){hint}", t=None, reason="newton did not converge")
        x = np.zeros(self.n_states)
        x[free] = z[: len(free)] * np.array([self.states[i].nominal for i in free])
        x[theta_idx] = theta
        u = np.zeros(len(self.inputs))
        u[act] = z[-1]
        u[other_u] = uo
        if check_limit and limit is not None and abs(u[act]) > limit:
            unit = self.unit("u", self.actuator)
            raise InputError(f"holding theta = {np.degrees(theta):.3f} deg needs {self.actuator} = {u[act]:.4g} {unit}, "
                             f"beyond the drive's limit {self._actuator_limit} = {limit:g} {unit}")
        p = p_true
        if self._rest_check_fn is not None:    # the components' feasibility checks (Context.rest_check)
            vals = np.asarray(self._rest_check_fn(x, u, p)).ravel().reshape(-1, 3)
            for (value, lim, shown), message in zip(vals, self._rest_check_messages):
                if value > lim:
                    raise InputError(message(float(np.degrees(theta)), float(value), float(shown)))
        # the solve balances the first symmetric state only (identical fingers under symmetric loads);
        # an asymmetric input such as F_h has no steady state with every finger at θ: say so
        rates = self._symmetric()
        if len(rates) > 1:
            xd = self.derivatives(x, u, p)
            scale = np.asarray(self._symmetric_scale(p)).ravel()
            unit = self._steady[self.states[rates[0]].name][2]
            torque = np.abs(xd[rates]) * scale
            if np.max(torque) > 1e-9:
                j = int(np.argmax(torque))
                raise InputError(f"no steady state with every finger at theta = {np.degrees(theta):.3f} deg: "
                                 f"{self.state_names[rates[j]].split('.')[0]} is out of balance by "
                                 f"{torque[j]:.3g} {unit} (asymmetric inputs such as F_h = "
                                 f"{inputs.get('F_h', 0.0):g} N bend the fingers differently)")
        return x, u

    def _check_oil_budget(self, theta: float, p, uo):
        """:class:`InputError` naming the cause when the steady state at ``theta`` needs more oil than the
        reservoir holds (a negative reservoir volume: an infeasible start, whatever the command).

        The budget is exact: the steady state's high-side pressure is the fingers' static balance, so the
        oil moved out of the reservoir is the fingers' bend volume plus the high side's compression volume
        at that pressure (the same numbers as the steady-state solver's starting point)."""
        if "reservoir.V" not in self._guess_names:
            return
        Xg = np.zeros((self.n_states, 1))
        for i, nme in enumerate(self.state_names):
            if nme.startswith("finger") and nme.endswith(".theta"):
                Xg[i] = theta
        Ug = np.zeros((len(self.inputs), 1))
        _, _, _, _, _, other_u = self._op_solver
        Ug[other_u, 0] = uo
        guess = np.asarray(self._guess_fn(Xg, Ug, p)).ravel()
        V_r = float(guess[self._guess_names.index("reservoir.V")])
        if np.isfinite(V_r) and V_r > 0:
            return
        V0 = float(p[self.index("p", "gripper.V0")])
        n = float(self.params.gripper.n)
        geo = SimpleNamespace(V0=V0, n=n, a=float(p[self.index("p", "gripper.a")]),
                              d=float(p[self.index("p", "gripper.d")]))
        left = float(sm.reservoir_volume(theta, geo))     # what an incompressible circuit would leave
        bend = V0 - left
        comp = left - V_r if np.isfinite(V_r) else float("nan")
        if np.isfinite(comp) and comp > bend:
            if self.fidelity.oil == "air":
                cause = (f"the oil is too compressible: oil.alpha0 = {float(p[self.index('p', 'oil.alpha0')]):g} "
                         f"entrained air, oil.beta_L = {float(p[self.index('p', 'oil.beta_L')]):g} Pa pure-oil "
                         "bulk modulus (lower the air or raise the modulus)")
            else:
                cause = (f"the oil is too compressible: oil.beta = {float(p[self.index('p', 'oil.beta')]):g} Pa "
                         "(raise it)")
        else:
            cause = (f"{n:g} fingers bent to {np.degrees(theta):.1f} deg hold more oil than the reservoir has "
                     "(lower gripper.n or the angle, or raise gripper.V0)")
        raise InputError(f"infeasible start at theta = {np.degrees(theta):.1f} deg: its steady state leaves the "
                         f"reservoir with {V_r * 1e6:.3g} cm3 of oil (it holds V0 = {V0 * 1e6:.3g} cm3; bending takes "
                         f"{bend * 1e6:.3g} cm3, compressing the high side takes {comp * 1e6:.3g} cm3): {cause}")

    def rest_state(self, actuator: float = 0.0, theta_guess=(0.0, 2.5), p=None, **inputs):
        """Steady state for a given actuator input: solves for θ within ``theta_guess`` (and the joint stops).

        The inverse of :meth:`operating_point`: the bend angle whose holding input is ``actuator``, found by a
        scan and bracketed root search (:mod:`.rest_select`: roots with an unstable Jacobian are rejected, a
        rest against a joint stop is accepted); kept per model for the same input, bracket and parameters.

        Parameters
        ----------
        actuator : float
            The actuator input (:attr:`actuator`: ``i_cmd`` [A] or ``u`` [V]), within its declared range.
        theta_guess : (float, float)
            Bracket ``(lo, hi)`` of the bend angle [rad], increasing, each in [0, π].
        p : array, optional
            Parameter vector (default: :attr:`p_nominal`).
        **inputs : float
            The other inputs by name, SI (``F_d`` [N] …).

        Returns
        -------
        x, u : ndarray
            The steady state and the inputs (SI, in the model's order).

        Raises
        ------
        InputError
            An actuator input or bracket outside its range, or no stable steady state in the bracket (the
            message names the unstable roots it rejected).

        Examples
        --------
        The current that holds 40° at no load brings the fingers back to 40°:

        >>> import math
        >>> from hydrogrip.dynamics.plant import Fidelity, PlantModel
        >>> model = PlantModel(Fidelity.named("minimal", object="none"))
        >>> _, u = model.operating_point(math.radians(40.0))
        >>> x, _ = model.rest_state(u[model.index("u", "i_cmd")])
        >>> round(math.degrees(x[model.index("x", "finger.theta")]), 6)
        40.0
        """
        from .quantities import QUANTITIES

        act = self.inputs[self.index("u", self.actuator)]
        a = float(actuator)
        if not (math.isfinite(a) and act.lo <= a <= act.hi):
            raise InputError(f"PlantModel.rest_state: {act.name} = {a:g} {act.unit} is outside its valid range "
                             f"[{act.lo:g}, {act.hi:g}] {act.unit}")
        if len(theta_guess) != 2:
            raise InputError("PlantModel.rest_state: theta_guess must be two angles (lo, hi) [rad]")
        theta_guess = [QUANTITIES["theta"].check(v, "PlantModel.rest_state: theta_guess") for v in theta_guess]
        if not theta_guess[0] < theta_guess[1]:
            raise InputError("PlantModel.rest_state: theta_guess must be increasing (lo < hi) [rad]")
        return self._remembered(("rest", a, tuple(float(v) for v in theta_guess)), p, inputs,
                                lambda: self._rest_state(a, theta_guess, p, **inputs))

    def _rest_state(self, actuator, theta_guess, p, **inputs):
        """The root-selection rule (:mod:`.rest_select`, the FMU's C initialisation's step for step): scan order,
        roots whose Jacobian has an eigenvalue with positive real part rejected, a rest against a joint stop
        accepted, every Newton bounded and timed; the components' further starts of the fixed-angle solve (the
        ball body's) taken in their declared order."""
        from . import rest_select

        return rest_select.rest_state(self, actuator, theta_guess, p, **inputs)
