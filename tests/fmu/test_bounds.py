"""Bounds once, everywhere (issue 30 item 4): a state's lower and upper bounds — numbers or a parameter's name —
declared once on the state, enforced by the native solver, by the FMU's C (model exchange and co-simulation) with
the same message, and written into modelDescription.xml as the state's ``min``/``max``.

The accumulator below is a user's component, written here in the test: a spring accumulator in the line to the
fingers whose volume is bounded above by its capacity ``accumulator.V_max`` (a parameter). Its spring stiffness is
in Pa/m3, a derived unit.

Check: consistency and interface — the overfill time is checked against an independent bound: the accumulator
holds k_s V = p at rest, so it overfills once the pressure it sees exceeds k_s · V_max (a hand-computed 1 MPa
here); below that pressure it never fills (a run that must not fail); the message is compared word for word with
the numbers masked, and the ``must be`` clause exactly; the XML is parsed with ElementTree.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass

import numpy as np
import pytest

from hydrogrip.dynamics.components.interfaces import Component, Port
from hydrogrip.dynamics.errors import SolverError
from hydrogrip.dynamics.parameters import ParamSet, param
from hydrogrip.dynamics.plant import GRIPPER, Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import InputSchedule, simulate

fmpy = pytest.importorskip("fmpy")

K_S, V_MAX = 1e12, 1e-6   # Pa/m3, m3: full at k_s V_max = 1 MPa


@dataclass(frozen=True)
class AccumulatorParams(ParamSet):
    k_s: float = param(K_S, "Pa/m3", 1e6, 1e18, "spring stiffness (pressure per stored volume)", "test")
    V_max: float = param(V_MAX, "m3", 1e-9, 1e-3, "capacity of the accumulator", "test")
    R_a: float = param(1e10, "Pa.s/m3", 1e6, 1e14, "laminar resistance of its inlet", "test")


class Accumulator(Component):
    """A spring accumulator in the line to the fingers: ``V' = (p − k_s V) / R_a``, ``0 ≤ V ≤ V_max``."""

    LEVELS = ("spring",)
    PARAMS = {"accumulator": AccumulatorParams}

    def ports(self):
        return {"a": Port("chamber"), "b": Port("chamber")}

    def build(self, c):
        q = c.params("accumulator", "k_s", "R_a", "V_max")
        a, b = c.port("a"), c.port("b")
        V = c.state("accumulator.V", "m3", "oil in the accumulator", 0.0, nominal=1e-6, lo=0.0,
                    hi="accumulator.V_max", bound_message="the accumulator is full (its spring is compressed to "
                                                         "the stop); lower the command",
                    bound_reason="accumulator full")
        q_in = (a.p - q.k_s * V) / q.R_a
        c.der(V, q_in)
        c.define("b", "p", a.p)
        c.define("a", "q", q_in + b.q)
        for var in ("V", "V_nom", "p_rest"):
            c.define("a", var, getattr(b, var))
        c.conserve("oil", V, 0.0)
        c.power("loss", q.R_a * q_in * q_in)
        c.power("stored", 0.5 * q.k_s * V * V)
        c.output("accumulator.fill", V / q.V_max, "1", "fill fraction of the accumulator")


SYSTEM = GRIPPER.extend(components={"accumulator": Accumulator}, levels={"accumulator": "spring"},
                        remove=[("oil.fingers", "fingers.port")],
                        connections=[("oil.fingers", "accumulator.a"), ("accumulator.b", "fingers.port")])
T_STEP, T_END = 0.1, 2.0


@pytest.fixture(scope="module")
def model():
    return PlantModel(Fidelity.named("standard"), PlantParams(), system=SYSTEM)


@pytest.fixture(scope="module", params=[2, 3])
def fmu_path(model, tmp_path_factory, request):
    from hydrogrip.fmu.export import export_fmu
    from hydrogrip.fmu.spec import plant_spec

    x0, u0 = model.rest_state(0.0)
    spec = plant_spec(model, x0, u0, identifier="hg_accumulator", stop_time=T_END)
    return str(export_fmu(spec, tmp_path_factory.mktemp("acc") / "acc.fmu", fmi_version=request.param))


def _mask(msg: str) -> str:
    """The message with its run-dependent numbers (time, value) masked; the bound's numbers are kept."""
    head, _, must = msg.partition(", must be ")
    return re.sub(r"[-+]?\d[\d.]*(e[-+]?\d+)?", "#", head) + ", must be " + must


def _native(model, current):
    x0, u0 = model.rest_state(0.0)
    return simulate(model, x0, InputSchedule({"i_cmd": [(0.0, float(u0[0])), (T_STEP, current)], "F_d": 0.0}), T_END)


def _fmu(path, current, kind, start_values=None):
    """fmpy run with the current step; ``(error text or None, logged error messages)``."""
    msgs = []

    def logger(*args):  # FMI 2: (env, name, status, category, message); FMI 3: (env, status, category, message)
        status, message = args[-3], args[-1]
        if status >= 2:  # discard, error, fatal
            msgs.append(message.decode() if isinstance(message, bytes) else str(message))

    inp = np.array([(0.0, 0.0), (T_STEP, 0.0), (T_STEP, current), (T_END, current)],
                   dtype=[("time", float), ("i_cmd", float)])
    try:
        fmpy.simulate_fmu(path, fmi_type=kind, stop_time=T_END, input=inp, logger=logger, debug_logging=False,
                          output_interval=1e-3, step_size=1e-3, start_values=start_values or {})
        return None, msgs
    except Exception as e:  # noqa: BLE001 - fmpy raises a plain Exception on an FMI error status
        return str(e), msgs


def test_the_state_declares_both_bounds_and_the_parameter(model):
    """Check: interface — the state's declared bounds in the model, the FMU's XML and messages"""
    v = model.states[model.index("x", "accumulator.V")]
    assert (v.lo, v.hi, v.hi_param) == (0.0, V_MAX, "accumulator.V_max")
    assert v.bound_text() == "[0, accumulator.V_max = 1e-06] m3"
    assert "accumulator.V_max" in model.param_names   # it reaches an equation (the fill output): tunable


def test_native_run_stops_when_the_accumulator_overfills_and_not_below_its_pressure(model):
    """2 A drives the pressure well past k_s·V_max = 1 MPa: the run stops with the bound's message; 0.3 A keeps
    it below (the same model runs to the end, its largest fill under 1).
    Check: consistency — the overfill time against the accumulator's k_s·V_max, native run"""
    with pytest.raises(SolverError) as e:
        _native(model, 2.0)
    msg = str(e.value)
    assert "the accumulator is full" in msg and "must be [0, accumulator.V_max = 1e-06] m3" in msg
    assert T_STEP < e.value.t < T_END
    ok = _native(model, 0.3)
    k = model.index("x", "accumulator.V")
    assert ok.x[:, k].max() < V_MAX
    # the accumulator's own law by hand: at the end of the 0.3 A run (settled; time constant R_a/k_s = 10 ms) it
    # holds V = p_high / k_s, below V_max since p_high < k_s V_max = 1 MPa
    p_end = float(ok.output("p_high")[-1])
    assert p_end < K_S * V_MAX
    assert ok.x[-1, k] == pytest.approx(p_end / K_S, rel=1e-3)


def test_a_run_with_a_larger_capacity_does_not_stop(model):
    """The bound is the parameter, not a number frozen at build: with V_max raised in the run's parameters the
    same 2 A run passes the old capacity and finishes.
    Check: interface — the state's declared bounds in the model, the FMU's XML and messages"""
    x0, u0 = model.rest_state(0.0)
    p = model.p_nominal.copy()
    p[model.index("p", "accumulator.V_max")] = 1e-4
    r = simulate(model, x0, InputSchedule({"i_cmd": [(0.0, float(u0[0])), (T_STEP, 2.0)], "F_d": 0.0}), T_END, p=p)
    assert r.x[:, model.index("x", "accumulator.V")].max() > V_MAX


def test_model_description_carries_the_states_min_and_max(model, fmu_path):
    """Check: interface — the state's declared bounds in the model, the FMU's XML and messages"""
    with zipfile.ZipFile(fmu_path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    real = {sv.get("name"): sv.find("Real") for sv in root.iter("ScalarVariable")}   # FMI 2
    real.update({v.get("name"): v for v in root.iter("Float64")})                    # FMI 3
    acc = real["accumulator.V"]
    assert float(acc.get("min")) == 0.0 and float(acc.get("max")) == V_MAX
    res = real["reservoir.V"]           # declared V > 0 (open): min is the next double above 0, no max
    assert 0.0 < float(res.get("min")) < 1e-300 and res.get("max") is None
    unbounded = real["finger.omega"]
    assert unbounded.get("min") is None and unbounded.get("max") is None


@pytest.mark.parametrize("kind", ["CoSimulation", "ModelExchange"])
def test_the_fmu_stops_with_the_native_message(model, fmu_path, kind):
    """The FMU refuses to run past the bound (co-simulation: its own solver; model exchange: fmpy's CVode, the
    FMU's completedIntegratorStep) with the native message, numbers of time and value masked; below the
    bound's pressure it runs to the end; with V_max raised as an FMU parameter it runs on too.
    Check: interface — the state's declared bounds in the model, the FMU's XML and messages"""
    with pytest.raises(SolverError) as e:
        _native(model, 2.0)
    native = str(e.value)
    err, msgs = _fmu(fmu_path, 2.0, kind)
    assert err is not None, "the FMU ran past its bound"
    hits = [m for m in msgs if "accumulator is full" in m]
    assert hits, msgs
    # the FMU may say which call failed first ("do step from t = …, h = … failed: "); the message is the native one
    assert _mask(hits[0]).endswith(_mask(native)), (hits[0], native)
    t_fmu = float(re.search(r"at t = ([\d.e+-]+) s", hits[0]).group(1))
    assert t_fmu == pytest.approx(e.value.t, abs=0.02)     # the same physics: both fill at the same time
    err, msgs = _fmu(fmu_path, 0.3, kind)
    assert err is None and not msgs
    err, msgs = _fmu(fmu_path, 2.0, kind, start_values={"accumulator.V_max": 1e-4})
    assert err is None and not msgs
