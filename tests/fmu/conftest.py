"""FMUs built once per test session (gcc takes a few seconds per FMU) in a session temp dir.

* ``free`` plants (object none, standard rung, start = rest at zero command) in FMI 2 and 3: compared
  with the native ``free-bending`` scene;
* ``hold`` plant (object weight-contact, start = the steady state at 60°, the closed-loop scenes'
  hold) and the controller (the closed-loop scenes' tuned gains, bumpless at 60°), FMI 2 (+ FMI 3
  controller for validation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from hydrogrip import closed_loop, scenes
from hydrogrip.fmu.controller import controller_spec
from hydrogrip.fmu.export import export_fmu
from hydrogrip.fmu.spec import plant_spec

THETA_HOLD = math.radians(60.0)


@dataclass
class Built:
    path: str
    model: object
    spec: object
    x0: object = None
    u0: object = None
    extra: dict = None


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def free_model():
    return scenes.build_model("free-bending", "standard")


def _plant(fmu_dir, model, version, name, x0=None, u0=None):
    if x0 is None:
        x0, u0 = model.rest_state(0.0)
    spec = plant_spec(model, x0, u0, meta={"what": "plant", "fidelity": model.fidelity.as_dict(),
                                           "params": {"set": "default", "overrides": {}}})
    path = export_fmu(spec, fmu_dir / f"{name}{version}.fmu", version)
    return Built(str(path), model, spec, x0, u0)


@pytest.fixture(scope="session")
def plant2(fmu_dir, free_model):
    return _plant(fmu_dir, free_model, 2, "plant_free")


@pytest.fixture(scope="session")
def plant3(fmu_dir, free_model):
    return _plant(fmu_dir, free_model, 3, "plant_free")


@pytest.fixture(scope="session")
def hold_setup():
    sc = scenes.get("disturbance")
    a, params = scenes.resolve_args(sc, {}, None)
    # the rung and object level of the reference files (tests/reference: the weight-contact wall)
    model = scenes.build_model(sc, "standard", {"object": "weight-contact"}, params)
    ctrl = closed_loop.make_controller(model, a)
    x0, u0 = model.operating_point(THETA_HOLD)
    xc0 = ctrl.steady_state(x0, u0, THETA_HOLD)
    return dict(scene=sc, args=a, model=model, ctrl=ctrl, x0=x0, u0=u0, xc0=xc0)


@pytest.fixture(scope="session")
def hold_plant2(fmu_dir, hold_setup):
    h = hold_setup
    return _plant(fmu_dir, h["model"], 2, "plant_hold", h["x0"], h["u0"])


def _controller(fmu_dir, h, version):
    spec = controller_spec(h["ctrl"], h["xc0"], meta={"params": {"set": "default", "overrides": {}}})
    path = export_fmu(spec, fmu_dir / f"controller{version}.fmu", version)
    return Built(str(path), h["model"], spec, extra={"ctrl": h["ctrl"], "xc0": h["xc0"]})


@pytest.fixture(scope="session")
def ctrl2(fmu_dir, hold_setup):
    return _controller(fmu_dir, hold_setup, 2)


@pytest.fixture(scope="session")
def ctrl3(fmu_dir, hold_setup):
    return _controller(fmu_dir, hold_setup, 3)


@pytest.fixture(scope="session")
def hold_plant3(fmu_dir, hold_setup):
    h = hold_setup
    return _plant(fmu_dir, h["model"], 3, "plant_hold", h["x0"], h["u0"])
