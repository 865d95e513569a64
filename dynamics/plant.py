"""Assembly of the gripper plant into one CasADi model, at a chosen fidelity.

The chain (DESIGN.md): motor → pump (with leakage) → high-side oil (hose + fingers) ← low side
(reservoir membrane); fingers carry the object. Components declare named states, inputs, parameters
and outputs on a :class:`~.components.interfaces.ModelBuilder`; this module connects their ports:

* the **high node** joins pump port b and the fingers: ``dV_oil/dt = q_pump`` (uncompressed oil),
  pressure from the oil component (compressible) or from the quasi-static fingers (incompressible);
* the **low node** joins pump port a and the reservoir: ``dV_r/dt = −q_pump``, ``p_low = p_m(V_r)``;
* the **shaft** joins motor and pump: the pump's torque is the motor's load.

The result, :class:`PlantModel`, holds the single symbolic model (``ode``, ``out``, ``energy`` CasADi
Functions of ``(x, u, p)``) consumed by simulation, linearisation and C code generation.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from . import static_model as sm
from .components import contact, dc_motor, finger, oil_volume, pump, relief_valve, reservoir, sensors
from .components.viscosity import viscosity
from .components.interfaces import ModelBuilder
from .errors import InputError, SolverError
from .parameters import ParameterError, ParamSet, parse_assignments, read_table

COMPONENT_LEVELS: dict[str, tuple[str, ...]] = {
    "motor": dc_motor.LEVELS,
    "pump": pump.LEVELS,
    "oil": oil_volume.LEVELS,
    "reservoir": reservoir.LEVELS,
    "fingers": finger.LEVELS,
    "object": contact.LEVELS,
    "sensors": sensors.LEVELS,
    "relief": relief_valve.LEVELS,
    "thermal": dc_motor.THERMAL_LEVELS,
}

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
        if (self.fingers == "quasi-static") != (self.oil == "incompressible"):
            raise InputError("fidelity: fingers=quasi-static goes with oil=incompressible, and dynamic fingers "
                             f"(lumped, n-fingers) with compressible oil; got fingers={self.fingers}, oil={self.oil}")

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
    sensor: sensors.SensorParams = field(default_factory=sensors.SensorParams)
    relief: relief_valve.ReliefParams = field(default_factory=relief_valve.ReliefParams)

    GROUPS = ("gripper", "motor", "pump", "oil", "reservoir", "finger", "object", "sensor", "relief")

    def __post_init__(self):
        object.__setattr__(self, "w", tuple(sm.joint_weights(self.w, self.gripper.n_s)))

    @classmethod
    def named(cls, name: str = "default", w="fem") -> "PlantParams":
        """``default`` (paper reading + PARAMETERS.md estimates) or ``table1`` (gripper as printed)."""
        if name in ("default", "paper"):
            return cls(gripper=sm.PAPER, w=w)
        if name == "table1":
            return cls(gripper=sm.TABLE1, w=w)
        if isinstance(name, str) and (name.endswith(".toml") or name.endswith(".json")):
            return cls.from_file(name, w=w)
        raise InputError(f"unknown plant parameter set '{name}' (known: default, table1, or a .toml/.json file)")

    @classmethod
    def from_file(cls, path, w="fem") -> "PlantParams":
        """Read overrides from a TOML/JSON file with one table per component (``[pump] K_leak = "2e-13"``)."""
        table = read_table(path)
        base = cls.named(table.pop("set", "default"), w=table.pop("w", w))
        flat = {}
        for group, values in table.items():
            if group not in cls.GROUPS or not isinstance(values, dict):
                raise ParameterError(f"{path}: unknown parameter group '{group}' (known: {', '.join(cls.GROUPS)})")
            for k, v in values.items():
                flat[f"{group}.{k}"] = v
        return base.with_overrides(flat)

    def with_overrides(self, assignments: dict) -> "PlantParams":
        """A copy with ``{"group.name": value}`` overrides (values may carry units, ``"5 mm"``)."""
        per_group: dict[str, dict] = {}
        for key, val in assignments.items():
            if "." not in key:
                raise ParameterError(f"parameter '{key}': use GROUP.NAME (groups: {', '.join(self.GROUPS)})")
            g, n = key.split(".", 1)
            if g not in self.GROUPS:
                raise ParameterError(f"parameter '{key}': unknown group '{g}' (groups: {', '.join(self.GROUPS)})")
            per_group.setdefault(g, {})[n] = val
        changes = {g: getattr(self, g).with_strings(v) for g, v in per_group.items()}
        return dataclasses.replace(self, **changes)

    def sets(self) -> dict[str, ParamSet]:
        return {g: getattr(self, g) for g in self.GROUPS}


class PlantModel:
    """The assembled plant: named states, inputs, outputs and parameters, and its CasADi Functions.

    Functions (all of ``(x, u, p)``): :attr:`ode` → ẋ, :attr:`out` → y, :attr:`energy_fn` →
    ``(P_in, P_loss, P_object, E_stored)``. :meth:`operating_point` gives the steady state at a bend angle.

    Parameters
    ----------
    fidelity : Fidelity
        Component levels; only the components and states those levels need are built.
    params : PlantParams
    """

    def __init__(self, fidelity: Fidelity | None = None, params: PlantParams | None = None):
        self.fidelity = fidelity or Fidelity()
        self.params = params or PlantParams()
        fid, P = self.fidelity, self.params
        b = ModelBuilder()
        g = b.params("gripper", P.gripper)
        q_obj = b.params("object", P.object)
        n = int(g.n)
        w = P.w
        # --- fingers (states first: the high-side volume depends on them)
        fingers = finger.Fingers(b, fid.fingers, P.finger, g, w, theta_start=0.0)
        # --- high-side oil
        q_oil, V_oil = oil_volume.declare(b, fid.oil, P.oil, 0.0)
        V_dead = q_oil.V_port + q_oil.V_line
        V_h = V_dead + fingers.volume
        V_nom = V_dead + n * g.a ** 2 * np.pi * g.l0
        V_total = g.V0 + V_nom  # uncompressed oil in the circuit: reservoir V0 + straight fingers + dead volume
        # --- low side
        port_low, V_r, res_finish = reservoir.build(b, fid.reservoir, P.reservoir, g, 0.0)
        # --- shaft
        shaft, motor_finish = dc_motor.build(b, fid.motor, P.motor, fid.thermal)
        F_d = b.input("F_d", "N", "external downward force on the object", 0.0, -1e5, 1e5)
        F_h = b.input("F_h", "N", "sideways (outward) force on finger 1's tip", 0.0, -1e5, 1e5) \
            if fid.fingers == "n-fingers" else None
        # --- high-side pressure
        if fid.oil == "incompressible":
            quasi = _QuasiStaticPressure(fingers, fid.object, q_obj, F_d)
            p_h = quasi.p
        else:
            p_h = oil_volume.pressure(fid.oil, q_oil, V_oil - V_h, V_nom)
        # the high-side pressure that holds the fingers at rest (static balance of finger 1, no F_h) and
        # the oil volumes it implies: the steady-state solver's starting point (exact for V_oil, V_r)
        p_rest = p_h if fid.oil == "incompressible" else _QuasiStaticPressure(fingers, fid.object, q_obj, F_d).p
        dV_rest = 0.0 if fid.oil == "incompressible" else oil_volume.compression(fid.oil, q_oil, p_rest, V_nom)
        guess = {"high.V_oil": V_h + dV_rest, "reservoir.V": g.V0 + V_nom - V_h - dV_rest}
        # --- pump between low (a) and high (b)
        nu = viscosity(q_oil.T, q_oil.nu_40, q_oil.nu_100)
        port_a, port_b, tau_pump = pump.build(b, fid.pump, P.pump, shaft.omega, port_low.p, p_h, nu)
        # the relief valve returns oil from the high node to the low node
        Q_rv = relief_valve.build(b, fid.relief, P.relief, p_h - port_low.p)
        Q = -port_b.q - Q_rv  # net delivery into the high node
        # the pump's load torque and rotor inertia ride on the motor shaft
        motor_finish(tau_pump, dict(zip(b.p_names, b.p_syms))["pump.J_p"])
        res_finish(-Q)
        if fid.oil == "incompressible":
            quasi.finish(Q)
        else:
            oil_volume.finish(b, fid.oil, q_oil, V_oil, V_h, V_nom, Q)
            fingers.finish(fid.object, q_obj, F_d, F_h, p_h=p_h)
        dp = p_h - port_low.p
        sensors.build(b, fid.sensors, P.sensor, fingers.theta_mean, dp)
        b.output("p_high", p_h, "Pa", "high-side (finger) gauge pressure")
        b.output("p_low", port_low.p, "Pa", "low-side (reservoir) gauge pressure")
        b.output("dp", dp, "Pa", "pump differential pressure p_high − p_low")
        b.output("p_high_abs", p_h + q_oil.p_atm, "Pa", "high-side absolute pressure")
        b.output("p_low_abs", port_low.p + q_oil.p_atm, "Pa", "low-side absolute pressure")
        b.output("oil.viscosity", nu, "m2/s", "kinematic viscosity of the oil at oil.T")
        b.output("omega", shaft.omega, "rad/s", "pump shaft speed")
        oil_total = V_r + (V_h if V_oil is None else V_oil)
        b.output("oil.total", oil_total, "m3", "uncompressed oil in the circuit (conserved)")
        b.output("reservoir.volume", V_r, "m3", "oil volume in the reservoir")
        self._V_total = V_total
        self._finalise(b, oil_total)
        names = [k for k in guess if k in self.state_names]
        self._guess_names = names
        self._guess_fn = ca.Function("op_guess", [self.x, self.u, self.p], [ca.vertcat(*[guess[k] for k in names])])

    # ------------------------------------------------------------------------------------------
    def _finalise(self, b: ModelBuilder, oil_total):
        missing = [v.name for v in b.states if v.name not in b.xdot]
        if missing:
            raise RuntimeError(f"internal: no derivative for states {missing}")
        self.states, self.inputs, self.outputs = b.states, b.inputs, b.outputs
        self.x = ca.vertcat(*b.x)
        self.u = ca.vertcat(*b.u)
        self.p = ca.vertcat(*b.p_syms)
        self.xdot = ca.vertcat(*[b.xdot[v.name] for v in b.states])
        self.y = ca.vertcat(*b.y)
        self.param_names = list(b.p_names)
        self.param_meta = list(b.p_meta)
        self.p_nominal = np.array(b.p_values, dtype=float)
        en = b.energy
        tot = lambda terms: sum(terms) if terms else ca.SX(0)  # noqa: E731
        self.ode = ca.Function("ode", [self.x, self.u, self.p], [self.xdot], ["x", "u", "p"], ["xdot"])
        self.out = ca.Function("out", [self.x, self.u, self.p], [self.y], ["x", "u", "p"], ["y"])
        self.energy_fn = ca.Function("energy", [self.x, self.u, self.p],
                                     [tot(en["in"]), tot(en["loss"]), tot(en["object"]), tot(en["stored"])],
                                     ["x", "u", "p"], ["P_in", "P_loss", "P_object", "E_stored"])
        self._oil_total = oil_total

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
        """The input that drives the motor: ``i_cmd`` [A] or ``u`` [V]."""
        return "u" if self.fidelity.motor == "rl" else "i_cmd"

    def input_vector(self, **values) -> np.ndarray:
        """Input vector from named values (others 0)."""
        u = np.zeros(len(self.inputs))
        for k, v in values.items():
            u[self.index("u", k)] = v
        return u

    def param_vector(self, overrides: dict | None = None) -> np.ndarray:
        """Nominal parameter vector, with ``{"group.name": SI value}`` overrides."""
        p = self.p_nominal.copy()
        for k, v in (overrides or {}).items():
            p[self.index("p", k)] = float(v)
        return p

    # --- evaluation ------------------------------------------------------------------------------
    def derivatives(self, x, u, p=None) -> np.ndarray:
        return np.asarray(self.ode(x, u, self.p_nominal if p is None else p)).ravel()

    def outputs_at(self, x, u, p=None) -> dict[str, float]:
        y = np.asarray(self.out(x, u, self.p_nominal if p is None else p)).ravel()
        return dict(zip(self.output_names, y))

    @cached_property
    def state_jacobian(self) -> ca.Function:
        """``(x, u, p) -> ∂ẋ/∂x`` (exact, built once per model)."""
        return ca.Function("ode_jac_x", [self.x, self.u, self.p], [ca.jacobian(self.xdot, self.x)], ["x", "u", "p"], ["A"])

    def out_map(self, n: int) -> ca.Function:
        """``(X [n_x × n], U [n_u × n], p) -> Y [n_y × n]``: ``out`` over ``n`` columns in one call, with one
        parameter column for all (cached per ``n``). Passing p once rather than tiled matters: converting a
        tiled 55 × n parameter matrix cost three times the evaluation itself."""
        return self._mapped("out", self.out, n, reduce_in=(2,))

    # --- steady state ------------------------------------------------------------------------------
    @cached_property
    def _op_solver(self):
        """Newton solver for the steady state at a given bend angle (all finger angles fixed)."""
        theta_idx = [i for i, nme in enumerate(self.state_names) if nme.endswith(".theta") and nme.startswith("finger")]
        free = [i for i in range(self.n_states) if i not in theta_idx]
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
        u = [None] * len(self.inputs)
        u[act] = z[len(free)]
        for k, i in enumerate(other_u):
            u[i] = uo[k]
        xv, uv = ca.vertcat(*x), ca.vertcat(*u)
        f = ca.substitute([self.xdot, self._oil_total], [self.x, self.u], [xv, uv])
        # rows: every free state's derivative except the finger rates and the reservoir (whose
        # balance duplicates the high side's), the oil-conservation constraint, θ̇_j = 0 for each
        # finger, and the force balance of the first finger (the others are the same equation).
        r_idx = self.index("x", "reservoir.V")
        rate_idx = [i for i, nme in enumerate(self.state_names) if nme.startswith("finger") and nme.endswith(".omega")]
        scale = [v.nominal for v in self.states]
        rows = [f[0][i] / scale[i] for i in free if i != r_idx and i not in rate_idx]
        rows.append((f[1] - self._V_total) / 1e-5)
        rows += [f[0][i] for i in theta_idx]
        if rate_idx:
            # the first finger's balance as a torque [N·m] (θ̈ · J/n), so that its residual does not
            # grow as 1/J for light fingers
            J_per_finger = self.p[self.param_names.index("finger.J_theta")] / self.params.gripper.n
            rows.append(f[0][rate_idx[0]] * J_per_finger)
        resid = ca.vertcat(*rows)
        G = ca.Function("op_residual", [z, ca.vertcat(theta, uo, self.p)], [resid])
        rf = ca.rootfinder("op", "newton", G, {"abstol": 1e-13, "abstolStep": 1e-15, "max_iter": 60,
                                              "error_on_fail": False})
        return rf, G, free, theta_idx, act, other_u

    def operating_point(self, theta: float, p=None, **inputs) -> tuple[np.ndarray, np.ndarray]:
        """Steady state with every finger at bend ``theta`` [rad] and the actuator input that holds it.

        Other inputs (``F_d`` …) are given by name. Returns ``(x, u)``. Raises :class:`SolverError`
        if no steady state is found, and :class:`InputError` if the actuator would exceed its limit.
        """
        return self._operating_point(theta, p, True, **inputs)

    def _mapped(self, name: str, f: ca.Function, n: int, reduce_in=()) -> ca.Function:
        """``f`` mapped over ``n`` columns (inputs in ``reduce_in`` given once for all), cached per model."""
        cache = self.__dict__.setdefault("_maps", {})
        g = cache.get((name, n))
        if g is None:
            if len(cache) > 24:
                cache.clear()
            g = cache[(name, n)] = f if n == 1 else f.map(f"{name}_map", "serial", n, list(reduce_in), [])
        return g

    def _op_columns(self, thetas: np.ndarray, p: np.ndarray, uo: np.ndarray):
        """Newton solves at every θ of ``thetas`` in one call: scaled unknowns Z (one column per θ) and
        the largest residual per column."""
        rf, G, free, theta_idx, act, other_u = self._op_solver
        n = thetas.size
        Xg = np.zeros((self.n_states, n))
        Xg[theta_idx, :] = thetas
        Ug = np.zeros((len(self.inputs), n))
        Ug[other_u, :] = uo[:, None]
        guess = np.asarray(self._mapped("guess", self._guess_fn, n)(Xg, Ug, p)).reshape(len(self._guess_names), n)
        Z0 = np.zeros((len(free) + 1, n))
        for k, i in enumerate(free):
            nme = self.state_names[i]
            if nme in self._guess_names:
                Z0[k] = guess[self._guess_names.index(nme)] / self.states[i].nominal
            elif nme == "sensor.theta":
                Z0[k] = thetas / self.states[i].nominal
        par = np.vstack([thetas[None, :], np.repeat(uo[:, None], n, axis=1), np.repeat(p[:, None], n, axis=1)])
        Z = np.asarray(self._mapped("rf", rf, n)(Z0, par)).reshape(len(free) + 1, n)
        res = np.asarray(self._mapped("G", G, n)(Z, par)).reshape(-1, n)
        return Z, np.max(np.abs(res), axis=0)

    def _lifted(self, p):
        """(parameters with the drive's current limit lifted, the limit or None): a clipped actuator has
        zero slope, which makes the Newton matrix singular; whether the limit allows the result is
        checked afterwards."""
        p = self.p_nominal if p is None else np.asarray(p, dtype=float)
        if "motor.i_max" in self.param_names and self.actuator == "i_cmd":
            k = self.index("p", "motor.i_max")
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
        return (float(p[self.index("p", "finger.theta_min")]) - self.STOP_DEPTH,
                float(p[self.index("p", "finger.theta_max")]) + self.STOP_DEPTH)

    def _check_within_stops(self, theta: float, p=None):
        lo, hi = self._stop_range(p)
        if not lo <= theta <= hi:
            lo, hi = lo + self.STOP_DEPTH, hi - self.STOP_DEPTH
            name, lim = ("finger.theta_max", hi) if theta > hi else ("finger.theta_min", lo)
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
            raise SolverError(f"no steady state found at theta = {np.degrees(theta):.3f} deg "
                              f"(residual {res[0]:.3g})", t=None, reason="newton did not converge")
        x = np.zeros(self.n_states)
        x[free] = z[: len(free)] * np.array([self.states[i].nominal for i in free])
        x[theta_idx] = theta
        u = np.zeros(len(self.inputs))
        u[act] = z[-1]
        u[other_u] = uo
        if check_limit and limit is not None and abs(u[act]) > limit:
            raise InputError(f"holding theta = {np.degrees(theta):.3f} deg needs i_cmd = {u[act]:.4g} A, "
                             f"beyond the drive's limit motor.i_max = {limit:g} A")
        p = p_true
        # the solve balances finger 1 only (the others are the same equation under symmetric loads);
        # an asymmetric input such as F_h has no steady state with every finger at θ: say so
        rates = [i for i, nme in enumerate(self.state_names) if nme.startswith("finger") and nme.endswith(".omega")]
        if len(rates) > 1:
            xd = self.derivatives(x, u, p)
            J_per_finger = p[self.index("p", "finger.J_theta")] / self.params.gripper.n
            torque = np.abs(xd[rates]) * J_per_finger
            if np.max(torque) > 1e-9:
                j = int(np.argmax(torque))
                raise InputError(f"no steady state with every finger at theta = {np.degrees(theta):.3f} deg: "
                                 f"{self.state_names[rates[j]].split('.')[0]} is out of balance by "
                                 f"{torque[j]:.3g} N.m (asymmetric inputs such as F_h = "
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
        g = self.params.gripper
        V0 = float(p[self.index("p", "gripper.V0")])
        n = float(g.n)
        bend = n * float(p[self.index("p", "gripper.a")]) ** 2 * np.pi * float(p[self.index("p", "gripper.d")]) * theta
        comp = V0 - V_r - bend if np.isfinite(V_r) else float("nan")
        if np.isfinite(comp) and comp > bend:
            if self.fidelity.oil == "air":
                cause = (f"the oil is too compressible: oil.alpha0 = {float(p[self.index('p', 'oil.alpha0')]):g} "
                         "entrained air (lower it)")
            else:
                cause = (f"the oil is too compressible: oil.beta = {float(p[self.index('p', 'oil.beta')]):g} Pa "
                         "(raise it)")
        else:
            cause = (f"{n:g} fingers bent to {np.degrees(theta):.1f} deg hold more oil than the reservoir has "
                     "(lower gripper.n or the angle, or raise gripper.V0)")
        raise InputError(f"infeasible start at theta = {np.degrees(theta):.1f} deg: its steady state leaves the "
                         f"reservoir with {V_r * 1e6:.3g} cm3 of oil (it holds V0 = {V0 * 1e6:.3g} cm3; bending takes "
                         f"{bend * 1e6:.3g} cm3, compressing the high side takes {comp * 1e6:.3g} cm3): {cause}")

    def _V_h_guess(self, theta):
        g, o = self.params.gripper, self.params.oil
        return o.V_port + o.V_line + g.n * g.a ** 2 * np.pi * (g.l0 + g.d * theta)

    def rest_state(self, actuator: float = 0.0, theta_guess=(0.0, 2.5), p=None, **inputs):
        """Steady state for a given actuator input (``i_cmd`` [A] or ``u`` [V]): solves for θ."""
        from scipy.optimize import brentq

        def gap(th):  # the current needed at θ (limit not applied while searching)
            return self._operating_point(th, p, False, **inputs)[1][self.index("u", self.actuator)] - actuator

        lo, hi = theta_guess
        s_lo, s_hi = self._stop_range(p)
        lo, hi = max(lo, s_lo), min(hi, s_hi)   # no steady state beyond a joint stop
        grid = np.linspace(lo, hi, 26)
        # the scan: every grid point's Newton solve in one call (a point that does not converge is skipped)
        Z, res = self._op_columns(grid, self._lifted(p)[0], self._other_input_values(inputs))
        vals = np.where(np.isfinite(Z[-1]) & (res <= 1e-6), Z[-1] - actuator, np.nan)
        for a, b_, va, vb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]):
            if va == 0:  # e.g. θ = 0 with an ideal tank: straight fingers need no current
                return self.operating_point(a, p=p, **inputs)
            if va * vb < 0:
                th = brentq(gap, a, b_, xtol=1e-13, rtol=1e-13)
                return self.operating_point(th, p=p, **inputs)
        raise InputError(f"no steady state for {self.actuator} = {actuator:g} "
                         f"{'A' if self.actuator == 'i_cmd' else 'V'} with θ in "
                         f"[{np.degrees(lo):.0f}, {np.degrees(hi):.0f}] deg")


class _QuasiStaticPressure:
    """Helper for the incompressible rung: p_h from the quasi-static fingers, flow written later."""

    def __init__(self, fingers, obj_level, q_obj, F_d):
        self.fingers, self.obj_level, self.q_obj, self.F_d = fingers, obj_level, q_obj, F_d
        g = fingers.g
        th = fingers.theta[0]
        Fx, Fy, x, y, Jx, Jy = contact.tip_forces(obj_level, q_obj, g, th, fingers.w, F_d)
        wv = ca.DM(list(fingers.w))
        self.p = (g.mu_sf * sm.zeta_f(th, g) - (Fx * ca.mtimes(Jx, wv) + Fy * ca.mtimes(Jy, wv))
                  - finger.stop_spring(fingers.q, th, int(g.n))) / fingers.A1

    def finish(self, Q):
        """Write the fingers' continuity with the net pump flow Q [m³/s] into the high side."""
        self.fingers.finish(self.obj_level, self.q_obj, self.F_d, None, q_in=Q)
