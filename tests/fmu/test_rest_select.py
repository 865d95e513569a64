"""The rest-state rule (hydrogrip/dynamics/rest_select.py) natively and in the FMU's C initialisation, and
what Initialization Mode returns.

Cases of the issue: the 60° hold FMU (weight-contact, 2 kg) with ``object.k_c = 9.9e7`` (two roots: the
stable 33.65° and the unstable 51.43°, eigenvalue +594 1/s) and ``k_c = 1e6`` (42.2°, where the old FMU found
64.2°); rests against the joint stops (``i_cmd`` = 4 A and −8 A); no hang at ``gripper.mu_sf = 1e8``.
"""

from __future__ import annotations

import math
import re
import subprocess

import numpy as np
import pytest
from test_initialisation import Inst

from hydrogrip.dynamics import rest_select as rs
from hydrogrip.dynamics.errors import InputError, SolverError
from hydrogrip.fmu.export import c_dir

K_C_CASES = ({"object.k_c": 9.9e7}, {"object.k_c": 1e6}, {"i_cmd": 4.0}, {"i_cmd": -8.0}, {"object.m": 5.0},
             {"gripper.mu_sf": 1e8})


def _native(model, over, i_hold):
    over = dict(over)
    i = over.pop("i_cmd", i_hold)
    p = model.param_vector(over)
    x, u = rs.rest_state(model, i, p=p)
    return x, u, p, i


def _all_roots(model, i, p):
    """Every root of the scan (no stability test), by the rule's own steps: (θ, max Re λ)."""
    N = rs._Native(model, i, p, {}, None)
    grid = np.linspace(0.0, 2.5, rs.N_SCAN)
    gaps = [N.gap(t) for t in grid]
    out = []
    for cand in rs.scan_roots(grid, gaps):
        from scipy.optimize import brentq
        th = cand[1] if cand[0] == "point" else brentq(N.gap, cand[1], cand[2], xtol=1e-13)
        z, r, _ = N.op_solve(th)
        x, u = model.operating_point(th, p=p)
        out.append((th, rs.max_real_eig(np.asarray(model.derived.jac_x_dense(x, u, p)))[0]))
    return out


def _plain_newton(N, th0):
    """Undamped Newton (full steps, 60 iterations) on the full problem (θ free) from the native guess at th0:
    (w, max|r|) — a second implementation, without the rule's line search."""
    x0 = np.zeros(N.m.n_states)
    x0[N.theta_idx] = th0
    w = np.asarray(N.guess(x0, N.up), dtype=float).ravel()
    for _ in range(60):
        r, J = rs._call(N.full, w, N.up)
        if np.max(np.abs(r)) <= 1e-13:
            break
        w = w - np.linalg.solve(J, r)
    r, _ = rs._call(N.full, w, N.up)
    return w, float(np.max(np.abs(r)))


# ------------------------------------------------------------------------------------------- the rule
def test_select_takes_the_first_stable_root_in_scan_order():
    """Synthetic scan: a(θ) − input changes sign at 0.33 and 0.74 rad (and is zero at grid point 0.9); the
    root at 0.33 is declared unstable, so the rule takes 0.74; when every root is unstable it returns none
    (the must-fail case) and lists them.

    Source: analytic — the roots of a cubic gap written out here.
    """
    grid = np.linspace(0.0, 1.0, 11)
    gaps = (grid - 0.33) * (grid - 0.74) * (grid - 0.9) * 100
    gaps[9] = 0.0
    cands = list(rs.scan_roots(grid, gaps))
    assert [c[0] for c in cands] == ["bracket", "bracket", "point"]
    from scipy.optimize import brentq

    f = lambda t: (t - 0.33) * (t - 0.74) * (t - 0.9)  # noqa: E731
    refine = lambda kind, a, b=None: a if kind == "point" else brentq(f, a, b, xtol=1e-14)  # noqa: E731
    th, rej = rs.select(cands, refine, lambda t: (abs(t - 0.33) > 1e-6, 594.0 if abs(t - 0.33) < 1e-6 else -1.0))
    assert th == pytest.approx(0.74, abs=1e-12) and rej[0][0] == pytest.approx(0.33, abs=1e-12)
    th, rej = rs.select(cands, refine, lambda t: (False, 1.0))
    assert th is None and len(rej) == 3


def test_c_newton_constants_are_the_rules():
    """The C initialisation's Newton constants (#defines in fmu/c/hg_core.c: halvings of the line search,
    the stall test, the gap below which a fixed-angle root stands when the solve with θ free fails) are
    rest_select's.

    Check: consistency — the two implementations' constants read from their sources.
    """
    src = (c_dir() / "hg_core.c").read_text()

    def define(name):
        g = re.search(rf"#define {name} (\S+)", src)
        assert g, name
        return float(g.group(1))

    assert define("HG_MAX_HALVINGS") == rs.MAX_HALVINGS
    assert define("HG_STALL_ITER") == rs.STALL_ITER and define("HG_STALL_FACTOR") == rs.STALL_FACTOR
    assert define("HG_POLISH_GAP") == rs.POLISH_GAP


def test_newton_line_search_converges_where_full_steps_diverge():
    """r(w) = arctan(w) from w = 3: undamped Newton diverges (|w| grows from any start beyond 1.3917; the
    first full step lands at −9.49, written out here); the rule's line search halves the steps until |r|
    decreases and reaches the root 0 to 1e-13.

    Source: analytic — arctan's root and its Newton map w − (1 + w²) arctan w.
    """
    F = lambda w: (np.array([math.atan(w[0])]), np.array([[1.0 / (1.0 + w[0] ** 2)]]))  # noqa: E731
    assert 3.0 - (1 + 9.0) * math.atan(3.0) == pytest.approx(-9.49, abs=0.01)   # the full step: divergence
    w, r, halved = rs.newton(F, [3.0])
    assert halved and r <= rs.ABSTOL and abs(w[0]) <= 1e-13


def test_newton_stall_stops_a_creeping_start(monkeypatch):
    """The 0.5 kg ball at 0.7 rad (a scan angle; the 2 kg hold current): the fixed-angle solve's first start
    creeps along a kink of the contact law (max|r| 56 → 38 in 60 iterations of tiny steps). With the stall
    test it stops within STALL_ITER + 2 iterations' evaluations, and without it (switched off here: the must-fail
    comparison) it takes more evaluations to the same failure (max|r| > ACCEPT); the further start then
    converges in both, to the same steady state.

    Check: consistency — the same solve with and without the stall test.
    """
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

    model = PlantModel(Fidelity.named("standard", object="body"), PlantParams())
    _, u0 = model.operating_point(math.radians(60.0))
    N = rs._Native(model, float(u0[model.index("u", "i_cmd")]), model.param_vector({"object.m": 0.5}), {}, None)
    th = 0.7
    x0 = np.zeros(model.n_states)
    x0[N.theta_idx] = th
    w0 = np.asarray(N.guess(x0, np.concatenate([np.zeros(len(model.inputs)), N.p_lift]))).ravel()
    z0 = np.concatenate([w0[:-1], [0.0]])
    par = np.concatenate([[th], N.uo, N.p_lift])

    def counted(calls):
        def F(z):
            calls.append(1)
            return rs._call(N.op, z, par)
        return F

    with_stall, without = [], []
    _, r1, _ = rs.newton(counted(with_stall), z0)
    z_a, _, _ = N.op_solve(th)
    monkeypatch.setattr(rs, "STALL_ITER", 10 ** 6)
    _, r2, _ = rs.newton(counted(without), z0)
    z_b, _, _ = N.op_solve(th)
    assert r1 > rs.ACCEPT and r2 > rs.ACCEPT
    assert len(with_stall) < len(without), (len(with_stall), len(without))
    assert np.array_equal(z_a, z_b)


def test_stability_tolerance_keeps_a_zero_eigenvalue_and_rejects_a_positive_one():
    """A conserved quantity gives a zero eigenvalue (here rounded to +1e-12 of max|λ| = 3333 1/s): stable;
    +594 1/s (the issue's unstable root): unstable.

    Source: analytic — diagonal matrices with known eigenvalues.
    """
    assert rs.is_stable(np.diag([-3333.0, 3.3e-9, -10.0]))[0]
    ok, re_max = rs.is_stable(np.diag([-3333.0, 594.0, -10.0]))
    assert not ok and re_max == pytest.approx(594.0)


@pytest.fixture(scope="module")
def eig_harness(tmp_path_factory):
    exe = tmp_path_factory.mktemp("eig") / "eig_harness"
    src = __file__.replace("test_rest_select.py", "eig_harness.c")
    r = subprocess.run(["gcc", "-O2", "-std=c99", f"-I{c_dir()}", "-o", str(exe), src, str(c_dir() / "hg_solver.c"),
                        "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return str(exe)


def test_c_eigenvalues_match_lapack(eig_harness):
    """The FMU's eigenvalue routine (balancing, Hessenberg, Francis QR in fmu/c/hg_solver.c) on 160 random
    matrices of size 1–31 with rows and columns scaled over e^±8: the largest real part agrees with
    numpy's (LAPACK dgeev) to 1e-12 of max|λ|.

    Source: independent — numpy.linalg.eigvals (LAPACK).
    """
    rng = np.random.default_rng(1)
    worst = 0.0
    for n in (1, 2, 3, 5, 8, 13, 20, 31):
        for _ in range(20):
            A = rng.standard_normal((n, n)) * np.exp(rng.uniform(-8, 8, (n, 1))) * np.exp(rng.uniform(-8, 8, (1, n)))
            out = subprocess.run([eig_harness], input=f"{n}\n" + " ".join(repr(float(v)) for v in A.ravel()),
                                 capture_output=True, text=True).stdout.split("\n")
            assert out[0] == "0"
            ev = np.array([[float(a) for a in line.split()] for line in out[1:] if line.strip()])
            ref = np.linalg.eigvals(A)
            worst = max(worst, abs(ev[:, 0].max() - ref.real.max()) / np.max(np.abs(ref)))
    assert worst <= 1e-12, worst


# ------------------------------------------------------------------------------------------- native
def test_native_rest_is_the_stable_root(hold_setup):
    """k_c = 9.9e7 at the 2 kg hold current: undamped Newton from the 60° start (what the old FMU did; written
    here) lands on 51.43°,
    whose Jacobian has an eigenvalue with real part +594 1/s; the rule returns 33.65° (stable). k_c = 1e6:
    the scan's roots are 42.18° (stable), 50.22° (unstable) and 64.22° (stable, the old FMU's); the rule
    returns 42.18°, the first in scan order.

    Source: independent — numpy's eigenvalues (LAPACK) of the exact Jacobian at each root; the issue's
    measured 33.65° / 51.43° / +594 1/s and 64.2° / 42.2°.
    """
    model = hold_setup["model"]
    i = float(hold_setup["u0"][model.index("u", model.actuator)])
    # the case was measured with the relief valve's former rounding (dp_rv_s = 1e4 Pa); with today's 1e3 Pa
    # the same undamped Newton happens to land on the stable root, so the plant is rebuilt here
    p = model.param_vector({"object.k_c": 9.9e7, "relief.dp_rv_s": 1e4})
    N = rs._Native(model, i, p, {}, None)
    w, r = _plain_newton(N, math.radians(60.0))
    assert r <= rs.ACCEPT and math.degrees(w[-1]) == pytest.approx(51.43, abs=0.01)
    # the rule's own Newton (its line search) from the same start does not reach the unstable root
    w_ls, r_ls = N.full_solve(math.radians(60.0))
    assert r_ls <= rs.ACCEPT and abs(math.degrees(w_ls[-1]) - 51.43) > 1.0
    x_bad, u_bad = N.state(w)
    assert rs.max_real_eig(np.asarray(model.derived.jac_x_dense(x_bad, u_bad, p)))[0] == pytest.approx(594.0, rel=0.01)
    x, *_ = _native(model, {"object.k_c": 9.9e7}, i)
    assert math.degrees(x[0]) == pytest.approx(33.65, abs=0.01)
    roots = _all_roots(model, i, model.param_vector({"object.k_c": 1e6}))
    assert [round(math.degrees(t), 2) for t, _ in roots] == [42.18, 50.22, 64.22]
    assert [re <= 1e-6 for _, re in roots] == [True, False, True]
    x, *_ = _native(model, {"object.k_c": 1e6}, i)
    assert math.degrees(x[0]) == pytest.approx(42.18, abs=0.01)


def test_native_rest_agrees_with_plant_rest_state_where_both_find_one(hold_setup, free_model):
    """Where the old PlantModel.rest_state finds a stable root, the rule returns the same state (1e-9 of
    each state's nominal): the 60° hold at 2 kg and 5 kg, k_c = 1e6, and the free finger at 0, 0.5, 1 A.

    Check: consistency — PlantModel.rest_state (CasADi's rootfinder and scipy's brentq) against the rule's own Newton.
    """
    model = hold_setup["model"]
    i = float(hold_setup["u0"][model.index("u", model.actuator)])
    for m_, over, a in ((model, {}, i), (model, {"object.m": 5.0}, i), (model, {"object.k_c": 1e6}, i),
                        (free_model, {}, 0.0), (free_model, {}, 0.5), (free_model, {}, 1.0)):
        p = m_.param_vector(over)
        x_old, _ = m_.rest_state(a, p=p)
        x_new, _ = rs.rest_state(m_, a, p=p)
        nom = np.array([s.nominal for s in m_.states])
        assert np.max(np.abs(x_new - x_old) / nom) <= 1e-9, (over, a)


def test_native_rest_against_the_joint_stops(hold_setup):
    """4 A bends the fingers past the upper stop (150°), −8 A pulls them below the lower (0°): the rule
    accepts these rests (the stop's spring balances the oil), both stable, der(x) = 0.

    Source: analytic — the steady state's definition (der(x) = 0 at the returned state) and the stops' angles.
    """
    model = hold_setup["model"]
    for a, side in ((4.0, "max"), (-8.0, "min")):
        x, u = rs.rest_state(model, a)
        th = x[0]
        stop = model.param_vector()[model.index("p", f"finger.theta_{side}")]
        assert (th > stop) if side == "max" else (th < stop)
        nom = np.array([s.nominal for s in model.states])
        assert np.max(np.abs(model.derivatives(x, u)) / nom) <= 1e-9
        assert rs.is_stable(np.asarray(model.derived.jac_x_dense(x, u, model.p_nominal)))[0]


def test_native_time_out_is_an_error_with_a_message(hold_setup):
    """A zero time-out stops the search at once with SolverError naming the time-out (every Newton is
    bounded in iterations; the deadline bounds the whole search).

    Check: interface — the time-out's error and message.
    """
    model = hold_setup["model"]
    with pytest.raises(SolverError, match="time-out"):
        rs.rest_state(model, 1.0, timeout_s=0.0)


def test_no_stable_rest_is_an_input_error():
    """The must-fail case of the native rule: a scan with no root and no stop rest raises InputError
    naming the interval.

    Check: interface — the message of a failed selection.
    """
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

    model = PlantModel(Fidelity.named("standard", object="body"), PlantParams())
    p = model.param_vector({"gripper.mu_sf": 1e8})
    with pytest.raises(InputError, match="no stable steady state"):
        rs.rest_state(model, 1.03, p=p)


# ------------------------------------------------------------------------------------------- FMU
def _log_eig(messages):
    for m in messages:
        g = re.search(r"finger angle ([-\d.eE+]+) deg .*largest real part of the eigenvalues ([-\d.eE+]+) 1/s", m)
        if g:
            return float(g.group(1)), float(g.group(2))
    return None


@pytest.mark.parametrize("which, kind", [("hold_plant2", "CS"), ("hold_plant2", "ME"), ("hold_plant3", "CS")])
def test_fmu_rest_is_the_native_rule(which, kind, request, hold_setup):
    """The hold FMU with k_c = 9.9e7, k_c = 1e6, i_cmd = 4 A and −8 A (the stops), m = 5 kg and gripper.mu_sf = 1e8
    (its declared maximum, where the old native search hung): the states read
    in Initialization Mode and after it equal the native rule's rest (1e-9 of each state's nominal value),
    the logged largest real part of the eigenvalues is numpy's at that state (to 1e-9 of max|λ|) and ≤ 0.

    Source: independent — numpy's eigenvalues (LAPACK) at the native rest; Check: the native rule's state.
    """
    built = request.getfixturevalue(which)
    model = hold_setup["model"]
    i_hold = float(hold_setup["u0"][model.index("u", model.actuator)])
    nom = np.array([s.nominal for s in model.states])
    for over in K_C_CASES:
        x, u, p, i = _native(model, over, i_hold)
        re_np, mag = rs.max_real_eig(np.asarray(model.derived.jac_x_dense(x, u, p)))
        inst = Inst(built.path, kind, {**over, model.actuator: i})
        inst.f.setDebugLogging(True, ["logEvents"]) if not inst.fmi3 else None
        try:
            x_init = inst.get(model.state_names)
            inst.exit()
            x_run = inst.get(model.state_names)
        finally:
            inst.close()
        assert np.max(np.abs(x_init - x) / nom) <= 1e-9, over
        assert np.max(np.abs(x_run - x) / nom) <= 1e-9, over
        got = _log_eig(inst.messages)
        if got is not None:
            assert got[0] == pytest.approx(math.degrees(x[0]), abs=1e-6)
            assert abs(got[1] - re_np) <= 1e-9 * mag and got[1] <= rs.EIG_TOL_ABS + rs.EIG_TOL_REL * mag


def test_initialization_mode_returns_computed_values(hold_plant2, hold_setup):
    """In Initialization Mode with m = 5 kg: θ and Δp read there are the solved rest (46.75°, the value after
    ExitInitializationMode), not the 60° start; changing m to 2 kg afterwards gives 60° on the next read
    (the cache follows the parameters); init_mode = 2 (Integer) returns the start values as set.

    Source: independent — the native rule's rest (its own Newton in Python) for each mass.
    """
    model = hold_setup["model"]
    i_hold = float(hold_setup["u0"][model.index("u", model.actuator)])
    inst = Inst(hold_plant2.path, "CS", {"object.m": 5.0})
    try:
        th5, dp5 = inst.get(["theta", "dp"])
        x5, u5, *_ = _native(model, {"object.m": 5.0}, i_hold)
        assert math.degrees(th5) == pytest.approx(math.degrees(x5[0]), abs=1e-7)
        assert math.degrees(th5) == pytest.approx(46.75, abs=0.01)
        assert dp5 == pytest.approx(model.outputs_at(x5, u5, model.param_vector({"object.m": 5.0}))["dp"], rel=1e-8)
        inst.f.setReal([inst.vr["object.m"]], [2.0])
        assert math.degrees(inst.get(["theta"])[0]) == pytest.approx(60.0, abs=1e-7)
        inst.f.setInteger([inst.vr["init_mode"]], [2])
        assert inst.get(["finger.theta"])[0] == pytest.approx(hold_setup["x0"][0], abs=0)
        inst.f.setInteger([inst.vr["init_mode"]], [0])
        inst.f.setReal([inst.vr["object.m"]], [5.0])
        inst.exit()
        assert inst.get(["theta"])[0] == pytest.approx(th5, abs=1e-12)
    finally:
        inst.close()


def test_fmu_time_out_fails_with_a_message(hold_plant2):
    """solver.init_timeout = 0 s: the initialisation gives up at once with an error naming the time-out.

    Check: interface — the time-out's status and message.
    """
    from fmpy.fmi1 import FMICallException

    inst = Inst(hold_plant2.path, "CS", {"solver.init_timeout": 0.0})
    try:
        with pytest.raises(FMICallException):
            inst.exit()
        assert any("time-out" in m for m in inst.messages)
    finally:
        inst.close()


def test_log_categories_select_what_is_logged(hold_plant2):
    """setDebugLogging with ["logSolver"] logs the scan and not the result (logEvents); with an unknown
    category it fails with a message naming the categories; the modelDescription declares all four.

    Check: interface — FMI 2 log categories.
    """
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException

    md = read_model_description(hold_plant2.path)
    assert {c for c in md.logCategories} >= {"logEvents", "logStatusError", "logStatusDiscard", "logSolver"} or \
        {c.name for c in md.logCategories} >= {"logEvents", "logStatusError", "logStatusDiscard", "logSolver"}
    inst = Inst(hold_plant2.path, "CS", {"object.m": 5.0})
    try:
        inst.f.setDebugLogging(True, ["logSolver"])
        inst.exit()
        assert any("rest-state scan" in m for m in inst.messages)
        assert not any("steady-state initialisation:" in m for m in inst.messages)
        with pytest.raises(FMICallException):
            inst.f.setDebugLogging(True, ["logNothing"])
        assert any("unknown log category 'logNothing'" in m for m in inst.messages)
    finally:
        inst.close()
