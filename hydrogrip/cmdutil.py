"""What every command shares at the edge: output flags, the memory limit, quiet native logs, progress bars,
optional dependencies and the ``warnings`` list.

* :func:`add_force_flag` / :class:`~hydrogrip.dynamics.fileio.Outputs`: one rule for existing files.
* :func:`add_memory_flag`: ``--max-memory-gb`` (default 4 GB or HYDROGRIP_MAX_MEMORY_GB), checked by
  :func:`hydrogrip.dynamics.quantities.check_memory` before a run.
* :func:`native_log`: what native code (CasADi's C++ warnings, IPOPT, SUNDIALS) writes to file descriptor
  2 during a run is held back and summarised in one line per distinct message (with its count) —
  not streamed (a fixed-step integrator prints one ``NaN detected`` warning per failed step).
* :func:`progress`: a tqdm bar on stderr where there is a count (or nothing with ``--quiet``).
* :func:`require`: an optional dependency that is missing is a one-line error naming the extra to install.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import sys
import tempfile
from collections import Counter

from hydrogrip.dynamics.errors import optional_import
from hydrogrip.dynamics.fileio import add_force_flag  # noqa: F401  (re-export for the commands)
from hydrogrip.dynamics.quantities import QUANTITIES, set_memory_limit_gb

def require(module: str, feature: str):
    """Import ``module`` or raise a one-line InputError naming the extra that installs it."""
    return optional_import(module, feature)


def add_memory_flag(parser):
    """``--max-memory-gb``: the limit a run's stored samples are checked against before it starts."""
    q = QUANTITIES["max_memory"]
    parser.add_argument("--max-memory-gb", type=q.argtype("--max-memory-gb"), default=None, metavar="GB",
                        help="refuse a run whose stored samples would need more memory than this [GB] "
                             f"(default 4, or HYDROGRIP_MAX_MEMORY_GB), valid range {q.range_text()[:-2]}")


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


class _NoBar:
    def update(self, n=1):
        pass

    def set_postfix_str(self, s):
        pass

    def close(self):
        pass


def progress(total, desc: str, enabled: bool = True, stream=None, unit: str = "it"):
    """A tqdm progress bar on stderr (a no-op without tqdm, with ``enabled=False``, or not on a terminal
    unless HYDROGRIP_PROGRESS=1)."""
    if not enabled:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    out = stream or sys.stderr
    return tqdm(total=total, desc=desc, file=out, unit=unit, leave=False, dynamic_ncols=True,
                disable=None if os.environ.get("HYDROGRIP_PROGRESS") != "1" else False)


# ---------------------------------------------------------------------------------------------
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
    L += ["", "## Limits of the validated domain and of the work", "",
          f"- Differential pressure above {FEM_CHECKED_PRESSURE / 1e6:g} MPa (the paper's FEM check): the result "
          "is computed and carries a warning (`warning:` line, JSON `\"warnings\"`).",
          "- A negative friction margin (the object slips) and a push outside the horizon: a warning likewise.",
          f"- Stored samples × values × 24 bytes above the memory limit ({DEFAULT_MEMORY_GB:g} GB; "
          "`--max-memory-gb`, `HYDROGRIP_MAX_MEMORY_GB`): refused before the run.",
          "", "## Units", "",
          "One table for the command line, these docs, CSV headers and the FMU's `UnitDefinitions` / "
          "`displayUnit`: value in SI = factor × value.", "",
          "| unit | SI unit | factor |", "|---|---|---|"]
    for u in units.UNITS.values():
        L.append(f"| {u.name} | {u.si} | {u.factor:.10g} |")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.stdout.write(ranges_markdown())
