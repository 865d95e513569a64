"""Monte Carlo over the parameter estimates (hydrogrip.montecarlo, ``hydrogrip montecarlo``).

Independent references: scipy.stats for the interval maths (``binomtest(...).proportion_ci`` with the
Wilson and exact methods, ``quantile_test(...).confidence_interval``) and a Kolmogorov–Smirnov test of the
sampled distributions; the deterministic ``disturbance`` scene (``scenes.run``: the closed loop through
``run_closed_loop``, another code path) for a study whose distributions are points at the nominal values;
and the friction-margin definition (dropped ⇔ min margin < 0) for the proxy outcome of the weight-contact
object; the body's own drop event in the deterministic scene (``scenes.run`` with ``object=body`` →
``object_report``) for the body's outcome.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from hydrogrip import montecarlo as mc
from hydrogrip import scenes
from hydrogrip.cli import main
from hydrogrip.dynamics.errors import InputError


@settings(derandomize=True, max_examples=60, deadline=None)
@given(n=st.integers(1, 3000), frac=st.floats(0, 1), conf=st.sampled_from([0.8, 0.9, 0.95, 0.99]))
def test_binomial_intervals_match_scipy(n, frac, conf):
    """Source: independent — scipy.stats.binomtest proportion_ci (wilson, exact)."""
    k = int(round(frac * n))
    ref = stats.binomtest(k, n)
    w = ref.proportion_ci(conf, method="wilson")
    cp = ref.proportion_ci(conf, method="exact")
    assert np.allclose(mc.wilson_interval(k, n, conf), (w.low, w.high), rtol=1e-9, atol=1e-12)
    assert np.allclose(mc.clopper_pearson_interval(k, n, conf), (cp.low, cp.high), rtol=1e-9, atol=1e-12)


def test_binomial_interval_bad_input():
    """Check: interface — errors."""
    with pytest.raises(InputError, match="0 <= k <= n"):
        mc.wilson_interval(5, 3)
    with pytest.raises(InputError, match="confidence"):
        mc.clopper_pearson_interval(1, 3, 1.5)


@pytest.mark.parametrize("n", [7, 40, 250, 1001])
@pytest.mark.parametrize("q", [0.05, 0.5, 0.95])
def test_quantile_interval_matches_scipy(n, q):
    """Distribution-free order-statistic interval = scipy's quantile_test interval (nan there = ∓inf here).

    Source: independent — scipy.stats.quantile_test confidence_interval"""
    x = np.random.default_rng(n).lognormal(size=n)
    ci = stats.quantile_test(x, q=1.0, p=q).confidence_interval(0.95)
    _, lo, hi = mc.quantile_interval(x, q, 0.95)
    assert lo == (-math.inf if np.isnan(ci.low) else ci.low)
    assert hi == (math.inf if np.isnan(ci.high) else ci.high)


@pytest.fixture(scope="module")
def model():
    """The weight-contact plant, asked for explicitly (the scene's default object level may change)."""
    return mc.study_model("disturbance", object="weight-contact")


def test_parse_vary_and_draw(model):
    """Source: independent — Kolmogorov–Smirnov tests against scipy.stats distributions."""
    d = mc.parse_vary(["pump.K_leak=lognormal:nom:0.5,oil.alpha0=uniform:0.001:0.02",
                       "object.k_c=loguniform:1e4:1e5", "finger.b_theta=triangular:0.1:0.14:0.2"], model)
    assert [x.name for x in d] == ["pump.K_leak", "oil.alpha0", "object.k_c", "finger.b_theta"]
    assert d[0].args == (2.5e-13, 0.5)
    S = mc.draw(d, 4000, 7, model)
    assert np.array_equal(S, mc.draw(d, 4000, 7, model))           # seeded
    assert not np.array_equal(S, mc.draw(d, 4000, 8, model))
    ks = [stats.kstest(S[:, 0], stats.lognorm(s=0.5, scale=2.5e-13).cdf),
          stats.kstest(S[:, 1], stats.uniform(0.001, 0.019).cdf),
          stats.kstest(np.log(S[:, 2]), stats.uniform(math.log(1e4), math.log(10)).cdf),
          stats.kstest(S[:, 3], stats.triang(c=0.4, loc=0.1, scale=0.1).cdf)]
    assert all(k.pvalue > 0.01 for k in ks), [k.pvalue for k in ks]


@pytest.mark.parametrize("spec, msg", [
    ("object.m=uniform:1:3", "not an estimate"),
    ("oil.beta=uniform:1e9:2e9", "does not enter"),          # constant-bulk modulus unused with oil=air
    ("pump.K_leek=uniform:0:1e-12", "unknown parameter"),
    ("pump.K_leak=gamma:1:2", "unknown distribution"),
    ("pump.K_leak=uniform:1e-13", "takes 2 numbers"),
    ("pump.K_leak=uniform:3e-13:1e-13", "LO < HI"),
    ("oil.alpha0=uniform:0.1:0.9", "valid range"),
    ("pump.K_leak=normal:nom:0", "spread > 0"),
    ("pump.K_leak=uniform:a:1", "not a number"),
    ("pump.K_leak", "GROUP.NAME=DIST"),
    ("pump.K_leak=uniform:0:1e-13,pump.K_leak=uniform:0:1e-13", "twice"),
])
def test_parse_vary_refuses(model, spec, msg):
    """Check: interface — errors."""
    with pytest.raises(InputError, match=msg):
        mc.parse_vary([spec], model)


def test_unbounded_samples_outside_range_are_refused(model):
    """Check: interface — errors."""
    d = mc.parse_vary(["oil.alpha0=normal:0.005:0.01"], model)   # negative air fractions
    with pytest.raises(InputError, match="outside the valid range"):
        mc.draw(d, 100, 1, model)


def test_point_distribution_reproduces_the_scene(model):
    """Distributions collapsed onto the nominal values (uniform over ±1e-12 relative) give the deterministic
    disturbance scene's dip, recovery, peak Δp and friction margin (scenes.run, run_closed_loop path); the
    documented values (docs/control.md, default load-ff law) are 0.168° dip, 1.133 MPa, margin ≥ 2.22 N (held).

    Check: consistency — the deterministic scene (run_closed_loop path)"""
    nom = float(model.p_nominal[model.param_names.index("pump.K_leak")])
    d = mc.parse_vary([f"pump.K_leak=uniform:{nom * (1 - 1e-12)!r}:{nom * (1 + 1e-12)!r}"], model)
    prob = mc.study_problem("disturbance", names=[x.name for x in d], object="weight-contact")
    rows, _ = mc.run_study(prob, mc.draw(d, 2, 1, model), workers=1, progress=False)
    ref = scenes.run("disturbance", overrides="object=weight-contact").metrics
    for r in rows:
        assert r["status"] == "ok" and r["held"] and not r["dropped"] and r["outcome_source"] == "proxy"
        assert r["dip_deg"] == pytest.approx(ref["max_angle_deviation_deg"], rel=1e-6)
        assert r["peak_dp_mpa"] == pytest.approx(ref["peak_dp_mpa"], rel=1e-6)
        assert r["min_margin_n"] == pytest.approx(ref["min_friction_margin_n"], rel=1e-6)
        assert r["recovery_s"] == pytest.approx(ref["recovery_time_s"], abs=1.5e-3)  # one 1 kHz sample
    # docs/control.md: the default load-ff law dips 0.168° (the paper's law: 1.33°)
    assert rows[0]["dip_deg"] == pytest.approx(0.168, abs=0.01) and rows[0]["min_margin_n"] > 1.4


def test_contact_angle_spread_drops_exactly_the_negative_margins(model):
    """A spread of the (assumed) contact angle θ_c makes some runs slip: 'dropped' is exactly min margin < 0,
    and the summary's counts and interval agree with the rows.

    Check: consistency — dropped ⇔ min margin < 0; scipy Spearman"""
    d = mc.parse_vary(["object.theta_c=uniform:0.70:0.90"], model)
    prob = mc.study_problem("disturbance", names=[x.name for x in d], t_end=2.0, object="weight-contact")
    rows, _ = mc.run_study(prob, mc.draw(d, 8, 2, model), workers=1, progress=False)
    ok = [r for r in rows if r["status"] == "ok"]
    assert ok and all(r["dropped"] == (r["min_margin_n"] < 0) == r["margin_negative"] for r in ok)
    assert all(r["outcome_source"] == "proxy" for r in rows)
    s = mc.summarize(rows, [x.name for x in d])
    k = sum(r["dropped"] for r in rows)
    assert 0 < k < len(rows)
    assert s["dropped"] == k and s["p_drop_wilson"] == list(mc.wilson_interval(k, len(rows)))
    rho = s["spearman"]["min_margin_n"]["object.theta_c"]
    assert rho == pytest.approx(stats.spearmanr([r["object.theta_c"] for r in ok], [r["min_margin_n"] for r in ok])
                                .statistic, rel=1e-12)


def test_cli_writes_results_and_plots(tmp_path, capsys):
    """Check: interface — command line, files."""
    out = tmp_path / "mc"
    rc = main(["montecarlo", "--runs", "4", "--seed", "3", "--t-end-s", "1.5", "--workers", "1", "--quiet",
               "--object", "weight-contact",
               "--vary", "pump.K_leak=lognormal:nom:0.3,oil.alpha0=uniform:0.002:0.01", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "drop probability" in text and "Clopper" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == 4 and s["seed"] == 3 and len(s["p_drop_wilson"]) == 2
    assert (out / "runs.csv").read_text().count("\n") == 5
    for png in ("montecarlo_hist.png", "montecarlo_params.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    assert (out / "runs.json").exists() and not (out / "runs.json.partial").exists()


@pytest.mark.parametrize("argv, msg", [
    (["--runs", "0"], "--runs"),
    (["--confidence", "1.2"], "--confidence"),
    (["--scene", "step"], "hold-and-push"),
    ([], "--vary"),
    (["--vary", "object.m=uniform:1:3"], "not an estimate"),
    (["--object", "weight-contact", "--vary", "ball.k_n=uniform:1e4:2e4"], "does not enter"),
    (["--object", "none"], "--object"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, capsys, argv, msg):
    """Check: interface — command-line errors."""
    base = ["montecarlo", "--quiet", "--out", str(tmp_path / "x")]
    if "--vary" not in argv and argv != []:
        argv = argv + ["--vary", "pump.K_leak=lognormal:nom:0.3"]
    rc = main(base + argv)
    err = capsys.readouterr().err
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_summary_leaves_out_runs_without_verdict():
    """A run whose steady-state solve failed has no verdict: counted, and left out of the drop fraction.

    Check: interface — statistics bookkeeping"""
    def row(status, dropped, dip):
        return {"status": status, "dropped": dropped, "dip_deg": dip, "recovery_s": 1.0, "peak_dp_mpa": 1.1,
                "min_margin_n": 1.0, "pump.K_leak": 2e-13, "outcome_source": "proxy"}
    rows = [row("ok", True, 1.0), row("ok", False, 2.0), row("cannot_hold", True, math.nan),
            row("solver_failed", False, math.nan)]
    s = mc.summarize(rows, ["pump.K_leak"])
    assert s["runs"] == 3 and s["dropped"] == 2 and s["solver_failed"] == 1
    assert s["p_drop_wilson"] == list(mc.wilson_interval(2, 3))
    assert s["status"] == {"solver_failed": 1, "ok": 2, "cannot_hold": 1}
    assert "1 without a verdict" in mc.summary_text(s)


# --- the ball as a body: the drop event ---------------------------------------------------------------------
@pytest.mark.parametrize("push, drops", [(20.0, False), (600.0, True)])
def test_body_outcome_is_the_bodys_drop_event(push, drops):
    """A study at the nominal parameters (a point distribution) with the ball as a body: a 20 N push holds, a
    600 N push drops it; 'held', 'dropped' and 'dropped_at_s' are the body's own drop event in the deterministic
    scene (scenes.run with object=body, another code path: run_closed_loop inside the scene → object_report),
    the 20 N push and the 2 kg ball's weight (19.6 N) are far below the push the nominal grip lets go at
    (the drop-test scene: 400 N with 20 N steps), 600 N far above it.

    Check: consistency — the body's drop event of the deterministic scene (object_report)"""
    from hydrogrip.object_report import object_report

    m = mc.study_model("disturbance", object="body")
    nom = float(m.p_nominal[m.param_names.index("pump.K_leak")])
    d = mc.parse_vary([f"pump.K_leak=uniform:{nom * (1 - 1e-12)!r}:{nom * (1 + 1e-12)!r}"], m)
    args = dict(t_end=0.8, push_start=0.5, push_duration=0.3, push=push)
    prob = mc.study_problem("disturbance", names=[x.name for x in d], object="body", **args)
    (row,), _ = mc.run_study(prob, mc.draw(d, 1, 1, m), workers=1, progress=False)
    sr = scenes.run("disturbance", overrides="object=body", **args)
    rep = object_report(sr.model, sr.result)
    assert row["outcome_source"] == "body"
    if not drops:
        assert row["status"] == "ok"          # settled (a dropped run's fingers may still swing at the end)
    assert row["held"] == rep["held"] == (not drops) and row["dropped"] == drops
    if drops:
        assert row["dropped_at_s"] == pytest.approx(rep["dropped_at_s"], abs=1.5e-3)   # one 1 kHz sample
        assert 0.5 < row["dropped_at_s"] < 0.8                                          # during the push
    else:
        assert math.isnan(row["dropped_at_s"]) and rep["dropped_at_s"] is None
        assert row["min_margin_n"] > 0 and not row["margin_negative"]
    assert row["slip_mm"] == pytest.approx(rep["slip_mm"], rel=1e-6, abs=1e-6)
    s = mc.summarize([row], ["pump.K_leak"])
    assert s["outcome_source"] == ["body"] and s["dropped"] == int(drops)


def test_cli_refuses_a_result_file_of_another_code_version(tmp_path, capsys):
    """``runs.json`` written by another hydrogrip version: one line naming --force, exit 2, nothing rewritten;
    ``--force`` starts the study over.

    Check: interface — command line, resume fingerprint with the code version"""
    out = tmp_path / "mc"
    argv = ["montecarlo", "--runs", "2", "--t-end-s", "0.5", "--workers", "1", "--quiet", "--no-plots",
            "--object", "weight-contact", "--vary", "pump.K_leak=lognormal:nom:0.3", "--out", str(out)]
    assert main(argv) == 0
    f = out / "runs.json"
    d = json.loads(f.read_text())
    d["code"]["source"] = "f" * 16
    f.write_text(json.dumps(d) + "\n")
    before = f.read_bytes()
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "another code version" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert f.read_bytes() == before
    assert main(argv + ["--force"]) == 0
    assert json.loads(f.read_text())["code"]["source"] != "f" * 16
