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
    monkeypatch.setenv("HYDROGRIP_JIT_CACHE", str(tmp_path))
    a, b = sim.compile_function(_f(1.0)), sim.compile_function(_f(2.0))
    assert len(list(tmp_path.glob("hg_test_fn_*.so"))) == 2
    x = np.array([1.0, 2.0, 3.0])
    assert float((np.asarray(b(x)) - np.asarray(a(x))).ravel()[0]) == pytest.approx(np.sin(1.0), rel=1e-14)


def test_cache_off_compiles_privately(tmp_path, monkeypatch):
    monkeypatch.setenv("HYDROGRIP_JIT_CACHE", "off")
    monkeypatch.chdir(tmp_path)
    g = sim.compile_function(_f(3.0))
    assert float(np.asarray(g(np.zeros(3))).ravel()[0]) == 0.0
    assert list(tmp_path.iterdir()) == []          # nothing written where the user works
