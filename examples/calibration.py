"""Calibration: pump leakage (and friction) fitted to a noisy trace, with 95 % intervals.

1. A synthetic "measurement": the free-bending scene at the ``minimal`` rung simulated by CVODES with a
   known leakage K_leak = 3.0e-13 m³/(s·Pa) (and, without ``--small``, Coulomb friction T_c = 4.0e-3 N·m),
   plus seeded sensor noise (θ 0.2°, Δp 10 kPa), written as a CSV trace the way a logger would
   (``trace.csv``: ``t [s]``, ``theta [deg]``, ``dp [MPa]``, ``i_cmd [A]``).
2. The trace read back and the parameters estimated from the nominal values (K_leak 2.5e-13) by single
   shooting (CVODES with forward sensitivities) and Levenberg–Marquardt, re-weighted to the noise levels of
   the residuals; the Fisher information at the start decides identifiability first.
3. The estimates, their intervals, the truth, and the figure of the fit against the data with its
   residuals (``calibration_fit.png`` in ``--out``). ``--small``: a 1 s trace, K_leak only.

    python examples/calibration.py --out out/examples/calibration
"""

import os

from _common import parse, parser

from hydrogrip import calibrate


def main():
    args = parse(parser("calibration", __doc__.splitlines()[0]))
    truth = {"pump.K_leak": 3.0e-13} if args.small else {"pump.K_leak": 3.0e-13, "pump.T_c": 4.0e-3}
    t_end = 1.0 if args.small else 3.0
    model, tr, _ = calibrate.synthetic_trace("free-bending", truth, t_end=t_end, dt=0.05, seed=1,
                                             fidelity="minimal")
    path = os.path.join(args.out, "trace.csv")
    calibrate.write_trace_csv(tr, path)
    trace = calibrate.read_trace(path)
    cal = calibrate.Calibration(model, trace, list(truth))
    res = cal.solve()
    print(f"Levenberg-Marquardt: {res.status}; {res.iterations} iterations, {res.passes} weighting passes, "
          f"{res.n_evals['simulations']} simulations, {res.wall:.1f} s")
    print(f"intervals: {res.intervals['method']}")
    for e in res.estimates:
        inside = e.ci95[0] <= truth[e.name] <= e.ci95[1]
        print(f"{e.name}: estimate {e.value:.5g} {e.unit}, 95 % interval [{e.ci95[0]:.5g}, {e.ci95[1]:.5g}], "
              f"truth {truth[e.name]:.5g} ({'inside' if inside else 'outside'}), start {e.start:.5g}, "
              f"sd {e.sd:.3g} {e.unit}, Student-t on {e.dof:.1f} degrees of freedom")
    print("residual rms:", ", ".join(f"{k} {v:.4g}" for k, v in res.residual_rms.items()))
    for p in calibrate.plots(cal, res, args.out):
        print(f"figure -> {p}")


if __name__ == "__main__":
    main()
