"""The ``hydrogrip`` command line.

Each sub-command lives in its own module ``hydrogrip.cmd_*`` with a ``register(subparsers)`` function.
Errors a user can fix (:class:`~hydrogrip.dynamics.errors.HydrogripError`) print one line and exit 2,
without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from hydrogrip import __version__
from hydrogrip.dynamics.errors import HydrogripError

#: command modules, in the order their commands appear in ``--help``
COMMAND_MODULES = ("cmd_static", "cmd_figures", "cmd_simulate", "cmd_control", "cmd_fmu", "cmd_design")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's own convention)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hydrogrip",
                     description="Simulator of a hydraulically-driven soft robotic gripper "
                                 "(Yamamoto et al., Advanced Robotics 2026).")
    parser.add_argument("--version", action="version", version=f"hydrogrip {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(f"hydrogrip.{name}")
        except ModuleNotFoundError as e:
            if e.name == f"hydrogrip.{name}":
                continue  # command not built yet
            raise
        mod.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
    except HydrogripError as e:
        print(f"hydrogrip {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hydrogrip: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
