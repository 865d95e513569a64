"""Estimate plant parameters from measured traces: single shooting with CVODES forward sensitivities and
Levenberg–Marquardt on the CasADi plant (the plant model and scaled states of dynamics/simulate.py).

A trace is a CSV whose first column is time and whose other columns are named ``name [unit]`` after the
plant's outputs and inputs (the format ``hydrogrip simulate --out`` writes; any unit of the right dimension
is accepted and converted to SI). Any subset of the outputs may be measured, at any sample rate, with gaps
(an empty cell is a sample not taken; a literal NaN is an error). The inputs (``i_cmd``, ``F_d``…) are taken
from the trace's input columns (zero-order hold between samples) or, when the trace has none, from the
scene's input schedule.

The estimation problem:

* the estimated parameters enter as q_j = ln(p_j / p_j,start) (positivity by construction; bounds
  [lo, hi] by projection of q); the trace starts at rest (every scene here does): the initial state solves
  the plant's rest conditions at the current parameters and its sensitivity follows from the implicit
  function theorem, S_0 = −(∂r/∂x)⁻¹ ∂r/∂q;
* one CVODES run (BDF, rtol 1e-8) per evaluation over each stretch of constant input, of the scaled states
  and their forward sensitivities S = ∂x/∂q (Ṡ = ∂f/∂x S + ∂f/∂q, exact Jacobians from CasADi, the
  sensitivities inside the error test), in normalised time so that one integrator serves every stretch of
  the same sample count: the cost is one integration per iteration, linear in the samples;
* least squares ½ Σ ((y_o − d_o)/σ_o)² over the measured samples, σ_o the noise level of output o: given
  (``noise``) or estimated from the data's second differences (robust: median absolute deviation);
  Levenberg–Marquardt steps with J = ∂(r/σ)/∂q from the sensitivities until the Gauss–Newton step is below
  1e-3 standard deviations in every free parameter (``converged``); then, when σ_o was estimated, σ_o is
  re-estimated from the residuals (σ_o² = RSS_o/(N_o − n_q N_o/N)) and the fit continued until the weights
  agree with the residuals within 2 % (feasible generalised least squares; usually 1–3 passes).

Before the solve, the Fisher information F = JᵀJ at the start values decides identifiability: an
eigen-direction of F along which the standard deviation of q exceeds 1 (the data do not fix that
combination within a factor e = 2.7), or that is numerically null (eigenvalue below 1e-13 of the largest),
is unidentifiable; its parameters (weight > 0.1) are listed with the direction, and the fit goes on with
the parameter of largest weight fixed at its start value, repeatedly, until the rest is identifiable (or
stops with that verdict, ``on_unidentifiable="stop"``). The rank, condition number and collinearity index
(Brun et al. 2001: 1/√λ_min of the column-normalised information) are reported.

Confidence intervals: the covariance of the weighted fit, C = (JᵀJ)⁻¹ Jᵀ diag(σ_o²/σ_w,o²) J (JᵀJ)⁻¹
in q (the Gauss–Newton (JᵀJ)⁻¹ when the weights agree with the residuals), mapped to p by dp = p dq.
Given noise levels: ci95 = value ± z_0.975 √C_jj. Estimated ones: the Kenward–Roger covariance (the
variance that the estimated weights add, :func:`kenward_roger`) and a Student-t quantile on
Satterthwaite's degrees of freedom. ``profile=True``: profile-likelihood intervals
(:func:`profile_interval`) with the same small-sample threshold.

Misfit: χ² = Σ (r/σ_o)² with the noise levels of the noise model (given, or the second-difference
estimates, whose own sampling error widens the reference distribution), against N − n_q degrees of
freedom, and the Ljung–Box statistic of each output's whitened residual series (20 lags) summed over the
outputs, against χ²(20 n_o). Either p-value below 0.01 gives the warning.
"""

from __future__ import annotations

import csv
import math
import os
import re
import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hydrogrip.dynamics import units
from hydrogrip.dynamics.errors import InputError, SolverError

__all__ = ["Trace", "trace_shape", "read_trace", "Estimate", "CalibrationResult", "LJUNG_BOX_LAGS", "MISFIT_ALPHA",
           "MAD_D2_VAR", "IDENT_SD", "IDENT_NULL", "fit_memory_bytes", "Calibration", "calibrate", "plots",
           "SYNTHETIC_NOISE", "synthetic_trace", "write_trace_csv", "kenward_roger", "profile_interval"]

_HEADER = re.compile(r"^\s*([^\[\]]+?)\s*\[\s*([^\[\]]*?)\s*\]\s*$")


@dataclass
class Trace:
    """A measured trace (SI): time [s] and columns ``{name: (si_unit, values with NaN = not sampled)}``."""

    t: np.ndarray
    columns: dict
    path: str = ""
    rows_read: int = 0          # data rows in the file (before --window / --decimate)


def _parse_header(path, header):
    parsed = []
    for j, h in enumerate(header):
        m = _HEADER.match(h)
        if not m:
            raise InputError(f"--data '{path}': column {j + 1} header '{h}' must read 'name [unit]'")
        parsed.append((m.group(1).strip(), m.group(2).strip()))
    tname, _ = parsed[0]
    if tname not in ("t", "time"):
        raise InputError(f"--data '{path}': the first column must be time 't [s]', got '{header[0]}'")
    return parsed


def trace_shape(path) -> dict:
    """What a trace CSV holds, without reading its values: ``{"rows": data rows, "columns": [names],
    "t_first": s, "t_last": s}`` (times in the file's time unit converted to s). For the memory estimate
    made before the trace is read."""
    from hydrogrip.dynamics.fileio import csv_separator

    sep = csv_separator(path, "--data")   # a folder, a missing file, BOM, CRLF, ';' or tab: the shared rules
    n_lines, last = 0, b""
    with open(path, "rb") as f:
        while True:
            chunk = f.read(1 << 22)
            if not chunk:
                break
            n_lines += chunk.count(b"\n")
            last = chunk
    if last and not last.endswith(b"\n"):
        n_lines += 1
    with open(path, newline="", encoding="utf-8-sig") as f:
        rd = csv.reader(f, delimiter=sep)
        header = next(rd, None)
        first = next(rd, None)
    if header is None:
        raise InputError(f"--data '{path}': the file is empty")
    parsed = _parse_header(path, header)
    tail = [ln for ln in last.decode("utf-8", "replace").splitlines() if ln.strip()]

    def t_of(cells):
        try:
            return units.to_si(1.0, parsed[0][1], "s") * float(cells[0])
        except (ValueError, IndexError, units.UnitError):
            return float("nan")
    return {"rows": max(n_lines - 1, 0), "columns": [n for n, _ in parsed[1:]],
            "t_first": t_of(first) if first else float("nan"),
            "t_last": t_of(next(csv.reader([tail[-1]], delimiter=sep))) if tail else float("nan")}


def read_trace(path, columns=None, window=None, decimate: int = 1, inputs=()) -> Trace:
    """Read a trace CSV; headers ``name [unit]``, first column time. Raises :class:`InputError`.

    ``columns``: the names to keep (default all); ``window`` = (t0, t1) [s]: only the rows with
    t0 ≤ t ≤ t1; ``decimate`` N: of those, the samples of every N-th row (the columns named in ``inputs``
    are kept at every row, so that an input step between kept rows is not lost). Rows are parsed one at a time into
    float arrays of the kept columns (8 bytes a value)."""
    from hydrogrip.dynamics.fileio import csv_separator

    sep = csv_separator(path, "--data")   # a folder, a missing file, BOM, CRLF, ';' or tab: the shared rules
    decimate = int(decimate)
    with open(path, newline="", encoding="utf-8-sig") as f:
        rd = csv.reader(f, delimiter=sep)
        header = None
        for r in rd:
            if r and any(c.strip() for c in r):
                header = r
                break
        if header is None:
            raise InputError(f"--data '{path}': needs a header row and at least two samples")
        parsed = _parse_header(path, header)
        tunit = parsed[0][1]
        try:
            tf = units.to_si(1.0, tunit, "s")
        except units.UnitError:
            raise InputError(f"--data '{path}': time column unit '{tunit}' is not a unit of s") from None
        keep = [0] + [j for j, (n, _) in enumerate(parsed) if j > 0 and (columns is None or n in columns)]
        keep_set = set(keep)
        held = np.array([parsed[j][0] in inputs for j in keep[1:]], dtype=bool)
        cap = 1024
        data = np.full((cap, len(keep)), np.nan)
        n = 0
        n_rows = 0
        in_window = 0
        line = 1
        last_t = -math.inf
        for r in rd:
            line += 1
            if not r or not any(c.strip() for c in r):
                continue
            n_rows += 1
            if len(r) != len(header):
                raise InputError(f"--data '{path}': row {line} has {len(r)} cells, the header has {len(header)}")
            vals = []
            for j, c in enumerate(r):
                if j not in keep_set:
                    continue
                c = c.strip()
                if c == "":
                    if j == 0:
                        raise InputError(f"--data '{path}': row {line} has no time")
                    vals.append(math.nan)
                    continue
                try:
                    v = float(c)
                except ValueError:
                    raise InputError(f"--data '{path}': row {line}, column '{header[j]}': '{c}' is not a "
                                     "number") from None
                if not math.isfinite(v):
                    raise InputError(f"--data '{path}': row {line}, column '{header[j]}' is {c} (leave the "
                                     "cell empty for a sample not taken)")
                vals.append(v)
            t = vals[0] * tf
            if not t > last_t:
                raise InputError(f"--data '{path}': time must increase strictly; row {line} (t = {t:g} s) "
                                 f"follows t = {last_t:g} s")
            last_t = t
            if window is not None and not (window[0] <= t <= window[1]):
                continue
            if n == cap:
                cap *= 2
                data = np.vstack([data, np.full((cap - n, len(keep)), np.nan)])
            vals[0] = t
            data[n] = vals
            if decimate > 1 and in_window % decimate:
                data[n, 1:][~held] = np.nan
            in_window += 1
            n += 1
    if n_rows < 2:
        raise InputError(f"--data '{path}': needs a header row and at least two samples")
    if n < 2:
        raise InputError(f"--window {window[0]:g}:{window[1]:g} s keeps {n} rows of '{path}' "
                         "(at least two are needed)")
    data = data[:n]
    cols = {}
    for k, j in enumerate(keep[1:], start=1):
        name, unit = parsed[j]
        cols[name] = (unit, data[:, k].copy())
    return Trace(t=data[:, 0].copy(), columns=cols, path=str(path), rows_read=n_rows)


def _column_si(trace: Trace, name: str, si_unit: str) -> np.ndarray:
    unit, vals = trace.columns[name]
    try:
        f = units.to_si(1.0, unit, si_unit)
    except units.UnitError:
        raise InputError(f"--data '{trace.path}': column '{name} [{unit}]': unit '{unit}' is not a unit of "
                         f"{si_unit} (the model's unit of {name})") from None
    return vals * f


@dataclass
class Estimate:
    name: str
    value: float
    ci95: tuple
    unit: str
    start: float
    fixed: bool = False          # held at its start value (unidentifiable before the solve)
    sd: float = float("nan")     # standard error [unit] (the delta method from ln p: p · sd(ln p))
    dof: float = float("nan")    # degrees of freedom of the interval's quantile (inf: normal)
    quantile: float = float("nan")   # the 0.975 quantile used (Wald: ci95 = value ± quantile · sd)
    interval: str = ""           # "wald" or "profile"
    ci95_wald: tuple = None      # with a profile interval: the Wald interval beside it
    profile: dict = None         # with a profile interval: its threshold, evaluations, open ends


@dataclass
class CalibrationResult:
    estimates: list
    correlation: dict
    unidentifiable: list
    residual_rms: dict
    sigma: dict
    converged: bool
    status: str
    iterations: int
    wall: float
    n_evals: dict
    fit: dict = field(default_factory=dict)
    passes: int = 1
    warnings: list = field(default_factory=list)
    identifiability: dict = field(default_factory=dict)
    misfit: dict = field(default_factory=dict)
    verdict: str = "fitted"
    memory: dict = field(default_factory=dict)
    intervals: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        est = {}
        for e in self.estimates:
            ci = [None, None] if not all(np.isfinite(e.ci95)) else [float(e.ci95[0]), float(e.ci95[1])]
            est[e.name] = {"value": float(e.value), "ci95": ci, "unit": e.unit, "start": float(e.start),
                           "fixed": bool(e.fixed), "interval": e.interval or None,
                           "sd": float(e.sd) if math.isfinite(e.sd) else None,
                           "dof": float(e.dof) if math.isfinite(e.dof) else None,   # None: normal quantile
                           "quantile": float(e.quantile) if math.isfinite(e.quantile) else None}
            if e.ci95_wald is not None:
                est[e.name]["ci95_wald"] = [float(v) if math.isfinite(v) else None for v in e.ci95_wald]
            if e.profile:
                est[e.name]["profile"] = e.profile
        return {"verdict": self.verdict, "estimates": est, "correlation": self.correlation,
                "unidentifiable": self.unidentifiable, "identifiability": self.identifiability,
                "misfit": self.misfit, "intervals": self.intervals, "residual_rms": self.residual_rms,
                "noise_sigma": self.sigma,
                "solver": {"method": "Levenberg-Marquardt, single shooting, CVODES forward sensitivities",
                           "converged": self.converged, "status": self.status, "iterations": self.iterations,
                           "evaluations": self.n_evals, "reweighted_passes": self.passes},
                "memory": self.memory, "warnings": self.warnings, "wall_s": round(self.wall, 3)}


#: Ljung–Box lags of each output's residual series
LJUNG_BOX_LAGS = 20
#: a misfit test's p-value below this gives the warning
MISFIT_ALPHA = 0.01
#: N × var(ln σ̂²) of the second-difference (MAD) noise estimate from N white-noise samples (Monte Carlo,
#: 4000 series each of 60, 300 and 3000 samples: 7.8, 7.7, 8.1; tests/test_calibrate.py checks it)
MAD_D2_VAR = 8.0
#: an eigen-direction of the information (in q = ln p) with a standard deviation above this is unidentifiable
IDENT_SD = 1.0
#: … and one with an eigenvalue below this fraction of the largest (numerically null)
IDENT_NULL = 1e-13
#: memory per value stored at a time point of a fit: 8 bytes, 18 times over. Measured, not derived: a
#: 100,001-point fit (6 states, 2 outputs, 2 parameters: 30 values a point) peaked at 520 MB resident, about
#: 420 MB above the process before the fit, 4.2 kB a point = 140 bytes a value (CasADi's results and their
#: numpy copies, the mapped output function's arguments, the iterate's and the trial step's arrays)
_BYTES = 8 * 18
#: CasADi's integrators of a fit: about 3 kB per output point of their grids (at most ``CHUNK`` points each;
#: four of them: states with sensitivities, states alone, the full and the last partial run)
_INTEGRATOR_BYTES = 4 * 2048 * 3.5e3


def fit_memory_bytes(n_points: int, n_states: int, n_outputs: int, n_params: int, n_columns: int = 0) -> float:
    """The memory a fit needs [bytes]: at every time point the states and their sensitivities
    (n_x (1 + n_q)), the fitted outputs, their sensitivities and the residual Jacobian (2 n_y (1 + n_q))
    and the trace's kept columns, 8 bytes each, 18 times over (:data:`_BYTES`, from a measurement), and
    CasADi's integrators (a fixed 29 MB, :data:`_INTEGRATOR_BYTES`)."""
    per = n_states * (1 + n_params) + 2 * n_outputs * (1 + n_params) + n_columns
    return float(n_points) * per * _BYTES + _INTEGRATOR_BYTES * min(1.0, float(n_points) / 2048.0)


def kenward_roger(blocks, cov=None) -> dict:
    """Small-sample covariance and degrees of freedom of a weighted least-squares estimate whose weights
    are estimated noise levels, one per block of rows (Kenward & Roger 1997; Σ = diag(s_o I), linear in
    the variances s_o = σ_o², so that their second-derivative term vanishes).

    ``blocks``: the Jacobian rows of each block whitened by its estimated σ_o (J̃_o); ``cov``: the
    covariance Φ of the estimate (default (Σ_o J̃_oᵀJ̃_o)⁻¹). With A_o = J̃_oᵀJ̃_o and Φ = (Σ A_o)⁻¹:
    ν_o = N_o − tr(Φ A_o) (the block's residual degrees of freedom), Λ = Φ [Σ_o (2/ν_o)(A_o − A_o Φ A_o)] Φ,
    Φ_A = cov + 2Λ and Satterthwaite's ν_j = Φ_jj² / Σ_o (Φ A_o Φ)_jj² / ν_o. One block: Λ = 0 and
    ν_j = N − n_q (the textbook Student-t interval). Returns ``{"cov": Φ_A, "dof": ν (per parameter),
    "noise_dof": [ν_o]}``."""
    A = [B.T @ B for B in blocks]
    Phi = np.linalg.pinv(sum(A), rcond=1e-13)
    cov = Phi if cov is None else cov
    nu = [max(float(B.shape[0]) - float(np.trace(Phi @ Ao)), 1.0) for B, Ao in zip(blocks, A)]
    lam_in = sum((2.0 / n) * (Ao - Ao @ Phi @ Ao) for Ao, n in zip(A, nu))
    cov_a = cov + 2.0 * Phi @ lam_in @ Phi
    den = sum((np.diag(Phi @ Ao @ Phi) ** 2) / n for Ao, n in zip(A, nu))
    with np.errstate(divide="ignore", invalid="ignore"):
        dof = np.where(den > 0, np.diag(Phi) ** 2 / np.maximum(den, 1e-300), np.inf)
    return {"cov": cov_a, "dof": np.maximum(dof, 1.0), "noise_dof": nu}


def profile_interval(profile_cost, q_hat: float, c_min: float, half: float, crit: float, lo=-math.inf,
                     hi=math.inf, xtol: float = 1e-3, max_steps: int = 12) -> dict:
    """The profile-likelihood interval {q : 2 (c_p(q) − c_min) ≤ crit} of one coordinate.

    ``profile_cost(q)``: the cost minimised over the other parameters with this one held at q;
    ``half``: the Wald half-width √(crit Φ_jj) (the first trial step; in a linear model, the answer);
    ``lo``/``hi``: the coordinate's bounds. Each end is bracketed by steps of 1, 1.5, 2.25 … half-widths
    out from q_hat and then found by Brent's method on the signed root √(2 Δc) − √crit (nearly linear in q)
    to ``xtol`` half-widths. Returns ``{"lo", "hi", "open": [lo end at its bound, hi end at its bound],
    "evaluations"}``; an end whose profile cannot be evaluated is NaN."""
    from scipy.optimize import brentq

    n_eval = [0]
    root = math.sqrt(crit)

    def g(x):
        n_eval[0] += 1
        c = profile_cost(x)
        return math.sqrt(max(2.0 * (c - c_min), 0.0)) - root if math.isfinite(c) else math.inf

    ends, open_ = [], []
    for sign, bound in ((-1.0, lo), (1.0, hi)):
        inner, step, found, is_open = q_hat, 1.0, math.nan, False
        for _ in range(max_steps):
            x = q_hat + sign * step * half
            if (sign < 0 and x <= bound) or (sign > 0 and x >= bound):
                x = bound
            try:
                gx = g(x)
            except SolverError:
                gx = math.nan
            if not math.isfinite(gx):
                break
            if gx >= 0.0:
                try:
                    found = brentq(lambda y: g(y), min(inner, x), max(inner, x), xtol=xtol * half)
                except (SolverError, ValueError):
                    found = math.nan
                break
            if x == bound:
                found, is_open = bound, True
                break
            inner, step = x, step * 1.5
        ends.append(found)
        open_.append(is_open)
    return {"lo": ends[0], "hi": ends[1], "open": open_, "evaluations": n_eval[0]}


class Calibration:
    """Single-shooting least-squares estimation of ``estimate`` (model parameter names) from a trace.

    Parameters
    ----------
    model : PlantModel
    trace : Trace
    estimate : list of str
        Parameter names (``pump.K_leak``).
    outputs : list of str or None
        Outputs to fit (default: every model output present in the trace among ``default_outputs``).
    schedule : InputSchedule or None
        Inputs when the trace has no input columns.
    start : dict or None
        Start values (SI) of the estimated parameters (default: the model's nominal values).
    p : array or None
        The other parameters (default nominal).
    noise : dict or None
        ``{output: σ [SI]}`` the sensors' noise levels (default: estimated from the data's second
        differences and then from the residuals).
    rtol : float
        CVODES relative tolerance of the states and sensitivities (absolute: rtol/100 on scaled states).
    max_iter : int
        Most Levenberg–Marquardt iterations of each pass.
    max_passes : int
        Most re-weighting passes (each weighted by the previous residuals' noise levels).
    input_hold : str
        How the input columns were sampled: ``left-limit`` (default; what ``hydrogrip simulate --out``
        writes: a row at a step time shows the value *before* the step, so the input on [t_k, t_k+1) is
        row k+1's) or ``sample-and-hold`` (row k's value applies from t_k on).
    on_unidentifiable : str
        ``drop`` (default): fix unidentifiable parameters at their start values and fit the others;
        ``stop``: no fit, the verdict only.
    h_max, dt_max, hessian :
        Accepted and ignored: settings of the multiple-shooting fit this class replaced.
    """

    def __init__(self, model, trace: Trace, estimate, outputs=None, schedule=None, start=None, p=None,
                 initial: str = "rest", input_hold: str = "left-limit",
                 default_outputs=("theta", "dp", "omega", "motor.current"), max_passes: int = 8,
                 noise=None, rtol: float = 1e-8, max_iter: int = 100, on_unidentifiable: str = "drop",
                 profile: bool = False, h_max=None, dt_max=None, hessian=None):
        self.model = model
        self.trace = trace
        if input_hold not in ("left-limit", "sample-and-hold"):
            raise InputError(f"--input-hold '{input_hold}': valid values left-limit, sample-and-hold")
        if initial != "rest":
            raise InputError(f"initial '{initial}': the fit starts from the rest state (valid: rest)")
        if on_unidentifiable not in ("drop", "stop"):
            raise InputError(f"--on-unidentifiable '{on_unidentifiable}': valid values drop, stop")
        if not (1e-12 <= float(rtol) <= 1e-3):
            raise InputError(f"rtol = {rtol:g} (1) is outside its valid range [1e-12, 0.001]")
        self.on_unidentifiable = on_unidentifiable
        self.profile = bool(profile)
        estimate = list(estimate)
        if not estimate:
            raise InputError("--estimate: name at least one parameter (GROUP.NAME)")
        for name in estimate:
            if name not in model.param_names:
                raise InputError(f"--estimate: the model has no parameter '{name}' "
                                 f"(it has: {', '.join(model.param_names)})")
        if len(set(estimate)) != len(estimate):
            raise InputError("--estimate: a parameter is named twice")
        self.estimate = estimate
        if outputs is None:
            outputs = [o for o in default_outputs if o in trace.columns and o in model.output_names]
            if not outputs:
                raise InputError(f"--data '{trace.path}': no measured output among {', '.join(default_outputs)} "
                                 "(name the outputs with --outputs)")
        for o in outputs:
            if o not in model.output_names:
                raise InputError(f"--outputs: the model has no output '{o}' (it has: {', '.join(model.output_names)})")
            if o not in trace.columns:
                raise InputError(f"--data '{trace.path}': missing column for output '{o}' "
                                 f"(expected '{o} [{units.display_unit(model.unit('y', o))}]')")
        self.outputs = list(outputs)
        self.rtol = float(rtol)
        self.max_iter = int(max_iter)
        self.max_passes = int(max(max_passes, 1))
        self.noise_given = None
        if noise:
            for o in noise:
                if o not in self.outputs:
                    raise InputError(f"--noise: '{o}' is not a fitted output (fitted: {', '.join(self.outputs)})")
            missing = [o for o in self.outputs if o not in noise]
            if missing:
                raise InputError(f"--noise: give the noise level of every fitted output (missing: "
                                 f"{', '.join(missing)})")
            for o, v in noise.items():
                if not (math.isfinite(v) and v > 0):
                    raise InputError(f"--noise {o} = {v:g} {model.unit('y', o)} must be > 0")
            self.noise_given = {o: float(noise[o]) for o in self.outputs}
        meas = {o: _column_si(trace, o, model.unit("y", o)) for o in self.outputs}
        for o, v in meas.items():
            if np.sum(np.isfinite(v)) < 2:
                raise InputError(f"--data '{trace.path}': column '{o}' has fewer than two samples")
        # inputs: per interval [t_k, t_k+1) and per sample (the outputs' direct feed-through)
        nu = len(model.inputs)
        t = np.asarray(trace.t, dtype=float)
        U = np.zeros((t.size, nu))
        in_cols = [n for n in model.input_names if n in trace.columns]
        if in_cols:
            for n in model.input_names:
                if n in trace.columns:
                    v = _column_si(trace, n, model.unit("u", n))
                    if np.any(~np.isfinite(v)):
                        raise InputError(f"--data '{trace.path}': input column '{n}' has empty cells")
                    U[:, model.index("u", n)] = v
            U_int = U[1:] if input_hold == "left-limit" else U[:-1]
        elif schedule is not None:
            mid = 0.5 * (t[1:] + t[:-1])
            U_int = np.zeros((t.size - 1, nu))
            for n in model.input_names:
                j = model.index("u", n)
                U[:, j] = schedule.values(n, t)
                U_int[:, j] = schedule.values(n, mid)
        else:
            raise InputError(f"--data '{trace.path}': no input columns ({', '.join(model.input_names)}) and no scene "
                             "schedule to take them from")
        # the time points of the fit: every row with a measured value or an input change (rows with
        # neither, as --decimate leaves, merge into their neighbours' interval)
        anym = np.zeros(t.size, dtype=bool)
        for v in meas.values():
            anym |= np.isfinite(v)
        change = np.zeros(t.size, dtype=bool)
        change[1:-1] = np.any(U_int[1:] != U_int[:-1], axis=1)
        keep = anym | change
        keep[0] = keep[-1] = True
        kept = np.nonzero(keep)[0]
        self.t = t[kept]
        self.U_out = U[kept]
        self.U_int = U_int[kept[:-1]]
        self.meas = {o: v[kept] for o, v in meas.items()}
        self._rows = {o: np.nonzero(np.isfinite(v))[0] for o, v in self.meas.items()}
        self.n_res = int(sum(r.size for r in self._rows.values()))
        # stretches of constant input: [i0, i1] sample indices
        brk = np.nonzero(np.any(self.U_int[1:] != self.U_int[:-1], axis=1))[0] + 1
        edges = np.concatenate([[0], brk, [self.t.size - 1]])
        self.segments = [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]
        self.p_nom = model.p_nominal.copy() if p is None else np.asarray(p, dtype=float).copy()
        self.idx = [model.index("p", n) for n in estimate]
        self.start = np.array([(start or {}).get(n, self.p_nom[i]) for n, i in zip(estimate, self.idx)], dtype=float)
        meta = model.param_meta
        for n, v, i in zip(estimate, self.start, self.idx):
            if not v > 0:
                raise InputError(f"--estimate {n}: the start value is {v:g} {meta[i]['unit']}; the fit works in "
                                 "ln p and needs a start value > 0")
        lo = np.array([max(meta[i]["lo"], 0.0) for i in self.idx])
        hi = np.array([meta[i]["hi"] for i in self.idx])
        with np.errstate(divide="ignore"):
            self.q_lo = np.where(lo > 0, np.log(np.maximum(lo, 1e-300) / self.start), -np.inf)
        self.q_hi = np.log(hi / self.start)
        self.memory_bytes = fit_memory_bytes(self.t.size, model.n_states, len(self.outputs), len(estimate))
        self.counts = {"simulations": 0, "cvodes_steps": 0}
        self._build()

    # ------------------------------------------------------------------------------------------
    def _build(self):
        """The sensitivity DAE, output and rest Functions: built once per (model, estimated parameters,
        outputs) and cached on the model's derived-function owner (repeated fits reuse them)."""
        m = self.model
        self._key = ("calibrate-ss", tuple(self.idx), tuple(self.outputs))
        self._fns = m.derived.get(self._key, self._build_parts)
        self.xnom = self._fns["xnom"]

    def _build_parts(self):
        m = self.model
        nx, nu, nq = m.n_states, len(m.inputs), len(self.idx)
        xnom = np.array([v.nominal for v in m.states], dtype=float)
        xs = ca.SX.sym("xs", nx)
        S = ca.SX.sym("S", nx, nq)
        u = ca.SX.sym("u", nu)
        p = ca.SX.sym("p", m.p.numel())
        c = ca.SX.sym("c", nq)                     # ∂p_j/∂q_j (= p_j for q = ln p)
        T = ca.SX.sym("T")                         # the stretch's duration: normalised time τ = (t − t_a)/T
        x = xs * ca.DM(xnom)
        f = ca.substitute(ca.substitute(m.xdot, m.x, x), ca.vertcat(m.u, m.p), ca.vertcat(u, p)) / ca.DM(xnom)
        fx = ca.jacobian(f, xs)
        fq = ca.jacobian(f, ca.vertcat(*[p[i] for i in self.idx])) @ ca.diag(c)
        Sd = fx @ S + fq
        dae = {"x": ca.vertcat(xs, ca.vec(S)), "p": ca.vertcat(T, u, p, c), "ode": T * ca.vertcat(f, ca.vec(Sd))}
        plain = {"x": xs, "p": ca.vertcat(T, u, p), "ode": T * f}     # the states alone (cost evaluations)
        ysel = [m.index("y", o) for o in self.outputs]
        yall = ca.substitute(ca.substitute(m.y, m.x, x), ca.vertcat(m.u, m.p), ca.vertcat(u, p))
        y = ca.vertcat(*[yall[j] for j in ysel])
        dy = ca.jacobian(y, xs) @ S + ca.jacobian(y, ca.vertcat(*[p[i] for i in self.idx])) @ ca.diag(c)
        yfun = ca.Function("y_sens", [xs, ca.vec(S), u, p, c], [y, ca.vec(dy)])
        yplain = ca.Function("y_plain", [xs, u, p], [y])
        # rest conditions: ẋ = 0 (rows scaled by the states' nominal values), with the balancing state of
        # each conserved quantity (the oil) replaced by its conservation constraint, as the plant's own
        # steady-state solver does
        conserved = [d for d in getattr(m, "_conserved", {}).values() if d.get("balance") is not None]
        drop = {m.state_names.index(d["balance"]) for d in conserved}
        rows = [f[i] for i in range(nx) if i not in drop]
        for d in conserved:
            tot = ca.substitute(ca.substitute(d["total"], m.x, x), m.p, p)
            ref = ca.substitute(ca.SX(d["reference_total"]), m.p, p)
            rows.append((tot - ref) / d["nominal"])
        r = ca.vertcat(*rows)
        rfun = ca.Function("rest_sens", [xs, u, p, c],
                           [r, ca.jacobian(r, xs), ca.jacobian(r, ca.vertcat(*[p[i] for i in self.idx])) @ ca.diag(c)])
        return {"xnom": xnom, "dae": dae, "plain": plain, "y": yfun, "y_plain": yplain, "rest": rfun,
                "integrators": {}, "ymaps": {}}

    def _integrator(self, tau: np.ndarray, rtol=None, sens: bool = True):
        """CVODES of the states and sensitivities on the normalised grid ``tau`` (0 < τ ≤ 1, last 1);
        one per grid (a uniform grid of n points is one key), cached with the model."""
        rtol = self.rtol if rtol is None else float(rtol)
        n = tau.size
        uniform = n == 1 or np.max(np.abs(np.diff(np.concatenate([[0.0], tau])) - 1.0 / n)) < 1e-9 / n
        key = ((n, rtol) if uniform else (tuple(np.round(tau, 12)), rtol)) + (sens,)
        cache = self._fns["integrators"]
        F = cache.get(key)
        if F is None:
            if len(cache) > 256:
                cache.clear()
            grid = (np.arange(1, n + 1) / n).tolist() if uniform else tau.tolist()
            opts = {"reltol": rtol, "abstol": rtol * 1e-2, "max_num_steps": 100000}
            F = cache[key] = ca.integrator("calib_sens" if sens else "calib_plain", "cvodes",
                                           self._fns["dae" if sens else "plain"], 0.0, grid, opts)
        return F

    #: most output points of one CVODES run: CasADi's integrator keeps about 3 kB per output point of its grid
    #: (measured: 625 MB for a 200,000-point grid), so a long stretch is integrated in runs of at most this many
    #: samples, each continuing from the last state (a restart of the BDF history every CHUNK samples)
    CHUNK = 2048

    def _chunks(self):
        out = []
        for a, b in self.segments:
            for c0 in range(a, b, self.CHUNK):
                out.append((c0, min(c0 + self.CHUNK, b)))
        return out

    def _pvec(self, q):
        p = self.p_nom.copy()
        p[self.idx] = self.start * np.exp(q)
        return p

    def simulate(self, q, rtol=None, sens: bool = True):
        """States and outputs with sensitivities at q (ln p/p_start of every estimated parameter):
        ``(Y n_y × N, dY n_y × N × n_q)`` (``sens=False``: the states alone, dY None); raises
        :class:`SolverError` when the model cannot be integrated."""
        m = self.model
        nx, nq = m.n_states, len(self.idx)
        q = np.asarray(q, dtype=float)
        p = self._pvec(q)
        c = p[self.idx]
        u0 = self.U_out[0]
        xs0, Rx, Rq = self._rest(p, c, u0)
        try:
            S0 = -np.linalg.solve(Rx, Rq)
        except np.linalg.LinAlgError:
            raise SolverError("calibrate: the rest conditions are singular at the start of the trace", t=0.0,
                              reason="rest state") from None
        N = self.t.size
        nz = nx * (1 + nq) if sens else nx
        Z = np.empty((nz, N))
        Z[:, 0] = np.concatenate([xs0, S0.T.ravel()])[:nz]
        for a, b in self._chunks():
            T = self.t[b] - self.t[a]
            tau = (self.t[a + 1:b + 1] - self.t[a]) / T
            F = self._integrator(tau, rtol, sens)
            try:
                r = F(x0=Z[:, a], p=np.concatenate([[T], self.U_int[a], p, c] if sens else [[T], self.U_int[a], p]))
            except RuntimeError as e:
                raise SolverError(f"calibrate: CVODES failed between t = {self.t[a]:g} s and {self.t[b]:g} s at "
                                  f"the parameters {self._describe(q)}", t=float(self.t[a]),
                                  reason=str(e).splitlines()[0][:200]) from None
            Z[:, a + 1:b + 1] = np.asarray(r["xf"])
            self.counts["cvodes_steps"] += int(F.stats().get("nsteps", 0))
        self.counts["simulations"] += 1
        if not np.all(np.isfinite(Z)):
            raise SolverError(f"calibrate: no finite trajectory at the parameters {self._describe(q)}", t=None,
                              reason="non-finite states")
        ymap = self._fns["ymaps"].get((N, sens))
        if ymap is None:
            ymap = self._fns["ymaps"][(N, sens)] = self._fns["y" if sens else "y_plain"].map(N)
        if not sens:
            return np.asarray(ymap(Z, self.U_out.T, p)), None
        Y, dY = ymap(Z[:nx], Z[nx:], self.U_out.T, p, c)
        ny = len(self.outputs)
        Y = np.asarray(Y)
        dY = np.asarray(dY).reshape(nq, ny, N).transpose(1, 2, 0)   # vec(dy) stacks columns (one per q_j)
        self._last = {"q": q.copy(), "Z": Z}
        return Y, dY

    def _rest(self, p, c, u0):
        """The rest state (scaled) at the parameters p: Newton on the rest conditions from the last rest
        state (2–3 steps), the plant's own steady-state solver when that does not converge to 1e-12 (or
        the first time). Returns ``(xs0, ∂r/∂x, ∂r/∂q)``."""
        m = self.model
        rest = self._fns["rest"]
        xs = getattr(self, "_xs_rest", None)
        if xs is not None:
            for _ in range(20):
                rr, Rx, Rq = (np.asarray(a) for a in rest(xs, u0, p, c))
                rr = rr.ravel()
                if np.max(np.abs(rr)) < 1e-12:
                    self._xs_rest = xs
                    return xs, Rx, Rq
                try:
                    xs = xs - np.linalg.solve(Rx, rr)
                except np.linalg.LinAlgError:
                    break
                if not np.all(np.isfinite(xs)):
                    break
        act = m.index("u", m.actuator)
        try:
            x0, _ = m.rest_state(float(u0[act]), p=p,
                                 **{n: float(u0[m.index("u", n)]) for n in m.input_names if n != m.actuator})
        except Exception as e:  # noqa: BLE001 - any failure of the rest solver is a failed evaluation
            raise SolverError(f"calibrate: no rest state at the parameters {self._describe(np.log(p[self.idx] / self.start))}"
                              f" ({e})", t=0.0, reason="rest state") from None
        xs = np.asarray(x0, dtype=float) / self.xnom
        _, Rx, Rq = (np.asarray(a) for a in rest(xs, u0, p, c))
        self._xs_rest = xs
        return xs, Rx, Rq

    def _describe(self, q):
        return ", ".join(f"{n} = {v:.4g}" for n, v in zip(self.estimate, self.start * np.exp(q)))

    def residuals(self, q, sigma, sens: bool = True):
        """Whitened residuals r = (y − d)/σ at the measured samples (outputs in order) and their Jacobian
        ∂r/∂q: ``(r, J, raw {output: y − d [SI]})`` (J None with ``sens=False``)."""
        Y, dY = self.simulate(q, sens=sens)
        r, J, raw = [], [], {}
        for j, o in enumerate(self.outputs):
            k = self._rows[o]
            e = Y[j, k] - self.meas[o][k]
            raw[o] = e
            r.append(e / sigma[o])
            if sens:
                J.append(dY[j, k, :] / sigma[o])
        return np.concatenate(r), (np.vstack(J) if sens else None), raw

    def cost(self, theta_s, sigma) -> float:
        """The least-squares cost ½ Σ ((y_o − d_o)/σ_o)² at the scaled parameters ``theta_s`` = p/p_start;
        ``sigma`` {output: SI}: the objective of the fit (and of the derivative-free baselines)."""
        th = np.asarray(theta_s, dtype=float)
        if np.any(th <= 0):
            return float("inf")
        r, _, _ = self.residuals(np.log(th), sigma, sens=False)
        return 0.5 * float(r @ r)

    def data_noise_levels(self) -> dict:
        """σ_o from the data themselves: the noise of a densely sampled smooth signal from its second
        differences (std(Δ²d)/√6, robust: median absolute deviation), ``{output: SI}``."""
        sigma = {}
        for o in self.outputs:
            d = self.meas[o][np.isfinite(self.meas[o])]
            d2 = np.diff(d, 2)
            mad = float(np.median(np.abs(d2 - np.median(d2)))) * 1.4826 / math.sqrt(6.0) if d2.size else 0.0
            sigma[o] = max(mad, float(np.std(d)) * 1e-4, 1e-12)
        return sigma

    def _leverages(self, J) -> dict:
        """``{output: tr H_oo}``, the output's share of the hat matrix H = J (JᵀJ)⁻¹ Jᵀ of the whitened
        Jacobian J (free columns): the parameters' degrees of freedom that output's residuals lose (they sum
        to the number of free parameters)."""
        Fi_inv = np.linalg.pinv(J.T @ J, rcond=1e-13)
        out, a = {}, 0
        for o in self.outputs:
            b = a + self._rows[o].size
            Jo = J[a:b]
            out[o] = float(np.trace(Fi_inv @ (Jo.T @ Jo)))
            a = b
        return out

    def _noise_levels(self, raw, n_free, J=None) -> dict:
        """σ_o from the residuals: σ_o² = RSS_o / (N_o − tr H_oo), H the hat matrix of the whitened Jacobian
        ``J`` (free columns; unbiased to first order); without J, tr H_oo ≈ n_q N_o / N."""
        n_tot = sum(r.size for r in raw.values())
        lev = self._leverages(J) if J is not None else {o: n_free * r.size / n_tot for o, r in raw.items()}
        out = {}
        for o, r in raw.items():
            dof = max(r.size - lev[o], 1.0)
            out[o] = max(float(np.sqrt(np.dot(r, r) / dof)), 1e-15)
        return out

    # ------------------------------------------------------------------------------------------
    def identifiability(self, J) -> dict:
        """Rank, condition, collinearity and the unidentifiable directions of the information F = JᵀJ
        (J = ∂(r/σ)/∂q at the start values), and the parameters to fix (largest weight first)."""
        names = self.estimate
        free = list(range(len(names)))
        report = {"rank": None, "condition_number": None, "collinearity_index": None, "directions": [],
                  "fixed": [], "sd_threshold_ln": IDENT_SD, "null_threshold": IDENT_NULL}

        def analyse(cols):
            Jc = J[:, cols]
            Fi = Jc.T @ Jc
            w, V = np.linalg.eigh(Fi)
            wmax = max(float(w[-1]), 1e-300)
            norms = np.sqrt(np.maximum(np.diag(Fi), 1e-300))
            wn = np.linalg.eigvalsh(Fi / np.outer(norms, norms))
            return w, V, wmax, wn

        first = True
        while free:
            w, V, wmax, wn = analyse(free)
            bad = [k for k in range(len(free)) if w[k] < IDENT_SD ** -2 or w[k] < IDENT_NULL * wmax]
            if first:
                report["rank"] = int(np.sum(w > IDENT_NULL * wmax))
                # None where the information is singular to rounding (an infinite condition)
                report["condition_number"] = float(wmax / w[0]) if w[0] > IDENT_NULL * wmax else None
                report["collinearity_index"] = float(1.0 / math.sqrt(wn[0])) if wn[0] > IDENT_NULL else None
                report["information_eigenvalues"] = [float(v) for v in w]
                for k in bad:
                    v = V[:, k]
                    involved = [names[free[j]] for j in range(len(free)) if abs(v[j]) > 0.1]
                    report["directions"].append({
                        "parameters": involved,
                        "weights": {names[free[j]]: round(float(v[j]), 4) for j in range(len(free))
                                    if abs(v[j]) > 0.1},
                        "sd_ln": float(1.0 / math.sqrt(w[k])) if w[k] > IDENT_NULL * wmax else None,
                        "kind": "null" if w[k] < IDENT_NULL * wmax else "weak"})
                first = False
            if not bad:
                break
            v = V[:, bad[0]]
            j = int(np.argmax(np.abs(v)))
            report["fixed"].append(names[free[j]])
            del free[j]
        report["free"] = [names[k] for k in free]
        return report

    def solve(self, progress_stream=None) -> CalibrationResult:
        t0 = time.perf_counter()
        m = self.model
        names = self.estimate
        nq = len(names)
        q = np.zeros(nq)
        self.history = []
        sigma0 = dict(self.noise_given) if self.noise_given else self.data_noise_levels()
        try:
            r, J, raw = self.residuals(q, sigma0)
            Y2, _ = self.simulate(q, rtol=min(10.0 * self.rtol, 1e-3), sens=False)
        except SolverError as e:
            raise SolverError(f"calibrate: the start values give no trajectory: {e}", t=e.t, reason=e.reason) from None
        # the fit cannot resolve residuals below its own integration error: no noise level below the
        # difference of the outputs at 10× the tolerance (≈ 10× the error at the fit's tolerance)
        self.sigma_numerical = {o: max(float(np.sqrt(np.mean((Y2[j][self._rows[o]] - self.meas[o][self._rows[o]]
                                                               - raw[o]) ** 2))), 1e-300)
                                for j, o in enumerate(self.outputs)}
        self.sigma_floored = [o for o in self.outputs if sigma0[o] < self.sigma_numerical[o]]
        if self.sigma_floored:
            sigma0 = {o: max(v, self.sigma_numerical[o]) for o, v in sigma0.items()}
            r, J, raw = self.residuals(q, sigma0)
        ident = self.identifiability(J)
        free = [names.index(n) for n in ident["free"]]
        unident = sorted({p_ for d in ident["directions"] for p_ in d["parameters"]})
        warnings = []
        if ident["directions"]:
            warnings.append("unidentifiable before the solve: " + "; ".join(
                (" + ".join(f"{v:+.3g} ln {n}" for n, v in d["weights"].items())
                 + (f" (sd {d['sd_ln']:.3g})" if d["sd_ln"] is not None else " (no information)"))
                for d in ident["directions"]) + (f"; fixed at their start values: {', '.join(ident['fixed'])}"
                                                 if ident["fixed"] else ""))
        if not free or (ident["fixed"] and self.on_unidentifiable == "stop"):
            est = [Estimate(n, float(self.start[k]), (float("nan"), float("nan")),
                            m.param_meta[self.idx[k]]["unit"], float(self.start[k]), True) for k, n in enumerate(names)]
            return CalibrationResult(est, {}, unident, {}, {}, False, "unidentifiable", 0,
                                     time.perf_counter() - t0, dict(self.counts), {"q": q}, 0, warnings, ident,
                                     {}, verdict="unidentifiable", memory=self._memory())
        sigma = dict(sigma0)
        passes, it_total, converged, status = 0, 0, False, ""
        weights_used = sigma
        self.passes = []
        for _ in range(self.max_passes):
            passes += 1
            q, r, J, raw, it, converged, status = self._lm(q, free, sigma, progress_stream, it_total,
                                                           start=(J, raw, weights_used))
            it_total += it
            new = {o: max(v, self.sigma_numerical[o])
                   for o, v in self._noise_levels(raw, len(free), J[:, free]).items()}
            self.passes.append({"sigma_used": dict(sigma), "q": q.copy(), "status": status})
            weights_used = sigma
            if self.noise_given:
                break
            change = max(abs(math.log(new[o] / sigma[o])) for o in self.outputs)
            if change < 0.02:
                break
            sigma = new
        if progress_stream is not None:
            progress_stream.write("\n")
            progress_stream.flush()
        sig_res = {o: max(v, self.sigma_numerical[o])
                   for o, v in self._noise_levels(raw, len(free), J[:, free]).items()}
        if self.sigma_floored:
            warnings.append("noise levels of " + ", ".join(self.sigma_floored) + " raised to the fit's integration "
                            "resolution (outputs at 10x rtol): the trace is smoother than the model's numerics")
        sig_final = self.noise_given or sig_res
        # covariance (sandwich when the weights differ from the residuals' levels), intervals
        est, corr, unident2 = self._statistics(J[:, free], q, free, weights_used, sig_final,
                                               known=bool(self.noise_given))
        unident = sorted(set(unident) | set(unident2))
        self.interval_info["linearity"] = self._linearity(est, q, free, weights_used, warnings)
        if self.profile:
            self._profile_all(est, q, free, weights_used, unident, warnings, progress_stream)
        misfit = self.misfit_tests(raw, sigma0, len(free))
        if misfit["warning"]:
            warnings.append(misfit["warning"])
        for k in free:
            if q[k] <= self.q_lo[k] + 1e-9 or q[k] >= self.q_hi[k] - 1e-9 or abs(q[k]) > math.log(1e6):
                warnings.append(f"{names[k]} ended at {self.start[k] * math.exp(q[k]):.4g} "
                                f"{m.param_meta[self.idx[k]]['unit']}: at its bound or 1e6 times from its start "
                                "value (the data push it out of its range: see the misfit tests)")
        if not converged:
            warnings.append(f"the fit did not converge ({status}); the estimates are the last iterate")
        rms = {}
        for o in self.outputs:
            unit = units.display_unit(m.unit("y", o))
            rms[f"{o}_{unit.lower().replace('/', '_per_')}"] = float(np.sqrt(np.mean(units.from_si(raw[o], unit) ** 2)))
        sig_disp = {f"{o}_{units.display_unit(m.unit('y', o)).lower()}":
                    float(units.from_si(s, units.display_unit(m.unit('y', o)))) for o, s in sig_final.items()}
        evals = dict(self.counts)
        return CalibrationResult(est, corr, unident, rms, sig_disp, converged, status, it_total,
                                 time.perf_counter() - t0, evals, {"q": q.copy(), "raw": raw}, passes, warnings,
                                 ident, misfit, verdict="fitted", memory=self._memory(),
                                 intervals=dict(getattr(self, "interval_info", {})))

    def _memory(self):
        return {"estimate_gb": round(self.memory_bytes / 1e9, 6), "time_points": int(self.t.size),
                "residuals": self.n_res}

    #: the Gauss–Newton step below this many standard deviations in every free parameter: converged
    STEP_TOL_SD = 1e-3
    #: … or below this one when no trial step lowers the cost (the cost's numerical resolution)
    STEP_TOL_RESOLUTION_SD = 0.1

    def _rescale(self, J, raw, sigma_from, sigma):
        """Residuals and Jacobian whitened by ``sigma_from`` re-whitened by ``sigma`` (no new simulation)."""
        f = np.concatenate([np.full(self._rows[o].size, sigma_from[o] / sigma[o]) for o in self.outputs])
        r = np.concatenate([raw[o] / sigma[o] for o in self.outputs])
        return r, J * f[:, None]

    def _lm(self, q, free, sigma, stream, it0, start=None):
        """Levenberg–Marquardt in the free coordinates of q, bounds by projection; ``start`` = (J, raw,
        the σ that J is whitened by) at q (from the last pass: no simulation to begin). Returns
        ``(q, r, J, raw, iterations, converged, status)``."""
        q = q.copy()
        if start is None:
            r, J, raw = self.residuals(q, sigma)
        else:
            J0, raw, s_from = start
            r, J = self._rescale(J0, raw, s_from, sigma)
        c = 0.5 * float(r @ r)
        lam = 1e-3
        lo, hi = self.q_lo[free], self.q_hi[free]
        it = 0
        step_sd = float("inf")
        step_norm = float("nan")        # |Δ ln p| of the last accepted step
        while True:
            Jf = J[:, free]
            A = Jf.T @ Jf
            g = Jf.T @ r
            qf = q[free]
            # active bounds: at a bound with the gradient pushing out
            act = ((qf <= lo + 1e-12) & (g > 0)) | ((qf >= hi - 1e-12) & (g < 0))
            ina = ~act
            try:
                A_inv = np.linalg.inv(A[np.ix_(ina, ina)]) if np.any(ina) else np.zeros((0, 0))
            except np.linalg.LinAlgError:
                A_inv = np.linalg.pinv(A[np.ix_(ina, ina)])
            sd = np.sqrt(np.maximum(np.diag(A_inv), 1e-300))
            gn = -A_inv @ g[ina]
            step_sd = float(np.max(np.abs(gn) / sd)) if gn.size else 0.0
            if stream is not None:
                stream.write(f"\rcalibrate: iteration {it0 + it:3d}  objective {c:.8g}  step |Δln p| "
                             f"{step_norm:.3g}  GN step {step_sd:.3g} sd  λ {lam:.1e}   ")
                stream.flush()
            if step_sd < self.STEP_TOL_SD:
                return q, r, J, raw, it, True, f"converged (Gauss-Newton step {step_sd:.2g} sd < {self.STEP_TOL_SD:g})"
            if it >= self.max_iter:
                return q, r, J, raw, it, False, f"iteration limit {self.max_iter} (step {step_sd:.3g} sd)"
            it += 1
            accepted = False
            for _ in range(8):      # λ up to 4⁸ = 65536 times its last value
                Ai = A[np.ix_(ina, ina)]
                delta = np.zeros(len(free))
                delta[ina] = np.linalg.solve(Ai + lam * np.diag(np.maximum(np.diag(Ai), 1e-12)), -g[ina])
                qn = q.copy()
                qn[free] = np.clip(qf + delta, lo, hi)
                dq = qn[free] - qf
                pred = -(g @ dq + 0.5 * dq @ A @ dq)
                try:
                    rn, Jn, rawn = self.residuals(qn, sigma)
                    cn = 0.5 * float(rn @ rn)
                except SolverError:
                    cn = float("inf")
                if cn < c:
                    self.history.append((time.perf_counter(), cn, dict(sigma), time.process_time()))
                    rho = (c - cn) / pred if pred > 0 else 0.0
                    step_norm = float(np.linalg.norm(dq))
                    q, r, J, raw, c = qn, rn, Jn, rawn, cn
                    lam = lam * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3) if rho > 0 else lam
                    lam = max(lam, 1e-12)
                    accepted = True
                    break
                lam *= 4.0
            if not accepted:
                # no trial step lowers the cost: the optimum to the integration's resolution when the
                # Gauss–Newton step is already small (0.1 sd moves an interval's end by 5 % of its half-width)
                ok = step_sd < self.STEP_TOL_RESOLUTION_SD
                return q, r, J, raw, it, ok, (f"no descent step at a Gauss-Newton step of {step_sd:.2g} sd "
                                              + (f"< {self.STEP_TOL_RESOLUTION_SD:g}: converged to the integration's "
                                                 "resolution" if ok else "(not converged)"))

    def _statistics(self, J, q, free, weights_used, sig_final, known: bool):
        """Intervals, correlations and identifiability from J = ∂(r/σ_w)/∂q_free (rows whitened by the
        weights ``weights_used``; ``sig_final``: the noise levels, given (``known``) or estimated from the
        residuals).

        Covariance of q: Φ = (JᵀJ)⁻¹ Jᵀ diag(σ_o²/σ_w,o²) J (JᵀJ)⁻¹, the sandwich of the weighted fit
        ((JᵀJ)⁻¹ when the weights agree with the residuals). Given noise levels: ci95 = value ± z_0.975 √Φ_jj (normal).
        Estimated ones (Kenward & Roger 1997, for variances s_o = σ_o² estimated by RSS_o/ν_o with
        ν_o = N_o − tr H_oo degrees of freedom, Σ linear in s_o so that their second-derivative term
        vanishes): with A_o = J̃_oᵀJ̃_o the information of output o (J̃ whitened by σ_o),
        Φ_A = Φ + 2Λ, Λ = Φ [Σ_o (2/ν_o)(A_o − A_o Φ A_o)] Φ — the variance that the estimated weights add
        to the estimate and take from Φ̂ (zero for a single output) — and a Student-t quantile on
        Satterthwaite's ν_j = Φ_jj² / Σ_o (Φ A_o Φ)_jj² / ν_o (N − n_q for a single output)."""
        from scipy.special import ndtri, stdtrit

        names = self.estimate
        fn = [names[k] for k in free]
        nf = len(free)
        Fi = J.T @ J
        w, V = np.linalg.eigh(Fi)
        wmax = max(float(np.max(w)), 1e-300)
        unident = set()
        for k in range(nf):
            if w[k] < IDENT_NULL * wmax:
                unident.update(fn[j] for j in range(nf) if abs(V[j, k]) > 0.3)
        scale = np.concatenate([np.full(self._rows[o].size, weights_used[o] / sig_final[o]) for o in self.outputs])
        Fi_inv = np.linalg.pinv(Fi, rcond=1e-13)
        cov = Fi_inv @ (J.T @ ((scale ** -2)[:, None] * J)) @ Fi_inv
        Jt = J * scale[:, None]
        self._phi_w = Fi_inv            # (JᵀJ)⁻¹ of the fit's weights: the profile's linear scale
        blocks, a = [], 0
        for o in self.outputs:
            blocks.append(Jt[a:a + self._rows[o].size])
            a += self._rows[o].size
        kr = kenward_roger(blocks, cov)
        nu_o = dict(zip(self.outputs, kr["noise_dof"]))
        if known:
            cov_a = cov
            dof = np.full(nf, np.inf)
            quant = np.full(nf, float(ndtri(0.975)))
            method = "Wald, normal quantile (noise levels given)"
        else:
            cov_a, dof = kr["cov"], kr["dof"]
            quant = np.array([float(stdtrit(d, 0.975)) if np.isfinite(d) else float(ndtri(0.975)) for d in dof])
            method = ("Wald, Kenward-Roger: variance of the estimated noise levels added, Student-t on "
                      "Satterthwaite's degrees of freedom")
        self.interval_info = {"method": method, "level": 0.95,
                              "noise_dof": {o: round(v, 3) for o, v in nu_o.items()}}
        sd = np.sqrt(np.maximum(np.diag(cov_a), 0.0))
        corr = {}
        for i in range(nf):
            corr[fn[i]] = {}
            for j in range(nf):
                cc = float(cov[i, j] / (sd[i] * sd[j])) if sd[i] > 0 and sd[j] > 0 else float("nan")
                corr[fn[i]][fn[j]] = round(cc, 6) if np.isfinite(cc) else None
                if i != j and np.isfinite(cc) and abs(cc) > 0.999:
                    unident.update((fn[i], fn[j]))
        est = []
        for k, n in enumerate(names):
            val = float(self.start[k] * math.exp(q[k]))
            unit = self.model.param_meta[self.idx[k]]["unit"]
            if k not in free:
                est.append(Estimate(n, val, (float("nan"), float("nan")), unit, float(self.start[k]), True))
                continue
            jf = free.index(k)
            half = quant[jf] * sd[jf] * val
            ci = (val - half, val + half) if n not in unident else (float("nan"), float("nan"))
            est.append(Estimate(n, val, ci, unit, float(self.start[k]), sd=float(sd[jf] * val),
                                dof=float(dof[jf]), quantile=float(quant[jf]), interval="wald"))
        self.covariance_q = cov_a
        return est, corr, sorted(unident)

    #: a Wald interval's end whose cost differs from the linear prediction by more than this share of the
    #: half-width (in the signed root √(2Δc), which is linear in q for a linear model): far from linear
    LINEARITY_TOL = 0.1

    def _linearity(self, est, q, free, sigma, warnings) -> dict:
        """How far from linear the fit is at each Wald interval's ends: the cost at q̂ ± h_j d_j (h_j the
        half-width in q, d_j = Φ_w e_j/Φ_w,jj the linearised profile path, the others moved as the
        covariance predicts) against the threshold crit_j that a linear model would reach there exactly.
        Returns ``{name: {"root_ratio": [lo end, hi end], "far_from_linear": bool}}`` with the ratio
        √(2Δc/crit_j) (1 for a linear model; None where the model fails); a ratio off 1 by more than
        :data:`LINEARITY_TOL` warns, pointing to ``--profile``. Two simulations (states alone) a parameter."""
        r0, _, _ = self.residuals(q, sigma, sens=False)
        c_min = 0.5 * float(r0 @ r0)
        Phi, cov_a = self._phi_w, self.covariance_q
        out, far = {}, []
        for jf, k in enumerate(free):
            e = est[k]
            if not (math.isfinite(e.sd) and all(math.isfinite(v) for v in e.ci95)):
                continue
            crit = e.quantile ** 2 * cov_a[jf, jf] / Phi[jf, jf]
            h = e.quantile * math.sqrt(cov_a[jf, jf])
            d = Phi[:, jf] / Phi[jf, jf]
            ratios = []
            for sign in (-1.0, 1.0):
                qq = q.copy()
                qq[free] = np.clip(q[free] + sign * h * d, self.q_lo[free], self.q_hi[free])
                try:
                    r, _, _ = self.residuals(qq, sigma, sens=False)
                    ratios.append(math.sqrt(max(float(r @ r) - 2.0 * c_min, 0.0) / crit))
                except SolverError:
                    ratios.append(None)
            bad = any(v is None or abs(v - 1.0) > self.LINEARITY_TOL for v in ratios)
            out[e.name] = {"root_ratio": [None if v is None else round(v, 4) for v in ratios],
                           "far_from_linear": bool(bad)}
            if bad:
                far.append(e.name + " (" + ", ".join("model fails" if v is None else f"{v:.3g}" for v in ratios) + ")")
        if far and not self.profile:
            warnings.append("far from linear: the cost at the Wald interval's ends is off the linear prediction "
                            f"by more than {100 * self.LINEARITY_TOL:g} % in √(2Δcost/threshold) for "
                            + "; ".join(far) + ": the Wald interval is an approximation there; --profile gives "
                            "the profile-likelihood interval")
        return out

    def _profile_all(self, est, q, free, sigma, unident, warnings, stream):
        """Replace the Wald intervals of the free, identifiable parameters by profile-likelihood intervals
        (:func:`profile_interval`) of the cost weighted by ``sigma`` (the last pass's noise levels), each
        point a Levenberg–Marquardt fit of the other free parameters with this one held, warm-started from
        the last. The threshold crit_j = quantile_j² Φ_A,jj/Φ_jj makes the profile equal the Wald interval
        of the same quantile and covariance in a linear model: the small-sample calibration is the Wald
        interval's, the shape is the cost's."""
        r0, _, _ = self.residuals(q, sigma, sens=False)
        c_min = 0.5 * float(r0 @ r0)
        cov_a = self.covariance_q
        Phi = self._phi_w
        for jf, k in enumerate(free):
            e = est[k]
            if not (math.isfinite(e.sd) and all(math.isfinite(v) for v in e.ci95)):
                continue      # no Wald interval (unidentifiable after the fit): no profile either
            crit = e.quantile ** 2 * cov_a[jf, jf] / Phi[jf, jf]
            others = [i for i in free if i != k]
            warm = {"q": q.copy()}

            def prof(x, k=k, others=others, warm=warm):
                qq = warm["q"].copy()
                qq[k] = x
                if not others:
                    r, _, _ = self.residuals(qq, sigma, sens=False)
                    return 0.5 * float(r @ r)
                qn, r, _, _, _, _, _ = self._lm(qq, others, sigma, None, 0)
                warm["q"] = qn
                return 0.5 * float(r @ r)

            if stream is not None:
                stream.write(f"\rcalibrate: profile of {e.name} ({jf + 1}/{len(free)})" + " " * 30)
                stream.flush()
            half = math.sqrt(crit * Phi[jf, jf])
            pr = profile_interval(prof, float(q[k]), c_min, half, crit, lo=float(self.q_lo[k]),
                                  hi=float(self.q_hi[k]))
            e.ci95_wald = e.ci95
            lo_v = float(self.start[k] * math.exp(pr["lo"])) if math.isfinite(pr["lo"]) else math.nan
            hi_v = float(self.start[k] * math.exp(pr["hi"])) if math.isfinite(pr["hi"]) else math.nan
            e.ci95 = (lo_v, hi_v)
            e.interval = "profile"
            e.profile = {"threshold_2dcost": float(crit), "evaluations": int(pr["evaluations"]),
                         "open_at_bound": [bool(v) for v in pr["open"]]}
            if not (math.isfinite(lo_v) and math.isfinite(hi_v)):
                warnings.append(f"{e.name}: the profile could not be evaluated to one end of its interval "
                                "(the model fails there): that end is unknown")
            elif any(pr["open"]):
                warnings.append(f"{e.name}: the profile stays below its threshold up to the parameter's bound: "
                                "the interval is open there (the data do not bound it)")
        self.interval_info["method"] = ("profile likelihood, threshold from the " + self.interval_info["method"]
                                        + " (equal to it in a linear model)")
        if stream is not None:
            stream.write("\n")
            stream.flush()

    def misfit_tests(self, raw, sigma, n_free) -> dict:
        """χ² of the residuals whitened by the noise model against N − n_q degrees of freedom, and the
        Ljung–Box test of their autocorrelation; the warning when a p-value is below :data:`MISFIT_ALPHA`."""
        from scipy.special import erfc, gammaincc

        def chi2_sf(x, k):
            return float(gammaincc(0.5 * k, 0.5 * x))

        n = sum(r.size for r in raw.values())
        dof = max(n - n_free, 1)
        x2 = float(sum(float(np.dot(raw[o], raw[o])) / sigma[o] ** 2 for o in self.outputs))
        if self.noise_given:
            p_chi2 = chi2_sf(x2, dof)
            source = "given"
        else:
            # σ̂_o² estimated from the second differences: ln(χ²/dof) has variance 2/dof + Σ (N_o/N)² 8/N_o
            var = 2.0 / dof + sum((raw[o].size / n) ** 2 * MAD_D2_VAR / max(raw[o].size, 1) for o in self.outputs)
            p_chi2 = float(0.5 * erfc(math.log(max(x2, 1e-300) / dof) / math.sqrt(2.0 * var)))
            source = "second differences of the data (sampling error included)"
        per = {}
        Q_tot, h_tot = 0.0, 0
        for o in self.outputs:
            e = raw[o] / sigma[o]
            N = e.size
            h = int(min(LJUNG_BOX_LAGS, max(N // 5, 1)))
            ec = e - e.mean()
            den = float(ec @ ec)
            rho = np.array([float(ec[k:] @ ec[:-k]) / den for k in range(1, h + 1)]) if den > 0 else np.zeros(h)
            Q = float(N * (N + 2) * np.sum(rho ** 2 / (N - np.arange(1, h + 1))))
            per[o] = {"Q": Q, "lags": h, "p_value": chi2_sf(Q, h), "lag1_autocorrelation": float(rho[0])}
            Q_tot += Q
            h_tot += h
        p_lb = chi2_sf(Q_tot, h_tot)
        out = {"chi2": x2, "dof": dof, "chi2_per_dof": x2 / dof, "p_value_chi2": p_chi2, "noise_model": source,
               "ljung_box": {"Q": Q_tot, "lags": h_tot, "p_value": p_lb, "per_output": per},
               "alpha": MISFIT_ALPHA, "warning": ""}
        bad = []
        if p_chi2 < MISFIT_ALPHA:
            bad.append(f"χ²/dof = {x2 / dof:.3g} (p = {p_chi2:.2g})")
        if p_lb < MISFIT_ALPHA:
            bad.append(f"residuals autocorrelated (Ljung–Box Q = {Q_tot:.4g} on {h_tot} lags, p = {p_lb:.2g})")
        if bad:
            out["warning"] = ("misfit: " + "; ".join(bad) + f" (α = {MISFIT_ALPHA:g}): the model does not describe "
                              "the trace within its noise (a wrong fixed parameter, a missing effect, or a local "
                              "minimum); the intervals assume it does")
        out["misfit"] = bool(bad)
        return out

    def fitted_outputs(self, q) -> dict:
        """``{output: model output at every time point [SI]}`` at q."""
        Y, _ = self.simulate(np.asarray(q, dtype=float))
        return {o: Y[j] for j, o in enumerate(self.outputs)}


def calibrate(model, trace, estimate, **kw) -> CalibrationResult:
    """Build and solve a :class:`Calibration` (see there)."""
    progress = kw.pop("progress_stream", None)
    return Calibration(model, trace, estimate, **kw).solve(progress)


def plots(cal: Calibration, res: CalibrationResult, folder: str) -> list[str]:
    """Fit against data and residuals, one panel per fitted output."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hydrogrip.dynamics.simulate import write_atomic

    os.makedirs(folder, exist_ok=True)
    fitted = cal.fitted_outputs(res.fit["q"])
    n = len(cal.outputs)
    fig, axes = plt.subplots(2, n, figsize=(3.6 * n, 4.6), squeeze=False, sharex="col")
    for j, o in enumerate(cal.outputs):
        unit = units.display_unit(cal.model.unit("y", o))
        k = cal._rows[o]
        yo = units.from_si(fitted[o], unit)
        d = units.from_si(cal.meas[o][k], unit)
        ax = axes[0][j]
        ax.plot(cal.t[k], d, ".", ms=2, color="0.5", label="data")
        ax.plot(cal.t, yo, "-", lw=1, label="fit")
        ax.set_ylabel(f"{o} [{unit}]")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        axr = axes[1][j]
        axr.plot(cal.t[k], yo[k] - d, ".", ms=2)
        axr.axhline(0.0, color="k", lw=0.6)
        axr.set_ylabel(f"residual [{unit}]")
        axr.set_xlabel("t [s]")
        axr.grid(alpha=0.3)
    fig.tight_layout()
    path = os.path.join(folder, "calibration_fit.png")
    write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=90), mode="wb")
    plt.close(fig)
    return [path]


#: noise levels of the synthetic traces [SI]: flex sensor θ 0.2°, pressure sensor 10 kPa, current 20 mA
SYNTHETIC_NOISE = {"theta": math.radians(0.2), "dp": 1.0e4, "motor.current": 0.02, "omega": 1.0}


def synthetic_trace(scene: str, truth: dict, *, t_end: float, dt: float, seed: int, fidelity=None,
                    outputs=("theta", "dp"), noise=None, push=None, rtol: float = 1e-10, models=None, args=None,
                    overrides=None, inputs=None):
    """A trace of ``scene`` simulated (CVODES, rtol 1e-10) with the parameters ``truth`` ({name: SI}) plus
    Gaussian noise (:data:`SYNTHETIC_NOISE` unless ``noise``), sampled every ``dt`` [s].

    ``push`` = (t_on [s], t_off [s], F [N]) adds a downward push F_d on the object (payload-hold).
    Returns ``(model, Trace, SimResult)``; the model is the scene's at ``fidelity`` with nominal parameters.
    ``models`` = (model, truth_model) from an earlier call reuses both (repeated seeds). ``args``: scene
    arguments (``{"dp_target": 0.5e6}``). ``overrides``: component levels (``"object=weight-contact"``).
    ``inputs``: ``{input: [(t [s], value [SI]), …]}`` replaces the scene's schedule of those inputs
    (steps held until the next breakpoint).
    """
    from hydrogrip import scenes
    from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, simulate

    sc = scenes.get(scene)
    a, params = scenes.resolve_args(sc, dict(args or {}))
    if models is None:
        model = scenes.build_model(sc, fidelity, overrides, params)
        # the scene's initial state and schedule at the true parameters
        tm = scenes.build_model(sc, fidelity, overrides, params.with_overrides(dict(truth)))
    else:
        model, tm = models
    p = model.param_vector(truth)
    x0, sched = sc.setup(tm, a)
    spec = dict(sched.spec)
    for n, v in (inputs or {}).items():
        if n not in model.input_names:
            raise InputError(f"synthetic_trace: the model has no input '{n}' (it has: {', '.join(model.input_names)})")
        spec[n] = [(float(t_), float(u_)) for t_, u_ in v]
    if push is not None:
        t_on, t_off, F = push
        spec["F_d"] = [(0.0, 0.0), (float(t_on), float(F)), (float(t_off), 0.0)]
    res = simulate(tm, x0, InputSchedule(spec), t_end, SimOptions(rtol=rtol, atol=rtol * 1e-2, dt_out=dt), p=p)
    rng = np.random.default_rng(seed)
    noise = dict(SYNTHETIC_NOISE, **(noise or {}))
    cols = {}
    for o in outputs:
        y = res.output(o)
        cols[o] = (model.unit("y", o), y + rng.normal(0.0, noise[o], y.size))
    for n in model.input_names:
        cols[n] = (model.unit("u", n), res.u[:, model.index("u", n)])
    synthetic_trace.last_models = (model, tm)
    return model, Trace(t=res.t.copy(), columns=cols, path=f"synthetic {scene} seed {seed}"), res


def write_trace_csv(trace: Trace, path) -> None:
    """Write a trace as CSV in display units (``theta [deg]``, ``dp [MPa]``), atomically; empty cells where
    a sample was not taken. :func:`read_trace` reads it back."""
    from hydrogrip.dynamics.simulate import write_atomic

    names = list(trace.columns)
    disp = {n: units.display_unit(trace.columns[n][0]) for n in names}

    def writer(f):
        w = csv.writer(f)
        w.writerow(["t [s]"] + [f"{n} [{disp[n]}]" for n in names])
        for k in range(trace.t.size):
            row = [f"{trace.t[k]:.10g}"]
            for n in names:
                v = trace.columns[n][1][k]
                row.append("" if not np.isfinite(v) else f"{units.from_si(v, disp[n]):.10g}")
            w.writerow(row)

    write_atomic(path, writer)
