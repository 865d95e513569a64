"""The noisy sensors (dynamics/components/sensors.py level ``noisy``) in the compiled closed loop, and the tuner's
linear noise model."""

import math

import numpy as np
import pytest

from hydrogrip import scenes
import importlib

lin = importlib.import_module("hydrogrip.controllers.linearize")
from hydrogrip.controllers.loop import LoopOptions, READOUT_NAMES, readout_inputs, run_closed_loop, sample_inputs
from hydrogrip.dynamics.components import sensors as sn
from hydrogrip.dynamics.plant import Fidelity, PlantModel

T = 1e-3


def test_noise_table_has_the_stated_rms_and_band():
    """Source: analytic — the stationary AR(1) ``n_k = a n_(k−1) + σ√(1 − a²) w_k`` has variance σ² and lag-1
    autocorrelation a = exp(−T/τ); the same seed gives the same table, another seed another one."""
    s_th, tau_th, s_p, tau_p = math.radians(0.3), 15e-3, 5e3, 1e-3
    N, phase = sn.noise_table(200_000, T, s_th, tau_th, s_p, tau_p, seed=7)
    for row, s, tau in ((N[0], s_th, tau_th), (N[1], s_p, tau_p)):
        a = math.exp(-T / tau)
        assert np.std(row) == pytest.approx(s, rel=0.02)
        assert np.corrcoef(row[1:], row[:-1])[0, 1] == pytest.approx(a, abs=0.01)
    N2, phase2 = sn.noise_table(200_000, T, s_th, tau_th, s_p, tau_p, seed=7)
    assert np.array_equal(N, N2) and phase == phase2 and 0.0 <= phase < 1.0
    N3, _ = sn.noise_table(1000, T, s_th, tau_th, s_p, tau_p, seed=8)
    assert not np.array_equal(N[:, :1000], N3)


def test_noise_psd_integrates_to_the_variance():
    """Source: analytic — the two-sided PSD of the sampled noise integrates over (−1/2T, 1/2T) to σ²."""
    f = np.linspace(-0.5 / T, 0.5 / T, 200_001)
    for s, tau in ((math.radians(0.3), 15e-3), (5e3, 1e-3)):
        assert np.trapezoid(sn.ar1_psd(f, T, s, tau), f) == pytest.approx(s * s, rel=1e-6)


def test_encoder_speed_is_the_count_difference():
    """Source: analytic — at a constant speed ω the count difference over a sample is within one count of ω T,
    and the mean over many samples is ω to (one count)/(n T)."""
    q = sn.encoder_quantum(4096)
    w, n = 15.3, 2000
    phi = 0.37 * q + w * T * np.arange(n + 1)
    om = sn.encoder_speed(phi[:-1], phi[1:], 4096, T)
    assert np.all(np.abs(om - w) < q / T + 1e-9)
    assert set(np.round(om * T / q).astype(int)) <= {int(w * T / q), int(w * T / q) + 1}
    assert np.mean(om) == pytest.approx(w, abs=q / (n * T) + 1e-12)


@pytest.fixture(scope="module")
def noisy_run():
    return scenes.run("disturbance", overrides="oil=air,sensors=noisy", t_end=1.3, seed=3)


def test_the_loop_applies_the_seeded_read_out(noisy_run):
    """The readings the law saw are the lagged outputs plus the seed's noise table, and the encoder's count
    difference of the true speed integrated by the trapezoidal rule.

    Source: independent — the noise table regenerated from the seed, the encoder recomputed in numpy from the
    run's true speed."""
    r = noisy_run
    model, res, sig = r.model, r.result, r.extra
    cl_sig = {n: None for n in READOUT_NAMES}
    assert set(cl_sig) == {"theta_sampled", "dp_sampled", "omega_sampled"}
    sp = model.params.sensor
    n = len(res.t) - 1
    table, phase = sn.noise_table(n, T, sp.sigma_theta, sp.tau_theta, sp.sigma_p, sp.tau_p, seed=3)
    th = res.output("theta_meas")[:n] + table[0]
    dp = res.output("dp_meas")[:n] + table[1]
    om = res.output("omega")[:n]
    q = sn.encoder_quantum(sp.counts_per_rev)
    phi = phase * q + np.r_[0.0, np.cumsum(0.5 * T * (om[1:] + om[:-1]))]
    phi_prev = np.r_[phase * q - T * om[0], phi[:-1]]
    om_enc = (np.floor(phi / q) - np.floor(phi_prev / q)) * q / T
    assert np.allclose(sig["theta_sampled"][0][:n], th, rtol=0, atol=1e-12)
    assert np.allclose(sig["dp_sampled"][0][:n], dp, rtol=0, atol=1e-6)
    # the encoder agrees sample for sample (a count edge met within rounding may differ by one count)
    assert np.mean(np.isclose(sig["omega_sampled"][0][:n], om_enc, atol=1e-6)) > 0.999


def test_one_seed_one_run_and_the_hold_noise_metrics(noisy_run):
    """Same seed → bitwise the same run; another seed → another noise; the hold-noise metrics read the run.

    Check: consistency — ``current_noise_rms_a`` is the rms of i_cmd about its mean over the stated window;
    with ideal sensors it is zero (a steady hold)."""
    again = scenes.run("disturbance", overrides="oil=air,sensors=noisy", t_end=1.3, seed=3)
    assert np.array_equal(again.result.x, noisy_run.result.x)
    other = scenes.run("disturbance", overrides="oil=air,sensors=noisy", t_end=1.3, seed=4)
    assert not np.array_equal(other.result.x, noisy_run.result.x)
    m = noisy_run.metrics
    t, i = noisy_run.result.t, noisy_run.extra["i_cmd"][0]
    a, b = m["noise_window_s"]
    w = (t >= a) & (t < b)
    assert m["current_noise_rms_a"] == pytest.approx(np.std(i[w]), rel=1e-12)
    assert m["current_noise_pct"] == pytest.approx(100 * np.std(i[w]) / np.mean(i[w]), rel=1e-12)
    assert m["current_noise_rms_a"] > 0.01 and m["p_ref_noise_rms_mpa"] > 1e-3
    ideal = scenes.run("disturbance", t_end=1.3).metrics
    assert ideal["current_noise_rms_a"] < 1e-9 and ideal["p_ref_noise_rms_mpa"] < 1e-9


def test_seed_must_be_a_whole_number_in_range():
    """Check: interface — ``--seed`` refuses a fraction and a negative number before the run (InputError)."""
    from hydrogrip.dynamics.errors import InputError

    for bad in (1.5, -1):
        with pytest.raises(InputError, match="seed"):
            scenes.run("disturbance", overrides="oil=air,sensors=noisy", t_end=0.01, seed=bad)


def test_fixed_and_stepper_engines_read_the_same_noise():
    """Source: independent — CVODES (the ``stepper`` engine, the loop's own control function per sample) against
    the compiled RK4 loop on the noisy read-out, same seed: the trajectories agree to the engines' usual 1e-4."""
    model = scenes.build_model("disturbance", overrides="oil=air,sensors=noisy")
    from hydrogrip.closed_loop import make_controller

    sc = scenes.get("disturbance")
    a, _ = scenes.resolve_args(sc, {})
    ctrl = make_controller(model, a)
    th = float(a["theta_ref"])
    x0, u0 = model.operating_point(th)
    xc0 = ctrl.steady_state(x0, u0, th)
    sched = {"theta_ref": th, "F_d": [(0.0, 0.0), (0.05, 20.0)]}
    fx = run_closed_loop(model, ctrl, x0, xc0, sched, 0.15, LoopOptions(), seed=5)
    st = run_closed_loop(model, ctrl, x0, xc0, sched, 0.15, LoopOptions(engine="stepper"), seed=5)
    th_f, th_s = fx.result.output("theta"), st.result.output("theta")
    span = np.ptp(th_f) + 1e-6
    assert np.max(np.abs(th_f - th_s)) < 1e-3 * span + 1e-7
    assert np.max(np.abs(fx.signals["i_cmd"] - st.signals["i_cmd"])) < 1e-2 * np.ptp(fx.signals["i_cmd"]) + 1e-6


def test_encoder_augment_reads_the_mean_of_two_samples():
    """Source: analytic — the augmented output is (ω_k + ω_(k−1))/2 of the plain system's ω, simulated side by
    side (numpy recursion)."""
    rng = np.random.default_rng(0)
    A = np.diag([0.9, 0.5]) + 0.05 * rng.standard_normal((2, 2))
    B = rng.standard_normal((2, 1))
    C = np.array([[1.0, 0.0], [0.3, -0.7]])
    D = np.array([[0.0], [0.2]])
    A2, B2, C2, D2 = lin.encoder_augment(A, B, C, D, 1)
    u = rng.standard_normal(50)
    x, x2, w_prev = np.zeros(2), np.zeros(3), 0.0
    for k in range(50):
        y, y2 = C @ x + D[:, 0] * u[k], C2 @ x2 + D2[:, 0] * u[k]
        assert y2[0] == pytest.approx(y[0], abs=1e-12)
        assert y2[1] == pytest.approx(0.5 * (y[1] + w_prev), abs=1e-12)
        w_prev = y[1]
        x, x2 = A @ x + B[:, 0] * u[k], A2 @ x2 + B2[:, 0] * u[k]


def test_linear_current_noise_equals_a_lyapunov_computation():
    """The tuner's current-noise figure (frequency-domain integral of the closed loop's noise transfer on its log
    grid) against the variance of i_cmd from a discrete Lyapunov equation on a python-control interconnection of
    the plant, the law and the noise's shaping filters.

    Source: independent — python-control ``interconnect`` + scipy ``solve_discrete_lyapunov``."""
    import control
    from scipy.linalg import solve_discrete_lyapunov

    from hydrogrip.closed_loop import make_controller
    from hydrogrip.controllers.tuning import RobustSet, pi_response, plant_points

    model = PlantModel(Fidelity.named("standard", "sensors=noisy", object="weight-contact"))
    sc = scenes.get("disturbance")
    a, _ = scenes.resolve_args(sc, {})
    ctrl = make_controller(model, a)
    th = math.radians(60.0)
    f = np.logspace(-3, math.log10(0.999 / (2 * ctrl.dt)), 600)
    (pt,), _ = plant_points(model, ctrl, RobustSet.nominal_only(60.0, 2.0), f)
    kp, ki = ctrl.angle.kp, ctrl.angle.ki
    rms_tuner = pt.noise_current(ctrl.pressure.kp, ctrl.pressure.ki, pi_response(f, ctrl.dt, kp, ki / kp), f)
    # python-control: plant (with the encoder), the law with every gain, noise added to each measurement
    lp = lin.loops(model, ctrl, th, p=pt.p, sys=pt.sys)
    Pd = lp.plant_d
    law = lin.linear_law(ctrl, pt.sys.x_op, pt.sys.u_op, th, p=pt.p)
    B, D = law.ss()
    act = lin.signal_name(model.actuator)
    law_sys = control.ss(law.A, B, law.C, D, ctrl.dt, inputs=["theta_ref", "d_P", "m_theta", "m_dp", "m_omega"],
                         outputs=[act], name="law")
    sp, dt = model.params.sensor, ctrl.dt
    q = sn.encoder_quantum(sp.counts_per_rev)
    shape = []
    for name, s, tau in (("n_theta", sp.sigma_theta, sp.tau_theta), ("n_dp", sp.sigma_p, sp.tau_p)):
        a_ = math.exp(-dt / tau)
        b_ = s * math.sqrt(1 - a_ * a_)
        shape.append(control.ss([[a_]], [[b_]], [[a_]], [[b_]], dt, inputs=["w_" + name], outputs=[name], name=name))
    r12 = 1 / math.sqrt(12)
    shape.append(control.ss([[0.0]], [[r12]], [[q / dt]], [[-q / dt * r12]], dt, inputs=["w_n_omega"],
                            outputs=["n_omega"], name="n_omega"))
    sums = [control.summing_junction(inputs=[y, n], output=m, name="sum_" + m, dt=dt)
            for y, n, m in (("theta_meas", "n_theta", "m_theta"), ("dp_meas", "n_dp", "m_dp"),
                            ("omega", "n_omega", "m_omega"))]
    CL = control.interconnect([Pd, law_sys] + shape + sums, inputs=["w_n_theta", "w_n_dp", "w_n_omega"],
                              outputs=[act], check_unused=False)
    A_, B_, C_, D_ = (np.asarray(M) for M in (CL.A, CL.B, CL.C, CL.D))
    assert np.max(np.abs(np.linalg.eigvals(A_))) < 1.0
    from scipy.linalg import matrix_balance

    _, (sc_, _) = matrix_balance(A_, permute=False, separate=True)   # states in SI span 1e-12 … 1e6
    A_, B_, C_ = A_ * sc_[None, :] / sc_[:, None], B_ / sc_[:, None], C_ * sc_[None, :]
    # the direct (Kronecker) solver: the slow pole |z| = 0.99993 makes the bilinear-transform solver ill-posed
    P = solve_discrete_lyapunov(A_, B_ @ B_.T, method="direct")
    var = float((C_ @ P @ C_.T + D_ @ D_.T)[0, 0])
    assert rms_tuner == pytest.approx(math.sqrt(var), rel=0.01)


@pytest.mark.parametrize("argv, needles", [
    (["tune", "--max-current-noise-pct", "0"], ["--max-current-noise-pct", "(0, 1000]"]),
    (["tune", "--max-current-noise-pct", "2000"], ["--max-current-noise-pct", "(0, 1000]"]),
    (["tune", "--max-current-noise-pct", "5"], ["--max-current-noise-pct", "sensors=noisy"]),
    (["tune", "--component", "sensors=bogus"], ["sensors", "noisy"]),
    (["simulate", "disturbance", "--seed", "1.5"], ["--seed"]),
    (["simulate", "disturbance", "--seed", "-1"], ["--seed"]),
])
def test_tune_and_seed_flags_refuse_bad_input(capsys, argv, needles):
    """Check: interface — exit 2 with one line naming the flag and its range, before any work."""
    from hydrogrip.cli import main

    rc = main(list(argv))
    out, err = capsys.readouterr()
    assert rc == 2, (rc, out, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in err, (n, err)


def test_failed_specs_names_each_missed_spec():
    """A verdict that reads its numbers: every spec below its limit is named with the number, none when all hold.

    Check: consistency — hand-made verified figures on both sides of each limit."""
    from hydrogrip.controllers.tuning import Specs, failed_specs

    ok = {"phase_margin_deg": 61.0, "gain_margin_db": 11.0, "pressure_phase_margin_deg": 60.0,
          "pressure_gain_margin_db": 10.0, "linear_current_noise_pct": 9.9, "stable": True, "max_pole_radius": 0.99}
    spec = Specs(60.0, 10.0, 10.0)
    assert failed_specs(ok, spec) == []
    bad = dict(ok, pressure_phase_margin_deg=59.9, linear_current_noise_pct=10.1, stable=False, max_pole_radius=1.001,
               linear_current_noise_point="θ=30°")
    msgs = failed_specs(bad, spec)
    assert len(msgs) == 3
    assert msgs[0].startswith("pressure-loop PM 59.9") and "current noise 10.1 %" in msgs[1] and "unstable" in msgs[2]


@pytest.fixture(scope="module")
def noisy_design():
    from hydrogrip.controllers.control_law import ControllerParams
    from hydrogrip.controllers.tuning import RobustSet, Specs, tune

    model = PlantModel(Fidelity.named("standard", "sensors=noisy", object="weight-contact"))
    robust = RobustSet(theta_deg=(30.0, 60.0), mass_kg=(0.0, 2.0), spread=((), (("oil.T", "=", 253.15),)))
    return model, tune(model, math.radians(60.0), 2.0, robust, Specs(60.0, 10.0, 10.0), structure="load-ff",
                       params=ControllerParams(k_speed=1e-3), schedule="never")


def test_the_tuner_keeps_the_current_noise_within_its_spec(noisy_design):
    """With the noisy sensors the design's linear current noise is within 10 % of the hold current at every point,
    the design without the spec would pass more, and the verdict reads those numbers.

    Source: independent — python-control margins at every point (verify_design); the noise figure is the one
    checked against the Lyapunov computation above."""
    model, res = noisy_design
    v, s = res.verified, res.summary()
    rows = res.per_point
    assert res.schedule is None
    # the search's noise figure is the verification's (one computation), and within the spec at every point
    assert res.noise["linear_current_noise_pct_worst_one_pair"] == pytest.approx(v["linear_current_noise_pct"], rel=1e-9)
    assert all(r["linear_current_noise_pct"] <= 10.0 + 1e-9 for r in rows)
    assert v["linear_current_noise_pct"] == max(r["linear_current_noise_pct"] for r in rows)
    assert res.noise["without_noise_spec"]["linear_current_noise_pct_worst"] > 10.0
    assert res.noise["binding"] == "current noise"
    assert s["feasible"] == (s["failed_specs"] == [])
    assert v["n_checked_python_control"] == len(rows)


def test_an_unreachable_noise_spec_is_reported_not_met(noisy_design):
    """A noise spec no design can meet (0.1 % of the hold current) gives ``feasible: false`` with the noise named.

    Check: consistency — the verdict must fail."""
    from hydrogrip.controllers.control_law import ControllerParams
    from hydrogrip.controllers.tuning import RobustSet, Specs, tune

    model, _ = noisy_design
    res = tune(model, math.radians(60.0), 2.0, RobustSet.nominal_only(60.0, 2.0), Specs(60.0, 10.0, 0.1),
               structure="load-ff", params=ControllerParams(k_speed=1e-3))
    s = res.summary()
    assert not s["feasible"] and any(m.startswith("current noise") for m in s["failed_specs"])


def test_reported_worst_margins_are_python_controls_minimum():
    """The known case of issue 26: the then default law's (now ``FIXED_OIL_TUNED``) current-break margin, which the
    old verification reported as 95.4°, is python-control's at (30°, 0 kg, K_leak × 0.5) (62.1° then) once every
    point is checked.

    Source: independent — python-control (``loops`` + ``stability_margins``) at that point, rebuilt here."""
    from hydrogrip.closed_loop import STRUCTURE
    from hydrogrip.closed_loop import FIXED_OIL_TUNED as TUNED
    from hydrogrip.controllers.control_law import ControllerParams
    from hydrogrip.controllers.tuning import LoopDesign, RobustSet, Specs, TuneResult, plant_points, verify_design

    model = PlantModel(Fidelity.named("standard", object="weight-contact"))
    d = lambda kp, ki: LoopDesign(kp, ki, float("nan"), float("nan"), float("nan"), (0.0, 0.0), True)  # noqa: E731
    res = TuneResult(d(TUNED["kp"], TUNED["ki"]), d(TUNED["kp_p"], TUNED["ki_p"]), None, Specs(), 1000.0, 0, [],
                     structure="load-ff", params=ControllerParams(k_speed=STRUCTURE["k_speed"]))
    ctrl = res.controller(model)
    f = np.logspace(-3, math.log10(0.999 / (2 * ctrl.dt)), 600)
    robust = RobustSet(theta_deg=(30.0, 60.0), mass_kg=(0.0,), spread=((), (("pump.K_leak", 0.5),)))
    pts, _ = plant_points(model, ctrl, robust, f)
    v, rows = verify_design(model, res, pts, f)
    pt = next(p for p in pts if abs(math.degrees(p.theta) - 30.0) < 1e-9 and p.spread == (("pump.K_leak", 0.5),))
    lp = lin.loops(model, ctrl, pt.theta, p=pt.p)
    here = lin.loop_margins(lp.pressure_loop, ctrl.dt, f_min=f[0], n=len(f))["phase_margin_deg"]
    assert v["pressure_phase_margin_deg"] <= here + 1e-9
    assert v["pressure_phase_margin_deg"] == min(r["pressure_phase_margin_deg"] for r in rows)
    assert here == pytest.approx(62.1, abs=1.5)
    assert v["pressure_phase_margin_deg"] < 90.0


def test_batch_runs_see_the_same_noise_as_a_single_run():
    """``run_batch`` (gain sweeps) on the noisy sensors gives, pair by pair, the trajectory of ``run_closed_loop``
    with the same seed and substeps.

    Check: consistency — two engines over one compiled sample."""
    from hydrogrip.closed_loop import make_controller
    from hydrogrip.controllers.control_law import with_gains
    from hydrogrip.controllers.loop import run_batch

    model = scenes.build_model("disturbance", overrides="oil=air,sensors=noisy")
    a, _ = scenes.resolve_args(scenes.get("disturbance"), {})
    ctrl = make_controller(model, a)
    th = float(a["theta_ref"])
    x0, u0 = model.operating_point(th)
    xc0 = ctrl.steady_state(x0, u0, th)
    sched = {"theta_ref": th, "F_d": [(0.0, 0.0), (0.03, 20.0)]}
    opts = LoopOptions(substeps=2)
    gains = [(ctrl.angle.kp, ctrl.angle.ki), (0.5 * ctrl.angle.kp, ctrl.angle.ki)]
    batch = run_batch(model, ctrl, x0, xc0, sched, 0.08, gains, opts, seed=11)
    for (kp, ki), b in zip(gains, batch):
        one = run_closed_loop(model, with_gains(ctrl, kp, ki), x0, xc0, sched, 0.08, opts, seed=11)
        assert np.allclose(b["theta"], one.result.output("theta"), rtol=0, atol=1e-12)
        assert np.allclose(b["i_cmd"], one.signals["i_cmd"], rtol=0, atol=1e-9)


def test_linear_push_dip_is_linear_in_the_push():
    """Check: consistency — the linear model's dip scales with the push (10 N gives half of 20 N's) and is below the
    nonlinear dip on the same plant (the hinge friction linearised at rest is a stiff damper)."""
    from hydrogrip.closed_loop import make_controller

    model = PlantModel(Fidelity.named("standard", object="weight-contact"))
    a, _ = scenes.resolve_args(scenes.get("disturbance"), {})
    ctrl = make_controller(model, a)
    th = math.radians(60.0)
    p = model.param_vector({"object.m": 2.0})
    d20 = lin.linear_push_dip(model, ctrl, th, p=p, push=20.0)
    d10 = lin.linear_push_dip(model, ctrl, th, p=p, push=10.0)
    assert d10 == pytest.approx(0.5 * d20, rel=1e-9)
    nonlin = scenes.run("disturbance", fidelity=model.fidelity, params=model.params).metrics["max_angle_deviation_deg"]
    assert 0 < math.degrees(d20) < nonlin
