"""Writing results: atomic files, CSV with units, and all-or-none outputs of a command.

* :func:`write_atomic` writes through a temporary file in the target folder and ``os.replace``: a
  reader never sees a half-written file.
* :class:`Outputs` is what a command writes, declared and checked **before any work** (the folder
  exists and is writable, the target is not a folder, an existing file is replaced only with
  ``--force``: one rule for every command), then written inside :meth:`Outputs.transaction`: every
  :func:`write_atomic` in the transaction is staged as a temporary, and all are renamed into place
  together at the end — or, on an error, none is and the temporaries are removed.
* :func:`install_signal_cleanup`: SIGTERM (and Ctrl-C, which Python turns into KeyboardInterrupt)
  removes every temporary still on disk before the process ends.
"""

from __future__ import annotations

import contextlib
import csv
import os
import signal
import tempfile

import numpy as np

from .errors import InputError

__all__ = ["write_atomic", "write_csv", "CELSIUS", "celsius_columns", "os_error_text", "input_file", "read_text",
           "SEPARATORS", "csv_separator", "read_csv_rows", "read_table_file", "Outputs", "add_force_flag",
           "install_signal_cleanup", "signalled", "remove_temporaries", "temporaries"]

#: temporaries on disk (path → True) — removed by a SIGTERM handler or a failed transaction
_TEMPS: dict[str, bool] = {}
#: open transactions (innermost last)
_ACTIVE: list["Outputs"] = []


def _remove_temps(paths=None):
    for p in list(_TEMPS if paths is None else paths):
        try:
            os.unlink(p)
        except OSError:
            pass
        _TEMPS.pop(p, None)


def write_atomic(path, writer, mode="w"):
    """Write a file through a temporary file in the same folder and ``os.replace`` (never half-written).

    Inside :meth:`Outputs.transaction` the rename waits for the end of the transaction (all files of a
    command appear together, or none)."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    tx = _ACTIVE[-1] if _ACTIVE else None
    if tx is not None:
        tx._make_folder(folder)
    else:
        os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.splitext(path)[1])
    _TEMPS[tmp] = True
    try:
        with os.fdopen(fd, mode, newline="" if "b" not in mode else None) as f:
            writer(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes the file private; give it the usual permissions
        if tx is not None:
            tx._staged.append((tmp, path))
            return
        os.replace(tmp, path)
        _TEMPS.pop(tmp, None)
    except BaseException:
        _remove_temps([tmp])
        raise


def write_csv(f, cols, progress=None, chunk: int = 5000):
    """CSV of ``(header, values)`` columns (headers carry units) into the open text file ``f``.

    Rows are formatted a block of ``chunk`` at a time (``%.10g``, the same text as row by row);
    ``progress(rows_done, rows_total)`` is called after each block (a long write reports itself)."""
    w = csv.writer(f)
    w.writerow([h for h, _ in cols])
    data = np.column_stack([np.asarray(c, dtype=float) for _, c in cols])
    n = data.shape[0]
    fmt = ",".join(["%.10g"] * data.shape[1])
    for k in range(0, n, chunk):
        block = data[k:k + chunk]
        f.write("\r\n".join(fmt % tuple(r) for r in block.tolist()) + "\r\n")
        if progress is not None:
            progress(min(k + chunk, n), n)
    if progress is not None and n == 0:
        progress(0, 0)


#: display columns of the command line: temperatures in °C (header ``[degC]``), the convention of every
#: command's CSV, JSON (``*_c`` keys) and plots; the model and the Python API keep kelvin
CELSIUS = "degC"


def celsius_columns(cols):
    """``(header, values)`` columns with every ``[K]`` column converted to ``[degC]`` (T − 273.15)."""
    out = []
    for h, v in cols:
        if h.endswith(" [K]"):
            out.append((h[:-4] + f" [{CELSIUS}]", np.asarray(v, dtype=float) - 273.15))
        else:
            out.append((h, v))
    return out


# ---------------------------------------------------------------------------------------------
# Reading input files: one place for encodings, line ends, separators and the OSError classes
# ---------------------------------------------------------------------------------------------
def os_error_text(e: OSError, action: str = "") -> str:
    """One line for an OSError, classified: ``cannot read`` / ``cannot write`` / ``network error`` /
    ``timed out`` (``action`` = read or write when the caller knows which, else from the error)."""
    import errno
    import socket

    where = f" '{e.filename}'" if getattr(e, "filename", None) else ""
    why = e.strerror or str(e) or type(e).__name__
    if (isinstance(e, (TimeoutError, socket.timeout)) or e.errno == errno.ETIMEDOUT
            or "timed out" in str(e).lower()):  # distributed: OSError("Timed out trying to connect to …")
        return f"timed out{where}: {why} (a network peer — a Dask scheduler, a worker — did not answer in time)"
    if isinstance(e, ConnectionError) or e.errno in (errno.ECONNREFUSED, errno.ECONNRESET, errno.EHOSTUNREACH,
                                                      errno.ENETUNREACH, errno.EPIPE):
        return f"network error{where}: {why}"
    if isinstance(e, socket.gaierror):
        return f"network error: cannot resolve the address: {why}"
    if action == "read" or isinstance(e, (FileNotFoundError, IsADirectoryError, NotADirectoryError)):
        return f"cannot read{where}: {why}"
    if action == "write" or e.errno in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG):
        return f"cannot write{where}: {why}; no output was written"
    return f"file system error{where}: {why}; no output was written"


def input_file(path, flag: str, ext=None) -> str:
    """An input file given by ``flag`` (``""`` for a positional argument): it exists, is a file (not a
    folder) and is readable — else one InputError line naming the flag and the path."""
    path = os.fspath(path)
    head = f"{flag} {path}" if flag else path
    if not path:
        raise InputError(f"{flag or 'the input file'}: give a file name")
    if os.path.isdir(path):
        raise InputError(f"{head}: is a folder, not a file")
    if not os.path.exists(path):
        raise InputError(f"{head}: no such file (it does not exist)")
    if not os.access(path, os.R_OK):
        raise InputError(f"{head}: the file is not readable (permissions)")
    if ext and not path.lower().endswith(tuple(ext)):
        raise InputError(f"{head}: the file name must end in {' or '.join(ext)}")
    return path


def read_text(path, flag: str) -> str:
    """The text of an input file: UTF-8 with or without a byte-order mark (as spreadsheets write), any
    line ends (CRLF, CR) read as ``\\n``; a folder, a missing or unreadable file, or bytes that are not
    UTF-8 are one InputError line naming ``flag``."""
    path = input_file(path, flag)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise InputError(f"{flag} {path}: {os_error_text(e, 'read')}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"{flag} {path}: not UTF-8 text (byte {e.start}: 0x{raw[e.start]:02x}); save it as "
                         "UTF-8") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


#: the separators a CSV may use; the one used is detected from the header line
SEPARATORS = {",": "comma", ";": "semicolon", "\t": "tab"}


def csv_separator(path, flag: str, sample: int = 200) -> str:
    """The separator of a CSV input file, detected and checked on its first ``sample`` lines alone (a long trace
    is then streamed with it): the same rules and messages as :func:`read_csv_rows`."""
    input_file(path, flag)
    lines = []
    try:
        with open(path, encoding="utf-8-sig", newline="") as f:
            for ln in f:
                ln = ln.rstrip("\r\n")
                if ln.strip():
                    lines.append(ln)
                if len(lines) >= sample:
                    break
    except UnicodeDecodeError:
        read_text(path, flag)   # its message names the encoding
        raise
    tmp = "\n".join(lines)
    import io
    import tempfile

    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False, encoding="utf-8") as t:
        t.write(tmp)
    try:
        rows = read_csv_rows(t.name, flag)
    except InputError as e:
        raise InputError(str(e).replace(t.name, os.fspath(path))) from None
    finally:
        os.unlink(t.name)
    head = lines[0]
    counts = {sep: head.count(sep) for sep in SEPARATORS}
    sep = max(counts, key=lambda k: counts[k])
    del io, rows
    return sep if counts[sep] else ","


def read_csv_rows(path, flag: str) -> list[list[str]]:
    """The rows of a CSV input file (:func:`read_text`), the separator detected from the header line
    (comma, semicolon or tab). A separator the rows do not keep, or decimal commas with semicolons, is one
    InputError line naming the separator."""
    text = read_text(path, flag)
    lines = [ln for ln in text.split("\n") if ln.strip()]
    if not lines:
        raise InputError(f"{flag} {path}: the file is empty")
    head = lines[0]
    counts = {sep: head.count(sep) for sep in SEPARATORS}
    sep = max(counts, key=lambda k: counts[k])
    if counts[sep] == 0:
        sep = ","
    rows = list(csv.reader(lines, delimiter=sep))
    if sep != ",":
        import re

        dec = re.compile(r"^\s*[-+]?\d+,\d+([eE][-+]?\d+)?\s*$")
        for i, r in enumerate(rows[1:6], 2):
            if any(dec.match(c) for c in r):
                raise InputError(f"{flag} {path}: {SEPARATORS[sep]}-separated with decimal commas (row {i}: "
                                 f"{';'.join(r)[:40]!r}); write numbers with a decimal point")
    width = len(rows[0])
    for i, r in enumerate(rows[1:], 2):
        if len(r) != width and r:
            other = [SEPARATORS[s] for s in SEPARATORS if s != sep and s in lines[i - 1]]
            raise InputError(f"{flag} {path}: row {i} has {len(r)} cells, the header has {width} (separator: "
                             f"{SEPARATORS[sep]}" + (f"; the row holds a {other[0]}" if other else "") + ")")
    return rows


def read_table_file(path, flag: str = "--params") -> dict:
    """A TOML or JSON parameter file as a dict (:func:`read_text`: BOM and CRLF accepted); a file that does
    not parse, or holds something other than a table (a JSON list, a number), is one InputError line."""
    import json

    text = read_text(path, flag)
    kind = "JSON" if os.fspath(path).lower().endswith(".json") else "TOML"
    try:
        if kind == "JSON":
            data = json.loads(text)
        else:
            import tomllib

            data = tomllib.loads(text)
    except Exception as e:  # noqa: BLE001 - one line
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"parameter file '{path}' cannot be parsed as {kind}: {msg}") from None
    if not isinstance(data, dict):
        what = {"list": "a list", "int": "a number", "float": "a number", "str": "a string", "bool": "true/false",
                "NoneType": "null"}.get(type(data).__name__, type(data).__name__)
        raise InputError(f"parameter file '{path}' holds {what} ({kind}), not a table; it must be one "
                         "table such as {\"set\": \"paper\", \"pump\": {\"K_leak\": 2e-13}}")
    return data


class Outputs:
    """The files a command writes: checked before any work, committed all together at the end.

    Parameters
    ----------
    force : bool
        Replace existing files (the ``--force`` flag); without it an existing target is an error.
    """

    FORCE_FLAG = "--force"

    def __init__(self, force: bool = False):
        self.force = bool(force)
        self.targets: list[str] = []
        self._new_folders: list[str] = []   # folders that did not exist at check time (removed on failure)
        self._staged: list[tuple[str, str]] = []

    # -- checks (before any work) --------------------------------------------------------------
    def _exists_rule(self, flag: str, path: str):
        if os.path.lexists(path) and not self.force:
            raise InputError(f"{flag} {path}: the file exists (add {self.FORCE_FLAG} to replace it)")

    @staticmethod
    def _writable_folder(flag: str, folder: str, what: str):
        if not os.path.exists(folder):
            raise InputError(f"{flag}: {what} '{folder}' does not exist")
        if not os.path.isdir(folder):
            raise InputError(f"{flag}: {what} '{folder}' is a file, not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"{flag}: {what} '{folder}' is not writable")

    def file(self, path, flag: str, ext=None) -> str:
        """Declare an output file given by ``flag``: its folder must exist and be writable, the path must
        not be a folder, the name must end in one of ``ext``; an existing file needs ``--force``."""
        path = os.fspath(path)
        if not path or path.endswith(os.sep):
            raise InputError(f"{flag} '{path}': give a file name")
        if ext and not path.lower().endswith(tuple(ext)):
            raise InputError(f"{flag} {path}: the file name must end in {' or '.join(ext)}")
        if os.path.isdir(path):
            raise InputError(f"{flag} {path}: is a folder; give a file name inside it")
        folder = os.path.dirname(os.path.abspath(path))
        self._writable_folder(flag, folder, "the folder")
        self._exists_rule(flag, path)
        self.targets.append(path)
        return path

    def folder(self, path, flag: str, names=(), parents: bool = False, replace=()) -> str:
        """Declare an output folder (created if missing; its parent must exist and be writable — or, with
        ``parents`` (a command's default folder such as ``out/demo``), the missing parents are created too)
        and the files ``names`` to be written into it (an existing one needs ``--force``, except those in
        ``replace``: files this command wrote there before, recognised by its marker)."""
        path = os.fspath(path)
        if not path:
            raise InputError(f"{flag}: give a folder")
        if os.path.exists(path):
            if not os.path.isdir(path):
                raise InputError(f"{flag} {path}: is a file, not a folder")
            self._writable_folder(flag, path, "the folder")
        else:
            chain = [os.path.abspath(path)]
            parent = os.path.dirname(chain[0])
            while parents and not os.path.exists(parent) and os.path.dirname(parent) != parent:
                chain.append(parent)
                parent = os.path.dirname(parent)
            self._writable_folder(flag, parent, "the parent folder")
            self._new_folders.extend(reversed(chain))
        for n in names:
            t = os.path.join(path, n)
            if os.path.isdir(t):
                raise InputError(f"{flag} {path}: '{n}' inside it is a folder")
            if n not in replace:
                self._exists_rule(flag, t)
            self.targets.append(t)
        return path

    # -- writing ---------------------------------------------------------------------------------
    def _make_folder(self, folder: str):
        if not os.path.isdir(folder):
            os.makedirs(folder, exist_ok=True)

    @contextlib.contextmanager
    def transaction(self):
        """Stage every :func:`write_atomic` inside; rename all into place at the end, or none on error."""
        _ACTIVE.append(self)
        try:
            yield self
        except BaseException:
            _ACTIVE.remove(self)
            self.rollback()
            raise
        _ACTIVE.remove(self)
        self.commit()

    def commit(self):
        """Rename every staged temporary onto its target."""
        try:
            for tmp, path in self._staged:
                os.replace(tmp, path)
                _TEMPS.pop(tmp, None)
        except BaseException:
            self.rollback()
            raise
        self._staged = []

    def rollback(self):
        """Remove the staged temporaries and the folders this command created (if left empty)."""
        _remove_temps([t for t, _ in self._staged])
        self._staged = []
        for d in reversed(self._new_folders):
            with contextlib.suppress(OSError):
                os.rmdir(d)  # only if empty: a folder with other files stays


def add_force_flag(parser):
    """The ``--force`` flag, the same for every command that writes files."""
    parser.add_argument(Outputs.FORCE_FLAG, action="store_true",
                        help="replace output files that exist already (default: refuse, exit 2)")


_SIGNALLED: list[int] = []


def install_signal_cleanup():
    """On SIGTERM remove the temporaries on disk and exit 143 (128 + 15), through the normal unwinding
    (a transaction in progress rolls back); Ctrl-C (SIGINT) likewise, as KeyboardInterrupt (exit 130).
    The signal is recorded (:func:`signalled`) so that the CLI reports it even when native code (CasADi)
    turned the exception into another one on its way out."""
    def on_term(signum, frame):
        _SIGNALLED.append(signum)
        _remove_temps()
        raise SystemExit(128 + signum)

    def on_int(signum, frame):
        _SIGNALLED.append(signum)
        _remove_temps()
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, on_term)
        if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            signal.signal(signal.SIGINT, on_int)
    except ValueError:  # not the main thread (e.g. called from a worker): nothing to install
        pass


def signalled() -> int:
    """The signal that stopped this process's command (0 if none)."""
    return _SIGNALLED[-1] if _SIGNALLED else 0


def remove_temporaries():
    """Remove every temporary this process still has on disk (the CLI calls it on the way out)."""
    _remove_temps()


def temporaries() -> list[str]:
    """Temporaries currently on disk (for tests)."""
    return [p for p in _TEMPS if os.path.exists(p)]

