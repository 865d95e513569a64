"""The ``hydrogrip`` command line.

Each sub-command lives in its own module ``hydrogrip.cmd_*`` with a ``register(subparsers)`` function.
Errors a user can fix (:class:`~hydrogrip.dynamics.errors.HydrogripError`) print one line and exit 2,
without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from hydrogrip import __version__
from hydrogrip.dynamics.errors import HydrogripError
from hydrogrip.cmdutil import close_all_progress

__all__ = ["COMMAND_MODULES", "build_parser", "normalise_argv", "current_flag_names", "main"]

#: command modules, in the order their commands appear in ``--help``
COMMAND_MODULES = ("cmd_static", "cmd_figures", "cmd_simulate", "cmd_control", "cmd_fmu", "cmd_ssp",
                   "cmd_montecarlo", "cmd_design", "cmd_system")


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


_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def _value_flags(parser) -> set:
    """Every option string (of the parser and its sub-commands) that takes a value."""
    out = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                stack.extend(a.choices.values())
            elif a.option_strings and a.nargs != 0:
                out.update(s for s in a.option_strings if s.startswith("--"))
    return out


def normalise_argv(argv, parser) -> list:
    """``--w -0.2,0,0.1,0.3,0.8`` → ``--w=-0.2,0,…``: a value that starts with a minus sign (a negative
    number or a list starting with one) after a flag that takes a value is that flag's value (argparse
    would read it as an unknown option)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    flags = _value_flags(parser)
    out = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in flags and i + 1 < len(argv) and _NEGATIVE.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def current_flag_names(message: str, parser, command: str) -> str:
    """A message with every deprecated flag spelling of ``command`` (``--t-end``) replaced by the current one
    (``--t-end-s``): a message written deeper down (a scene's advice) names the flag the user should type."""
    from hydrogrip.cmdutil import deprecated_aliases

    sub = next((a.choices.get(command) for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
    if sub is None:
        return message
    for old, new in deprecated_aliases(sub).items():
        message = re.sub(rf"(?<![\w-]){re.escape(old)}(?![\w-])", new, message)
    return message


def main(argv=None) -> int:
    from hydrogrip import cmdutil
    from hydrogrip.dynamics import fileio

    cmdutil.start_command_clock()  # wall_s of a command's JSON counts from here
    fileio.install_signal_cleanup()
    parser = build_parser()
    try:  # a bad command line (argparse: one line, exit 2) is a return code for in-process callers too
        args = parser.parse_args(normalise_argv(argv, parser))
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    try:
        try:
            rc = args.func(args)
        finally:
            fileio.remove_temporaries()
            close_all_progress()
    except BaseException as e:  # noqa: BLE001 - sorted below; anything else is re-raised
        sig = fileio.signalled()
        if sig:  # SIGTERM / Ctrl-C: whatever the exception became on its way out (CasADi may wrap it)
            print(f"hydrogrip {args.command}: stopped by signal {sig}; temporaries removed", file=sys.stderr)
            return 128 + sig
        if isinstance(e, HydrogripError):
            print(f"hydrogrip {args.command}: error: {current_flag_names(str(e), parser, args.command)}",
                  file=sys.stderr)
            return 2
        if isinstance(e, OSError):  # classified: read, write, network / time-out (fileio.os_error_text)
            print(f"hydrogrip {args.command}: error: {fileio.os_error_text(e)}", file=sys.stderr)
            return 2
        if isinstance(e, MemoryError):
            print(f"hydrogrip {args.command}: error: ran out of memory (lower the work asked for, or see "
                  "--max-memory-gb)", file=sys.stderr)
            return 2
        if isinstance(e, KeyboardInterrupt):
            print("hydrogrip: interrupted", file=sys.stderr)
            return 130
        raise
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
