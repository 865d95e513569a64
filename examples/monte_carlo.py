"""Monte Carlo: with these parameter uncertainties, how likely is the 2 kg ball to drop under a push?

Samples four estimates of docs/model.md §8 — pump leakage (lognormal, σ_ln = 0.5 about the nominal),
entrained air (uniform 0.1–2 %), the pad–ball contact stiffness (log-uniform 10–100 kN/m) and the kinetic
friction coefficient (uniform 0.4–0.7) — runs the closed-loop ``disturbance`` scene once per sample with the
ball as a body (``object=body``: "dropped" is the ball's own drop event) and the nominal controller through
the batch engine, and prints the drop probability with Wilson and Clopper–Pearson 95 % intervals and the
quantiles of the dip, recovery time and slip; writes the histograms and outcome-against-parameter figures.
``--push-n`` sets the push (default 20 N: the ball's weight; 380 N is near where the nominal grip lets go).
``--small``: 8 runs, 1.5 s (push from 0.5 s to 1 s).
The same study from the command line::

    hydrogrip montecarlo --object body --runs 500 --vary pump.K_leak=lognormal:nom:0.5,oil.alpha0=uniform:0.001:0.02,ball.k_n=loguniform:1e4:1e5,ball.mu_k=uniform:0.4:0.7

    python examples/monte_carlo.py --out out/examples/monte_carlo
"""

import os

from _common import parse, parser

from hydrogrip import montecarlo as mc


def main():
    p = parser("monte_carlo", __doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=None, help="number of runs (default 500; --small: 8)")
    p.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    p.add_argument("--push-n", type=float, default=20.0, help="downward push on the ball [N] (default 20)")
    p.add_argument("--force", action="store_true",
                   help="start over when --out holds the result file of another study or hydrogrip version")
    args = parse(p)
    runs = args.runs or (8 if args.small else 500)
    model = mc.study_model("disturbance", object="body")          # the ball as a body, asked for explicitly
    dists = mc.parse_vary(["pump.K_leak=lognormal:nom:0.5", "oil.alpha0=uniform:0.001:0.02",
                           "ball.k_n=loguniform:1e4:1e5", "ball.mu_k=uniform:0.4:0.7"], model)
    names = [d.name for d in dists]
    samples = mc.draw(dists, runs, seed=1, model=model)
    small = dict(t_end=1.5, push_start=0.5, push_duration=0.5) if args.small else {}
    problem = mc.study_problem("disturbance", names=names, object="body", push=args.push_n, **small)
    rows, info = mc.run_study(problem, samples, workers=args.workers, progress=not args.small,
                              result_file=os.path.join(args.out, "runs.json"), force=args.force)
    s = mc.summarize(rows, names)
    print(mc.summary_text(s, f"{runs} runs on {info['backend']} ({info['workers']} workers), {info['wall_s']:.1f} s"))
    for path in mc.plots(rows, names, args.out, title=f"disturbance, ball as a body, {args.push_n:g} N push: {runs} runs",
                         units=mc.param_units(model, names)):
        print(f"figure -> {path}")


if __name__ == "__main__":
    main()
