"""hydrogrip.calibrate's confidence intervals: Kenward–Roger Wald intervals and profile-likelihood intervals.

Independent sources: the closed-form least-squares solution of a linear model (numpy's lstsq; the profile of
a linear model is the Wald interval exactly); a Monte Carlo of feasible generalised least squares written in
the test (the coverage the small-sample correction must reach, and the naive interval must miss); a
brute-force scan of the profile cost of the plant (a grid of K_leak values, each minimised over T_c by
scipy's bounded Brent method) written in the test; scipy.stats' Student-t and normal quantiles.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import minimize_scalar

from hydrogrip import calibrate
from hydrogrip.cli import main


def _linear_problem(seed=0, n=40, p=3, sigma=0.5):
    rng = np.random.default_rng(seed)
    X = np.column_stack([np.ones(n), np.linspace(-1.0, 1.0, n), rng.normal(size=(n, p - 2))])
    beta = np.array([1.0, -2.0, 0.5])[:p]
    y = X @ beta + rng.normal(0.0, sigma, n)
    return X, y, sigma


def test_profile_equals_wald_in_a_linear_model():
    """Source: analytic — for y = Xβ + e with known σ the cost ½|y − Xβ|²/σ² is quadratic, so the profile
    of β_j (minimised over the other coefficients by lstsq) crosses 2Δc = z² exactly at the Wald ends
    β̂_j ± z σ √((XᵀX)⁻¹_jj). profile_interval finds both ends of every coefficient within 1e-6 of the
    half-width, and neither end is open."""
    X, y, sigma = _linear_problem()
    bhat = np.linalg.lstsq(X, y, rcond=None)[0]
    c_min = 0.5 * float(np.sum((y - X @ bhat) ** 2)) / sigma ** 2
    cov = sigma ** 2 * np.linalg.inv(X.T @ X)
    z = stats.norm.ppf(0.975)
    for j in range(X.shape[1]):
        others = [k for k in range(X.shape[1]) if k != j]

        def prof(b, j=j, others=others):
            rest = y - X[:, j] * b
            bo = np.linalg.lstsq(X[:, others], rest, rcond=None)[0]
            return 0.5 * float(np.sum((rest - X[:, others] @ bo) ** 2)) / sigma ** 2

        half = z * math.sqrt(cov[j, j])
        # a first step deliberately off (0.7 half-widths) so that the bracketing and the root finder work
        pr = calibrate.profile_interval(prof, float(bhat[j]), c_min, 0.7 * half, z ** 2, xtol=1e-9)
        assert pr["lo"] == pytest.approx(bhat[j] - half, abs=1e-6 * half)
        assert pr["hi"] == pytest.approx(bhat[j] + half, abs=1e-6 * half)
        assert pr["open"] == [False, False]


def test_profile_open_at_a_bound():
    """Check: consistency — a profile that stays below its threshold up to the coordinate's bound gives that
    bound as the end, flagged open (a flat cost: the data do not bound the parameter)."""
    pr = calibrate.profile_interval(lambda x: 0.1 * x * x, 0.0, 0.0, 1.0, 3.84, lo=-2.0, hi=2.0)
    assert pr["lo"] == -2.0 and pr["hi"] == 2.0 and pr["open"] == [True, True]
    # the same cost without bounds crosses at ±√(3.84/0.2) (2 Δc = 0.2 x²)
    pr = calibrate.profile_interval(lambda x: 0.1 * x * x, 0.0, 0.0, 1.0, 3.84, xtol=1e-9)
    assert pr["hi"] == pytest.approx(math.sqrt(3.84 / 0.2), rel=1e-8) and pr["open"] == [False, False]


def _fgls(blocks_X, ys, n_iter=6):
    """Feasible GLS written here: one noise level per block, σ_o² = RSS_o/(N_o − tr H_oo), iterated."""
    s = [1.0] * len(ys)
    for _ in range(n_iter):
        Xw = np.vstack([X / math.sqrt(v) for X, v in zip(blocks_X, s)])
        yw = np.concatenate([y / math.sqrt(v) for y, v in zip(ys, s)])
        b = np.linalg.lstsq(Xw, yw, rcond=None)[0]
        Fi = np.linalg.inv(Xw.T @ Xw)
        new = []
        for X, y, v in zip(blocks_X, ys, s):
            lev = float(np.trace(Fi @ (X.T @ X) / v))
            new.append(float(np.sum((y - X @ b) ** 2)) / (y.size - lev))
        s = new
    return b, [X / math.sqrt(v) for X, v in zip(blocks_X, s)]


def test_kenward_roger_coverage_monte_carlo():
    """Source: independent — a Monte Carlo (3000 replicates, written here) of a two-block linear model with
    small samples (a line through 12 points of noise 1 and 12 of noise 2.5, each block's noise level
    estimated by feasible GLS). The Kenward–Roger interval (kenward_roger: Φ + 2Λ, Student-t on
    Satterthwaite's dof) covers the true slope and intercept with a rate whose Clopper–Pearson 99 % interval
    holds 95 %; the naive interval (the GLS covariance (JᵀJ)⁻¹ with t(N − p)) covers measurably less — the
    shortfall the correction exists for (this comparison fails if the correction is removed)."""
    rng = np.random.default_rng(7)
    t1, t2 = np.linspace(0.0, 1.0, 12), np.linspace(0.0, 1.0, 12)
    X1, X2 = np.column_stack([np.ones(12), t1]), np.column_stack([np.ones(12), t2])
    beta = np.array([0.3, 1.0])
    n_rep = 3000
    err, sd_kr, dof_kr, sd_naive = (np.zeros((n_rep, 2)) for _ in range(4))
    for i in range(n_rep):
        y1 = X1 @ beta + rng.normal(0.0, 1.0, 12)
        y2 = X2 @ beta + rng.normal(0.0, 2.5, 12)
        b, blocks = _fgls([X1, X2], [y1, y2])
        kr = calibrate.kenward_roger(blocks)
        Phi = np.linalg.inv(sum(B.T @ B for B in blocks))
        err[i] = np.abs(b - beta)
        sd_kr[i] = np.sqrt(np.diag(kr["cov"]))
        dof_kr[i] = kr["dof"]
        sd_naive[i] = np.sqrt(np.diag(Phi))
    hit_kr = np.sum(err <= stats.t.ppf(0.975, dof_kr) * sd_kr, axis=0)
    hit_naive = np.sum(err <= stats.t.ppf(0.975, 24 - 2) * sd_naive, axis=0)
    for j in range(2):
        k = int(hit_kr[j])
        ci = stats.binomtest(k, n_rep).proportion_ci(0.99, method="exact")
        assert ci.low <= 0.95 <= ci.high, (j, k / n_rep)
        assert hit_naive[j] / n_rep < k / n_rep - 0.005, (j, hit_naive[j] / n_rep, k / n_rep)


def test_kenward_roger_single_block_is_the_student_t():
    """Source: analytic — one block (one noise level): Λ = 0 and Satterthwaite's dof is N − p, so the
    interval is ordinary least squares' β̂ ± t_0.975(N − p) s √((XᵀX)⁻¹_jj)."""
    X, y, _ = _linear_problem(seed=2, n=25)
    b = np.linalg.lstsq(X, y, rcond=None)[0]
    s2 = float(np.sum((y - X @ b) ** 2)) / (25 - 3)
    kr = calibrate.kenward_roger([X / math.sqrt(s2)])
    np.testing.assert_allclose(kr["cov"], s2 * np.linalg.inv(X.T @ X), rtol=1e-10)
    np.testing.assert_allclose(kr["dof"], 22.0, rtol=1e-10)
    assert kr["noise_dof"] == [pytest.approx(22.0, rel=1e-12)]


@pytest.fixture(scope="module")
def noisy_fit():
    """Free-bending (minimal rung), K_leak and T_c, noise 10× the sensors' (2°, 100 kPa): a fit far from
    linear (K_leak's interval is about ±40 %); noise levels given, so the threshold is z² = 3.84."""
    noise = {"theta": math.radians(2.0), "dp": 1.0e5}
    model, tr, _ = calibrate.synthetic_trace("free-bending", {"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3},
                                             t_end=3.0, dt=0.05, seed=0, fidelity="minimal", noise=noise)
    cal = calibrate.Calibration(model, tr, ["pump.K_leak", "pump.T_c"], noise=noise, profile=True)
    return cal, cal.solve(), noise


def test_profile_matches_a_brute_force_scan(noisy_fit):
    """Source: independent — a brute-force scan written here: ln K_leak on a grid, at each point the cost
    minimised over ln T_c by scipy's bounded Brent method (xatol 1e-7), the crossing of 2Δc = z² (scipy's
    normal quantile, not the program's threshold) located on the grid and refined on a finer one, linear in
    the signed root. The program's profile ends agree within 1 % of the Wald half-width; the Wald interval
    misses the lower end by more than 10 % of it (the problem is far from linear, so the scan tells the two
    apart)."""
    cal, res, noise = noisy_fit
    e = res.estimates[0]
    assert e.interval == "profile" and e.profile["open_at_bound"] == [False, False]
    z2 = stats.norm.ppf(0.975) ** 2
    assert e.profile["threshold_2dcost"] == pytest.approx(z2, rel=1e-12)
    qk, qt = res.fit["q"]

    def c_of(a, b):
        return cal.cost(np.exp([a, b]), noise)

    c_min = c_of(qk, qt)

    def prof(a):
        r = minimize_scalar(lambda b: c_of(a, b), bounds=(qt - 0.5, qt + 0.5), method="bounded",
                            options={"xatol": 1e-7})
        return math.sqrt(max(2.0 * (r.fun - c_min), 0.0))

    wald_q = [math.log(v / e.start) for v in e.ci95_wald]
    half = 0.5 * (wald_q[1] - wald_q[0])
    ends = []
    for sign in (-1.0, 1.0):
        grid = qk + sign * half * np.linspace(0.0, 1.6, 9)
        vals = [prof(a) for a in grid]
        k = next(i for i, v in enumerate(vals) if v >= math.sqrt(z2))
        fine = np.linspace(grid[k - 1], grid[k], 6)
        fv = [prof(a) for a in fine]
        m = next(i for i, v in enumerate(fv) if v >= math.sqrt(z2))
        x0, x1, v0, v1 = fine[m - 1], fine[m], fv[m - 1], fv[m]
        ends.append(x0 + (math.sqrt(z2) - v0) * (x1 - x0) / (v1 - v0))
    prog = [math.log(v / e.start) for v in e.ci95]
    assert prog[0] == pytest.approx(ends[0], abs=0.01 * half)
    assert prog[1] == pytest.approx(ends[1], abs=0.01 * half)
    assert abs(wald_q[0] - ends[0]) > 0.1 * half


def test_cli_profile_reports_the_interval_used(tmp_path, capsys):
    """Check: interface — `hydrogrip calibrate --profile` through the CLI: the JSON names the interval of
    every estimate ("profile"), gives the Wald interval beside it and the method; without the flag the
    interval is "wald" with its Student-t dof (a single output: N − 1 = 20 samples − 1, scipy's quantile)."""
    csv = tmp_path / "fb.csv"
    model, tr, _ = calibrate.synthetic_trace("free-bending", {"pump.K_leak": 3.0e-13}, t_end=1.0, dt=0.05, seed=4,
                                             fidelity="minimal", outputs=("theta",))
    calibrate.write_trace_csv(tr, csv)
    base = ["calibrate", "--data", str(csv), "--scene", "free-bending", "--fidelity", "minimal", "--estimate",
            "pump.K_leak", "--outputs", "theta", "--json", "--quiet"]
    assert main(base) == 0
    w = json.loads(capsys.readouterr().out)
    ew = w["estimates"]["pump.K_leak"]
    assert ew["interval"] == "wald" and "Kenward-Roger" in w["intervals"]["method"]
    n = tr.t.size
    assert ew["dof"] == pytest.approx(n - 1, rel=1e-9)
    assert ew["quantile"] == pytest.approx(stats.t.ppf(0.975, n - 1), rel=1e-9)
    assert main(base + ["--profile"]) == 0
    p = json.loads(capsys.readouterr().out)
    ep = p["estimates"]["pump.K_leak"]
    assert ep["interval"] == "profile" and "profile likelihood" in p["intervals"]["method"]
    assert ep["ci95_wald"] == pytest.approx(ew["ci95"], rel=1e-9)
    assert ep["ci95"][0] < ep["value"] < ep["ci95"][1]


def test_coverage_report_verdict_from_its_counts(tmp_path, monkeypatch):
    """Check: consistency — benchmarks/calib_coverage.py's verdict (≥ 94 %) is computed from the counts it
    prints: 940 of 1000 seeds inside is met, 939 of 1000 is not (and named as short); the coverage is
    rounded down (939/1000 prints 93.90 %, 9399/10000 would never print 94.00 %); Clopper–Pearson against
    scipy's exact binomial interval."""
    import csv
    import importlib.util
    import sys
    from pathlib import Path

    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    monkeypatch.syspath_prepend(str(bench))
    spec = importlib.util.spec_from_file_location("calib_coverage_t", bench / "calib_coverage.py")
    cc = importlib.util.module_from_spec(spec)
    sys.modules["calib_coverage_t"] = cc
    spec.loader.exec_module(cc)
    monkeypatch.setattr(cc, "RESULTS", tmp_path)
    monkeypatch.setattr(cc, "DOC", tmp_path / "doc.md")
    (tmp_path / "doc.md").write_text("<!-- calib_coverage: begin (written by benchmarks/calib_coverage.py --report; "
                                     "do not edit) -->\nSTALE-BLOCK\n<!-- calib_coverage: end -->\n")
    case = "free-bending"
    pars = list(cc.CASES[case]["truth"])
    with open(tmp_path / f"calib_coverage_{case}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cc.FIELDS)
        w.writeheader()
        for seed in range(1000):
            for par, n_in in zip(pars, (940, 939)):
                w.writerow(dict(case=case, seed=seed, parameter=par, truth=1.0, value=1.0, lo=0.9, hi=1.1, sd=0.05,
                                dof=60, quantile=2.0, interval="wald", z=0.1 * (seed % 7 - 3), inside=seed < n_in,
                                converged=True, misfit=False, p_chi2=0.5, p_ljung_box=0.5, iterations=5, wall_s=1.0))
    monkeypatch.setattr(cc, "CASES", {case: cc.CASES[case]})
    cc.report()
    md = (tmp_path / "calib_coverage.md").read_text()
    row = {ln.split("|")[2].strip(): ln for ln in md.splitlines() if ln.startswith(f"| {case} |")}
    assert "| 94.00 % |" in row[pars[0]] and "| yes |" in row[pars[0]]
    assert "| 93.90 % |" in row[pars[1]] and "| no |" in row[pars[1]]
    assert "1 of 2 parameters reach the goal" in md and f"short: {case} {pars[1]} (93.90 %)" in md
    assert cc._pct_down(0.93999) == "93.99"
    ci = stats.binomtest(939, 1000).proportion_ci(0.95, method="exact")
    lo, hi = cc.clopper_pearson(939, 1000)
    assert lo == pytest.approx(ci.low, rel=1e-9) and hi == pytest.approx(ci.high, rel=1e-9)
    doc = (tmp_path / "doc.md").read_text()
    assert "STALE-BLOCK" not in doc and "1 of 2 parameters" in doc


def test_far_from_linear_verdict(noisy_fit):
    """Check: consistency — the linearity verdict comes from the numbers beside it: at 10× the sensor noise,
    K_leak's cost at the ends of its Wald interval (in ln p) is off the linear prediction by more than
    LINEARITY_TOL in √(2Δc/crit) (far_from_linear true), and the same fit without --profile warns and names
    --profile. At the sensors' own noise (0.2°, 10 kPa) both ratios are within the tolerance and there is no
    warning. The lower end's ratio below 1 agrees with the brute-force scan above: the cost rises more slowly
    toward small K_leak, so the profile's lower end lies beyond the Wald one."""
    cal, res, noise = noisy_fit
    tol = calibrate.Calibration.LINEARITY_TOL
    lin = res.intervals["linearity"]["pump.K_leak"]
    assert lin["far_from_linear"] and any(abs(v - 1.0) > tol for v in lin["root_ratio"])
    assert lin["root_ratio"][0] < 1.0
    assert res.estimates[0].ci95[0] < res.estimates[0].ci95_wald[0]
    plain = calibrate.Calibration(cal.model, cal.trace, ["pump.K_leak", "pump.T_c"], noise=noise).solve()
    assert any("far from linear" in w and "--profile" in w for w in plain.warnings)
    model, tr, _ = calibrate.synthetic_trace("free-bending", {"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3},
                                             t_end=3.0, dt=0.05, seed=0, fidelity="minimal")
    calm = calibrate.Calibration(model, tr, ["pump.K_leak", "pump.T_c"]).solve()
    for name, v in calm.intervals["linearity"].items():
        assert not v["far_from_linear"] and all(abs(x - 1.0) <= tol for x in v["root_ratio"]), name
    assert not any("far from linear" in w for w in calm.warnings)
