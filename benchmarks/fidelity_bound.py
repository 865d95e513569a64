"""What bounds the fidelity speedup: every scene's registry default with its finger's ζ_f made (almost) free.

Experiment, not a model: each scene of the fidelity study is timed four ways in one process, in rounds — its
registry default as it is; the default with ζ_f(θ) replaced by a degree-24 Chebyshev series (fitted at the
nominal geometry, exact to rounding on its interval: ~4e-15 relative); the full rung as it is; and the full
rung with the same series. ``full / series`` is close to the largest speedup any cheaper finger law could buy
the default; ``both with the series`` is the ratio when the full model gets the same numerics, which is the
fair one (the series is a way to evaluate the same physics, not a lower level of it).

Measured (quiet, 2026-12-18 00:25, after ζ_f moved to the annulus rule, 2 × 16 nodes): full / series 2.0–2.8×
over the six scenes (reaching 3× on none), and with the series on both sides 1.5–2.5×. Before the annulus rule
(8 × 24 product rule, 104 nodes) the same experiment gave full / series 2.2–6.3× and both-sides 1.3–2.6×: the
quadrature was most of the full model's cost, so a cheaper rung looked cheaper than its physics made it.

Why the series is not the default: it fixes the geometry (a, b, d, l0) at build time, while the plant takes
it in its parameter vector (the FMU exposes it; sweeps change it without rebuilding), and it is valid only on
its θ interval. Declared parameters: interval [-0.2, 2.2] rad, degree 24; the scenes and horizons of
``fidelity_study.CONFIGS["quick"]``. Self-check: the series equals the quadrature to 1e-12 relative on
2001 points, and each scene's outputs with it equal the default's to 1e-6 of their size. Writes
results/fidelity_bound.md. Run ``python benchmarks/fidelity_bound.py [--scenes a,b] [--repeats N]``
(``--help``; about 30 s).
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path
from unittest import mock

import casadi as ca
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log, write_text_atomic  # noqa: E402
from fidelity_study import CONFIGS, _prepare, _time_once  # noqa: E402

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


def _prepared(scene, rung, t_end, zeta=None):
    """The fidelity study's prepared rung (built and run once), built with ``zeta`` as ζ_f when given."""
    if zeta is None:
        return _prepare(scene, rung, t_end)
    with mock.patch.object(sm, "zeta_f", zeta):
        return _prepare(scene, rung, t_end)


def main(argv=None) -> int:
    import argparse

    cfg = CONFIGS["quick"]
    ap = argparse.ArgumentParser(description="What bounds the fidelity speedup: every scene's registry default timed "
                                             "as it is, with a Chebyshev-series ζ_f (an almost free finger), and the "
                                             "full rung; writes results/fidelity_bound.md.")
    ap.add_argument("--scenes", default=",".join(cfg["scenes"]),
                    help=f"comma-separated scenes (default: {','.join(cfg['scenes'])})")
    ap.add_argument("--repeats", type=int, default=cfg["repeats"], help="timed rounds (default %(default)s, at least 1)")
    a = ap.parse_args(argv)
    names = [n for n in a.scenes.split(",") if n]
    if a.repeats < 1 or any(n not in cfg["scenes"] for n in names):
        print(f"fidelity_bound: --scenes must name scenes of the quick study ({', '.join(cfg['scenes'])}) and "
              f"--repeats must be >= 1; got {a.scenes!r}, {a.repeats}", file=sys.stderr)
        return 2
    zeta, err = chebyshev_zeta_f(PlantParams().gripper)
    assert err < 1e-12, f"Chebyshev series off by {err:.3g}"
    rows = []
    for scene in names:
        t_end = cfg["scenes"][scene]
        log(f"[fidelity-bound] {scene}")
        runs = dict(full=_prepared(scene, "full", t_end), default=_prepared(scene, "default", t_end),
                    series=_prepared(scene, "default", t_end, zeta), full_series=_prepared(scene, "full", t_end, zeta))
        for _ in range(a.repeats):       # in rounds, as the fidelity study: a change of load falls on all three
            for r in runs.values():
                _time_once(r)
        for r in runs.values():
            r["wall"], r["engine"] = statistics.median(r["walls"]), statistics.median(r["engines"])
        full, default, free, fair = runs["full"], runs["default"], runs["series"], runs["full_series"]
        dev = max(float(np.max(np.abs(free["out"][k] - default["out"][k])) / max(np.max(np.abs(default["out"][k])), 1e-300))
                  for k in default["out"])
        assert dev < 1e-6, f"{scene}: the series changed the outputs by {dev:.3g}"
        ins = "/".join(str(runs[k]["_run"][1].derived.ode_hoisted[1].n_instructions())
                       for k in ("default", "series", "full", "full_series"))
        rows.append((scene, default["wall"], free["wall"], full["wall"], default["engine"], free["engine"], full["engine"], dev,
                     ins, fair["wall"]))
    L = ["# Fidelity bound: the default with an (almost) free finger", "",
         f"`python benchmarks/fidelity_bound.py`; ζ_f as a degree-{DEG} Chebyshev series on [{LO}, {HI}] rad "
         f"(relative error {err:.1e}); median of {a.repeats} rounds (full, default, series once each) after a warm-up, "
         "same process; wall = `scenes.run`, engine = the integrator's set-up + solve.", "",
         "| scene | wall: default | default, series ζ_f | full | full / default | full / series | engine: full / default "
         "| full / series | outputs series vs default | full, series ζ_f | both with the series: full / default | "
         "RHS instructions: default / series / full / full with series |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sc, wd, wc, wf, ed, ec, ef, dev, ins, wfs in rows:
        L.append(f"| {sc} | {wd:.4f} s | {wc:.4f} s | {wf:.4f} s | {wf / wd:.2f}× | **{wf / wc:.2f}×** | {ef / ed:.2f}× "
                 f"| {ef / ec:.2f}× | {dev:.1e} | {wfs:.4f} s | {wfs / wc:.2f}× | {ins} |")
    short = [r[0] for r in rows if r[3] / r[2] < 3.0]
    L += ["", f"With the finger's elastic term nearly free, full / default reaches 3× on "
          f"{', '.join(r[0] for r in rows if r[3] / r[2] >= 3.0) or 'no scene'}; below 3× stay: "
          f"{', '.join(short) or 'none'}. The series is numerics, not a level of physics: given to both sides, "
          f"full / default is {min(r[9] / r[2] for r in rows):.2f}–{max(r[9] / r[2] for r in rows):.2f}× (the column "
          "'both with the series')."]
    write_text_atomic(RESULTS / "fidelity_bound.md", "\n".join(L) + "\n")
    print("\n".join(L))
    return 0


if __name__ == "__main__":
    sys.exit(main())
