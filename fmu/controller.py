"""The controller FMU (co-simulation only): the discrete 2-DOF angle loop + inner pressure loop of
:class:`hydrogrip.controllers.control_law.Controller`, the same law, exported to C.

Interface: inputs ``theta`` [rad] (measured mean bend), ``dp`` [Pa] (measured differential pressure),
``theta_ref`` [rad], ``omega`` [rad/s] (measured pump speed: the speed feedback and the drive's voltage and
speed caps use it); output ``i_cmd`` [A]; discrete states ``z_theta`` [Pa], ``z_p`` [A], ``i_prev`` [A]
(the controller's memory, start values settable for a bumpless start); tunable parameters ``kp``
[Pa/rad], ``ki`` [Pa/(rad·s)], ``pressure.kp`` [A/Pa], ``pressure.ki`` [A/(Pa·s)], ``p_limit``,
``p_min`` [Pa], ``i_limit`` [A], ``k_relief`` [A/Pa]; fixed ``rate_hz`` [Hz].

Timing (the same as the native loop of :mod:`hydrogrip.controllers.loop`): the law runs at
``t_k = t_start + k / rate_hz`` on the inputs present at ``t_k`` and its command is held until
``t_{k+1}``. At a sample instant the output has direct feedthrough from the inputs (set the inputs,
then read ``i_cmd``); a Gauss–Seidel master (plant outputs → controller → plant input → step) therefore
reproduces the native loop exactly, a Jacobi master (libcosim's fixed-step algorithm) adds one
communication step of delay.

The law's CasADi expressions are taken from :meth:`Controller.update` itself, built with symbolic
gains and limits (see :func:`_law_expressions`), so that no equation is written twice; the no-load
feedforward f(θ_ref) is the static model's CasADi Function ``f``, evaluated in C at every sample.
"""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np

from hydrogrip.controllers import control_law
from hydrogrip.controllers.control_law import Controller, ControllerState, GainSchedule

from .spec import FmuSpec, FmuVariable, check_spec_args, inclusive_lo, vr_offsets

__all__ = ["PARAMS", "INPUTS", "OUTPUTS", "STATES", "N_LAW_STATES", "controller_spec"]

#: tunable parameters: (FMU name, where in the Controller, unit, description)
PARAMS = (
    ("kp", "angle.kp", "Pa/rad", "angle-loop proportional gain K_P"),
    ("ki", "angle.ki", "Pa/(rad.s)", "angle-loop integral gain K_I"),
    ("pressure.kp", "pressure.kp", "A/Pa", "pressure-loop proportional gain"),
    ("pressure.ki", "pressure.ki", "A/(Pa.s)", "pressure-loop integral gain"),
    ("p_limit", "params.p_limit", "Pa", "largest differential pressure commanded (FEM-safe 3.5 MPa)"),
    ("p_min", "params.p_min", "Pa", "smallest differential pressure commanded"),
    ("i_limit", "params.i_limit", "A", "current command limit"),
    ("k_relief", "params.k_relief", "A/Pa", "gain of the pressure relief cap"),
    ("rate_hz", "params.rate_hz", "Hz", "controller sample rate"),
)
INPUTS = (("theta", "rad", "measured mean finger bend angle", -np.pi, 2 * np.pi),
          ("dp", "Pa", "measured pump differential pressure", -1e8, 1e8),
          ("theta_ref", "rad", "reference bend angle", 0.0, np.pi),
          ("omega", "rad/s", "measured pump shaft speed (speed feedback, drive voltage and speed caps)", -1e5, 1e5))
OUTPUTS = (("i_cmd", "A", "motor current command (held over the sample)"),
           ("P_ref", "Pa", "differential-pressure reference of the inner loop"),
           ("theta_e", "rad", "angle error θ_ref − θ at the last sample"))
STATES = (("z_theta", "Pa", "angle-loop integrator (its contribution to P_ref)"),
          ("z_p", "A", "pressure-loop integrator (its contribution to i_cmd)"),
          ("i_prev", "A", "last current command"),
          ("d_hat", "Pa", "load-pressure estimate Δp − f(θ) (structure load-ff)"),
          ("theta_f", "rad", "reference after the prefilter 1/(ref_tau s + 1) (the input itself when ref_tau = 0)"),
          ("pf_started", "1", "1 once the prefilter has taken its first sample (it starts at that sample's value)"))
#: how many of STATES are the law's own state (ControllerState); the rest are the prefilter's
N_LAW_STATES = ControllerState.SIZE


def _law_expressions(ctrl: Controller, sym: dict):
    """``(xc, meas, ref), (xc_next, i_cmd, log)`` of the controller's own law, with gains and limits
    replaced by the SX symbols in ``sym`` (so they become FMU parameters)."""
    params = SimpleNamespace(**{**ctrl.params.values(), **{k.split(".")[1]: sym[n] for n, k, *_ in PARAMS
                                                           if k.startswith("params.")}})
    pressure = SimpleNamespace(kp=sym["pressure.kp"], ki=sym["pressure.ki"])
    return ctrl.update_expressions(params, pressure)


def controller_spec(ctrl: Controller, xc0: ControllerState | None = None, *,
                    identifier: str = "hydrogrip_controller", stop_time: float = 5.0, meta=None) -> FmuSpec:
    """The FMU view of a :class:`Controller` (constant angle gains; the reference prefilter as in the native
    loop: ``θ_f,k = a θ_f,k−1 + (1 − a) θ_ref,k``, ``a = exp(−T/ref_tau)``, started at the first sample's value)."""
    stop_time = check_spec_args("controller_spec", identifier, stop_time)
    if isinstance(ctrl.angle, GainSchedule):
        raise ValueError("the controller FMU takes constant angle gains (kp, ki), not a gain schedule")
    xc0 = xc0 or ControllerState()
    start = {"kp": ctrl.angle.kp, "ki": ctrl.angle.ki, "pressure.kp": ctrl.pressure.kp,
             "pressure.ki": ctrl.pressure.ki, **{n: getattr(ctrl.params, k.split(".")[1]) for n, k, *_ in PARAMS
                                                 if k.startswith("params.")}}
    sym = {n: ca.SX.sym(n) for n, *_ in PARAMS}
    (xc, meas, ref), (xc_next, i_cmd, log) = _law_expressions(ctrl, sym)
    # FMU inputs → the law's measurement and reference vectors
    u = ca.SX.sym("u", len(INPUTS))
    theta, dp, theta_in, omega = u[0], u[1], u[2], u[3]
    z = ca.SX.sym("z", len(STATES))
    nl = N_LAW_STATES
    if ctrl.params.ref_tau > 0:
        a = float(np.exp(-ctrl.dt / ctrl.params.ref_tau))
        theta_ref = ca.if_else(z[nl + 1] > 0.5, (1.0 - a) * theta_in + a * z[nl], theta_in)
    else:
        theta_ref = theta_in
    if ctrl.feedforward == "none":
        ff = ca.SX(0)
    else:
        ff = ctrl.static.fn["f"](theta_ref, ctrl.static.p)
    p = ca.vertcat(*[sym[n] for n, *_ in PARAMS])
    law_in, law_out = [xc, meas, ref], ca.vertcat(xc_next, i_cmd, log)
    subst = ca.substitute([law_out], law_in, [z[:nl], ca.vertcat(theta, dp, omega),
                                              ca.vertcat(theta_ref, ff, sym["kp"], sym["ki"])])[0]
    nz = len(STATES)
    names = list(control_law.LOG_NAMES)
    z_next = ca.vertcat(subst[:nl], theta_ref, ca.SX(1.0))
    i_out = subst[nl]
    log_v = subst[nl + 1:]
    y = ca.vertcat(i_out, log_v[names.index("P_ref")], log_v[names.index("theta_e")])
    update = ca.Function("update", [z, u, p], [z_next, y])

    nu, ny, np_ = len(INPUTS), len(OUTPUTS), len(PARAMS)
    off = vr_offsets(0, nu, ny, np_, nz)
    V = [FmuVariable("time", 0, "time", 0, "independent", "continuous", "simulation time", "s")]
    for i, (n, un, d, lo, hi) in enumerate(INPUTS):
        V.append(FmuVariable(n, off["u"] + i, "u", i, "input", "continuous", d, un, start=0.0, lo=lo, hi=hi))
    for i, (n, un, d) in enumerate(OUTPUTS):
        V.append(FmuVariable(n, off["y"] + i, "y", i, "output" if n == "i_cmd" else "local", "discrete", d, un))
    for i, (n, k, un, d) in enumerate(PARAMS):
        lo, hi, lo_open = _bounds(ctrl, k)
        V.append(FmuVariable(n, off["p"] + i, "p", i, "parameter", "fixed" if n == "rate_hz" else "tunable", d,
                             un, start=float(start[n]), initial="exact", lo=inclusive_lo(lo, lo_open), hi=hi))
    for i, (n, un, d) in enumerate(STATES):
        z0 = float(xc0.vector()[i]) if i < N_LAW_STATES else 0.0
        V.append(FmuVariable(n, off["z"] + i, "z", i, "local", "discrete", d, un, start=z0, initial="exact"))
    # dependencies of the output at the initial time and at sample instants: the inputs
    in_vrs = [off["u"] + i for i in range(nu)]
    deps_y = [[in_vrs[c] for c in range(nu) if ca.depends_on(y[r], u[c])] for r in range(ny)]
    out_vr = off["y"]
    spec = FmuSpec("hydrogrip controller", identifier,
                   "Discrete 2-DOF angle controller + pressure loop of the hydrogrip gripper (paper eq. (30)), "
                   f"{ctrl.params.rate_hz:g} Hz", 0, nu, ny, np_, nz, V, {"update": update},
                   {out_vr: deps_y[0]}, {}, {out_vr: deps_y[0]},
                   p_rate=[n for n, *_ in PARAMS].index("rate_hz"),
                   experiment=dict(startTime=0.0, stopTime=float(stop_time), stepSize=1.0 / ctrl.params.rate_hz),
                   meta=dict(meta or {}, what="controller", anti_windup=ctrl.anti_windup, feedforward=ctrl.feedforward,
                             structure=ctrl.structure, ref_tau=ctrl.params.ref_tau, k_speed=ctrl.params.k_speed,
                             friction_ff=ctrl.friction_ff, fidelity=ctrl.model.fidelity.as_dict()), me=False,
                   y_init_z=[[n for n, *_ in STATES].index("i_prev") if o == "i_cmd" else -1 for o, *_ in OUTPUTS])
    return spec


def _bounds(ctrl: Controller, key: str):
    group, name = key.split(".")
    ps = {"angle": ctrl.angle, "pressure": ctrl.pressure, "params": ctrl.params}[group]
    m = type(ps).spec(name)
    return float(m["lo"]), float(m["hi"]), bool(m.get("lo_open", False))
