"""What the closed loop's error control costs: CPU time of the ``fixed`` engine's loop on the default
``disturbance`` scene (the ball as a body, 5000 samples at 1 kHz, 2 RK4 substeps) without error control, with
the step-doubling estimate computed inside every sample (the compiled sample of ``sample_function(...,
estimate=tol)``, the form before this change), and as shipped (``_adaptive_fixed``: the estimate after the
fact on a subset of samples, in chunks). Also a run whose substeps must grow: a 500 N push (the relief valve
opens, the ball is torn out).

Declared parameters: ``REPEATS`` timings per variant, the minimum CPU time (``time.process_time``, less
sensitive to a shared machine than wall time) is reported. Self-check: the shipped run's θ equals the run
without error control to 1e-9 rad (same substeps, the estimate does not touch the trajectory).
Run ``python benchmarks/error_control_cost.py``; writes ``results/error_control_cost.md``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, log  # noqa: E402

from hydrogrip import closed_loop, scenes  # noqa: E402
from hydrogrip.controllers import loop  # noqa: E402
from hydrogrip.controllers.loop import LoopOptions  # noqa: E402
from hydrogrip.dynamics.simulate import InputSchedule  # noqa: E402

REPEATS = 11


def _cpu(f, repeats=REPEATS):
    ts = []
    for _ in range(repeats):
        t0 = time.process_time()
        out = f()
        ts.append(time.process_time() - t0)
    return min(ts), out


def main():
    import argparse

    # --help (this study takes no options; anything else is an error, not ignored)
    argparse.ArgumentParser(description=" ".join(__doc__.strip().split("\n\n")[0].split())).parse_args()
    sc = scenes.get("disturbance")
    model = scenes.build_model(sc)
    a = dict(sc.defaults)
    ctrl = closed_loop.make_controller(model, a)
    th = a["theta_ref"]
    x0, u0 = model.operating_point(th)
    xc0 = ctrl.steady_state(x0, u0, th).vector()
    N = 5000
    push = [(0.0, 0.0), (a["push_start"], a["push"]), (a["push_start"] + a["push_duration"], 0.0)]
    _, ref, W = loop.sample_inputs(model, ctrl, InputSchedule({"theta_ref": th, "F_d": push}), N)
    WP, p, opts = loop.held_before(W), model.p_nominal, LoopOptions()
    plain = loop.horizon_loop(model, ctrl, 2, None)
    inside = loop.horizon_loop(model, ctrl, 2, opts.tol)
    t_plain, out_plain = _cpu(lambda: plain(x0, xc0, ref, W, WP, p))
    t_inside, _ = _cpu(lambda: inside(x0, xc0, ref, W, WP, p))
    t_ship, out_ship = _cpu(lambda: loop._adaptive_fixed(model, ctrl, 2, x0, xc0, ref, W, p, True, opts, ctrl.dt))
    assert np.max(np.abs(out_ship[0][:, 0] - out_plain[0][:, 0])) <= 1e-9
    st = out_ship[4]
    c, r = _cpu(lambda: scenes.run(sc, model=model, push=500.0), repeats=3)
    stiff = dict(cpu=c, stats=r.result.stats, held=r.metrics.get("held"))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = ["# Cost of the closed loop's error control", "",
             f"`python benchmarks/error_control_cost.py` ({time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC, "
             f"load average {load:.1f} on the shared 2-core machine). `disturbance` at its default (ball as a body), "
             f"{N} samples, 2 RK4 substeps, CPU time of the loop, minimum of {REPEATS}:", "",
             "| variant | CPU [s] | × no error control |", "|---|---|---|",
             f"| no error control (`LoopOptions(substeps=2)`) | {t_plain:.4f} | 1 |",
             f"| step doubling inside every sample (the form before) | {t_inside:.4f} | {t_inside / t_plain:.2f} |",
             f"| shipped: after the fact on {st['estimated_samples']} of {N} samples, chunks of {loop.CHUNK} | "
             f"{t_ship:.4f} | {t_ship / t_plain:.2f} |", "",
             f"500 N push (`scenes.run('disturbance', push=500.0)`, whole run, min of 3): {stiff['cpu']:.3f} s CPU; "
             f"substeps {stiff['stats']['substeps_start']} → max {stiff['stats']['substeps_max']} → "
             f"{stiff['stats']['substeps']} at the end; changes {stiff['stats']['substep_changes']}; "
             f"{stiff['stats']['estimated_samples']} of {stiff['stats']['n_samples']} samples estimated; "
             f"held: {stiff['held']}."]
    (Path(RESULTS) / "error_control_cost.md").write_text("\n".join(lines) + "\n")
    log("\n".join(lines))


if __name__ == "__main__":
    main()
