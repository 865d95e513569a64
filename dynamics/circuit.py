"""A circuit file: your own system of components and connections, in TOML (read with :mod:`tomllib`).

::

    name = "check valve, accumulator and hose"
    connections = [                                  # before the first [table]: TOML's top-level keys
      ["motor.flange", "pump.shaft"],
      ["relief.high", "oil.pump", "release.high"],   # one node, any number of ports
    ]

    [components.fingers]
    type = "fingers"                 # TYPE or TYPE:LEVEL; without a level the fidelity rung's
    [components.hose]
    type = "hose:laminar"
    R_h = "4e10 Pa.s/m3"             # a parameter of the component's own group, with its unit
    "gripper.n" = 3                  # or any group's, as GROUP.NAME

    [parameters]                     # parameters of any group (as --set takes them)
    "oil.beta" = "1.2 GPa"

The instances of the gripper's own types (:data:`GRIPPER_TYPES`: fingers, oil, …) are named as their type (the
fidelity rung names its levels so); the other types take any name (``hose``, ``acc2``). A component class of your
own is named by its import path, ``type = "mypackage.valves.Orifice:linear"``: one file, no registration. Components are built in
the file's order (the order of the state vector). Every error names the file and line, in one line.
"""

from __future__ import annotations

import pathlib
import re
import tomllib
from dataclasses import dataclass, field

from .assembly import AssemblyError, System
from .components import (accumulator, check_valve, contact, dc_motor, finger, hose, motor_thermal, oil_volume, pump,
                         release_valve, relief_valve, reservoir, sensors)
from .errors import HydrogripError, InputError

#: component types a circuit file may name: type → (class, its parameter group)
TYPES: dict[str, tuple[type, str]] = {
    "motor": (dc_motor.Motor, "motor"),
    "pump": (pump.Pump, "pump"),
    "oil": (oil_volume.HighSideOil, "oil"),
    "reservoir": (reservoir.Reservoir, "reservoir"),
    "fingers": (finger.Fingers, "finger"),
    "object": (contact.GraspedObject, "object"),
    "sensors": (sensors.Sensors, "sensor"),
    "relief": (relief_valve.ReliefValve, "relief"),
    "thermal": (motor_thermal.MotorThermal, "thermal"),
    "hose": (hose.Hose, "hose"),
    "accumulator": (accumulator.Accumulator, "accumulator"),
    "check_valve": (check_valve.CheckValve, "check"),
    "release_valve": (release_valve.ReleaseValve, "release"),
}
#: the gripper's own types: their levels are the fidelity's fields, so an instance is named as its type
GRIPPER_TYPES = ("motor", "pump", "oil", "reservoir", "fingers", "object", "sensors", "relief", "thermal")
TOP_KEYS = ("name", "description", "connections", "components", "parameters")


class CircuitError(InputError):
    """A circuit file that does not make a model: ``FILE:LINE: what``."""


@dataclass
class Circuit:
    """A circuit file read: its components (name → type, pinned level or None, parameters), connections and
    parameter overrides, with the line of each for the messages."""

    path: str
    name: str
    description: str
    components: dict                       # name -> {"type", "level", "params": {GROUP.NAME: raw}}
    connections: list                      # [tuple of ends]
    parameters: dict                       # GROUP.NAME -> raw value (units allowed)
    text: str = ""
    lines: dict = field(default_factory=dict)

    # --- where things are in the file -------------------------------------------------------------------
    def line_of(self, *what) -> int:
        """The line of the first of ``what`` found: ``"comp.port"`` (in the connections), a component name, or a
        key ``("param", GROUP.NAME)``; else the connections' line."""
        for w in what:
            if w in self.lines:
                return self.lines[w]
            if isinstance(w, str) and "." in w and w.split(".")[0] in self.lines:
                return self.lines[w.split(".")[0]]
        return self.lines.get("connections", 1)

    def error(self, message: str, *what) -> CircuitError:
        return CircuitError(f"{self.path}:{self.line_of(*what)}: {message}")

    # --- the model ---------------------------------------------------------------------------------------
    @property
    def pinned(self) -> dict[str, str]:
        """Levels the file gives for the gripper's own types (``type = "fingers:lumped"``)."""
        return {n: c["level"] for n, c in self.components.items() if c["type"] in GRIPPER_TYPES and c["level"]}

    def fidelity(self, rung: str | None = "standard", overrides=None, scene=None):
        """The :class:`~.plant.Fidelity`: the rung's levels, the file's pinned levels over them, ``overrides``
        (``--component``) over those; with a ``scene``, its requirements as :func:`hydrogrip.scenes.fidelity_for`."""
        from .plant import Fidelity

        from .plant import PRESETS

        levels = dict(self.pinned)
        levels.update(overrides or {})
        rung_levels = PRESETS.get(rung or "standard", {})
        # dynamic fingers pinned at a rung of incompressible oil: the oil goes compressible (as a scene's needs do)
        if "oil" not in levels and levels.get("fingers", rung_levels.get("fingers")) != "quasi-static" \
                and rung_levels.get("oil") == "incompressible":
            levels["oil"] = "constant-bulk"
        try:
            if scene is not None:
                from hydrogrip import scenes

                return scenes.fidelity_for(scene, rung, levels)
            return Fidelity.named(rung or "standard", levels)
        except HydrogripError as e:
            who = next((n for n in levels if n in str(e)), None)
            raise self.error(str(e), *((who,) if who else ())) from None

    def system(self) -> System:
        comps = tuple((n, TYPES[c["type"]][0]) for n, c in self.components.items())
        levels = []
        for n, c in self.components.items():
            if c["type"] in GRIPPER_TYPES:
                continue
            cls = TYPES[c["type"]][0]
            lv = c["level"] or (cls.LEVELS[0] if len(cls.LEVELS) == 1 else None)
            if lv is None:
                raise self.error(f"component '{n}': give its level, type = \"{c['type']}:LEVEL\" "
                                 f"(levels: {', '.join(cls.LEVELS)})", n)
            levels.append((n, lv))
        return System(comps, tuple(tuple(c) for c in self.connections), tuple(levels))

    def params(self, base=None):
        """:class:`~.plant.PlantParams`: ``base`` (default: the paper's set; a command's ``--params``), every
        added component's own group with its defaults, then the file's parameters."""
        from .parameters import ParameterError
        from .plant import PlantParams

        p = base if base is not None else PlantParams.named("paper")
        for n, c in self.components.items():
            cls, group = TYPES[c["type"]]
            for g, ps in cls.PARAMS.items():
                if g not in p.sets():
                    p = p.with_group(g, ps())
        for key, (raw, where) in self._assignments().items():
            try:
                p = p.with_overrides({key: raw})
            except ParameterError as e:
                raise self.error(str(e), where) from None
        return p

    def _assignments(self) -> dict:
        out = {}
        for n, c in self.components.items():
            for key, raw in c["params"].items():
                out[key] = (raw, ("param", n, c["keys"][key]))
        for key, raw in self.parameters.items():
            out[key] = (raw, ("param", "", key))
        return out

    def model(self, fidelity=None, params=None):
        """The :class:`~.plant.PlantModel` of this circuit (``params`` as :meth:`params` gives by default)."""
        from .plant import PlantModel

        fid = fidelity if fidelity is not None else self.fidelity()
        system = self.system()
        params = params if params is not None else self.params()
        try:
            return PlantModel(fid, params, system=system)
        except AssemblyError as e:
            raise self.error(str(e), *e.ends) from None
        except HydrogripError as e:
            raise self.error(str(e)) from None


def _key_lines(text: str) -> dict:
    """Lines of the component tables, their keys, the parameters and the connection ends."""
    lines: dict = {}
    table = None
    in_conn = False
    for i, raw in enumerate(text.splitlines(), start=1):
        s = raw.split("#", 1)[0].strip() if not raw.strip().startswith('"') else raw.strip()
        m = re.match(r"^\[\s*components\.\"?([\w\-]+)\"?\s*\]$", s)
        if m:
            table = m.group(1)
            lines.setdefault(table, i)
            in_conn = False
            continue
        if re.match(r"^\[.*\]$", s) and not s.startswith("[\""):
            table = s.strip("[] ")
            lines.setdefault(table, i)
            in_conn = False
            continue
        km = re.match(r'^"?([\w.\-]+)"?\s*=', s)
        if km and table is None and km.group(1) == "connections":
            lines["connections"] = i
            in_conn = True
        elif km and table == "components":           # inline tables: name = { type = ... }
            lines.setdefault(km.group(1), i)
        elif km and table is not None:
            owner = "" if table == "parameters" else table
            lines.setdefault(("param", owner, km.group(1)), i)
        elif km and table is None:
            lines.setdefault(km.group(1), i)
        if in_conn:
            for end in re.findall(r'"([^"]+)"', raw.split("#", 1)[0]):
                lines.setdefault(end, i)
            if "]" in raw and raw.count("]") > raw.count("["):
                in_conn = False
    return lines


def load(path) -> Circuit:
    """Read and check a circuit file (every problem: :class:`CircuitError`, ``FILE:LINE: what``)."""
    path = str(path)
    p = pathlib.Path(path)
    if not p.is_file():
        raise CircuitError(f"{path}: no such circuit file")
    text = p.read_text(encoding="utf-8")
    return parse(text, path)


def _import_class(dotted: str, c: Circuit, where):
    """The :class:`~.components.interfaces.Component` subclass ``package.module.Class`` (importable from the
    Python path, e.g. a file beside your circuit with ``PYTHONPATH=.``)."""
    import importlib

    from .components.interfaces import Component

    mod, _, cname = dotted.rpartition(".")
    try:
        cls = getattr(importlib.import_module(mod), cname)
    except (ImportError, AttributeError) as e:
        raise c.error(f"type '{dotted}': cannot import it ({e})", where) from None
    if not (isinstance(cls, type) and issubclass(cls, Component)):
        raise c.error(f"type '{dotted}' is not a Component class", where)
    return cls


def parse(text: str, path: str = "<circuit>") -> Circuit:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise CircuitError(f"{path}:{m.group(1) if m else 1}: not valid TOML: {e}") from None
    lines = _key_lines(text)
    c = Circuit(path, str(data.get("name", pathlib.Path(path).stem)), str(data.get("description", "")), {}, [], {},
                text, lines)
    for k in data:
        if k not in TOP_KEYS:
            raise c.error(f"unknown key '{k}' (a circuit file has: {', '.join(TOP_KEYS)}; top-level keys go before "
                          "the first [table])", k)
    comps = data.get("components")
    if not isinstance(comps, dict) or not comps:
        raise c.error("no [components.NAME] tables: a circuit needs its components", "components")
    for name, spec in comps.items():
        if not isinstance(spec, dict) or "type" not in spec:
            raise c.error(f"component '{name}': give its type, type = \"TYPE\" or \"TYPE:LEVEL\" "
                          f"(types: {', '.join(TYPES)})", name)
        t = str(spec["type"])
        typ, _, level = t.partition(":")
        where = ("param", name, "type")
        if "." in typ and typ not in TYPES:        # a component class of your own: "package.module.Class"
            cls = _import_class(typ, c, where)
            TYPES[typ] = (cls, next(iter(cls.PARAMS), typ.rsplit(".", 1)[1].lower()))
        if typ not in TYPES:
            raise c.error(f"component '{name}': unknown type '{typ}' (types: {', '.join(TYPES)}, or a class of "
                          "your own as \"package.module.Class\")", where, name)
        cls, group = TYPES[typ]
        if level and level not in cls.LEVELS:
            raise c.error(f"component '{name}': unknown level '{level}' of type {typ} (levels: {', '.join(cls.LEVELS)})",
                          where, name)
        if typ in GRIPPER_TYPES and name != typ:
            raise c.error(f"component '{name}' of type {typ}: the gripper's own types are named as their type "
                          f"(the fidelity rung names their levels so): call it '{typ}'", name)
        if name in c.components:
            raise c.error(f"component name '{name}' used twice", name)
        params, keys = {}, {}
        for k, v in spec.items():
            if k == "type":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float, str)):
                raise c.error(f"component '{name}': parameter '{k}' must be a number (SI) or a string with its unit",
                              ("param", name, k))
            conv = k if "." in k else f"{group}.{k}"
            params[conv] = str(v)
            keys[conv] = k
        c.components[name] = {"type": typ, "level": level or None, "params": params, "keys": keys}
    conns = data.get("connections")
    if not isinstance(conns, list) or not conns:
        raise c.error("no connections: give connections = [[\"A.PORT\", \"B.PORT\", ...], ...] before the first "
                      "[table]", "connections")
    for k, conn in enumerate(conns):
        if not isinstance(conn, list) or len(conn) < 2 or not all(isinstance(e, str) for e in conn):
            raise c.error(f"connection {k + 1}: a list of two or more \"COMPONENT.PORT\" strings, got {conn!r}",
                          *(conn if isinstance(conn, list) else ()))
        c.connections.append(tuple(conn))
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise c.error("[parameters] must be a table of \"GROUP.NAME\" = value", "parameters")
    for k, v in params.items():
        if isinstance(v, dict):
            raise c.error(f"[parameters]: write \"{k}.NAME\" = value with the key quoted (TOML reads {k}.NAME "
                          "unquoted as a table)", ("param", "", k))
        c.parameters[k] = str(v)
    return c


def connection_table(model, circuit: Circuit | None = None) -> str:
    """The connection sets of an assembled model, one per line: number, kind, ports, and which port defines each
    variable (like python-control's ``connection_table()``; through variables: the port left out takes the
    balance, minus the sum of the others). With the ``circuit``, the file's line of each set."""
    from .components.interfaces import PORT_KINDS

    comp = model.components
    rows = [("component", "type:level", "causality", "line")]
    for n, c in comp.items():
        typ = next((t for t, (cls, _) in TYPES.items() if isinstance(c, cls)), type(c).__name__)
        rows.append((n, f"{typ}:{c.level}", model.causality.get(n, ""),
                     str(circuit.line_of(n)) if circuit else ""))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    out = ["  ".join(r[i].ljust(w[i]) for i in range(4)).rstrip() for r in rows]
    out.append("")
    rows = [("#", "kind", "ports", "defined by", "line")]
    for k, s in enumerate(model.connection_sets):
        kind = model.components[s[0][0]].ports()[s[0][1]].kind
        parts = []
        for var, (_, rule) in PORT_KINDS[kind].items():
            d = model.set_definers.get((k, var), [])
            if not d:
                continue
            who = ", ".join(".".join(e) for e in d)
            if rule == "through" and len(d) == len(s) - 1:
                rest = next(e for e in s if e not in d)
                who += f" (balance: {'.'.join(rest)})"
            parts.append(f"{var}: {who}")
        ends = [".".join(e) for e in s]
        rows.append((str(k + 1), kind, ", ".join(ends), "; ".join(parts),
                     str(circuit.line_of(*ends)) if circuit else ""))
    w = [max(len(r[i]) for r in rows) for i in range(5)]
    out += ["  ".join(r[i].ljust(w[i]) for i in range(5)).rstrip() for r in rows]
    return "\n".join(out)


def from_gripper_text() -> str:
    """The built-in plant (:data:`~.plant.GRIPPER`) written as a circuit file (its components in order, levels
    from the rung)."""
    from .plant import GRIPPER

    out = ['name = "the paper\'s gripper"', "connections = ["]
    out += [f"  [{', '.join(repr(e).replace(chr(39), chr(34)) for e in c)}]," for c in GRIPPER.connections]
    out.append("]")
    for n, cls in GRIPPER.components:
        typ = next(t for t, (k, _) in TYPES.items() if k is cls)
        out += ["", f"[components.{n}]", f'type = "{typ}"']
    return "\n".join(out) + "\n"


__all__ = ["Circuit", "CircuitError", "TYPES", "GRIPPER_TYPES", "load", "parse", "connection_table", "TOP_KEYS", "from_gripper_text"]
