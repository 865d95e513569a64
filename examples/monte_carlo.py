"""Monte Carlo: with these parameter uncertainties, how likely is the 2 kg ball to drop under a 20 N push?

Samples three estimates of docs/model.md §8 — pump leakage (lognormal, σ_ln = 0.5 about the nominal),
entrained air (uniform 0.1–2 %) and the contact angle θ_c (uniform 42–50°) — runs the closed-loop
``disturbance`` scene once per sample with the nominal controller through the batch engine, and prints
the drop probability with Wilson and Clopper–Pearson 95 % intervals and the quantiles of the dip and
recovery time; writes the histograms and outcome-against-parameter figures. ``--small``: 8 runs, 1.5 s
(push from 0.5 s to 1 s).
The same study from the command line::

    hydrogrip montecarlo --runs 500 --vary pump.K_leak=lognormal:nom:0.5,oil.alpha0=uniform:0.001:0.02,object.theta_c=uniform:0.733:0.873

    python examples/monte_carlo.py --out out/examples/monte_carlo
"""

import os

from _common import parse, parser

from hydrogrip import montecarlo as mc
from hydrogrip import scenes


def main():
    p = parser("monte_carlo", __doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=None, help="number of runs (default 500; --small: 8)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    args = parse(p)
    runs = args.runs or (8 if args.small else 500)
    model = scenes.build_model(scenes.get("disturbance"))
    dists = mc.parse_vary(["pump.K_leak=lognormal:nom:0.5", "oil.alpha0=uniform:0.001:0.02",
                           "object.theta_c=uniform:0.733:0.873"], model)
    names = [d.name for d in dists]
    samples = mc.draw(dists, runs, seed=1, model=model)
    small = dict(t_end=1.5, push_start=0.5, push_duration=0.5) if args.small else {}
    problem = mc.study_problem("disturbance", names=names, **small)
    rows, info = mc.run_study(problem, samples, workers=args.workers, progress=not args.small,
                              result_file=os.path.join(args.out, "runs.json"))
    s = mc.summarize(rows, names)
    print(mc.summary_text(s, f"{runs} runs on {info['backend']} ({info['workers']} workers), {info['wall_s']:.1f} s"))
    for path in mc.plots(rows, names, args.out, title=f"disturbance, 20 N push: {runs} runs",
                         units=mc.param_units(model, names)):
        print(f"figure -> {path}")


if __name__ == "__main__":
    main()
