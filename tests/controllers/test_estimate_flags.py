"""Which samples the closed loop's error control always estimates (controllers/loop.estimate_flags)."""

import numpy as np

from hydrogrip.controllers.loop import estimate_flags


def _flags_by_definition(ref, W, every, after):
    """The definition written out sample by sample: every ``every``-th sample, and the ``after`` samples from
    the start and from each sample where any reference or disturbance column differs from the one before."""
    N = ref.shape[1]
    rows = np.vstack([ref, W]) if W.size else ref
    out = np.zeros(N, dtype=bool)
    for j in range(N):
        if j % every == 0:
            out[j] = True
        for k in range(max(0, j - after + 1), j + 1):
            if k == 0 or np.any(rows[:, k] != rows[:, k - 1]):
                out[j] = True
    return out


def test_flags_equal_the_definition_on_random_schedules():
    """Steps, ramps (a change at every sample), no disturbance rows, short horizons and long windows.

    Source: independent — the definition evaluated sample by sample (a double loop), not the vectorised count"""
    rng = np.random.default_rng(12)
    for _ in range(200):
        N = int(rng.integers(1, 300))
        ref = np.repeat(rng.normal(size=(int(rng.integers(1, 4)), 1)), N, axis=1)
        for _ in range(int(rng.integers(0, 6))):
            ref[:, int(rng.integers(0, N)):] += 1.0
        if rng.random() < 0.3:
            ref[0] = rng.normal(size=N)          # a prefiltered reference: a change at every sample
        W = np.zeros((int(rng.integers(0, 2)), N))
        if W.size and rng.random() < 0.5:
            W[0, int(rng.integers(0, N)):] = 20.0
        every, after = int(rng.integers(1, 400)), int(rng.integers(1, 40))
        np.testing.assert_array_equal(estimate_flags(ref, W, every, after), _flags_by_definition(ref, W, every, after))
