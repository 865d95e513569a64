"""FMI capabilities of the plant FMU through fmpy's low-level API: exact directional derivatives, FMU
state get/set/serialize, reset, many instances, and bad calls (error status + logger message, no NaN)."""

from __future__ import annotations

import ctypes
import math

import casadi as ca
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2LastSuccessfulTime

H = 1e-3


class Fmu2:
    """An FMI 2 instance with a logger that keeps the messages."""

    _dirs: dict = {}

    def __init__(self, path, kind="cs", name="inst", logging=False):
        self.md = read_model_description(path)
        if path not in Fmu2._dirs:
            Fmu2._dirs[path] = extract(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        cls = FMU2Slave if kind == "cs" else FMU2Model
        self.fmu = cls(guid=self.md.guid, unzipDirectory=Fmu2._dirs[path], modelIdentifier="hydrogrip_plant",
                       instanceName=name)
        self.messages = []

        def logger(env, inst, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self._cb = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(logger)
        self._cb.logger = self._logger
        # allocateMemory/freeMemory stay NULL: the FMU declares canNotUseMemoryManagementFunctions
        self.fmu.instantiate(callbacks=self._cb, loggingOn=logging)

    def init(self, starts=None):
        self.fmu.setupExperiment(startTime=0.0)
        if starts:
            self.set(starts)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def set(self, d):
        """Set by name; the enumeration ``init`` as an Integer (FMI 2), everything else as a Real."""
        ints = {k: v for k, v in d.items() if k == "init"}
        reals = {k: v for k, v in d.items() if k != "init"}
        if ints:
            self.fmu.setInteger([self.vr[k] for k in ints], [int(v) for v in ints.values()])
        if reals:
            self.fmu.setReal([self.vr[k] for k in reals], [float(v) for v in reals.values()])

    def get(self, names):
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def status_of(self, fn, *args):
        """Status of a call that fmpy would turn into an exception."""
        try:
            fn(*args)
            return 0
        except FMICallException as e:
            return e.status

    def close(self):
        self.fmu.freeInstance()


def _run(inst, n, t0=0.0, names=("theta", "dp", "omega")):
    out = []
    for k in range(n):
        inst.fmu.doStep(t0 + k * H, H)
        out.append(inst.get(names))
    return np.array(out)


# ------------------------------------------------------------------------------------------------
def test_directional_derivatives_are_exact_and_match_finite_differences(plant2, free_model):
    """Source: independent — central differences through the FMU's own getDerivatives."""
    m = free_model
    inst = Fmu2(plant2.path, "me").init()
    try:
        inst.fmu.enterContinuousTimeMode()
        x, u = m.operating_point(math.radians(50.0))
        xs = (ctypes.c_double * m.n_states)(*x)
        inst.fmu.setContinuousStates(xs, m.n_states)
        inst.set({"i_cmd": float(u[0])})
        der_vrs = [inst.vr[f"der({n})"] for n in m.state_names]
        out_vrs = [inst.vr[n] for n in ("theta", "dp", "omega")]
        x_vrs = [inst.vr[n] for n in m.state_names]
        Jx = ca.Function("Jx", [m.x, m.u, m.p], [ca.jacobian(m.xdot, m.x)])(x, u, m.p_nominal).full()
        Jy = ca.Function("Jy", [m.x, m.u, m.p], [ca.jacobian(m.y, ca.vertcat(m.x, m.u))])(x, u, m.p_nominal).full()
        iy = [m.index("y", n) for n in ("theta", "dp", "omega")]
        scale = np.array([s.nominal for s in m.states])
        for j in range(m.n_states):
            col = np.array(inst.fmu.getDirectionalDerivative(der_vrs, [x_vrs[j]], [1.0]))
            np.testing.assert_allclose(col, Jx[:, j], rtol=1e-12, atol=1e-12 * np.max(np.abs(Jx[:, j])))
            # central finite difference of the FMU's own derivatives
            d = 1e-6 * scale[j]
            f = []
            for sgn in (1, -1):
                xp = x.copy()
                xp[j] += sgn * d
                inst.fmu.setContinuousStates((ctypes.c_double * m.n_states)(*xp), m.n_states)
                buf = (ctypes.c_double * m.n_states)()
                inst.fmu.getDerivatives(buf, m.n_states)
                f.append(np.array(buf))
            inst.fmu.setContinuousStates(xs, m.n_states)
            fd = (f[0] - f[1]) / (2 * d)
            np.testing.assert_allclose(col, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(col)) + 1e-300)
        # outputs with respect to the input (direct feedthrough) and a combined seed
        du = np.array(inst.fmu.getDirectionalDerivative(out_vrs, [inst.vr["i_cmd"]], [1.0]))
        np.testing.assert_allclose(du, Jy[iy, m.n_states + m.index("u", "i_cmd")], rtol=1e-12, atol=1e-300)
        seed = np.arange(1.0, m.n_states + 1) * scale
        comb = np.array(inst.fmu.getDirectionalDerivative(der_vrs, x_vrs, list(seed)))
        np.testing.assert_allclose(comb, Jx @ seed, rtol=1e-11, atol=1e-9 * np.max(np.abs(Jx @ seed)))
    finally:
        inst.close()


def test_fmu_state_get_set_and_serialize_replay_bit_identically(plant2):
    """Check: interface — FMU state get/set/serialize replays bit for bit."""
    a = Fmu2(plant2.path, name="a").init({"init": 2, "i_cmd": 1.0})  # start-values: from rest, then bending
    b = Fmu2(plant2.path, name="b").init()
    try:
        _run(a, 150)
        s = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(s)
        first = _run(a, 200, 0.15)
        a.fmu.setFMUstate(s)
        again = _run(a, 200, 0.15)
        np.testing.assert_array_equal(first, again)
        # into another instance through the serialized bytes
        s2 = b.fmu.deSerializeFMUstate(blob)
        b.fmu.setFMUstate(s2)
        other = _run(b, 200, 0.15)
        np.testing.assert_array_equal(first, other)
        a.fmu.freeFMUstate(s)
        b.fmu.freeFMUstate(s2)
        assert first[-1, 0] > first[0, 0]  # the fingers were still bending
    finally:
        a.close()
        b.close()


def test_reset_replays_bit_identically(plant2):
    """Check: interface — reset replays bit for bit."""
    a = Fmu2(plant2.path).init({"i_cmd": 1.0})
    try:
        one = _run(a, 300)
        a.fmu.reset()
        a.init({"i_cmd": 1.0})
        two = _run(a, 300)
        np.testing.assert_array_equal(one, two)
    finally:
        a.close()


def test_sixteen_instances_interleaved_give_identical_results(plant2):
    """Check: interface — interleaved instances do not share state."""
    insts = [Fmu2(plant2.path, name=f"i{k}").init({"i_cmd": 1.0}) for k in range(16)]
    try:
        res = np.empty((16, 200, 3))
        for k in range(200):  # interleaved: any shared state between instances would show
            for j, inst in enumerate(insts):
                inst.fmu.doStep(k * H, H)
                res[j, k] = inst.get(("theta", "dp", "omega"))
        for j in range(1, 16):
            np.testing.assert_array_equal(res[j], res[0])
        single = Fmu2(plant2.path, name="single").init({"i_cmd": 1.0})
        try:
            np.testing.assert_array_equal(_run(single, 200), res[0])
        finally:
            single.close()
    finally:
        for inst in insts:
            inst.close()


def test_bad_calls_return_an_error_status_with_a_message(plant2):
    """Check: interface — bad FMI calls return an error status with a message."""
    inst = Fmu2(plant2.path)
    try:
        f = inst.fmu
        # wrong call order: stepping before initialization
        assert inst.status_of(f.doStep, 0.0, H) == 3
        assert any("must not be called" in m for *_, m in inst.messages)
        inst.init()
        n = len(inst.messages)
        assert inst.status_of(f.setReal, [inst.vr["i_cmd"]], [float("nan")]) == 3
        assert inst.status_of(f.setReal, [inst.vr["i_cmd"]], [1e9]) == 3  # outside [-1000, 1000] A
        assert inst.status_of(f.setReal, [inst.vr["pump.K_leak"]], [-1.0]) == 3  # negative leakage
        assert inst.status_of(f.getReal, [99999]) == 3  # unknown value reference
        assert inst.status_of(f.setReal, [inst.vr["theta"]], [0.5]) == 3  # an output
        assert inst.status_of(f.setReal, [inst.vr["finger.theta"]], [0.5]) == 3  # a state after init
        assert inst.status_of(f.doStep, 0.5, H) == 3  # not the FMU's time
        assert inst.status_of(f.doStep, 0.0, -H) == 3
        assert inst.status_of(f.doStep, 0.0, float("nan")) == 3
        # geometry is fixed after initialization (it defines the oil volumes); leakage stays tunable
        assert inst.status_of(f.setReal, [inst.vr["gripper.a"]], [5.5e-3]) == 3
        assert inst.status_of(f.setReal, [inst.vr["pump.K_leak"]], [2e-13]) == 0
        msgs = [m for *_, m in inst.messages[n:]]
        assert len(msgs) == 10 and all(msgs)
        assert any("must not be set" in m for m in msgs)
        assert any("parameter gripper.a is fixed" in m and "before ExitInitializationMode" in m for m in msgs)
        assert any("i_cmd" in m and "not finite" in m for m in msgs)
        assert any("parameter pump.K_leak" in m for m in msgs)
        assert any("unknown value reference 99999" in m for m in msgs)
        # a rejected set changed nothing; the instance still works
        assert abs(inst.get(["i_cmd"])[0]) < 1e-12   # the rest state's current (round-off zero)
        f.doStep(0.0, H)
        assert np.all(np.isfinite(inst.get(["theta", "dp", "omega"])))
    finally:
        inst.close()


def test_solver_failure_is_a_discard_with_finite_outputs(plant2, free_model):
    """An almost empty reservoir runs dry under full current: doStep returns fmi2Discard, says why,
    stops at the last good time and keeps finite outputs.

    Check: interface — a solver failure is fmi2Discard with a reason and finite outputs.
    """
    x0, _ = free_model.rest_state(0.0)
    starts = dict(zip(free_model.state_names, x0))
    starts["reservoir.V"] = 2e-9
    inst = Fmu2(plant2.path).init({**starts, "i_cmd": 8.0, "init": 2})
    try:
        statuses = []
        t = 0.0
        for k in range(200):
            st = inst.status_of(inst.fmu.doStep, t, H)
            statuses.append(st)
            if st:
                break
            t += H
        assert statuses[-1] == 2  # fmi2Discard
        assert any("reservoir ran empty" in m for *_, m in inst.messages)
        last = ctypes.c_double()
        inst.fmu.fmi2GetRealStatus(inst.fmu.component, fmi2LastSuccessfulTime, ctypes.byref(last))
        assert t <= last.value < t + H
        y = inst.get(["theta", "dp", "omega", "reservoir.V"])
        assert np.all(np.isfinite(y)) and y[-1] > 0
    finally:
        inst.close()


@pytest.mark.parametrize("which", ["hold_plant2", "ctrl2"])
def test_every_parameter_accepts_exactly_its_modelDescription_range(which, request):
    """FMI's min/max are inclusive: each parameter accepts its own min and max and refuses the next
    double outside them (the modelDescription is the independent statement of the range; 21 plant
    parameters used to be refused at their own min).

    Check: interface — inclusive min/max exactly as the modelDescription states them.
    """
    built = request.getfixturevalue(which)
    md = read_model_description(built.path)
    ident = md.coSimulation.modelIdentifier
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(built.path), modelIdentifier=ident, instanceName="r")
    f.instantiate()
    checked = 0
    try:
        for v in md.modelVariables:
            if v.causality != "parameter" or v.type != "Real":
                continue
            for bound, outward in ((v.min, -np.inf), (v.max, np.inf)):
                if bound is None or not np.isfinite(float(bound)):
                    continue
                b = float(bound)
                f.setReal([v.valueReference], [b])  # raises on a refusal
                with pytest.raises(FMICallException):
                    f.setReal([v.valueReference], [float(np.nextafter(b, outward))])
                checked += 1
            f.setReal([v.valueReference], [float(v.start)])
    finally:
        f.freeInstance()
    assert checked >= (60 if which == "hold_plant2" else 8)


def test_infeasible_start_names_its_cause_not_the_command(hold_plant2, plant2, free_model):
    """An infeasible start is refused at initialisation with its cause, never "lower the command" (no command
    has acted yet): the 60° hold with oil of bulk modulus 3 MPa (its steady state needs more oil than the
    reservoir has — the native path refuses the same start, naming oil.beta), and a free plant at 0 A started from
    values with an empty reservoir. A reservoir that runs dry during a run keeps its run-time message
    (test_solver_failure_is_a_discard_with_finite_outputs).

    Check: interface — the FMU's initialisation error names the infeasible start and its cause.
    """
    from hydrogrip.dynamics.errors import InputError

    with pytest.raises(InputError, match="oil.beta"):   # the native path, same start
        hold_plant2.model.operating_point(math.radians(60.0), p=hold_plant2.model.param_vector({"oil.beta": 3e6}))
    x0, _ = free_model.rest_state(0.0)
    starts = {**dict(zip(free_model.state_names, x0)), "reservoir.V": -1e-8, "i_cmd": 0.0, "init": 2}
    for built, setting, cause in ((hold_plant2, {"oil.beta": 3e6}, "oil.beta"), (plant2, starts, None)):
        inst = Fmu2(built.path)
        try:
            inst.fmu.setupExperiment(startTime=0.0)
            inst.set(setting)
            inst.fmu.enterInitializationMode()
            assert inst.status_of(inst.fmu.exitInitializationMode) == 3   # fmi2Error
            errors = [m for st, _, m in inst.messages if st == 3]
            assert any("the start state is infeasible: reservoir.V" in m for m in errors), errors
            assert not any("lower the command" in m for m in errors), errors
            if cause:
                assert any(cause in m for m in errors), errors
        finally:
            inst.close()
