"""The FMI cross-check folder (FMI Cross-Check rules 4.1, §9.1.4–9.1.5 and Appendix B): the plant FMU as
co-simulation and model exchange, each with its reference result, input signals and options::

    fmus/2.0/{cs,me}/linux64/hydrogrip/<version>/hydrogrip_plant/
        hydrogrip_plant.fmu       the FMU (``hydrogrip export-fmu`` defaults: standard rung, object weight-contact,
                                  rest at zero command)
        hydrogrip_plant_in.csv    the inputs i_cmd [A], F_d [N] (steps, as duplicate time rows)
        hydrogrip_plant_ref.csv   the reference: hydrogrip's native simulation (CasADi CVODES, rtol 1e-10) of the
                                  same inputs, θ, Δp, ω, slip margin every 10 ms from start to stop time
        hydrogrip_plant_ref.opt   StartTime, StopTime, StepSize (cs: 1 ms; me: 0 = variable step), RelTol
        README.md                 what the FMU is and how the reference was made

CSV form (Appendix B): comma-separated, header of double-quoted variable names exactly as in the
modelDescription, first column the time (increasing), unquoted C floating-point literals, no units or comments.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydrogrip import __version__

__all__ = ["TOOL", "PLATFORM", "MODEL", "OUTPUTS", "T_STOP", "OUTPUT_INTERVAL", "CS_STEP", "REL_TOL", "INPUTS",
           "model_dir", "input_rows", "reference", "default_model", "build_fmu", "write_cross_check", "CONTROLLER",
           "CTRL_T_STOP", "CTRL_INPUTS", "controller_case", "controller_rows", "build_controller_fmu",
           "write_controller_cross_check"]

TOOL = "hydrogrip"
PLATFORM = "linux64"
MODEL = "hydrogrip_plant"
OUTPUTS = ("theta", "dp", "omega", "slip_margin")
T_STOP = 2.0
OUTPUT_INTERVAL = 0.01
CS_STEP = 1e-3
REL_TOL = 1e-6
#: the inputs: a current step to 1 A at 0.2 s, then a 10 N push on the object from 1.0 s to 1.5 s
INPUTS = {"i_cmd": [(0.0, 0.0), (0.2, 1.0)], "F_d": [(0.0, 0.0), (1.0, 10.0), (1.5, 0.0)]}


def model_dir(root, fmi_type: str, version: str = "2.0", model: str = MODEL) -> Path:
    return Path(root) / "fmus" / version / fmi_type / PLATFORM / TOOL / __version__ / model


def _csv(names, rows) -> str:
    head = ",".join(f'"{n}"' for n in names)
    return head + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows)


def input_rows(spec: dict, t_stop: float):
    """Rows ``(t, u_1, …)`` of piecewise-constant inputs: each change as two rows at the same time (before,
    after), as the rules' example writes a step; first row at 0, last at ``t_stop``."""
    names = list(spec)
    times = sorted({t for v in spec.values() for t, _ in v if 0.0 < t < t_stop})

    def at(name, t, after):
        val = 0.0
        for tk, vk in spec[name]:
            if tk < t or (after and tk <= t):
                val = vk
        return val

    rows = [(0.0, *[at(n, 0.0, True) for n in names])]
    for t in times:
        rows.append((t, *[at(n, t, False) for n in names]))
        rows.append((t, *[at(n, t, True) for n in names]))
    rows.append((t_stop, *[at(n, t_stop, True) for n in names]))
    return names, rows


def reference(model, x0, t_stop: float = T_STOP):
    """The native simulation of :data:`INPUTS` (CVODES, rtol 1e-10): ``(names, rows)`` every OUTPUT_INTERVAL."""
    from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, simulate

    res = simulate(model, x0, InputSchedule(INPUTS), t_stop, SimOptions(rtol=1e-10, atol=1e-12, dt_out=OUTPUT_INTERVAL))
    t = np.round(res.t / OUTPUT_INTERVAL) * OUTPUT_INTERVAL
    cols = [res.output(n) for n in OUTPUTS]
    return ("time", *OUTPUTS), [(t[k], *[c[k] for c in cols]) for k in range(len(t))]


def default_model():
    """The plant of ``hydrogrip export-fmu`` with its defaults: ``(model, meta)``."""
    from types import SimpleNamespace

    from hydrogrip.cmd_fmu import _model

    return _model(SimpleNamespace(component=[], fidelity="standard", params="paper", sets=[], what="plant"))


def build_fmu(folder, model, meta: dict | None = None) -> Path:
    """The plant FMU (FMI 2.0, cs + me) of the cross-check case, written into ``folder`` (a temporary one,
    outside any output transaction: it is read back to be copied into the cross-check folders)."""
    from .export import export_fmu
    from .spec import plant_spec

    x0, u0 = model.rest_state(0.0)
    spec = plant_spec(model, x0, u0, stop_time=T_STOP, meta=meta)
    missing = [n for n in INPUTS if n not in {v.name for v in spec.by_kind("u")}]
    if missing:
        raise ValueError(f"the plant FMU has no inputs {missing} (the cross-check case needs an object)")
    return export_fmu(spec, Path(folder) / f"{MODEL}.fmu", 2)


def write_cross_check(root, model=None, meta: dict | None = None, fmu=None) -> list[Path]:
    """Write the cross-check folders of the plant FMU (cs and me, FMI 2.0) under ``root``; returns the model
    folders. Every file goes through ``write_atomic`` (inside an output transaction all appear together);
    ``fmu``: the FMU built by :func:`build_fmu` (built here, in a temporary folder, if not given)."""
    import tempfile

    from hydrogrip.dynamics.simulate import write_atomic

    if model is None:
        model, meta = default_model()
    with tempfile.TemporaryDirectory(prefix="hydrogrip_xc_") as tmp:
        data = Path(fmu if fmu is not None else build_fmu(tmp, model, meta)).read_bytes()
    x0, _ = model.rest_state(0.0)
    in_names, in_rows = input_rows(INPUTS, T_STOP)
    ref_names, ref_rows = reference(model, x0)
    dirs = []
    for kind in ("cs", "me"):
        d = model_dir(root, kind)
        files = {
            f"{MODEL}_in.csv": _csv(("time", *in_names), in_rows),
            f"{MODEL}_ref.csv": _csv(ref_names, ref_rows),
            f"{MODEL}_ref.opt": (f"StartTime, 0.0\nStopTime, {T_STOP!r}\n"
                                 f"StepSize, {CS_STEP if kind == 'cs' else 0.0!r}\nRelTol, {REL_TOL!r}\n"
                                 f"OutputIntervalLength, {OUTPUT_INTERVAL!r}\n"),
            "README.md": _readme(kind),
        }
        write_atomic(d / f"{MODEL}.fmu", lambda f: f.write(data), mode="wb")
        for name, text in files.items():
            write_atomic(d / name, lambda f, t=text: f.write(t))
        dirs.append(d)
    return dirs


CONTROLLER = "hydrogrip_controller"
#: the controller case: the disturbance scene's law over its first CTRL_T_STOP s (the push starts at 1 s)
CTRL_T_STOP = 2.5
CTRL_INPUTS = ("theta", "dp", "theta_ref", "omega")


def controller_case():
    """The disturbance scene (``hydrogrip simulate disturbance``, shortened to CTRL_T_STOP): its controller,
    bumpless start state, and the native run. Returns ``(ctrl, xc0, result)``."""
    from hydrogrip import closed_loop, scenes

    sr = scenes.run("disturbance", t_end=CTRL_T_STOP)
    sc = scenes.get("disturbance")
    a, _ = scenes.resolve_args(sc, {}, None)
    ctrl = closed_loop.make_controller(sr.model, a)
    th = float(a["theta_ref"])
    xc0 = ctrl.steady_state(sr.result.x[0], sr.result.u[0], th)
    return ctrl, xc0, sr


def controller_rows(ctrl, xc0, sr):
    """(_in rows, _ref rows) of the controller case: the inputs are the native run's measurements at each
    sample t_k; the reference is the native law (Controller.update, replayed on those measurements) read as an
    importer reads a co-simulation FMU: after the step from t_k, with the inputs of t_k still set — at t_0 the
    command of sample 0, at t_{k+1} the command the law gives for its state after sample k and the inputs
    of t_k (the output at a sample instant has direct feedthrough from the inputs present)."""
    res = sr.result
    th, dp, om = res.output("theta_meas"), res.output("dp_meas"), res.output("omega")
    ref_raw = np.asarray(sr.extra.get("theta_ref_raw", sr.extra["theta_ref"])[0], dtype=float)
    n = int(round(CTRL_T_STOP / ctrl.dt))
    t = np.arange(n + 1) * ctrl.dt
    R = ctrl.reference_table(ref_raw[: n + 1]).T
    xc = np.asarray(xc0.vector(), dtype=float)
    i_ref = np.empty(n + 1)
    for k in range(n + 1):
        meas = np.array([th[k], dp[k], om[k]])
        xc_n, i_k, _ = ctrl.update(xc, meas, R[:, k])
        if k == 0:
            i_ref[0] = float(i_k)
        xc = np.asarray(xc_n).ravel()
        if k < n:
            i_ref[k + 1] = float(ctrl.update(xc, meas, R[:, k])[1])
    ins = [(t[k], th[k], dp[k], ref_raw[k], om[k]) for k in range(n + 1)]
    return ins, [(t[k], i_ref[k]) for k in range(n + 1)]


def build_controller_fmu(folder, ctrl, xc0) -> Path:
    from .controller import controller_spec
    from .export import export_fmu

    return export_fmu(controller_spec(ctrl, xc0, stop_time=CTRL_T_STOP, meta={"what": "controller",
                                                                                "scene": "disturbance"}),
                      Path(folder) / f"{CONTROLLER}.fmu", 2)


def write_controller_cross_check(root, case=None, fmu=None) -> Path:
    """The controller's cross-check folder (cs only: the controller FMU has no model exchange)."""
    import tempfile

    from hydrogrip.dynamics.simulate import write_atomic

    ctrl, xc0, sr = case or controller_case()
    with tempfile.TemporaryDirectory(prefix="hydrogrip_xc_") as tmp:
        data = Path(fmu if fmu is not None else build_controller_fmu(tmp, ctrl, xc0)).read_bytes()
    ins, ref = controller_rows(ctrl, xc0, sr)
    d = model_dir(root, "cs", model=CONTROLLER)
    files = {f"{CONTROLLER}_in.csv": _csv(("time", *CTRL_INPUTS), ins),
             f"{CONTROLLER}_ref.csv": _csv(("time", "i_cmd"), ref),
             f"{CONTROLLER}_ref.opt": (f"StartTime, 0.0\nStopTime, {CTRL_T_STOP!r}\nStepSize, {ctrl.dt!r}\n"
                                       f"RelTol, {REL_TOL!r}\nOutputIntervalLength, {ctrl.dt!r}\n"),
             "README.md": _controller_readme()}
    write_atomic(d / f"{CONTROLLER}.fmu", lambda f: f.write(data), mode="wb")
    for name, text in files.items():
        write_atomic(d / name, lambda f, t=text: f.write(t))
    return d


def _controller_readme() -> str:
    return f"""# {CONTROLLER} (hydrogrip {__version__}, FMI 2.0 cs, {PLATFORM})

The discrete controller of hydrogrip's `disturbance` scene (load-feedforward law with speed feedback, 1 kHz):
`i_cmd` [A] from the measured bend `theta` [rad], pump differential pressure `dp` [Pa], pump speed `omega`
[rad/s] and the reference `theta_ref` [rad]. It samples its inputs at t_k = k ms and holds its command.

Inputs (`{CONTROLLER}_in.csv`): the measurements of hydrogrip's native closed-loop run of the scene (hold 60°,
20 N push on the ball from 1 s), one row per sample. Reference (`{CONTROLLER}_ref.csv`): the native law replayed
on those inputs, read after each 1 ms step with the step's inputs still set (at a sample instant the output has
direct feedthrough from the inputs present). Simulate as co-simulation with a 1 ms communication step.

Made with `hydrogrip export-fmu --cross-check DIR`; no licence is needed.
"""


def _readme(kind: str) -> str:
    how = ("co-simulation with the FMU's own Rosenbrock solver at a 1 ms communication step" if kind == "cs" else
           "model exchange with a variable-step integrator (RelTol 1e-6)")
    return f"""# {MODEL} (hydrogrip {__version__}, FMI 2.0 {kind}, {PLATFORM})

The plant of hydrogrip, a lumped simulator of the hydraulically driven soft gripper of Yamamoto et al.
(Advanced Robotics, 2026): `hydrogrip export-fmu` with its defaults (standard fidelity rung: current-loop motor,
leaking gear pump, constant-bulk oil, membrane reservoir, lumped fingers, a 2 kg object by weight contact),
starting at rest at zero current (`init = steady-state`).

Inputs (`{MODEL}_in.csv`): motor current command `i_cmd` [A] stepping from 0 to 1 A at 0.2 s, and a downward
push `F_d` [N] of 10 N on the object from 1.0 s to 1.5 s (each step as two rows at the same time).

Reference (`{MODEL}_ref.csv`): hydrogrip's native simulation of the same model and inputs (CasADi's CVODES,
rtol 1e-10), every 10 ms: mean finger bend `theta` [rad], pump differential pressure `dp` [Pa], pump speed
`omega` [rad/s] and the friction margin `slip_margin` [N]. Simulate as {how}.

Made with `hydrogrip export-fmu --cross-check DIR`; no licence is needed. Contact: the hydrogrip project.
"""
