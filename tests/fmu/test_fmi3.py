"""FMI 3 entry points of the same core: FMU state replay, directional derivatives, bad calls."""

from __future__ import annotations

import ctypes
import math

import casadi as ca
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave

H = 1e-3


def _inst(path, cls, name="i"):
    md = read_model_description(path)
    f = cls(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="hydrogrip_plant", instanceName=name)
    f.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return f, vr


def test_fmi3_state_replay_and_serialize(plant3):
    """Check: interface — FMI 3 state replay and serialization."""
    f, vr = _inst(plant3.path, FMU3Slave)
    try:
        f.enterInitializationMode(startTime=0.0)
        f.setFloat64([vr["i_cmd"]], [1.0])
        f.setInt64([vr["init"]], [2])  # start-values: from rest, so the fingers are bending
        f.exitInitializationMode()
        out = [vr["theta"], vr["dp"]]
        for k in range(100):
            f.doStep(k * H, H)
        s = f.getFMUState()
        blob = f.serializeFMUState(s)

        def run():
            rows = []
            for k in range(100):
                f.doStep((100 + k) * H, H)
                rows.append(f.getFloat64(out))
            return rows

        a = np.array(run())
        f.setFMUState(s)
        b = np.array(run())
        s2 = f.deserializeFMUState(blob)
        f.setFMUState(s2)
        c = np.array(run())
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
        assert a[-1, 0] > a[0, 0]
        f.freeFMUState(s)
        f.freeFMUState(s2)
        f.terminate()
    finally:
        f.freeInstance()


def test_fmi3_directional_derivative_is_the_casadi_jacobian(plant3, free_model):
    """Check: consistency — the FMI 3 directional derivative equals the CasADi Jacobian."""
    m = free_model
    f, vr = _inst(plant3.path, FMU3Model)
    try:
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        f.enterContinuousTimeMode()
        x, u = m.operating_point(math.radians(40.0))
        f.fmi3SetContinuousStates(f.component, (ctypes.c_double * len(x))(*x), len(x))
        f.setFloat64([vr["i_cmd"]], [float(u[0])])
        J = ca.Function("J", [m.x, m.u, m.p], [ca.jacobian(m.xdot, m.x)])(x, u, m.p_nominal).full()
        der = [vr[f"der({n})"] for n in m.state_names]
        for j, n in enumerate(m.state_names):
            col = np.array(f.getDirectionalDerivative(der, [vr[n]], [1.0]))
            np.testing.assert_allclose(col, J[:, j], rtol=1e-12, atol=1e-12 * np.max(np.abs(J[:, j])))
    finally:
        f.freeInstance()


def test_fmi3_bad_calls_are_errors(plant3):
    """Check: interface — bad FMI 3 calls are errors."""
    f, vr = _inst(plant3.path, FMU3Slave)
    try:
        with pytest.raises(FMICallException) as e:
            f.doStep(0.0, H)  # before initialization
        assert e.value.status == 3
        f.enterInitializationMode(startTime=0.0)
        f.exitInitializationMode()
        for bad in (lambda: f.setFloat64([vr["i_cmd"]], [float("inf")]), lambda: f.getFloat64([123456]),
                    lambda: f.doStep(1.0, H), lambda: f.setFloat64([vr["pump.K_leak"]], [-2.0])):
            with pytest.raises(FMICallException) as e:
                bad()
            assert e.value.status == 3
        f.doStep(0.0, H)
        assert np.all(np.isfinite(f.getFloat64([vr["theta"], vr["dp"]])))
    finally:
        f.freeInstance()
