"""What every command shares at the edge: output flags, the memory limit, quiet native logs, progress bars,
optional dependencies and the ``warnings`` list.

* :func:`add_force_flag` / :class:`~hydrogrip.dynamics.fileio.Outputs`: one rule for existing files.
* :func:`add_memory_flag`: ``--max-memory-gb`` (default 4 GB or HYDROGRIP_MAX_MEMORY_GB), checked by
  :func:`hydrogrip.dynamics.quantities.check_memory` before a run.
* :func:`native_log`: what native code (CasADi's C++ warnings, IPOPT, SUNDIALS) writes to file descriptor
  2 during a run is held back and summarised in one line per distinct message (with its count) —
  not streamed (a fixed-step integrator prints one ``NaN detected`` warning per failed step).
* :class:`Progress`: the one progress helper — a tqdm bar on a terminal, one-line stage updates on stderr
  otherwise, nothing with ``--quiet``.
* :func:`require`: an optional dependency that is missing is a one-line error naming the extra to install.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import re
import sys
import tempfile
import threading
import time
from collections import Counter

from hydrogrip.dynamics.errors import InputError, optional_import
from hydrogrip.dynamics.fileio import add_force_flag  # noqa: F401  (re-export for the commands)
from hydrogrip.dynamics.quantities import QUANTITIES, set_memory_limit_gb

__all__ = ["require", "add_alias", "deprecated_aliases", "default_out", "COMMAND_T0", "start_command_clock",
           "command_wall_s", "GROUP_COMPONENT", "refuse_unused", "add_memory_flag", "apply_memory_flag",
           "summarise_native", "native_log", "close_all_progress", "Progress", "progress", "ranges_markdown", "PER_COMMAND_FLAGS", "declaration", "number_flags", "flag_table"]


def require(module: str, feature: str):
    """Import ``module`` or raise a one-line InputError naming the extra that installs it."""
    return optional_import(module, feature)


# ---------------------------------------------------------------------------------------------
# Flag names: one convention (README "Flags"): a number's flag ends in its unit (--t-end-s, --dp-mpa,
# --theta-ref-deg; dimensionless numbers and gains in compound SI units have none), --plot FILE writes one
# figure, --plot-dir DIR several, --out names the data output (a file or a folder), every writer has
# --force. Old spellings stay as hidden aliases that warn (tests/test_flag_convention.py walks the parsers).
# ---------------------------------------------------------------------------------------------
class _DeprecatedAlias(argparse.Action):
    """A hidden old spelling of a flag: stores into the new flag's dest and prints one warning line."""

    def __init__(self, option_strings, dest, new_flag: str = "", store_const=None, **kw):
        self.new_flag = new_flag
        self._const = store_const
        if store_const is not None:
            kw["nargs"] = 0
        super().__init__(option_strings, dest, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: warning: {option_string} is deprecated, use {self.new_flag} (same meaning)",
              file=sys.stderr, flush=True)
        if self._const is not None:
            values = self._const
        if isinstance(getattr(namespace, self.dest, None), list) and not isinstance(values, list):
            getattr(namespace, self.dest).append(values)
            return
        setattr(namespace, self.dest, values)


def add_alias(parser, old: str, new: str):
    """Keep ``old`` as a hidden, warning alias of the flag ``new`` already added to ``parser`` (same type,
    same destination)."""
    act = next(a for a in parser._actions if new in a.option_strings)
    if act.nargs == 0:
        parser.add_argument(old, dest=act.dest, action=_DeprecatedAlias, new_flag=new, store_const=act.const,
                            help=argparse.SUPPRESS, default=argparse.SUPPRESS)
    else:
        parser.add_argument(old, dest=act.dest, action=_DeprecatedAlias, new_flag=new, type=act.type,
                            choices=act.choices, metavar=act.metavar, help=argparse.SUPPRESS,
                            default=argparse.SUPPRESS)
    return act


def deprecated_aliases(parser) -> dict:
    """``{old spelling: new flag}`` of a (sub-)parser."""
    return {s: a.new_flag for a in parser._actions if isinstance(a, _DeprecatedAlias) for s in a.option_strings}


#: the default output folder of a command that writes a folder: ``out/<command>``
def default_out(command: str) -> str:
    return os.path.join("out", command)


#: when the command started (``hydrogrip.cli.main`` sets it first thing): ``wall_s`` covers the whole command
COMMAND_T0 = [time.perf_counter()]


def start_command_clock():
    COMMAND_T0[0] = time.perf_counter()


def command_wall_s() -> float:
    """Seconds since the command started (parsing, set-up, the run, the files written so far)."""
    return time.perf_counter() - COMMAND_T0[0]


# ---------------------------------------------------------------------------------------------
# Requests a model would ignore: a parameter that only another level of its component reads
# ---------------------------------------------------------------------------------------------
#: parameter group → the component (a field of Fidelity) whose levels declare which of its fields they use
GROUP_COMPONENT = {"finger": "fingers", "sensor": "sensors", "ball": "object"}


def _component_uses(comp: str) -> dict:
    """``{level: fields used}`` of a component, from the component class's ``USES`` declaration (the ball's
    group: every field at ``object=body``, none at the other levels)."""
    from hydrogrip.dynamics import plant

    cls = plant._CLASSES.get(comp)
    if cls is None:
        return {}
    return {lvl: tuple(v) for lvl, v in getattr(cls, "USES", {}).items()}


def refuse_unused(levels: dict, name: str, where: str, component_flag: bool = True):
    """InputError (one line naming ``where``) when the parameter ``GROUP.NAME`` is read only at other levels
    of its component than the one in ``levels`` (``reservoir.p_tank`` at ``reservoir=membrane``,
    ``object.theta_c`` at ``object=body``, ``ball.*`` without the body): the request would change nothing.
    A field no level declares (a limit a report reads, a geometry constant) is not refused."""
    group, _, field = name.partition(".")
    comp = GROUP_COMPONENT.get(group, group)
    if comp not in levels:
        return
    level = levels[comp]
    if group == "ball":
        if level != "body":
            raise InputError(f"{where}: the ball's parameters are used by object=body only, this run has "
                             f"object={level} ({'add --component object=body, or ' if component_flag else ''}"
                             "drop it)")
        return
    uses = _component_uses(comp)
    if not uses or level not in uses:
        return
    if field in uses[level] or not any(field in v for v in uses.values()):
        return
    at = [lv for lv, v in uses.items() if field in v]
    fix = f"add --component {comp}={at[0]} or drop it" if component_flag else "this command runs that level; drop it"
    raise InputError(f"{where}: the {comp} at level '{level}' does not use {group}.{field} (used at "
                     f"{', '.join(f'{comp}={lv}' for lv in at)}); {fix}")


def add_memory_flag(parser):
    """``--max-memory-gb``: the limit a run's stored samples are checked against before it starts."""
    q = QUANTITIES["max_memory"]
    parser.add_argument("--max-memory-gb", type=q.argtype("--max-memory-gb"), default=None, metavar="GB",
                        help="refuse a run whose stored samples would need more memory than this [GB] "
                             f"(default 4, or HYDROGRIP_MAX_MEMORY_GB), valid range {q.range_text()} GB")


def apply_memory_flag(args):
    """Set the process's memory limit from ``--max-memory-gb`` (when the command has it)."""
    gb = getattr(args, "max_memory_gb", None)
    set_memory_limit_gb(gb)


# ---------------------------------------------------------------------------------------------
_NUM = re.compile(r"[-+]?\d[\d.eE+-]*")


def summarise_native(text: str, limit: int = 3) -> list[str]:
    """One line per distinct native message (numbers masked), most frequent first, with its count."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if not lines:
        return []
    keys = Counter()
    first = {}
    for ln in lines:
        k = _NUM.sub("#", ln)
        keys[k] += 1
        first.setdefault(k, ln)
    out = []
    for k, n in keys.most_common(limit):
        msg = first[k]
        msg = msg if len(msg) <= 160 else msg[:157] + "..."
        out.append(f"{n} × {msg}" if n > 1 else msg)
    if len(keys) > limit:
        rest = sum(n for k, n in keys.items()) - sum(n for _, n in keys.most_common(limit))
        out.append(f"… and {rest} more line(s) of {len(keys) - limit} other kind(s)")
    return out


class _HoldCasadi(io.TextIOBase):
    """The real stderr for Python's own lines (progress bars, log lines) with CasADi's messages taken out: in
    Python, CasADi writes its warnings through ``sys.stderr`` in pieces (``"CasADi - "``, the date, …, a
    piece ending in a newline), so a program that points ``sys.stderr`` at the real stderr inside
    :func:`native_log` would stream them. Those go to the held file with the native lines instead."""

    def __init__(self, real, held_fd: int):
        self._real, self._fd, self._in = real, held_fd, False

    def write(self, text):
        if not self._in and text.startswith("CasADi - "):
            self._in = True
        if self._in:
            os.write(self._fd, text.encode(errors="replace"))
            if "\n" in text:
                self._in = False
            return len(text)
        return self._real.write(text)

    def flush(self):
        self._real.flush()

    def isatty(self):
        return self._real.isatty()

    def fileno(self):
        return self._real.fileno()

    def close(self):
        self._real.close()


@contextlib.contextmanager
def native_log(label: str = "hydrogrip", show: bool = True):
    """Hold back what native code writes to file descriptor 2 inside the block; at the end print a
    summary (one line per distinct message with its count, prefixed ``label: native solver log:``) to
    the real stderr if ``show`` and the block succeeded (after an error the error line is the report). Yields ``(stream, held)``: a text stream to the real stderr (for
    progress bars; CasADi's messages written to it are held too, :class:`_HoldCasadi`) and a dict that receives ``held["lines"]`` (the summary) at the end."""
    held_info: dict = {"lines": []}
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, io.UnsupportedOperation, ValueError):
        yield None, held_info  # stderr is not a file (captured by a test): nothing to hold
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    held = tempfile.TemporaryFile()
    os.dup2(held.fileno(), fd)
    stream = _HoldCasadi(os.fdopen(os.dup(saved), "w", buffering=1), held.fileno())
    failed = True
    try:
        yield stream, held_info
        failed = False
    finally:
        sys.stderr.flush()
        os.dup2(saved, fd)
        os.close(saved)
        stream.close()
        held.seek(0)
        text = held.read().decode(errors="replace")
        held.close()
        held_info["lines"] = summarise_native(text)
        if show and not failed and held_info["lines"]:  # after an error, the error line is the report
            n = len([ln for ln in text.splitlines() if ln.strip()])
            print(f"{label}: native solver log: {n} line(s) held back; summary:", file=sys.stderr)
            for ln in held_info["lines"]:
                print(f"  {ln}", file=sys.stderr)
            sys.stderr.flush()


#: the Progress objects not closed yet: :func:`close_all_progress` ends them when a command ends, whatever way (a
#: refusal raised after a stage began would otherwise leave its ticker thread writing into the next command)
_LIVE: "weakref.WeakSet" = None  # set below, after the class


def close_all_progress():
    """Close every Progress still open (the CLI calls it when each command ends)."""
    for p in list(_LIVE):
        try:
            p.abandon()
        except Exception:  # noqa: BLE001 - closing is best effort
            pass


class Progress:
    """The progress of one command on stderr — the one helper every command uses.

    * on a terminal (and with tqdm, a base dependency): a tqdm bar per stage, ``hydrogrip demo: tuning
      12/37 points``;
    * otherwise (a log file, a pipe, a test): one line per stage and at most one line every ``interval``
      seconds inside a counted stage (``hydrogrip demo: tuning 12/37 points, 14.2 s``) — never the bar's
      carriage returns;
    * ``enabled=False`` (``--quiet``): nothing.

    Nothing is printed before the command has run ``delay`` seconds (a command that ends sooner says
    nothing); the first line then names the stage it is in. ``HYDROGRIP_PROGRESS=1`` forces the bar,
    ``HYDROGRIP_PROGRESS=lines`` the lines (both ignore ``delay``), ``HYDROGRIP_PROGRESS=0`` silences.

    Use: ``p = Progress("hydrogrip demo", quiet=args.quiet)``; ``p.stage("tuning", total=37,
    unit="points")``; ``p.update()`` per point (or ``p.callback`` as a ``(done, total)`` function);
    ``p.close()`` at the end (or ``with Progress(...) as p:``).
    """

    def __init__(self, label: str, enabled: bool = True, *, quiet: bool = False, stream=None,
                 delay: float = 2.0, interval: float = 3.0, mode: str | None = None):
        env = os.environ.get("HYDROGRIP_PROGRESS", "")
        self._lock = threading.Lock()
        self._bar = None
        self.label, self._stream = label, stream
        self.enabled = bool(enabled) and not quiet and env != "0"
        self.delay, self.interval = float(delay), float(interval)
        if env in ("1", "lines"):
            self.delay = 0.0
        if mode is None:
            mode = "bar" if env == "1" else "lines" if env == "lines" else None
        self._mode = mode
        self.t0 = time.perf_counter()
        self._stage, self._total, self._n, self._unit = "", None, 0, ""
        self._last = -math.inf
        self._said_stage = False
        self._ticker = None
        _LIVE.add(self)

    @property
    def stream(self):
        return self._stream

    @stream.setter
    def stream(self, value):
        """Point the output elsewhere (inside :func:`native_log` the real stderr is a duplicate that closes at
        the block's end): a bar drawn on the old stream is closed first; the stage goes on without a bar."""
        with self._lock:
            self._close_bar()
            self._stream = value

    # -- where and how -------------------------------------------------------------------------
    def _out(self):
        return self._stream or sys.stderr

    def mode(self) -> str:
        """``bar`` (a terminal with tqdm), ``lines`` or ``off``."""
        if not self.enabled:
            return "off"
        if self._mode is None:
            try:
                tty = self._out().isatty()
            except (AttributeError, ValueError, OSError):
                tty = False
            try:
                import tqdm  # noqa: F401
                have = True
            except ImportError:
                have = False
            self._mode = "bar" if tty and have else "lines"
        return self._mode

    def _elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def _line(self, text: str):
        try:
            print(f"{self.label}: {text}", file=self._out(), flush=True)
        except (OSError, ValueError):  # the stream closed under us: progress is not worth an error
            pass

    def _count_text(self) -> str:
        if self._total:
            return f" {self._n}/{self._total} {self._unit}".rstrip()
        return f" ({self._n} {self._unit})" if self._n and self._unit else ""

    # -- stages and counts ---------------------------------------------------------------------
    def stage(self, name: str, total: int | None = None, unit: str = ""):
        """Begin a stage (closing the one before); ``total`` counts its steps of ``unit``."""
        m = self.mode()
        if m == "off":
            return self
        self._start_ticker()
        with self._lock:
            self._close_bar()
            self._stage, self._total, self._n, self._unit = name, total, 0, unit
            self._said_stage = False
        if m == "bar":
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=f"{self.label}: {name}", file=self._out(), unit=unit or "it",
                             leave=False, dynamic_ncols=True, delay=max(0.0, self.delay - self._elapsed()))
        elif m == "lines" and self._elapsed() >= self.delay:
            self._say()
        return self

    def _start_ticker(self):
        """A daemon thread that keeps the output alive inside a long step that reports no count (one line
        every ``interval`` seconds in line mode, a refreshed bar on a terminal)."""
        if self._ticker is not None:
            return
        self._ticker = threading.Thread(target=self._tick, name="hydrogrip-progress", daemon=True)
        self._ticker.start()

    def _tick(self):
        while self.enabled:
            time.sleep(0.25)
            if not self.enabled or not self._stage:
                continue
            el = self._elapsed()
            if el < self.delay or el - self._last < self.interval:
                continue
            with self._lock:
                if not self.enabled:
                    return
                if self._bar is not None:
                    self._last = el
                    self._bar.refresh()
                elif self._mode == "lines":
                    self._say()

    def _say(self):
        self._last = self._elapsed()
        self._said_stage = True
        self._line(f"{self._stage}{self._count_text()}, {self._last:.1f} s")

    def update(self, n: int = 1, total: int | None = None):
        """``n`` more steps done in the current stage (``total`` replaces the count expected)."""
        m = self.mode()
        if m == "off":
            return
        if total is not None and total != self._total:
            self._total = total
            if self._bar is not None:
                self._bar.total = total
        with self._lock:
            self._n += n
            if self._bar is not None:
                self._bar.update(n)
            elif m == "lines":
                el = self._elapsed()
                if el >= self.delay and (not self._said_stage or el - self._last >= self.interval):
                    self._say()

    def callback(self, done: float, total: float):
        """``(done, total)`` callback form: sets the count (for loops that report their own progress)."""
        done, total = int(done), int(total)
        self.update(done - self._n, total=total)

    def set_postfix_str(self, text: str):
        """Old name of :meth:`stage` (a stage without a count)."""
        self.stage(text)

    def _close_bar(self):
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def close(self):
        """End the last stage; in line mode a last line says the total time (when anything was said)."""
        m = self.mode()
        with self._lock:
            self._close_bar()
            if m == "lines" and self._last > -math.inf:
                self._line(f"done, {self._elapsed():.1f} s")
            self.enabled = False

    def abandon(self):
        """Stop without a last line (the command ended by an error, which is its report)."""
        with self._lock:
            self._close_bar()
            self.enabled = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if exc[0] is None:
            self.close()
        else:
            self.abandon()
        return False


import weakref  # noqa: E402

_LIVE = weakref.WeakSet()


def progress(total, desc: str, enabled: bool = True, stream=None, unit: str = "it") -> Progress:
    """A :class:`Progress` of one counted stage (the older call form)."""
    p = Progress(desc if desc.startswith("hydrogrip") else f"hydrogrip {desc}", enabled, stream=stream)
    return p.stage("working", total=total, unit=unit)


# ---------------------------------------------------------------------------------------------
# Ranges once: every number flag of every command is typed by ``Quantity.argtype`` (or ``listtype``) of a
# declared quantity — :data:`~hydrogrip.dynamics.quantities.QUANTITIES` or a scene argument
# (:data:`hydrogrip.scenes.ARGS`) — and carries it (``action.type.quantity``). :func:`flag_table` walks every
# sub-command's parser; tests/test_ranges.py compares each flag's range with its declaration and
# docs/ranges.md prints the table.
# ---------------------------------------------------------------------------------------------
#: a flag spelled the same in several commands has one declaration, except these (each names its quantity per
#: command, and why the range differs); tests/test_ranges.py keeps this list exact
PER_COMMAND_FLAGS = {
    "--angle-deg": "static's is any bend of the static model (theta_grasp); tune's is the design point of the "
                   "linearisation, declared apart (theta_design)",
    "--pressure-mpa": "static's includes P = 0 (pressure); optimize's pressure of max-payload excludes it "
                      "(design_pressure)",
    "--rtol": "simulate's is the integrators' tolerance (rtol); calibrate's is that of CVODES with its "
              "sensitivities, declared apart (rtol_fit)",
    "--t-end-s": "montecarlo's is the horizon of each of its runs, declared apart (t_end_study)",
}


def declaration(key: str):
    """The declared :class:`~hydrogrip.dynamics.quantities.Quantity` of ``key``: a shared quantity, else a
    scene argument's. A key in both must be declared alike (tests/test_ranges.py checks)."""
    from hydrogrip import scenes

    scenes.names()  # the closed-loop scenes declare their arguments
    if key in QUANTITIES:
        return QUANTITIES[key]
    if key in scenes.ARGS:
        return scenes.ARGS[key].quantity
    raise KeyError(key)


def number_flags(parser):
    """``[(flag, action)]``: the visible options of one (sub-)parser that take a number (typed, no choices)."""
    out = []
    for a in parser._actions:
        if not a.option_strings or a.nargs == 0 or a.help is argparse.SUPPRESS or a.choices is not None:
            continue
        if a.type is None or a.type is str:
            continue
        out.append((max(a.option_strings, key=len), a))
    return out


def flag_table() -> list[tuple[str, str, object]]:
    """``[(command, flag, quantity)]`` of every number flag of every sub-command, from the parsers themselves
    (``quantity`` None for a flag typed without a declaration: tests/test_ranges.py refuses it)."""
    from hydrogrip.cli import build_parser

    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    rows = []
    for cmd, sp in sub.choices.items():
        for flag, a in number_flags(sp):
            rows.append((cmd, flag, getattr(a.type, "quantity", None)))
    return rows


def ranges_markdown() -> str:
    """``docs/ranges.md``: the declared quantities, scene arguments and units, generated from the one
    declaration (``python -m hydrogrip.cmdutil > docs/ranges.md``; a test keeps the file equal to it)."""
    from hydrogrip import scenes
    from hydrogrip.dynamics import units
    from hydrogrip.dynamics.quantities import DEFAULT_MEMORY_GB, FEM_CHECKED_PRESSURE, QUANTITIES

    scenes.names()  # the closed-loop scenes declare their arguments
    L = ["# Ranges and units of every checked number", "",
         "Generated from `dynamics/quantities.py` (quantities), `hydrogrip/scenes.py` and the closed-loop scenes "
         "(scene arguments) and `dynamics/units.py` (units) by `python -m hydrogrip.cmdutil > docs/ranges.md`; "
         "a test keeps this file equal to the declarations. The command line reads a value in the unit of the "
         "column *typed in*; the Python API takes SI. A value outside its range is refused with one line "
         "naming the flag or argument, the quantity, its unit and this range (exit 2; `InputError` in Python). "
         "Component parameters carry their range beside their field (`docs/model.md`, "
         "`hydrogrip simulate --help`).", "",
         "## Shared quantities", "",
         "| key | quantity | SI unit | typed in | valid range (SI) | valid range (typed) |",
         "|---|---|---|---|---|---|"]
    for k, q in QUANTITIES.items():
        L.append(f"| `{k}` | {q.description}{' (whole number)' if q.integer else ''} | {q.unit} | {q.shown} | "
                 f"{q.range_text(display=False)} | {q.range_text()} |")
    L += ["", "## Scene arguments (`hydrogrip simulate` flags; `--arg KEY=VALUE` in SI)", "",
          "| key | flag | quantity | SI unit | valid range (typed) | sets parameter |", "|---|---|---|---|---|---|"]
    for k, a in sorted(scenes.ARGS.items()):
        L.append(f"| `{k}` | `{a.flag}` | {a.description} | {a.unit} | {a.range_text()} | {a.param or ''} |")
    L += ["", "## Command-line flags", "",
          "Every number flag of every command, from the parsers: the quantity it is typed by (the key above) and "
          "its range as typed. A flag spelled the same in several commands has one declaration except "
          + ", ".join(f"`{f}`" for f in PER_COMMAND_FLAGS) + " (below).", "",
          "| command | flag | key | quantity | valid range (typed) |", "|---|---|---|---|---|"]
    for cmd, flag, qd in flag_table():
        L.append(f"| {cmd} | `{flag}` | `{qd.name}` | {qd.description} | {qd.range_text()} |")
    L += [""] + [f"- `{f}`: {why}." for f, why in PER_COMMAND_FLAGS.items()]
    L += ["", "## Limits of the validated domain and of the work", "",
          f"- Differential pressure above {FEM_CHECKED_PRESSURE / 1e6:g} MPa (the paper's FEM check): the result "
          "is computed and carries a warning (`warning:` line, JSON `\"warnings\"`).",
          "- A negative friction margin (the object slips) and a push outside the horizon: a warning likewise.",
          f"- Stored samples × values × 24 bytes above the memory limit ({DEFAULT_MEMORY_GB:g} GB; "
          "`--max-memory-gb`, `HYDROGRIP_MAX_MEMORY_GB`): refused before the run.",
          "", "## Units", "",
          "Every unit string (command line, these docs, CSV headers, the FMU's `UnitDefinitions`, `displayUnit` "
          "and the units of its derivatives) is read by one parser, `dynamics/units.py`: the project's notation "
          "(`m3/(s.Pa)`, `N.m.s/rad`, `Pa/m3`) handed to pint, whose definitions give the dimension and the "
          "factor (the radian is a base dimension, as in FMI). Any unit pint knows parses; the spellings used at "
          "the edges besides SI, with pint's factors (value in SI = factor × value):", "",
          "| unit | SI unit (base units) | factor |", "|---|---|---|"]
    for u in units.UNITS.values():
        L.append(f"| {u.name} | {u.si} | {u.factor:.10g} |")
    L += ["", "Display units (plots, CSV, the FMU's `displayUnit`): "
          + ", ".join(f"{si} → {d}" for si, d in units.DISPLAY.items()) + "."]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.stdout.write(ranges_markdown())
