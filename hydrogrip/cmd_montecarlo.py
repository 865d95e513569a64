"""``hydrogrip montecarlo``: the drop probability and the response spread over the parameter estimates.

Example — with these uncertainties, how likely is the 2 kg ball to drop under a 20 N push?::

    hydrogrip montecarlo --scene disturbance --object body --runs 1000 --seed 1 \\
        --vary pump.K_leak=lognormal:nom:0.5,oil.alpha0=uniform:0.001:0.02,ball.k_n=loguniform:1e4:1e5

``--object body`` (the default) runs the ball as a body and takes "dropped" from its own drop event;
``--object weight-contact`` runs the fixed contact, whose verdict is the friction-margin proxy.

Writes into ``--out``: ``runs.json`` (the batch engine's resumable result file: a killed study started
again with the same arguments continues where it stopped), ``runs.csv`` (one row per run, SI parameter
values), ``summary.json``, ``montecarlo_hist.png`` and ``montecarlo_params.png``.
"""

from __future__ import annotations

import json
import math
import os

from hydrogrip.cmdutil import default_out
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.quantities import QUANTITIES as Q

__all__ = ["VARY_HELP", "register"]

VARY_HELP = ("parameter distributions GROUP.NAME=DIST:A:B[,...] (repeatable), SI values, 'nom' = the nominal "
             "value: uniform:LO:HI, loguniform:LO:HI, normal:MEAN:SD, lognormal:MEDIAN:SIGMA (sigma of ln x), "
             "triangular:LO:MODE:HI; only parameters marked as estimates in docs/model.md §8 that enter the "
             "model (e.g. pump.K_leak=lognormal:nom:0.5,oil.alpha0=uniform:0.001:0.02)")


def register(subparsers) -> None:
    """Add the ``montecarlo`` sub-command."""
    from hydrogrip.closed_loop import TUNED
    from hydrogrip.dynamics.plant import PRESETS

    runs = Q["chunk"].with_(name="runs", hi=1_000_000, description="number of runs")
    seed = Q["chunk"].with_(name="seed", lo=0, hi=2**32 - 1, description="random seed")
    conf = Q["rtol"].with_(name="confidence", lo=0.0, hi=1.0, lo_open=True, hi_open=True,
                           description="confidence level of the intervals")
    push = Q["push"].with_(lo=-1e4, hi=1e4)
    t_end = Q["t_end"].with_(hi=3600.0)

    m = subparsers.add_parser(
        "montecarlo", help="Monte Carlo over the parameter estimates: drop probability, dip and recovery spread",
        description="Sample the parameter estimates, run a closed-loop hold-and-push scene once per sample with the "
                    "nominal controller, and report the drop probability (Wilson and Clopper-Pearson intervals), "
                    "quantiles of the angle dip, recovery time, peak pressure and friction margin (distribution-free "
                    "intervals) and plots. 'Dropped': with --object body (default) the ball's own drop event (its "
                    "centre more than a radius below the lowest tip end); with --object weight-contact the proxy "
                    "'the friction margin at the fingertips goes negative at some sample'; an impossible hold "
                    "counts as dropped.")
    m.add_argument("--scene", default="disturbance", help="hold-and-push scene: disturbance (default) or "
                                                           "horizontal-disturbance")
    m.add_argument("--object", default="body", choices=["body", "weight-contact"],
                   help="object level, asked for explicitly whatever the scene's default: body (default; the "
                        "ball's own drop event) or weight-contact (fixed contact; the friction-margin proxy)")
    m.add_argument("--runs", type=runs.argtype("--runs"), default=200, metavar="N", help=runs.help(200))
    m.add_argument("--vary", action="append", default=[], metavar="GROUP.NAME=DIST:A:B", help=VARY_HELP)
    m.add_argument("--seed", type=seed.argtype("--seed"), default=1, metavar="N", help=seed.help(1))
    m.add_argument("--push-n", type=push.argtype("--push-n"), default=None, metavar="N",
                   help=push.help() + " (default: the scene's, 20 N)")
    m.add_argument("--theta-ref-deg", type=Q["theta_grasp"].argtype("--theta-ref-deg"), default=None, metavar="DEG",
                   help="held bend angle: " + Q["theta_grasp"].help(60.0))
    m.add_argument("--t-end-s", type=t_end.argtype("--t-end-s"), default=None, metavar="S",
                   help=t_end.help() + " (default: the scene's, 5 s)")
    m.add_argument("--kp", type=Q["kp"].argtype("--kp"), default=None, metavar="PA/RAD",
                   help="angle-loop " + Q["kp"].help() + f" (default: the tuned {TUNED['kp']:.3g}, the closed-loop "
                        "scenes' own)")
    m.add_argument("--ki", type=Q["ki"].argtype("--ki"), default=None, metavar="PA/(RAD.S)",
                   help="angle-loop " + Q["ki"].help() + f" (default: the tuned {TUNED['ki']:.3g})")
    m.add_argument("--fidelity", default=None, choices=list(PRESETS),
                   help="fidelity rung (default: the scene's, standard + entrained-air oil)")
    m.add_argument("--set", dest="sets", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="fix one plant parameter (pump.K_leak=2e-13); repeatable")
    m.add_argument("--confidence", type=conf.argtype("--confidence"), default=0.95, metavar="X", help=conf.help(0.95))
    m.add_argument("--workers", type=Q["workers"].argtype("--workers"), default=None, metavar="N",
                   help=Q["workers"].help() + " (default: all cores)")
    m.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on a Dask scheduler (tcp://host:8786) instead of local processes; 'local' or "
                        "'local:N' starts a local Dask cluster of every core / N workers for the study")
    m.add_argument("--chunk", type=Q["chunk"].with_(description="runs per task").argtype("--chunk"), default=None,
                   metavar="N", help="runs per task, [1, 1e+09] (default: about 32 tasks)")
    m.add_argument("--out", default=default_out("montecarlo"), metavar="DIR",
                   help=f"output folder (default {default_out('montecarlo')}, created with its parents)")
    m.add_argument("--force", action="store_true",
                   help="start the study over when --out holds a result file (runs.json) of another study or "
                        "another hydrogrip version (default: refuse; the same study resumes)")
    m.add_argument("--no-plots", action="store_true", help="skip the figures")
    m.add_argument("--quiet", action="store_true", help="no progress on stderr")
    m.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    m.set_defaults(func=_montecarlo)


def _check(args):
    if not 1 <= args.runs <= 1_000_000:
        raise InputError(f"--runs {args.runs} must be in [1, 1000000] runs")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed} must be >= 0")
    if not 0 < args.confidence < 1:
        raise InputError(f"--confidence {args.confidence:g} must be in (0, 1)")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers} must be >= 1")
    if args.chunk is not None and args.chunk < 1:
        raise InputError(f"--chunk {args.chunk} runs must be >= 1")
    if args.push_n is not None and not (math.isfinite(args.push_n) and -1e4 <= args.push_n <= 1e4):
        raise InputError(f"--push-n {args.push_n:g} N is outside its valid range [-10000, 10000] N")
    if args.theta_ref_deg is not None and not (math.isfinite(args.theta_ref_deg) and 0 < args.theta_ref_deg < 180):
        raise InputError(f"--theta-ref-deg {args.theta_ref_deg:g} deg is outside its valid range (0, 180) deg")
    if args.t_end_s is not None and not (math.isfinite(args.t_end_s) and 0 < args.t_end_s <= 3600):
        raise InputError(f"--t-end-s {args.t_end_s:g} s is outside its valid range (0, 3600] s")
    if not args.vary:
        raise InputError("--vary: give at least one parameter distribution (see --help)")


def _montecarlo(args) -> int:
    from hydrogrip import montecarlo as mc
    from hydrogrip.cmd_control import _json_default, _params
    from hydrogrip.dynamics.simulate import write_atomic

    _check(args)
    if args.dask is not None:
        from hydrogrip.controllers.batch import parse_local_address, require_dask

        require_dask("montecarlo on a Dask cluster")   # before any work
        parse_local_address(args.dask)
    extra = {}
    if args.push_n is not None:
        extra["push"] = args.push_n
    if args.theta_ref_deg is not None:
        extra["theta_ref"] = math.radians(args.theta_ref_deg)
    from hydrogrip import scenes

    scenes.get(args.scene)  # unknown scene: one-line error
    model = mc.study_model(args.scene, object=args.object, fidelity=args.fidelity, params=_params(args))
    dists = mc.parse_vary(args.vary, model)
    samples = mc.draw(dists, args.runs, args.seed, model)
    problem = mc.study_problem(args.scene, names=[d.name for d in dists], object=args.object, kp=args.kp, ki=args.ki,
                               fidelity=args.fidelity, params=_params(args), t_end=args.t_end_s, **extra)
    os.makedirs(args.out, exist_ok=True)
    rows, info = mc.run_study(problem, samples, workers=args.workers, dask_address=args.dask, chunk_size=args.chunk,
                              progress=not args.quiet, result_file=os.path.join(args.out, "runs.json"),
                              force=args.force)
    names = [d.name for d in dists]
    s = mc.summarize(rows, names, args.confidence)
    push = problem.base.schedule.get("F_d", problem.base.schedule.get("F_h"))[1][1]
    question = (f"{args.scene} (object={args.object}): {push:g} N push at θ_ref = {math.degrees(problem.base.theta_start):.1f} deg, "
                f"{args.runs} runs, seed {args.seed}; varied " + ", ".join(d.describe() for d in dists))
    s.update(question=question, distributions=[d.describe() for d in dists], seed=args.seed,
             scene=args.scene, object=args.object, kp=problem.kp, ki=problem.ki, batch={k: v for k, v in info.items()})
    csv_path = os.path.join(args.out, "runs.csv")
    text = mc.rows_csv(rows, names, mc.param_units(model, names))
    write_atomic(csv_path, lambda f: f.write(text))
    if not args.no_plots:
        s["plots"] = mc.plots(rows, names, args.out, title=mc.short_title(args.scene, args.object, push, args.runs),
                              units=mc.param_units(model, names))
    write_atomic(os.path.join(args.out, "summary.json"),
                 lambda f: json.dump(s, f, indent=1, default=_json_default))
    if args.json:
        print(json.dumps(s, indent=1, default=_json_default))
    else:
        print(mc.summary_text(s, question))
        print(f"batch             {info['backend']} ({info['workers']} worker(s), {info['chunks']} chunks, "
              f"{info['resumed_chunks']} resumed) in {info['wall_s']:.1f} s -> {args.out}")
    return 0
