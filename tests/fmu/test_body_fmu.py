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
    """init = steady-state with another ball mass at the exported hold current: the FMU's Newton solve (its
    joint solve for the states and the angle, with a step halved where the ball would leave the pads) lands
    on the native rest_state's steady state — angle, every state, and vanishing derivatives.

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
