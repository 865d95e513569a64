"""Closed-loop response metrics, one definition for the scenes, the gain sweeps and the tuner (SI in,
named units out).

**One settling/recovery definition** (:func:`time_to_band`): the time from ``t0`` after which a signal
stays within ``tol`` of a target to the end of the run; 0 if it never leaves the band, inf if it is
outside at the last sample. The closed-loop recovery time (band 0.5° about θ_ref), the step's settling
time (2 % of the step about θ_ref) and the open-loop scenes' settling time (2 % of the change about the
final value, :func:`hydrogrip.scenes.settling_time`) are all this function.

All metrics are measured from ``t0`` (the disturbance start or the reference step; the whole run when the
horizon ends before it) on the sample grid:

* ``max_angle_deviation_deg`` — max |θ − θ_ref|;
* ``final_angle_error_deg`` — θ_ref − θ at the end (signed);
* ``recovery_time_s`` — :func:`time_to_band` of θ about θ_ref with ``band`` (0.5° default);
  ``recovery_time_fine_s`` the same with ``fine_band`` (0.2°);
* ``ise_rad2_s`` — ∫ (θ − θ_ref)² dt (rectangle rule on the samples);
* ``overshoot_deg`` — max (θ − θ_ref), ≥ 0 (the excursion past the reference, on the closing side);
* ``peak_dp_mpa``, ``pressure_limit_hit`` (the angle loop asked for more than the limit),
  ``min_friction_margin_n``, ``peak_current_a``, ``peak_voltage_v`` (drive voltage R i + K_e ω, when given);
* ``settled`` — the run stayed finite and, over the last 10 % of the horizon, θ swings ≤ 0.1°
  peak-to-peak about a straight-line fit of the last 20 %, or less than half of what it swung in the 10 %
  before (a dying transient), near θ_ref or drifting (a horizon that ends during a push is not called
  unstable; a limit cycle — even one inside 1° of θ_ref — or a growing oscillation is);
* ``held`` — the friction margin stayed ≥ 0 at every sample (no fingertip slipped) and, for the ball as a
  body (``slip_distance`` given), it slid at most ``slip_limit`` (:data:`SLIP_LIMIT_M`, 0.5 mm) along the
  pads and did not drop (``dropped_at``);
* ``within_limits`` — Δp ≤ p_limit, |i| ≤ i_limit and |V| ≤ v_supply at every sample (limits given), each
  with :data:`LIMIT_SLACK`;
* ``stable`` — the verdict: ``settled`` **and** ``held`` **and** ``within_limits``; ``verdict`` is ``"ok"``
  or names each cause — ``limit cycle`` / ``unstable`` (not settled), ``slip``, ``drop``, ``limit`` — with
  the number, its bound and the time; ``verdict_causes`` lists the causes and ``verdict_tolerances`` the
  bounds the verdict used (display units in the keys).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["BAND_RAD", "FINE_BAND_RAD", "STABLE_BAND_RAD", "OSCILLATION_RAD", "LIMIT_SLACK", "SLIP_LIMIT_M",
           "MARGIN_MIN_N", "CAUSES", "verdict_tolerances", "time_to_band", "response_metrics"]

BAND_RAD = math.radians(0.5)
FINE_BAND_RAD = math.radians(0.2)
STABLE_BAND_RAD = math.radians(1.0)
OSCILLATION_RAD = math.radians(0.1)
#: relative slack on the limits: the controller caps the current from the speed measured at the sample's
#: start, and the speed rises within the 1 ms sample (measured: 24.08 V for a 24 V cap on the 30° → 60°
#: step, 0.3 %); the drive's own voltage limit is not in the plant yet
LIMIT_SLACK = 1e-2
#: the ball as a body may slide this far along the pads [m] and still be "held" (issue 26's "no gross sliding":
#: slip_mm ≤ 0.5 mm, five times the bristles' pre-sliding length ball.z_s = 0.1 mm; the 20 N push slides it 0.11 mm)
SLIP_LIMIT_M = 0.5e-3
#: the friction margin a held object keeps at every sample [N]
MARGIN_MIN_N = 0.0
#: the verdict's causes, in the order they are reported
CAUSES = ("non-finite", "unstable", "limit cycle", "slip", "drop", "limit")


def verdict_tolerances(slip_limit: float = SLIP_LIMIT_M) -> dict:
    """The bounds the closed-loop verdict reads (display units in the keys)."""
    return {"oscillation_deg_peak_to_peak": math.degrees(OSCILLATION_RAD), "friction_margin_min_n": MARGIN_MIN_N,
            "slip_max_mm": slip_limit * 1e3, "limit_slack": LIMIT_SLACK}


def time_to_band(t, y, target, tol: float, t0: float = 0.0) -> float:
    """Time [s] from ``t0`` after which ``|y − target| ≤ tol`` holds to the end of the samples.

    0 if ``y`` never leaves the band after ``t0``; inf if it is outside at the last sample. ``target``
    may be a number or an array over ``t``. The one settling/recovery definition of the package.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    after = t >= t0 - 1e-12
    if not np.any(after):
        after = np.ones_like(t, dtype=bool)
    dev = np.abs(y - np.broadcast_to(np.asarray(target, dtype=float), y.shape))
    outside = np.nonzero(after & ~(dev <= tol))[0]
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return float("inf")
    return float(t[outside[-1] + 1] - t0)


def response_metrics(t, theta, theta_ref, dp, P_unsat, slip, t0: float, p_limit: float,
                     band: float = BAND_RAD, stable_band: float = STABLE_BAND_RAD, current=None, voltage=None,
                     i_limit: float | None = None, v_supply: float | None = None,
                     fine_band: float = FINE_BAND_RAD, slip_distance: float | None = None,
                     dropped_at: float | None = None, slip_limit: float = SLIP_LIMIT_M) -> dict:
    """Metrics of one closed-loop run (arrays over the sample grid ``t`` [s]; angles rad, pressures Pa,
    current A, voltage V) and its verdict.

    ``slip_distance`` [m]: how far the object (the ball as a body) slid along the pads over the run (None:
    the object cannot move); ``dropped_at`` [s]: the time it left the fingers (None: not dropped)."""
    t, theta, theta_ref = (np.asarray(a, dtype=float) for a in (t, theta, theta_ref))
    dp, slip = np.asarray(dp, dtype=float), np.asarray(slip, dtype=float)
    finite = bool(np.all(np.isfinite(theta)) and np.all(np.isfinite(dp)))
    if not finite:
        nan = float("nan")
        k = int(np.argmax(~(np.isfinite(theta) & np.isfinite(dp))))
        return {"stable": False, "settled": False, "held": False, "within_limits": False,
                "verdict": f"non-finite: response at t = {t[k]:.4g} s", "verdict_causes": ["non-finite"],
                "verdict_tolerances": verdict_tolerances(slip_limit),
                "max_angle_deviation_deg": nan, "final_angle_error_deg": nan,
                "recovery_time_s": float("inf"), "recovery_time_fine_s": float("inf"), "ise_rad2_s": nan,
                "overshoot_deg": nan, "peak_dp_mpa": nan,
                "pressure_limit_hit": bool(np.any(np.asarray(P_unsat) > p_limit)), "min_friction_margin_n": nan}
    err = theta_ref - theta
    after = t >= t0 - 1e-12
    if not np.any(after):  # the horizon ends before t0: measure the whole run
        after = np.ones_like(t, dtype=bool)
    dev = np.abs(err)
    dt = np.diff(t, prepend=t[0])
    tail = t >= t[0] + 0.8 * (t[-1] - t[0])
    # settled: no oscillation over the last 20 % (θ within 0.1° peak-to-peak of a straight-line fit), whether
    # within stable_band of θ_ref or drifting (a horizon that ends during a push); a limit cycle inside the
    # band is not settled
    osc, first, settled = 0.0, 0.0, True
    if np.count_nonzero(tail) >= 6:
        tt, yy = t[tail], theta[tail]
        resid = yy - np.polyval(np.polyfit(tt - tt[0], yy, 1), tt - tt[0])
        h = len(resid) // 2
        first, osc = float(np.ptp(resid[:h])), float(np.ptp(resid[h:]))
        # sustained (a limit cycle) or growing: the second half of the tail swings as much as the first;
        # a transient that dies out (a release just before the tail) does not
        settled = bool(osc <= OSCILLATION_RAD or osc < 0.5 * first)
    reasons, causes = [], []

    def fail(cause, text):
        reasons.append(f"{cause}: {text}")
        if cause not in causes:
            causes.append(cause)
    if not settled:
        growing = bool(osc > 1.5 * first) if np.count_nonzero(tail) >= 6 else False
        fail("unstable" if growing else "limit cycle",
             f"θ oscillates {math.degrees(osc):.3g} deg peak-to-peak over the last 10 % of the run (bound "
             f"{math.degrees(OSCILLATION_RAD):.3g} deg), {'growing' if growing else 'not dying out'}: "
             f"{osc / first if first > 0 else float('inf'):.2g} × the swing of the 10 % before (dying out: < 0.5) "
             f"(|θ − θ_ref| up to {math.degrees(float(np.max(dev[tail]))):.3g} deg)")
    k_slip = int(np.argmin(slip))
    held = bool(slip[k_slip] >= MARGIN_MIN_N)
    if not held:
        fail("slip", f"friction margin {slip[k_slip]:.3g} N at t = {t[k_slip]:.4g} s (bound ≥ {MARGIN_MIN_N:g} N)")
    if slip_distance is not None and not float(slip_distance) <= slip_limit:
        held = False
        fail("slip", f"the object slid {float(slip_distance) * 1e3:.3g} mm along the pads (bound "
                     f"{slip_limit * 1e3:.3g} mm)")
    if dropped_at is not None:
        held = False
        fail("drop", f"the object left the fingers at t = {float(dropped_at):.4g} s")
    within = True
    k = int(np.argmax(dp))
    if dp[k] > p_limit * (1 + LIMIT_SLACK):
        within = False
        fail("limit", f"pressure {dp[k] / 1e6:.4g} MPa above the {p_limit / 1e6:.4g} MPa limit at t = {t[k]:.4g} s")
    out = {}
    # the drive's limits: the peak of |signal| against its bound (None: not checked)
    for sig, bound, key, name, unit, what in ((current, i_limit, "peak_current_a", "current", "A", "limit"),
                                              (voltage, v_supply, "peak_voltage_v", "drive voltage", "V", "supply")):
        if sig is None:
            continue
        mag = np.abs(np.asarray(sig, dtype=float))
        k = int(np.argmax(mag))
        out[key] = float(mag[k])
        if bound is not None and mag[k] > bound * (1 + LIMIT_SLACK):
            within = False
            fail("limit", f"{name} {mag[k]:.4g} {unit} above the {bound:g} {unit} {what} at t = {t[k]:.4g} s")
    res = {"stable": bool(settled and held and within), "settled": settled, "held": held, "within_limits": within,
           "verdict": "; ".join(reasons) if reasons else "ok", "verdict_causes": causes,
           "verdict_tolerances": verdict_tolerances(slip_limit),
           "max_angle_deviation_deg": math.degrees(float(np.max(dev[after]))),
           "final_angle_error_deg": math.degrees(float(err[-1])),
           "recovery_time_s": time_to_band(t, theta, theta_ref, band, t0),
           "recovery_time_fine_s": time_to_band(t, theta, theta_ref, fine_band, t0),
           "ise_rad2_s": float(np.sum(err[after] ** 2 * dt[after])),
           "overshoot_deg": math.degrees(float(max(0.0, np.max(-err[after])))),
           "peak_dp_mpa": float(np.max(dp)) / 1e6,
           "pressure_limit_hit": bool(np.any(np.asarray(P_unsat) > p_limit)),
           "min_friction_margin_n": float(np.min(slip)),
           "oscillation_deg_peak_to_peak": math.degrees(osc)}
    if slip_distance is not None:
        res["slip_mm"] = float(slip_distance) * 1e3
    res.update(out)
    return res
