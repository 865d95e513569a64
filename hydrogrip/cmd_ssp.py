"""``hydrogrip export-ssp [SCENE]``: a closed-loop scene (default ``disturbance``) as an SSP 1.0 archive for
co-simulation tools (libcosim, fmpy's SSP simulation, other SSP importers): the plant FMU of the scene's model
(its object, oil, every level), the controller FMU of the scene's law and gains, their connections, parameter
sets, and the scene's time-varying input (the push ``F_d``, or ``F_h``, or the reference ``theta_ref``) as a
system-level input connector with its time table.

The loop starts as the scene does: at rest holding θ_ref (the plant's states start at the scene's held steady
state, ``init_mode = 2``; the controller starts bumpless). Errors a user can fix print one line on stderr and
exit 2.
"""

from __future__ import annotations

import argparse
import json

from hydrogrip.dynamics.fileio import Outputs, add_force_flag
from hydrogrip.dynamics.quantities import QUANTITIES as Q

__all__ = ["STEPS_PER_SAMPLE", "SCENES", "register", "scene_loop", "build_scene_fmus", "write_scene_archive",
           "export_scene", "controller_values", "handler"]

#: communication steps per controller sample (default step): the masters (libcosim, fmpy) pass the measurement
#: one communication step late; at 4 the disturbance scene's archive is within 0.13 % of the θ excursion of
#: `hydrogrip simulate disturbance`, at 1 (1 ms) 2.2 % (docs/cosimulation.md)
STEPS_PER_SAMPLE = 4
#: the closed-loop scenes an archive can carry, and the input their time table drives
SCENES = {"disturbance": "F_d", "horizontal-disturbance": "F_h", "step": "theta_ref"}

_EPILOG = """\
Archive: SystemStructure.ssd (system connector F_d [N] (F_h, theta_ref for the other scenes) with its time
table in resources/F_d.csv, named by an org.hydrogrip.inputs annotation; components plant and controller with
connectors for plant.theta, dp, omega -> controller (theta_meas/dp_meas when the sensors lag), controller.i_cmd
-> plant.i_cmd, and a parameter connector for every parameter-set value, each with its unit; ssd:Units; the
DefaultExperiment with libcosim's fixed-step annotation), resources/plant.fmu, resources/controller.fmu (FMI 2
co-simulation), resources/plant.ssv (the scene's held start: states, holding current, init_mode = 2),
resources/controller.ssv (gains, theta_ref, bumpless start state, the held measurements on its inputs). Run it
with libcosim (hydrogrip.fmu.ssp.simulate_libcosim: the table through libcosim's override manipulator) or fmpy
(hydrogrip.fmu.ssp.simulate_fmpy: the table as fmpy's input function). docs/cosimulation.md gives the measured
agreement with `hydrogrip simulate SCENE`."""


def register(subparsers) -> None:
    from hydrogrip.dynamics.plant import COMPONENT_LEVELS, PRESETS

    e = subparsers.add_parser("export-ssp", help="export a closed-loop scene (plant + controller FMUs) as an SSP archive",
                              description="Build the scene's plant and controller FMUs (FMI 2 co-simulation) and an "
                                          "SSP 1.0 archive that connects them and drives the scene's input.",
                              epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    e.add_argument("scene", nargs="?", default="disturbance", choices=list(SCENES),
                   help="closed-loop scene (default disturbance)")
    e.add_argument("--fidelity", choices=list(PRESETS), default=None, help="fidelity rung (default: the scene's)")
    e.add_argument("--component", action="append", default=[], metavar="COMP=LEVEL",
                   help="override one component's level; repeatable ("
                        + "; ".join(f"{c}: {'|'.join(v)}" for c, v in COMPONENT_LEVELS.items()) +
                        "); default: the scene's levels")
    e.add_argument("--system", default=None, metavar="FILE.toml",
                   help="a circuit file: the scene's plant is that system instead of the built-in gripper")
    e.add_argument("--params", default="default", metavar="SET", help="parameter set: default, table1 or FILE")
    e.add_argument("--set", dest="sets", action="append", default=[], metavar="GROUP.NAME=VALUE",
                   help="override one plant parameter (value in SI or with a unit); repeatable")
    e.add_argument("--step-s", type=Q["cs_step"].argtype("--step-s"), default=None, metavar="S",
                   help=Q["cs_step"].help() + " (default: a quarter of the controller's sample period, 2.5e-4 s: "
                        "the masters pass the measurement one communication step late)")
    e.add_argument("--stop-time-s", type=Q["stop_time"].argtype("--stop-time-s"), default=None, metavar="S",
                   help=Q["stop_time"].help() + " (default: the scene's horizon)")
    e.add_argument("--out", required=True, metavar="FILE.ssp", help="the archive to write")
    add_force_flag(e)
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress on stderr")
    e.set_defaults(func=handler)


def scene_loop(scene: str = "disturbance", fidelity=None, overrides=None, params=None, system=None):
    """What the scene's own run builds (hydrogrip.closed_loop): ``dict(model, ctrl, x0, u0, xc0, theta_ref,
    tables, t_end, scene)``; ``tables``: ``{input: [(t, value), ...]}`` of the time-varying input."""
    from hydrogrip import closed_loop, scenes
    from hydrogrip.dynamics.errors import InputError

    if scene not in SCENES:
        raise InputError(f"export-ssp: scene '{scene}' is not a closed-loop scene ({', '.join(SCENES)})")
    sc = scenes.get(scene)
    a, params = scenes.resolve_args(sc, {}, params)
    model = scenes.build_model(sc, fidelity, overrides or None, params, system)
    ctrl = closed_loop.make_controller(model, a)
    if scene == "step":
        th0, th1 = float(a["theta_start"]), float(a["theta_ref"])
        tables = {"theta_ref": [(0.0, th0), (float(a["t_step"]), th1)]}
    else:
        th0 = th1 = float(a["theta_ref"])
        t1 = float(a["push_start"])
        tables = {SCENES[scene]: [(0.0, 0.0), (t1, float(a["push"])), (t1 + float(a["push_duration"]), 0.0)]}
    x0, u0 = closed_loop._check_reference(model, ctrl, th0)
    xc0 = ctrl.steady_state(x0, u0, th0)
    return dict(model=model, ctrl=ctrl, x0=x0, u0=u0, xc0=xc0, theta_ref=th1, theta_start=th0, tables=tables,
                t_end=float(sc.t_end), scene=scene, args=a)


def build_scene_fmus(loop: dict, folder, meta: dict, stop_time: float) -> dict:
    """Write the scene's plant and controller FMUs (FMI 2) into ``folder`` (a temporary one: the archive is
    built from there, and only the archive is an output). Returns ``{component: path}``."""
    from pathlib import Path

    from hydrogrip.fmu.controller import controller_spec
    from hydrogrip.fmu.export import export_fmu
    from hydrogrip.fmu.spec import plant_spec

    m = loop["model"]
    pf = export_fmu(plant_spec(m, loop["x0"], loop["u0"], stop_time=stop_time, meta=dict(meta, what="plant")),
                    Path(folder) / "plant.fmu", 2)
    cf = export_fmu(controller_spec(loop["ctrl"], loop["xc0"], stop_time=stop_time, meta=dict(meta, what="controller")),
                    Path(folder) / "controller.fmu", 2)
    return {"plant": pf, "controller": cf}


def write_scene_archive(loop: dict, fmus: dict, out, step: float, stop_time: float):
    """The archive of a scene from its FMUs: returns ``(path, info)``."""
    from hydrogrip.fmu.ssp import _fmu_variables, loop_connections, write_archive

    m, ctrl = loop["model"], loop["ctrl"]
    pv, cv = _fmu_variables(fmus["plant"]), _fmu_variables(fmus["controller"])
    conns = loop_connections(pv, cv)
    driven = next(iter(loop["tables"]))
    target = "plant" if driven in pv and pv[driven].causality == "input" else "controller"
    conns.append((None, driven, target, driven))
    units = {"F_d": "N", "F_h": "N", "theta_ref": "rad"}
    act = m.actuator
    x0, u0 = loop["x0"], loop["u0"]
    # the states start at the scene's held steady state (the FMU's start values); init_mode = 2 keeps them
    plant_vals = {act: float(u0[m.index("u", act)]), "init_mode": 2}
    y0 = m.outputs_at(x0, u0)
    # theta_ref: the reference as the scene holds it at the start (for `step` also the start value of the connected
    # input, so that a master that starts a connector from its FMU's value sees the table's first value)
    ctrl_vals = controller_values(ctrl, loop["xc0"], loop["theta_ref"] if driven != "theta_ref" else loop["theta_start"])
    # parameters and inputs only (the bumpless start state is the controller FMU's own start values)
    ctrl_vals = {k: v for k, v in ctrl_vals.items() if k in cv and cv[k].causality in ("parameter", "input")}
    for _, src, comp, dst in conns:   # the controller's inputs start at the held measurements
        if comp == "controller" and src in y0 and dst in cv:
            ctrl_vals[dst] = float(y0[src])
    if target == "plant":   # the driven input starts at its table's first value
        plant_vals[driven] = float(loop["tables"][driven][0][1])
    path = write_archive(out, fmus, {"plant": plant_vals, "controller": ctrl_vals}, conns, step=step, t_end=stop_time,
                         name=f"hydrogrip_{loop['scene'].replace('-', '_')}",
                         system_inputs={driven: (units[driven], loop["tables"][driven])},
                         description=f"hydrogrip scene {loop['scene']}: plant FMU + controller FMU, closed loop, "
                                     f"input {driven} from its time table")
    info = {"ssp": str(path), "scene": loop["scene"], "step_s": step, "stop_time_s": stop_time,
            "theta_ref_rad": loop["theta_ref"], "input": driven, "table": loop["tables"][driven],
            "holding_current_a": plant_vals[act], "fidelity": m.fidelity.as_dict(), "law": ctrl.structure}
    return path, info


def export_scene(scene: str, out, *, fidelity=None, overrides=None, params=None, step=None, stop_time=None,
                 meta: dict | None = None):
    """``hydrogrip export-ssp SCENE`` as a function: the FMUs in a temporary folder, then the archive
    (written atomically). Returns ``(path, info)``."""
    import tempfile

    loop = scene_loop(scene, fidelity, overrides, params)
    h = float(step) if step is not None else loop["ctrl"].dt / STEPS_PER_SAMPLE
    t_stop = float(stop_time) if stop_time is not None else loop["t_end"]
    meta = dict(meta or {}, scene=scene, fidelity=loop["model"].fidelity.as_dict())
    with tempfile.TemporaryDirectory(prefix="hydrogrip_ssp_") as tmp:
        fmus = build_scene_fmus(loop, tmp, meta, t_stop)
        return write_scene_archive(loop, fmus, out, h, t_stop)


def controller_values(ctrl, xc0, theta_ref: float) -> dict:
    return {"kp": ctrl.angle.kp, "ki": ctrl.angle.ki, "pressure.kp": ctrl.pressure.kp, "pressure.ki": ctrl.pressure.ki,
            "p_limit": ctrl.params.p_limit, "theta_ref": theta_ref, "z_theta": xc0.z_theta, "z_p": xc0.z_p,
            "i_prev": xc0.i_prev}


def handler(args) -> int:
    import tempfile

    from hydrogrip.dynamics.parameters import parse_assignments
    from hydrogrip.dynamics.plant import PlantParams

    outputs = Outputs(force=args.force)
    outputs.file(args.out, "--out", (".ssp",))  # checked before any work
    comps = parse_assignments(args.component, "--component")
    params = PlantParams.named(args.params, w="fem")
    circ = None
    if args.system:   # a circuit file: its parameters over --params, its pinned levels under --component
        from hydrogrip.dynamics import circuit

        circ = circuit.load(args.system)
        params = circ.params(params)
        comps = {**circ.pinned, **comps}
    sets = parse_assignments(args.sets, "--set", "GROUP.NAME=VALUE")
    if sets:
        params = params.with_overrides(sets)
    from hydrogrip.cmdutil import Progress, refuse_unused

    bar = Progress("hydrogrip export-ssp", quiet=args.quiet)
    bar.stage("assembling the scene's loop")
    loop = scene_loop(args.scene, args.fidelity, comps, params, circ.system() if circ is not None else None)
    for name in sets:   # a parameter the chosen levels do not use is refused, not dropped
        refuse_unused(loop["model"].fidelity.as_dict(), name, f"--set {name}")
    h = float(args.step_s) if args.step_s is not None else loop["ctrl"].dt / STEPS_PER_SAMPLE
    t_stop = float(args.stop_time_s) if args.stop_time_s is not None else loop["t_end"]
    meta = {"scene": args.scene, "fidelity": loop["model"].fidelity.as_dict(),
            "params": {"set": args.params, "overrides": sets}}
    if circ is not None:
        import os

        meta["system"] = {"file": os.path.basename(args.system), "text": circ.text}
    # the FMUs go to a temporary folder (read back to build the archive); only the archive is the output, and
    # it is committed atomically at the end of the transaction
    bar.stage("exporting the plant and controller FMUs (C code, gcc) and the archive")
    with tempfile.TemporaryDirectory(prefix="hydrogrip_ssp_") as tmp:
        fmus = build_scene_fmus(loop, tmp, meta, t_stop)
        with outputs.transaction():
            path, info = write_scene_archive(loop, fmus, args.out, h, t_stop)
    bar.close()
    if args.json:
        print(json.dumps(info))
    else:
        print(f"wrote {path} (scene {args.scene}: plant + controller FMUs, FMI 2 co-simulation, {info['law']} law; "
              f"input {info['input']} from its time table; step {h:g} s, stop {t_stop:g} s)")
    return 0
