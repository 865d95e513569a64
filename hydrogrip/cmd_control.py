"""``hydrogrip tune``, ``hydrogrip sweep``, ``hydrogrip demo``: the controllers at the command line.

``tune``  robust PI gains of the pressure loop and the paper's angle loop from the exact linearisation
          (phase margin ≥ 60°, gain margin ≥ 10 dB, fastest crossover) at (θ, m), with the worst case
          over θ 30–80°, m 0–20 kg and the parameter spread; ``--plot-dir DIR`` writes Bode, Nyquist and
          step-response figures.
``sweep`` a (K_P, K_I) grid of a closed-loop scene on local processes or a Dask cluster: a CSV table
          (ISE, overshoot, peak pressure, recovery time, stable) and a heat map.
``demo``  tune, then the ``disturbance`` scene with the tuned gains: plot (θ, θ_ref, Δp, P_ref, F_d),
          CSV and metrics.

Display units at the edge (deg, MPa, Hz); gains in SI (K_P [Pa/rad], K_I [Pa/(rad·s)], pressure loop
[A/Pa], [A/(Pa·s)]). Invalid input prints one line on stderr and exits 2.
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys

from hydrogrip.cmdutil import (Progress, add_alias, add_force_flag, add_memory_flag, apply_memory_flag, command_wall_s,
                               default_out, native_log, require)
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.fileio import Outputs
from hydrogrip.dynamics.parameters import parse_assignments
from hydrogrip.dynamics.quantities import QUANTITIES as Q
from hydrogrip.dynamics.quantities import check_memory

__all__ = ["NOISE_PCT", "MAX_GRID_POINTS", "MAX_PAIRS", "register", "DEFAULT_NOISE_PCT", "run_tune",
           "closed_loop_figures", "TUNE_PLOTS", "tune_plots", "sweep_heatmap", "DEMO_FILES", "DEMO_MARKER"]

#: the current-noise spec of ``tune`` [% of the hold current] (declared in dynamics/quantities.py)
NOISE_PCT = Q["current_noise_pct"]

#: the largest count of one gain grid axis (``A:B:N``) and of gain pairs in one sweep
MAX_GRID_POINTS = 10_000
MAX_PAIRS = 1_000_000


def _grid_type(flag: str, q):
    """argparse type of ``--kp``/``--ki``: ``A:B:N`` or one number, every value in ``q``'s range, N whole and
    at most :data:`MAX_GRID_POINTS` (checked before any array is made)."""
    import argparse

    def parse(text: str) -> str:
        parts = text.split(":")
        if len(parts) not in (1, 3):
            raise argparse.ArgumentTypeError(f"'{text}' must be A:B:N (from, to, count) or one number, "
                                             f"{q.description} in {q.unit}, valid range {q.range_text()}")
        for v in parts[:2] if len(parts) == 3 else parts:
            q.argtype(flag)(v)  # each end: a number in range
        if len(parts) == 3:
            n = Q["chunk"].with_(name="count", description="grid count N", hi=MAX_GRID_POINTS)
            n.argtype(flag)(parts[2])
        return text

    parse.__name__ = f"{q.name} [{q.shown}]"
    parse.quantity, parse.flag = q, flag  # each value's range: the one declaration
    return parse


def register(subparsers) -> None:
    """Add the ``tune``, ``sweep`` and ``demo`` sub-commands."""
    t = subparsers.add_parser("tune", help="robust PI gains from the exact linearisation (margins, crossover)",
                              description="Tune the pressure loop and the 2-DOF angle loop at (θ, m); report the "
                                          "worst-case margins over the robustness set.")
    for flag, qn, dflt in (("--angle-deg", "theta_design", 60.0), ("--mass-kg", "mass", 2.0),
                           ("--rate-hz", "rate_hz", 1000.0), ("--pm-deg", "phase_margin", 60.0),
                           ("--gm-db", "gain_margin", 10.0)):
        t.add_argument(flag, type=Q[qn].argtype(flag), default=dflt, metavar=Q[qn].shown.upper(),
                       help=Q[qn].help(dflt))
    t.add_argument("--robust", choices=("default", "fixed-oil", "small", "none"), default="default",
                   help="robustness set: default (θ 30–80°, m 0–20 kg, parameter spread with the oil temperature "
                        "over −20…120 °C and the bend sensor's lag 10–20 ms), fixed-oil (default without the "
                        "temperature extremes: the set the scenes' gains were tuned over), small (corners), "
                        "none (the design point only)")
    t.add_argument("--objective", choices=("crossover", "integral"), default="crossover",
                   help="among designs meeting the specs everywhere: fastest crossover (default) or largest K_I")
    t.add_argument("--schedule", choices=("auto", "never", "always"), default="auto",
                   help="gain schedule over θ when one pair cannot meet the specs everywhere (default auto)")
    _common_plant(t)
    t.add_argument("--system", default=None, metavar="FILE.toml",
                   help="a circuit file: tune on that system instead of the built-in gripper (the closed-loop "
                        "checks run the scenes on it too)")
    t.add_argument("--structure", choices=("load-ff", "pressure"), default="load-ff",
                   help="control structure: load-ff (load-pressure feedforward + speed feedback, default) or "
                        "pressure (the paper's 2-DOF law over the pressure loop); docs/control.md")
    from hydrogrip.dynamics.plant import COMPONENT_LEVELS

    t.add_argument("--component", action="append", default=[], metavar="COMP=LEVEL",
                   help="override one component's level of the tuned plant; repeatable (sensors=lag|noisy designs "
                        "for the sensors' lag and, with noisy, their noise: "
                        + "; ".join(f"{c}: {'|'.join(v)}" for c, v in COMPONENT_LEVELS.items() if c != "object") + ")")
    t.add_argument("--max-current-noise-pct", type=NOISE_PCT.argtype("--max-current-noise-pct"), default=None,
                   metavar="PCT",
                   help="design constraint with sensors=noisy: the rms current noise the sensors' noise causes "
                        "through the linear loop, in %% of the hold current, at every point of the set "
                        f"(default 10 with sensors=noisy, none otherwise); valid range {NOISE_PCT.range_text()}")
    t.add_argument("--no-closed-loop", action="store_true",
                   help="skip the nonlinear closed-loop figures (demo push and step at the design point and the "
                        "worst corner)")
    t.add_argument("--plot-dir", dest="plot", default=None, metavar="DIR",
                   help="write bode.png, nyquist.png, step.png into DIR")
    add_force_flag(t)
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_alias(t, "--plot", "--plot-dir")
    t.set_defaults(func=_tune)

    s = subparsers.add_parser("sweep", help="closed-loop (K_P, K_I) grid on processes or Dask: CSV + heat map",
                              description="Sweep the angle-loop gains of a closed-loop scene.")
    s.add_argument("--kp", required=True, metavar="A:B:N", type=_grid_type("--kp", Q["kp"]),
                   help=f"K_P grid [Pa/rad] (log-spaced when B/A ≥ 10), values in {Q['kp'].range_text()}, "
                        f"N ≤ {MAX_GRID_POINTS}")
    s.add_argument("--ki", required=True, metavar="C:D:M", type=_grid_type("--ki", Q["ki"]),
                   help=f"K_I grid [Pa/(rad.s)], values in {Q['ki'].range_text()}, M ≤ {MAX_GRID_POINTS}")
    s.add_argument("--scene", default="disturbance", help="closed-loop scene (default disturbance)")
    s.add_argument("--workers", type=Q["workers"].argtype("--workers"), default=None, metavar="N",
                   help=Q["workers"].help() + " (default: all cores)")
    s.add_argument("--dask", default=None, metavar="ADDRESS",
                   help="run on the Dask scheduler at ADDRESS, or 'local' / 'local:N' for a local Dask cluster of "
                        "every core / N workers (needs the extra: pip install \"hydrogrip[dask]\")")
    s.add_argument("--chunk", type=Q["chunk"].argtype("--chunk"), default=None, metavar="N",
                   help=Q["chunk"].help() + " (default: ~2 tasks per worker)")
    s.add_argument("--t-end-s", dest="t_end", type=Q["t_end"].argtype("--t-end-s"), default=None, metavar="S",
                   help=Q["t_end"].help() + " (default: the scene's; must reach past the push)")
    s.add_argument("--push-n", type=Q["push"].argtype("--push-n"), default=None, metavar="N", help=Q["push"].help())
    from hydrogrip import scenes

    theta_ref = scenes.ARGS["theta_ref"].quantity  # the scenes' own declaration (simulate --theta-ref-deg)
    s.add_argument("--theta-ref-deg", type=theta_ref.argtype("--theta-ref-deg"), default=None, metavar="DEG",
                   help=theta_ref.help())
    _common_plant(s)
    s.add_argument("--out", required=True, metavar="DIR", help="output folder (sweep.csv, sweep.png, sweep.json)")
    add_force_flag(s)
    add_memory_flag(s)
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_alias(s, "--t-end", "--t-end-s")
    s.set_defaults(func=_sweep)

    d = subparsers.add_parser("demo", help="tune, then the disturbance scene with the tuned gains (plot, CSV)",
                              description="Tune the gains and run the vertical-disturbance scene with them.",
                              epilog=f"The demo owns its output folder: it writes {', '.join(DEMO_FILES)} and the "
                                     f"marker {DEMO_MARKER} (the files it wrote). Run again into the same folder, it "
                                     "replaces its own earlier output (a note on stderr); a file of those names it "
                                     "did not write (no marker) is refused as for every command (exit 2; --force "
                                     "replaces it). Other files in the folder are never touched.")
    d.add_argument("--out", default=default_out("demo"), metavar="DIR",
                   help=f"output folder (default {default_out('demo')}, created with its parents)")
    d.add_argument("--robust", choices=("default", "small", "none"), default="default",
                   help="robustness set of the tuning (default: default)")
    d.add_argument("--no-tune", action="store_true", help="use the recorded tuned gains instead of tuning")
    d.add_argument("--push-n", type=Q["push"].argtype("--push-n"), default=None, metavar="N",
                   help=Q["push"].help(20.0))
    add_force_flag(d)
    d.add_argument("--json", action="store_true", help="print one JSON object")
    d.add_argument("--quiet", action="store_true", help="no progress on stderr")
    d.set_defaults(func=_demo)


def _common_plant(p):
    from hydrogrip.dynamics.plant import PRESETS

    p.add_argument("--fidelity", default="standard", choices=list(PRESETS), help="fidelity rung (default standard)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="override one plant parameter (pump.K_leak=2e-13); repeatable")


def _params(args, levels: dict | None = None):
    """The plant parameters with the ``--set`` overrides; with ``levels`` (the run's component levels) a
    parameter only another level uses is refused (it would change nothing)."""
    from hydrogrip.cmdutil import refuse_unused
    from hydrogrip.dynamics.plant import PlantParams

    P = PlantParams()
    sets = parse_assignments(args.sets, "--set", "GROUP.NAME=VALUE")
    for name, raw in sets.items() if levels else ():
        refuse_unused(levels, name, f"--set {name}={raw}", component_flag=False)
    return P.with_overrides(sets) if sets else P


def _robust(name, angle_deg, mass):
    from hydrogrip.controllers.tuning import RobustSet

    return {"default": RobustSet(), "fixed-oil": RobustSet.fixed_oil(), "small": RobustSet.small(),
            "none": RobustSet.nominal_only(angle_deg, mass)}[name]




# ---------------------------------------------------------------------------------------------
#: default current-noise spec of ``tune`` with noisy sensors [% of the hold current] (issue 26's target)
DEFAULT_NOISE_PCT = 10.0


def run_tune(angle_deg, mass, rate_hz=1000.0, robust="default", schedule="auto", fidelity="standard",
             params=None, pm=60.0, gm=10.0, objective="crossover", structure="load-ff", overrides=None,
             noise_pct=None, progress=None, circuit=None):
    """Tune at (θ [deg], m [kg]) on the rung ``fidelity`` with component ``overrides`` (``{"sensors":
    "noisy"}``); ``noise_pct``: the current-noise spec [% of the hold current] (default
    :data:`DEFAULT_NOISE_PCT` with noisy sensors); ``progress``: a :class:`~hydrogrip.cmdutil.Progress` (the points
    of the robust set as they are linearised, then the design). Returns (model, TuneResult)."""
    from hydrogrip.closed_loop import STRUCTURE
    from hydrogrip.controllers.control_law import ControllerParams
    from hydrogrip.controllers.tuning import Specs, tune
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

    Q["theta_design"].check_display(angle_deg, "--angle-deg")
    Q["mass"].check_display(mass, "--mass-kg")
    Q["rate_hz"].check_display(rate_hz, "--rate-hz")
    if circuit is not None:   # a circuit file (--system): its pinned levels under the overrides
        fid = circuit.fidelity(fidelity, dict(overrides or {}, object="weight-contact"))
        model = circuit.model(fid, params or circuit.params())
    else:
        fid = Fidelity.named(fidelity, dict(overrides or {}, object="weight-contact"))
        model = PlantModel(fid, params or PlantParams())
    if noise_pct is None and fid.sensors == "noisy":
        noise_pct = DEFAULT_NOISE_PCT
    if noise_pct is not None and fid.sensors != "noisy":
        raise InputError("--max-current-noise-pct needs the noisy sensors (--component sensors=noisy): the other "
                         "levels have no noise")
    cp = ControllerParams(k_speed=STRUCTURE["k_speed"] if structure == "load-ff" else 0.0)
    rs = _robust(robust, angle_deg, mass)
    cb = None
    if progress is not None:
        progress.stage("building the plant and linearising the design point")

        def cb(done, total):
            if done == 0:
                progress.stage("linearising the robust set", total=total, unit="points")
            progress.callback(done, total)
            if done >= total:
                progress.stage("designing the gains and verifying the margins at every point")
    res = tune(model, theta=math.radians(angle_deg), mass=mass, robust=rs,
               specs=Specs(pm, gm, noise_pct), rate_hz=rate_hz, schedule=schedule, objective=objective,
               structure=structure, params=cp, progress=cb)
    return model, res


def _corner_run(scene: str, P, ovr: dict, **args):
    """Run a hold-and-push scene at a corner on its 240 mm ball; where the ball has no held rest there (a sphere of
    that size is carried by its pads' friction only: 20 kg has none at any bend, docs/paper_reproduction.md), on
    the paper's 20 kg object instead, the stack of plates of payload-test. Returns ``(metrics, object)``."""
    from hydrogrip import scenes
    from hydrogrip.dynamics.errors import HydrogripError
    from hydrogrip.scenes_grasp import PLATES

    try:
        return scenes.run(scene, params=P, overrides=ovr, **args).metrics, "ball"
    except HydrogripError as e:
        first = e
    try:
        return scenes.run(scene, params=P.with_overrides(PLATES), overrides=ovr, **args).metrics, "plates"
    except HydrogripError as e:
        raise HydrogripError(f"on the ball: {first}; on the plates: {e}") from None


def closed_loop_figures(model, res, angle_deg: float, mass: float, seed: int = 0, progress=None) -> dict:
    """The nonlinear closed loop with the tuned gains at the design point and at the worst corner of the
    robust set: the demo push (dip, recovery into 0.5° and 0.2°) and the shipped step (overshoot, peak
    voltage), each with its verdict."""
    from hydrogrip import scenes

    if res.schedule is not None:
        return {"skipped": "the design is a gain schedule; the scenes take one pair"}
    a = {"kp": res.angle.kp, "ki": res.angle.ki, "kp_p": res.pressure.kp, "ki_p": res.pressure.ki,
         "load_ff": 1.0 if res.structure == "load-ff" else 0.0, "k_speed": (res.params.k_speed if res.params else 0.0)}
    corners = {"design_point": (math.radians(angle_deg), mass, ())}
    w = res.verified.get("worst") if res.verified else None
    if w:
        corners["worst_corner"] = (w["theta"], w["mass"], tuple(w["spread"]))
    from hydrogrip.controllers.tuning import spread_values

    out = {}
    if progress is not None:
        progress.stage("closed-loop push and step runs", total=2 * len(corners), unit="runs")
    # the scenes run with their own default levels, and the tuned plant's sensors (the level it designed for)
    sens = {"sensors": model.fidelity.sensors} if model.fidelity.sensors != "ideal" else {}
    a["seed"] = int(seed)
    from hydrogrip.dynamics.plant import GRIPPER

    system = None if model.system is GRIPPER else model.system     # a circuit file's system (tune --system)
    for name, (th, m, spread) in corners.items():
        P = model.params
        ov = {k: v for k, v in spread_values(model, tuple(tuple(x) for x in spread)).items()
              if k != "object.m"}
        P = P.with_overrides(ov) if ov else P
        row = {"theta_deg": math.degrees(th), "mass_kg": m, "spread": [list(x) for x in spread]}
        if sens:
            row["sensors"] = sens["sensors"]
        try:
            sc = scenes.get("disturbance")
            ovr = dict(_levels(sc.default_overrides), **sens)
            d, row["object"] = _corner_run("disturbance", P, ovr, mass=m, theta_ref=th, system=system, **a)
            row.update(dip_deg=d["max_angle_deviation_deg"], recovery_s=d["recovery_time_s"],
                       recovery_fine_s=d["recovery_time_fine_s"], push_peak_voltage_v=d.get("peak_voltage_v"),
                       push_verdict=d["verdict"])
            for k in ("current_noise_rms_a", "current_noise_pct", "p_ref_noise_rms_mpa", "hold_current_a"):
                if k in d:
                    row[k] = d[k]
        except Exception as e:  # noqa: BLE001 - reported, not raised: a corner may have no held state
            row["push_verdict"] = f"not run: {e}"
        if progress is not None:
            progress.update()
        try:
            ovr = dict(_levels(scenes.get("step").default_overrides), **sens)
            s, row["step_object"] = _corner_run("step", P, ovr, mass=m, system=system, **a)
            row.update(step_overshoot_pct=s["overshoot_pct"], step_peak_voltage_v=s.get("peak_voltage_v"),
                       step_min_friction_margin_n=s["min_friction_margin_n"], step_verdict=s["verdict"])
        except Exception as e:  # noqa: BLE001
            row["step_verdict"] = f"not run: {e}"
        if progress is not None:
            progress.update()
        if name == "design_point":
            row.update(_linear_vs_nonlinear(model, res, th, m, a))
        out[name] = row
    return out


def _linear_vs_nonlinear(model, res, theta: float, mass: float, a: dict) -> dict:
    """The tuner's linear prediction of the demo push's dip beside the nonlinear dip on the *same* plant (the
    tuned rung and object level), so the two differ only by the linearisation."""
    from hydrogrip import scenes
    from hydrogrip.controllers.linearize import linear_push_dip

    ctrl = res.controller(model)
    push = float(scenes.get("disturbance").defaults["push"])
    dur = float(scenes.get("disturbance").defaults["push_duration"])
    out = {"linear_dip_deg": math.degrees(linear_push_dip(model, ctrl, theta, p=model.param_vector({"object.m": mass}),
                                                          push=push, duration=dur)),
           "linear_dip_note": "the linear model (hinge friction linearised at rest: the slope of its smooth tanh, "
                              "a stiff damper) against the nonlinear run on the same plant (nonlinear_dip_same_plant_deg)"}
    try:
        fid = model.fidelity.as_dict()
        from hydrogrip.dynamics.plant import GRIPPER

        d = scenes.run("disturbance", fidelity=model.fidelity.replace(object=fid["object"]), params=model.params,
                       mass=mass, theta_ref=theta, system=None if model.system is GRIPPER else model.system,
                       **a).metrics
        out["nonlinear_dip_same_plant_deg"] = d["max_angle_deviation_deg"]
    except Exception as e:  # noqa: BLE001 - reported beside the linear figure
        out["nonlinear_dip_same_plant_deg"] = f"not run: {e}"
    return out


def _levels(text) -> dict:
    """``"oil=air,sensors=lag"`` → dict."""
    return parse_assignments(text, "fidelity override", "COMPONENT=LEVEL") if text else {}


def _tune(args) -> int:
    outputs = Outputs(force=args.force)
    if args.plot:
        outputs.folder(args.plot, "--plot-dir", TUNE_PLOTS)
    from hydrogrip.dynamics.plant import Fidelity

    params = _params(args, Fidelity.named(args.fidelity, object="weight-contact").as_dict())
    circ = None
    if args.system:
        from hydrogrip.dynamics import circuit

        circ = circuit.load(args.system)
        sets = parse_assignments(args.sets, "--set", "GROUP.NAME=VALUE")
        params = circ.params(params)
        params = params.with_overrides(sets) if sets else params     # --set over the file
    bar = Progress("hydrogrip tune", quiet=args.quiet)
    with native_log("hydrogrip tune", show=not args.json) as (stream, held):
        bar.stream = stream
        model, res = run_tune(args.angle_deg, args.mass_kg, args.rate_hz, args.robust, args.schedule, args.fidelity,
                              params, args.pm_deg, args.gm_db, args.objective, args.structure,
                              overrides=parse_assignments(args.component, "--component"),
                              noise_pct=args.max_current_noise_pct, progress=bar, circuit=circ)
        if not args.no_closed_loop:
            res.closed_loop = closed_loop_figures(model, res, args.angle_deg, args.mass_kg, progress=bar)
    bar.stream = None
    out = res.summary()
    out.update(angle_deg=args.angle_deg, mass_kg=args.mass_kg, fidelity=args.fidelity, robust=args.robust,
               components=model.fidelity.as_dict())
    out["warnings"] = [] if out["feasible"] else [
        "no design meets the specs everywhere; showing the best compromise"
        + (f" (missed: {'; '.join(out['failed_specs'])})" if out.get("failed_specs") else "")]
    if args.plot:
        bar.stage("drawing bode.png, nyquist.png, step.png")
        with outputs.transaction():
            out["plots"] = tune_plots(model, res, math.radians(args.angle_deg), args.mass_kg, args.plot)
    bar.close()
    out["wall_tune_s"] = out.get("wall_s")
    out["wall_s"] = command_wall_s()   # the whole command (tuning, closed-loop runs, plots)
    if args.json:
        print(json.dumps(out, indent=1, default=_json_default))
    else:
        print(_tune_text(out))
        for w in out["warnings"]:
            print(f"warning: {w}")
    if not out["feasible"]:
        print("hydrogrip tune: warning: no design meets the specs everywhere; showing the best compromise",
              file=sys.stderr)
    return 0


#: the files ``tune --plot DIR`` writes
TUNE_PLOTS = ("bode.png", "nyquist.png", "step.png")


def _json_default(v):
    try:
        return float(v)
    except Exception:  # noqa: BLE001
        return str(v)


def _pole_tau(o: dict) -> float:
    """The time constant τ = −T/ln|z| [s] of the slowest closed-loop pole tune reports (inf at |z| ≥ 1)."""
    r = o.get("max_closed_loop_pole_radius")
    if not isinstance(r, float) or not 0.0 < r < 1.0:
        return float("inf")
    return -1.0 / (o["rate_hz"] * math.log(r))


def _tune_text(o: dict) -> str:
    lines = [f"design point      θ = {o['angle_deg']:g} deg, m = {o['mass_kg']:g} kg ({o['fidelity']} rung, "
             f"{o['rate_hz']:g} Hz, robust set '{o['robust']}': {o['n_points']} plants, {o['n_skipped']} skipped)",
             f"angle loop        kp = {o['kp']:.4g} Pa/rad, ki = {o['ki']:.4g} Pa/(rad.s)",
             f"  worst case      phase margin {o['phase_margin_deg']:.1f} deg, gain margin {o['gain_margin_db']:.1f} dB "
             f"(specs {o['spec_phase_margin_deg']:g} deg, {o['spec_gain_margin_db']:g} dB)",
             f"  crossover       {o['crossover_hz']:.3g} Hz at the design point, "
             f"{o['crossover_range_hz'][0]:.3g}–{o['crossover_range_hz'][1]:.3g} Hz over the set",
             f"  worst point     {o['worst_point']}",
             f"pressure loop     kp = {o['pressure_kp']:.4g} A/Pa, ki = {o['pressure_ki']:.4g} A/(Pa.s); "
             f"worst PM {o['pressure_phase_margin_deg']:.1f} deg, GM {o['pressure_gain_margin_db']:.1f} dB, "
             f"crossover {o['pressure_crossover_hz']:.3g} Hz",
             f"closed loop       {'stable' if o['closed_loop_stable'] else 'UNSTABLE'} at every point "
             f"(largest |pole| {o['max_closed_loop_pole_radius']:.6f}, τ {_pole_tau(o):.3g} s; docs/control.md: "
             f"the slow modes); specs met: {o['feasible']}",
             f"verification      python-control at {o.get('n_checked_python_control')} of {o['n_points']} plants "
             f"(fast margins off by up to {o.get('fast_vs_python_control_max_pm_difference_deg') or 0:.3g} deg)",
             f"wall time         {o['wall_s']:.1f} s"]
    if o.get("spec_current_noise_pct") is not None:
        n = o.get("noise", {})
        lines.insert(-1, f"current noise     linear worst {o.get('linear_current_noise_pct_worst') or float('nan'):.1f} % "
                         f"of the hold current (spec {o['spec_current_noise_pct']:g} %) at "
                         f"{n.get('linear_current_noise_worst_point', '?')}; binding: {n.get('binding', '?')}")
    dp = (o.get("closed_loop") or {}).get("design_point") or {}
    if isinstance(dp.get("linear_dip_deg"), float):
        nl = dp.get("nonlinear_dip_same_plant_deg")
        nl_text = f"{nl:.4g} deg nonlinear on the same plant" if isinstance(nl, float) else f"nonlinear {nl}"
        scene = dp.get("dip_deg")
        lines.insert(-1, f"push dip          {dp['linear_dip_deg']:.4g} deg linear (hinge friction linearised at rest, "
                         f"a stiff damper) against {nl_text}"
                         + (f"; {scene:.4g} deg in the disturbance scene" if isinstance(scene, float) else ""))
    if o.get("failed_specs"):
        lines.insert(-1, "specs missed      " + "; ".join(o["failed_specs"]))
    if "schedule" in o:
        sch = o["schedule"]
        lines.append("gain schedule     " + ", ".join(f"{t:.0f}°: kp {k:.3g}, ki {i:.3g}"
                                                      for t, k, i in zip(sch["theta_deg"], sch["kp"], sch["ki"])))
    if "plots" in o:
        lines.append("plots             " + ", ".join(o["plots"]))
    return "\n".join(lines)


def tune_plots(model, res, theta, mass, folder) -> list[str]:
    """Bode (angle and pressure loops, every plant of the set), Nyquist and step responses (design point)."""
    import control
    import numpy as np

    from hydrogrip.controllers.linearize import loops
    from hydrogrip.controllers.tuning import freq_response
    from hydrogrip.plotting import _mpl
    from hydrogrip.dynamics.simulate import write_atomic

    plt = _mpl()
    ctrl = res.controller(model)
    p = model.param_vector({"object.m": mass})
    lp = loops(model, ctrl, theta, p=p)
    f = np.logspace(-3, math.log10(0.999 * ctrl.params.rate_hz / 2), 600)
    paths = []

    def save(fig, name):
        path = os.path.join(folder, name)
        write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110), mode="wb")
        plt.close(fig)
        paths.append(path)

    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for col, (L, name) in enumerate(((lp.angle_loop, "angle loop L_θ = C_θ G_θ"),
                                     (lp.pressure_loop, "pressure loop L_p = C_p G_{i→Δp}"))):
        H = freq_response(L, f)
        ax[0, col].semilogx(f, 20 * np.log10(np.abs(H)), "C0")
        ax[0, col].axhline(0, color="0.5", lw=0.8)
        ax[1, col].semilogx(f, np.degrees(np.unwrap(np.angle(H))), "C0")
        ax[1, col].axhline(-180, color="0.5", lw=0.8)
        ax[0, col].set_title(name)
        ax[0, col].set_ylabel("|L| [dB]")
        ax[1, col].set_ylabel("∠L [deg]")
        ax[1, col].set_xlabel("frequency [Hz]")
        for a in ax[:, col]:
            a.grid(True, which="both", alpha=0.3)
    s = res.summary()
    fig.suptitle(f"θ = {math.degrees(theta):.0f}°, m = {mass:g} kg: kp = {s['kp']:.3g} Pa/rad, ki = {s['ki']:.3g} "
                 f"Pa/(rad·s); worst PM {s['phase_margin_deg']:.1f}°, GM {s['gain_margin_db']:.1f} dB")
    save(fig, "bode.png")

    fig, ax = plt.subplots(figsize=(6, 6))
    H = freq_response(lp.angle_loop, f)
    ax.plot(H.real, H.imag, "C0", label="L_θ(e^{jωT})")
    ax.plot(H.real, -H.imag, "C0", ls=":", lw=0.8)
    ax.plot([-1], [0], "r+", ms=12)
    circ = np.exp(1j * np.linspace(0, 2 * np.pi, 200))
    ax.plot(circ.real, circ.imag, color="0.7", lw=0.8)
    ax.set_xlim(-3, 2)
    ax.set_ylim(-3, 2)
    ax.set_aspect("equal")
    ax.grid(True, alpha=0.3)
    ax.set_title("Nyquist, angle loop (design point)")
    ax.legend()
    save(fig, "nyquist.png")

    T = np.arange(0, 5.0, ctrl.dt)
    sysc = lp.closed
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for inp, lab in (("theta_ref", "θ_ref step (1 rad, linear)"), ("d_P", "P_ref disturbance (1 Pa)")):
        r = control.step_response(sysc, T, input=sysc.input_labels.index(inp))
        y = np.asarray(r.outputs)
        th = y[sysc.output_labels.index("theta")].ravel()
        dp = y[sysc.output_labels.index("dp")].ravel()
        ax[0].plot(T, th, label=lab)
        ax[1].plot(T, dp, label=lab)
    ax[0].set_ylabel("θ [rad per unit]")
    ax[1].set_ylabel("Δp [Pa per unit]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend()
    ax[0].set_title("linear closed loop at the design point (discrete, ZOH)")
    save(fig, "step.png")
    return paths


# ---------------------------------------------------------------------------------------------
def _sweep(args) -> int:

    from hydrogrip.closed_loop import sweep_problem
    from hydrogrip.controllers.sweep import parse_range, sweep, table_csv
    from hydrogrip.dynamics.simulate import write_atomic

    outputs = Outputs(force=args.force)
    outputs.folder(args.out, "--out", ("sweep.csv", "sweep.png", "sweep.json"))
    if args.dask is not None:
        from hydrogrip.controllers.batch import parse_local_address

        require("dask.distributed", "sweep --dask")
        parse_local_address(args.dask)
    kp = parse_range(args.kp, "kp")
    ki = parse_range(args.ki, "ki")
    n_pairs = len(kp) * len(ki)
    if n_pairs > MAX_PAIRS:
        raise InputError(f"--kp × --ki: {len(kp)} × {len(ki)} = {n_pairs:.3g} gain pairs, above the "
                         f"{MAX_PAIRS:g} one sweep runs (each pair is a closed-loop simulation): use coarser grids")
    apply_memory_flag(args)
    check_memory(n_pairs, 32, f"sweep of {n_pairs} gain pairs", "use coarser grids")
    extra = {}
    if args.push_n is not None:
        extra["push"] = args.push_n
    if args.theta_ref_deg is not None:
        extra["theta_ref"] = math.radians(args.theta_ref_deg)
    from hydrogrip import scenes

    levels = scenes.fidelity_for(scenes.get(args.scene), args.fidelity).as_dict()
    problem = sweep_problem(args.scene, fidelity=args.fidelity, params=_params(args, levels), t_end=args.t_end,
                            **extra)
    if not problem.t_end > problem.t0:
        raise InputError(f"--t-end-s = {problem.t_end:g} s ends before the scene's event at {problem.t0:g} s "
                         f"(the push or the step): the sweep's ISE and recovery after it would describe nothing; "
                         f"valid: --t-end-s > {problem.t0:g} s")
    check_memory(problem.t_end * problem.limits.rate_hz, 64, "one closed-loop run of the sweep",
                 "shorten --t-end-s")
    rows, info = sweep(problem, kp, ki, workers=args.workers, dask_address=args.dask, chunk_size=args.chunk,
                       progress=not args.quiet)
    text = table_csv(rows)
    csv_path = os.path.join(args.out, "sweep.csv")
    png = os.path.join(args.out, "sweep.png")
    n_stable = sum(1 for r in rows if r["stable"])
    best = min((r for r in rows if r["stable"]), key=lambda r: r["ise_rad2_s"], default=None)
    warnings = [] if n_stable else ["no gain pair of the grid is stable: the heat map is empty"]
    summary = dict(info, wall_batch_s=info["wall_s"], wall_s=command_wall_s(), scene=args.scene, csv=csv_path,
                   png=png, n_stable=n_stable,
                   best=None if best is None else {k: best[k] for k in ("kp", "ki", "ise_rad2_s", "recovery_time_s")},
                   warnings=warnings)
    with outputs.transaction():  # CSV, heat map and JSON appear together, or none does
        write_atomic(csv_path, lambda f: f.write(text))
        sweep_heatmap(rows, kp, ki, png, title=f"{args.scene}: ISE of θ after the disturbance")
        write_atomic(os.path.join(args.out, "sweep.json"),
                     lambda f: json.dump(summary, f, indent=1, default=_json_default))
    print(f"{len(rows)} runs ({n_stable} stable) on {info['backend']} ({info['workers']} workers, {info['tasks']} tasks) "
          f"in {info['wall_s']:.1f} s -> {csv_path}, {png}")
    if best is not None:
        print(f"lowest ISE: kp = {best['kp']:.4g} Pa/rad, ki = {best['ki']:.4g} Pa/(rad.s), "
              f"ISE = {best['ise_rad2_s']:.3g} rad2.s, recovery {best['recovery_time_s']:.3g} s")
    for w in warnings:
        print(f"warning: {w}")
    return 0


def sweep_heatmap(rows, kp, ki, path, title=""):
    """Heat map of log10(ISE) over (K_P, K_I); unstable cells crossed."""
    import numpy as np

    from hydrogrip.dynamics.simulate import write_atomic
    from hydrogrip.plotting import _mpl

    plt = _mpl()
    Z = np.full((len(kp), len(ki)), np.nan)
    bad = np.zeros_like(Z, dtype=bool)
    for r in rows:
        i = int(np.argmin(np.abs(kp - r["kp"])))
        j = int(np.argmin(np.abs(ki - r["ki"])))
        Z[i, j] = math.log10(r["ise_rad2_s"]) if (r["stable"] and r["ise_rad2_s"] > 0) else np.nan
        bad[i, j] = not r["stable"]
    fig, ax = plt.subplots(figsize=(7, 5.5))
    im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label="log10 ISE [rad²·s]")
    for i, j in zip(*np.nonzero(bad)):
        ax.text(j, i, "×", ha="center", va="center", color="red", fontsize=14)
    ax.set_xticks(range(len(ki)), [f"{v:.3g}" for v in ki], rotation=45)
    ax.set_yticks(range(len(kp)), [f"{v:.3g}" for v in kp])
    ax.set_xlabel("K_I [Pa/(rad·s)]")
    ax.set_ylabel("K_P [Pa/rad]")
    ax.set_title(title + ("  (× unstable)" if bad.any() else ""))
    fig.tight_layout()
    write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110), mode="wb")
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------
#: what ``hydrogrip demo`` writes into its folder, and the marker that says it wrote them
DEMO_FILES = ("disturbance.png", "disturbance.csv")
DEMO_MARKER = ".hydrogrip-demo.json"


def _demo_owned(folder: str) -> tuple:
    """The files of ``DEMO_FILES`` an earlier demo wrote into ``folder`` (its marker lists them), else ()."""
    path = os.path.join(folder, DEMO_MARKER)
    try:
        with open(path, encoding="utf-8") as f:
            m = json.load(f)
    except (OSError, ValueError):
        return ()
    if not isinstance(m, dict) or m.get("written_by") != "hydrogrip demo":
        return ()
    return tuple(n for n in m.get("files", ()) if n in DEMO_FILES)


def _demo(args) -> int:
    from hydrogrip import scenes
    from hydrogrip import __version__
    from hydrogrip.closed_loop import TUNED
    from hydrogrip.dynamics.simulate import write_atomic
    from hydrogrip.plotting import plot_timeseries

    outputs = Outputs(force=args.force)
    owned = _demo_owned(args.out) if os.path.isdir(args.out) else ()
    replaced = [n for n in owned if os.path.exists(os.path.join(args.out, n))]
    outputs.folder(args.out, "--out", DEMO_FILES + (DEMO_MARKER,), parents=args.out == default_out("demo"),
                   replace=owned + (DEMO_MARKER,) if owned else ())
    if replaced and not args.force:
        print(f"hydrogrip demo: note: replacing the earlier demo output in {args.out} ({', '.join(replaced)}; "
              f"marker {DEMO_MARKER})", file=sys.stderr, flush=True)
    gains = dict(TUNED)
    tuned = None
    bar = Progress("hydrogrip demo", quiet=args.quiet)
    with native_log("hydrogrip demo", show=not args.json) as (stream, held):
        bar.stream = stream
        if not args.no_tune:
            _, res = run_tune(60.0, 2.0, robust=args.robust, progress=bar)
            tuned = res.summary()
            if res.schedule is not None:
                raise InputError("the tuner needed a gain schedule; the demo scene takes one pair (use --no-tune)")
            gains = {"kp": res.angle.kp, "ki": res.angle.ki, "kp_p": res.pressure.kp, "ki_p": res.pressure.ki}
            gains.update(load_ff=1.0 if res.structure == "load-ff" else 0.0, k_speed=res.params.k_speed)
        kw = dict(gains)
        if args.push_n is not None:
            kw["push"] = args.push_n
        bar.stage("disturbance scene", unit="% of the horizon")
        r = scenes.run("disturbance", progress=lambda d, e: bar.callback(100.0 * d / e if e else 100, 100), **kw)
    bar.stream = None
    png = os.path.join(args.out, "disturbance.png")
    csv_path = os.path.join(args.out, "disturbance.csv")
    marker = {"written_by": "hydrogrip demo", "version": __version__, "files": list(DEMO_FILES),
              "note": "hydrogrip demo replaces the files listed here when run again into this folder"}
    with outputs.transaction():  # the plot, the CSV and the marker appear together, or none does
        bar.stage("drawing the plot")
        plot_timeseries(r, png, title=f"disturbance: {r.metrics['push_n']:g} N push on the 2 kg ball at "
                                      f"{r.metrics['theta_ref_deg']:.0f}° (kp {gains['kp']:.3g}, ki {gains['ki']:.3g})")
        bar.stage("writing the CSV", total=len(r.result.t), unit="rows")
        write_atomic(csv_path, lambda f: _write_csv(f, r, progress=bar.callback))
        write_atomic(os.path.join(args.out, DEMO_MARKER), lambda f: json.dump(marker, f, indent=1))
    bar.close()
    warnings = list(r.warnings) + ([] if tuned is None or tuned["feasible"] else
                                   ["no tuned design meets the specs everywhere; the demo runs the best compromise"])
    out = {"gains": gains, "tuned": tuned, "metrics": r.metrics_display(), "plot": png, "csv": csv_path,
           "replaced": replaced, "wall_s": command_wall_s(), "warnings": warnings}
    if args.json:
        print(json.dumps(out, indent=1, default=_json_default))
    else:
        m = r.metrics
        print(f"gains             kp = {gains['kp']:.4g} Pa/rad, ki = {gains['ki']:.4g} Pa/(rad.s); pressure loop "
              f"{gains['kp_p']:.3g} A/Pa, {gains['ki_p']:.3g} A/(Pa.s)" + ("" if tuned else " (recorded)"))
        if tuned:
            print(f"margins           PM {tuned['phase_margin_deg']:.1f} deg, GM {tuned['gain_margin_db']:.1f} dB "
                  f"(worst case), crossover {tuned['crossover_hz']:.3g} Hz")
        print(f"push              {m['push_n']:g} N from {scenes.get('disturbance').defaults['push_start']:g} s for "
              f"{scenes.get('disturbance').defaults['push_duration']:g} s at θ_ref = {m['theta_ref_deg']:.1f} deg")
        for k in ("max_angle_deviation_deg", "final_angle_error_deg", "recovery_time_s", "dp_before_push_mpa",
                  "peak_dp_mpa", "pressure_limit_hit", "min_friction_margin_n", "ise_rad2_s"):
            print(f"{k:<26}{m[k]:.4g}" if not isinstance(m[k], bool) else f"{k:<26}{m[k]}")
        print(f"files             {png}, {csv_path}  ({out['wall_s']:.1f} s)")
        for w in warnings:
            print(f"warning: {w}")
    return 0


def _write_csv(f, r, progress=None):
    """Trajectory columns (display units, temperatures in degC) plus the controller's θ_ref, P_ref, i_cmd."""
    import numpy as np

    from hydrogrip.dynamics import units
    from hydrogrip.dynamics.fileio import celsius_columns, write_csv

    cols = r.result.columns(display=True)
    for name, (vals, unit) in r.extra.items():
        du = units.display_unit(unit)
        cols.append((f"ctrl.{name} [{du}]", units.from_si(np.asarray(vals), du)))
    write_csv(f, celsius_columns(cols), progress=progress)
