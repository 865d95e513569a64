"""``hydrogrip export-fmu`` and ``hydrogrip check-fmu``: FMUs of the plant and the controller.

``export-fmu``  builds a self-contained FMU (FMI 2.0 or 3.0; model exchange + co-simulation for the
                plant, co-simulation for the controller) from the assembled CasADi model: generated C,
                hydrogrip's generic FMI layer, compiled by gcc, sources included. No Python at run time.
``check-fmu``   validates an FMU with fmpy, simulates it (model exchange with fmpy's CVODE and
                co-simulation with the FMU's own solver) and compares it with the native simulation of
                the same scene; for a controller FMU it replays the native closed loop of the
                ``disturbance`` scene through the FMU's law.

Errors a user can fix print one line on stderr and exit 2.
"""

from __future__ import annotations

import argparse
import json
import math

from hydrogrip.cmdutil import Progress, add_alias, add_force_flag, add_memory_flag, apply_memory_flag, native_log
from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.fileio import Outputs
from hydrogrip.dynamics.quantities import QUANTITIES as Q
from hydrogrip.dynamics.quantities import check_memory
from hydrogrip.dynamics.parameters import parse_assignments

__all__ = ["register", "export_handler", "check_handler"]

#: controller flag destinations (the flags and their ranges come from the scene arguments)
_DEST = {"kp": "kp", "ki": "ki", "kp_p": "pressure_kp", "ki_p": "pressure_ki", "rate_hz": "rate_hz",
         "p_limit": "p_limit_mpa", "allow_above_fem": "allow_above_fem"}

_EXPORT_EPILOG = """\
Plant FMU variables (only what the chosen levels use): inputs i_cmd [A] (u [V] with --component
motor=rl), F_d [N] with an object, F_h [N] with n fingers; outputs theta [rad], p_high, p_low, dp [Pa],
omega [rad/s], slip_margin [N] with an object; the model parameters the levels use, by their model names
(object.m, pump.K_leak, ...); solver.rtol/atol/max_step/init_timeout for co-simulation; init (steady-state:
the stable rest state for the parameters and inputs set, by the native rest-state rule, also when read in
initialisation mode; start-values) and its Integer twin init_mode (0 = as init) for masters that set no
enumerations. Log categories: logEvents, logStatusError, logStatusDiscard, logSolver. Start values: the model's rest state at
zero command (--start-theta-deg: the steady state holding that bend, with its holding current as the
i_cmd start). Controller FMU (--what controller): inputs theta, dp, theta_ref, omega; output i_cmd; gains and
limits as parameters (defaults: the closed-loop scenes' law: their tuned gains and structure, load-pressure
feedforward with speed feedback). Guide: docs/cosimulation.md."""


def register(subparsers) -> None:
    """Add the ``export-fmu`` and ``check-fmu`` sub-commands."""
    from hydrogrip import scenes
    from hydrogrip.dynamics.plant import COMPONENT_LEVELS, PRESETS

    scenes.names()  # the closed-loop scenes declare the controller's arguments (ranges, units)
    A = scenes.ARGS
    e = subparsers.add_parser("export-fmu", help="export the plant or the controller as an FMU (FMI 2 or 3)",
                              description="Build an FMU from the assembled CasADi model (C code + hydrogrip's FMI "
                                          "layer, compiled with gcc).", epilog=_EXPORT_EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    e.add_argument("--what", choices=("plant", "controller"), default="plant", help="what to export (default plant)")
    e.add_argument("--fidelity", choices=list(PRESETS), default="standard", help="fidelity rung (default standard)")
    e.add_argument("--system", default=None, metavar="FILE.toml",
                   help="a circuit file: export that system instead of the built-in gripper (the file travels in "
                        "the FMU, so check-fmu rebuilds the same native model)")
    e.add_argument("--component", action="append", default=[], metavar="COMP=LEVEL",
                   help="override one component's level; repeatable ("
                        + "; ".join(f"{c}: {'|'.join(v)}" for c, v in COMPONENT_LEVELS.items()) +
                        "); default object=weight-contact")
    e.add_argument("--params", default="paper", metavar="SET",
                   help="parameter set: paper (alias default), table1 or a parameter file .toml/.json")
    e.add_argument("--set", dest="sets", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="override one parameter (value in SI or with a unit); repeatable")
    e.add_argument("--start-theta-deg", type=Q["theta"].argtype("--start-theta-deg"), default=None, metavar="DEG",
                   help="start at the steady state holding this bend: " + Q["theta"].help() +
                        " (default: rest at zero command)")
    e.add_argument("--stop-time-s", dest="stop_time", type=Q["stop_time"].argtype("--stop-time-s"), default=None,
                   metavar="S", help=Q["stop_time"].help() + " (default 10 for the plant, 5 for the controller)")
    g = e.add_argument_group("controller (--what controller); defaults: the closed-loop scenes' tuned gains")
    for key, dflt in (("kp", None), ("ki", None), ("kp_p", None), ("ki_p", None), ("rate_hz", 1000.0),
                      ("p_limit", 3.5), ("allow_above_fem", 0.0)):
        a = A[key]
        g.add_argument(a.flag, dest=_DEST[key], type=a.argtype(), default=None, metavar=a.display.upper(),
                       help=a.quantity.help(dflt) if dflt is not None else a.quantity.help())
    g.add_argument("--theta-ref-deg", type=A["theta_ref"].argtype(), default=None, metavar="DEG",
                   help="bend at which the controller state starts bumpless (with --start-theta-deg semantics): "
                        + A["theta_ref"].quantity.help())
    e.add_argument("--out", default=None, metavar="FILE.fmu", help="the FMU to write (required unless --cross-check)")
    e.add_argument("--cross-check", default=None, metavar="DIR",
                   help="instead of one FMU: write the FMI cross-check folders under DIR (fmus/2.0/{cs,me}/linux64/"
                        "hydrogrip/<version>/hydrogrip_plant/ and fmus/2.0/cs/.../hydrogrip_controller/, each with the "
                        "FMU, _in.csv, _ref.csv, _ref.opt, README.md: the default plant with its native reference, the "
                        "disturbance scene's controller with the native law replayed)")
    add_force_flag(e)
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_alias(e, "--stop-time", "--stop-time-s")
    e.set_defaults(func=export_handler)

    c = subparsers.add_parser("check-fmu", help="validate an FMU and compare it with the native simulation",
                              description="fmpy validation, fmpy model-exchange and co-simulation runs, and the "
                                          "differences to the native simulation of the same scene.")
    c.add_argument("fmu", metavar="FILE.fmu")
    c.add_argument("--scene", default=None, help="scene to compare on (default: free-bending without object, "
                                                 "payload-hold with object)")
    c.add_argument("--t-end-s", dest="t_end", type=Q["t_end"].argtype("--t-end-s"), default=None, metavar="S",
                   help=Q["t_end"].help(2.0))
    # None = not given: options a check cannot honour are refused only when the user gives them
    c.add_argument("--step-s", dest="cs_step", type=Q["cs_step"].argtype("--step-s"), default=None, metavar="S",
                   help=Q["cs_step"].help(1e-3) + "; open-loop plant checks only")
    c.add_argument("--cs-rtol", type=Q["cs_rtol"].argtype("--cs-rtol"), default=None, metavar="R",
                   help=Q["cs_rtol"].help(1e-8) + "; plant FMUs only")
    c.add_argument("--me-rtol", type=Q["me_rtol"].argtype("--me-rtol"), default=None, metavar="R",
                   help=Q["me_rtol"].help(1e-10) + "; open-loop plant checks only")
    c.add_argument("--tolerance", type=Q["tolerance"].argtype("--tolerance"), default=None, metavar="X",
                   help="fail (exit 1) when a relative difference exceeds this: " + Q["tolerance"].help()
                        + " (default: each comparison's own tolerance, named in the output: trajectories "
                          "max(1e-6, 100 × the FMU solver's rtol), initialisation 1e-9 of nominal, controller "
                          "replay 1e-10 A)")
    add_memory_flag(c)
    c.add_argument("--json", action="store_true", help="print one JSON object")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_alias(c, "--t-end", "--t-end-s")
    add_alias(c, "--cs-step", "--step-s")
    c.set_defaults(func=check_handler)


# ------------------------------------------------------------------------------------------------
def _model(args):
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

    comps = parse_assignments(args.component, "--component")
    comps.setdefault("object", "weight-contact")
    circ = None
    if getattr(args, "system", None):
        from hydrogrip.dynamics import circuit

        circ = circuit.load(args.system)
        fid = circ.fidelity(args.fidelity, comps)
        params = circ.params(PlantParams.named(args.params, w="fem"))
    else:
        fid = Fidelity.named(args.fidelity, comps)
        params = PlantParams.named(args.params, w="fem")
    sets = parse_assignments(args.sets, "--set", "GROUP.NAME=VALUE")
    from hydrogrip.cmdutil import refuse_unused

    for name, raw in sets.items():   # a parameter the exported levels do not use would change nothing
        refuse_unused(fid.as_dict(), name, f"--set {name}={raw}")
    if sets:
        params = params.with_overrides(sets)
    meta = {"what": args.what, "fidelity": fid.as_dict(), "params": {"set": args.params, "overrides": sets}}
    if circ is not None:
        import os

        meta["system"] = {"file": os.path.basename(args.system), "text": circ.text}
        return circ.model(fid, params), meta
    return PlantModel(fid, params), meta


def export_handler(args) -> int:
    from hydrogrip.fmu.export import export_fmu

    outputs = Outputs(force=args.force)
    if args.cross_check is not None:
        return _cross_check_handler(args, outputs)
    if args.out is None:
        raise InputError("export-fmu: give --out FILE.fmu (or --cross-check DIR)")
    outputs.file(args.out, "--out", (".fmu",))  # checked before any work
    if args.what == "plant":
        given = [f"--{f.replace('_', '-')}" for f in ("kp", "ki", "pressure_kp", "pressure_ki", "rate_hz",
                                                     "p_limit_mpa", "allow_above_fem", "theta_ref_deg")
                 if getattr(args, f) is not None]
        if given:
            raise InputError(f"{', '.join(given)} appl{'y' if len(given) > 1 else 'ies'} to --what controller, "
                             "not to the plant FMU")
    bar = Progress("hydrogrip export-fmu", quiet=args.quiet)
    bar.stage("assembling the model")
    model, meta = _model(args)
    bar.stage("the start state and the FMU's variables")
    if args.what == "plant":
        from hydrogrip.fmu.spec import plant_spec

        if args.start_theta_deg is not None:
            x0, u0 = _held_at(model, args.start_theta_deg, "--start-theta-deg")
        else:
            x0, u0 = model.rest_state(0.0)
        spec = plant_spec(model, x0, u0, stop_time=args.stop_time or 10.0, meta=meta)
    else:
        spec = _controller_spec(args, model, meta)
    bar.stage("generating C and compiling with gcc")
    with outputs.transaction():
        path = export_fmu(spec, args.out, args.fmi_version)
    bar.close()
    info = {"fmu": str(path), "fmi_version": args.fmi_version, "what": args.what, "identifier": spec.identifier,
            "token": spec.token, "n_states": spec.nx, "n_discrete_states": spec.nz,
            "inputs": [v.name for v in spec.by_kind("u")],
            "outputs": [v.name for v in spec.variables if v.causality == "output"],
            "n_parameters": spec.np, "fidelity": meta["fidelity"]}
    if args.json:
        print(json.dumps(info))
    else:
        print(f"wrote {path} (FMI {args.fmi_version}.0, {args.what}, {spec.nx} states, {spec.nz} discrete states, "
              f"inputs {', '.join(info['inputs'])}; outputs {', '.join(info['outputs'])})")
    return 0


def _cross_check_handler(args, outputs) -> int:
    """``export-fmu --cross-check DIR``: the plant's FMI cross-check folders (hydrogrip.fmu.cross_check)."""
    import os

    from hydrogrip.fmu import cross_check as xc

    if args.out is not None or args.what != "plant" or args.fmi_version != 2:
        raise InputError("export-fmu --cross-check writes the FMI 2.0 plant folders: it takes no --out, --what "
                         "controller or --fmi-version 3")
    targets = [xc.model_dir(args.cross_check, k) for k in ("cs", "me")] + [
        xc.model_dir(args.cross_check, "cs", model=xc.CONTROLLER)]
    existing = [str(d) for d in targets if d.exists() and any(d.iterdir())]
    if existing and not args.force:
        raise InputError(f"--cross-check: {existing[0]} exists and is not empty (use --force to replace it)")
    if os.path.exists(args.cross_check) and not os.path.isdir(args.cross_check):
        raise InputError(f"--cross-check: {args.cross_check} is not a folder")
    import tempfile

    model, meta = _model(args)
    case = xc.controller_case()
    with tempfile.TemporaryDirectory(prefix="hydrogrip_xc_") as tmp:
        # built before the transaction: they are read back to be copied
        fmu = xc.build_fmu(tmp, model, meta)
        cfmu = xc.build_controller_fmu(tmp, case[0], case[1])
        with outputs.transaction():
            dirs = xc.write_cross_check(args.cross_check, model, meta, fmu=fmu)
            dirs.append(xc.write_controller_cross_check(args.cross_check, case, fmu=cfmu))
    info = {"cross_check": [str(d) for d in dirs], "models": [xc.MODEL, xc.CONTROLLER], "fidelity": meta["fidelity"]}
    if args.json:
        print(json.dumps(info))
    else:
        print("wrote the FMI cross-check folders " + ", ".join(str(d) for d in dirs))
    return 0


def _controller_spec(args, model, meta):
    from hydrogrip import closed_loop  # noqa: F401  (registers the closed-loop scenes and their gains)
    from hydrogrip.closed_loop import _COMMON, make_controller
    from hydrogrip.fmu.controller import controller_spec

    # the closed-loop scenes' law: their tuned gains *and* structure (load-pressure feedforward, speed
    # feedback); the gains alone over the paper's structure differ from the scenes' command by 54 % (check-fmu)
    a = dict(_COMMON)
    for flag, key, scale in (("kp", "kp", 1), ("ki", "ki", 1), ("pressure_kp", "kp_p", 1), ("pressure_ki", "ki_p", 1),
                             ("rate_hz", "rate_hz", 1), ("p_limit_mpa", "p_limit", 1e6),
                             ("allow_above_fem", "allow_above_fem", 1)):
        v = getattr(args, flag)
        if v is not None:
            a[key] = v * scale
    try:
        ctrl = make_controller(model, a)
    except InputError as e:  # the law names its API argument; this command's flag takes a value
        raise InputError(str(e).replace("pass allow_above_fem=True (CLI --allow-above-fem)",
                                        "add --allow-above-fem 1")) from None
    xc0 = None
    flag = "--theta-ref-deg" if args.theta_ref_deg is not None else "--start-theta-deg"
    th = args.theta_ref_deg if args.theta_ref_deg is not None else args.start_theta_deg
    if th is not None:
        x0, u0 = _held_at(model, th, flag)
        try:
            xc0 = ctrl.steady_state(x0, u0, math.radians(th))
        except InputError as e:  # the law's own words name its argument θ_ref: name the flag instead
            import re

            msg = re.sub(r"holding θ_ref = \S+ deg", "holding it", str(e)).replace("θ_ref", flag)
            raise InputError(f"{flag} = {th:g} deg: {msg}") from None
    return controller_spec(ctrl, xc0, stop_time=args.stop_time or 5.0, meta=meta)


def _held_at(model, theta_deg: float, flag: str):
    """The steady state holding ``theta_deg`` [deg], or one line naming ``flag``."""
    from hydrogrip.dynamics.errors import HydrogripError

    try:
        return model.operating_point(math.radians(theta_deg))
    except HydrogripError as e:
        msg = str(e)
        if msg.startswith("theta = "):
            msg = msg.split(" ", 4)[-1] if msg.count(" ") >= 4 else msg
        raise InputError(f"{flag} = {theta_deg:g} deg: {msg}") from None


# ------------------------------------------------------------------------------------------------
def check_handler(args) -> int:
    from hydrogrip.dynamics.fileio import input_file
    from hydrogrip.fmu import check

    input_file(args.fmu, "")   # a folder is "is a folder", a missing file "no such file"
    try:
        meta = check.read_meta(args.fmu)
    except Exception as e:  # not a zip / no modelDescription
        raise InputError(f"{args.fmu} is not an FMU ({e})") from None
    t_end = args.t_end if args.t_end is not None else 2.0
    _refuse_unhonoured(args, meta)
    args.cs_step = 1e-3 if args.cs_step is None else args.cs_step
    args.cs_rtol = 1e-8 if args.cs_rtol is None else args.cs_rtol
    args.me_rtol = 1e-10 if args.me_rtol is None else args.me_rtol
    if args.cs_step > t_end:
        raise InputError(f"--step-s = {args.cs_step:g} s is longer than the horizon --t-end-s = {t_end:g} s: "
                         "no communication point to compare")
    apply_memory_flag(args)
    # the co-simulation keeps one row per communication step, the native run and fmpy's one per output step
    n_out = len(meta.get("outputs", ())) or 16
    check_memory(t_end / min(args.cs_step, 1e-3) * 3, n_out + 16, "check-fmu",
                 f"{t_end:g} s every {min(args.cs_step, 1e-3):g} s: shorten --t-end-s")
    bar = Progress("hydrogrip check-fmu", quiet=args.quiet)
    bar.stage("fmpy validation")
    problems = check.validate(args.fmu)
    bar.stage("simulating the FMU and the native model")
    if "fidelity" not in meta:
        raise InputError(f"{args.fmu} was not exported by hydrogrip (no hydrogrip vendor annotation); "
                         f"validation: {'ok' if not problems else '; '.join(problems)}")
    # native solver messages (CasADi's NaN warnings of a steady-state scan) are held back and summarised
    with native_log("hydrogrip check-fmu", show=not args.json) as (_, held):
        if meta.get("what") == "controller":
            report = _check_controller(args, meta, problems, t_end)
        else:
            report = _check_plant(args, meta, problems, t_end)
    report["native_log"] = held["lines"]
    bar.close()
    # the verdict (report["passed"], report["failures"]) is computed by check.report_dict from each run's
    # errors and its tolerance (the defaults of check.TOLERANCES, or --tolerance for every relative error)
    failed = not report["passed"]
    if args.json:
        print(json.dumps(report, default=float))
    else:
        print(_text(report))
    return 1 if failed else 0


def _refuse_unhonoured(args, meta):
    """Options the FMU's check cannot honour are refused, not ignored."""
    flags = {"scene": "scene", "step-s": "cs_step", "cs-rtol": "cs_rtol", "me-rtol": "me_rtol"}
    given = {f: getattr(args, d) is not None for f, d in flags.items()}
    if meta.get("what") == "controller":
        bad = [f for f in flags if given[f]]
        if bad:
            raise InputError(f"--{bad[0]}: a controller FMU has no continuous states and no model exchange; it is "
                             "checked by replaying the native 'disturbance' closed loop at its own sample rate")
    elif args.scene == "disturbance":
        bad = [f for f in ("step-s", "me-rtol") if given[f]]
        if bad:
            raise InputError(f"--{bad[0]}: the closed-loop check runs co-simulation only, with the communication "
                             "step equal to the controller's sample period (1 ms)")


def _tolerance(args, runs):
    """``--tolerance X``: every run's relative errors are held to X instead of the default tolerances."""
    if args.tolerance is not None:
        for c in runs:
            c.with_tolerance(args.tolerance, "max_rel_error", f"--tolerance {args.tolerance:g} on every relative error")
    return runs


def _fid_label(model) -> str:
    return ", ".join(f"{k}={v}" for k, v in model.fidelity.as_dict().items())


def _native_model(meta):
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

    pm = meta.get("params", {})
    params = PlantParams.named(pm.get("set", "default"), w="fem")
    circ = None
    if meta.get("system"):   # exported from a circuit file: the file's text travels in the FMU
        from hydrogrip.dynamics import circuit

        circ = circuit.parse(meta["system"]["text"], meta["system"].get("file", "<circuit>"))
        params = circ.params(params)
    if pm.get("overrides"):
        params = params.with_overrides(pm["overrides"])
    if circ is not None:
        return circ.model(Fidelity(**meta["fidelity"]), params)
    return PlantModel(Fidelity(**meta["fidelity"]), params)


def _check_plant(args, meta, problems, t_end):
    from hydrogrip import scenes
    from hydrogrip.fmu import check

    model = _native_model(meta)
    obj = model.fidelity.object
    name = args.scene or ("free-bending" if obj == "none" else "payload-hold")
    sc = scenes.get(name)
    if (sc.object == "none") != (obj == "none"):   # a scene with an object runs at either object level
        raise InputError(f"scene '{name}' needs object={sc.object}, the FMU was exported with object={obj}")
    if sc.setup is None:
        if name != "disturbance":
            raise InputError(f"scene '{name}' is closed loop; check-fmu runs the closed loop for 'disturbance' "
                             "and open-loop scenes (free-bending, pressure-step, payload-hold)")
        return _check_plant_closed_loop(args, meta, problems, t_end, model, sc)
    a, _ = scenes.resolve_args(sc, {}, model.params)
    x0, sched = sc.setup(model, a)
    native, runs = check.compare_with_native(args.fmu, model, x0, sched, t_end, me_rtol=args.me_rtol,
                                             cs_step=args.cs_step, cs_rtol=args.cs_rtol,
                                             outputs=tuple(o for o in sc.outputs if o in model.output_names))
    # the initialisation (steady state for the exported inputs) and a parameter change (m = 5 kg)
    runs.append(check.compare_initialisation(args.fmu, model))
    if "object.m" in model.param_names and obj != "none":
        runs.append(check.compare_initialisation(args.fmu, model, {"object.m": 5.0}, "m = 5 kg"))
        m5 = type(model)(model.fidelity, model.params.with_overrides({"object.m": 5.0}), system=model.system)
        x5, sched5 = sc.setup(m5, a)
        _, runs5 = check.compare_with_native(args.fmu, m5, x5, sched5, t_end, me_rtol=args.me_rtol,
                                             cs_step=args.cs_step, cs_rtol=args.cs_rtol, kinds=("CoSimulation",),
                                             outputs=tuple(o for o in sc.outputs if o in model.output_names),
                                             start_overrides={"object.m": 5.0})
        runs5[0].settings["case"] = "m = 5 kg"
        runs += runs5
    rep = check.report_dict(problems, _tolerance(args, runs), native)
    rep.update(fmu=args.fmu, scene=f"{name} at the FMU's fidelity ({_fid_label(model)})", t_end=t_end,
               fmi_version=meta.get("fmiVersion"))
    for r, c in zip(rep["runs"], runs):
        r["worst"] = c.worst
    return rep


def _check_plant_closed_loop(args, meta, problems, t_end, model, sc):
    """The plant FMU in the scene's closed loop: a controller FMU is exported from the scene's controller
    and both run in the Gauss–Seidel master; the native run is the fixed-step engine with 40 substeps."""
    import tempfile
    from pathlib import Path

    from hydrogrip import closed_loop, scenes
    from hydrogrip.controllers.loop import LoopOptions
    from hydrogrip.fmu import check
    from hydrogrip.fmu.controller import controller_spec
    from hydrogrip.fmu.export import export_fmu

    a, _ = scenes.resolve_args(sc, {}, model.params)
    ctrl = closed_loop.make_controller(model, a)
    th = float(a["theta_ref"])
    x0, u0 = model.operating_point(th)
    xc0 = ctrl.steady_state(x0, u0, th)
    native = scenes.run(sc, model=model, t_end=t_end, options=LoopOptions(engine="fixed", substeps=40)).result
    t1, t2 = float(a["push_start"]), float(a["push_start"]) + float(a["push_duration"])
    push = lambda t: a["push"] if t1 - 1e-12 <= t < t2 - 1e-12 else 0.0  # noqa: E731
    starts = {n: float(v) for n, v in zip(model.state_names, x0)}
    starts[model.actuator] = float(u0[model.index("u", model.actuator)])
    version = 3 if str(meta.get("fmiVersion", "2")).startswith("3") else 2
    with tempfile.TemporaryDirectory(prefix="hydrogrip_check_") as tmp:
        cpath = export_fmu(controller_spec(ctrl, xc0), Path(tmp) / "controller.fmu", version)
        cmp = check.compare_closed_loop(args.fmu, str(cpath), native, th, {"F_d": push}, starts, h=ctrl.dt,
                                        rtol=min(args.cs_rtol, 1e-10))
    rep = check.report_dict(problems, _tolerance(args, [cmp]))
    rep.update(fmu=args.fmu, scene=f"disturbance closed loop at the FMU's fidelity ({_fid_label(model)}; the scene's "
                                   f"own default is {_fid_label(scenes.build_model(sc))}): plant FMU + "
                                   "controller FMU vs native", t_end=t_end, fmi_version=meta.get("fmiVersion"))
    rep["runs"][0]["worst"] = cmp.worst
    return rep


def _check_controller(args, meta, problems, t_end):
    from hydrogrip import closed_loop, scenes
    from hydrogrip.fmu import check

    model = _native_model(meta)
    sc = scenes.get("disturbance")
    a, _ = scenes.resolve_args(sc, {}, model.params)
    ctrl = closed_loop.make_controller(model, a)
    sr = scenes.run(sc, model=model, t_end=t_end)
    cmp = check.compare_controller(args.fmu, ctrl, sr)
    rep = check.report_dict(problems, _tolerance(args, [cmp]))
    rep.update(fmu=args.fmu, scene=f"disturbance (native closed loop at {_fid_label(model)} replayed through the "
                                   "controller FMU)", t_end=t_end, fmi_version=meta.get("fmiVersion"))
    rep["runs"][0]["worst"] = cmp.worst
    return rep


def _text(rep) -> str:
    lines = [f"{rep['fmu']}: FMI {rep.get('fmi_version')}, fmpy validation: "
             + ("ok" if rep["valid"] else f"{len(rep['problems'])} problem(s)")]
    lines += [f"  problem: {p}" for p in rep["problems"]]
    lines.append(f"compared with the native simulation of {rep['scene']} over {rep['t_end']:g} s "
                 "(max |FMU − native| / max |native|):")
    for r in rep["runs"]:
        s = ", ".join(f"{k}={v:g}" if isinstance(v, (int, float)) else f"{k}={v}" for k, v in r["settings"].items())
        errs = ", ".join(f"{k} {v:.2e}" for k, v in r["max_rel_error"].items())
        tols = sorted(set(r["tolerance"].values()))
        tol = ("tolerance " + "/".join(f"{t:.0e}" for t in tols) +
               (" A absolute" if r["measure"] == "max_abs_error" else " relative")) if tols else "no tolerance"
        lines.append(f"  {r['kind']:<14} ({s}): {errs}   [{tol}: {'ok' if r['passed'] else 'FAILED'}; "
                     f"{r['wall_s']:.2f} s]")
    lines += [f"  failed: {f}" for f in rep.get("failures", ())]
    lines.append("PASSED" if rep["passed"] else "FAILED")
    return "\n".join(lines)
