"""``hydrogrip figures``: redraw the paper's static-model figures (PNG + the CSV behind each)."""

from __future__ import annotations

import argparse

from hydrogrip.cmdutil import Progress, add_force_flag, default_out
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.fileio import Outputs

__all__ = ["FILES", "register", "run"]

#: the files ``figures`` writes into --out
FILES = tuple(f"{n}.{e}" for n in ("free_bending", "max_payload", "grasp_area") for e in ("png", "csv"))


def register(subparsers) -> None:
    """Add the ``figures`` sub-command."""
    p = subparsers.add_parser(
        "figures",
        help="draw f(θ), max payload vs P, and the graspable area (PNG + CSV with units)",
        description="Draw the paper's static-model figures: (a) free_bending: f(θ) for θ = 0…120° for "
                    "the paper and table1 sets; (b) max_payload: payload window vs pressure 0…4 MPa at "
                    "θ = 40, 50, 60, 70° with uniform and FEM w; (c) grasp_area: graspable (θ, P) area "
                    "for m = 2, 6, 10, 20 kg coloured by the grasp force F_v. Each is written as "
                    "NAME.png and NAME.csv (headers carry units) in --out; the paths are printed.",
    )
    p.add_argument("--out", default=default_out("figures"), metavar="DIR",
                   help=f"output folder, created if needed (default {default_out('figures')}, created with its "
                        "parents)")
    p.add_argument("--params", default="paper", metavar="SET",
                   help="parameter set for (b) and (c): 'paper' (default; alias 'default'), 'table1', or a "
                        "parameter file .toml/.json; (a) always shows paper and table1 (and this set if it is "
                        "neither)")
    p.add_argument("--w", default="fem", metavar="W",
                   help="joint weights for (c): 'fem' (default), 'uniform', or comma-separated numbers")
    add_force_flag(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``hydrogrip figures``."""
    from hydrogrip import figures
    from hydrogrip.dynamics.static_model import joint_weights, resolve_params

    outputs = Outputs(force=args.force)
    outputs.folder(args.out, "--out", FILES, parents=args.out == default_out("figures"))  # before any work
    joint_weights(args.w, resolve_params(args.params).n_s)  # validate before drawing anything
    bar = Progress("hydrogrip figures", quiet=getattr(args, "quiet", False))
    try:
        with outputs.transaction():                      # all six files appear together, or none
            paths = figures.make_all(args.out, args.params, args.w, stage=bar.stage)
    except OSError as e:
        raise InputError(f"--out {args.out}: cannot write: {e.strerror or e}") from None
    bar.close()
    for path in paths:
        print(path)
    return 0
