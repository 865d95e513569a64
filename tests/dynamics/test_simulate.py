"""Native simulation: solvers agree, stepping equals simulating, failures are clear errors (never NaN
or a shortened result), inputs and options are validated, results carry names and units."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from hydrogrip.dynamics.errors import InputError, SolverError
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, Stepper, energy_audit, simulate

STEP = {"i_cmd": [(0.0, 0.0), (0.05, 0.9)]}


@pytest.fixture(scope="module")
def standard():
    m = PlantModel(Fidelity.named("standard", object="none"))
    return m, m.rest_state(0.0)[0]


@pytest.fixture(scope="module")
def reference(standard):
    m, x0 = standard
    return simulate(m, x0, STEP, 1.0, SimOptions(rtol=1e-11, atol=1e-13, dt_out=0.01))


@pytest.mark.parametrize("options, tol", [
    (SimOptions(solver="cvodes", rtol=1e-6, atol=1e-8, dt_out=0.01), 1e-4),
    (SimOptions(solver="idas", rtol=1e-8, atol=1e-10, dt_out=0.01), 1e-5),
    (SimOptions(solver="collocation", fixed_step=2e-3, dt_out=0.01), 1e-4),
    (SimOptions(solver="rk", fixed_step=1e-4, dt_out=0.01), 1e-4),
])
def test_solvers_agree_with_a_tight_reference(standard, reference, options, tol):
    """θ [rad] and Δp (relative to its peak) of a current step, every solver against CVODES at 1e-11.

    Check: consistency — every integrator against CVODES at rtol 1e-11 on the same model.
    """
    m, x0 = standard
    r = simulate(m, x0, STEP, 1.0, options)
    np.testing.assert_array_equal(r.t, reference.t)
    assert np.max(np.abs(r.output("theta") - reference.output("theta"))) < tol
    dp_ref = reference.output("dp")
    assert np.max(np.abs(r.output("dp") - dp_ref)) < 10 * tol * np.max(dp_ref)
    assert np.ptp(reference.output("theta")) > 1.0


def test_tighter_tolerance_converges(standard, reference):
    """Check: consistency — the error against a tight reference falls as the tolerance tightens."""
    m, x0 = standard
    errs = []
    for rtol in (1e-5, 1e-7, 1e-9):
        r = simulate(m, x0, STEP, 1.0, SimOptions(rtol=rtol, atol=rtol * 1e-2, dt_out=0.01))
        errs.append(np.max(np.abs(r.output("theta") - reference.output("theta"))))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6


def test_stepper_equals_simulate(standard):
    """A discrete controller's zero-order hold: 100 Stepper steps of 10 ms = one simulate run.

    Check: consistency — 100 zero-order-hold steps equal one run.
    """
    m, x0 = standard
    opts = SimOptions(rtol=1e-10, atol=1e-12, dt_out=0.01)
    st = Stepper(m, 0.01, opts)
    x = x0.copy()
    u = m.input_vector(i_cmd=0.9)
    xs = [x]
    for k in range(100):
        x = st.step(x, u, 0.01 * k)
        xs.append(x)
    r = simulate(m, x0, {"i_cmd": 0.9}, 1.0, opts)
    N = np.array([v.nominal for v in m.states])
    assert np.max(np.abs((np.array(xs) - r.x) / N)) < 1e-7
    assert st.counts["calls"] == 100
    assert st.outputs(x, u)[m.index("y", "theta")] == pytest.approx(r.output("theta")[-1], abs=1e-7)


def test_output_grid_contains_every_breakpoint(standard):
    """Check: interface — the output grid contains every input breakpoint."""
    m, x0 = standard
    r = simulate(m, x0, {"i_cmd": [(0.0, 0.0), (0.0123, 0.5), (0.05, 0.7)]}, 0.1, SimOptions(dt_out=0.02))
    for tb in (0.0, 0.0123, 0.05, 0.1):
        assert np.min(np.abs(r.t - tb)) < 1e-12
    assert np.all(np.diff(r.t) > 0)
    # a row at a breakpoint holds the input of the interval that ends there (the state is continuous)
    i = r.input("i_cmd")
    k = int(np.argmin(np.abs(r.t - 0.0123)))
    assert (i[k], i[k + 1], i[-1]) == (0.0, 0.5, 0.7)


def test_parameter_vector_equals_rebuilt_model():
    """Overriding a parameter through p= gives the trajectory of a model built with that value.

    Check: consistency — a parameter passed at run time equals a model rebuilt with it.
    """
    fid = Fidelity.named("minimal", object="none")
    m0 = PlantModel(fid)
    m1 = PlantModel(fid, PlantParams().with_overrides({"pump.K_leak": "5e-13"}))
    x0, _ = m0.rest_state(0.0)
    opts = SimOptions(rtol=1e-10, atol=1e-12, dt_out=0.05)
    ra = simulate(m0, x0, {"i_cmd": 0.8}, 2.0, opts, p=m0.param_vector({"pump.K_leak": 5e-13}))
    rb = simulate(m1, x0, {"i_cmd": 0.8}, 2.0, opts)
    rc = simulate(m0, x0, {"i_cmd": 0.8}, 2.0, opts)
    np.testing.assert_allclose(ra.output("theta"), rb.output("theta"), rtol=0, atol=1e-12)
    assert abs(ra.output("theta")[-1] - rc.output("theta")[-1]) > 1e-3     # the leak matters


def test_csv_has_units_in_headers_and_display_values(tmp_path, standard):
    """Check: interface — CSV headers carry units, values are display values, nothing left behind."""
    m, x0 = standard
    r = simulate(m, x0, STEP, 0.2, SimOptions(dt_out=0.05))
    path = tmp_path / "out.csv"
    r.to_csv(path)
    rows = list(csv.reader(path.open()))
    head = rows[0]
    assert head[0] == "t [s]" and "theta [deg]" in head and "dp [MPa]" in head and "i_cmd [A]" in head
    last = rows[-1]
    assert float(last[head.index("theta [deg]")]) == pytest.approx(math.degrees(r.output("theta")[-1]), rel=1e-9)
    assert float(last[head.index("dp [MPa]")]) == pytest.approx(r.output("dp")[-1] / 1e6, rel=1e-9)
    assert len(rows) == r.t.size + 1
    assert not list(tmp_path.glob(".tmp-*"))                         # atomic write left nothing behind


def test_states_read_through_the_function_buffer_equal_casadis_own_call(standard):
    """The integrator's states are read through its CasADi function buffer straight into numpy (no DM): the
    same integrator called the ordinary way, ``F(x0=…, p=…)`` and its DM converted, gives the same numbers
    bit for bit, and the same step count; a repeated run reuses the kept grid and gives them again.

    Check: consistency — the buffered read against CasADi's ordinary call of the same integrator."""
    from hydrogrip.dynamics.simulate import _Integrators

    m, x0 = standard
    opts = SimOptions(dt_out=0.01)
    integ = _Integrators.for_model(m, opts)
    grid = integ.uniform_grid(100, 1.0)
    assert integ.uniform_grid(100, 1.0) is grid and len(grid) == 100 and grid[-1] == 1.0
    pu = np.concatenate([m.input_vector(i_cmd=1.0), m.p_nominal])
    xs = integ.run(grid, x0, pu, 0.0)
    steps = integ.counts["steps"]
    F = integ.get(grid)
    ref = np.asarray(F(x0=x0 / integ.N, p=pu)["xf"]).T * integ.N
    assert xs.shape == (100, m.n_states)
    assert np.array_equal(xs, ref)
    assert steps == int(F.stats()["nsteps"]) > 0
    assert np.array_equal(integ.run(grid, x0, pu, 0.0), xs)


# ----------------------------------------------------------------------------------------------
# failures: clear errors with time and reason
# ----------------------------------------------------------------------------------------------
def test_step_budget_exhausted_reports_time_and_reason(standard):
    """Check: interface — an exhausted step budget names the time and CVODES's reason."""
    m, x0 = standard
    with pytest.raises(SolverError) as e:
        simulate(m, x0, {"i_cmd": [(0.0, 0.0), (0.1, 1.0)]}, 1.0, SimOptions(max_num_steps=20, dt_out=0.05))
    err = e.value
    assert "CV_TOO_MUCH_WORK" in err.reason
    # the step at 0.1 s is where the work starts: the last output time reached is 0.1 s
    assert err.t == pytest.approx(0.1, abs=1e-12)
    assert "t = 0.1 s" in str(err) and "before t = 0.15 s" in str(err)


def test_step_budget_in_the_stepper(standard):
    """Check: interface — the stepper's budget error names the time."""
    m, x0 = standard
    st = Stepper(m, 0.05, SimOptions(max_num_steps=3))
    with pytest.raises(SolverError) as e:
        st.step(x0, m.input_vector(i_cmd=1.0), t=2.0)
    assert e.value.t == 2.0 and "too many steps" in e.value.reason


def test_emptied_reservoir_is_an_error_with_its_time():
    """2.5 A on the minimal rung (ideal motor, no friction) pumps all of V0 = 17.8 cm³ into the fingers
    (216° of bend: the joint stop is moved past it and the relief valve taken out, which would otherwise
    stop the fingers at 150° and return the oil; 1.5 A no longer empties it since the 24 V supply caps
    the pump near 5600 rpm and the fingers settle at ~190°).

    Check: interface — pumping the reservoir empty is a SolverError with its time, never NaN.
    """
    m = PlantModel(Fidelity.named("minimal", object="none", relief="none"),
                   PlantParams().with_overrides({"finger.theta_max": 4.0}))
    x0, _ = m.rest_state(0.0)
    with pytest.raises(SolverError) as e:
        simulate(m, x0, {"i_cmd": [(0.0, 0.0), (0.05, 2.5)]}, 3.0, SimOptions(dt_out=0.01))
    assert e.value.reason in ("reservoir empty", "non-finite state") or "NaN" in e.value.reason \
        or "RHSFUNC" in e.value.reason
    assert 0.3 < e.value.t < 3.0
    assert "t = " in str(e.value)


def test_invalid_initial_state_is_rejected(standard):
    """Check: interface — a start state outside the domain is refused."""
    m, x0 = standard
    bad = x0.copy()
    bad[m.index("x", "motor.omega")] = float("nan")
    with pytest.raises(InputError, match="NaN"):
        simulate(m, bad, STEP, 0.1)
    with pytest.raises(InputError, match="states"):
        simulate(m, x0[:-1], STEP, 0.1)
    with pytest.raises(InputError, match="t_end"):
        simulate(m, x0, STEP, 0.0)
    with pytest.raises(InputError, match="t_end"):
        simulate(m, x0, STEP, float("inf"))


@pytest.mark.parametrize("kw, fragment", [
    (dict(solver="euler"), "solver 'euler' is unknown"),
    (dict(rtol=0.0), "SimOptions.rtol (relative tolerance) = 0 is outside its valid range [1e-14, 0.5]"),
    (dict(atol=-1e-9), "SimOptions.atol"),
    (dict(dt_out=float("nan")), "SimOptions.dt_out"),
    (dict(max_step=0.0), "max_step"),
    (dict(max_num_steps=0), "max_num_steps"),
    (dict(max_num_steps=2.5), "max_num_steps"),
])
def test_bad_options(kw, fragment):
    """Check: interface — bad solver options name the option and its range."""
    with pytest.raises(InputError) as e:
        SimOptions(**kw)
    assert fragment in str(e.value)


def test_bad_input_schedules(standard):
    """Check: interface — bad input schedules are clear errors."""
    m, x0 = standard
    with pytest.raises(InputError, match="sorted"):
        InputSchedule({"i_cmd": [(0.2, 1.0), (0.1, 0.0)]})
    with pytest.raises(InputError, match="finite"):
        InputSchedule({"i_cmd": [(0.0, float("nan"))]})
    with pytest.raises(InputError, match="no input 'u'"):
        simulate(m, x0, {"u": 3.0}, 0.1)


def test_wall_times_split_the_run(standard):
    """Set-up and solve times are disjoint parts of the call: both positive, summing to no more than the
    call's own wall time (a set-up counted twice once made rest-state solves read 0 s).

    Check: interface — set-up and solve times are disjoint parts of the call.
    """
    import time

    m, x0 = standard
    t0 = time.perf_counter()
    r = simulate(m, x0, STEP, 0.5, SimOptions(dt_out=1e-2))
    wall = time.perf_counter() - t0
    st = r.stats
    assert st["wall_setup_s"] > 0 and st["wall_solve_s"] > 0
    assert st["wall_setup_s"] + st["wall_solve_s"] <= wall


def test_schedule_values_equal_pointwise_lookup():
    """The vectorised lookup follows the pointwise rule: the value holds from its breakpoint on,
    before the first breakpoint the first value, an absent signal is 0.

    Check: consistency — the vectorised schedule lookup equals the pointwise rule.
    """
    s = InputSchedule({"a": [(0.1, 1.0), (0.3, -2.0), (0.3, 5.0), (0.7, 4.0)], "b": 3.0})
    t = np.r_[np.linspace(-0.2, 1.0, 601), 0.1, 0.3, 0.7, 0.7 - 1e-9]
    for name in ("a", "b", "c"):
        assert np.array_equal(s.values(name, t), [s.value(name, tk) for tk in t])
    assert s.values("a", [0.0, 0.1, 0.3, 0.69, 0.7]).tolist() == [1.0, 1.0, 5.0, 5.0, 4.0]


def test_energy_audit_on_a_fixed_step_solver(standard):
    """The audit's quadratures ride on any integrator; RK4 at 1e-4 s closes the balance to ~1e-9.

    Source: conservation — electrical energy in = losses + stored + work on the object, to 1e-6 with RK4.
    """
    m, x0 = standard
    a = energy_audit(m, x0, STEP, 0.5, SimOptions(solver="rk", fixed_step=1e-4, dt_out=0.01))
    assert a.throughput > 1.0
    assert a.relative_error < 1e-6


def test_collocation_newton_failure_is_a_clear_error(standard):
    """Radau collocation with a 5 ms step cannot follow the pump spin-up: its Newton iteration fails;
    the error names the last output time reached and the reason.

    Check: interface — a failing collocation Newton names the last time reached.
    """
    m, x0 = standard
    with pytest.raises(SolverError) as e:
        simulate(m, x0, STEP, 1.0, SimOptions(solver="collocation", fixed_step=5e-3, dt_out=0.01))
    assert "Newton" in e.value.reason
    assert 0.0 <= e.value.t < 1.0   # with the drive's voltage limit it now fails in the first output interval
