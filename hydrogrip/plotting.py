"""Shared plotting helpers (matplotlib, headless ``Agg`` backend): display units at the edge.

:func:`plot_timeseries` draws one figure of a simulated trajectory: the bend angle θ [deg], the
pressures p_high, p_low and Δp [MPa], and the motor speed [rpm] with the motor current [A] on a second
axis; a fourth panel shows the friction margin [N] when the model has an object, and a panel of the
motor's winding and housing temperatures [°C] when the model has the thermal level (long-hold).
Extra series (a reference θ_ref, a pressure reference P_ref, a disturbance force F_d) go onto the panel
of their unit; two series that are the same line (θ_ref and θ_ref_raw without a prefilter) are drawn
once, with both names. Legends sit outside the axes, right of each panel, so that no legend covers a
curve (the friction-margin dip of the demo). Files are written atomically.
"""

from __future__ import annotations

import io
import math
import os

import numpy as np

from hydrogrip.dynamics import units
from hydrogrip.dynamics.simulate import write_atomic

__all__ = ["plot_timeseries", "figure_title"]

#: colours of extra series (distinct from the model's own lines, C0–C6)
_EXTRA_COLORS = ("0.35", "tab:olive", "tab:cyan", "navy", "darkgoldenrod", "darkmagenta", "black")

#: panel of each SI unit for extra series
_PANEL_OF_UNIT = {"rad": "theta", "Pa": "pressure", "rad/s": "speed", "A": "current", "N": "force"}


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _result_of(result):
    """Accept a SimResult or a SceneResult (which carries ``.result``, ``.extra`` and the model)."""
    if hasattr(result, "result") and hasattr(result, "scene"):
        obj = result.model.fidelity.object != "none" if getattr(result, "model", None) is not None else None
        return result.result, dict(getattr(result, "extra", {}) or {}), result.scene.name, obj
    return result, {}, None, None


def _extra_series(extra, t_default):
    """Normalise extras to ``(label, si_unit, t, values)``.

    Each entry of ``extra`` is ``name -> values`` (array over the result's time, unit guessed from
    the name: ``theta*`` rad, ``P*``/``dp*``/``p_*`` Pa, ``F*`` N, ``omega*`` rad/s, ``i*`` A) or
    ``name -> (values, unit)`` or ``name -> (t, values, unit)``.
    """
    out = []
    for name, v in (extra or {}).items():
        if isinstance(v, dict):
            t, y, u = v.get("t", t_default), v["values"], v.get("unit")
        elif isinstance(v, tuple) and len(v) == 3:
            t, y, u = v
        elif isinstance(v, tuple) and len(v) == 2:
            (y, u), t = v, t_default
        else:
            t, y, u = t_default, v, None
        y = np.asarray(y, dtype=float)
        t = np.asarray(t, dtype=float)
        if y.ndim != 1 or y.size != t.size:
            continue  # not a time series over this grid (e.g. a gain table): not for this figure
        u = u or _guess_unit(name)
        if u is None:
            continue
        out.append((name, u, t, y))
    return out


def _guess_unit(name: str):
    n = name.lower()
    if n.startswith("theta"):
        return "rad"
    if n.startswith(("p_", "dp", "p_ref")) or name.startswith("P"):
        return "Pa"
    if n.startswith("f_") or name.startswith("F"):
        return "N"
    if n.startswith("omega"):
        return "rad/s"
    if n.startswith(("i_", "current")):
        return "A"
    return None


def _merge_same(extras):
    """Extra series that draw one line (same unit, same time grid, values equal to 1e-12 of their range) are
    merged into one entry whose label names both (``theta_ref = theta_ref_raw``)."""
    out = []
    for name, u, t, y in extras:
        for k, (n2, u2, t2, y2) in enumerate(out):
            if u2 == u and t2.shape == t.shape and np.array_equal(t2, t):
                span = float(np.nanmax(np.abs(y2))) if y2.size else 0.0
                if np.allclose(y, y2, rtol=0.0, atol=1e-12 * max(span, 1e-300), equal_nan=True):
                    out[k] = (f"{n2} = {name}", u2, t2, y2)
                    break
        else:
            out.append((name, u, t, y))
    return out


def _legend_outside(ax, handles=None, labels=None):
    """The legend right of the axes (it never covers a curve)."""
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.09, 1.0), fontsize=8, borderaxespad=0.0)


def _temperatures(res, names):
    """``(label, values in °C)`` of the motor's winding and housing temperatures, when the model has them."""
    out = []
    states = [v.name for v in res.model_states]
    for label, candidates in (("winding T_w", ("motor.winding_temp", "motor.T_w")),
                              ("housing T_h", ("motor.housing_temp", "motor.T_h"))):
        for nme in candidates:
            if nme in names:
                out.append((label, np.asarray(res.output(nme)) - 273.15))
                break
            if nme in states:
                out.append((label, np.asarray(res.state(nme)) - 273.15))
                break
    return out


def plot_timeseries(result, path, extra=None, title=None, dpi: int = 120):
    """Write a time-series figure of a trajectory to ``path`` (PNG, PDF, SVG by extension).

    Parameters
    ----------
    result : SimResult or SceneResult
        The trajectory (SI). For a SceneResult its ``extra`` series are drawn too.
    path : str or Path
    extra : dict, optional
        More series: ``{"theta_ref": array}``, ``{"P_ref": (array, "Pa")}`` or
        ``{"F_d": (t, array, "N")}``; SI values, converted to the panel's display unit.
    title : str, optional

    Returns
    -------
    str
        The path written.
    """
    plt = _mpl()
    res, scene_extra, scene_name, has_object = _result_of(result)
    extras = _merge_same(_extra_series({**scene_extra, **(extra or {})}, res.t))
    t = res.t
    names = [v.name for v in res.model_outputs]
    if has_object is None:  # a bare SimResult: an object shows as a non-zero contact force
        has_object = "contact.F_x" in names and bool(np.any(res.output("contact.F_x") != 0.0))
    has_object = has_object or any(u == "N" for _, u, _, _ in extras)
    temps = _temperatures(res, names)
    nrows = 3 + bool(has_object) + bool(temps)
    fig, axes = plt.subplots(nrows, 1, figsize=(10.5, 2.2 * nrows + 0.6), sharex=True)
    ax_th, ax_p, ax_w = axes[0], axes[1], axes[2]

    deg = lambda v: units.from_si(np.asarray(v), "deg")  # noqa: E731
    mpa = lambda v: units.from_si(np.asarray(v), "MPa")  # noqa: E731
    rpm = lambda v: units.from_si(np.asarray(v), "rpm")  # noqa: E731

    # θ
    ax_th.plot(t, deg(res.output("theta")), color="C0", lw=1.6, label="θ (mean)")
    fingers = [n for n in (v.name for v in res.model_states) if n.startswith("finger") and n.endswith(".theta")]
    if len(fingers) > 1:
        for k, nme in enumerate(fingers):
            ax_th.plot(t, deg(res.state(nme)), lw=0.7, alpha=0.6, label=nme)
    if "theta_meas" in names and not np.allclose(res.output("theta_meas"), res.output("theta")):
        ax_th.plot(t, deg(res.output("theta_meas")), color="C0", lw=0.8, ls=":", label="θ measured")
    ax_th.set_ylabel("bend angle θ [deg]")

    # pressures
    ax_p.plot(t, mpa(res.output("p_high")), color="C3", lw=1.2, label="p_high (fingers)")
    ax_p.plot(t, mpa(res.output("p_low")), color="C2", lw=1.2, label="p_low (reservoir)")
    ax_p.plot(t, mpa(res.output("dp")), color="k", lw=1.6, label="Δp = p_high − p_low")
    ax_p.set_ylabel("pressure [MPa]")

    # motor speed and current
    ax_w.plot(t, rpm(res.output("omega")), color="C1", lw=1.4, label="motor speed")
    ax_w.set_ylabel("motor speed [rpm]", color="C1")
    ax_i = ax_w.twinx()
    ax_i.plot(t, res.output("motor.current"), color="C4", lw=1.2, label="motor current")
    ax_i.set_ylabel("motor current [A]", color="C4")

    ax_f = axes[3] if has_object else None
    ax_T = axes[-1] if temps else None
    if ax_T is not None:
        for (label, y), col in zip(temps, ("C3", "C1")):
            ax_T.plot(t, y, color=col, lw=1.4, label=label)
        ax_T.set_ylabel("motor temperature [°C]")
    if ax_f is not None and "slip_margin" in names:
        ax_f.plot(t, res.output("slip_margin"), color="C5", lw=1.4, label="friction margin μ_f F_v − |F_u|")
        ax_f.plot(t, res.output("contact.F_x"), color="C6", lw=1.0, label="contact force F_x")
        ax_f.axhline(0.0, color="0.5", lw=0.8, ls="--")
        ax_f.set_ylabel("force [N]")

    panels = {"theta": (ax_th, deg), "pressure": (ax_p, mpa), "speed": (ax_w, rpm),
              "current": (ax_i, lambda v: np.asarray(v)), "force": (ax_f, lambda v: np.asarray(v))}
    for k, (name, u, te, ye) in enumerate(extras):
        panel = _PANEL_OF_UNIT.get(u)
        if panel is None or panels[panel][0] is None:
            continue
        ax, conv = panels[panel]
        ax.plot(te, conv(ye), lw=1.2, ls="--", color=_EXTRA_COLORS[k % len(_EXTRA_COLORS)], label=name)

    for ax, span in ((ax_th, 1.0), (ax_p, 0.01), (ax_w, 1.0), (ax_i, 0.01), (ax_f, 0.1), (ax_T, 1.0)):
        if ax is not None:
            _min_span(ax, span)
    for ax in (ax_th, ax_p, ax_f, ax_T):
        if ax is not None:
            ax.grid(True, alpha=0.3)
            _legend_outside(ax)
    ax_w.grid(True, alpha=0.3)
    h1, l1 = ax_w.get_legend_handles_labels()
    h2, l2 = ax_i.get_legend_handles_labels()
    _legend_outside(ax_w, h1 + h2, l1 + l2)
    axes[-1].set_xlabel("time t [s]")
    heading = title or (f"hydrogrip: {scene_name}" if scene_name else "hydrogrip simulation")
    fig.suptitle(heading, fontsize=11)
    fig.tight_layout()
    path = os.fspath(path)
    fmt = os.path.splitext(path)[1].lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi)
    plt.close(fig)
    write_atomic(path, lambda f: f.write(buf.getvalue()), mode="wb")
    return path


def _min_span(ax, span: float):
    """No offset notation, and at least ``span`` (display units) of y range: a held signal shows as
    a flat line at its value, not as rounding noise blown up to the full axis."""
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")
    ys = [np.asarray(l.get_ydata(), dtype=float) for l in ax.get_lines() if len(l.get_ydata()) > 1]
    ys = [y[np.isfinite(y)] for y in ys if np.any(np.isfinite(y))]
    if not ys:
        return
    lo, hi = min(float(y.min()) for y in ys), max(float(y.max()) for y in ys)
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span, mid + span)


def figure_title(scene_name: str, fidelity: dict, metrics: dict | None = None, result=None) -> str:
    """A two-line title: scene and rung, then the final θ and Δp (from the SI metrics
    ``theta_final``/``dp_final``, else from the trajectory ``result``)."""
    rung = ", ".join(f"{k}={v}" for k, v in fidelity.items() if k in ("motor", "oil", "fingers", "object"))
    line2 = ""
    metrics = dict(metrics or {})
    if ("theta_final" not in metrics or "dp_final" not in metrics) and result is not None:
        fin = result.final()
        metrics.setdefault("theta_final", fin.get("theta"))
        metrics.setdefault("dp_final", fin.get("dp"))
    if metrics:
        th, dp = metrics.get("theta_final"), metrics.get("dp_final")
        if th is not None and dp is not None and math.isfinite(th) and math.isfinite(dp):
            line2 = f"\nfinal θ = {math.degrees(th):.2f} deg, Δp = {dp / 1e6:.4f} MPa"
    return f"{scene_name} ({rung}){line2}"
