"""Compiled code kept on disk between processes (``simulate.compile_function``)."""

from __future__ import annotations

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from hydrogrip.dynamics import simulate as sim

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


def _f(c=1.0):
    x = ca.MX.sym("x", 3)
    y = ca.sin(x) * c + ca.dot(x, x)
    return ca.Function("hg_test_fn", [x], [y], ["x"], ["y"])


def test_compiled_equals_interpreted_and_is_reused_from_disk(tmp_path, monkeypatch):
    """Check: interface — the compiled function equals the interpreted one and is reused from disk."""
    monkeypatch.setenv("HYDROGRIP_JIT_CACHE", str(tmp_path))
    f = _f()
    g = sim.compile_function(f)
    x = np.array([0.3, -1.2, 2.0])
    assert np.allclose(np.asarray(g(x)).ravel(), np.asarray(f(x)).ravel(), rtol=1e-15, atol=0)
    libs = list(tmp_path.glob("hg_test_fn_*.so"))
    assert len(libs) == 1
    # a second compile of the same function (a new process would do the same) must not call gcc
    calls = []
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: calls.append(a) or pytest.fail("gcc was called again"))
    h = sim.compile_function(_f())
    assert calls == [] and list(tmp_path.glob("hg_test_fn_*.so")) == libs
    assert np.asarray(h(x)).ravel() == pytest.approx(np.asarray(f(x)).ravel(), rel=1e-15)


def test_changed_function_is_a_different_library(tmp_path, monkeypatch):
    """Check: interface — a changed function compiles to a new library."""
    monkeypatch.setenv("HYDROGRIP_JIT_CACHE", str(tmp_path))
    a, b = sim.compile_function(_f(1.0)), sim.compile_function(_f(2.0))
    assert len(list(tmp_path.glob("hg_test_fn_*.so"))) == 2
    x = np.array([1.0, 2.0, 3.0])
    assert float((np.asarray(b(x)) - np.asarray(a(x))).ravel()[0]) == pytest.approx(np.sin(1.0), rel=1e-14)


def test_cache_off_compiles_privately(tmp_path, monkeypatch):
    """Check: interface — HYDROGRIP_JIT_CACHE=off writes nothing."""
    monkeypatch.setenv("HYDROGRIP_JIT_CACHE", "off")
    monkeypatch.chdir(tmp_path)
    g = sim.compile_function(_f(3.0))
    assert float(np.asarray(g(np.zeros(3))).ravel()[0]) == 0.0
    assert list(tmp_path.iterdir()) == []          # nothing written where the user works


def test_column_map_equals_casadis_map_on_the_plant_outputs(monkeypatch):
    """The compiled row loop (``ColumnMap``) on the numpy buffers gives CasADi's mapped ``out`` bit for bit,
    on every row (a sparse output is densified; wrong shapes are a clear error).

    Check: consistency — the compiled row loop equals CasADi's mapped outputs bit for bit.
    """
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    m = PlantModel(Fidelity.named("full", object="weight-contact"))
    rng = np.random.default_rng(3)
    n = 257
    x0, u0 = m.operating_point(0.9)
    X = x0 * (1 + 0.01 * rng.standard_normal((n, m.n_states)))
    U = u0 + 0.1 * rng.standard_normal((n, len(m.inputs)))
    cm = sim.ColumnMap(m.out)
    Y = cm(X, U, m.p_nominal)
    ref = np.asarray(m.out_map(n)(X.T, U.T, m.p_nominal)).T
    assert Y.shape == (n, len(m.outputs))
    assert np.array_equal(Y, ref)
    # the simulation's outputs take this path and still equal the interpreter on a run
    res = sim.simulate(m, x0, {"F_d": [(0.0, 0.0), (0.01, 5.0)]}, 0.02)
    assert np.array_equal(res.y, np.asarray(m.out_map(len(res.t))(res.x.T, res.u.T, m.p_nominal)).T)
    with pytest.raises(ValueError, match="shapes"):
        cm(X[:, :-1], U, m.p_nominal)
    s = ca.SX.sym("s", 2)
    y = ca.SX(3, 1)                       # structurally sparse: the middle entry is not stored
    y[0], y[2] = s[0], s[1]
    sparse = ca.Function("hg_sparse", [s, ca.SX.sym("u", 1), ca.SX.sym("p", 1)], [y])
    assert not sparse.sparsity_out(0).is_dense()
    out = sim.ColumnMap(sparse)(np.array([[1.0, 2.0], [3.0, 4.0]]), np.zeros((2, 1)), np.zeros(1))
    assert np.array_equal(out, [[1.0, 0.0, 2.0], [3.0, 0.0, 4.0]])
