"""The scene registry's promise: each closed-loop scene's default fidelity is within 1 % of the full model
on the scene's own outputs, at every controller sample (the benchmark's fidelity study measures the same
over longer horizons; here a short push keeps the test cheap)."""

from __future__ import annotations

import numpy as np
import pytest

from hydrogrip import scenes

SHORT = dict(push_start=0.3, push_duration=0.4)
CASES = {"disturbance": (1.2, SHORT), "horizontal-disturbance": (1.2, SHORT), "step": (1.5, dict(t_step=0.3))}


def _outputs(sc, rung, t_end, args):
    r = scenes.run(sc, fidelity=rung, t_end=t_end, **args).result
    return r, {k: np.asarray(r.output(k)) for k in sc.outputs}


@pytest.mark.parametrize("name", list(CASES))
def test_default_fidelity_is_within_one_percent_of_full(name):
    sc = scenes.get(name)
    t_end, args = CASES[name]
    rd, yd = _outputs(sc, None, t_end, args)
    rf, yf = _outputs(sc, "full", t_end, args)
    assert rd.model_states != rf.model_states            # a genuinely smaller model
    assert len(rd.model_states) < len(rf.model_states)
    np.testing.assert_array_equal(rd.t, rf.t)
    # the scene is a transient: some output moves by more than 1 % of its size
    assert max(np.ptp(yf[k]) / np.max(np.abs(yf[k])) for k in sc.outputs) > 0.01
    for k in sc.outputs:
        assert np.max(np.abs(yd[k] - yf[k])) <= 0.01 * np.max(np.abs(yf[k])), f"{name}: {k}"
