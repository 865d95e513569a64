"""Assembly: components + connection sets → one symbolic model.

A :class:`System` names its components (instance name → :class:`~.components.interfaces.Component`
class) and the connections between their ports (``("pump.b", "oil.pump")``, like Modelica's ``connect``; a
connection may join any number of ports, ``("relief.high", "oil.pump", "release.high")``). Connections that
share a port join into one **connection set** (a node): on it the across variables (pressure, speed) are
equal and the through variables (flow, torque) sum to zero, as Modelica's connectors have them.

:func:`assemble` forms the sets and checks that every port is on one, that the ports of a set are of one kind
(so their variables and units match) and one size; it finds the **causality** of the components that offer
several (:meth:`~.components.interfaces.Component.causalities`: a pass-through that may read the pressure on
either side), so that on every set each across variable is defined by one port and each through variable by
all ports but at most one (which takes minus the sum of the others); then it builds every component on its
own :class:`~.components.interfaces.Context`, substitutes each port variable, drops the parameters that reach
no equation, and returns the collected model (:class:`Assembled`).

The order of the components sets only the order of the states, inputs and outputs in the vectors; the
equations do not depend on it (each component reads its ports' variables as symbols, resolved at the end).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from types import SimpleNamespace

import casadi as ca

from .components.interfaces import PORT_KINDS, Component, Context, ModelBuilder, Port, Variable

#: order of the parameter groups in the parameter vector (groups not listed follow in first-use order)
GROUP_ORDER = ("gripper", "object", "finger", "oil", "reservoir", "motor", "pump", "sensor")


class AssemblyError(RuntimeError):
    """The component list and the connection list do not make a model (the message says why).

    ``ends`` are the ``COMPONENT.PORT`` ends (or component names) the message is about, in order: a circuit
    file (:mod:`.circuit`) turns the first one it finds into a line number."""

    def __init__(self, message: str, ends: tuple = ()):
        super().__init__(message)
        self.ends = tuple(ends)


@dataclass(frozen=True)
class System:
    """Components (instance name → Component class), their levels and the connections between ports.

    Each connection is a tuple of two or more ``COMPONENT.PORT`` ends; connections sharing a port form one
    connection set. ``levels`` gives the level of components the :class:`~.plant.Fidelity` does not name (a
    new component); the fidelity's level wins for the ones it names.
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
    #: the connection sets (each a list of ``(component, port)`` ends), who defines each variable of each set
    #: (``{(set index, var): [ends]}``) and the causality chosen for components that offer several
    sets: list = field(default_factory=list)
    definer: dict = field(default_factory=dict)
    causality: dict = field(default_factory=dict)


def _split(end: str) -> tuple[str, str]:
    if end.count(".") != 1:
        raise AssemblyError(f"connection end '{end}' must be COMPONENT.PORT")
    return tuple(end.split("."))  # type: ignore[return-value]


def connection_sets(system: System, comps: dict, ports: dict) -> list[list[tuple[str, str]]]:
    """The connection sets of ``system``: ports joined by connections, directly or through other ports
    (Modelica's connection sets: ``connect(a, b)`` and ``connect(b, c)`` put a, b and c on one node). Each set
    is a list of ``(component, port)`` in the order its ends first appear; the ports of one set have one kind
    and one size (a port of size None takes the set's)."""
    parent: dict = {}

    def find(e):
        while parent[e] != e:
            parent[e] = parent[parent[e]]
            e = parent[e]
        return e

    order: list = []
    for conn in system.connections:
        conn = tuple(conn)
        if len(conn) < 2:
            raise AssemblyError(f"connection {conn}: a connection joins two or more ports", ends=conn)
        ends = [_split(e) for e in conn]
        for e, txt in zip(ends, conn):
            if e[0] not in comps:
                raise AssemblyError(f"connection ({', '.join(conn)}): no component '{e[0]}' "
                                    f"(components: {', '.join(comps)})", ends=(txt,))
            if e not in ports:
                raise AssemblyError(f"connection ({', '.join(conn)}): component '{e[0]}' (level "
                                    f"{comps[e[0]].level}) has no port '{e[1]}' "
                                    f"(ports: {', '.join(p for c, p in ports if c == e[0]) or 'none'})",
                                    ends=(txt,))
        if len(set(ends)) != len(ends):
            raise AssemblyError(f"connection ({', '.join(conn)}) names a port twice", ends=conn)
        for e in ends:
            if e not in parent:
                parent[e] = e
                order.append(e)
        for e in ends[1:]:
            ra, rb = find(ends[0]), find(e)
            if ra != rb:
                parent[rb] = ra
    groups: dict = {}
    for e in order:
        groups.setdefault(find(e), []).append(e)
    sets = list(groups.values())
    for s in sets:
        first = s[0]
        pa = ports[first]
        a_txt = ".".join(first)
        for e in s[1:]:
            pb, b_txt = ports[e], ".".join(e)
            if pa.kind != pb.kind:
                raise AssemblyError(f"cannot connect '{a_txt}' ({pa.signature()}) to '{b_txt}' ({pb.signature()}): "
                                    "their variables and units differ", ends=(a_txt, b_txt))
        sizes = {ports[e].size for e in s if ports[e].size is not None}
        if len(sizes) > 1:
            txt = ", ".join(f"'{'.'.join(e)}' ({ports[e].size} entries)" for e in s if ports[e].size is not None)
            raise AssemblyError(f"cannot connect {txt}: their sizes differ", ends=(a_txt,))
        if not sizes:
            raise AssemblyError(f"connection ({', '.join('.'.join(e) for e in s)}): no port of it fixes the "
                                "port size", ends=(a_txt,))
    return sets


def _problems(sets, ports, defined) -> tuple[list, int]:
    """Over-determined variables of the connection sets when the port variables in ``defined`` (a set of
    ``(component, port, var)``) are defined: ``[(set index, var, [defining ends])]``, and how many set variables
    are exactly determined (one definer of an across variable, all but one port of a through variable)."""
    bad, exact = [], 0
    for k, s in enumerate(sets):
        for var, (_, rule) in PORT_KINDS[ports[s[0]].kind].items():
            d = [e for e in s if e + (var,) in defined]
            if rule == "across":
                if len(d) > 1:
                    bad.append((k, var, d))
                exact += len(d) == 1
            else:
                if len(d) == len(s):
                    bad.append((k, var, d))
                exact += len(d) == len(s) - 1
    return bad, exact


def choose_causality(comps: dict, per_comp: dict, sets, ports) -> dict[str, str]:
    """The causality of each component that offers several (:meth:`Component.causalities`: a hose that reads
    the pressure on either side): every combination is tried on scratch builds, and the first (in the declared
    orders) under which no connection set has a variable defined twice, with the most variables exactly
    determined, is taken. Components with one causality are not tried (and the plant without such components
    is built exactly as before: one pass)."""
    multi = [n for n, c in comps.items() if len(c.causalities()) > 1]
    if not multi:
        return {}
    scratch = {}
    for name, comp in comps.items():
        for v in comp.causalities() if name in multi else comp.causalities()[:1]:
            comp.causality = v
            d: dict = {}
            comp.build(Context(ModelBuilder(), comp, per_comp[name], d))
            scratch[(name, v)] = set(d)
    fixed = set().union(*[scratch[(n, c.causalities()[0])] for n, c in comps.items() if n not in multi])
    best = None
    for combo in itertools.product(*[comps[n].causalities() for n in multi]):
        defined = fixed.union(*[scratch[(n, v)] for n, v in zip(multi, combo)])
        bad, exact = _problems(sets, ports, defined)
        if not bad and (best is None or exact > best[0]):
            best = (exact, combo)
    if best is None:
        # none fits: keep the first causalities, whose conflict orient() then names
        return {n: comps[n].causalities()[0] for n in multi}
    return dict(zip(multi, best[1]))


def orient(sets, ports, defs, causality=None):
    """Values of the port variables: across variables take their set's one definition, through variables sum to
    zero over the set (the one port that does not define it takes minus the sum of the others). Returns
    ``(value, definer)``: ``value[(component, port, var)]`` an expression, ``definer[(set index, var)]`` the ends
    that define it. A variable defined twice (across) or by every port (through) is an :class:`AssemblyError`."""
    value: dict = {}
    definer: dict = {}
    tried = ""
    if causality:
        tried = " (tried every causality of " + ", ".join(sorted(causality)) + ")"
    for k, s in enumerate(sets):
        kind = ports[s[0]].kind
        for var, (unit, rule) in PORT_KINDS[kind].items():
            keys = [e + (var,) for e in s]
            d = [key for key in keys if key in defs]
            definer[(k, var)] = [key[:2] for key in d]
            over = len(d) > 1 if rule == "across" else len(d) == len(s)
            if over:
                names = [".".join(key) for key in keys]
                if len(s) == 2:
                    msg = f"'{names[0]}' [{unit}] / '{names[1]}': both sides define it (one must read it)"
                else:
                    who = ", ".join(".".join(key) for key in d)
                    msg = (f"{who} [{unit}] on one node: {len(d)} ports define it ("
                           + ("one must, the others read it" if rule == "across" else
                              "all but one may; the last takes the balance") + ")")
                raise AssemblyError(msg + tried, ends=tuple(".".join(key[:2]) for key in d))
            if not d:
                # a variable nobody defines is an error only if somebody reads it (checked on resolving)
                continue
            if rule == "across":
                for key in keys:
                    value[key] = defs[d[0]]
            else:
                for key in d:
                    value[key] = defs[key]
                if len(d) == len(s) - 1:
                    rest = next(key for key in keys if key not in defs)
                    acc = defs[d[0]]
                    for key in d[1:]:
                        acc = acc + defs[key]
                    value[rest] = -acc
    return value, definer


def _check_loops(keys, vals, syms):
    """:class:`AssemblyError` naming the port variables of an algebraic loop among the definitions (a definition
    that reads, through others, itself: give one side of the loop a state)."""
    name_of = {s[i].name(): k for k, s in zip(keys, syms) for i in range(s.numel())}
    deps = {k: {name_of[s.name()] for s in ca.symvar(ca.SX(v)) if s.name() in name_of} for k, v in zip(keys, vals)}
    state: dict = {}
    for start in keys:
        if start in state:
            continue
        stack = [(start, iter(deps[start]))]
        path = [start]
        state[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                state[node] = 2
                stack.pop()
                path.pop()
                continue
            if state.get(nxt) == 1:
                loop = path[path.index(nxt):] + [nxt]
                text = " → ".join(".".join(k) for k in loop)
                raise AssemblyError(f"the connections form an algebraic loop: {text} (each depends on the next; "
                                    "give one side of the loop a state, e.g. a compliant volume)",
                                    ends=tuple(".".join(k[:2]) for k in loop))
            if nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, iter(deps[nxt])))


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

    # --- ports and connection sets --------------------------------------------------------------------
    ports: dict[tuple[str, str], Port] = {}
    for name, comp in comps.items():
        for pn, port in comp.ports().items():
            ports[(name, pn)] = port
    sets = connection_sets(system, comps, ports)
    set_of = {e: k for k, s in enumerate(sets) for e in s}
    loose = [f"{c}.{p}" for (c, p) in ports if (c, p) not in set_of]
    if loose:
        raise AssemblyError(f"port(s) not connected: {', '.join(loose)} (every port is connected)",
                            ends=tuple(loose))

    # --- one symbol per port variable ---------------------------------------------------------------
    port_syms: dict[tuple[str, str, str], ca.SX] = {}
    per_comp: dict[str, dict[str, SimpleNamespace]] = {n: {} for n in comps}
    for (c, p), port in ports.items():
        size = port.size if port.size is not None else next(
            ports[e].size for e in sets[set_of[(c, p)]] if ports[e].size is not None)
        ns = SimpleNamespace()
        for var in PORT_KINDS[port.kind]:
            s = ca.SX.sym(f"{c}.{p}.{var}", size)
            port_syms[(c, p, var)] = s
            setattr(ns, var, s)
        per_comp[c][p] = ns

    # --- causality: which side defines what, found here -----------------------------------------------
    causality = choose_causality(comps, per_comp, sets, ports)

    # --- build each component ---------------------------------------------------------------------------
    b = ModelBuilder()
    defs: dict = {}
    for name, comp in comps.items():
        comp.causality = causality.get(name, comp.causalities()[0])
        comp.build(Context(b, comp, per_comp[name], defs))

    # --- each connection set: across variables equal, through variables summing to zero -------------------
    value, definer = orient(sets, ports, defs, causality)
    syms = [port_syms[k] for k in value]
    vals = [value[k] for k in value]
    # resolve definitions that read other port variables (fixed point; a cycle is an algebraic loop, found first on
    # the dependency graph: substituting around a loop would grow the expressions without end)
    _check_loops(list(value), vals, syms)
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
                raise AssemblyError(f"port variable(s) {', '.join(names)} are read but no port of their connection "
                                    "set defines them", ends=tuple(n.rsplit(".", 1)[0] for n in names))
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
    b.rest_checks = [tuple(resolve(list(r[:3]))) + (r[3],) for r in b.rest_checks]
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
                     [b.params[k].meta for k in pnames], unused, sets, definer, causality)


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


__all__ = ["GROUP_ORDER", "AssemblyError", "System", "Assembled", "connection_sets", "choose_causality", "orient", "assemble", "Alone", "build_alone"]
