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
* ``held``: the object stays gripped over the whole run. When the model reports the object's state (an
  output ``object.held``, 1 while held) that is used; otherwise the **proxy** is the friction margin at the
  fingertips, ``min_friction_margin_n ≥ 0`` at every sample (static friction can still carry the object);
  ``outcome_source`` says which;
* ``dropped`` = not held (``cannot_hold`` and ``unstable`` runs count as dropped);
* ``dip_deg`` (largest |θ − θ_ref| after the push starts), ``recovery_s`` (until |θ − θ_ref| stays within
  0.5°; inf if never), ``peak_dp_mpa``, ``min_margin_n``, ``final_error_deg``.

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

DISTRIBUTIONS = {"uniform": 2, "loguniform": 2, "normal": 2, "lognormal": 2, "triangular": 3}
SCENES = ("disturbance", "horizontal-disturbance")
#: outcome columns: (key, header with unit)
COLUMNS = (("run", "run"), ("status", "status"), ("held", "held"), ("dropped", "dropped"),
           ("dip_deg", "dip [deg]"), ("recovery_s", "recovery [s]"), ("peak_dp_mpa", "peak_dp [MPa]"),
           ("min_margin_n", "min_friction_margin [N]"), ("final_error_deg", "final_error [deg]"),
           ("substeps", "substeps"))
OUTCOMES = (("dip_deg", "angle dip after the push [deg]"), ("recovery_s", "recovery time [s]"),
            ("peak_dp_mpa", "peak Δp [MPa]"), ("min_margin_n", "min friction margin [N]"))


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
    key = (b.fidelity, b.params)
    hit = _CACHE.get("model")
    if hit is None or hit[0] != key:
        _CACHE.clear()
        _CACHE["model"] = hit = (key, PlantModel(b.fidelity, b.params))
    model = hit[1]
    ck = ("ctrl", b.pressure, b.limits, b.anti_windup, problem.kp, problem.ki)
    ctrl = _CACHE.get(ck)
    if ctrl is None:
        ctrl = _CACHE[ck] = Controller(model, AngleGains(kp=problem.kp, ki=problem.ki), b.pressure, b.limits,
                                       anti_windup=b.anti_windup)
    return model, ctrl


def prepare(problem: MonteCarloProblem) -> None:
    """Build the plant and compile its closed loop in this process (inherited by forked workers)."""
    from hydrogrip.controllers.loop import horizon_loop, _want_compiled

    model, ctrl = _setup(problem)
    if _want_compiled("auto"):
        horizon_loop(model, ctrl, problem.base.substeps)


def _held_from_model(model, r) -> bool | None:
    """The model's own held/dropped signal when it has one (``object.held`` in the run's record)."""
    v = r.get("object.held")
    if v is None:
        return None
    return bool(np.all(np.asarray(v) > 0.5))


def run_chunk(problem: MonteCarloProblem, items: list) -> list[dict]:
    """Runs ``[[index, [v1, v2, ...]], ...]`` (values SI, in ``problem.names`` order) → outcome rows."""
    from hydrogrip.controllers.loop import LoopOptions, auto_substeps, run_batch
    from hydrogrip.controllers.metrics import response_metrics

    model, ctrl = _setup(problem)
    b = problem.base
    rows = []
    nan = float("nan")
    for index, values in items:
        row = {"run": int(index)}
        for n, v in zip(problem.names, values):
            row[n] = float(v)
        p = model.param_vector(dict(zip(problem.names, values)))
        base = {"status": "ok", "held": False, "dropped": True, "dip_deg": nan, "recovery_s": nan,
                "peak_dp_mpa": nan, "min_margin_n": nan, "final_error_deg": nan, "substeps": 0,
                "outcome_source": "proxy", "reason": ""}
        try:
            x0, u0 = model.operating_point(b.theta_start, p=p)
            i0 = float(u0[model.index("u", model.actuator)])
            if abs(i0) > ctrl.params.i_limit:
                raise InputError(f"holding needs {i0:.3g} A, above the controller's limit {ctrl.params.i_limit:g} A")
            xc0 = ctrl.steady_state(x0, u0, b.theta_start, p=p)
        except SolverError as e:  # Newton did not converge: no verdict (reported, left out of the statistics)
            rows.append({**row, **base, "status": "solver_failed", "dropped": False, "reason": str(e)[:200]})
            continue
        except HydrogripError as e:
            rows.append({**row, **base, "status": "cannot_hold", "reason": str(e)[:200]})
            continue
        nsub = max(int(b.substeps or 1), auto_substeps(model, x0, u0, ctrl.dt, p))
        try:
            r = run_batch(model, ctrl, x0, xc0, b.schedule, b.t_end, [(problem.kp, problem.ki)],
                          LoopOptions(engine="fixed", substeps=nsub), p=p)[0]
        except HydrogripError as e:
            rows.append({**row, **base, "status": "unstable", "substeps": nsub, "reason": str(e)[:200]})
            continue
        m = response_metrics(r["t"], r["theta"], r["theta_ref"], r["dp"], r["P_unsat"], r["slip_margin"], b.t0,
                             ctrl.params.p_limit)
        stable = bool(m["stable"] and r["finite"] and r["in_domain"])
        held_model = _held_from_model(model, r)
        held = held_model if held_model is not None else bool(m["min_friction_margin_n"] >= 0.0)
        held = bool(held and stable)
        rows.append({**row, **base, "status": "ok" if stable else "unstable", "held": held, "dropped": not held,
                     "dip_deg": m["max_angle_deviation_deg"], "recovery_s": m["recovery_time_s"],
                     "peak_dp_mpa": m["peak_dp_mpa"], "min_margin_n": m["min_friction_margin_n"],
                     "final_error_deg": m["final_angle_error_deg"], "substeps": nsub,
                     "outcome_source": "model" if held_model is not None else "proxy"})
    return rows


def study_problem(scene: str = "disturbance", *, names, kp=None, ki=None, fidelity=None, params=None,
                  t_end=None, **args) -> MonteCarloProblem:
    """The :class:`MonteCarloProblem` of a closed-loop hold-and-push scene with its arguments."""
    from hydrogrip.closed_loop import TUNED, sweep_problem
    from hydrogrip.controllers.sweep import resolve_substeps

    if scene not in SCENES:
        raise InputError(f"--scene '{scene}': Monte Carlo of the drop question needs a hold-and-push scene "
                         f"({', '.join(SCENES)})")
    base = resolve_substeps(sweep_problem(scene, fidelity=fidelity, params=params, t_end=t_end, **args))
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
    """Drop probability with intervals, status counts, outcome quantiles with intervals, rank correlations."""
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
    sources = sorted({r.get("outcome_source", "proxy") for r in rows if r["status"] == "ok"})
    out = {"runs": n, "solver_failed": len(failed), "dropped": k, "confidence": confidence, "p_drop": k / n,
           "p_drop_wilson": list(wilson_interval(k, n, confidence)),
           "p_drop_clopper_pearson": list(clopper_pearson_interval(k, n, confidence)),
           "status": status, "outcome_source": sources, "quantiles": {}, "spearman": {}}
    ok = [r for r in rows if r["status"] == "ok"]
    for key, _ in OUTCOMES:
        vals = np.array([r[key] for r in ok], dtype=float)
        qd = {}
        for q in (0.05, 0.5, 0.95):
            est, lo, hi = quantile_interval(vals, q, confidence)
            qd[f"q{int(round(q * 100)):02d}"] = {"value": est, "lo": lo, "hi": hi}
        out["quantiles"][key] = qd
        sp = {}
        for nm in names:
            pv = np.array([r[nm] for r in ok], dtype=float)
            good = np.isfinite(vals) & np.isfinite(pv)
            if good.sum() >= 3 and np.ptp(vals[good]) > 0 and np.ptp(pv[good]) > 0:
                sp[nm] = float(spearmanr(pv[good], vals[good]).statistic)
            else:
                sp[nm] = float("nan")
        out["spearman"][key] = sp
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
    for key, label in OUTCOMES:
        q = s["quantiles"][key]
        lines.append(f"{label:<34}" + "  ".join(
            f"{nm} {d['value']:.4g} [{d['lo']:.4g}, {d['hi']:.4g}]" for nm, d in q.items()))
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------- plots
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

    fig, axs = plt.subplots(2, 2, figsize=(10, 7))
    for ax, (key, label) in zip(axs.ravel(), OUTCOMES):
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

    keys = [k for k, _ in OUTCOMES if k != "recovery_s"]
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


def rows_csv(rows: list[dict], names) -> str:
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([h for _, h in COLUMNS[:1]] + [f"{n} [SI]" for n in names] + [h for _, h in COLUMNS[1:]])
    for r in rows:
        vals = [r["run"]] + [f"{r[n]:.10g}" for n in names]
        for k, _ in COLUMNS[1:]:
            v = r[k]
            vals.append(str(v).lower() if isinstance(v, bool) else (v if isinstance(v, str) else f"{float(v):.10g}"))
        w.writerow(vals)
    return buf.getvalue()


