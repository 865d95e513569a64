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

    from hydrogrip import scenes

    # every range from the one declaration (dynamics/quantities.py, the scenes' arguments): the same flag
    # has the same range here as in simulate and sweep (tests/test_ranges.py walks every parser)
    runs, seed, conf, push, t_end = Q["runs"], Q["seed"], Q["confidence"], Q["push"], Q["t_end_study"]
    theta_ref = scenes.ARGS["theta_ref"].quantity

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
    m.add_argument("--theta-ref-deg", type=theta_ref.argtype("--theta-ref-deg"), default=None, metavar="DEG",
                   help="held bend angle: " + theta_ref.help(60.0))
    m.add_argument("--t-end-s", type=t_end.argtype("--t-end-s"), default=None, metavar="S",
                   help=t_end.help() + " (default: the scene's, 5 s)")
    m.add_argument("--kp", type=Q["kp"].argtype("--kp"), default=None, metavar="PA/RAD",
                   help="angle-loop " + Q["kp"].help() + f" (default: the tuned {TUNED['kp']:.3g}, the closed-loop "
                        "scenes' own)")
    m.add_argument("--ki", type=Q["ki"].argtype("--ki"), default=None, metavar="PA/(RAD.S)",
                   help="angle-loop " + Q["ki"].help() + f" (default: the tuned {TUNED['ki']:.3g})")
    m.add_argument("--fidelity", default=None, choices=list(PRESETS),
                   help="fidelity rung (default: the scene's, standard + entrained-air oil)")
    m.add_argument("--system", default=None, metavar="FILE.toml",
                   help="a circuit file: the study's plant is that system instead of the built-in gripper")
    m.add_argument("--set", dest="sets", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="fix one plant parameter (pump.K_leak=2e-13); repeatable")
    m.add_argument("--confidence", type=conf.argtype("--confidence"), default=0.95, metavar="X", help=conf.help(0.95))
    m.add_argument("--workers", type=Q["workers"].argtype("--workers"), default=None, metavar="N",
                   help=Q["workers"].help() + " (default: all cores)")
    m.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on a Dask scheduler (tcp://host:8786) instead of local processes; 'local' or "
                        "'local:N' starts a local Dask cluster of every core / N workers for the study")
    chunk = Q["chunk"].with_(description="runs per task")  # the declared range, in this command's words
    m.add_argument("--chunk", type=chunk.argtype("--chunk"), default=None,
                   metavar="N", help=chunk.help() + " (default: about 32 tasks)")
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
    """What argparse cannot check (every number's range is checked while parsing, from its declaration)."""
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
    system, levels = None, None
    if args.system:   # a circuit file: its parameters over the defaults (--set over both), its pinned levels
        from hydrogrip.dynamics import circuit
        from hydrogrip.dynamics.parameters import parse_assignments

        circ = circuit.load(args.system)
        sets = parse_assignments(args.sets, "--set", "GROUP.NAME=VALUE")
        params = circ.params()
        params = params.with_overrides(sets) if sets else params
        system, levels = circ.system(), circ.pinned
    else:
        params = _params(args)
    model = mc.study_model(args.scene, object=args.object, fidelity=args.fidelity, params=params, system=system,
                           levels=levels)
    dists = mc.parse_vary(args.vary, model)
    samples = mc.draw(dists, args.runs, args.seed, model)
    problem = mc.study_problem(args.scene, names=[d.name for d in dists], object=args.object, kp=args.kp, ki=args.ki,
                               fidelity=args.fidelity, params=params, t_end=args.t_end_s, system=system, levels=levels,
                               **extra)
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
