"""The scene registry's promise: each closed-loop scene's default fidelity is within 1 % of the full model
on the scene's own outputs, at every controller sample, and on its key metrics — for the scene as registered
(default arguments and horizon; a different push is a different question, and the benchmark's fidelity study
shows the same numbers)."""

from __future__ import annotations

import numpy as np
import pytest

from hydrogrip import scenes

CASES = ("disturbance", "horizontal-disturbance", "step")


def _outputs(sc, rung):
    run = scenes.run(sc, fidelity=rung)
    r = run.result
    return r, {k: np.asarray(r.output(k)) for k in sc.outputs}, run.metrics


@pytest.mark.parametrize("name", CASES)
def test_default_fidelity_is_within_one_percent_of_full(name):
    """Check: consistency — each closed-loop scene's default rung is within 1 % of the full model."""
    sc = scenes.get(name)
    rd, yd, md = _outputs(sc, None)
    rf, yf, mf = _outputs(sc, "full")
    assert rd.model_states != rf.model_states            # a genuinely smaller model
    assert len(rd.model_states) < len(rf.model_states)
    np.testing.assert_array_equal(rd.t, rf.t)
    # the scene is a transient: some output moves by more than 1 % of its size
    assert max(np.ptp(yf[k]) / np.max(np.abs(yf[k])) for k in sc.outputs) > 0.01
    for k in sc.outputs:
        assert np.max(np.abs(yd[k] - yf[k])) <= 0.01 * np.max(np.abs(yf[k])), f"{name}: {k}"
    assert sc.key_metrics
    for k in sc.key_metrics:                               # the numbers users read off the scene
        assert md[k] == pytest.approx(mf[k], rel=0.01), f"{name}: {k}"
