"""Tune's worst corner (20 kg at 80°) runs its push on a friction-carrying grasp: the paper's 20 kg object.

The 240 mm ball cannot be held at 20 kg (docs/paper_reproduction.md: its pads pinch it near the equator), so at that
corner ``closed_loop_figures`` falls back to payload-test's stack of plates, and says so in the row.
"""

import math

import pytest

from hydrogrip import scenes
from hydrogrip.cmd_control import _corner_run
from hydrogrip.dynamics.errors import HydrogripError
from hydrogrip.dynamics.plant import PlantParams


def test_worst_corner_push_runs_on_the_plates_where_the_ball_has_no_rest():
    """At 20 kg and 80° the ball has no held rest (the disturbance scene refuses it in one line); the corner's push
    then runs on the plates and the object is held through it, with a dip below the 0.5° target.
    Check: consistency — the fallback rule against the ball's own refusal, and the push target (0.5°) of the issue
    """
    P = PlantParams.named()
    with pytest.raises(HydrogripError):
        scenes.run("disturbance", params=P, overrides={"oil": "air"}, mass=20.0, theta_ref=math.radians(80.0))
    m, obj = _corner_run("disturbance", P, {"oil": "air"}, mass=20.0, theta_ref=math.radians(80.0))
    assert obj == "plates"
    assert m["verdict"] == "ok" and 0.0 < m["max_angle_deviation_deg"] < 0.5
    m2, obj2 = _corner_run("disturbance", P, {"oil": "air"}, mass=2.0, theta_ref=math.radians(60.0))
    assert obj2 == "ball" and m2["verdict"] == "ok"
