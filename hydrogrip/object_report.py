"""The object's verdict, one function for every scene: ``"object": {"held", "dropped_at_s", "slip_mm",
"min_margin_slide_n", "min_margin_palm_n", ...}`` in the JSON of ``hydrogrip simulate``.

The drop event (object level ``body``) is defined physically: the ball has **passed the fingers** when
its centre is more than one radius below the lowest tip end (its top is then below every tip, no pad
can catch it again), or the run ends with the ball touching no pad while it falls below the tips.
``dropped_at_s`` is the time the last contact was lost before that (the moment the fingers let go).
``slip_mm`` is the largest accumulated slip distance over the pads (a state integrated with the run), split into
``gross_slip_mm`` (sliding) and ``presliding_mm`` (what the pad's bristle stored elastically, bounded by the
pre-sliding length ``ball.z_s``; it vanishes as z_s → 0, :func:`sliding_split`).

The margins are the two friction margins of the worst pad over the samples with contact [N] (null if the
ball never touched a pad):
``margin_slide = μ_s F_n + F_t`` (the ball sliding off the tips) and ``margin_palm = μ_s F_n − F_t``
(the ball pushed towards the palm), F_t the tangential force on the pad, positive towards the palm. They are taken
against the static coefficient μ_s (gripper.mu_f, the paper's 0.7), which governs a sticking contact; a sliding
one is governed by the kinetic ``ball.mu_k``, equal to μ_s by default (no kinetic value is published). At the
``weight-contact`` level they are the paper's μ_f F_v ± F_u in the tip frame; there the object cannot move,
so ``held`` is null (a verdict needs ``--component object=body``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["drop_event", "sliding_split", "object_report"]


def drop_event(t, below_tips, contacts, velocity, radius: float):
    """(dropped, dropped_at_s) from the ball's trajectory: ``below_tips`` [m] (centre below the lowest tip
    end), ``contacts`` (pads touching), ``velocity`` [m/s] (downward), ``radius`` [m]."""
    t, below, touch, v = (np.asarray(a, dtype=float) for a in (t, below_tips, contacts, velocity))
    passed = np.nonzero(below > radius)[0]
    if passed.size:
        k_event = int(passed[0])
    elif touch[-1] < 0.5 and v[-1] > 0 and below[-1] > 0:
        k_event = len(t) - 1
    else:
        return False, None
    touching = np.nonzero(touch[: k_event + 1] > 0.5)[0]
    if touching.size == 0:
        return True, float(t[0])
    k = int(touching[-1]) + 1
    return True, float(t[min(k, len(t) - 1)])


def sliding_split(slip, z) -> tuple[float, float]:
    """``(path, gross)`` [m] of one contact from its accumulated slip path ``slip`` and its bristle deflection ``z``
    over the samples: the relative motion of ball and pad in a sample splits into what the bristle stores
    (pre-sliding, |Δz|, elastic and bounded by the pre-sliding length) and the rest, gross sliding
    (LuGre: ż = v − σ0 |v| z / μ, so v − ż is the sliding part). Pre-sliding vanishes as ``ball.z_s`` → 0."""
    d_path = np.diff(np.asarray(slip, dtype=float))
    d_z = np.abs(np.diff(np.asarray(z, dtype=float)))
    path = float(np.max(slip) - slip[0]) if len(slip) else 0.0
    return path, float(np.sum(np.maximum(d_path - d_z, 0.0)))


def object_report(model, result) -> dict | None:
    """The ``object`` block of a scene's JSON (None without an object)."""
    level = model.fidelity.object
    if level == "none":
        return None
    names = model.output_names
    touching = np.ones(len(result.t), dtype=bool) if level != "body" else result.output("object.contacts") > 0.5

    def worst(name):
        v = result.output(name)[touching]
        return float(np.min(v)) if v.size else None
    out = {"level": level, "min_margin_slide_n": worst("margin_slide"), "min_margin_palm_n": worst("margin_palm")}
    if level != "body":
        out.update(held=None, dropped_at_s=None, slip_mm=None,
                   note="the weight-contact object cannot move: no drop or slip is simulated "
                        "(a verdict needs --component object=body)")
        return {k: out[k] for k in ("held", "dropped_at_s", "slip_mm", "min_margin_slide_n", "min_margin_palm_n",
                                    "level", "note")}
    r = float(model.params.ball.r)
    dropped, t_drop = drop_event(result.t, result.output("object.below_tips"), result.output("object.contacts"),
                                 result.output("object.velocity"), r)
    slip_states = [n for n in model.state_names if n.startswith("contact") and n.endswith(".slip")]
    slip, gross = 0.0, 0.0
    for n in slip_states:   # the worst contact: its path length, and the part of it not stored in the bristle
        s_n, g_n = sliding_split(result.state(n), result.state(n[: -len("slip")] + "z"))
        if s_n >= slip:
            slip, gross = s_n, g_n
    y = result.output("object.height")
    res = {"held": not dropped, "dropped_at_s": t_drop, "slip_mm": slip * 1e3,
           "gross_slip_mm": gross * 1e3, "presliding_mm": (slip - gross) * 1e3,
           "min_margin_slide_n": out["min_margin_slide_n"], "min_margin_palm_n": out["min_margin_palm_n"],
           "level": level, "height_final_mm": float(y[-1]) * 1e3, "height_change_mm": float(y[-1] - y[0]) * 1e3,
           "velocity_final_m_per_s": float(result.output("object.velocity")[-1])}
    if dropped:
        # after the drop nothing catches the ball: its later height and speed are free fall, not a result
        res.update(height_final_mm=None, height_change_mm=None, velocity_final_m_per_s=None,
                   note="after the drop the ball falls freely; its final height and speed are not reported")
    if "object.clearance" in names:   # the links short of the pads, while the object is in the hand
        held_part = result.t < t_drop if dropped else np.ones(len(result.t), dtype=bool)
        res["min_clearance_mm"] = float(np.min(result.output("object.clearance")[held_part])) * 1e3
    fn = [n for n in names if n.startswith("contact") and n.endswith(".F_n")]
    res["peak_normal_force_n"] = max(float(np.max(result.output(n))) for n in fn)
    return res
