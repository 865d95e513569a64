"""The connection-set assembly gives the plant the pairwise assembly gave, bit for bit.

Independent source: the pre-change implementation itself — ``dynamics/assembly.py`` as it was at commit
``10a3772`` (pairwise connections, causality fixed per level), read from git and loaded beside the new one.
Each rung's plant is assembled by both; the states, parameters and derivatives must be identical, and a few
scenes' trajectories bit-identical (the bound of the brief is 1e-12 relative; the measured difference is 0).
Also the paper's gripper as a circuit file (examples/circuits/paper_gripper.toml) against the built-in plant.
"""

from __future__ import annotations

import math
import pathlib
import shutil
import subprocess
import sys
import types

import numpy as np
import pytest

from hydrogrip import scenes
from hydrogrip.dynamics import plant as plant_mod
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.simulate import SimOptions

ROOT = pathlib.Path(__file__).resolve().parents[1]
PRE_CHANGE = "10a3772"


def _old_assembly():
    if shutil.which("git") is None:
        pytest.skip("git is not installed: the pre-change assembly is read from the history")
    r = subprocess.run(["git", "-C", str(ROOT), "show", f"{PRE_CHANGE}:dynamics/assembly.py"], capture_output=True,
                       text=True)
    if r.returncode != 0:
        pytest.skip(f"commit {PRE_CHANGE} is not in this checkout's history")
    path = pathlib.Path(sys.modules["hydrogrip.dynamics.assembly"].__file__).with_name("_assembly_pre_change.py")
    mod = types.ModuleType("hydrogrip.dynamics._assembly_pre_change")
    mod.__package__ = "hydrogrip.dynamics"
    mod.__file__ = str(path)
    sys.modules[mod.__name__] = mod          # dataclasses look their module up there
    exec(compile(r.stdout, f"git:{PRE_CHANGE}:dynamics/assembly.py", "exec"), mod.__dict__)
    return mod


@pytest.fixture(scope="module")
def old():
    return _old_assembly()


def _pre_change_model(old, fid, monkeypatch, params=None):
    def assemble(system, level_of, params):
        A = old.assemble(system, level_of, params)
        A.sets, A.definer, A.causality = [], {}, {}
        # the components' steady-state feasibility checks (Context.rest_check, newer than that assembly) read port
        # variables it does not resolve; they refuse starts, they are no part of the equations compared here
        A.builder.rest_checks = []
        return A

    with monkeypatch.context() as m:
        m.setattr(plant_mod, "assemble", assemble)
        return PlantModel(fid, params or PlantParams())


@pytest.mark.parametrize("rung, extra", [("minimal", {}), ("standard", {}), ("full", {}),
                                         ("standard", {"thermal": "two-node", "sensors": "lag"})])
def test_every_rung_assembles_to_the_same_equations(old, monkeypatch, rung, extra):
    """Same states, inputs, outputs and parameters in the same order; derivatives and outputs equal bit for bit at
    a generic point (the steady state at 45° moved by a few per cent, inputs off zero).

    Source: independent — the pre-change implementation (git 10a3772), run beside the new one."""
    fid = Fidelity.named(rung, object="weight-contact", **extra)
    a = _pre_change_model(old, fid, monkeypatch)
    b = PlantModel(fid)
    assert (a.state_names, a.input_names, a.output_names, a.param_names) == \
           (b.state_names, b.input_names, b.output_names, b.param_names)
    x, u = b.operating_point(math.radians(45.0))
    x = x * (1 + 0.03 * np.random.default_rng(1).standard_normal(x.size))
    u = u + 0.1
    assert np.array_equal(a.derivatives(x, u), b.derivatives(x, u))
    assert a.outputs_at(x, u) == b.outputs_at(x, u)
    assert np.array_equal(np.asarray(a.energy_fn(x, u, a.p_nominal)[1]), np.asarray(b.energy_fn(x, u, b.p_nominal)[1]))


@pytest.mark.parametrize("scene, rung", [("free-bending", "minimal"), ("free-bending", "standard"),
                                         ("pressure-step", "standard")])
def test_scene_trajectories_are_bit_identical(old, monkeypatch, scene, rung):
    """Two short scene runs per case, one on each assembly: every state of every sample equal (0 relative
    difference; the brief allows 1e-12).

    Source: independent — the pre-change implementation (git 10a3772)."""
    sc = scenes.get(scene)
    fid = scenes.fidelity_for(sc, rung, None)
    a = _pre_change_model(old, fid, monkeypatch)
    opts = SimOptions()
    ra = scenes.run(sc, model=a, options=opts, t_end=0.3).result
    rb = scenes.run(sc, fidelity=rung, options=opts, t_end=0.3).result
    assert np.array_equal(ra.t, rb.t)
    rel = np.max(np.abs(ra.x - rb.x) / (np.abs(ra.x) + 1e-300), initial=0.0)
    assert rel <= 1e-12, rel
    assert np.array_equal(ra.x, rb.x)


def test_the_paper_gripper_circuit_file_is_the_built_in_plant():
    """examples/circuits/paper_gripper.toml (the connection list written as a circuit file) against plant.GRIPPER:
    the same model at each rung, bit for bit.

    Source: independent — the built-in plant (a second statement of the same circuit)."""
    from hydrogrip.dynamics import circuit

    c = circuit.load(ROOT / "examples" / "circuits" / "paper_gripper.toml")
    for rung in ("minimal", "standard", "full"):
        fid = c.fidelity(rung, {"object": "weight-contact"})
        a, b = c.model(fid), PlantModel(fid)
        assert (a.state_names, a.param_names) == (b.state_names, b.param_names)
        x, u = b.operating_point(math.radians(30.0))
        x = x * 1.02
        assert np.array_equal(a.derivatives(x, u + 0.05), b.derivatives(x, u + 0.05))
