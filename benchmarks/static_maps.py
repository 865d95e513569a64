"""Benchmark: a 200 × 200 (θ, P) maximum-payload map, StaticModel against a straightforward baseline.

What is compared
----------------
* **fast**: :meth:`hydrogrip.dynamics.static_model.StaticModel.payload_map` (CasADi Functions; the
  θ-only terms — ζ_f by Gauss–Legendre × trapezoid, ζ_r, J_x·w, J_y·w, tip angle — evaluated once per
  θ of the grid, the friction bounds finished in closed form with numpy broadcasting);
* **per-point StaticModel**: the same CasADi Function of (θ, P) evaluated at all 40 000 points (what
  StaticModel did before the θ-only split), for reference;
* **baseline**: an independent, plain numpy/scipy implementation written below, evaluated point by point
  as one would without the model: ζ_f(θ) by ``scipy.integrate.dblquad`` (epsrel = ``BASELINE_EPSREL``),
  ζ_r(θ) from the same formulas with dλ_r/dθ differentiated by hand, J_x·w and J_y·w from the planar
  link chain by hand, and the maximum payload from the two friction bounds in closed form.

The baseline is far too slow for 40 000 points, so it is timed on a random subsample of
``N_SAMPLE`` grid points (seed ``SEED``); its time for the whole map is extrapolated as
40 000 × (measured time per point). The benchmark only counts if the fast map agrees with the baseline on
every sampled point: same NaN pattern (no mass held) and max relative difference ≤ ``RTOL``.

Run (from the repository root)::

    python benchmarks/static_maps.py      # with hydrogrip installed (pip install -e .)

Writes ``benchmarks/results/static_maps.csv`` (timings), ``static_maps_points.csv`` (the compared
points), ``static_maps.png`` (the map) and ``static_maps.md`` (summary with machine info).
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy import integrate

# -- declared parameters of the benchmark --------------------------------------------------------
PARAMS = "paper"                 # parameter set
W = "fem"                        # joint weights
N_THETA, N_P = 200, 200          # map size
THETA_DEG = (1.0, 120.0)         # θ range [deg]
P_MPA = (0.0, 4.0)               # P range [MPa]
N_SAMPLE = 200                   # baseline points (random subsample of the map)
SEED = 20260101
BASELINE_EPSREL = 1e-6           # dblquad relative tolerance of the baseline (the loosest tried; it still agrees to ~1e-13)
RTOL = 1e-6                      # required agreement (max relative difference of m_max)
REPEAT = 5                       # fast timings: best of REPEAT
RESULTS = Path(__file__).resolve().parent / "results"


# ------------------------------------------------------------------------------------------------
# Independent baseline (plain numpy/scipy, no hydrogrip code)
# ------------------------------------------------------------------------------------------------
class Baseline:
    """The paper's static model written out by hand, one (θ, P) point at a time.

    Parameters are plain floats in SI units (copied once from the parameter set, nothing else reused).
    """

    def __init__(self, p: dict, w):
        self.p = p
        self.w = np.asarray(w, dtype=float)

    # eq. (10): ∫_0^{2π} ∫_0^b (λ − λ⁻³) dλ/dθ l0 (a + r) dr dφ,  λ = 1 + (d + (a + r) sin φ) θ / l0
    def zeta_f(self, theta: float) -> float:
        a, b, d, l0 = self.p["a"], self.p["b"], self.p["d"], self.p["l0"]

        def integrand(r, phi):
            dl = (d + (a + r) * math.sin(phi)) / l0
            lam = 1.0 + dl * theta
            return (lam - lam ** -3) * dl * l0 * (a + r)

        val, _ = integrate.dblquad(integrand, 0.0, 2.0 * math.pi, 0.0, b, epsabs=0.0, epsrel=BASELINE_EPSREL)
        return val

    # eq. (18): 2 (λ − λ⁻⁵) dλ/dθ π R² t,  λ = L(h)/(2R), 2L = π(3(R+h) − √((R+3h)(h+3R)))
    def zeta_r(self, theta: float) -> float:
        p = self.p
        R, t = p["R"], p["t"]
        dVdth = -p["n"] * p["a"] ** 2 * math.pi * p["d"]
        V = p["V0"] + dVdth * theta
        h = 3.0 * V / (2.0 * math.pi * R * R)
        s = math.sqrt((R + 3.0 * h) * (h + 3.0 * R))
        L = 0.5 * math.pi * (3.0 * (R + h) - s)
        dL_dh = 0.5 * math.pi * (3.0 - (5.0 * R + 3.0 * h) / s)
        lam = L / (2.0 * R)
        dlam = dL_dh / (2.0 * R) * 3.0 / (2.0 * math.pi * R * R) * dVdth
        return 2.0 * (lam - lam ** -5) * dlam * math.pi * R * R * t

    # planar chain: base link l0·f_b at θ0 (inward), then n_s links; link k at θ0 + Σ_{i≤k} w_i θ
    def jacobians_w(self, theta: float) -> tuple[float, float]:
        p = self.p
        ns = len(self.w)
        lengths = [p["link_fraction"] * p["l0"]] * ns
        lengths[-1] *= p["contact_fraction"]
        phis = p["tilt_sign"] * p["theta0"] + np.cumsum(self.w * theta)
        # x = −Σ L_k sin φ_k, y = Σ L_k cos φ_k; ∂/∂θ_i touches links k ≥ i
        jx = np.array([-sum(lengths[k] * math.cos(phis[k]) for k in range(i, ns)) for i in range(ns)])
        jy = np.array([-sum(lengths[k] * math.sin(phis[k]) for k in range(i, ns)) for i in range(ns)])
        return float(jx @ self.w), float(jy @ self.w)

    def max_payload(self, theta: float, P: float) -> float:
        """Largest m ≥ 0 with −μ F_v ≤ F_u ≤ μ F_v, F_x from the balance equation; NaN if none."""
        p = self.p
        n, g, mu = p["n"], p["g"], p["mu_f"]
        A = n * p["a"] ** 2 * math.pi * p["d"]
        E = n * p["mu_sf"] * self.zeta_f(theta) + p["mu_sr"] * self.zeta_r(theta)
        jx, jy = self.jacobians_w(theta)
        al = theta + p["tip_angle_sign"] * p["theta0"]
        # F_x = fx0 + fx1 m,  F_y = (g/n) m
        fx0, fx1 = (E - P * A) / (n * jx), -g * jy / (n * jx)
        lo, hi = 0.0, math.inf
        for sgn in (1.0, -1.0):
            # μ F_v + sgn F_u = c0 + c1 m ≥ 0
            c0 = fx0 * (mu * math.cos(al) + sgn * math.sin(al))
            c1 = fx1 * (mu * math.cos(al) + sgn * math.sin(al)) + g / n * (mu * math.sin(al) - sgn * math.cos(al))
            if c1 > 0:
                lo = max(lo, -c0 / c1)
            elif c1 < 0:
                hi = min(hi, -c0 / c1)
            elif c0 < 0:
                return math.nan
        return hi if lo <= hi else math.nan


# ------------------------------------------------------------------------------------------------
def machine_info() -> dict:
    """CPU, cores and library versions of this run."""
    import casadi
    import scipy
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = "{:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    except OSError:
        load = "unknown"
    return {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "load": load,
            "python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "casadi": casadi.__version__}


def _best(fun, repeat=REPEAT):
    best, out = math.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fun()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> int:
    import argparse

    # --help (this study takes no options; anything else is an error, not ignored)
    argparse.ArgumentParser(description=" ".join(__doc__.strip().split("\n\n")[0].split())).parse_args()
    from hydrogrip.dynamics.static_model import StaticModel, _interval, resolve_params

    RESULTS.mkdir(parents=True, exist_ok=True)
    theta = np.radians(np.linspace(*THETA_DEG, N_THETA))
    P = np.linspace(*P_MPA, N_P) * 1e6
    npts = N_THETA * N_P

    t0 = time.perf_counter()
    model = StaticModel(PARAMS, W)
    t_build = time.perf_counter() - t0
    t_fast, (m_low, m_max) = _best(lambda: model.payload_map(theta, P))

    # per-point StaticModel (the (θ, P) Function at every grid point)
    T, PP = np.meshgrid(theta, P, indexing="ij")
    t_pp, (k0, k1) = _best(lambda: model._call("payload_coeffs", T, PP), repeat=1)
    m_max_pp = _interval(k0, k1)[1]
    if not (np.array_equal(np.isnan(m_max_pp), np.isnan(m_max))
            and np.nanmax(np.abs(m_max_pp - m_max) / np.maximum(np.abs(m_max), 1e-300)) < 1e-10):
        raise AssertionError("payload_map differs from the per-point StaticModel evaluation")

    # baseline on a random subsample
    ps = resolve_params(PARAMS)
    base = Baseline(ps.values(), model.w)
    rng = np.random.default_rng(SEED)
    idx = rng.choice(npts, size=N_SAMPLE, replace=False)
    it, ip = np.unravel_index(idx, (N_THETA, N_P))
    t0 = time.perf_counter()
    m_base = np.array([base.max_payload(float(theta[i]), float(P[j])) for i, j in zip(it, ip)])
    t_base_sample = time.perf_counter() - t0
    t_base_point = t_base_sample / N_SAMPLE
    t_base_map = t_base_point * npts
    m_fast = m_max[it, ip]

    same_nan = np.array_equal(np.isnan(m_fast), np.isnan(m_base))
    both = ~np.isnan(m_base)
    rel = np.full(N_SAMPLE, np.nan)
    rel[both] = np.abs(m_fast[both] - m_base[both]) / np.abs(m_base[both])
    max_rel = float(np.nanmax(rel)) if both.any() else math.nan
    ok = same_nan and both.sum() > N_SAMPLE // 4 and max_rel <= RTOL
    ratio = t_base_map / t_fast
    ratio_build = t_base_map / (t_fast + t_build)
    info = machine_info()

    # -- results -------------------------------------------------------------------------------
    from hydrogrip.figures import save_png, write_csv
    write_csv(RESULTS / "static_maps.csv",
              ["method", "points", "wall time [s]", "time per point [s]", "max rel diff vs baseline [1]",
               "note"],
              [["StaticModel.payload_map", npts, t_fast, t_fast / npts, max_rel, f"best of {REPEAT}"],
               ["StaticModel construction", 1, t_build, math.nan, math.nan, "CasADi symbolics, once"],
               ["StaticModel per-point Function", npts, t_pp, t_pp / npts, math.nan, "one call"],
               ["baseline (dblquad), extrapolated", npts, t_base_map, t_base_point, math.nan,
                f"measured on {N_SAMPLE} random points: {t_base_sample:.3f} s"]])
    write_csv(RESULTS / "static_maps_points.csv",
              ["theta [deg]", "P [MPa]", "m_max StaticModel [kg]", "m_max baseline [kg]", "rel diff [1]"],
              [[float(np.degrees(theta[i])), float(P[j] / 1e6), float(a), float(b), float(r)]
               for i, j, a, b, r in zip(it, ip, m_fast, m_base, rel)])

    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.8, 4.8))
    pc = ax.pcolormesh(np.degrees(theta), P / 1e6, m_max.T, shading="nearest", cmap="viridis")
    cs = ax.contour(np.degrees(theta), P / 1e6, m_max.T, levels=[2, 6, 10, 20, 30, 40], colors="w",
                    linewidths=0.7)
    ax.clabel(cs, fmt="%g kg", fontsize=7)
    ax.plot(np.degrees(theta[it]), P[ip] / 1e6, "r.", ms=3, label=f"{N_SAMPLE} baseline points")
    fig.colorbar(pc, ax=ax, label="maximum payload m_max [kg]")
    ax.set_xlabel("bend angle θ [deg]")
    ax.set_ylabel("pump pressure P [MPa]")
    ax.set_title(f"{N_THETA}×{N_P} max-payload map ({PARAMS}, {W} w); blank: no mass held", fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    save_png(fig, RESULTS / "static_maps.png")
    plt.close(fig)

    md = f"""# Benchmark: 200 × 200 (θ, P) maximum-payload map

Command (repository root, project installed): `python benchmarks/static_maps.py`

Parameter set `{PARAMS}`, w = `{W}`, θ = {THETA_DEG[0]:g}…{THETA_DEG[1]:g}° ({N_THETA} points),
P = {P_MPA[0]:g}…{P_MPA[1]:g} MPa ({N_P} points), {npts} points.

| method | time for the map [s] | per point [µs] |
|---|---:|---:|
| `StaticModel.payload_map` (θ-only terms once per θ, best of {REPEAT}) | {t_fast:.4f} | {1e6 * t_fast / npts:.3f} |
| `StaticModel` construction (once) | {t_build:.3f} | – |
| `StaticModel` per-point (θ, P) Function (no θ-only split, the old path) | {t_pp:.3f} | {1e6 * t_pp / npts:.2f} |
| baseline: `dblquad` ζ_f (epsrel {BASELINE_EPSREL:g}) + hand ζ_r, J, bounds, per point | {t_base_map:.1f} (extrapolated) | {1e6 * t_base_point:.0f} |

The baseline is timed on {N_SAMPLE} random grid points (seed {SEED}), {t_base_sample:.3f} s in all; its
map time is {npts} × the measured time per point.

* **Speed-up of `payload_map` over the baseline: {ratio:.0f}×** (goal ≥ 100×); including the one-time
  construction of the CasADi Functions: {ratio_build:.0f}×. Over the per-point (θ, P) Function: {t_pp / t_fast:.0f}×.
* **Accuracy check** (the benchmark only counts if it passes): on the {N_SAMPLE} sampled points the NaN
  pattern (no mass held) is {'identical' if same_nan else 'DIFFERENT'} ({int(both.sum())} points hold a mass),
  max relative difference of m_max = {max_rel:.2e} (required ≤ {RTOL:g}). `payload_map` equals the per-point
  StaticModel evaluation to < 1e-10 relative at all {npts} points.

Machine: {info['cpu']}, {info['cores']} logical cores, {info['platform']}; Python {info['python']},
numpy {info['numpy']}, scipy {info['scipy']}, CasADi {info['casadi']}. Single-threaded; load average
at the end of the run {info['load']} (other jobs share the machine, so times vary by about 2× between runs;
both sides of the ratio are measured in the same run).

Files: `static_maps.csv` (timings), `static_maps_points.csv` (the compared points),
`static_maps.png` (the map with the sampled points).
"""
    from hydrogrip.figures import _atomic_write_bytes
    _atomic_write_bytes(RESULTS / "static_maps.md", md.encode())
    print(md)
    if not ok:
        raise AssertionError(f"benchmark does not count: same NaN pattern = {same_nan}, "
                             f"max rel diff = {max_rel:.3e} > {RTOL:g} or too few finite points")
    return 0


if __name__ == "__main__":
    sys.exit(main())
