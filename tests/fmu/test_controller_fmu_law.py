"""The controller FMU carries the native loop's law — structure (load-pressure feedforward, speed
feedback), limits and the reference prefilter — generated from the same CasADi graph: replaying the native
``step`` (prefilter on) and ``disturbance`` scenes' measurements through the FMU gives the native current
command to 1e-10 A (issue 13's bound; independent path: the FMU's C code against the native compiled loop)."""

from __future__ import annotations

import pytest

from hydrogrip import closed_loop, scenes
from hydrogrip.fmu import check
from hydrogrip.fmu.controller import controller_spec
from hydrogrip.fmu.export import export_fmu


@pytest.mark.parametrize("name", ["step", "disturbance"])
def test_controller_fmu_equals_the_native_loop(name, fmu_dir):
    """Check: consistency — the FMU's generated C code run by fmpy against the native compiled loop."""
    sc = scenes.get(name)
    a, params = scenes.resolve_args(sc, {}, None)
    model = scenes.build_model(sc, None, None, params)
    ctrl = closed_loop.make_controller(model, a)
    assert ctrl.structure == "load-ff" and ctrl.params.k_speed > 0
    if name == "step":
        assert ctrl.params.ref_tau > 0
    native = scenes.run(name, model=model, t_end=2.0)
    x0, u0 = native.result.x[0], native.result.u[0]
    th0 = float(native.extra["theta_ref_raw"][0][0])
    spec = controller_spec(ctrl, ctrl.steady_state(x0, u0, th0))
    path = export_fmu(spec, fmu_dir / f"controller_law_{name}.fmu", 2)
    cmp = check.compare_controller(str(path), ctrl, native)
    assert cmp.max_abs_error["i_cmd"] <= 1e-10
