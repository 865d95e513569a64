"""Assembly: components + a connection list → one symbolic model.

A :class:`System` names its components (instance name → :class:`~.components.interfaces.Component`
class) and the connections between their ports (``("pump.b", "oil.pump")``, like Modelica's
``connect``). :func:`assemble` checks that every port is connected exactly once, that the two ends are
of the same kind (so their variables and units match) and that every port variable is defined by exactly
one side; then it builds every component on its own :class:`~.components.interfaces.Context`,
substitutes each port variable by the expression of the side that defines it, drops the parameters that
reach no equation, and returns the collected model (:class:`Assembled`).

The order of the components sets only the order of the states, inputs and outputs in the vectors; the
equations do not depend on it (each component reads its ports' variables as symbols, resolved at the end).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import casadi as ca

from .components.interfaces import PORT_KINDS, Component, Context, ModelBuilder, Port, Variable

#: order of the parameter groups in the parameter vector (groups not listed follow in first-use order)
GROUP_ORDER = ("gripper", "object", "finger", "oil", "reservoir", "motor", "pump", "sensor")


class AssemblyError(RuntimeError):
    """The component list and the connection list do not make a model (the message says why)."""


@dataclass(frozen=True)
class System:
    """Components (instance name → Component class), their levels and the connections between ports.

    ``levels`` gives the level of components the :class:`~.plant.Fidelity` does not name (a new
    component); the fidelity's level wins for the seven it names.
    """

    components: tuple[tuple[str, type], ...]
    connections: tuple[tuple[str, str], ...]
    levels: tuple[tuple[str, str], ...] = ()

    def extend(self, components=None, connections=(), remove=(), levels=None) -> "System":
        """A new system: components added (dict name → class, appended), connections in ``remove`` taken
        out and ``connections`` added, ``levels`` of the new components."""
        comps = list(self.components) + list((components or {}).items())
        rm = {tuple(c) for c in remove}
        missing = rm - set(self.connections)
        if missing:
            raise AssemblyError(f"cannot remove connection(s) {sorted(missing)}: not in the system")
        conns = [c for c in self.connections if tuple(c) not in rm] + [tuple(c) for c in connections]
        lv = dict(self.levels)
        lv.update(levels or {})
        return System(tuple(comps), tuple(conns), tuple(lv.items()))


@dataclass
class Assembled:
    """What :func:`assemble` returns: the builder with every expression free of port symbols."""

    builder: ModelBuilder
    components: dict[str, Component]
    param_names: list[str]
    param_syms: list
    param_values: list[float]
    param_meta: list[dict]
    unused_params: list[str]


def _split(end: str) -> tuple[str, str]:
    if end.count(".") != 1:
        raise AssemblyError(f"connection end '{end}' must be COMPONENT.PORT")
    return tuple(end.split("."))  # type: ignore[return-value]


def assemble(system: System, level_of, params) -> Assembled:
    """Build the model of ``system``. ``level_of(name)`` gives a component's level (or None)."""
    levels = dict(system.levels)
    comps: dict[str, Component] = {}
    for name, cls in system.components:
        if name in comps:
            raise AssemblyError(f"component name '{name}' used twice")
        lv = level_of(name) or levels.get(name)
        if lv is None:
            raise AssemblyError(f"no level given for component '{name}' (levels: {', '.join(cls.LEVELS)})")
        comps[name] = cls(name, lv, params)

    # --- ports and connections --------------------------------------------------------------------
    ports: dict[tuple[str, str], Port] = {}
    for name, comp in comps.items():
        for pn, port in comp.ports().items():
            ports[(name, pn)] = port
    partner: dict[tuple[str, str], tuple[str, str]] = {}
    for a_end, b_end in system.connections:
        a, b = _split(a_end), _split(b_end)
        for e, txt in ((a, a_end), (b, b_end)):
            if e[0] not in comps:
                raise AssemblyError(f"connection ({a_end}, {b_end}): no component '{e[0]}' "
                                    f"(components: {', '.join(comps)})")
            if e not in ports:
                raise AssemblyError(f"connection ({a_end}, {b_end}): component '{e[0]}' (level "
                                    f"{comps[e[0]].level}) has no port '{e[1]}' "
                                    f"(ports: {', '.join(p for c, p in ports if c == e[0]) or 'none'})")
            if e in partner:
                raise AssemblyError(f"port '{txt}' is connected more than once")
        pa, pb = ports[a], ports[b]
        if pa.kind != pb.kind:
            raise AssemblyError(f"cannot connect '{a_end}' ({pa.signature()}) to '{b_end}' ({pb.signature()}): "
                                "their variables and units differ")
        if pa.size is not None and pb.size is not None and pa.size != pb.size:
            raise AssemblyError(f"cannot connect '{a_end}' ({pa.size} entries) to '{b_end}' ({pb.size} entries)")
        if pa.size is None and pb.size is None:
            raise AssemblyError(f"connection ({a_end}, {b_end}): neither side fixes the port size")
        partner[a], partner[b] = b, a
    loose = [f"{c}.{p}" for (c, p) in ports if (c, p) not in partner]
    if loose:
        raise AssemblyError(f"port(s) not connected: {', '.join(loose)} (every port is connected exactly once)")

    # --- one symbol per port variable ---------------------------------------------------------------
    port_syms: dict[tuple[str, str, str], ca.SX] = {}
    per_comp: dict[str, dict[str, SimpleNamespace]] = {n: {} for n in comps}
    for (c, p), port in ports.items():
        size = port.size if port.size is not None else ports[partner[(c, p)]].size
        ns = SimpleNamespace()
        for var in PORT_KINDS[port.kind]:
            s = ca.SX.sym(f"{c}.{p}.{var}", size)
            port_syms[(c, p, var)] = s
            setattr(ns, var, s)
        per_comp[c][p] = ns

    # --- build each component ---------------------------------------------------------------------------
    b = ModelBuilder()
    defs: dict = {}
    for name, comp in comps.items():
        comp.build(Context(b, comp, per_comp[name], defs))

    # --- causality: each variable defined by exactly one side ---------------------------------------------
    value: dict[tuple[str, str, str], ca.SX] = {}
    done = set()
    for end, other in partner.items():
        if (end, other) in done:
            continue
        done.add((other, end))
        kind = ports[end].kind
        for var, (unit, rule) in PORT_KINDS[kind].items():
            ka, kb = end + (var,), other + (var,)
            da, db = defs.get(ka), defs.get(kb)
            where = f"'{end[0]}.{end[1]}.{var}' [{unit}] / '{other[0]}.{other[1]}.{var}'"
            if da is not None and db is not None:
                raise AssemblyError(f"{where}: both sides define it (one must read it)")
            if da is None and db is None:
                # a variable nobody defines is an error only if somebody reads it (checked below)
                continue
            src, dst, d = (ka, kb, da) if da is not None else (kb, ka, db)
            value[src] = d
            value[dst] = -d if rule == "through" else d
    syms = [port_syms[k] for k in value]
    vals = [value[k] for k in value]
    # resolve definitions that read other port variables (fixed point; a cycle is an algebraic loop)
    all_defined = ca.vertcat(*syms)
    for _ in range(len(vals) + 1):
        if not any(ca.depends_on(v, all_defined) for v in vals if v.numel()):
            break
        vals = ca.substitute(vals, syms, vals)
    else:
        raise AssemblyError("the connections form an algebraic loop (a port variable depends on itself)")
    undefined = [k for k in port_syms if k not in value]

    def resolve(exprs):
        exprs = [ca.SX(e) for e in exprs]
        if not exprs:
            return exprs
        out = ca.substitute(exprs, syms, vals)
        for e in out:
            if e.numel() and undefined and ca.depends_on(e, ca.vertcat(*[port_syms[k] for k in undefined])):
                names = [f"{c}.{p}.{v}" for (c, p, v) in undefined
                         if ca.depends_on(e, port_syms[(c, p, v)])]
                raise AssemblyError(f"port variable(s) {', '.join(names)} are read but neither side defines them")
        return out

    missing = [v.name for v in b.states if v.name not in b.xdot]
    if missing:
        raise AssemblyError(f"no derivative for states {missing}")
    names = [v.name for v in b.states]
    b.xdot = dict(zip(names, resolve([b.xdot[n] for n in names])))
    b.y = resolve(b.y)
    for k in b.energy:
        b.energy[k] = resolve(b.energy[k])
    gk = list(b.guesses)
    b.guesses = dict(zip(gk, resolve([b.guesses[k] for k in gk])))
    for k, role in list(b.steady.items()):
        if isinstance(role, tuple):
            b.steady[k] = (role[0], resolve([role[1]])[0]) + tuple(role[2:])
    for q, d in b.conserved.items():
        d["held"] = resolve(d["held"])
        d["reference"] = resolve(d["reference"])
        total = d["held"][0]
        for h in d["held"][1:]:
            total = total + h
        d["total"] = total
        ref = d["reference"][0]
        for r in d["reference"][1:]:
            ref = ref + r
        d["reference_total"] = ref
        b._check_new(f"{q}.total")
        b.outputs.append(Variable(f"{q}.total", d["unit"], d["description"]))
        b.y.append(total)

    # --- parameters: only those that reach an equation ------------------------------------------------------
    used_exprs = list(b.xdot.values()) + list(b.y) + [e for v in b.energy.values() for e in v] \
        + list(b.guesses.values()) + [r[1] for r in b.steady.values() if isinstance(r, tuple)] \
        + [d["reference_total"] for d in b.conserved.values()]
    used = {s.name() for e in used_exprs for s in ca.symvar(ca.SX(e))}
    # a declared parameter can still reach no equation when another component zeroes its term (no
    # object: no tip forces, so the tip geometry drops out): it is not a parameter of this model
    unused = [k for k in b.params if k not in used]
    for k in unused:
        del b.params[k]
    order = {g: i for i, g in enumerate(GROUP_ORDER)}
    first = {k: i for i, k in enumerate(b.params)}

    def key(name):
        g, f = name.split(".", 1)
        ps = params.sets().get(g)
        field_pos = ps.names().index(f) if ps is not None and f in ps.names() else 0
        return (order.get(g, len(order)), min(first[k] for k in b.params if k.split(".")[0] == g), field_pos)

    pnames = sorted(b.params, key=key)
    if b.actuator_limit is not None and b.actuator_limit not in b.params:
        b.actuator_limit = None
    return Assembled(b, comps, pnames, [b.params[k].sym for k in pnames], [b.params[k].value for k in pnames],
                     [b.params[k].meta for k in pnames], unused)


@dataclass
class Alone:
    """One component built with free symbols on its ports (:func:`build_alone`): for testing a component
    by itself. ``ports[port].var`` are the port symbols, ``defined[(port, var)]`` what the component
    defines, ``p``/``p_values`` its parameters."""

    builder: ModelBuilder
    ports: dict
    defined: dict
    p: list
    p_values: list

    def evaluate(self, syms, exprs, values):
        """Evaluate expressions of ``syms`` (and the parameters, at their values) at ``values``."""
        import numpy as np

        f = ca.Function("f", [ca.vertcat(*syms), ca.vertcat(*self.p)], [ca.vertcat(*exprs)])
        return np.asarray(f(values, self.p_values)).ravel()

    def xdot(self):
        return [self.builder.xdot[v.name] for v in self.builder.states]


def build_alone(cls: type, level: str, params, name: str | None = None, sizes: dict | None = None) -> Alone:
    """Build component ``cls`` at ``level`` with a free symbol for every port variable (``sizes`` gives
    the size of ports declared with ``size=None``)."""
    comp = cls(name or cls.__name__.lower(), level, params)
    b = ModelBuilder()
    per: dict = {}
    for pn, port in comp.ports().items():
        size = port.size if port.size is not None else (sizes or {}).get(pn, 1)
        per[pn] = SimpleNamespace(**{v: ca.SX.sym(f"{pn}.{v}", size) for v in PORT_KINDS[port.kind]})
    defs: dict = {}
    comp.build(Context(b, comp, per, defs))
    return Alone(b, per, {(p, v): e for (_, p, v), e in defs.items()},
                 [q.sym for q in b.params.values()], [q.value for q in b.params.values()])
