"""The paper's static-model figures, redrawn from :mod:`hydrogrip.dynamics.static_model`.

Three figures, each written as a PNG together with the CSV of the numbers drawn in it (CSV headers carry
units, e.g. ``theta [deg]``, ``P [MPa]``, ``m_max [kg]``):

* ``free_bending``: the free-bending pressure f(θ) (eq. (26)) for θ = 0…120°, for the
  ``paper`` and ``table1`` sets (and the chosen set when it is neither);
* ``max_payload``: the payload window [m_low, m_high] vs pump pressure P = 0…4 MPa at θ = 40, 50, 60,
  70°, with uniform w (paper Fig. 3) and FEM w (Fig. 8), with the paper's
  reported points;
* ``grasp_area``: the graspable area in the (θ, P) plane for m = 2, 6, 10, 20 kg, coloured by the grasp
  force F_v, with f(θ) dotted (Fig. 15).

Every file is written atomically: to a temporary file in the target directory, then ``os.replace``.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from hydrogrip.dynamics.simulate import write_atomic
from hydrogrip.dynamics.static_model import PARAMETER_SETS, StaticModel, resolve_params

__all__ = ["PAYLOAD_ANGLES_DEG", "GRASP_MASSES_KG", "PAPER_FEM_POINTS", "PAPER_UNIFORM_POINT", "MPA", "write_csv",
           "save_png", "free_bending_data", "fig_free_bending", "max_payload_data", "fig_max_payload",
           "grasp_area_data", "fig_grasp_area", "make_all"]

#: bend angles of the payload curves [deg]
PAYLOAD_ANGLES_DEG = (40.0, 50.0, 60.0, 70.0)
#: object masses of the graspable-area panels [kg]
GRASP_MASSES_KG = (2.0, 6.0, 10.0, 20.0)
#: the paper's reported points: FEM w, 2.0 MPa → 27 kg at 40°, 20 kg at 70° (Fig. 8)
PAPER_FEM_POINTS = ((40.0, 2.0, 27.0), (70.0, 2.0, 20.0))
#: the paper's uniform-w statement: "more than 20 kg when the pressure is 3.5 MPa" (40–70°)
PAPER_UNIFORM_POINT = (3.5, 20.0)

MPA = 1e6


# --------------------------------------------------------------------------------------------
# atomic writers
# --------------------------------------------------------------------------------------------
def _atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`hydrogrip.dynamics.simulate.write_atomic`)."""
    write_atomic(path, lambda fh: fh.write(data), mode="wb")
    return Path(path)


def write_csv(path: Path, header: list[str], rows) -> Path:
    """Write a CSV (header with units, then rows; NaN written as empty, ±inf as ``inf``) atomically."""
    buf = io.StringIO()
    wr = csv.writer(buf, lineterminator="\n")
    wr.writerow(header)
    for row in rows:
        wr.writerow([("" if math.isnan(v) else f"{v:.10g}") if isinstance(v, float) else v for v in row])
    return _atomic_write_bytes(path, buf.getvalue().encode())


def save_png(fig, path: Path, dpi: int = 130) -> Path:
    """Render a matplotlib figure to PNG and write it atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return _atomic_write_bytes(path, buf.getvalue())


def _pyplot():
    import matplotlib
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt
    return plt


def _label(params) -> str:
    return params if isinstance(params, str) and params in PARAMETER_SETS else str(params)


# --------------------------------------------------------------------------------------------
# (a) free-bending pressure f(θ)
# --------------------------------------------------------------------------------------------
def free_bending_data(sets, theta_deg=None) -> dict:
    """f(θ) [MPa] for each parameter set (f does not depend on w).

    Returns ``{"theta_deg": array, "f_mpa": {label: array}}``.
    """
    theta_deg = np.linspace(0.0, 120.0, 241) if theta_deg is None else np.asarray(theta_deg, float)
    out = {}
    for s in sets:
        out[_label(s)] = StaticModel(s, "fem").f(np.radians(theta_deg)) / MPA
    return {"theta_deg": theta_deg, "f_mpa": out}


def fig_free_bending(out_dir: Path, sets=("paper", "table1")) -> list[Path]:
    """Figure (a): f(θ), θ = 0…120°, one curve per parameter set. Returns the paths written."""
    plt = _pyplot()
    d = free_bending_data(sets)
    labels = list(d["f_mpa"])
    fig, ax = plt.subplots(figsize=(6.0, 4.2))
    styles = {"paper": dict(color="C0", lw=2.0), "table1": dict(color="C3", lw=2.0, ls="--")}
    desc = {"paper": "paper (a = 5 mm, b = 4 mm)", "table1": "table1 (a = 4 mm, b = 5 mm, as printed)"}
    for lab in labels:
        ax.plot(d["theta_deg"], d["f_mpa"][lab], label=desc.get(lab, lab), **styles.get(lab, {}))
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("bend angle θ [deg]")
    ax.set_ylabel("free-bending pressure f(θ) [MPa]")
    ax.set_title("Pressure to bend the fingers with no object, eq. (26)")
    ax.set_xlim(0, 120)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    out_dir = Path(out_dir)
    paths = [save_png(fig, out_dir / "free_bending.png")]
    plt.close(fig)
    header = ["theta [deg]"] + [f"f {lab} [MPa]" for lab in labels]
    rows = ([float(t)] + [float(d["f_mpa"][lab][i]) for lab in labels] for i, t in enumerate(d["theta_deg"]))
    paths.append(write_csv(out_dir / "free_bending.csv", header, rows))
    return paths


# --------------------------------------------------------------------------------------------
# (b) max payload vs pressure
# --------------------------------------------------------------------------------------------
def max_payload_data(params="paper", P_mpa=None, angles_deg=PAYLOAD_ANGLES_DEG) -> dict:
    """Payload window [kg] vs P [MPa] at the given angles, for uniform and FEM w.

    Returns ``{"P_mpa": array, "angles_deg": tuple, "uniform"|"fem": {"m_low": (nθ, nP), "m_max": ...}}``.
    """
    P_mpa = np.linspace(0.0, 4.0, 401) if P_mpa is None else np.asarray(P_mpa, float)
    out = {"P_mpa": P_mpa, "angles_deg": tuple(angles_deg)}
    for w in ("uniform", "fem"):
        lo, hi = StaticModel(params, w).payload_map(np.radians(angles_deg), P_mpa * MPA)
        out[w] = {"m_low": lo, "m_max": hi}
    return out


def fig_max_payload(out_dir: Path, params="paper") -> list[Path]:
    """Figure (b): maximum payload (and the lower end of the window) vs P; uniform w and FEM w panels."""
    plt = _pyplot()
    d = max_payload_data(params)
    P = d["P_mpa"]
    fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.6), sharey=True)
    titles = {"uniform": "uniform w = (0.2, …, 0.2)  [paper Fig. 3]",
              "fem": "FEM w = (−0.2, 0, 0.1, 0.3, 0.8)  [paper Fig. 8]"}
    for ax, w in zip(axes, ("uniform", "fem")):
        for i, th in enumerate(d["angles_deg"]):
            ax.plot(P, d[w]["m_max"][i], color=f"C{i}", lw=2.0, label=f"θ = {th:g}°: m_max")
            ax.plot(P, d[w]["m_low"][i], color=f"C{i}", lw=1.0, ls=":")
        ax.plot([], [], color="0.3", lw=1.0, ls=":", label="m_low (lower end of the window)")
        if w == "fem":
            for k, (th, p, m) in enumerate(PAPER_FEM_POINTS):
                ax.plot(p, m, "k*", ms=13, mfc="gold", zorder=5,
                        label="paper: 27 kg @ 40°, 20 kg @ 70° (2.0 MPa)" if k == 0 else None)
                ax.annotate(f"paper {m:g} kg @ {th:g}°", (p, m), xytext=(8, -4 if k else 6),
                            textcoords="offset points", fontsize=8)
        else:
            p, m = PAPER_UNIFORM_POINT
            ax.plot(p, m, "k^", ms=10, mfc="gold", zorder=5, label="paper: > 20 kg at 3.5 MPa (40–70°)")
            ax.axhline(m, color="0.5", lw=0.8, ls="--")
        ax.set_title(titles[w], fontsize=9.5)
        ax.set_xlabel("pump pressure P [MPa]")
        ax.set_xlim(0, 4)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axes[0].set_ylabel("payload m [kg]")
    axes[0].set_ylim(0, None)
    fig.suptitle(f"Maximum payload without slip, parameter set '{_label(params)}' "
                 "(dotted: m_low; a lighter object breaks F_u ≤ μ_f F_v)", fontsize=10)
    out_dir = Path(out_dir)
    paths = [save_png(fig, out_dir / "max_payload.png")]
    plt.close(fig)
    header = ["w", "theta [deg]", "P [MPa]", "m_low [kg]", "m_max [kg]"]
    rows = ([w, float(th), float(p), float(d[w]["m_low"][i, j]), float(d[w]["m_max"][i, j])]
            for w in ("uniform", "fem") for i, th in enumerate(d["angles_deg"]) for j, p in enumerate(P))
    paths.append(write_csv(out_dir / "max_payload.csv", header, rows))
    return paths


# --------------------------------------------------------------------------------------------
# (c) graspable area in the (θ, P) plane
# --------------------------------------------------------------------------------------------
def grasp_area_data(params="paper", w="fem", masses_kg=GRASP_MASSES_KG, theta_deg=None,
                    P_max_mpa=4.0) -> dict:
    """The grasp window [P_low, P_high] [MPa] vs θ for each mass, and F_v [N] at its ends.

    The window is clipped to the drawn range P ≤ ``P_max_mpa``. F_x, hence F_v, is affine in P at fixed
    (θ, m), so F_v at the two (clipped) ends determines F_v inside the window.
    """
    theta_deg = np.linspace(0.5, 120.0, 240) if theta_deg is None else np.asarray(theta_deg, float)
    model = StaticModel(params, w)
    th = np.radians(theta_deg)
    out = {"theta_deg": theta_deg, "f_mpa": model.f(th) / MPA, "P_max_mpa": P_max_mpa, "masses": {}}
    for m in masses_kg:
        lo, hi = model.grasp_window(m, th)
        lo_c = np.where(lo <= P_max_mpa * MPA, lo, np.nan)
        hi_c = np.where(np.isnan(lo_c), np.nan, np.minimum(hi, P_max_mpa * MPA))
        Fv = lambda P: model.normal_force(th, m, model.contact_force(th, m, P))  # noqa: E731
        out["masses"][float(m)] = {"P_low": lo_c / MPA, "P_high": hi_c / MPA,
                                   "P_high_unclipped": hi / MPA, "Fv_low": Fv(lo_c), "Fv_high": Fv(hi_c)}
    return out


def fig_grasp_area(out_dir: Path, params="paper", w="fem") -> list[Path]:
    """Figure (c): graspable area for m = 2, 6, 10, 20 kg coloured by F_v, with f(θ) dotted."""
    plt = _pyplot()
    from matplotlib.colors import Normalize
    d = grasp_area_data(params, w)
    th = d["theta_deg"]
    ns = 80
    s = np.linspace(0.0, 1.0, ns)[:, None]
    vmax = max(np.nanmax(v["Fv_high"]) for v in d["masses"].values())
    vmax = max(vmax, max(np.nanmax(v["Fv_low"]) for v in d["masses"].values()))
    norm = Normalize(0.0, vmax)
    fig, axes = plt.subplots(2, 2, figsize=(10.5, 8.0), sharex=True, sharey=True)
    mesh = None
    for ax, (m, v) in zip(axes.ravel(), d["masses"].items()):
        ok = ~np.isnan(v["P_low"])
        lo = np.where(ok, v["P_low"], 0.0)
        hi = np.where(ok, v["P_high"], 0.0)
        X = np.broadcast_to(th, (ns, th.size))
        Y = lo + s * (hi - lo)
        Fv = v["Fv_low"] + s * (v["Fv_high"] - v["Fv_low"])          # F_v is affine in P
        C = 0.25 * (Fv[:-1, :-1] + Fv[1:, :-1] + Fv[:-1, 1:] + Fv[1:, 1:])
        cell_ok = np.broadcast_to(ok[:-1] & ok[1:], C.shape)
        mesh = ax.pcolormesh(X, Y, np.ma.array(C, mask=~cell_ok), cmap="viridis", norm=norm,
                             shading="flat", edgecolors="none", antialiased=False, rasterized=True)
        ax.plot(th, v["P_low"], color="k", lw=0.8)
        ax.plot(th, np.where(v["P_high_unclipped"] <= d["P_max_mpa"], v["P_high"], np.nan), color="k", lw=0.8)
        ax.plot(th, d["f_mpa"], "k:", lw=1.5, label="f(θ), no object")
        ax.set_title(f"m = {m:g} kg", fontsize=10)
        ax.set_xlim(0, 120)
        ax.set_ylim(0, d["P_max_mpa"])
        ax.grid(alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("bend angle θ [deg]")
    for ax in axes[:, 0]:
        ax.set_ylabel("pump pressure P [MPa]")
    cb = fig.colorbar(mesh, ax=axes.ravel().tolist(), shrink=0.85)
    cb.set_label("grasp force F_v per fingertip [N]")
    fig.suptitle(f"Graspable area (coloured: held without slip), set '{_label(params)}', {w} w",
                 fontsize=11)
    out_dir = Path(out_dir)
    paths = [save_png(fig, out_dir / "grasp_area.png")]
    plt.close(fig)
    header = ["m [kg]", "theta [deg]", "P_low [MPa]", "P_high [MPa]", "P_high unclipped [MPa]",
              "F_v at P_low [N]", "F_v at P_high [N]", "f [MPa]"]
    rows = ([m, float(t), float(v["P_low"][i]), float(v["P_high"][i]), float(v["P_high_unclipped"][i]),
             float(v["Fv_low"][i]), float(v["Fv_high"][i]), float(d["f_mpa"][i])]
            for m, v in d["masses"].items() for i, t in enumerate(th))
    paths.append(write_csv(out_dir / "grasp_area.csv", header, rows))
    return paths


# --------------------------------------------------------------------------------------------
def make_all(out_dir, params="paper", w="fem", stage=None) -> list[Path]:
    """Write all three figures (PNG + CSV) to ``out_dir`` (created if needed); returns the paths.

    ``stage(label)``, if given, is called before each figure (``hydrogrip figures`` passes its progress bar's)."""
    resolve_params(params)  # fail on a bad set before writing anything
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sets = ["paper", "table1"]
    if not (isinstance(params, str) and params in sets):
        sets.append(params)
    stage = stage or (lambda label: None)
    stage("free_bending (1/3)")
    paths = list(fig_free_bending(out_dir, sets))
    stage("max_payload (2/3)")
    paths += fig_max_payload(out_dir, params)
    stage("grasp_area (3/3)")
    paths += fig_grasp_area(out_dir, params, w)
    return paths
