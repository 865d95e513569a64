"""``hydrogrip optimize`` and ``hydrogrip calibrate``: design optimisation with IPOPT and parameter estimation.

``optimize`` solves a design problem of :mod:`hydrogrip.design` (static model, exact derivatives) from the
paper's design, prints the baseline and the optimum and writes plots; ``calibrate`` fits chosen plant
parameters to a measured trace by single shooting and Levenberg–Marquardt (:mod:`hydrogrip.calibrate`).
Progress goes to stderr, results to stdout. Bad input: one line naming the flag, its unit and range, exit 2,
before any work.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from hydrogrip.cmdutil import Progress, add_force_flag
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.quantities import QUANTITIES as Q

__all__ = ["OPTIMIZE_PLOTS", "CALIBRATE_PLOTS", "register", "problem_from_args", "run_optimize", "run_calibrate"]


def _bounds(text):
    """``gripper.a=3mm:8mm,pump.D_r=0.1:0.5`` (values in the variable's display unit unless a unit is given)."""
    from hydrogrip.design import VARIABLES
    from hydrogrip.dynamics.parameters import ParameterError, parse_value
    out = {}
    for item in [s for s in (text or "").split(",") if s.strip()]:
        if "=" not in item or ":" not in item:
            raise InputError(f"--bounds '{item}': write NAME=LOW:HIGH (e.g. gripper.a=3:8 in mm)")
        k, v = (s.strip() for s in item.split("=", 1))
        if k not in VARIABLES:
            raise InputError(f"--bounds: unknown design variable '{k}' (valid: {', '.join(VARIABLES)})")
        var = VARIABLES[k]
        lo_s, hi_s = (s.strip() for s in v.split(":", 1))
        try:
            conv = [parse_value(x if any(c.isalpha() for c in x.replace("e", "")) else f"{x} {var.display}",
                                var.unit, f"--bounds {k}") for x in (lo_s, hi_s)]
        except ParameterError as e:
            raise InputError(str(e)) from None
        out[k] = tuple(conv)
    return out


#: the figures each command writes into --plot-dir
OPTIMIZE_PLOTS = ("design_sweeps.png", "design_payload.png")
CALIBRATE_PLOTS = ("calibration_fit.png",)


def _check_out_dir(flag, path, names=(), force=False):
    """The shared output-folder rule (:class:`~hydrogrip.dynamics.fileio.Outputs`): checked before any work;
    a figure that exists already is replaced only with ``--force``."""
    if path is not None:
        from hydrogrip.dynamics.fileio import Outputs

        Outputs(force=force).folder(path, flag, names)


def register(subparsers) -> None:
    from hydrogrip.design import OBJECTIVES, OIL_LEVELS, PAPER_SAFETY_FACTOR, VARIABLES
    p = subparsers.add_parser(
        "optimize", help="gradient-based design optimisation (CasADi + IPOPT) on the static model",
        description="Optimise the gripper's design on the paper's static model with IPOPT and exact "
                    "derivatives, starting from the paper's design, under the pressure cap (4 MPa), the "
                    "stresses of the fingertip cap, hinge and tube (the paper's FEM table scaled with a, b, d) "
                    "times a safety factor, the motor's continuous current and winding temperature at the hold, "
                    "the plant's oil budget (compression with air, a reservoir margin) at every angle, the tube "
                    "geometry and stretch, and the friction condition on a grid of angles and masses; the "
                    "max-payload optimum is then checked in the plant (steady states at every angle) and in the "
                    "payload-test scene. See docs/design.md.",
        epilog="Design variables (--vary, default bounds): " + "; ".join(
            f"{v.name} [{v.display}] {v.description}" for v in VARIABLES.values())
               + "; w (joint weights, each in [-0.5, 1], sum 1). JSON (--json): the objective's pressure "
                 "(pressure_mpa), baseline/optimum objective and design in display units (unit in the key), "
                 "stresses and margins, pressure limits, plant_check and dynamic_check, kkt report, iterations. "
                 "Exit 2 on bad input and when IPOPT finds the problem infeasible (the limits cannot be met); "
                 "exit 1 when IPOPT does not converge; the status in one line on stderr.")
    p.add_argument("--objective", default="max-payload", choices=OBJECTIVES,
                   help="what to optimise (default max-payload: the smallest max payload over the angle range)")
    p.add_argument("--vary", default="gripper.a,gripper.b,gripper.d", metavar="NAMES",
                   help="comma-separated design variables (default gripper.a,gripper.b,gripper.d)")
    p.add_argument("--bounds", default="", metavar="NAME=LO:HI,...",
                   help="replace default bounds, values in the variable's display unit (gripper.a=3:9)")
    qp = Q["design_pressure"]
    p.add_argument("--pressure-mpa", type=qp.argtype("--pressure-mpa"), default=2.0, metavar="MPA",
                   help=f"pump pressure of max-payload [MPa], valid range {qp.range_text()} and at most "
                        "--p-max-mpa (default 2)")
    p.add_argument("--p-max-mpa", type=qp.argtype("--p-max-mpa"), default=4.0, metavar="MPA",
                   help="admissible pressure: " + qp.help(4.0) + " (4: the paper's FEM check)")
    p.add_argument("--masses-kg", type=Q["design_mass"].listtype("--masses-kg"), default="2,6,10", metavar="KG,...",
                   help=f"masses [kg] in {Q['design_mass'].range_text()}: targets of min-pressure/hold-*/grasp-area (the first), "
                        "and masses that must stay graspable for max-payload (default 2,6,10)")
    p.add_argument("--angle-range-deg", type=Q["design_angle"].listtype("--angle-range-deg", n=2), default="40,70",
                   metavar="LO,HI",
                   help=f"angle range [deg], LO ≤ HI, each in {Q['design_angle'].range_text()} (default 40,70)")
    p.add_argument("--n-angles", type=Q["n_angles"].argtype("--n-angles"), default=7, metavar="N",
                   help=Q["n_angles"].help(7))
    p.add_argument("--w", default="fem", metavar="W", help="joint weights of the design: fem (default), uniform, "
                                                            "or n_s numbers (--w=-0.2,0,...)")
    p.add_argument("--multistart", type=Q["multistart"].argtype("--multistart"), default=0, metavar="N",
                   help=Q["multistart"].help(0))
    p.add_argument("--grid", type=Q["grid"].argtype("--grid"), default=None, metavar="N",
                   help="verify with an N×N closed-form grid on every two-variable slice: "
                        + Q["grid"].help() + " (default: no grid)")
    p.add_argument("--safety-factor", type=Q["safety_factor"].argtype("--safety-factor"), default=PAPER_SAFETY_FACTOR,
                   metavar="S",
                   help="S in S x stress <= strength for the cap, hinge (A5052 260 MPa) and tube (NBR 12.7 MPa), "
                        f"valid range {Q['safety_factor'].range_text()} (default {PAPER_SAFETY_FACTOR:.4g}: the paper's margin, which admits "
                        "its own finger up to exactly 4 MPa)")
    p.add_argument("--reservoir-margin-cm3", type=Q["reservoir_margin"].argtype("--reservoir-margin-cm3"), default=1.0,
                   metavar="CM3",
                   help=Q["reservoir_margin"].help(1.0))
    p.add_argument("--oil", default="air", choices=OIL_LEVELS,
                   help="oil level of the oil budget's compression (default air, the scenes' level)")
    p.add_argument("--pareto-mpa", default=None, metavar="MPA,...",
                   type=Q["design_pressure"].listtype("--pareto-mpa"),
                   help="max-payload only: also solve at these pump pressures [MPa], each in "
                        f"{Q['design_pressure'].range_text()} and at most --p-max-mpa, for the front of "
                        "payload against hold current (JSON 'pareto'; design_pareto.png with --plot-dir); the "
                        "paper's pressures 2, 3, 3.5 MPa are added")
    p.add_argument("--no-plant-check", action="store_true",
                   help="skip the optimum's checks in the plant (steady states) and in the payload-test scene")
    p.add_argument("--plot-dir", default=None, metavar="DIR",
                   help="write design_sweeps.png and design_payload.png (and design_pareto.png) there")
    add_force_flag(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run_optimize)

    c = subparsers.add_parser(
        "calibrate", help="estimate plant parameters from a measured trace (single shooting, CVODES "
                          "sensitivities, Levenberg-Marquardt)",
        description="Fit chosen plant parameters to a trace (CSV with 't [s]' and 'name [unit]' columns, "
                    "as written by 'hydrogrip simulate --out') by single shooting: CVODES with forward "
                    "sensitivities on the CasADi plant of the scene and Levenberg-Marquardt with exact "
                    "derivatives. Before the solve, the Fisher information at the start values decides which "
                    "parameters the trace can identify; after it, a chi-square and a Ljung-Box test of the "
                    "residuals decide the misfit warning. Prints the estimates with 95 % intervals, their "
                    "correlations and the residual RMS. See docs/calibration.md.",
        epilog="Empty cells are samples not taken (gaps are fine); NaN, non-increasing time, missing "
               "columns or units of the wrong dimension are an error (exit 2). The memory of the fit is "
               "estimated before the trace is read; an over-long trace is refused (exit 2) unless "
               "--decimate or --window shortens it. Exit 3: no parameter is identifiable (the verdict is "
               "printed).")
    c.add_argument("--data", required=True, metavar="FILE.csv", help="the measured trace")
    c.add_argument("--scene", default="free-bending", metavar="SCENE",
                   help="scene whose plant (fidelity, object) and input schedule the trace comes from")
    c.add_argument("--estimate", required=True, metavar="NAMES",
                   help="comma-separated plant parameters GROUP.NAME (pump.K_leak,oil.alpha0)")
    c.add_argument("--outputs", default=None, metavar="NAMES",
                   help="outputs to fit (default: theta, dp, omega, motor.current where present)")
    c.add_argument("--fidelity", default=None, metavar="RUNG", help="model rung (default: the scene's)")
    c.add_argument("--system", default=None, metavar="FILE.toml",
                   help="a circuit file: fit that system instead of the built-in gripper")
    c.add_argument("--set", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="other parameter values (with units), repeatable")
    c.add_argument("--noise", default=None, metavar="OUTPUT=SIGMA,...",
                   help="the sensors' noise levels (standard deviations, with units: theta=0.2deg,dp=10kPa); "
                        "default: estimated from the data's second differences, then from the residuals")
    c.add_argument("--decimate", type=Q["decimate"].argtype("--decimate"), default=1, metavar="N",
                   help=Q["decimate"].help(1) + " (inputs are read at every row)")
    c.add_argument("--window", default=None, metavar="T0:T1",
                   help="fit only the rows with T0 <= t <= T1 [s] (the window must start at rest)")
    c.add_argument("--on-unidentifiable", choices=("drop", "stop"), default="drop",
                   help="drop (default): fix the parameters the trace cannot identify at their start values "
                        "and fit the others; stop: report the verdict without a fit")
    qr = Q["rtol_fit"]
    c.add_argument("--rtol", type=qr.argtype("--rtol"), default=1e-8, metavar="R", help=qr.help(1e-8))
    c.add_argument("--max-iter", type=Q["max_iter"].argtype("--max-iter"), default=100, metavar="N",
                   help=Q["max_iter"].help(100))
    qh = Q["h_max"]
    c.add_argument("--h-max-s", type=qh.argtype("--h-max-s"), default=0.05, metavar="S",
                   help="of the former multiple-shooting fit: " + qh.help(0.05)
                        + "; accepted for old scripts, no effect on the single-shooting fit")
    c.add_argument("--profile", action="store_true",
                   help="profile-likelihood intervals (each end found by refitting the other parameters) "
                        "instead of the Wald intervals, for problems far from linear; the JSON gives both")
    c.add_argument("--plot-dir", default=None, metavar="DIR", help="write calibration_fit.png there")
    add_force_flag(c)
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    from hydrogrip.cmdutil import add_memory_flag
    add_memory_flag(c)
    c.set_defaults(func=run_calibrate)


def problem_from_args(args):
    from hydrogrip.design import DesignProblem
    from hydrogrip.dynamics.plant import PlantParams
    from hydrogrip.dynamics.static_model import joint_weights
    from hydrogrip.dynamics.parameters import ParameterError
    # the numbers were checked while parsing, each against its declaration (dynamics/quantities.py)
    lo, hi = args.angle_range_deg
    masses = tuple(float(m) for m in args.masses_kg)
    try:
        w = tuple(joint_weights(args.w))
    except ParameterError as e:
        raise InputError(f"--w: {e}") from None
    vary = tuple(s.strip() for s in args.vary.split(",") if s.strip())
    for flag, v in (("--safety-factor", args.safety_factor), ("--reservoir-margin-cm3", args.reservoir_margin_cm3)):
        if not math.isfinite(v):
            raise InputError(f"{flag} = {v:g}: a finite number expected")
    return DesignProblem(objective=args.objective, vary=vary, bounds=_bounds(args.bounds),
                         pressure=args.pressure_mpa * 1e6, p_max=args.p_max_mpa * 1e6, masses=masses,
                         theta_range=(math.radians(lo), math.radians(hi)), n_theta=args.n_angles,
                         safety_factor=args.safety_factor, reservoir_margin=args.reservoir_margin_cm3 * 1e-6,
                         oil_level=args.oil, plant=PlantParams(w=w))


def _pareto_pressures(args, prob):
    """--pareto-mpa: pressures [Pa] in (0, p-max], with the paper's 2, 3, 3.5 MPa added (those within p-max)."""
    from hydrogrip.design import PAPER_PRESSURES
    if args.pareto_mpa is None:
        return None
    if prob.objective != "max-payload":
        raise InputError("--pareto-mpa: the front is of the max-payload objective (use --objective max-payload)")
    vals = args.pareto_mpa
    above = [v for v in vals if v > args.p_max_mpa]
    if above:
        raise InputError(f"--pareto-mpa = {above[0]:g} MPa is above --p-max-mpa = {args.p_max_mpa:g} MPa; "
                         f"valid range {Q['design_pressure'].range_text()} and at most --p-max-mpa")
    out = sorted({round(v * 1e6, 3) for v in vals} | {p for p in PAPER_PRESSURES if p <= prob.p_max})
    if len(out) > 20:
        raise InputError(f"--pareto-mpa: at most 20 pressures (got {len(out)} with the paper's)")
    return out


def run_optimize(args) -> int:
    from hydrogrip import design
    if args.pressure_mpa > args.p_max_mpa:
        raise InputError(f"--pressure-mpa = {args.pressure_mpa:g} MPa is above --p-max-mpa = {args.p_max_mpa:g} MPa; "
                         "valid range (0, --p-max-mpa]")
    from hydrogrip.cmdutil import native_log
    prob = problem_from_args(args)
    pressures = _pareto_pressures(args, prob)
    _check_out_dir("--plot-dir", args.plot_dir, OPTIMIZE_PLOTS + (("design_pareto.png",) if pressures else ()),
                   args.force)
    with native_log("hydrogrip optimize", show=not args.json) as (stream, held):
        res = design.optimize(prob, multistart=args.multistart, grid=args.grid or 0,
                              progress_stream=None if args.quiet else (stream or sys.stderr))
        fail = res.failure()
        if fail is None and prob.objective == "max-payload" and not args.no_plant_check:
            res.plant_check = design.operating_check(prob, res.optimum_design, payload=res.optimum_objective)
            res.dynamic_check = design.dynamic_check(prob, res.optimum_design, res.optimum_objective, prob.pressure)
        front = design.pareto(prob, pressures) if (pressures and fail is None) else None
    out = res.as_dict()
    if held["lines"]:
        out["native_log"] = held["lines"]
    out["warnings"] = _check_warnings(res)
    if front is not None:
        out["pareto"] = front
    if args.plot_dir and fail is None:
        bar = Progress("hydrogrip optimize", quiet=args.quiet, delay=0.0)
        bar.stage("drawing the design plots")
        out["plots"] = design.plots(res, args.plot_dir)
        if front is not None:
            import os
            out["plots"].append(design.pareto_plot(front, os.path.join(args.plot_dir, "design_pareto.png")))
        bar.close()
    if args.json:
        print(json.dumps(out, allow_nan=False, default=_json_default))
    if fail is not None:
        code, msg = fail
        if code == 2:
            raise InputError(msg)
        print(f"hydrogrip optimize: error: {msg}", file=sys.stderr)
        return code
    if args.json:
        return 0
    u = out["objective_unit"]
    opt = out["optimum"]
    print(f"objective         {out['objective_name']} ({out['sense']}) [{u}] at {_f(out['pressure_mpa'])} MPa")
    print(f"paper's design    {_f(out['baseline']['objective'])} {u}  {_design_text(out['baseline']['design'])}")
    print(f"optimum           {_f(opt['objective'])} {u}  {_design_text(opt['design'])}")
    print(f"IPOPT             {out['kkt']['status']}, {out['iterations']} iterations, constraint violation "
          f"{out['kkt']['constraint_violation']:.2g}")
    print("active            " + "; ".join(opt["active_constraints"]))
    if opt.get("stress"):
        print(f"stresses          at {_f(opt['hold_pressure_mpa'])} MPa, safety factor {out['safety_factor']:.4g}: "
              + "; ".join(f"{k} {v['stress_mpa']:.4g} of {v['strength_mpa']:g} MPa ({v['material']}, margin "
                          f"{v['margin_mpa']:.3g} MPa)" for k, v in opt["stress"].items()))
    print(f"pressure limit    {_f(opt['pressure_limit_mpa'])} MPa (paper's design {_f(out['baseline']['pressure_limit_mpa'])} MPa)")
    print(f"reservoir         {_f(opt['reservoir_left_unloaded_cm3'])} cm3 left unloaded at the top angle, "
          f"{_f(opt.get('reservoir_left_at_holds_min_cm3'))} cm3 at the worst hold (margin "
          f"{out['reservoir_margin_cm3']:g} cm3, oil {out['oil_level']})")
    pc = opt.get("plant_check")
    if pc is not None:
        bad = [p for p in pc["points"] if not p["ok"]]
        print(f"plant check       {len(pc['points']) - len(bad)}/{len(pc['points'])} steady states found "
              f"({pc['rung']} rung; least oil left {_f(pc['reservoir_min_cm3'])} cm3)"
              + (f"; first failure: {bad[0]['error']}" if bad else ""))
    dc = opt.get("dynamic_check")
    if dc is not None:
        verdict = "—" if dc["held"] is None else ("held" if dc["held"] else "DROPPED")
        print(f"dynamic check     {dc['scene']}: {verdict} ({dc['mass_kg']:.4g} kg at {dc['dp_mpa']:.4g} MPa)"
              + (f"; {dc['reason']}" if dc.get("reason") else ""))
    for r in out.get("pareto", []):
        print(f"pareto            {r['pressure_mpa']:g} MPa, hold {r['hold_current_a']:.3g} A / {r['hold_power_w']:.3g} W: "
              f"paper {_f(r['paper_kg'])} kg, optimum {_f(r['optimum_kg'])} kg")
    for p in out.get("plots", []):
        print(f"plot              {p}")
    for w in out["warnings"]:
        print(f"warning           {w}")
    return 0


def _check_warnings(res) -> list[str]:
    """The optimum's checks that did not pass: a plant steady state refused, a scene that dropped the payload."""
    out = []
    pc, dc = res.plant_check, res.dynamic_check
    if pc is not None and not pc["all_ok"]:
        bad = [p for p in pc["points"] if not p["ok"]]
        out.append(f"the plant has no steady state at {len(bad)} of {len(pc['points'])} points of the optimum "
                   f"(first: {bad[0]['oil']} oil, object {bad[0]['object']}, {bad[0]['theta_deg']:.1f} deg: "
                   f"{bad[0]['error']})")
    if dc is not None and dc["held"] is False:
        out.append(f"{dc['scene']} dropped the optimum's payload ({dc['mass_kg']:.4g} kg at {dc['dp_mpa']:.4g} MPa)")
    return out


def _f(v):
    return "—" if v is None else f"{v:.5g}"


def _design_text(d):
    return ", ".join(f"{k} = {v if isinstance(v, list) else f'{v:.5g}'}" for k, v in d.items())


def _json_default(v):
    import numpy as np
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(type(v))


def _calib_window(text):
    if text is None:
        return None
    parts = str(text).split(":")
    try:
        t0, t1 = (float(v) for v in parts)
    except ValueError:
        raise InputError(f"--window '{text}': write T0:T1 in s (e.g. 0:10)") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1):
        raise InputError(f"--window '{text}': T0 and T1 [s] must be finite with 0 <= T0 < T1")
    return (t0, t1)


def _calib_noise(text, model):
    from hydrogrip.dynamics.parameters import ParameterError, parse_assignments, parse_value
    if not text:
        return None
    out = {}
    for name, raw in parse_assignments(text, "--noise", "OUTPUT=SIGMA").items():
        if name not in model.output_names:
            raise InputError(f"--noise: the model has no output '{name}' (it has: {', '.join(model.output_names)})")
        try:
            v = parse_value(raw, model.unit("y", name), f"--noise {name}")
        except ParameterError as e:
            raise InputError(str(e)) from None
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"--noise {name} = {raw}: the noise level must be > 0 ({model.unit('y', name)})")
        out[name] = v
    return out


def run_calibrate(args) -> int:
    from hydrogrip import calibrate as cal_mod
    from hydrogrip import scenes
    from hydrogrip.cmdutil import apply_memory_flag
    from hydrogrip.dynamics.fileio import Outputs
    from hydrogrip.dynamics.parameters import parse_assignments
    from hydrogrip.dynamics.plant import PlantParams
    from hydrogrip.dynamics.quantities import memory_limit_gb
    window = _calib_window(args.window)
    outputs_w = Outputs(force=args.force)      # every output path checked before any work
    if args.plot_dir:
        outputs_w.folder(args.plot_dir, "--plot-dir", ("calibration_fit.png",))
    apply_memory_flag(args)
    sc = scenes.get(args.scene)
    circ = None
    if args.system:   # a circuit file: its parameters under --set, its pinned levels, its system
        from hydrogrip.dynamics import circuit

        circ = circuit.load(args.system)
    params = circ.params() if circ is not None else PlantParams()
    params = params.with_overrides(parse_assignments(args.set, "--set"))
    a, params = scenes.resolve_args(sc, {}, params)
    model = scenes.build_model(sc, args.fidelity, circ.pinned if circ is not None else None, params,
                               circ.system() if circ is not None else None)
    estimate = [s.strip() for s in args.estimate.split(",") if s.strip()]
    for name in estimate:
        if name not in model.param_names:
            raise InputError(f"--estimate: the model has no parameter '{name}' (it has: {', '.join(model.param_names)})")
    outputs = [s.strip() for s in args.outputs.split(",") if s.strip()] if args.outputs else None
    noise = _calib_noise(args.noise, model)
    # the memory of the fit, estimated from the file's size before its values are read
    shape = cal_mod.trace_shape(args.data)
    fit_out = outputs or [o for o in ("theta", "dp", "omega", "motor.current")
                          if o in shape["columns"] and o in model.output_names]
    used = [c for c in shape["columns"] if c in fit_out or c in model.input_names]
    rows = shape["rows"]
    span = shape["t_last"] - shape["t_first"]
    if window is not None and math.isfinite(span) and span > 0:
        frac = max(0.0, min(window[1], shape["t_last"]) - max(window[0], shape["t_first"])) / span
        rows = int(math.ceil(rows * frac)) + 1
    points = int(math.ceil(rows / args.decimate)) + 1
    need = rows * (1 + len(used)) * 8 + cal_mod.fit_memory_bytes(points, model.n_states, max(len(fit_out), 1),
                                                                  len(estimate))
    limit = memory_limit_gb() * 1e9
    if need > limit:
        n_ok = max(int(points * limit / need), 1)
        raise InputError(f"--data '{args.data}': the fit of {points} samples × {len(estimate)} parameters "
                         f"({model.n_states} states, {len(fit_out)} outputs) would need about {need / 1e9:.3g} GB, "
                         f"above the memory limit of {limit / 1e9:g} GB; fit at most about {n_ok} samples "
                         f"(--decimate {int(math.ceil(args.decimate * points / n_ok))} or a shorter --window "
                         "T0:T1) or raise the limit with --max-memory-gb")
    trace = cal_mod.read_trace(args.data, columns=set(used),
                               window=window, decimate=args.decimate, inputs=tuple(model.input_names))
    sched = None
    if not any(n in trace.columns for n in model.input_names) and sc.setup is not None:
        _, sched = sc.setup(model, a)
    cal = cal_mod.Calibration(model, trace, estimate, outputs=outputs, schedule=sched, noise=noise,
                              rtol=args.rtol, max_iter=args.max_iter, on_unidentifiable=args.on_unidentifiable,
                              profile=args.profile)
    if cal.memory_bytes > limit:   # the exact count (input steps add time points), still before any work
        raise InputError(f"--data '{args.data}': the fit of {cal.t.size} time points would need about "
                         f"{cal.memory_bytes / 1e9:.3g} GB, above the memory limit of {limit / 1e9:g} GB "
                         "(--decimate, --window or --max-memory-gb)")
    res = cal.solve(None if args.quiet else sys.stderr)
    out = res.as_dict()
    out["trace"] = {"rows_read": trace.rows_read, "rows_fitted": int(trace.t.size), "decimate": args.decimate,
                    "window_s": list(window) if window else None}
    if args.plot_dir and res.verdict == "fitted":
        bar = Progress("hydrogrip calibrate", quiet=args.quiet, delay=0.0)
        bar.stage("drawing calibration_fit.png")
        with outputs_w.transaction():
            out["plots"] = cal_mod.plots(cal, res, args.plot_dir)
        bar.close()
    if args.json:
        print(json.dumps(out, allow_nan=False, default=_json_default))
        return 0 if res.verdict == "fitted" else 3
    if res.verdict != "fitted":
        print("verdict              unidentifiable: no parameter can be fitted from this trace")
    for name, e in out["estimates"].items():
        if e["fixed"]:
            ci = "fixed at its start value (unidentifiable)"
        else:
            ci = ("unidentifiable" if e["ci95"][0] is None or e["ci95"][1] is None else
                  f"95 % [{e['ci95'][0]:.4g}, {e['ci95'][1]:.4g}] ({e['interval']})")
        print(f"{name:<20} {e['value']:.5g} {e['unit']}  {ci}")
    if out["residual_rms"]:
        print("residual RMS         " + ", ".join(f"{k} = {v:.3g}" for k, v in out["residual_rms"].items()))
    mf = out["misfit"]
    if mf:
        print(f"misfit tests         chi2/dof = {mf['chi2_per_dof']:.4g} (p = {mf['p_value_chi2']:.3g}), "
              f"Ljung-Box p = {mf['ljung_box']['p_value']:.3g}")
    if out["unidentifiable"]:
        print("unidentifiable       " + ", ".join(out["unidentifiable"]))
    for w in out["warnings"]:
        print(f"warning              {w}")
    for p in out.get("plots", []):
        print(f"plot                 {p}")
    return 0 if res.verdict == "fitted" else 3
