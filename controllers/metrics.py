"""Closed-loop response metrics, one definition for the scenes and the gain sweeps (SI in, named units out).

All metrics are measured from ``t0`` (the disturbance start or the reference step; the whole run when the
horizon ends before it) on the sample grid:

* ``max_angle_deviation_deg`` — max |θ − θ_ref|;
* ``final_angle_error_deg`` — θ_ref − θ at the end (signed);
* ``recovery_time_s`` — time from t0 until |θ − θ_ref| stays within ``band`` (0.5° default) to the end;
  0 if it never leaves, inf if it is outside at the end;
* ``ise_rad2_s`` — ∫ (θ − θ_ref)² dt (rectangle rule on the samples);
* ``overshoot_deg`` — max (θ − θ_ref), ≥ 0 (the excursion past the reference, on the closing side);
* ``peak_dp_mpa``, ``pressure_limit_hit`` (the angle loop asked for more than the limit),
  ``min_friction_margin_n``;
* ``stable`` — the run stayed finite and, over the last 20 % of the horizon, either within ``stable_band``
  (1°) of θ_ref or drifting without oscillating (peak-to-peak of θ about a straight-line fit ≤ 0.1°:
  a horizon that ends during a push is not called unstable; a limit cycle or a growing oscillation is).
"""

from __future__ import annotations

import math

import numpy as np

BAND_RAD = math.radians(0.5)
STABLE_BAND_RAD = math.radians(1.0)
OSCILLATION_RAD = math.radians(0.1)


def response_metrics(t, theta, theta_ref, dp, P_unsat, slip, t0: float, p_limit: float,
                     band: float = BAND_RAD, stable_band: float = STABLE_BAND_RAD) -> dict:
    """Metrics of one closed-loop run (arrays over the sample grid ``t`` [s]; angles rad, pressures Pa)."""
    t, theta, theta_ref = (np.asarray(a, dtype=float) for a in (t, theta, theta_ref))
    finite = bool(np.all(np.isfinite(theta)) and np.all(np.isfinite(dp)))
    if not finite:
        nan = float("nan")
        return {"stable": False, "max_angle_deviation_deg": nan, "final_angle_error_deg": nan,
                "recovery_time_s": float("inf"), "ise_rad2_s": nan, "overshoot_deg": nan, "peak_dp_mpa": nan,
                "pressure_limit_hit": bool(np.any(np.asarray(P_unsat) > p_limit)), "min_friction_margin_n": nan}
    err = theta_ref - theta
    after = t >= t0 - 1e-12
    if not np.any(after):  # the horizon ends before t0: measure the whole run
        after = np.ones_like(t, dtype=bool)
    dev = np.abs(err)
    outside = np.nonzero(after & (dev > band))[0]
    if outside.size == 0:
        rec = 0.0
    elif outside[-1] == len(t) - 1:
        rec = float("inf")
    else:
        rec = float(t[outside[-1] + 1] - t0)
    dt = np.diff(t, prepend=t[0])
    tail = t >= t[0] + 0.8 * (t[-1] - t[0])
    settled = bool(np.max(dev[tail]) <= stable_band)
    if settled or np.count_nonzero(tail) < 3:
        stable = settled
    else:  # still away from θ_ref at the end: stable if it is a drift, not an oscillation
        tt, yy = t[tail], theta[tail]
        resid = yy - np.polyval(np.polyfit(tt - tt[0], yy, 1), tt - tt[0])
        stable = bool(np.ptp(resid) <= OSCILLATION_RAD)
    return {"stable": stable,
            "max_angle_deviation_deg": math.degrees(float(np.max(dev[after]))),
            "final_angle_error_deg": math.degrees(float(err[-1])),
            "recovery_time_s": rec,
            "ise_rad2_s": float(np.sum(err[after] ** 2 * dt[after])),
            "overshoot_deg": math.degrees(float(max(0.0, np.max(-err[after])))),
            "peak_dp_mpa": float(np.max(dp)) / 1e6,
            "pressure_limit_hit": bool(np.any(np.asarray(P_unsat) > p_limit)),
            "min_friction_margin_n": float(np.min(slip))}
