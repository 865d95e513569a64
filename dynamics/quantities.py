"""One declaration of ranges and units: every checked number of hydrogrip is a :class:`Quantity`.

A :class:`Quantity` says what a number is (description), its SI unit, the unit a person types it in
(``display``: ``deg`` for an angle, ``MPa`` for a pressure) and its valid range (SI). The same object
checks a value wherever it enters:

* Python API arguments — :meth:`Quantity.check` (SI scalars), :meth:`Quantity.check_array` (arrays);
* command-line flags — :meth:`Quantity.argtype` is an ``argparse`` ``type=`` that reads the display
  unit and refuses a value out of range while the command line is parsed, before any work;
* parameters (:func:`hydrogrip.dynamics.parameters.param` builds one per field), scene arguments
  (:class:`hydrogrip.scenes.SceneArg` is a Quantity with a flag) and :class:`SimOptions`.

Every refusal is an :class:`~hydrogrip.dynamics.errors.InputError` with one message form::

    <where> (<description>) = <value> <unit> is outside its valid range <[lo, hi] unit>

so a user sees the same words from the CLI (``--t-end``) and from the API (``simulate: t_end``).
:data:`QUANTITIES` holds the quantities shared by several commands and functions (horizons, steps,
tolerances, gains, angles …); component parameters keep their declaration next to their field.

Units come from the one unit table, :mod:`hydrogrip.dynamics.units`.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace

import numpy as np

from . import units
from .errors import InputError

__all__ = ["Quantity", "QUANTITIES", "q", "FEM_CHECKED_PRESSURE", "domain_warnings",
           "DEFAULT_MEMORY_GB", "memory_limit_gb", "set_memory_limit_gb", "check_memory"]


def _g(v: float) -> str:
    """A number in ``%g`` form."""
    return f"{v:g}"


@dataclass(frozen=True)
class Quantity:
    """A checked number: description, SI unit, display unit and valid range (SI, inclusive unless open).

    Attributes
    ----------
    name : str
        Key (``t_end``, ``rtol`` …).
    unit : str
        SI unit (a name of :mod:`hydrogrip.dynamics.units`).
    lo, hi : float
        Valid range in SI.
    description : str
        What the number is, in a few words (used in every message).
    lo_open, hi_open : bool
        Whether the ends are excluded.
    display : str or None
        The unit a user types the value in (command line) and reads it in; default ``unit``.
    integer : bool
        Only whole numbers are valid.
    """

    name: str
    unit: str
    lo: float
    hi: float
    description: str
    lo_open: bool = False
    hi_open: bool = False
    display: str | None = None
    integer: bool = False

    def __post_init__(self):
        units.unit(self.unit)  # a typo in a declaration fails at import
        if self.display is not None:
            units.to_si(1.0, self.display, self.unit)

    # -- units --------------------------------------------------------------------------------
    @property
    def shown(self) -> str:
        """The display unit (``unit`` when none is set)."""
        return self.display or self.unit

    def to_si(self, value: float) -> float:
        """A value in the display unit, in SI."""
        return float(value) if self.shown == self.unit else units.to_si(value, self.shown, self.unit)

    def from_si(self, value):
        """An SI value in the display unit."""
        return value if self.shown == self.unit else units.from_si(value, self.shown)

    def with_(self, **changes) -> "Quantity":
        """A copy with some attributes changed (e.g. a narrower range for one command)."""
        return replace(self, **changes)

    # -- text ---------------------------------------------------------------------------------
    def range_text(self, display: bool = True) -> str:
        """``(0, 180] deg`` (display unit) or the SI range with ``display=False``."""
        u = self.shown if display else self.unit
        conv = (lambda v: float(self.from_si(v))) if display else float  # noqa: E731
        lo, hi = conv(self.lo), conv(self.hi)
        def fmt(v):  # a whole number that %g would round (the seed's 4294967295) reads in full
            return str(int(v)) if self.integer and float(_g(v)) != v else _g(v)

        lo_t = "-inf" if math.isinf(lo) else fmt(lo)
        hi_t = "inf" if math.isinf(hi) else fmt(hi)
        tail = "" if u == "1" else f" {u}"  # a dimensionless range carries no unit
        lb = "(" if self.lo_open or math.isinf(lo) else "["
        rb = ")" if self.hi_open or math.isinf(hi) else "]"
        return f"{lb}{lo_t}, {hi_t}{rb}{tail}"

    def help(self, default=None) -> str:
        """``--help`` text: description, unit, range and default (in the display unit)."""
        d = "" if default is None else f"; default {_g(default)}"
        return f"{self.description} [{self.shown}], valid range {self.range_text()}{d}"

    # -- checks -------------------------------------------------------------------------------
    def _in_range(self, v: float) -> bool:
        bad_lo = v <= self.lo if self.lo_open else v < self.lo
        bad_hi = v >= self.hi if self.hi_open else v > self.hi
        return not (bad_lo or bad_hi)

    def _hint_si(self, v: float) -> str:
        """A hint when ``v`` (given as SI) would be valid in the display unit: the API takes SI."""
        if self.shown == self.unit or not math.isfinite(v):
            return ""
        if self._in_range(self.to_si(v)):
            return (f" (the Python API takes {self.unit}; {_g(v)} {self.shown} = "
                    f"{_g(self.to_si(v))} {self.unit})")
        return ""

    def message(self, where: str, value, *, display: bool = False, reason: str | None = None,
                describe: bool = True) -> str:
        """The one refusal message (``value`` in the display unit if ``display``, else SI); ``describe``
        adds the description after ``where``."""
        u = self.shown if display else self.unit
        rng = self.range_text(display=display)
        if display is False and self.shown != self.unit:
            rng += f" (= {self.range_text()})"
        head = f"{where} ({self.description})" if describe else where
        if reason:
            return f"{head} = {value!r} {reason}; valid range {rng}"
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            return f"{head} = {value!r} is not a number in {u}; valid range {rng}"
        v = float(value)
        if not math.isfinite(v):
            return f"{head} = {v} is not a finite number; valid range {rng}"
        vu = "" if u == "1" else f" {u}"
        if self.integer and v != int(v):
            return f"{head} = {_g(v)}{vu} must be a whole number in {rng}"
        return (f"{head} = {_g(v)}{vu} is outside its valid range {rng}"
                + ("" if display else self._hint_si(v)))

    def valid(self, value) -> bool:
        """Whether ``value`` (SI) is a valid number for this quantity."""
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            return False
        v = float(value)
        return math.isfinite(v) and self._in_range(v) and (not self.integer or v == int(v))

    def check(self, value, where: str | None = None, *, describe: bool = True, error=InputError):
        """``value`` (SI) as a float (int if ``integer``) if valid, else ``error`` (an :class:`InputError`)."""
        if not self.valid(value):
            raise error(self.message(where or self.name, value, describe=describe))
        return int(value) if self.integer else float(value)

    def check_display(self, value, where: str | None = None) -> float:
        """A value in the display unit (a flag's value): returns it in SI, or :class:`InputError`."""
        ok = (not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating))
              and math.isfinite(float(value)))
        if not ok or not self.valid(self.to_si(value)):
            raise InputError(self.message(where or self.name, value, display=True))
        return int(value) if self.integer else self.to_si(value)

    def check_array(self, value, where: str | None = None) -> np.ndarray:
        """An array (or scalar) of SI values, all valid, as a float array; else :class:`InputError` naming
        the first bad element."""
        where = where or self.name
        if value is None:
            raise InputError(self.message(where, value))
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(self.message(where, value)) from None
        if arr.size == 0:
            raise InputError(f"{where} ({self.description}): empty input")
        finite = np.isfinite(arr)
        lo_ok = arr > self.lo if self.lo_open else arr >= self.lo
        hi_ok = arr < self.hi if self.hi_open else arr <= self.hi
        ok = finite & lo_ok & hi_ok
        if not np.all(ok):
            bad = arr.ravel()[int(np.argmin(ok.ravel()))]
            raise InputError(self.message(where if arr.ndim == 0 else f"{where}[…]", float(bad)))
        return arr

    # -- command line -------------------------------------------------------------------------
    def argtype(self, flag: str):
        """An ``argparse`` ``type=``: reads a number in the display unit, returns it (display unit) if
        valid; otherwise argparse prints one line naming the flag, the quantity, its unit and range, exit 2."""
        q = self

        def parse(text: str):
            try:
                v = float(text)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"invalid float value '{text}': {q.description} is a number in {q.shown}, "
                    f"valid range {q.range_text()}") from None
            # argparse puts "argument FLAG:" in front: the message starts with the quantity
            if q.integer:
                if not (math.isfinite(v) and v == int(v)):
                    raise argparse.ArgumentTypeError(q.message(q.description, v, display=True, describe=False))
                v = int(v)
            if not (math.isfinite(v) and q.valid(q.to_si(v))):
                raise argparse.ArgumentTypeError(q.message(q.description, v, display=True, describe=False))
            return v

        parse.__name__ = f"{self.name} [{self.shown}]"  # argparse names the type in some messages
        parse.quantity, parse.flag = q, flag  # the declaration the flag takes its range from (tests walk it)
        return parse

    def listtype(self, flag: str, n: int | None = None):
        """An ``argparse`` ``type=`` for ``A,B,...``: comma-separated numbers in the display unit, each valid
        (:meth:`argtype`), exactly ``n`` of them when ``n`` is given; returns the list (display unit)."""
        one = self.argtype(flag)

        def parse(text: str):
            parts = [s.strip() for s in str(text).split(",") if s.strip()]
            if not parts or (n is not None and len(parts) != n):
                count = f"{n} numbers" if n is not None else "comma-separated numbers"
                raise argparse.ArgumentTypeError(f"'{text}': {count} in {self.shown} expected ({self.description}, "
                                                 f"valid range {self.range_text()})")
            return [one(s) for s in parts]

        parse.__name__ = f"{self.name} [{self.shown}]"
        parse.quantity, parse.flag, parse.count = self, flag, n
        return parse


_DEG = math.pi / 180.0
_Q = Quantity

#: Quantities shared by several commands and API functions. Commands narrow a range with
#: :meth:`Quantity.with_` where their model needs it; the unit and words stay the same.
QUANTITIES: dict[str, Quantity] = {q.name: q for q in (
    # time
    _Q("t_end", "s", 0.0, 1e10, "simulation horizon", lo_open=True),
    _Q("dt_out", "s", 1e-7, 1e4, "output grid step"),
    _Q("max_step", "s", 0.0, 1e4, "largest internal step", lo_open=True),
    _Q("fixed_step", "s", 1e-9, 10.0, "internal step of the fixed-step solvers"),
    _Q("stop_time", "s", 0.0, 1e6, "FMU default-experiment stop time", lo_open=True),
    _Q("cs_step", "s", 1e-7, 10.0, "co-simulation communication step"),
    _Q("t_step", "s", 0.0, 1e4, "time of the input step"),
    # tolerances
    _Q("rtol", "1", 1e-14, 0.5, "relative tolerance"),
    _Q("atol", "1", 1e-16, 1.0, "absolute tolerance on states scaled by their nominal values"),
    _Q("me_rtol", "1", 1e-14, 0.5, "fmpy CVode relative tolerance (model exchange)"),
    _Q("cs_rtol", "1", 1e-14, 0.5, "co-simulation solver relative tolerance"),
    _Q("tolerance", "1", 0.0, 1e3, "largest accepted relative difference FMU vs native"),
    # counts
    _Q("substeps", "1", 1, 10000, "RK4 steps per controller sample", integer=True),
    _Q("max_substeps", "1", 2, 100000, "largest number of RK4 substeps the closed loop's error control may reach",
       integer=True),
    _Q("refine_samples", "1", 1, 1e7, "samples refined after each input change", integer=True),
    _Q("loop_tol", "1", 1e-14, 0.1, "local error per controller sample allowed by the error control, relative"),
    _Q("max_num_steps", "1", 1, 1e12, "step budget of the variable-step solvers per output interval",
       integer=True),
    _Q("workers", "1", 1, 1024, "worker processes", integer=True),
    _Q("chunk", "1", 1, 1e9, "gain pairs per task", integer=True),
    # the plant's operating point
    _Q("theta", "rad", 0.0, math.pi, "total bend angle θ of a finger", display="deg"),
    _Q("theta_grasp", "rad", 0.0, math.pi, "total bend angle θ of a finger", lo_open=True, display="deg"),
    _Q("theta_design", "rad", 1.0 * _DEG, 179.0 * _DEG, "design bend angle θ", display="deg"),
    _Q("pressure", "Pa", 0.0, 20e6, "pump differential pressure P", display="MPa"),
    _Q("mass", "kg", 0.0, 1000.0, "object mass m"),
    # the design's limits
    _Q("safety_factor", "1", 0.5, 10.0, "safety factor S in S x stress <= strength"),
    _Q("reservoir_margin", "m3", 0.0, 20e-6, "oil the reservoir keeps at every angle and hold", display="cm3"),
    _Q("contact_force", "N", -math.inf, math.inf, "contact force F_x"),
    # the static model's own domain: its equations hold at any P ≥ 0 (a grasp window can end above 1 GPa at
    # large bends); the command line keeps the pump's 20 MPa
    _Q("model_pressure", "Pa", 0.0, math.inf, "pump differential pressure P", display="MPa"),
    _Q("current", "A", 0.0, 100.0, "motor current command"),
    # control
    _Q("kp", "Pa/rad", 0.0, 1e10, "proportional gain K_P of the angle controller"),
    _Q("ki", "Pa/(rad.s)", 0.0, 1e12, "integral gain K_I of the angle controller"),
    _Q("rate_hz", "Hz", 1.0, 1e6, "controller sample rate"),
    _Q("phase_margin", "deg", 0.0, 90.0, "phase-margin specification", lo_open=True, hi_open=True),
    _Q("gain_margin", "1", 0.0, 60.0, "gain-margin specification [dB]", lo_open=True, hi_open=True),
    _Q("current_noise_pct", "1", 0.0, 1000.0, "largest rms current noise from the sensors' noise, "
       "% of the hold current", lo_open=True),
    _Q("push", "N", -1e5, 1e5, "magnitude of the disturbance force"),
    # studies (montecarlo)
    _Q("runs", "1", 1, 1_000_000, "number of runs", integer=True),
    _Q("seed", "1", 0, 2**32 - 1, "random seed", integer=True),
    _Q("confidence", "1", 0.0, 1.0, "confidence level of the intervals", lo_open=True, hi_open=True),
    _Q("t_end_study", "s", 0.0, 3600.0, "horizon of each run of a study", lo_open=True),
    # design (optimize)
    _Q("design_pressure", "Pa", 0.0, 20e6, "pump differential pressure P of the design", lo_open=True,
       display="MPa"),
    _Q("design_mass", "kg", 0.0, 1000.0, "object mass m of the design", lo_open=True),
    _Q("design_angle", "rad", 0.0, 150.0 * _DEG, "bend angle θ of the design's angle range", lo_open=True,
       display="deg"),
    _Q("n_angles", "1", 1, 200, "angles in the design's angle range", integer=True),
    _Q("multistart", "1", 0, 100, "extra IPOPT solves from random designs in the bounds", integer=True),
    _Q("grid", "1", 2, 200, "points per axis of the closed-form verification grid", integer=True),
    # calibration
    _Q("rtol_fit", "1", 1e-12, 1e-3, "CVODES relative tolerance of the states and sensitivities"),
    _Q("decimate", "1", 1, 1_000_000, "fit every N-th sample", integer=True),
    _Q("max_iter", "1", 1, 10_000, "most Levenberg-Marquardt iterations per weighting pass", integer=True),
    _Q("h_max", "s", 1e-4, 10.0, "longest shooting interval"),
    # resources
    _Q("max_memory", "1", 1e-3, 1e6, "memory limit of one run [GB]", lo_open=False),
)}


def q(name: str) -> Quantity:
    """The shared quantity ``name`` (an error naming the known ones if unknown)."""
    try:
        return QUANTITIES[name]
    except KeyError:
        import difflib
        near = difflib.get_close_matches(name, QUANTITIES, n=1)
        raise InputError(f"unknown quantity '{name}'" + (f" (did you mean '{near[0]}'?)" if near else "")) from None


# ---------------------------------------------------------------------------------------------
# Validated domain: where the model was checked against FEM / the paper. A result outside it is
# computed but carries a warning (see :func:`domain_warnings`).
# ---------------------------------------------------------------------------------------------
#: differential pressure up to which the paper's static model was checked against FEM [Pa]
FEM_CHECKED_PRESSURE = 4.0e6


def domain_warnings(*, pressure=None, friction_margin=None, what: str = "") -> list[str]:
    """Warnings for a result outside the validated domain (empty list when inside).

    Parameters
    ----------
    pressure : float, optional
        Largest differential pressure of the result [Pa].
    friction_margin : float, optional
        Smallest friction margin μ_f F_v − |F_u| of the result [N] (negative: the object slips).
    """
    out = []
    pre = f"{what}: " if what else ""
    if pressure is not None and math.isfinite(float(pressure)) and float(pressure) > FEM_CHECKED_PRESSURE:
        out.append(f"{pre}differential pressure {_g(float(pressure) / 1e6)} MPa is above the "
                   f"{_g(FEM_CHECKED_PRESSURE / 1e6)} MPa up to which the static model was checked "
                   "against FEM (paper, section 2): an extrapolation")
    if friction_margin is not None and math.isfinite(float(friction_margin)) and float(friction_margin) < 0.0:
        out.append(f"{pre}friction margin {float(friction_margin):.4g} N is negative: the object slips "
                   "(μ_f F_v < |F_u|); the static balance does not describe a held object")
    return out


# ---------------------------------------------------------------------------------------------
# Work bounds: the samples and memory a run needs, checked before it starts
# ---------------------------------------------------------------------------------------------
#: default memory limit of one run [GB]; raise it with ``--max-memory-gb`` or HYDROGRIP_MAX_MEMORY_GB
DEFAULT_MEMORY_GB = 4.0
_LIMIT: list[float] = []
#: bytes per stored value × copies a run keeps (segments, the concatenated arrays, outputs, CSV rows)
_BYTES_PER_VALUE = 8 * 3


def memory_limit_gb() -> float:
    """The memory limit [GB]: :func:`set_memory_limit_gb`, else HYDROGRIP_MAX_MEMORY_GB, else 4 GB."""
    if _LIMIT:
        return _LIMIT[-1]
    import os

    env = os.environ.get("HYDROGRIP_MAX_MEMORY_GB")
    if env:
        try:
            v = float(env)
        except ValueError:
            raise InputError(f"HYDROGRIP_MAX_MEMORY_GB = '{env}' is not a number of GB") from None
        return QUANTITIES["max_memory"].check(v, "HYDROGRIP_MAX_MEMORY_GB")
    return DEFAULT_MEMORY_GB


def set_memory_limit_gb(gb: float | None):
    """Set (``None``: reset) the memory limit of the runs of this process [GB]."""
    _LIMIT.clear()
    if gb is not None:
        _LIMIT.append(QUANTITIES["max_memory"].check(gb, "memory limit [GB]"))


def check_memory(n_samples: float, n_columns: int, what: str, advice: str = "") -> float:
    """Refuse (InputError) a run whose stored samples would need more memory than the limit.

    ``n_samples`` time points × ``n_columns`` values, 8 bytes each, kept about three times over.
    Returns the estimate [bytes]."""
    need = float(n_samples) * max(int(n_columns), 1) * _BYTES_PER_VALUE
    limit = memory_limit_gb() * 1e9
    if not math.isfinite(need) or need > limit:
        raise InputError(f"{what} would store about {float(n_samples):.3g} samples × {n_columns} values "
                         f"≈ {need / 1e9:.3g} GB, above the memory limit of {limit / 1e9:g} GB"
                         + (f"; {advice}" if advice else "")
                         + " (raise the limit with --max-memory-gb or HYDROGRIP_MAX_MEMORY_GB)")
    return need
