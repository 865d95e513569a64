"""Monte Carlo over the plant's parameter estimates: how likely is the object to drop?

A study samples the parameters that docs/model.md §8 marks as *estimates* from stated distributions
(seeded), runs the closed-loop scene (``disturbance``: the 2 kg ball held at θ_ref = 60°, then a push) once
per sample with the **nominal** controller (the controller does not know the true plant: gains, f(θ)
feedforward and friction compensation stay nominal), and reports the outcome statistics with confidence
intervals. Runs go through the batch engine (:mod:`hydrogrip.controllers.batch`: serial, local processes
or Dask, a progress bar and a resumable result file).

Per run (SI in, display units in the key): the plant starts at its own exact steady state at θ_ref
(with the sampled parameters) and a bumpless controller state; then

* ``status``: ``ok``; ``cannot_hold`` (no steady state at θ_ref with these parameters, or it needs more
  current/pressure than the drive/controller may give — the ball cannot be held at all); ``solver_failed``
  (the steady-state Newton solve did not converge: no verdict; counted and left out of the statistics);
  ``unstable``
  (non-finite, oscillating (:func:`~hydrogrip.controllers.metrics.response_metrics`), or a state left its
  declared bounds, e.g. the reservoir emptied);
* ``held``: the object stays gripped over the whole run. With the ball as a **body** (``object=body``, the
  default of a study: :func:`study_problem`) it is the body's own drop event
  (:func:`hydrogrip.object_report.drop_event`, the scene JSON's ``object.held`` / ``object.dropped_at_s``:
  the ball's centre more than one radius below the lowest tip end); ``dropped_at_s`` [s] is when the last
  pad let go and ``slip_mm`` the largest accumulated slip over the pads. With ``object=weight-contact`` the
  object cannot move, and the only verdict is the **proxy** "friction margin at the fingertips
  ``min_friction_margin_n ≥ 0`` at every sample" (a stable run; unstable runs count as dropped there).
  ``outcome_source`` says which (``body`` or ``proxy``), and every run also carries the proxy as the
  labelled secondary column ``margin_negative`` (the margin went below 0 N at some sample);
* ``dropped`` = not held; a ``cannot_hold`` run counts as dropped, an ``unstable`` body run (not settled,
  or a state left its bounds) counts by its drop event when the run finished, else as dropped;
* ``dip_deg`` (largest |θ − θ_ref| after the push starts), ``recovery_s`` (until |θ − θ_ref| stays within
  0.5°; inf if never), ``peak_dp_mpa``, ``min_margin_n``, ``final_error_deg``, ``within_limits`` (Δp,
  current and drive voltage within the controller's limits).

The body runs are integrated by the closed loop's ``fixed`` engine with its error control
(:func:`hydrogrip.controllers.loop.run_closed_loop`, RK4 substeps doubled where the sample's step-doubling
estimate asks for it: sliding and a falling ball are stiffer than the hold); the weight-contact runs by
the compiled batch loop (:func:`~hydrogrip.controllers.loop.run_batch`) with the substeps of the start.

Statistics (:func:`summarize`): the drop probability with Wilson and Clopper–Pearson intervals
(:func:`wilson_interval`, :func:`clopper_pearson_interval`), distribution-free confidence intervals of
the 5/50/95 % quantiles of dip, recovery, peak Δp and margin (:func:`quantile_interval`, order statistics),
and Spearman rank correlations of each outcome with each varied parameter.

Distributions (:func:`parse_vary`), SI values; ``nom`` stands for the parameter's nominal value:
``uniform:LO:HI``, ``loguniform:LO:HI``, ``normal:MEAN:SD``, ``lognormal:MEDIAN:SIGMA`` (σ of ln x),
``triangular:LO:MODE:HI``. Every sample must lie in the parameter's valid range (else an error naming it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydrogrip.controllers.sweep import SweepProblem
from hydrogrip.dynamics.errors import HydrogripError, InputError, SolverError

__all__ = ["DISTRIBUTIONS", "SCENES", "COLUMNS", "OBJECTS", "OUTCOMES", "Dist", "estimates", "parse_vary", "draw",
           "MonteCarloProblem", "prepare", "run_chunk", "study_model", "study_problem", "run_study",
           "wilson_interval", "clopper_pearson_interval", "quantile_interval", "summarize", "summary_text",
           "short_title", "param_units", "plots", "rows_csv"]

DISTRIBUTIONS = {"uniform": 2, "loguniform": 2, "normal": 2, "lognormal": 2, "triangular": 3}
SCENES = ("disturbance", "horizontal-disturbance")
#: outcome columns: (key, header with unit)
COLUMNS = (("run", "run"), ("status", "status"), ("held", "held"), ("dropped", "dropped"),
           ("outcome_source", "held/dropped from"), ("dropped_at_s", "dropped_at [s]"), ("slip_mm", "slip [mm]"),
           ("dip_deg", "dip [deg]"), ("recovery_s", "recovery [s]"), ("peak_dp_mpa", "peak_dp [MPa]"),
           ("min_margin_n", "min_friction_margin [N]"),
           ("margin_negative", "proxy: friction margin < 0 at some sample"), ("within_limits", "within_limits"),
           ("final_error_deg", "final_error [deg]"), ("substeps", "substeps"))
#: object levels a study can run at
OBJECTS = ("body", "weight-contact")
OUTCOMES = (("dip_deg", "angle dip after the push [deg]"), ("recovery_s", "recovery time [s]"),
            ("peak_dp_mpa", "peak Δp [MPa]"), ("min_margin_n", "min friction margin [N]"),
            ("slip_mm", "largest slip over the pads [mm]"))


# --------------------------------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Dist:
    """One parameter's distribution (SI)."""

    name: str          # model parameter, GROUP.NAME
    kind: str          # a key of DISTRIBUTIONS
    args: tuple        # floats

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        a = self.args
        if self.kind == "uniform":
            return rng.uniform(a[0], a[1], n)
        if self.kind == "loguniform":
            return np.exp(rng.uniform(math.log(a[0]), math.log(a[1]), n))
        if self.kind == "normal":
            return rng.normal(a[0], a[1], n)
        if self.kind == "lognormal":
            return a[0] * np.exp(rng.normal(0.0, a[1], n))
        return rng.triangular(a[0], a[1], a[2], n)

    def describe(self) -> str:
        return f"{self.name}={self.kind}:" + ":".join(f"{v:g}" for v in self.args)


def _param_meta(model, name: str) -> dict:
    if name not in model.param_names:
        group, _, field = name.partition(".")
        ps = getattr(model.params, group, None) if group in getattr(model.params, "GROUPS", ()) else None
        if ps is not None and field in type(ps).names():
            fid = ", ".join(f"{k}={v}" for k, v in model.fidelity.as_dict().items())
            raise InputError(f"--vary: parameter '{name}' does not enter this model's equations at this fidelity "
                             f"({fid}); varying it would change nothing")
        groups = sorted({n.split(".")[0] for n in model.param_names})
        raise InputError(f"--vary: unknown parameter '{name}' (use GROUP.NAME; groups: {', '.join(groups)})")
    return model.param_meta[model.param_names.index(name)]


def estimates(model) -> list[str]:
    """The model's parameters marked as estimates that enter its equations (docs/model.md §8)."""
    import casadi as ca

    expr = ca.vertcat(model.xdot, model.y)
    out = []
    for i, (n, m) in enumerate(zip(model.param_names, model.param_meta)):
        if m.get("estimate") and ca.depends_on(expr, model.p[i]):
            out.append(n)
    return out


def parse_vary(texts, model) -> list[Dist]:
    """``["pump.K_leak=lognormal:nom:0.5,oil.alpha0=uniform:0.001:0.02", ...]`` → distributions.

    Each parameter must be an estimate of this model that enters its equations, named once; the arguments
    must be finite numbers (or ``nom``) with LO < HI, SD/SIGMA > 0, LO ≤ MODE ≤ HI, and bounded supports must
    lie in the parameter's valid range.
    """
    usable = set(estimates(model))
    out: list[Dist] = []
    for text in texts:
        for part in [s.strip() for s in str(text).split(",") if s.strip()]:
            if "=" not in part:
                raise InputError(f"--vary '{part}': use GROUP.NAME=DIST:A:B (e.g. pump.K_leak=lognormal:nom:0.5)")
            name, spec = (s.strip() for s in part.split("=", 1))
            meta = _param_meta(model, name)
            unit = meta["unit"]
            if name not in usable:
                why = "is not an estimate (its value is published or measured; see docs/model.md §8)" \
                    if not meta.get("estimate") else "does not enter this model's equations at this fidelity"
                raise InputError(f"--vary: parameter '{name}' {why}; estimates you can vary here: "
                                 f"{', '.join(sorted(usable))}")
            if any(d.name == name for d in out):
                raise InputError(f"--vary: parameter '{name}' is given twice")
            bits = spec.split(":")
            kind = bits[0].strip().lower()
            if kind not in DISTRIBUTIONS:
                raise InputError(f"--vary {name}: unknown distribution '{kind}' (valid: {', '.join(DISTRIBUTIONS)})")
            if len(bits) - 1 != DISTRIBUTIONS[kind]:
                raise InputError(f"--vary {name}: '{kind}' takes {DISTRIBUTIONS[kind]} numbers after the name "
                                 f"(got '{spec}')")
            nom = float(model.p_nominal[model.param_names.index(name)])
            args = []
            for b in bits[1:]:
                b = b.strip()
                try:
                    v = nom if b.lower() == "nom" else float(b)
                except ValueError:
                    raise InputError(f"--vary {name}: '{b}' is not a number [{unit}] or 'nom'") from None
                if not math.isfinite(v):
                    raise InputError(f"--vary {name}: '{b}' must be finite [{unit}]")
                args.append(v)
            _check_dist(name, kind, args, meta)
            out.append(Dist(name, kind, tuple(args)))
    if not out:
        raise InputError("--vary: give at least one parameter distribution")
    return out


def _in_range(v: float, meta: dict) -> bool:
    lo_ok = v > meta["lo"] if meta.get("lo_open") else v >= meta["lo"]
    return lo_ok and v <= meta["hi"]


def _range_text(meta: dict) -> str:
    return f"{'(' if meta.get('lo_open') else '['}{meta['lo']:g}, {meta['hi']:g}] {meta['unit']}"


def _check_dist(name, kind, a, meta):
    unit = meta["unit"]
    if kind in ("uniform", "loguniform") and not a[0] < a[1]:
        raise InputError(f"--vary {name}: {kind} needs LO < HI (got {a[0]:g}, {a[1]:g} {unit})")
    if kind == "loguniform" and a[0] <= 0:
        raise InputError(f"--vary {name}: loguniform needs LO > 0 {unit}")
    if kind in ("normal", "lognormal") and not a[1] > 0:
        raise InputError(f"--vary {name}: {kind} needs a spread > 0 (got {a[1]:g})")
    if kind == "lognormal" and a[0] <= 0:
        raise InputError(f"--vary {name}: lognormal needs a median > 0 {unit}")
    if kind == "triangular" and not (a[0] <= a[1] <= a[2] and a[0] < a[2]):
        raise InputError(f"--vary {name}: triangular needs LO <= MODE <= HI, LO < HI (got {a} {unit})")
    bounded = (a[0], a[-1]) if kind in ("uniform", "loguniform", "triangular") else None
    if bounded and not (_in_range(bounded[0], meta) and _in_range(bounded[1], meta)):
        raise InputError(f"--vary {name}: support [{bounded[0]:g}, {bounded[1]:g}] {unit} leaves the parameter's "
                         f"valid range {_range_text(meta)}")


def draw(dists: list[Dist], n: int, seed: int, model) -> np.ndarray:
    """Samples (n × len(dists), SI), reproducible from ``seed``; every value checked against its range."""
    rng = np.random.default_rng(seed)
    S = np.column_stack([d.sample(rng, n) for d in dists])
    for j, d in enumerate(dists):
        meta = _param_meta(model, d.name)
        bad = [v for v in S[:, j] if not _in_range(float(v), meta)]
        if bad:
            raise InputError(f"--vary {d.describe()}: {len(bad)} of {n} samples (e.g. {bad[0]:g} {meta['unit']}) "
                             f"fall outside the valid range {_range_text(meta)}; narrow the distribution")
    return S


# --------------------------------------------------------------------------------------------- the runs
@dataclass(frozen=True)
class MonteCarloProblem:
    """What every run shares (picklable): the closed-loop scene, the angle gains and the varied names."""

    base: SweepProblem
    kp: float                 # angle loop [Pa/rad]
    ki: float                 # [Pa/(rad·s)]
    names: tuple              # varied parameters, GROUP.NAME


_CACHE: dict = {}


def _setup(problem: MonteCarloProblem):
    from hydrogrip.controllers.control_law import AngleGains, Controller
    from hydrogrip.dynamics.plant import PlantModel

    b = problem.base
    key = (b.fidelity, b.params, b.system)
    hit = _CACHE.get("model")
    if hit is None or hit[0] != key:
        _CACHE.clear()
        _CACHE["model"] = hit = (key, PlantModel(b.fidelity, b.params, system=b.system))
    model = hit[1]
    ck = ("ctrl", b.pressure, b.limits, b.anti_windup, b.structure, problem.kp, problem.ki)
    ctrl = _CACHE.get(ck)
    if ctrl is None:
        ctrl = _CACHE[ck] = Controller(model, AngleGains(kp=problem.kp, ki=problem.ki), b.pressure, b.limits,
                                       anti_windup=b.anti_windup, structure=b.structure)
    return model, ctrl


def prepare(problem: MonteCarloProblem) -> None:
    """Build the plant and compile its closed loop in this process (inherited by forked workers): the batch
    loop at the problem's substeps (weight-contact), or the error-controlled sample at the substeps of the
    nominal start (body; a run that doubles them compiles, or loads from the disk cache, the next one)."""
    from hydrogrip.controllers.loop import LoopOptions, horizon_loop, _want_compiled

    model, ctrl = _setup(problem)
    if not _want_compiled("auto"):
        return
    if problem.base.fidelity.object == "body":
        horizon_loop(model, ctrl, problem.base.substeps, LoopOptions().tol)
    else:
        horizon_loop(model, ctrl, problem.base.substeps)


def _base_row(index, names, values) -> dict:
    nan = float("nan")
    row = {"run": int(index)}
    for n, v in zip(names, values):
        row[n] = float(v)
    row.update(status="ok", held=False, dropped=True, outcome_source="proxy", dropped_at_s=nan, slip_mm=nan,
               dip_deg=nan, recovery_s=nan, peak_dp_mpa=nan, min_margin_n=nan, margin_negative=False,
               within_limits=False, final_error_deg=nan, substeps=0, reason="")
    return row


def _outcomes(m: dict) -> dict:
    return {"dip_deg": m["max_angle_deviation_deg"], "recovery_s": m["recovery_time_s"],
            "peak_dp_mpa": m["peak_dp_mpa"], "min_margin_n": m["min_friction_margin_n"],
            "margin_negative": bool(m["min_friction_margin_n"] < 0.0), "within_limits": bool(m["within_limits"]),
            "final_error_deg": m["final_angle_error_deg"]}


def _run_body(model, ctrl, b, x0, xc0, p, row) -> dict:
    """One run with the ball as a body: the closed loop with error control, the body's drop event."""
    from hydrogrip.controllers.loop import LoopOptions, run_closed_loop
    from hydrogrip.controllers.metrics import response_metrics
    from hydrogrip.object_report import object_report

    row["outcome_source"] = "body"
    try:
        cl = run_closed_loop(model, ctrl, x0, xc0, b.schedule, b.t_end, LoopOptions(engine="fixed"), p=p)
    except SolverError as e:
        # the error control's step limit: the integrator gave up, no verdict; anything else (NaN, a state
        # out of its bounds, divergence) is an unstable run, counted as dropped
        failed = str(getattr(e, "reason", "")).startswith("error control")
        return {**row, "status": "solver_failed" if failed else "unstable", "dropped": not failed,
                "reason": str(e)[:200]}
    res = cl.result
    m = response_metrics(res.t, res.output("theta"), cl.signals["theta_ref"], res.output("dp"), cl.signals["P_unsat"],
                         res.output("slip_margin"), b.t0, ctrl.params.p_limit,
                         current=res.output("motor.current"),
                         voltage=res.output("motor.voltage") if "motor.voltage" in model.output_names else None,
                         i_limit=min(ctrl.params.i_limit, model.params.motor.i_max), v_supply=ctrl.params.v_supply)
    rep = object_report(model, res)
    held = bool(rep["held"])
    settled = bool(m["settled"]) and bool(np.all(np.isfinite(res.x)))
    return {**row, **_outcomes(m), "status": "ok" if settled else "unstable", "held": held, "dropped": not held,
            "dropped_at_s": float("nan") if rep["dropped_at_s"] is None else float(rep["dropped_at_s"]),
            "slip_mm": float(rep["slip_mm"]), "substeps": int(cl.stats["substeps"]),
            "reason": "" if settled else str(m["verdict"])[:200]}


def _run_weight(model, ctrl, problem, b, x0, u0, xc0, p, row) -> dict:
    """One run with the weight-contact object (it cannot move): the compiled batch loop, the proxy verdict."""
    from hydrogrip.controllers.loop import LoopOptions, auto_substeps, run_batch
    from hydrogrip.controllers.metrics import response_metrics

    nsub = max(int(b.substeps or 1), auto_substeps(model, x0, u0, ctrl.dt, p))
    try:
        r = run_batch(model, ctrl, x0, xc0, b.schedule, b.t_end, [(problem.kp, problem.ki)],
                      LoopOptions(engine="fixed", substeps=nsub), p=p)[0]
    except HydrogripError as e:
        return {**row, "status": "unstable", "substeps": nsub, "reason": str(e)[:200]}
    m = response_metrics(r["t"], r["theta"], r["theta_ref"], r["dp"], r["P_unsat"], r["slip_margin"], b.t0,
                         ctrl.params.p_limit)
    stable = bool(m["stable"] and r["finite"] and r["in_domain"])
    held = bool(m["min_friction_margin_n"] >= 0.0 and stable)
    return {**row, **_outcomes(m), "status": "ok" if stable else "unstable", "held": held, "dropped": not held,
            "substeps": nsub}


def run_chunk(problem: MonteCarloProblem, items: list) -> list[dict]:
    """Runs ``[[index, [v1, v2, ...]], ...]`` (values SI, in ``problem.names`` order) → outcome rows."""
    model, ctrl = _setup(problem)
    b = problem.base
    body = b.fidelity.object == "body"
    rows = []
    for index, values in items:
        row = _base_row(index, problem.names, values)
        if body:
            row["outcome_source"] = "body"
        p = model.param_vector(dict(zip(problem.names, values)))
        try:
            x0, u0 = model.operating_point(b.theta_start, p=p)
            i0 = float(u0[model.index("u", model.actuator)])
            if abs(i0) > ctrl.params.i_limit:
                raise InputError(f"holding needs {i0:.3g} A, above the controller's limit {ctrl.params.i_limit:g} A")
            xc0 = ctrl.steady_state(x0, u0, b.theta_start, p=p)
        except SolverError as e:  # Newton did not converge: no verdict (reported, left out of the statistics)
            rows.append({**row, "status": "solver_failed", "dropped": False, "reason": str(e)[:200]})
            continue
        except HydrogripError as e:
            rows.append({**row, "status": "cannot_hold", "reason": str(e)[:200]})
            continue
        if body:
            rows.append(_run_body(model, ctrl, b, x0, xc0, p, row))
        else:
            rows.append(_run_weight(model, ctrl, problem, b, x0, u0, xc0, p, row))
    return rows


def study_model(scene: str = "disturbance", *, object: str = "body", fidelity=None, params=None, system=None,
                levels=None):
    """The plant a study of ``scene`` runs (the scene's fidelity with the object level asked for explicitly,
    never the scene's default object) — the model whose estimates :func:`parse_vary` accepts."""
    from hydrogrip import scenes

    _check_scene_object(scene, object)
    return scenes.build_model(scenes.get(scene), fidelity, {**(levels or {}), "object": object}, params, system)


def _check_scene_object(scene, object):
    if scene not in SCENES:
        raise InputError(f"--scene '{scene}': Monte Carlo of the drop question needs a hold-and-push scene "
                         f"({', '.join(SCENES)})")
    if object not in OBJECTS:
        raise InputError(f"--object '{object}' is not an object level a study can run at (valid: "
                         f"{', '.join(OBJECTS)}; 'body' gives the ball's own drop event)")


def study_problem(scene: str = "disturbance", *, names, object: str = "body", kp=None, ki=None, fidelity=None,
                  params=None, t_end=None, system=None, levels=None, **args) -> MonteCarloProblem:
    """The :class:`MonteCarloProblem` of a closed-loop hold-and-push scene with its arguments, at the object
    level ``object`` (``body``: the ball's own drop event; ``weight-contact``: the friction-margin proxy),
    asked for explicitly whatever the scene's default object level is."""
    from hydrogrip.closed_loop import TUNED, sweep_problem
    from hydrogrip.controllers.sweep import resolve_substeps

    _check_scene_object(scene, object)
    base = resolve_substeps(sweep_problem(scene, fidelity=fidelity, overrides={**(levels or {}), "object": object},
                                          params=params, t_end=t_end, system=system, **args))
    kp = TUNED["kp"] if kp is None else float(kp)
    ki = TUNED["ki"] if ki is None else float(ki)
    for nm, v, unit in (("--kp", kp, "Pa/rad"), ("--ki", ki, "Pa/(rad.s)")):
        if not (math.isfinite(v) and 0 <= v <= 1e12):
            raise InputError(f"{nm} = {v:g} {unit} is outside its valid range [0, 1e12] {unit}")
    return MonteCarloProblem(base, kp, ki, tuple(names))


def run_study(problem: MonteCarloProblem, samples: np.ndarray, **kw) -> tuple[list[dict], dict]:
    """All runs through the batch engine (keywords of :func:`hydrogrip.controllers.batch.run_study`)."""
    from hydrogrip.controllers import batch

    items = [[i, [float(v) for v in s]] for i, s in enumerate(np.atleast_2d(samples))]
    kw.setdefault("label", "montecarlo")
    return batch.run_study(run_chunk, problem, items, prepare=prepare, **kw)


# --------------------------------------------------------------------------------------------- statistics
def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (two-sided, ``confidence``)."""
    from scipy.special import ndtri

    _check_kn(k, n, confidence)
    z = float(ndtri(0.5 + confidence / 2))
    ph = k / n
    den = 1 + z * z / n
    c = (ph + z * z / (2 * n)) / den
    h = z * math.sqrt(ph * (1 - ph) / n + z * z / (4 * n * n)) / den
    return max(0.0, c - h), min(1.0, c + h)


def clopper_pearson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper–Pearson ('exact') interval: the Beta quantiles ``B(α/2; k, n−k+1)``, ``B(1−α/2; k+1, n−k)``."""
    from scipy.special import betaincinv

    _check_kn(k, n, confidence)
    a = 1 - confidence
    lo = 0.0 if k == 0 else float(betaincinv(k, n - k + 1, a / 2))
    hi = 1.0 if k == n else float(betaincinv(k + 1, n - k, 1 - a / 2))
    return lo, hi


def _check_kn(k, n, confidence):
    if not (isinstance(n, (int, np.integer)) and n >= 1 and 0 <= k <= n):
        raise InputError(f"binomial interval needs 0 <= k <= n, n >= 1 (got k = {k}, n = {n})")
    if not 0 < confidence < 1:
        raise InputError(f"confidence = {confidence:g} must be in (0, 1)")


def quantile_interval(x, q: float, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(estimate, lo, hi)`` of the q-quantile of a sample: the estimate is the order statistic
    ``x_(⌈nq⌉)``; the interval ``[x_(l), x_(u)]`` is distribution-free, with ranks from the binomial
    B(n, q) tails: ``l`` the largest rank with P(B ≤ l − 1) ≤ α/2 and ``u`` the smallest with P(B ≥ u) ≤ α/2
    (so P(x_(l) ≤ ξ_q ≤ x_(u)) ≥ confidence); a bound that the sample cannot give is ∓inf."""
    from scipy.stats import binom

    x = np.sort(np.asarray(x, dtype=float))
    x = x[~np.isnan(x)]
    n = x.size
    if n == 0:
        return (float("nan"),) * 3
    a = 1 - confidence
    est = float(x[max(0, math.ceil(n * q) - 1)])
    # lower rank l (1-based): P(B <= l-1) <= a/2  <=>  l-1 <= ppf-ish; search directly
    ks = np.arange(0, n + 1)
    cdf = binom.cdf(ks, n, q)               # P(B <= k)
    ok_lo = np.nonzero(cdf <= a / 2)[0]     # k = l - 1 candidates
    lo = float(x[ok_lo[-1]]) if ok_lo.size else float("-inf")      # l = k + 1 → x[k] (0-based)
    sf = binom.sf(ks - 1, n, q)             # P(B >= k)
    ok_hi = np.nonzero((sf <= a / 2) & (ks >= 1))[0]
    hi = float(x[ok_hi[0] - 1]) if ok_hi.size else float("inf")   # u = k → x[k-1]
    return est, lo, hi


def summarize(rows: list[dict], names, confidence: float = 0.95) -> dict:
    """Drop probability with intervals, status counts, outcome quantiles with intervals, rank correlations.

    The quantiles and correlations are over the ``ok`` runs that **held** when the verdict is the body's (a
    dropped ball's later dip is the fingers closing on nothing), over every ``ok`` run with the proxy
    (``quantiles_over`` says which); ``spearman["dropped"]`` is the rank correlation of the 0/1 drop
    outcome with each parameter over every run with a verdict."""
    from scipy.stats import spearmanr

    failed = [r for r in rows if r["status"] == "solver_failed"]
    rows = [r for r in rows if r["status"] != "solver_failed"]
    n = len(rows)
    if n == 0:
        raise InputError(f"no run has a verdict: the steady-state solve failed in all {len(failed)} runs")
    k = sum(1 for r in rows if r["dropped"])
    status = {"solver_failed": len(failed)} if failed else {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    sources = sorted({r.get("outcome_source", "proxy") for r in rows})
    neg = sum(1 for r in rows if r["status"] == "ok" and r.get("margin_negative"))
    out = {"runs": n, "solver_failed": len(failed), "dropped": k, "confidence": confidence, "p_drop": k / n,
           "proxy_margin_negative": {"runs": neg, "of_ok_runs": sum(1 for r in rows if r["status"] == "ok"),
                                     "meaning": "secondary, not the verdict: runs whose fingertip friction margin "
                                                "went below 0 N at some sample"},
           "p_drop_wilson": list(wilson_interval(k, n, confidence)),
           "p_drop_clopper_pearson": list(clopper_pearson_interval(k, n, confidence)),
           "status": status, "outcome_source": sources, "quantiles": {}, "spearman": {}}
    body = "body" in sources
    ok = [r for r in rows if r["status"] == "ok" and not (body and r["dropped"])]
    out["quantiles_over"] = f"{len(ok)} ok runs that held (body verdict)" if body else f"{len(ok)} ok runs"

    def rank(pv, vals):
        good = np.isfinite(vals) & np.isfinite(pv)
        if good.sum() >= 3 and np.ptp(vals[good]) > 0 and np.ptp(pv[good]) > 0:
            return float(spearmanr(pv[good], vals[good]).statistic)
        return float("nan")
    drop01 = np.array([1.0 if r["dropped"] else 0.0 for r in rows])
    out["spearman"]["dropped"] = {nm: rank(np.array([r[nm] for r in rows], dtype=float), drop01) for nm in names}
    for key, _ in OUTCOMES:
        vals = np.array([r.get(key, float("nan")) for r in ok], dtype=float)
        qd = {}
        for q in (0.05, 0.5, 0.95):
            est, lo, hi = quantile_interval(vals, q, confidence)
            qd[f"q{int(round(q * 100)):02d}"] = {"value": est, "lo": lo, "hi": hi}
        out["quantiles"][key] = qd
        out["spearman"][key] = {nm: rank(np.array([r[nm] for r in ok], dtype=float), vals) for nm in names}
    return out


def summary_text(s: dict, question: str = "") -> str:
    c = 100 * s["confidence"]
    lines = []
    if question:
        lines.append(question)
    w, cp = s["p_drop_wilson"], s["p_drop_clopper_pearson"]
    excl = f", {s['solver_failed']} without a verdict (steady-state solve failed) left out" if s.get("solver_failed") else ""
    lines.append(f"drop probability  {s['p_drop']:.4f} ({s['dropped']} of {s['runs']} runs{excl}); {c:g} % interval "
                 f"Wilson [{w[0]:.4f}, {w[1]:.4f}], Clopper–Pearson [{cp[0]:.4f}, {cp[1]:.4f}]")
    lines.append("runs by status    " + ", ".join(f"{k}: {v}" for k, v in sorted(s["status"].items())) +
                 f"; held/dropped from: {', '.join(s['outcome_source']) or '-'}")
    if "body" in s["outcome_source"] and s.get("proxy_margin_negative"):
        pm = s["proxy_margin_negative"]
        lines.append(f"proxy (secondary) friction margin < 0 at some sample in {pm['runs']} of {pm['of_ok_runs']} ok runs")
    if s.get("quantiles_over"):
        lines.append(f"quantiles [{c:g} % CI] over {s['quantiles_over']}")
    for key, label in OUTCOMES:
        q = s["quantiles"][key]
        if all(math.isnan(d["value"]) for d in q.values()):
            continue  # no data (e.g. slip without the body)
        lines.append(f"{label:<34}" + "  ".join(
            f"{nm} {d['value']:.4g} {_ci_text(d['lo'], d['hi'])}" for nm, d in q.items()))
    if any(not math.isfinite(d[b]) for key, _ in OUTCOMES for d in s["quantiles"][key].values()
           for b in ("lo", "hi") if not math.isnan(d["value"])):
        lines.append("  (a bound written '—' is one the sample cannot give: too few runs for that quantile at this "
                     "confidence)")
    return "\n".join(lines)


def _ci_text(lo: float, hi: float) -> str:
    """``[0.12, 0.19]``; a bound the sample cannot give (∓inf) is written ``—``, not ``-inf``."""
    def b(v):
        return "—" if not math.isfinite(v) else f"{v:.4g}"
    return f"[{b(lo)}, {b(hi)}]"


# --------------------------------------------------------------------------------------------- plots
def short_title(scene: str, object: str, push_n: float, runs: int) -> str:
    """A figure title: ``disturbance, object=body: 20 N push, 1000 runs``."""
    return f"{scene}, object={object}: {push_n:g} N push, {runs} runs"


def param_units(model, names) -> dict:
    """``{parameter name: SI unit}`` of the varied parameters."""
    return {n: _param_meta(model, n)["unit"] for n in names}


def plots(rows: list[dict], names, folder: str, title: str = "", units: dict | None = None) -> list[str]:
    """``montecarlo_hist.png`` (outcome histograms) and ``montecarlo_params.png`` (each outcome against each
    varied parameter, dropped runs in red; parameter axes in SI, ``units`` by name)."""
    import os

    from hydrogrip.dynamics.simulate import write_atomic
    from hydrogrip.plotting import _mpl

    plt = _mpl()
    os.makedirs(folder, exist_ok=True)
    ok = [r for r in rows if r["status"] == "ok"]
    paths = []

    def save(fig, name):
        path = os.path.join(folder, name)
        fig.tight_layout()
        write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=100), mode="wb")
        plt.close(fig)
        paths.append(path)

    def has(key):
        return any(not math.isnan(float(r.get(key, float("nan")))) for r in ok)
    shown = [(k, lab) for k, lab in OUTCOMES if has(k)] or list(OUTCOMES[:1])
    ncol = 2 if len(shown) <= 4 else 3
    fig, axs = plt.subplots(2, ncol, figsize=(5 * ncol, 7), squeeze=False)
    for ax in axs.ravel()[len(shown):]:
        ax.set_visible(False)
    for ax, (key, label) in zip(axs.ravel(), shown):
        v = np.array([r[key] for r in ok], dtype=float)
        fin = v[np.isfinite(v)]
        if fin.size:
            ax.hist(fin, bins=max(5, min(50, int(math.sqrt(fin.size)) + 1)), color="C0", alpha=0.8)
        n_inf = int(np.sum(~np.isfinite(v)))
        ax.set_xlabel(label + (f"  ({n_inf} runs never recover)" if n_inf else ""))
        ax.set_ylabel("runs")
        if key == "min_margin_n":
            ax.axvline(0.0, color="r", lw=1, label="slip (margin 0)")
            ax.legend()
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    save(fig, "montecarlo_hist.png")

    keys = [k for k, _ in shown if k != "recovery_s"] or [shown[0][0]]
    fig, axs = plt.subplots(len(keys), len(names), figsize=(3.6 * len(names) + 1, 2.6 * len(keys)), squeeze=False)
    for i, key in enumerate(keys):
        for j, nm in enumerate(names):
            ax = axs[i, j]
            for sel, col, lab in ((False, "C0", "held"), (True, "C3", "dropped")):
                xs = [r[nm] for r in ok if bool(r["dropped"]) == sel]
                ys = [r[key] for r in ok if bool(r["dropped"]) == sel]
                if xs:
                    ax.scatter(xs, ys, s=6, color=col, label=lab, alpha=0.7)
            if i == len(keys) - 1:
                ax.set_xlabel(f"{nm} [{(units or {}).get(nm, 'SI')}]")
            if j == 0:
                ax.set_ylabel(dict(OUTCOMES)[key], fontsize=8)
            vals = [r[nm] for r in ok]
            if vals and min(vals) > 0 and max(vals) / min(vals) > 20:
                ax.set_xscale("log")
            ax.grid(True, alpha=0.3)
    axs[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    save(fig, "montecarlo_params.png")
    return paths


def rows_csv(rows: list[dict], names, units: dict | None = None) -> str:
    """One row per run; the varied parameters' headers carry their SI unit (``pump.K_leak [m3/(s.Pa)]``,
    from ``units`` by name, :func:`param_units`)."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([h for _, h in COLUMNS[:1]] + [f"{n} [{(units or {}).get(n, 'SI')}]" for n in names]
               + [h for _, h in COLUMNS[1:]])
    for r in rows:
        vals = [r["run"]] + [f"{r[n]:.10g}" for n in names]
        for k, _ in COLUMNS[1:]:
            v = r[k]
            vals.append(str(v).lower() if isinstance(v, bool) else (v if isinstance(v, str) else f"{float(v):.10g}"))
        w.writerow(vals)
    return buf.getvalue()


