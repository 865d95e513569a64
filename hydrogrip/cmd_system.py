"""``hydrogrip system show FILE``: a circuit file's components and connection sets, assembled.

Prints each component (type:level, the causality the assembly chose where it had a choice, the file's line) and
each connection set (one node: its kind, its ports, which port defines each variable — for a through variable
the port left out takes the balance — and the file's line), like python-control's ``connection_table()``; then
the model's size and the rest choices of states the rest does not fix. Any problem: one line naming the file
and line, exit 2.
"""

from __future__ import annotations

import json

from hydrogrip.dynamics.parameters import parse_assignments


def register(subparsers) -> None:
    from hydrogrip.dynamics.plant import PRESETS

    p = subparsers.add_parser("system", help="a circuit file (TOML): show its components and connection sets",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("--quiet", action="store_true", help="no progress on stderr (system show prints none)")
    sub = p.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    s = sub.add_parser("show", help="print the connection table of a circuit file, assembled")
    s.add_argument("file", metavar="FILE.toml")
    s.add_argument("--fidelity", default="standard", choices=list(PRESETS),
                   help="fidelity rung for the components whose level the file does not pin (default standard)")
    s.add_argument("--component", action="append", default=[], metavar="COMP=LEVEL",
                   help="override a gripper component's level (repeatable)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr (it prints none: assembling takes ~1 s)")
    s.set_defaults(func=show_handler)


def show_handler(args) -> int:
    from hydrogrip.dynamics import circuit

    c = circuit.load(args.file)
    over = parse_assignments(args.component, "--component")
    over.setdefault("object", "weight-contact")
    model = c.model(c.fidelity(args.fidelity, over))
    if args.json:
        print(json.dumps({
            "file": args.file, "name": c.name,
            "components": {n: {"type:level": f"{c.components[n]['type']}:{m.level}",
                               "causality": model.causality.get(n, ""), "line": c.line_of(n)}
                           for n, m in model.components.items()},
            "connection_sets": [{"ports": [".".join(e) for e in s],
                                 "defined_by": {v: [".".join(e) for e in d] for (k, v), d in model.set_definers.items()
                                                if k == i and d},
                                 "line": c.line_of(*[".".join(e) for e in s])}
                                for i, s in enumerate(model.connection_sets)],
            "states": model.state_names, "inputs": model.input_names, "n_parameters": len(model.param_names),
            "rest_choices": model.rest_choices}))
        return 0
    print(f"{args.file}: {c.name} — {len(model.components)} components, {len(model.connection_sets)} connection "
          f"sets at {args.fidelity} ({', '.join(f'{k}={v}' for k, v in model.fidelity.as_dict().items())})")
    print()
    print(circuit.connection_table(model, c))
    print()
    print(f"states ({model.n_states}): {', '.join(model.state_names)}")
    print(f"inputs ({len(model.inputs)}): {', '.join(model.input_names)}; parameters: {len(model.param_names)}")
    for k, v in model.rest_choices.items():
        print(f"rest choice of {k}: {v}")
    return 0


__all__ = ["register", "show_handler"]
