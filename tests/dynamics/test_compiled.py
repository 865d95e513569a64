"""dynamics/compiled.py: the C loop templates and the integer type read from CasADi's generated C.

Independent sources: the C standard's sizes as ctypes reports them, and CasADi's own evaluation of the
same Function (the compiled loop must give it bit for bit).
"""

from __future__ import annotations

import ctypes
import re
import shutil

import casadi as ca
import numpy as np
import pytest

from hydrogrip.dynamics import compiled as cc


def test_casadi_int_is_read_from_the_generated_header():
    """Check: interface — casadi_int comes from CasADi's generated header."""
    x = ca.SX.sym("x", 2)
    src = cc.generate_c(ca.Function("twice", [x], [2 * x]))
    declared = re.search(r"#define\s+casadi_int\s+(.+)", src).group(1).strip()
    c_type, dtype = cc.generated_types(src)
    assert ctypes.sizeof(c_type) == dtype.itemsize
    assert c_type is cc._C_INTS[declared]
    # another typedef is honoured, not assumed
    other = src.replace(f"#define casadi_int {declared}", "#define casadi_int int")
    assert cc.generated_types(other) == (ctypes.c_int, np.dtype("int32"))
    with pytest.raises(Exception, match="casadi_int"):
        cc.generated_types(src.replace(f"#define casadi_int {declared}", "#define casadi_int __int128"))


@pytest.mark.parametrize("name", ["columns", "horizon"])
def test_templates_fill_every_field(name):
    """Check: interface — the C templates fill every field."""
    fields = dict(fn="f", sz_arg=6, sz_res=5, nx=3, nu=2, ny=4, nxc=3, nref=4, nw=1, nlog=7)
    text = cc.template(name, **fields)
    assert "${" not in text and "$" not in text
    assert f"int hydrogrip_{name}(" in text


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_column_map_is_casadis_evaluation_bit_for_bit():
    """Check: consistency — the compiled row loop equals CasADi's evaluation bit for bit."""
    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("p", 2)
    f = ca.Function("cm_probe", [x, u, p], [ca.vertcat(ca.sin(x[0]) * p[0] + u, x[1] ** 3 / p[1])])
    X = np.random.default_rng(1).standard_normal((7, 2))
    U = np.arange(7.0)[:, None]
    P = np.array([1.5, -0.25])
    got = cc.ColumnMap(f)(X, U, P)
    ref = np.column_stack([np.asarray(f(X[k], U[k], P)).ravel() for k in range(7)]).T
    assert np.array_equal(got, ref)
