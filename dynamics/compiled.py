"""Compiled code: CasADi-generated C, gcc, the on-disk cache of shared libraries and their loading.

Nothing here integrates anything: :mod:`.simulate` (integration, schedules, results) and the closed loop
ask for compiled variants through the model's :class:`~.derived.DerivedFunctions`, which uses this module.

* :func:`compiled_library` — the C of a CasADi Function (plus an appended C template) compiled once by gcc
  and kept under the hash of its source, flags and CasADi version in the cache folder
  (:func:`disk_cache_dir`), so a later process loads it in milliseconds.
* :class:`CLoop` — a C loop around calls of the compiled Function, called through :mod:`ctypes` on numpy
  buffers; :class:`ColumnMap` (one Function over the rows of a table) and :class:`HorizonLoop` (the
  closed loop over a horizon) are its two loops. Their C lives in ``dynamics/c/*.c`` templates; the integer
  type (``casadi_int``) is read from the generated C, not assumed.
* :func:`jit_options` / :func:`jit_workdir` — CasADi's own JIT (the integrators' compiled right-hand side)
  in hydrogrip's private temporary folder.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import re
import shutil
import string
import subprocess
import tempfile
from importlib import resources

import casadi as ca
import numpy as np

from .errors import SolverError

__all__ = ["jit_options", "jit_workdir", "disk_cache_dir", "have_gcc", "template", "generated_types", "generate_c",
           "compiled_library", "compile_function", "CLoop", "ColumnMap", "HorizonLoop"]

_JIT_DIR: list[str] = []


def _remove_private(d: str) -> None:
    """At exit: the libraries compiled without a disk cache (``d/lib``, ours), then ``d`` if it is empty (CasADi
    removes its own JIT files when their Functions are destroyed, which may come after this)."""
    shutil.rmtree(os.path.join(d, "lib"), ignore_errors=True)   # loaded libraries stay mapped until exit
    if os.path.isdir(d) and not os.listdir(d):
        shutil.rmtree(d, ignore_errors=True)


def _jit_dir() -> str:
    """A private temporary folder for JIT-compiled model code (removed at exit), so that
    ``compiled=True`` never writes into the user's working directory."""
    if not _JIT_DIR:
        import atexit

        d = tempfile.mkdtemp(prefix="hydrogrip-jit-")
        atexit.register(_remove_private, d)
        _JIT_DIR.append(d)
    return _JIT_DIR[0]


def _private_lib_dir() -> str:
    """Where :func:`compiled_library` puts its libraries when there is no disk cache: this process's own,
    removed at exit."""
    d = os.path.join(_jit_dir(), "lib")
    os.makedirs(d, exist_ok=True)
    return d


def jit_options(name: str = "hydrogrip_jit", flags=("-O2",)) -> dict:
    """CasADi Function options for JIT compilation with gcc into hydrogrip's private temp folder."""
    return {"jit": True, "compiler": "shell", "jit_name": name, "jit_cleanup": True,
            "jit_options": {"compiler": "gcc", "flags": list(flags), "verbose": False,
                            "directory": _jit_dir() + os.sep, "cleanup": True}}


def jit_workdir():
    """Context in which CasADi may JIT-compile derived Functions (it writes those into the working
    directory): our private temp folder."""
    return contextlib.chdir(_jit_dir())


def disk_cache_dir() -> str | None:
    """Where compiled code is kept between processes: ``$HYDROGRIP_JIT_CACHE`` (``off`` disables it), else
    ``$XDG_CACHE_HOME/hydrogrip/jit`` or ``~/.cache/hydrogrip/jit``; None when it cannot be created."""
    env = os.environ.get("HYDROGRIP_JIT_CACHE")
    if env is not None and env.strip().lower() in ("off", "0", "no", ""):
        return None
    base = env or os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "hydrogrip", "jit")
    try:
        os.makedirs(base, exist_ok=True)
    except OSError:
        return None
    return base if os.access(base, os.W_OK) else None


_disk_cache_dir = disk_cache_dir  # the name before the move


def have_gcc() -> bool:
    return shutil.which("gcc") is not None


def template(name: str, **values) -> str:
    """The C template ``dynamics/c/<name>.c`` with ``${key}`` fields filled in (:class:`string.Template`)."""
    text = resources.files(__package__).joinpath("c", name + ".c").read_text()
    return string.Template(text).substitute({k: str(v) for k, v in values.items()})


#: C integer types CasADi may generate for ``casadi_int``, as ctypes types
_C_INTS = {"long long int": ctypes.c_longlong, "long long": ctypes.c_longlong, "long int": ctypes.c_long,
           "long": ctypes.c_long, "int": ctypes.c_int}


def generated_types(src: str) -> tuple[type, type]:
    """``(ctypes type of casadi_int, numpy dtype of it)`` from the ``#define casadi_int`` of generated C."""
    m = re.search(r"#define\s+casadi_int\s+([A-Za-z ]+?)\s*\n", src)
    r = re.search(r"#define\s+casadi_real\s+([A-Za-z ]+?)\s*\n", src)
    if m is None or m.group(1) not in _C_INTS:
        raise SolverError(f"cannot read casadi_int from CasADi's generated C ({m.group(1) if m else 'no #define'})",
                          t=None, reason="compile failed")
    if r is None or r.group(1) != "double":
        raise SolverError("CasADi's generated C does not use double for casadi_real", t=None, reason="compile failed")
    ct = _C_INTS[m.group(1)]
    return ct, np.dtype(f"int{8 * ctypes.sizeof(ct)}")


def generate_c(f: ca.Function) -> str:
    """CasADi's C for ``f`` (no header)."""
    work = tempfile.mkdtemp(prefix="gen-", dir=_jit_dir())
    try:
        with contextlib.chdir(work):
            f.generate(f.name() + ".c", {"with_header": False})
        with open(os.path.join(work, f.name() + ".c")) as fh:
            return fh.read()
    finally:
        shutil.rmtree(work, ignore_errors=True)


def compiled_library(f: ca.Function, flags=("-O1",), extra=None) -> str:
    """Path of a shared library of ``f``'s generated C (plus ``extra`` C source appended), compiled with gcc.

    ``extra`` is C source, or a callable ``extra(generated_c) -> C source`` (to read the generated types).
    The library is kept on disk under the hash of its source, the flags and the CasADi version
    (:func:`disk_cache_dir`), so a later process — the next CLI call, each worker of a sweep — loads it in
    milliseconds instead of compiling again. Different source is a different file: a changed model can
    never load stale code. Writes go through a temporary file and a rename, so concurrent processes are
    safe. Without a usable cache folder it compiles into hydrogrip's private temp folder (removed at exit).
    """
    name = f.name()
    src = generate_c(f)
    if callable(extra):
        extra = extra(src)
    src = src + (extra or "")
    key = hashlib.sha256(src.encode() + repr((flags, ca.__version__)).encode()).hexdigest()[:24]
    cache = disk_cache_dir() or _private_lib_dir()
    lib = os.path.join(cache, f"{name}_{key}.so")
    if os.path.exists(lib):
        return lib
    work = tempfile.mkdtemp(prefix="gcc-", dir=_jit_dir())
    try:
        c_file = os.path.join(work, name + ".c")
        with open(c_file, "w") as fh:
            fh.write(src)
        tmp = os.path.join(work, name + ".so")
        r = subprocess.run(["gcc", "-shared", "-fPIC", *flags, c_file, "-o", tmp, "-lm"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise SolverError(f"gcc could not compile '{name}': {r.stderr.strip()[:300]}", t=None,
                              reason="compile failed")
        os.replace(tmp, lib)
        return lib
    finally:
        shutil.rmtree(work, ignore_errors=True)


def compile_function(f: ca.Function, flags=("-O1",)) -> ca.Function:
    """``f`` as gcc-compiled C (:func:`compiled_library`, 0.2–1.2 s for the plant's RK4 step the first
    time, milliseconds from the disk cache), loaded with :func:`casadi.external`."""
    return ca.external(f.name(), compiled_library(f, flags))


class CLoop:
    """A C loop around calls of gcc-compiled ``f``, called through :mod:`ctypes` on numpy buffers.

    ``template_name`` is a C template of ``dynamics/c`` defining
    ``int hydrogrip_<symbol>(<n_ptr> array pointers, casadi_int n, casadi_int* iw, casadi_real* w)``, filled
    with ``fn`` (the generated function's name), ``sz_arg``, ``sz_res`` and ``fields``; it is appended to
    ``f``'s generated C and compiled once (:func:`compiled_library`, disk-cached). Why not CasADi's
    ``map``/``mapaccum``: their interpreted loop and the conversions of the result matrices from ``DM``
    (~70 ns per element) cost more than the arithmetic of the plant's output function or of a compiled
    closed-loop sample; and the loop's count is a run-time argument here, so one compile serves every grid
    and horizon. Work vectors are allocated per call, so one instance is safe from several threads.
    """

    def __init__(self, f: ca.Function, symbol: str, n_ptr: int, template_name: str, fields: dict, flags=("-O1",)):
        self.f = f
        types = {}

        def body(src):
            types["int"] = generated_types(src)
            return template(template_name, fn=f.name(), sz_arg=max(f.sz_arg(), f.n_in()),
                            sz_res=max(f.sz_res(), f.n_out()), **fields)

        self.lib_path = compiled_library(f, flags, body)   # calls body on the generated C, cached or not
        c_int, self._int_dtype = types["int"]
        self._fn = getattr(ctypes.CDLL(self.lib_path), "hydrogrip_" + symbol)
        self._fn.argtypes = [ctypes.c_void_p] * n_ptr + [c_int, ctypes.c_void_p, ctypes.c_void_p]
        self._fn.restype = ctypes.c_int
        self._sz_w, self._sz_iw = max(f.sz_w(), 1), max(f.sz_iw(), 1)

    def _run(self, arrays, n: int, what: str):
        """Call the entry point on C-contiguous float arrays (in order) with count ``n``."""
        w, iw = np.empty(self._sz_w), np.zeros(self._sz_iw, dtype=self._int_dtype)
        if self._fn(*(a.ctypes.data for a in arrays), n, iw.ctypes.data, w.ctypes.data):
            raise SolverError(f"evaluating {what} failed", t=None, reason="evaluation failed")


class ColumnMap(CLoop):
    """``f(x, u, p) -> y`` over the rows of ``X`` [n × n_x] and ``U`` [n × n_u] with one ``p`` (a :class:`CLoop`).

    Over a simulation's output grid, CasADi's interpreted ``map`` spent 2.2 µs per column on the plant's
    output function (261 instructions) and converting the matrices to and from ``DM`` as much again — most
    of a rest-state run's cost. Inputs must be dense; a sparse output is densified.
    """

    def __init__(self, f: ca.Function, flags=("-O1",)):
        if f.n_in() != 3 or f.n_out() != 1 or not all(f.sparsity_in(i).is_dense() for i in range(3)):
            raise ValueError(f"ColumnMap needs a Function (x, u, p) -> y with dense inputs, got {f}")
        if not f.sparsity_out(0).is_dense():
            args = f.mx_in()
            f = ca.Function(f.name() + "_dense", args, [ca.densify(f.call(args)[0])])
        self.sizes = tuple(f.size1_in(i) for i in range(3)) + (f.size1_out(0),)
        nx, nu, _, ny = self.sizes
        super().__init__(f, "columns", 4, "columns", dict(nx=nx, nu=nu, ny=ny), flags)

    def __call__(self, X, U, p) -> np.ndarray:
        nx, nu, npar, ny = self.sizes
        X = np.ascontiguousarray(X, dtype=float)
        U = np.ascontiguousarray(U, dtype=float)
        p = np.ascontiguousarray(np.ravel(p), dtype=float)
        n = X.shape[0]
        if X.shape != (n, nx) or U.shape != (n, nu) or p.shape != (npar,):
            raise ValueError(f"ColumnMap: shapes {X.shape}, {U.shape}, {p.shape} do not match "
                             f"({n}, {nx}), ({n}, {nu}), ({npar},)")
        Y = np.empty((n, ny))
        self._run((X, U, p, Y), n, f"'{self.f.name()}'")
        return Y


class HorizonLoop(CLoop):
    """The whole closed-loop run as one C loop over samples around the compiled sample function
    ``(x, xc, ref, w, w_prev, p) -> (x_next, xc_next, log, u, y)`` (a :class:`CLoop`): plant and controller
    state carried from sample to sample in C. Against CasADi's ``mapaccum`` of the same compiled sample it
    saves building the accumulated Function (46 ms for 3000 samples, per horizon and process) and
    converting the result matrices from ``DM``; the arithmetic is the same code, so the results are bitwise
    equal (``tests/controllers/test_control_law.py``)."""

    def __init__(self, f: ca.Function):
        self.sizes_in = [f.size1_in(i) for i in range(6)]
        self.sizes_out = [f.size1_out(i) for i in range(5)]
        nx, nxc, nref, nw = self.sizes_in[:4]
        nlog, nu, ny = self.sizes_out[2:]
        super().__init__(f, "horizon", 11, "horizon",
                         dict(nx=nx, nxc=nxc, nref=nref, nw=nw, nlog=nlog, nu=nu, ny=ny))

    def __call__(self, x0, xc0, ref, W, WP, p):
        """Same arguments as the mapaccum (``ref`` 4 × N, ``W`` n_w × N); returns ``(X, XC, LOG, U, Y)``, each
        N × size (row k: after sample k for X, XC; at sample k for the rest)."""
        N = ref.shape[1]
        c = lambda a: np.ascontiguousarray(a, dtype=float)  # noqa: E731
        ins = [c(x0), c(xc0), c(ref.T), c(W.T), c(WP.T), c(np.ravel(p))]
        for a, n in zip(ins, self.sizes_in):
            if a.size != (n if a.ndim == 1 else n * N):
                raise ValueError("HorizonLoop: input sizes do not match the sample function")
        outs = [np.empty((N, n)) for n in self.sizes_out]
        self._run(ins + outs, N, "the compiled closed loop")
        return tuple(outs)
