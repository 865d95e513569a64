"""PI tuning from the exact linearisation, then a gain sweep of the nonlinear closed loop around the result.

1. ``run_tune``: robust PI gains of the pressure and angle loops at (60°, 2 kg) — phase margin ≥ 60°,
   gain margin ≥ 10 dB, fastest crossover — with Bode, Nyquist and step figures (``--small``: the
   nominal plant only instead of the robustness set).
2. ``sweep``: the (K_P, K_I) grid around the tuned pair on the nonlinear ``disturbance`` scene through the
   batch engine (local processes), and a heat map of the ISE (``--small``: a 2 × 2 grid, 1.5 s).

    python examples/pi_tuning.py --out out/examples/pi_tuning
"""

import math
import os

import numpy as np
from _common import parse, parser

from hydrogrip.closed_loop import sweep_problem
from hydrogrip.cmd_control import run_tune, sweep_heatmap, tune_plots
from hydrogrip.controllers.sweep import sweep


def main():
    args = parse(parser("pi_tuning", __doc__.splitlines()[0]))
    model, res = run_tune(60.0, 2.0, robust="none" if args.small else "default")
    s = res.summary()
    print(f"tuned: kp = {s['kp']:.4g} Pa/rad, ki = {s['ki']:.4g} Pa/(rad.s); worst-case phase margin "
          f"{s['phase_margin_deg']:.1f} deg, gain margin {s['gain_margin_db']:.1f} dB, crossover {s['crossover_hz']:.3g} Hz")
    for p in tune_plots(model, res, math.radians(60.0), 2.0, args.out):
        print(f"figure -> {p}")
    n, t_end = (2, 1.5) if args.small else (5, 5.0)
    kp = s["kp"] * np.geomspace(0.5, 2.0, n)
    ki = s["ki"] * np.geomspace(0.5, 2.0, n)
    problem = sweep_problem("disturbance", t_end=t_end, push_start=0.5 if args.small else 1.0)
    rows, info = sweep(problem, kp, ki, workers=2, progress=False)
    best = min((r for r in rows if r["stable"]), key=lambda r: r["ise_rad2_s"])
    print(f"sweep: {len(rows)} runs on {info['backend']} in {info['wall_s']:.1f} s; lowest ISE at kp = {best['kp']:.4g}, "
          f"ki = {best['ki']:.4g} ({best['ise_rad2_s']:.3g} rad2.s)")
    path = sweep_heatmap(rows, kp, ki, os.path.join(args.out, "sweep.png"), title="ISE around the tuned gains")
    print(f"figure -> {path}")


if __name__ == "__main__":
    main()
