"""Peaks, floors and the physical limits a run reached: one function for every scene (issue 12, item 7).

:func:`peaks_and_limits` reads a finished :class:`~hydrogrip.scenes.SceneResult` (open or closed loop)
and returns the three JSON blocks ``hydrogrip simulate --json`` prints::

    "peak": {"motor_voltage_v", "omega_rpm", "current_a", "dp_mpa", "winding_c"}
    "min":  {"p_high_abs_mpa", "p_low_abs_mpa", "reservoir_cm3"}
    "limits_hit": ["voltage", "current", "relief", "vacuum", "joint stop", "winding temperature"]

A key is present whenever the rung has the quantity (``winding_c`` only with ``thermal=two-node``,
``p_high_abs_mpa`` always, ``reservoir_cm3`` with a reservoir state). Peaks are of the magnitude
(|ω|, |i|, |u|; Δp and temperature signed). A limit is *hit* when, at any output time:

``voltage``
    the drive's demanded terminal voltage exceeds its supply, ``|motor.voltage_demand| > V_supply``
    (the current is then what the voltage allows, not what was commanded);
``current``
    the command exceeds the drive's current limit, ``|i_cmd| > i_max`` (it is clipped), or at the
    voltage-driven ``rl`` level the command's voltage is beyond what the current limiter allows
    (``motor.current_limit_excess > 0``);
``relief``
    ``Δp > p_crack`` with the relief valve in the model (``relief=valve``), or, without it, Δp above
    the default cracking pressure 4.0 MPa (the structure is then over-pressured, nothing guards it);
``vacuum``
    the oil law alone would put the high side below the vapour pressure (``p_high_unfloored <
    p_vap − p_atm``: the oil cavitates and the floor holds the pressure), or, at ``oil=incompressible``
    (no oil law, no floor), ``p_high_abs < p_vap``;
``joint stop``
    any finger's bend outside ``[θ_min, θ_max]``;
``winding temperature``
    ``motor.winding_temp > T_w_max`` (thermal level only).

The test is on the physical quantities, not on the smoothing: a smoothed law reaches its limit only
asymptotically, so "hit" means the unsmoothed demand crossed it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LIMITS", "DEFAULT_P_CRACK", "peaks_and_limits"]

#: the order in which limits are listed
LIMITS = ("voltage", "current", "relief", "vacuum", "joint stop", "winding temperature")
DEFAULT_P_CRACK = 4.0e6


def _has(res, name) -> bool:
    return name in [v.name for v in res.model_outputs]


def peaks_and_limits(sr) -> dict:
    """``{"peak": {...}, "min": {...}, "limits_hit": [...]}`` for a finished scene run (display units)."""
    model, res = sr.model, sr.result
    P = model.params
    fid = model.fidelity
    out = lambda k: np.asarray(res.output(k), dtype=float)  # noqa: E731
    peak, low, hit = {}, {}, set()
    # --- drive
    if _has(res, "motor.voltage"):
        peak["motor_voltage_v"] = float(np.max(np.abs(out("motor.voltage"))))
        if np.max(np.abs(out("motor.voltage_demand"))) > P.motor.V_supply:
            hit.add("voltage")
    peak["omega_rpm"] = float(np.max(np.abs(out("omega")))) * 60.0 / (2.0 * math.pi)
    peak["current_a"] = float(np.max(np.abs(out("motor.current"))))
    if _has(res, "motor.current_limit_excess"):   # rl: the command's voltage beyond the current limiter's
        if np.max(out("motor.current_limit_excess")) > 0:
            hit.add("current")
    elif model.actuator == "i_cmd":
        i_cmd = np.asarray(res.u[:, model.index("u", "i_cmd")], dtype=float)
        if np.max(np.abs(i_cmd)) > P.motor.i_max:
            hit.add("current")
    if _has(res, "motor.winding_temp"):
        Tw = out("motor.winding_temp")
        peak["winding_c"] = float(np.max(Tw)) - 273.15
        if np.max(Tw) > P.thermal.T_w_max:
            hit.add("winding temperature")
    # --- hydraulics
    dp = out("dp")
    peak["dp_mpa"] = float(np.max(dp)) / 1e6
    p_crack = P.relief.p_crack if getattr(fid, "relief", "none") == "valve" else DEFAULT_P_CRACK
    if np.max(dp) > p_crack:
        hit.add("relief")
    if _has(res, "p_high_abs"):
        p_abs = out("p_high_abs")
        low["p_high_abs_mpa"] = float(np.min(p_abs)) / 1e6
        low["p_low_abs_mpa"] = float(np.min(out("p_low_abs"))) / 1e6
        if _has(res, "p_high_unfloored"):
            if np.min(out("p_high_unfloored")) < P.oil.p_vap - P.oil.p_atm:
                hit.add("vacuum")
        elif np.min(p_abs) < P.oil.p_vap:
            hit.add("vacuum")
    if "reservoir.V" in [v.name for v in res.model_states]:
        low["reservoir_cm3"] = float(np.min(res.state("reservoir.V"))) * 1e6
    # --- fingers
    names = [v.name for v in res.model_outputs]
    angles = [k for k in names if k.startswith("finger") and k.endswith(".angle")] or ["theta"]
    fi = P.finger
    for k in angles:
        th = out(k)
        if np.max(th) > fi.theta_max or np.min(th) < fi.theta_min:
            hit.add("joint stop")
    return {"peak": peak, "min": low, "limits_hit": [k for k in LIMITS if k in hit]}
