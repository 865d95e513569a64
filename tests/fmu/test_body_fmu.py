"""The plant FMU with the object body (``hydrogrip export-fmu --component object=body``).

The ball's states (height, velocity, bristle deflection, slip distance) and its inputs (``object.support``,
``object.y_support``) go into the FMU like any other component's; the steady-state initialisation keeps the
"held" states (bristles, slip) at their start values, as the native steady-state solve does.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import InputSchedule
from hydrogrip.fmu import check
from hydrogrip.fmu.export import export_fmu
from hydrogrip.fmu.spec import plant_spec

OUTS = ("theta", "dp", "omega", "slip_margin")


@pytest.fixture(scope="module")
def body_fmu(tmp_path_factory):
    model = PlantModel(Fidelity.named("standard", object="body"), PlantParams())
    x0, u0 = model.operating_point(math.radians(60.0))
    path = export_fmu(plant_spec(model, x0, u0), tmp_path_factory.mktemp("body") / "body.fmu", 2)
    return str(path), model, x0, u0


def test_body_fmu_matches_native_under_a_push(body_fmu):
    """The 2 kg ball held at 60°, a 60 N downward push on [0.1, 0.6) s: model exchange (fmpy CVode, rtol 1e-10)
    and co-simulation (the FMU's Rosenbrock, 1 ms, rtol 1e-8) against the native run, within the FMU
    suite's 1e-6 bound on θ, Δp, ω and the friction margin.

    Source: tool — fmpy's CVode and the FMU's own solver against the native CVODES run.
    """
    path, model, x0, u0 = body_fmu
    sched = InputSchedule({"i_cmd": float(u0[model.index("u", "i_cmd")]), "F_d": [(0.0, 0.0), (0.1, 60.0), (0.6, 0.0)]})
    native, runs = check.compare_with_native(path, model, x0, sched, 1.0, outputs=OUTS)
    assert [r.kind for r in runs] == ["ModelExchange", "CoSimulation"]
    for r in runs:
        for n in OUTS:
            assert r.max_rel_error[n] <= 1e-6, (r.kind, n, r.max_rel_error)
    assert np.ptp(native.output("theta")) > math.radians(1.0)   # the push really moved the fingers


@pytest.mark.parametrize("mass", [3.0])
def test_body_fmu_initialises_to_the_native_steady_state(body_fmu, mass):
    """init = steady-state with another ball mass at the exported hold current: the FMU's rest-state rule (its
    scan, line-search Newton and joint solve for the states and the angle) lands on the native rest_state's
    steady state — angle, every state, and vanishing derivatives.

    Check: consistency — the FMU's steady state against the native steady-state solve (PlantModel.rest_state).
    """
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_capabilities import Fmu2

    path, model, _, u0 = body_fmu
    inst = Fmu2(path).init({"object.m": mass})
    try:
        theta, i_cmd = inst.get(["theta", "i_cmd"])
        x_fmu = inst.get(model.state_names)
    finally:
        inst.close()
    assert i_cmd == pytest.approx(u0[model.index("u", "i_cmd")], rel=1e-12)
    m2 = PlantModel(model.fidelity, model.params.with_overrides({"object.m": mass}))
    x, u = m2.rest_state(float(i_cmd))
    assert theta == pytest.approx(x[m2.index("x", "finger.theta")], abs=1e-9)
    N = np.array([v.nominal for v in m2.states])
    assert np.max(np.abs(x_fmu - x) / N) < 1e-7
    assert np.max(np.abs(m2.derivatives(x_fmu, u)) / N) < 1e-6


def test_check_fmu_verifies_a_body_fmu(body_fmu, capsys):
    """`hydrogrip check-fmu` on the body FMU runs payload-hold at object=body: ME, CS, the initialisation and
    m = 5 kg, within 1e-6 (exit 0 with --tolerance).

    Source: tool — fmpy's validation and runs against the native simulation.
    """
    import json

    from hydrogrip.cli import main

    rc = main(["check-fmu", body_fmu[0], "--tolerance", "1e-6", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    rep = json.loads(out)
    assert "object=body" in rep["scene"] and not rep["problems"]
    assert len(rep["runs"]) == 5 and max(r["worst"] for r in rep["runs"]) <= 1e-6


def test_body_fmu_without_a_rest_fails_with_the_reason(body_fmu):
    """gripper.mu_sf = 1e8 (its declared maximum: fingers 87 times stiffer) at the hold current: the fingers
    barely bend, the pads cannot carry the ball, and there is no steady state; the native rule says so
    (InputError, no hang) and the FMU's ExitInitializationMode fails with fmi2Error and the reason in the log.

    Check: interface — a failed initialisation is fmi2Error with the reason in the log, as natively.
    """
    import sys
    from pathlib import Path

    from fmpy.fmi1 import FMICallException

    from hydrogrip.dynamics import rest_select
    from hydrogrip.dynamics.errors import InputError

    path, model, _, u0 = body_fmu
    i = float(u0[model.index("u", "i_cmd")])
    with pytest.raises(InputError, match="no stable steady state"):
        rest_select.rest_state(model, i, p=model.param_vector({"gripper.mu_sf": 1e8}))
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_initialisation import Inst

    inst = Inst(path, "CS", {"gripper.mu_sf": 1e8})
    try:
        with pytest.raises(FMICallException) as e:
            inst.exit()
        assert e.value.status == 3
        msg = " ".join(inst.messages)
        assert "steady-state initialisation failed" in msg and "init = start-values" in msg and "i_cmd = " in msg
    finally:
        inst.close()


# ------------------------------------------------------------------ the rest state: native rule and FMU alike
def _fmu2(path, kind, starts):
    """An FMI 2 instance (``kind`` "cs" or "me") with ``starts`` set before Initialization Mode (Instantiated)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_capabilities import Fmu2

    inst = Fmu2(path, kind)
    inst.fmu.setupExperiment(startTime=0.0)
    inst.set(starts)
    return inst


def _hold_current(model, mass, theta_deg=60.0):
    """The current that holds ``mass`` at ``theta_deg`` (PlantModel.operating_point: CasADi's rootfinder at a
    fixed angle, another solver than the rule's) [A]."""
    _, u = model.operating_point(math.radians(theta_deg), p=model.param_vector({"object.m": mass}))
    return float(u[model.index("u", "i_cmd")])


#: (ball mass [kg], current: the 2 kg ball's 60° hold current or the mass's own) — 5 kg at the 2 kg current is
#: the issue's case (the native rest 26.3°, the old C start another branch)
REST_CASES = ((2.0, "2 kg"), (5.0, "2 kg"), (10.0, "own"))


@pytest.mark.parametrize("mass, current", REST_CASES)
@pytest.mark.parametrize("kind", ["cs", "me"])
def test_body_rest_native_and_fmu_agree(body_fmu, mass, current, kind):
    """object=body with ``object.m`` (and ``i_cmd``) set before Initialization Mode: θ read in Initialization
    Mode is the solved rest (not the 60° start of the exported 2 kg hold, where it differs), equal to the native
    rule's rest (PlantModel.rest_state) within 1e-6 rad, and the same after ExitInitializationMode, in
    co-simulation and model exchange (fmpy).

    Independent checks of that rest: where the current is the one that holds the mass at 60° (2 kg, and 10 kg at
    its own), the rest is 60° (PlantModel.operating_point's angle, another solver: CasADi's rootfinder at a fixed
    angle) to 1e-9 rad; the 5 kg ball at the 2 kg current rests at the issue's 26.3° (±0.01°) gripped by
    friction that sticks — margin μ_s F_n + F_t > 0 and the bristle |z| below 0.99 of its pre-sliding limit
    ball.z_s (the root the old C start took instead had the bristle saturated, margin 0) — and der(x) = 0 there to
    1e-6 of each state's nominal value per second.

    Source: independent — operating_point's angle for the hold currents, the issue's 26.3°, the friction law's
    sticking bound; Check: the native rule's rest (the same rule in Python, CasADi evaluations).
    """
    path, model, x0, u0 = body_fmu
    i = float(u0[model.index("u", "i_cmd")]) if current == "2 kg" else _hold_current(model, mass)
    p = model.param_vector({"object.m": mass})
    x_nat, u_nat = model.rest_state(i, p=p)
    th_nat = float(x_nat[model.index("x", "finger.theta")])
    inst = _fmu2(path, kind, {"object.m": mass, "i_cmd": i})
    try:
        inst.fmu.enterInitializationMode()
        th_init = float(inst.get(["finger.theta"])[0])
        inst.fmu.exitInitializationMode()
        th_run, = inst.get(["finger.theta"])
        x_fmu = inst.get(model.state_names)
    finally:
        inst.close()
    assert abs(th_init - th_nat) <= 1e-6 and abs(th_run - th_nat) <= 1e-6, (th_init, th_run, th_nat)
    nom = np.array([v.nominal for v in model.states])
    assert np.max(np.abs(model.derivatives(x_fmu, u_nat, p)) / nom) <= 1e-6
    if mass == 2.0 or current == "own":
        assert th_nat == pytest.approx(math.radians(60.0), abs=1e-9)
    else:
        assert math.degrees(th_nat) == pytest.approx(26.3, abs=0.01)
        assert abs(th_init - float(x0[model.index("x", "finger.theta")])) > math.radians(30.0)  # computed, not the start
        y = model.outputs_at(x_fmu, u_nat, p)
        z_s = float(p[model.index("p", "ball.z_s")])
        assert y["contact.margin_slide"] > 0.0
        assert abs(x_fmu[model.index("x", "contact.z")]) < 0.99 * z_s


def test_body_without_a_rest_is_refused_natively_and_in_the_fmu(body_fmu):
    """The must-fail case: the 10 kg ball at the 2 kg hold current — the pads cannot carry it at any bend
    the scan reaches; the native rule raises InputError ("no stable steady state") and the FMU's
    Initialization Mode read fails with fmi2Error (status 3) and the reason in the log.

    Check: interface — both refuse, with their messages.
    """
    from fmpy.fmi1 import FMICallException

    from hydrogrip.dynamics.errors import InputError

    path, model, _, u0 = body_fmu
    i = float(u0[model.index("u", "i_cmd")])
    with pytest.raises(InputError, match="no stable steady state"):
        model.rest_state(i, p=model.param_vector({"object.m": 10.0}))
    inst = _fmu2(path, "cs", {"object.m": 10.0})
    try:
        inst.fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as e:
            inst.get(["finger.theta"])
        assert e.value.status == 3
        assert any("steady-state initialisation failed" in m for _, _, m in inst.messages)
    finally:
        inst.close()


def test_c_scan_is_the_native_scan(body_fmu):
    """The 5 kg ball at the 2 kg hold current: the C initialisation's scan (logged under logSolver: each
    angle and a(θ) − input relative to 1 + |input|) is the native rule's, angle for angle to the bit and gap for
    gap within 1e-12 (NaN at the same angles: no steady state with θ fixed there) — one rule, two
    implementations (the C's line-search Newton, further starts and grid; rest_select's in Python).

    Check: consistency — the C's scan against rest_select's (its own Newton in Python on CasADi's residuals).
    """
    import re

    from hydrogrip.dynamics import rest_select as rs

    path, model, _, u0 = body_fmu
    i = float(u0[model.index("u", "i_cmd")])
    p = model.param_vector({"object.m": 5.0})
    N = rs._Native(model, i, p, {}, None)
    lo, hi = model._stop_range(p)
    grid = rs.scan_grid(max(lo, 0.0), min(hi, 2.5))
    native = np.array([N.gap(float(t)) for t in grid])
    inst = _fmu2(path, "cs", {"object.m": 5.0})
    try:
        inst.fmu.setDebugLogging(True, ["logSolver"])
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
    finally:
        inst.close()
    pts = {}
    for _, _, msg in inst.messages:
        g = re.search(r"scan point (\d+): theta = (\S+) rad, gap = (\S+)", msg)
        if g:
            pts[int(g.group(1))] = (float(g.group(2)), float(g.group(3)))
    assert sorted(pts) == list(range(rs.N_SCAN))
    c_th = np.array([pts[k][0] for k in range(rs.N_SCAN)])
    c_gap = np.array([pts[k][1] for k in range(rs.N_SCAN)])
    assert np.array_equal(c_th, grid)
    assert np.array_equal(np.isfinite(c_gap), np.isfinite(native)) and np.isfinite(native).sum() >= 5
    ok = np.isfinite(native)
    assert np.max(np.abs(c_gap[ok] - native[ok])) <= 1e-12
