"""Peaks, floors and the physical limits a run reached: one function for every scene (issue 12, item 7).

:func:`peaks_and_limits` reads a finished :class:`~hydrogrip.scenes.SceneResult` (open or closed loop)
and returns the three JSON blocks ``hydrogrip simulate --json`` prints::

    "peak": {"motor_voltage_v", "omega_rpm", "current_a", "dp_mpa", "winding_c"}
    "min":  {"p_high_abs_mpa", "p_low_abs_mpa", "reservoir_cm3"}
    "limits_hit": ["voltage", "current", "regeneration", "relief", "vacuum", "joint stop", "winding temperature"]
    "regeneration": {"energy_j", "peak_power_w"}
    "winding": {"source", "peak_c", "final_c", "steady_c", "limit_c", "time_to_limit_s"}

A key is present whenever the rung has the quantity (``p_high_abs_mpa`` always, ``reservoir_cm3`` with a
reservoir state; ``winding_c`` and the ``winding`` block always: from the model's thermal states with
``thermal=two-node``, otherwise estimated after the run, :func:`winding_estimate`). Peaks are of the magnitude
(|ω|, |i|, |u|; Δp and temperature signed). A limit is *hit* when, at any output time:

``voltage``
    the drive's demanded terminal voltage exceeds its supply, ``|motor.voltage_demand| > V_supply``
    (the current is then what the voltage allows, not what was commanded);
``current``
    the command exceeds the drive's current limit, ``|i_cmd| > i_max`` (it is clipped), or at the
    voltage-driven ``rl`` level the command's voltage is beyond what the current limiter allows
    (``motor.current_limit_excess > 0``);
``regeneration``
    the back-driven motor pushes power into the supply, ``u i < 0`` (a drive without a brake chopper
    on a supply that cannot sink current: its bus voltage rises), for more than :data:`REGEN_TOL_J` =
    1 mJ of energy ``∫ max(−u i, 0) dt`` (the exact integral of the linear interpolant of ``u i`` between
    output times, zero crossings included); ``regeneration.energy_j`` is that energy and
    ``regeneration.peak_power_w`` the largest power into the supply;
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
    the winding temperature passes ``thermal.T_w_max`` (125 °C): ``motor.winding_temp`` with the thermal
    level, otherwise the estimate of :func:`winding_estimate` — the same two-node network run on the
    run's current trace after the run, from ambient (the model's resistance then stays at its ambient
    value: at a current-controlled level the current does not depend on it). ``winding.steady_c`` is
    the temperature the final current would settle at if held, ``time_to_limit_s`` how long holding it
    would take to pass the limit (``None``: never; 0: already past).

The test is on the physical quantities, not on the smoothing: a smoothed law reaches its limit only
asymptotically, so "hit" means the unsmoothed demand crossed it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["LIMITS", "DEFAULT_P_CRACK", "peaks_and_limits", "REGEN_TOL_J", "negative_part_integral", "regeneration", "winding_trace", "winding_steady", "time_to_limit", "winding_estimate", "warnings_for"]

#: the order in which limits are listed
LIMITS = ("voltage", "current", "regeneration", "relief", "vacuum", "joint stop", "winding temperature")
DEFAULT_P_CRACK = 4.0e6
#: regenerated energy [J] below which no regeneration is reported (numerical zero-crossings of u·i)
REGEN_TOL_J = 1e-3


def negative_part_integral(t, f) -> float:
    """``∫ max(−f, 0) dt`` of the piecewise-linear interpolant of samples ``f`` at times ``t`` (exact, zero
    crossings inside an interval included) [unit of f × s]."""
    t, f = np.asarray(t, dtype=float), np.asarray(f, dtype=float)
    if t.size < 2:
        return 0.0
    h, a, b = np.diff(t), -f[:-1], -f[1:]
    both = (a >= 0) & (b >= 0)
    total = np.sum(0.5 * (a + b) * h * both)
    cross = (a * b < 0)
    pos = np.where(a > 0, a, b)                  # the positive end of a crossing interval
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(cross, pos / (np.abs(a) + np.abs(b)), 0.0)
    return float(total + np.sum(0.5 * pos * frac * h * cross))


def regeneration(t, power) -> dict:
    """``{"energy_j", "peak_power_w"}``: the energy the motor pushed into the supply (``∫ max(−u i, 0) dt``)
    and the largest such power, from the electrical input power ``u i`` [W] at times ``t`` [s]."""
    P = np.asarray(power, dtype=float)
    return {"energy_j": negative_part_integral(t, P), "peak_power_w": float(max(0.0, -float(np.min(P))))}


def _thermal_network(motor, thermal, i2):
    """``(A, b)`` of the two-node network ``dT/dt = A T + b`` at squared current ``i2`` [A²] with copper's
    ``R(T_w) = R (1 + α_cu (T_w − T_ref))`` (linear in T at constant current): T = (T_w, T_h) [K]."""
    R1, R2 = thermal.R_th_wh, thermal.R_th_ha
    Cw, Ch = thermal.tau_w / R1, thermal.tau_h / R2
    k = motor.R * i2
    A = np.array([[(k * motor.alpha_cu - 1.0 / R1) / Cw, 1.0 / (R1 * Cw)],
                  [1.0 / (R1 * Ch), -(1.0 / R1 + 1.0 / R2) / Ch]])
    b = np.array([k * (1.0 - motor.alpha_cu * motor.T_ref) / Cw, thermal.T_amb / (R2 * Ch)])
    return A, b


def winding_trace(t, current, motor, thermal) -> tuple[np.ndarray, np.ndarray]:
    """Winding and housing temperatures [K] of the two-node network of :mod:`~hydrogrip.dynamics.components.
    motor_thermal` driven by the current trace ``current`` [A] at times ``t`` [s], from ambient. Trapezoidal
    (Crank–Nicolson) steps on the trace's own grid with the step's mean i² (error ~ (Δt/τ)², τ ≥ 6 s for the
    default network against output steps of milliseconds)."""
    t, i2 = np.asarray(t, dtype=float), np.asarray(current, dtype=float) ** 2
    R1, R2 = thermal.R_th_wh, thermal.R_th_ha
    Cw, Ch = thermal.tau_w / R1, thermal.tau_h / R2
    a12, a21, a22 = 1.0 / (R1 * Cw), 1.0 / (R1 * Ch), -(1.0 / R1 + 1.0 / R2) / Ch
    b2 = thermal.T_amb / (R2 * Ch)
    kR, ka, kb = motor.R / Cw, motor.alpha_cu, 1.0 - motor.alpha_cu * motor.T_ref
    Tw, Th = np.empty(t.size), np.empty(t.size)
    w, hs = float(thermal.T_amb), float(thermal.T_amb)
    Tw[0], Th[0] = w, hs
    h_all, m_all = np.diff(t), 0.5 * (i2[:-1] + i2[1:])
    for k in range(t.size - 1):         # (I − h/2 A) T⁺ = (I + h/2 A) T + h b, solved in closed form (2 × 2)
        h, q = float(h_all[k]), kR * float(m_all[k])
        a11, b1 = q * ka - 1.0 / (R1 * Cw), q * kb
        r1 = w + 0.5 * h * (a11 * w + a12 * hs) + h * b1
        r2 = hs + 0.5 * h * (a21 * w + a22 * hs) + h * b2
        m11, m12, m21, m22 = 1.0 - 0.5 * h * a11, -0.5 * h * a12, -0.5 * h * a21, 1.0 - 0.5 * h * a22
        det = m11 * m22 - m12 * m21
        w, hs = (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det
        Tw[k + 1], Th[k + 1] = w, hs
    return Tw, Th


def winding_steady(i, motor, thermal) -> float:
    """Steady winding temperature [K] at a constant current ``i`` [A]: ``T_w = (T_amb + R i² R_th (1 − α T_ref)) /
    (1 − α R i² R_th)``, R_th = R_th_wh + R_th_ha; ``inf`` when the copper's rising resistance has no steady state."""
    g = motor.R * i * i * (thermal.R_th_wh + thermal.R_th_ha)
    den = 1.0 - motor.alpha_cu * g
    return float((thermal.T_amb + g * (1.0 - motor.alpha_cu * motor.T_ref)) / den) if den > 0 else math.inf


def time_to_limit(T0, i, motor, thermal, t_max: float = 1e6):
    """Time [s] from the state ``T0 = (T_w, T_h)`` [K] at constant current ``i`` [A] until the winding passes
    ``T_w_max`` (0 if already past; ``None`` if it never does within ``t_max``): the network's exact solution."""
    from scipy.optimize import brentq

    lim = thermal.T_w_max
    if T0[0] >= lim:
        return 0.0
    A, b = _thermal_network(motor, thermal, i * i)
    # T(s) = T* + Σ c_k v_k exp(λ_k s), T* = −A⁻¹ b: A has real distinct eigenvalues (its off-diagonal entries are
    # positive); one is positive when the copper's rising resistance runs away (T* is then not a steady state)
    lam, V = np.linalg.eig(A)
    lam, V = lam.real, V.real
    T_star = -np.linalg.solve(A, b)
    c = np.linalg.solve(V, np.asarray(T0, dtype=float) - T_star)
    gap = lambda s: float(T_star[0] + V[0] @ (c * np.exp(np.minimum(lam * s, 700.0)))) - lim  # noqa: E731
    grid = np.concatenate([[0.0], np.geomspace(1e-2, t_max, 241)])   # 30 points a decade: brackets the first pass
    vals = T_star[0] + (V[0] * c) @ np.exp(np.minimum(np.outer(lam, grid), 700.0)) - lim
    above = np.flatnonzero(vals >= 0)
    if above.size == 0:
        return None
    k = int(above[0])
    return float(brentq(gap, grid[k - 1], grid[k], xtol=1e-6, rtol=1e-10))


def winding_estimate(sr) -> dict | None:
    """The ``winding`` block [display units] of a finished scene run: from the model's thermal states with
    ``thermal=two-node``, else :func:`winding_trace` on the run's current; ``None`` without a motor current."""
    model, res = sr.model, sr.result
    P = model.params
    if not _has(res, "motor.current"):
        return None
    i = np.asarray(res.output("motor.current"), dtype=float)
    if _has(res, "motor.winding_temp"):
        Tw, Th = (np.asarray(res.output(k), dtype=float) for k in ("motor.winding_temp", "motor.housing_temp"))
        source = "model (thermal=two-node)"
    else:
        Tw, Th = winding_trace(res.t, i, P.motor, P.thermal)
        source = "estimate: two-node network on the run's current, after the run"
    k = int(np.argmax(Tw))
    steady = winding_steady(float(i[-1]), P.motor, P.thermal)
    return {"source": source, "peak_c": float(Tw[k]) - 273.15, "peak_at_s": float(res.t[k]),
            "final_c": float(Tw[-1]) - 273.15, "steady_c": steady - 273.15 if math.isfinite(steady) else None,
            "final_current_a": float(i[-1]), "limit_c": float(P.thermal.T_w_max) - 273.15,
            "time_to_limit_s": time_to_limit((float(Tw[-1]), float(Th[-1])), float(i[-1]), P.motor, P.thermal)}


def warnings_for(sr) -> list[str]:
    """The limits a user should hear about beside ``limits_hit``: power pushed into the supply, a winding past (or,
    at the final current, heading past) its limit."""
    out = []
    res = sr.result
    if _has(res, "motor.power_in"):
        r = regeneration(res.t, res.output("motor.power_in"))
        if r["energy_j"] > REGEN_TOL_J:
            out.append(f"the back-driven motor pushed {r['energy_j']:.3g} J into the supply (peak "
                       f"{r['peak_power_w']:.3g} W): a supply that cannot sink current needs a brake chopper or a "
                       "bus capacitor")
    w = winding_estimate(sr)
    if w is not None:
        if w["peak_c"] > w["limit_c"]:
            out.append(f"the winding passes its {w['limit_c']:g} degC limit: {w['peak_c']:.4g} degC at "
                       f"{w['peak_at_s']:.4g} s ({w['source']})")
        elif w["time_to_limit_s"] is not None:
            steady = "no steady state" if w["steady_c"] is None else f"steady state {w['steady_c']:.4g} degC"
            out.append(f"holding the final current {w['final_current_a']:.3g} A, the winding would pass its "
                       f"{w['limit_c']:g} degC limit after {w['time_to_limit_s']:.4g} s more ({steady}; "
                       f"{w['source']})")
    return out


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
    blocks = {}
    if _has(res, "motor.power_in"):
        blocks["regeneration"] = regeneration(res.t, out("motor.power_in"))
        if blocks["regeneration"]["energy_j"] > REGEN_TOL_J:
            hit.add("regeneration")
    wnd = winding_estimate(sr)
    if wnd is not None:
        blocks["winding"] = wnd
        peak["winding_c"] = wnd["peak_c"]
        if wnd["peak_c"] > wnd["limit_c"]:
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
    return {"peak": peak, "min": low, "limits_hit": [k for k in LIMITS if k in hit], **blocks}
