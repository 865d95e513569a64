"""What bounds the fidelity speedup: the same study with the lumped finger's ζ_f made (almost) free.

Experiment, not a model: the registry default of each headline scene is timed three ways in one process —
as it is, with the lumped finger's ζ_f(θ) replaced by a degree-24 Chebyshev series (fitted at the nominal
geometry, exact to rounding on its interval: ~4e-15 relative), and the full rung as it is. The series cuts
the default model's ode from ~1600 to ~300 CasADi instructions (the quadrature was ~80 % of it), so the
ratio full / series is close to the largest speedup any cheaper finger could buy. Measured: free-bending
3.5×, disturbance 5.3×, payload-hold 1.9× (a rest state: CVODES's per-output work and the run's fixed cost).

Why the series is not the default: it fixes the geometry (a, b, d, l0) at build time, while the plant takes
it in its parameter vector (the FMU exposes it; sweeps change it without rebuilding), and it is valid only on
its θ interval. Declared parameters: interval [-0.2, 2.2] rad, degree 24; the scenes and horizons of
``fidelity_study.CONFIGS["quick"]``. Self-check: the series equals the quadrature to 1e-12 relative on
2001 points, and each scene's outputs with it equal the default's to 1e-6 of their size. Writes
results/fidelity_bound.md. Run ``python benchmarks/fidelity_bound.py`` (about 30 s).
"""

from __future__ import annotations

import sys
from pathlib import Path
from unittest import mock

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log, write_text_atomic  # noqa: E402
from fidelity_study import CONFIGS, HEADLINE, _run  # noqa: E402

from hydrogrip.dynamics import static_model as sm  # noqa: E402
from hydrogrip.dynamics.plant import PlantParams  # noqa: E402

LO, HI, DEG = -0.2, 2.2, 24


def chebyshev_zeta_f(q):
    """ζ_f as a Chebyshev series in θ at the geometry ``q`` (numeric), and its relative error."""
    cheb = np.polynomial.chebyshev.Chebyshev.interpolate(lambda t: sm.zeta_f(np.asarray(t), q), DEG, domain=[LO, HI])
    tt = np.linspace(LO, HI, 2001)
    exact = sm.zeta_f(tt, q)
    err = float(np.max(np.abs(cheb(tt) - exact)) / np.max(np.abs(exact)))
    quadrature = sm.zeta_f

    def zeta(theta, g):
        if not isinstance(theta, (ca.SX, ca.MX)):
            return quadrature(theta, g)
        s = (2 * theta - (LO + HI)) / (HI - LO)
        b1 = b2 = 0
        for c in cheb.coef[:0:-1]:       # Clenshaw
            b1, b2 = 2 * s * b1 - b2 + c, b1
        return s * b1 - b2 + cheb.coef[0]
    return zeta, err


def main():
    cfg = CONFIGS["quick"]
    zeta, err = chebyshev_zeta_f(PlantParams().gripper)
    assert err < 1e-12, f"Chebyshev series off by {err:.3g}"
    rows = []
    for scene in HEADLINE:
        t_end = cfg["scenes"][scene]
        log(f"[fidelity-bound] {scene}")
        full = _run(scene, "full", t_end, cfg["repeats"])
        default = _run(scene, "default", t_end, cfg["repeats"])
        with mock.patch.object(sm, "zeta_f", zeta):
            free = _run(scene, "default", t_end, cfg["repeats"])
        dev = max(float(np.max(np.abs(free["out"][k] - default["out"][k])) / max(np.max(np.abs(default["out"][k])), 1e-300))
                  for k in default["out"])
        assert dev < 1e-6, f"{scene}: the series changed the outputs by {dev:.3g}"
        rows.append((scene, default["wall"], free["wall"], full["wall"], default["engine"], free["engine"], full["engine"], dev))
    L = ["# Fidelity bound: the default with an (almost) free finger", "",
         f"`python benchmarks/fidelity_bound.py`; ζ_f as a degree-{DEG} Chebyshev series on [{LO}, {HI}] rad "
         f"(relative error {err:.1e}); median of {cfg['repeats']} runs after a warm-up, same process.", "",
         "| scene | wall: default | default, series ζ_f | full | full / default | full / series | engine: full / default "
         "| full / series | outputs series vs default |", "|---|---|---|---|---|---|---|---|---|"]
    for sc, wd, wc, wf, ed, ec, ef, dev in rows:
        L.append(f"| {sc} | {wd:.4f} s | {wc:.4f} s | {wf:.4f} s | {wf / wd:.2f}× | **{wf / wc:.2f}×** | {ef / ed:.2f}× "
                 f"| {ef / ec:.2f}× | {dev:.1e} |")
    short = [r[0] for r in rows if r[3] / r[2] < 3.0]
    L += ["", f"With the finger's elastic term nearly free, full / default reaches 3× on "
          f"{', '.join(r[0] for r in rows if r[3] / r[2] >= 3.0) or 'no scene'}; below 3× stay: "
          f"{', '.join(short) or 'none'}. A rest state (payload-hold: a handful of CVODES steps, 2000 output "
          "samples) costs CVODES's per-output work and the fixed cost of a run, which the model's arithmetic "
          "hardly touches."]
    write_text_atomic(RESULTS / "fidelity_bound.md", "\n".join(L) + "\n")
    print("\n".join(L))


if __name__ == "__main__":
    main()
