"""``hydrogrip simulate SCENE``: run a registered scene and write its trajectory, plot and metrics.

Any scene of :mod:`hydrogrip.scenes` (closed-loop scenes of :mod:`hydrogrip.closed_loop` included)
runs at any fidelity rung with per-component overrides, any solver and tolerance, any parameter set
with ``--set GROUP.NAME=VALUE[UNIT]`` overrides. Scene arguments come from the table
:data:`hydrogrip.scenes.ARGS` (one flag per argument, in its display unit: ``--current-a``,
``--dp-mpa``, ``--theta-hold-deg`` …) or as ``--arg NAME=VALUE`` in SI.

Output: a text summary (or one JSON object with ``--json``) on stdout, progress on stderr, the
trajectory as CSV with units in the headers (``--out``) and a time-series figure (``--plot``); files
are written atomically. Invalid input and solver failures print one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings

from hydrogrip.cmdutil import (Progress, add_alias, add_force_flag, add_memory_flag, apply_memory_flag, command_wall_s,
                               native_log, refuse_unused)
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.fileio import Outputs
from hydrogrip.dynamics.parameters import parse_assignments
from hydrogrip.dynamics.quantities import QUANTITIES as Q

__all__ = ["register", "DEFAULT_ROWS", "MAX_DEFAULT_ROWS", "default_dt_out", "is_closed_loop", "handler",
           "write_trajectory_csv"]

_EPILOG = """\
JSON (--json): one object with scene, fidelity (levels), n_states, solver (closed-loop scenes: their
engine), rtol, atol (null for the fixed-step closed loop), wall_s (the whole command: set-up, run and
files), wall_setup_s, wall_solve_s, csv_rows, stats, final {theta_deg, dp_mpa, p_high_mpa, p_low_mpa, omega_rpm,
current_a, slip_margin_n} and metrics (the unit is the key's suffix; temperatures in degC, in the JSON,
the CSV headers [degC] and the plot alike). Output grid: open-loop scenes write one row every
--dt-out-s (default: horizon/2000, at most 10 ms, and at most 50,000 rows); closed-loop scenes one row
per controller sample. Every request takes effect or is refused: a --component level the scene would
replace, a --set or scene flag of a parameter the chosen levels do not use, a flag the engine ignores —
each exits 2 with one line. Exit code 2 on invalid input or a failed simulation. Run `hydrogrip simulate --list` for the scenes and their arguments."""


def register(subparsers) -> None:
    """Add the ``simulate`` sub-command."""
    from hydrogrip import scenes
    from hydrogrip.dynamics.plant import COMPONENT_LEVELS, PRESETS
    from hydrogrip.dynamics.simulate import SOLVERS

    scenes.names()  # import the plugins first: closed-loop scenes declare more arguments (flags)
    p = subparsers.add_parser(
        "simulate", help="run a scene (open or closed loop) at a chosen fidelity; CSV, plot, metrics",
        description="Simulate a registered scene of the gripper plant and report its metrics.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", nargs="?", metavar="SCENE", help="scene name (see --list)")
    p.add_argument("--list", action="store_true", help="list the scenes, their defaults and flags, and exit")
    p.add_argument("--t-end-s", dest="t_end", type=Q["t_end"].argtype("--t-end-s"), default=None, metavar="S",
                   help=Q["t_end"].help() + " (default: the scene's)")
    p.add_argument("--fidelity", default=None, choices=list(PRESETS),
                   help="fidelity rung (default: the scene's)")
    p.add_argument("--system", default=None, metavar="FILE.toml",
                   help="a circuit file: run the scene on that system instead of the built-in gripper (its pinned "
                        "levels act as --component; see hydrogrip system show FILE)")
    p.add_argument("--component", action="append", default=[], metavar="COMP=LEVEL",
                   help="override one component's level; repeatable ("
                        + "; ".join(f"{c}: {'|'.join(v)}" for c, v in COMPONENT_LEVELS.items() if c != "object")
                        + ")")
    p.add_argument("--solver", default=None, choices=list(SOLVERS),
                   help="integrator of open-loop scenes and of --engine stepper (default cvodes)")
    p.add_argument("--rtol", type=Q["rtol"].argtype("--rtol"), default=None, metavar="R", help=Q["rtol"].help(1e-6))
    p.add_argument("--atol", type=Q["atol"].argtype("--atol"), default=None, metavar="A", help=Q["atol"].help(1e-8))
    p.add_argument("--engine", default=None, choices=["fixed", "stepper"],
                   help="closed-loop scenes: fixed = compiled RK4 substeps per controller sample (default), "
                        "stepper = CVODES per sample with --solver/--rtol/--atol")
    p.add_argument("--substeps", type=Q["substeps"].argtype("--substeps"), default=None, metavar="N",
                   help="closed-loop fixed engine: " + Q["substeps"].help() + " (default: from the plant's "
                        "fastest mode at the start)")
    p.add_argument("--dt-out-s", dest="dt_out", type=Q["dt_out"].argtype("--dt-out-s"), default=None, metavar="S",
                   help=Q["dt_out"].help() + f" (default: horizon/{DEFAULT_ROWS}, at most 10 ms, so that a CSV "
                        f"has at most about {DEFAULT_ROWS + 1} rows)")
    p.add_argument("--max-step-s", dest="max_step", type=Q["max_step"].argtype("--max-step-s"), default=None,
                   metavar="S", help=Q["max_step"].help())
    p.add_argument("--fixed-step-s", dest="fixed_step", type=Q["fixed_step"].argtype("--fixed-step-s"), default=None,
                   metavar="S", help="rk/collocation: " + Q["fixed_step"].help(1e-4))
    p.add_argument("--compiled", action="store_true", help="evaluate the model through JIT-compiled C (gcc)")
    p.add_argument("--params", default="paper", metavar="SET",
                   help="parameter set: paper (alias default), table1 or a parameter file FILE.toml/.json "
                        "(set, w, one table per group; default: paper)")
    p.add_argument("--w", default="fem", metavar="W", help="joint weights: fem (default), uniform or n_s numbers")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="override one parameter, value in SI or with a unit (pump.K_leak=2e-13, "
                        "gripper.a=5mm); repeatable")
    g = p.add_argument_group("scene arguments (each applies to the scenes that take it; see --list)")
    for a in scenes.ARGS.values():
        g.add_argument(a.flag, dest=f"scene_arg_{a.name}", type=a.argtype(), default=None, metavar=a.display.upper(),
                       help=f"{a.description} [{a.display}], valid range {a.range_text()}"
                            + (f"; sets parameter {a.param}" if a.param else ""))
    g.add_argument("--arg", dest="scene_args_si", action="append", default=[], metavar="NAME=VALUE",
                   help="any scene argument by its key, value in SI (e.g. --arg t_step=0.5)")
    p.add_argument("--out", default=None, metavar="FILE.csv", help="write the trajectory (units in the headers)")
    p.add_argument("--plot", default=None, metavar="FILE.png", help="write a time-series figure (.png, .pdf, .svg)")
    add_force_flag(p)
    add_memory_flag(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    for old, new in (("--t-end", "--t-end-s"), ("--dt-out", "--dt-out-s"), ("--max-step", "--max-step-s"),
                     ("--fixed-step", "--fixed-step-s")):
        add_alias(p, old, new)
    p.set_defaults(func=handler)


# ---------------------------------------------------------------------------------------------
def _scene_args(args, sc) -> dict:
    """Scene arguments (SI) from the flags, checked against what the scene takes."""
    from hydrogrip import scenes

    takes = sc.arguments()
    known = set(sc.defaults) | set(takes)
    out = {}
    for a in scenes.ARGS.values():
        v = getattr(args, f"scene_arg_{a.name}", None)
        if v is None:
            continue
        if a.name not in known:
            flags = ", ".join(sorted(scenes.ARGS[k].flag for k in known if k in scenes.ARGS)) or "none"
            raise InputError(f"{a.flag} does not apply to scene '{sc.name}' (its flags: {flags})")
        if not math.isfinite(v):
            raise InputError(f"{a.flag} = {v} is not a finite number; valid range {a.range_text()}")
        out[a.name] = a.to_si(v)
    for k, raw in parse_assignments(args.scene_args_si, "--arg").items():
        try:
            out[k] = float(raw)
        except ValueError:
            raise InputError(f"--arg {k}={raw}: '{raw}' is not a number (SI value expected)") from None
    return out


#: the default output grid: horizon/2000, at most 10 ms — and no more than MAX_DEFAULT_ROWS rows
DEFAULT_ROWS = 2000
MAX_DEFAULT_ROWS = 50_000


def default_dt_out(horizon: float) -> float:
    """The output step of an open-loop scene when ``--dt-out-s`` is not given [s]: horizon/2000, at most 10 ms,
    but at least horizon/(50,000 − 1) — a CSV of at most 50,000 rows (600 s of long-hold: 12 ms)."""
    dt = min(1e-2, horizon / DEFAULT_ROWS)
    return min(max(dt, horizon / (MAX_DEFAULT_ROWS - 1), Q["dt_out"].lo), Q["dt_out"].hi)


def is_closed_loop(sc) -> bool:
    """A closed-loop scene (a controller in the loop: its gains are scene arguments); long-hold and other
    ``run`` scenes without a controller integrate open loop with the solver options."""
    return sc.run is not None and "kp" in sc.defaults


def _options(args, horizon: float, closed_loop: bool = False):
    """SimOptions for an open-loop scene; LoopOptions for a closed-loop one. Flags that the chosen engine
    would not use are an error rather than silently ignored."""
    from hydrogrip.dynamics.simulate import SimOptions

    dt_out = args.dt_out if args.dt_out is not None else default_dt_out(horizon)
    kw = dict(solver=args.solver or "cvodes", rtol=1e-6 if args.rtol is None else args.rtol,
              atol=1e-8 if args.atol is None else args.atol, dt_out=dt_out, max_step=args.max_step,
              compiled=args.compiled)
    if args.fixed_step is not None:
        kw["fixed_step"] = args.fixed_step
    if not closed_loop:
        for flag, v in (("--engine", args.engine), ("--substeps", args.substeps)):
            if v is not None:
                raise InputError(f"{flag} applies to the closed-loop scenes (disturbance, horizontal-disturbance, "
                                 f"step), not to '{args.scene}'")
        return SimOptions(**kw)
    from hydrogrip.controllers.loop import LoopOptions

    if args.dt_out is not None:
        raise InputError(f"--dt-out-s would be ignored: the closed-loop scene '{args.scene}' writes one row per "
                         "controller sample (set the rate with --rate-hz)")
    engine = args.engine or "fixed"
    if engine == "fixed":
        given = [f for f, v in (("--solver", args.solver), ("--rtol", args.rtol), ("--atol", args.atol),
                                ("--max-step-s", args.max_step), ("--fixed-step-s", args.fixed_step)) if v is not None]
        if given:
            raise InputError(f"{', '.join(given)} would be ignored: the closed-loop scene '{args.scene}' runs the "
                             "fixed RK4 engine (set --substeps N, or --engine stepper for CVODES with tolerances)")
        return LoopOptions(engine="fixed", substeps=args.substeps, compiled=True if args.compiled else "auto")
    if args.substeps is not None:
        raise InputError("--substeps applies to --engine fixed, not to --engine stepper")
    return LoopOptions(engine="stepper", sim=SimOptions(**kw))


def _list_scenes() -> str:
    from hydrogrip import scenes

    lines = []
    for nme in scenes.names():
        sc = scenes.get(nme)
        kind = "closed loop" if sc.is_closed_loop else "open loop"
        lines.append(f"{nme}: {sc.description} [{kind}; object={sc.object}; default fidelity "
                     f"{sc.default_fidelity}{' + ' + sc.default_overrides if sc.default_overrides else ''}; "
                     f"t_end {sc.t_end:g} s]")
        for k, a in sc.arguments().items():
            if k in sc.defaults:
                v = sc.defaults[k]
                unit = "" if a.display == "1" else f" {a.display}"
                dv = "—" if v is None else f"{a.from_si(v):g}{unit}"
                lines.append(f"    {a.flag:<22} {a.description} (default {dv})")
            else:
                lines.append(f"    {a.flag:<22} {a.description} (sets {a.param})")
        extra = [k for k in sc.defaults if k not in scenes.ARGS]
        for k in extra:
            lines.append(f"    --arg {k}=…{'':<13} (SI; default {sc.defaults[k]!r})")
    for mod, err in scenes.PLUGIN_ERRORS.items():
        lines.append(f"(scenes of {mod} are unavailable: {err})")
    return "\n".join(lines)


def _check_requests(args, sc, overrides: dict, sets: dict, scene_args: dict):
    """Every request takes effect or is refused (before any work): a ``--component`` level the scene would
    replace, a ``--set`` or scene flag of a parameter the chosen levels do not use."""
    from hydrogrip import scenes

    fid = scenes.fidelity_for(sc, args.fidelity, overrides or None)
    levels = fid.as_dict()
    for comp, asked in overrides.items():
        got = levels.get(comp)
        if got is not None and got != asked:
            if comp == "object" and sc.object == "none":
                why = f"scene '{sc.name}' has no object"
            elif comp == "object":
                why = f"scene '{sc.name}' needs an object (object=body or weight-contact)"
            else:
                why = f"scene '{sc.name}' (or the other levels asked for) needs {comp}={got}"
            raise InputError(f"--component {comp}={asked} would be replaced by {comp}={got}: {why}")
    for name, raw in sets.items():
        refuse_unused(levels, name, f"--set {name}={raw}")
    for k in scene_args:
        a = scenes.ARGS.get(k)
        if a is not None and a.param and k not in sc.defaults:
            if a.param == "object.theta_c" and sc.body_contact_angle:
                continue   # payload-test places the ball body by the contact angle (its support height)
            refuse_unused(levels, a.param, a.flag)
    return fid


def handler(args) -> int:
    """Run the scene; print a summary or JSON; write CSV/plot."""
    from hydrogrip import plotting, scenes
    from hydrogrip.dynamics.plant import PlantParams

    if args.list:
        print(_list_scenes())
        return 0
    if not args.scene:
        raise InputError("give a SCENE (one of: " + ", ".join(scenes.names()) + ")")
    sc = scenes.get(args.scene)
    outputs = Outputs(force=args.force)  # every output path checked before any work
    if args.out is not None:
        outputs.file(args.out, "--out", (".csv",))
    if args.plot is not None:
        outputs.file(args.plot, "--plot", (".png", ".pdf", ".svg"))
    apply_memory_flag(args)
    params = PlantParams.named(args.params, w=args.w)
    circ = None
    if args.system:   # the circuit file: its components' parameters over --params, --set over both
        from hydrogrip.dynamics import circuit

        circ = circuit.load(args.system)
        params = circ.params(params)
    sets = parse_assignments(args.sets, "--set", "GROUP.NAME=VALUE")
    if sets:
        params = params.with_overrides(sets)
    overrides = parse_assignments(args.component, "--component")
    if circ is not None:
        overrides = {**circ.pinned, **overrides}
    scene_args = _scene_args(args, sc)
    for k in scene_args:
        a = scenes.ARGS.get(k)
        if a is not None and a.param and a.param in sets and k not in sc.defaults:
            raise InputError(f"{a.flag} and --set {a.param}=… set the same parameter: give it once")
    fid = _check_requests(args, sc, overrides, sets, scene_args)
    model = None
    if circ is not None:
        _, model_params = scenes.resolve_args(sc, scene_args, params)
        model = circ.model(fid, model_params)
    horizon = sc.t_end if args.t_end is None else args.t_end
    options = _options(args, horizon, closed_loop=is_closed_loop(sc))
    bar = Progress(f"hydrogrip simulate {sc.name}", quiet=args.quiet)
    with native_log(f"hydrogrip simulate {sc.name}", show=not args.json) as (stream, held):
        bar.stream = stream
        bar.stage("simulating", unit="% of the horizon")
        with warnings.catch_warnings(record=True) as caught:  # a Python warning is a `warning:` line, as the rest
            warnings.simplefilter("always")
            sr = scenes.run(sc, fidelity=args.fidelity, overrides=overrides or None, params=params,
                            options=options, t_end=horizon, model=model,
                            progress=lambda done, end: bar.callback(100.0 * done / end if end else 100, 100),
                            **scene_args)
    py_warnings = []
    for w in caught:
        if issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning)):
            continue
        text = str(w.message)
        if text not in py_warnings:
            py_warnings.append(text)
    bar.stream = None
    res = sr.result
    with outputs.transaction():  # the CSV and the plot appear together, or neither does
        if args.out:
            bar.stage("writing the CSV", total=len(res.t), unit="rows")
            write_trajectory_csv(res, args.out, progress=bar.callback)
        if args.plot:
            bar.stage("drawing the plot")
            plotting.plot_timeseries(sr, args.plot,
                                     title=plotting.figure_title(sc.name, sr.model.fidelity.as_dict(), sr.metrics,
                                                                 res))
    bar.close()
    summary = _summary(sr, options, command_wall_s())
    if args.out:
        summary["csv_rows"] = int(len(res.t))
    if circ is not None:
        summary["system"] = {"file": args.system, "name": circ.name, "states": sr.model.state_names}
    summary["warnings"] = list(sr.warnings) + [w for w in py_warnings if w not in sr.warnings]
    if held["lines"]:
        summary["native_log"] = held["lines"]
    text = json.dumps(summary, allow_nan=False, default=_json_default) if args.json else _text(summary, args)
    try:
        print(text, flush=True)
    except BrokenPipeError:  # `hydrogrip simulate … | head -1`: the reader left, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def write_trajectory_csv(res, path, progress=None):
    """The trajectory as CSV in display units (temperatures in degC: the command line's one convention),
    atomically, ``progress(rows_done, rows)`` per block."""
    from hydrogrip.dynamics.fileio import celsius_columns, write_atomic, write_csv

    cols = celsius_columns(res.columns(display=True))
    write_atomic(path, lambda f: write_csv(f, cols, progress=progress))


def _json_default(v):
    import numpy as np

    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _finite_or_none(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite_or_none(x) for k, x in v.items()}
    return v


def _summary(sr, options, wall: float) -> dict:
    from hydrogrip.limits_report import peaks_and_limits

    st = dict(sr.result.stats)
    keep = ("steps", "rhs", "jac", "calls", "compiled", "engine", "substeps", "substeps_max", "rate_hz", "n_samples", "error_control",
            "substeps_start", "substep_changes", "error_estimate_max")
    sim = getattr(options, "sim", options)
    solver, rtol, atol = sim.solver, sim.rtol, sim.atol
    if st.get("engine") == "fixed":        # a closed-loop scene: RK4 substeps per sample, no tolerances
        solver, rtol, atol = f"closed-loop fixed (RK4, {st.get('substeps')} substeps per sample)", None, None
    elif st.get("engine") == "stepper":
        solver = f"closed-loop stepper ({sim.solver})"
    from hydrogrip.object_report import object_report

    extra = {}
    obj = object_report(sr.model, sr.result)
    if obj is not None:
        extra["object"] = obj
    return _finite_or_none({
        "scene": sr.scene.name,
        "fidelity": sr.model.fidelity.as_dict(),
        "n_states": sr.model.n_states,
        "solver": solver,
        "rtol": rtol,
        "atol": atol,
        "t_end_s": float(sr.result.t[-1]),
        "wall_s": wall,
        "wall_setup_s": float(st.get("wall_setup_s", float("nan"))),
        "wall_solve_s": float(st.get("wall_solve_s", float("nan"))),
        "stats": {k: st[k] for k in keep if k in st},
        "final": sr.final_display(),
        "metrics": sr.metrics_display(),
        **extra,
        **peaks_and_limits(sr),
    })


def _text(s: dict, args) -> str:
    f = s["final"]
    fid = ", ".join(f"{k}={v}" for k, v in s["fidelity"].items())
    lines = [f"scene {s['scene']}: {s['t_end_s']:g} s at {fid} ({s['n_states']} states), "
             f"{s['solver']}" + (f" rtol {s['rtol']:g}" if s['rtol'] is not None else "") + f", {s['wall_s']:.2f} s wall "
             f"(setup {s['wall_setup_s']:.2f} s, solve {s['wall_solve_s']:.2f} s"
             + (f", {s['stats']['steps']} steps)" if "steps" in s["stats"] else
                f", {s['stats'].get('n_samples', 0)} samples)"),
             f"final: θ = {f['theta_deg']:.4f} deg, Δp = {f['dp_mpa']:.6f} MPa (p_high {f['p_high_mpa']:.6f}, "
             f"p_low {f['p_low_mpa']:.6f} MPa), ω = {f['omega_rpm']:.2f} rpm, i = {f['current_a']:.4f} A, "
             f"slip margin {f['slip_margin_n']:.4f} N"]
    m = " ".join(f"{k}={_fmt(v)}" for k, v in s["metrics"].items())
    lines.append(f"metrics: {m}")
    if "object" in s:
        lines.append("object: " + " ".join(f"{k}={_fmt(v)}" for k, v in s["object"].items() if k != "note"))
    pk = " ".join(f"{k}={_fmt(v)}" for k, v in s["peak"].items())
    lo = " ".join(f"{k}={_fmt(v)}" for k, v in s["min"].items())
    lines.append(f"peak: {pk}; min: {lo}; limits hit: {', '.join(s['limits_hit']) or 'none'}")
    for flag, path in (("csv", args.out), ("plot", args.plot)):
        if path:
            lines.append(f"wrote {flag}: {path}")
    lines += [f"warning: {w}" for w in s.get("warnings", ())]
    return "\n".join(lines)


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)
