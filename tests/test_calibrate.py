"""hydrogrip.calibrate: single shooting with CVODES forward sensitivities and Levenberg–Marquardt.

Independent sources: traces simulated by CVODES (rtol 1e-10) through dynamics/simulate.py with known
parameters plus seeded Gaussian noise; central finite differences of the fit's own outputs; scipy's
Brent minimisation of the same cost; the structural non-identifiability of K_leak and ν_ref (the model sees
only their product K_leak ν_ref/ν); Monte Carlo of the noise estimate. The coverage study over many seeds is
benchmarks/calib_coverage.py.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest

from hydrogrip import calibrate
from hydrogrip.cli import main

TRUE_K_LEAK = 3.0e-13        # 1.2 × the nominal 2.5e-13 m³/(s·Pa) the fit starts from


@pytest.fixture(scope="module")
def trace():
    return calibrate.synthetic_trace("free-bending", {"pump.K_leak": TRUE_K_LEAK}, t_end=3.0, dt=0.05, seed=3,
                                     fidelity="minimal")


@pytest.fixture(scope="module")
def fit_leakage(trace):
    model, tr, _ = trace
    cal = calibrate.Calibration(model, tr, ["pump.K_leak"])
    return cal, cal.solve()


@pytest.fixture(scope="module")
def trace100():
    """3 s of free-bending at 100 Hz (minimal rung), nominal parameters."""
    return calibrate.synthetic_trace("free-bending", {}, t_end=3.0, dt=0.01, seed=1, fidelity="minimal")


def test_recovers_leakage_within_interval(fit_leakage):
    """Source: independent — a CVODES trace made with a known K_leak plus seeded noise.
    K_leak from a noisy free-bending trace: the true value lies in the 95 % interval, the interval is
    narrow (< ±5 %), the residual RMS matches the injected noise (0.2°, 10 kPa) within 30 %, and the
    misfit tests pass (p-values above 0.01)."""
    _, res = fit_leakage
    e = res.estimates[0]
    assert res.converged
    assert e.ci95[0] <= TRUE_K_LEAK <= e.ci95[1]
    assert (e.ci95[1] - e.ci95[0]) / 2 < 0.05 * TRUE_K_LEAK
    assert res.residual_rms["theta_deg"] == pytest.approx(0.2, rel=0.3)
    assert res.residual_rms["dp_mpa"] == pytest.approx(0.01, rel=0.3)
    assert res.unidentifiable == []
    assert res.warnings == []
    assert res.misfit["p_value_chi2"] > 0.01 and res.misfit["ljung_box"]["p_value"] > 0.01


def test_trajectory_matches_simulate(trace):
    """Source: independent — dynamics/simulate.py (CVODES, rtol 1e-10) at the true parameters.
    The fit's single-shooting outputs (rest start, CVODES over each stretch of constant input in normalised
    time) at the true K_leak reproduce the noise-free simulation within 1e-4 of the noise (0.2°, 10 kPa)."""
    model, tr, sim = trace
    cal = calibrate.Calibration(model, tr, ["pump.K_leak"])
    y = cal.fitted_outputs(np.array([math.log(TRUE_K_LEAK / cal.start[0])]))
    assert np.max(np.abs(y["theta"] - sim.output("theta"))) < 1e-4 * math.radians(0.2)
    assert np.max(np.abs(y["dp"] - sim.output("dp"))) < 1e-4 * 1e4


def test_chunked_runs_match_one_run(trace):
    """Check: consistency — a long stretch is integrated in runs of at most CHUNK samples (bounded CasADi
    memory); with CHUNK = 7 the outputs and sensitivities equal those of one run per stretch within 1e-3 of
    the noise (the BDF history restarts at every run, within the tolerance rtol 1e-8)."""
    model, tr, _ = trace
    cal = calibrate.Calibration(model, tr, ["pump.K_leak"])
    q = np.array([0.1])
    Y1, dY1 = cal.simulate(q)
    cal.CHUNK = 7
    assert len(cal._chunks()) > 8
    Y2, dY2 = cal.simulate(q)
    assert np.max(np.abs(Y2[0] - Y1[0])) < 1e-3 * math.radians(0.2)
    assert np.max(np.abs(Y2[1] - Y1[1])) < 1e-3 * 1e4
    assert np.max(np.abs(dY2 - dY1)) < 1e-5 * np.max(np.abs(dY1))


def test_sensitivities_match_finite_differences(trace):
    """Source: independent — central finite differences (step 1e-4 in ln p) of the fit's outputs.
    The forward sensitivities ∂y/∂ln p of θ and Δp at every sample (K_leak and T_c, the rest state's
    sensitivity included) agree with the differences to 1e-4 of their largest value (measured 1.1e-5)."""
    model, tr, _ = trace
    cal = calibrate.Calibration(model, tr, ["pump.K_leak", "pump.T_c"], rtol=1e-10)
    q = np.array([0.1, -0.05])
    _, dY = cal.simulate(q)
    for j in range(2):
        e = np.zeros(2)
        e[j] = 1e-4
        fd = (cal.simulate(q + e)[0] - cal.simulate(q - e)[0]) / 2e-4
        for k in range(2):
            assert np.max(np.abs(dY[k, :, j] - fd[k])) < 1e-4 * np.max(np.abs(fd[k]))


def test_fit_is_the_minimum_of_its_cost(fit_leakage):
    """Source: independent — scipy's bounded Brent minimisation of the same least-squares cost.
    The estimate minimises the cost weighted by the noise levels of the last pass (Brent, tolerance 1e-10,
    finds the same K_leak within 0.02 standard deviations), and those weights agree with the residuals' own
    noise levels within 2 %."""
    from scipy.optimize import minimize_scalar

    cal, res = fit_leakage
    last = cal.passes[-1]["sigma_used"]
    th = math.exp(res.fit["q"][0])
    sd = res.estimates[0].sd / cal.start[0]
    r = minimize_scalar(lambda t: cal.cost(np.array([t]), last), bounds=(th - 5 * sd, th + 5 * sd),
                        method="bounded", options={"xatol": 1e-10 * th})
    assert abs(r.x - th) < 0.02 * sd
    resid = cal._noise_levels(res.fit["raw"], 1)
    for o in cal.outputs:
        assert resid[o] == pytest.approx(last[o], rel=0.02)


def test_converged_verdict_fails_on_an_iteration_limit(trace):
    """Check: consistency — ``converged`` is the Gauss–Newton step below 1e-3 sd: with one iteration allowed
    from a start 20 % off, the step is still large, the fit reports not converged and says so."""
    model, tr, _ = trace
    res = calibrate.calibrate(model, tr, ["pump.K_leak"], max_iter=1, max_passes=1)
    assert not res.converged
    assert "iteration limit" in res.status
    assert any("did not converge" in w for w in res.warnings)


def test_poor_fit_is_reported(trace):
    """Source: independent — the trace was made with the nominal pump displacement; the fit is given one 40 %
    larger, which no leakage value can make up for: the χ² of the residuals against the data's noise and
    their Ljung–Box statistic have p-values far below 0.01, and the warning says misfit."""
    model, tr, _ = trace
    p = model.p_nominal.copy()
    p[model.index("p", "pump.D_r")] *= 1.4
    res = calibrate.calibrate(model, tr, ["pump.K_leak"], p=p)
    assert res.misfit["misfit"]
    assert res.misfit["p_value_chi2"] < 1e-6
    assert any(w.startswith("misfit") for w in res.warnings), res.warnings


def test_wrong_fixed_friction_coefficient_warns(trace100):
    """Source: independent — a CVODES trace made with the nominal pressure-proportional torque loss C_f.
    Fitting K_leak and b_p with C_f fixed 25 % too high must warn (misfit p-values below 0.01); the same fit
    with the true C_f does not (both p-values above 0.01) and its intervals hold the true values."""
    model, tr, _ = trace100
    start = {"pump.K_leak": 2.2e-13, "pump.b_p": 1.5e-6}
    good = calibrate.calibrate(model, tr, ["pump.K_leak", "pump.b_p"], start=start)
    assert not good.misfit["misfit"] and good.misfit["p_value_chi2"] > 0.01
    assert good.misfit["ljung_box"]["p_value"] > 0.01
    for e in good.estimates:
        truth = model.p_nominal[model.index("p", e.name)]
        assert e.ci95[0] <= truth <= e.ci95[1]
    p = model.p_nominal.copy()
    p[model.index("p", "pump.C_f")] *= 1.25
    bad = calibrate.calibrate(model, tr, ["pump.K_leak", "pump.b_p"], start=start, p=p)
    assert bad.misfit["misfit"]
    assert bad.misfit["p_value_chi2"] < 0.01 and bad.misfit["ljung_box"]["p_value"] < 0.01
    assert any(w.startswith("misfit") for w in bad.warnings)


def test_given_noise_uses_the_exact_chi2(trace100):
    """Source: analytic — with the sensors' true noise levels given, χ² of the whitened residuals follows
    χ²(N − n_q): its p-value is the regularised upper incomplete gamma function, and here (a correct model)
    above 0.01; intervals are then those of the given noise (no re-weighting: one pass)."""
    from scipy.stats import chi2

    model, tr, _ = trace100
    noise = {o: calibrate.SYNTHETIC_NOISE[o] for o in ("theta", "dp")}
    res = calibrate.calibrate(model, tr, ["pump.K_leak"], noise=noise)
    mf = res.misfit
    assert mf["noise_model"] == "given" and res.passes == 1
    assert mf["p_value_chi2"] == pytest.approx(chi2.sf(mf["chi2"], mf["dof"]), rel=1e-9)
    assert mf["p_value_chi2"] > 0.01


def test_noise_estimate_variance_constant():
    """Source: independent — Monte Carlo of the second-difference (MAD) noise estimate on white noise.
    N var(ln σ̂²) over 2000 series of 500 samples is MAD_D2_VAR (8) within 10 %: the spread the χ² test
    adds for an estimated noise level."""
    rng = np.random.default_rng(0)
    v = []
    for _ in range(2000):
        d2 = np.diff(rng.normal(size=500), 2)
        s = np.median(np.abs(d2 - np.median(d2))) * 1.4826 / math.sqrt(6.0)
        v.append(math.log(s * s))
    assert np.var(v) * 500 == pytest.approx(calibrate.MAD_D2_VAR, rel=0.1)


def test_ljung_box_against_the_formula(trace100):
    """Source: analytic — Q = N(N+2) Σ_k ρ_k²/(N−k) written out for a seeded AR(1) series (ρ = 0.6, 301
    samples): the misfit test's statistic equals it and its p-value is below 1e-6; white noise gives
    p > 0.01."""
    model, tr, _ = trace100
    cal = calibrate.Calibration(model, tr, ["pump.K_leak"])
    rng = np.random.default_rng(2)
    n = cal._rows["theta"].size
    e = np.zeros(n)
    for k in range(1, n):
        e[k] = 0.6 * e[k - 1] + rng.normal()
    raw = {"theta": e, "dp": rng.normal(size=cal._rows["dp"].size)}
    sig = {"theta": 1.0, "dp": 1.0}
    out = cal.misfit_tests(raw, sig, 1)
    h = out["ljung_box"]["per_output"]["theta"]["lags"]
    ec = e - e.mean()
    rho = [float(ec[k:] @ ec[:-k] / (ec @ ec)) for k in range(1, h + 1)]
    Q = n * (n + 2) * sum(r * r / (n - k) for k, r in enumerate(rho, start=1))
    assert out["ljung_box"]["per_output"]["theta"]["Q"] == pytest.approx(Q, rel=1e-12)
    assert out["ljung_box"]["per_output"]["theta"]["p_value"] < 1e-6
    assert out["ljung_box"]["per_output"]["dp"]["p_value"] > 0.01


def test_reports_unidentifiable_pair_before_the_solve(trace):
    """Source: analytic — K_leak and ν_ref enter the model only as the product K_leak ν_ref/ν: the data see
    ln K_leak + ln ν_ref only, and the null direction of the Fisher information is (1, −1)/√2. The verdict lists that direction before the solve (weights ±0.707), fixes
    one of the two at its start and fits the other: the fitted product K_leak ν_ref is the true one within
    its interval, and no solver failure."""
    model, tr, _ = trace
    res = calibrate.calibrate(model, tr, ["pump.K_leak", "pump.nu_ref"]).as_dict()
    ident = res["identifiability"]
    assert ident["rank"] == 1
    d = ident["directions"][0]
    assert set(d["parameters"]) == {"pump.K_leak", "pump.nu_ref"}
    assert [abs(v) for v in d["weights"].values()] == pytest.approx([2 ** -0.5] * 2, abs=1e-3)
    assert set(res["unidentifiable"]) == {"pump.K_leak", "pump.nu_ref"}
    fixed = [n for n, e in res["estimates"].items() if e["fixed"]]
    assert len(fixed) == 1 and res["verdict"] == "fitted" and res["solver"]["converged"]
    nu0 = model.p_nominal[model.index("p", "pump.nu_ref")]
    prod = res["estimates"]["pump.K_leak"]["value"] * res["estimates"]["pump.nu_ref"]["value"]
    assert prod == pytest.approx(TRUE_K_LEAK * nu0, rel=0.05)


@pytest.fixture(scope="module")
def steady_trace():
    """3 s at rest at 1 A (default rung: leakage pump, air in the oil), 100 Hz, θ and Δp with noise."""
    from hydrogrip import scenes
    from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, simulate

    sc = scenes.get("free-bending")
    _, params = scenes.resolve_args(sc, {})
    model = scenes.build_model(sc, None, None, params)
    x0, _ = model.rest_state(1.0)
    sim = simulate(model, x0, InputSchedule({"i_cmd": [(0.0, 1.0)]}), 3.0,
                   SimOptions(rtol=1e-10, atol=1e-12, dt_out=0.01))
    rng = np.random.default_rng(5)
    cols = {o: (model.unit("y", o), sim.output(o) + rng.normal(0, calibrate.SYNTHETIC_NOISE[o], sim.t.size))
            for o in ("theta", "dp")}
    for n in model.input_names:
        cols[n] = (model.unit("u", n), sim.u[:, model.index("u", n)])
    return model, calibrate.Trace(t=sim.t, columns=cols, path="steady"), sim


def test_steady_trace_gives_an_identifiability_verdict(steady_trace):
    """Source: analytic — at rest the data hold one pressure and one angle, which the torque balance ties to
    C_f; the leakage only sets the pump's speed, which is not measured: the Fisher information in
    (ln K_leak, ln C_f) has rank 1. The result is an identifiability verdict (K_leak unidentifiable, fixed,
    C_f fitted with the truth inside its interval), never a solver failure; ``stop`` gives the verdict with
    no fit."""
    model, tr, sim = steady_trace
    res = calibrate.calibrate(model, tr, ["pump.K_leak", "pump.C_f"])
    assert res.identifiability["rank"] == 1
    assert res.identifiability["fixed"] == ["pump.K_leak"] and "pump.K_leak" in res.unidentifiable
    assert res.verdict == "fitted" and res.converged
    cf = res.estimates[1]
    truth = model.p_nominal[model.index("p", "pump.C_f")]
    assert cf.ci95[0] <= truth <= cf.ci95[1]
    stop = calibrate.calibrate(model, tr, ["pump.K_leak", "pump.C_f"], on_unidentifiable="stop")
    assert stop.verdict == "unidentifiable" and stop.iterations == 0
    json.dumps(stop.as_dict(), allow_nan=False)


def test_progress_line_updates(fit_leakage):
    """Check: interface — with a progress stream, every iteration rewrites one line (carriage return) with
    the iteration, the objective, the accepted step's length and the Gauss–Newton step; the objective and
    the step length move; the fit ends with a newline and the
    same estimate."""
    cal, res = fit_leakage
    buf = io.StringIO()
    again = cal.solve(progress_stream=buf)
    text = buf.getvalue()
    lines = [s for s in text.split("\r") if s.strip()]
    assert len(lines) >= again.iterations >= 1 and text.endswith("\n")
    objectives = {s.split("objective")[1].split()[0] for s in lines}
    assert len(objectives) >= 2
    assert all("GN step" in s for s in lines)
    # the accepted step's length |Δ ln p| moves too (nan before the first step of each weighting pass)
    steps = [float(s.split("|Δln p|")[1].split()[0]) for s in lines]
    taken = [v for v in steps if not math.isnan(v)]
    assert math.isnan(steps[0]) and len(set(taken)) >= 2 and all(v > 0 for v in taken)
    assert again.estimates[0].value == pytest.approx(res.estimates[0].value, rel=1e-9)


def test_cli_accepts_simulate_csv(tmp_path, capsys):
    """Check: interface — the CSV of `hydrogrip simulate --out` (display units) is read and fitted.
    `hydrogrip simulate --out` writes display units (deg, MPa, rpm); calibrate reads them back and, on the
    noise-free trace, returns the nominal K_leak it was made with; the JSON carries the misfit and
    identifiability sections and the plot is written (again only with --force)."""
    csv = tmp_path / "fb.csv"
    assert main(["simulate", "free-bending", "--fidelity", "minimal", "--t-end-s", "1.0", "--dt-out-s", "0.05",
                 "--rtol", "1e-10", "--atol", "1e-12", "--out", str(csv), "--quiet"]) == 0
    capsys.readouterr()
    argv = ["calibrate", "--data", str(csv), "--scene", "free-bending", "--fidelity", "minimal",
            "--estimate", "pump.K_leak", "--set", "pump.K_leak=2e-13", "--outputs", "theta,dp", "--json",
            "--quiet", "--plot-dir", str(tmp_path / "plots")]
    rc = main(argv)
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["estimates"]["pump.K_leak"]["value"] == pytest.approx(2.5e-13, rel=2e-3)
    assert "p_value_chi2" in out["misfit"] and out["identifiability"]["rank"] == 1
    assert (tmp_path / "plots" / "calibration_fit.png").stat().st_size > 0
    assert main(argv) == 2 and "--force" in capsys.readouterr().err
    assert main(argv + ["--force"]) == 0


def test_cli_memory_refusal_and_decimation(tmp_path, capsys):
    """Check: interface — the fit's memory is estimated before the trace is read: a 3 s trace at 1 kHz is
    refused under a 5 MB limit with the numbers (samples, GB, the limit) and the way out; --decimate 20
    brings it under the limit and fits every 20th sample; --window keeps only the rows inside it."""
    csv = tmp_path / "fb.csv"
    assert main(["simulate", "free-bending", "--fidelity", "minimal", "--t-end", "3.0", "--dt-out", "0.001",
                 "--rtol", "1e-10", "--atol", "1e-12", "--out", str(csv), "--quiet"]) == 0
    capsys.readouterr()
    base = ["calibrate", "--data", str(csv), "--fidelity", "minimal", "--estimate", "pump.K_leak",
            "--outputs", "theta,dp", "--quiet", "--json", "--max-memory-gb", "0.005"]
    assert main(base) == 2
    err = capsys.readouterr().err
    assert "GB" in err and "3002 samples" in err and "--decimate" in err and len(err.strip().splitlines()) == 1
    assert main(base + ["--decimate", "20"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["trace"]["rows_read"] == 3001 and out["memory"]["residuals"] == 2 * 151
    assert main(base + ["--decimate", "20", "--window", "0:1.5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["trace"]["rows_fitted"] == 1501 and out["memory"]["residuals"] == 2 * 76


def _write(path, text):
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("body, needle", [
    ("t [s],theta [deg],dp [MPa],i_cmd [A],F_d [N]\n0,1,0,0,0\n0.1,2,0.1,1,0\n0.1,3,0.2,1,0\n", "increase"),
    ("t [s],theta [deg],dp [MPa],i_cmd [A],F_d [N]\n0,1,0,0,0\n0.1,nan,0.1,1,0\n0.2,3,0.2,1,0\n", "nan"),
    ("t [s],theta [mm],dp [MPa],i_cmd [A],F_d [N]\n0,1,0,0,0\n0.1,2,0.1,1,0\n0.2,3,0.2,1,0\n", "not a unit of rad"),
    ("t [s],theta [deg],i_cmd [A],F_d [N]\n0,1,0,0\n0.1,2,1,0\n0.2,3,1,0\n", "missing column"),
    ("time,theta [deg]\n0,1\n0.1,2\n0.2,3\n", "name [unit]"),
])
def test_cli_bad_trace(tmp_path, capsys, body, needle):
    """Check: interface — bad traces: one line naming the problem, exit 2, no traceback."""
    path = _write(tmp_path / "bad.csv", body)
    rc = main(["calibrate", "--data", path, "--scene", "free-bending", "--fidelity", "minimal",
               "--estimate", "pump.K_leak", "--outputs", "theta,dp", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert needle.lower() in err.lower() and "Traceback" not in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("extra, needle", [
    (["--estimate", "pump.K_lek"], "--estimate"),
    (["--estimate", "pump.K_leak", "--decimate", "0"], "--decimate"),
    (["--estimate", "pump.K_leak", "--window", "2:1"], "--window"),
    (["--estimate", "pump.K_leak", "--noise", "theta=-1deg"], "--noise"),
    (["--estimate", "pump.K_leak", "--rtol", "0.5"], "--rtol"),
])
def test_cli_bad_flags(tmp_path, capsys, extra, needle):
    """Check: interface — bad flags are refused before any work: exit 2, one line naming the flag."""
    path = _write(tmp_path / "ok.csv", "t [s],theta [deg],dp [MPa],i_cmd [A],F_d [N]\n0,1,0,0,0\n0.1,2,0.1,1,0\n"
                                       "0.2,3,0.2,1,0\n")
    rc = main(["calibrate", "--data", path, "--fidelity", "minimal", "--quiet"] + extra)
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1
