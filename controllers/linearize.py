"""Exact linearisation of the CasADi plant, and the sampled-data loops built on it (python-control).

* :func:`linearize` — ``A = ∂f/∂x``, ``B = ∂f/∂u``, ``C = ∂h/∂x``, ``D = ∂h/∂u`` by CasADi's exact
  Jacobians at an operating point from :meth:`PlantModel.operating_point`, as a named
  :class:`control.StateSpace`. **Conserved oil.** The plant conserves the total oil ``c·x`` (output
  ``oil.total``; ``c A = 0``, ``c B = 0`` exactly), so A has one zero eigenvalue that is neither
  controllable nor observable through the other outputs. With ``reduce=True`` (default) the state
  ``reservoir.V`` is eliminated on the invariant manifold, ``δV_r = −Σ_{j≠r} c_j δx_j / c_r`` — an
  exact minimal realisation that keeps every other state's name; ``reduce=False`` keeps the full,
  singular A.
* :func:`discretize` — zero-order-hold discretisation at the controller's sample time (on states scaled
  by their nominal values, then scaled back), so the discrete loop is exact at the sample instants.
* :func:`loops` — the discrete controller blocks of :mod:`.control_law` linearised at the operating point
  and closed around the discrete plant: the **angle-loop** transfer ``L_θ(z) = C_θ(z) G_θ(z)`` broken at
  P_ref (inner loop closed), the **pressure-loop** transfer broken at the current command (outer loop
  open), and the closed loop from (θ_ref, F_d) to (θ, Δp, P_ref, i_cmd). Margins come from
  :func:`control.stability_margins`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hydrogrip.dynamics.errors import InputError

from ._lazy import lazy_module
from .control_law import Controller

control = lazy_module("control")  # python-control, imported when first used (~2.7 s)

CONSERVED_OUTPUT = "oil.total"
ELIMINATED_STATE = "reservoir.V"


def signal_name(name: str) -> str:
    """python-control name of a model variable: dots become underscores (``motor.omega`` → ``motor_omega``);
    python-control reserves ``.`` in signal names."""
    return name.replace(".", "_")


def _jacobian_function(model) -> ca.Function:
    """The model's exact (A, B, C, D) Function (built once, owned by the model: ``model.derived``)."""
    return model.derived.jacobians


def jacobians(model, x, u, p=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Exact (A, B, C, D) of the plant at (x, u, p), full state (SI)."""
    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    A, B, C, D = (np.asarray(M, dtype=float) for M in _jacobian_function(model)(x, u, p))
    return A, B, C, D


def reduce_conserved(model, A, B, C, D):
    """Eliminate ``reservoir.V`` on the oil-conservation manifold (exact minimal realisation).

    Returns ``(A, B, C, D, state_names, output_names)`` without the eliminated state and without the
    constant ``oil.total`` output.
    """
    r = model.index("x", ELIMINATED_STATE)
    io = model.index("y", CONSERVED_OUTPUT)
    c = C[io]
    if abs(c[r]) == 0:
        raise InputError("the oil invariant does not involve reservoir.V; cannot reduce")
    keep = [j for j in range(A.shape[0]) if j != r]
    g = -c[keep] / c[r]                      # δx_r = g · δx_keep
    Ar = A[np.ix_(keep, keep)] + np.outer(A[keep, r], g)
    Br = B[keep]
    yk = [i for i in range(C.shape[0]) if i != io]
    Cr = C[np.ix_(yk, keep)] + np.outer(C[yk, r], g)
    Dr = D[yk]
    return Ar, Br, Cr, Dr, [model.state_names[j] for j in keep], [model.output_names[i] for i in yk]


def linearize(model, theta: float, p=None, reduce: bool = True, op=None, **inputs) -> control.StateSpace:
    """The plant linearised at the steady state with every finger at ``theta`` [rad].

    Parameters
    ----------
    model : PlantModel
    theta : float
        Bend angle of the operating point [rad].
    p : array, optional
        Parameter vector (default nominal).
    reduce : bool
        Eliminate the conserved oil (see module docstring).
    op : (x, u), optional
        Use this operating point instead of solving for it.
    **inputs :
        Other inputs at the operating point (``F_d`` [N] …).

    Returns
    -------
    control.StateSpace
        Continuous time; named states, inputs (``i_cmd``/``u``, ``F_d`` …) and outputs (SI; dots in
        names become underscores, :func:`signal_name`). The
        operating point is in ``sys.x_op``, ``sys.u_op``, ``sys.y_op`` (attributes added here).
    """
    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    x, u = op if op is not None else model.operating_point(theta, p=p, **inputs)
    A, B, C, D = jacobians(model, x, u, p)
    snames, ynames = model.state_names, model.output_names
    if reduce:
        A, B, C, D, snames, ynames = reduce_conserved(model, A, B, C, D)
    sys = control.ss(A, B, C, D, states=[signal_name(n) for n in snames],
                     inputs=[signal_name(n) for n in model.input_names],
                     outputs=[signal_name(n) for n in ynames], name="plant")
    sys.x_op, sys.u_op = np.asarray(x), np.asarray(u)
    sys.y_op = np.asarray(model.out(x, u, p)).ravel()
    sys.nominals = np.array([v.nominal for v in model.states if v.name in snames])
    sys.model_states, sys.model_outputs = list(snames), list(ynames)
    return sys


def discretize(sys: control.StateSpace, dt: float, nominals=None) -> control.StateSpace:
    """ZOH discretisation at ``dt`` [s], computed on states scaled by ``nominals`` (well conditioned)."""
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    N = np.ones(A.shape[0]) if nominals is None else np.asarray(nominals, dtype=float)
    As, Bs = A * (N[None, :] / N[:, None]), B / N[:, None]
    from scipy.linalg import expm

    n, m = Bs.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = As * dt, Bs * dt
    E = expm(M)
    Ad = E[:n, :n] * (N[:, None] / N[None, :])
    Bd = E[:n, n:] * N[:, None]
    return control.ss(Ad, Bd, C, D, dt, states=list(sys.state_labels), inputs=list(sys.input_labels),
                      outputs=list(sys.output_labels), name=f"{sys.name}_d")


@dataclass
class Loops:
    """Linear discrete loops of the controller on the plant at one operating point."""

    plant: control.StateSpace          # continuous, reduced, named
    plant_d: control.StateSpace        # ZOH-discretised
    angle_loop: control.StateSpace     # L_θ(z): P_ref → (through inner loop, plant, angle PI) → P_c
    pressure_loop: control.StateSpace  # L_p(z): i_cmd → (plant, pressure PI + ω feedforward) → −i
    closed: control.StateSpace         # (theta_ref, d_P, F_d) → (theta, dp, P_ref, i_cmd, P_c), with f'(θ) feedforward
    dt: float

    def margins(self, which: str = "angle") -> dict:
        """Gain margin [dB], phase margin [deg], crossover [Hz] of the angle or pressure loop."""
        return loop_margins(self.angle_loop if which == "angle" else self.pressure_loop, self.dt)


def loop_margins(L, dt: float | None = None, f_min: float = 1e-4, n: int = 1500) -> dict:
    """Margins of a loop transfer ``L`` (negative feedback), by :func:`control.stability_margins` on a
    dense frequency response (``frd`` method: robust for the badly scaled plant, where the polynomial
    method loses the low-frequency crossover).

    Returns ``gain_margin_db`` (inf when the phase never crosses −180°), ``phase_margin_deg`` (inf when
    |L| never crosses 1), ``crossover_hz`` (the gain crossover that sets the phase margin),
    ``phase_crossover_hz``, ``stability_margin`` (min |1 + L|). Frequencies span ``f_min`` to Nyquist
    (discrete) or 1 kHz (continuous).
    """
    dt = dt if dt is not None else (L.dt if L.isdtime(strict=True) else None)
    f_max = 0.999 / (2 * dt) if dt else 1e3
    w = 2 * math.pi * np.logspace(math.log10(f_min), math.log10(f_max), n)
    resp = control.frequency_response(L, w)
    F = control.frd(np.asarray(resp.complex).reshape(1, 1, -1), w, dt=dt if dt else 0)
    gm, pm, sm_, wpc, wgc, wms = control.stability_margins(F, returnall=False)
    gm_db = 20 * math.log10(gm) if (gm is not None and np.isfinite(gm) and gm > 0) else float("inf")
    return {"gain_margin_db": float(gm_db), "phase_margin_deg": float(pm) if np.isfinite(pm) else float("inf"),
            "crossover_hz": float(wgc) / (2 * math.pi) if np.isfinite(wgc) else float("nan"),
            "phase_crossover_hz": float(wpc) / (2 * math.pi) if np.isfinite(wpc) else float("nan"),
            "stability_margin": float(sm_)}


def _ff_slopes(ctrl: Controller, P_ref: float, omega: float) -> tuple[float, float]:
    Ps, ws = ca.SX.sym("P"), ca.SX.sym("w")
    i = ctrl.current_feedforward(Ps, ws)
    f = ca.Function("ff", [Ps, ws], [ca.jacobian(i, Ps), ca.jacobian(i, ws)])
    a, b = f(P_ref, omega)
    return float(a), float(b)


def loops(model, ctrl: Controller, theta: float, p=None, kp: float | None = None, ki: float | None = None,
          sys: control.StateSpace | None = None, **inputs) -> Loops:
    """Linear discrete loops at the operating point θ (plant parameters ``p``, controller nominal).

    ``kp``, ``ki`` override the angle gains (default: the controller's, scheduled at θ).
    """
    dt = ctrl.dt
    sys = sys if sys is not None else linearize(model, theta, p=p, **inputs)
    Pd = discretize(sys, dt, sys.nominals)
    if kp is None or ki is None:
        k0, i0 = ctrl.gains_at(theta)
        kp = float(k0) if kp is None else kp
        ki = float(i0) if ki is None else ki
    pg = ctrl.pressure
    yop = dict(zip(model.output_names, sys.y_op))
    g_P, g_w = _ff_slopes(ctrl, yop["dp_meas"], yop["omega"])
    act = model.actuator
    dist = [n for n in model.input_names if n != act]
    # outer PI:  z+ = z + T ki e,  P_c = z + kp e,  e = θ_ref − θ_meas
    Co = control.ss([[1.0]], [[dt * ki, -dt * ki]], [[1.0]], [[kp, -kp]], dt,
                    inputs=["theta_ref", "theta_meas"], outputs=["P_c"], states=["z_theta"], name="angle_pi")
    # inner: i = g_P P_ref + g_w ω + kpp (P_ref − Δp_meas) + z_p,  z_p+ = z_p + T kip (P_ref − Δp_meas)
    Ci = control.ss([[1.0]], [[dt * pg.ki, -dt * pg.ki, 0.0]], [[1.0]], [[g_P + pg.kp, -pg.kp, g_w]], dt,
                    inputs=["P_ref", "dp_meas", "omega"], outputs=[act], states=["z_p"], name="pressure_pi")
    # feedforward slope f'(θ) (2-DOF path θ_ref → P_ref), central difference of the smooth static curve
    h = 1e-5
    g_f = float((ctrl.f(theta + h) - ctrl.f(theta - h)) / (2 * h))
    Ff = control.ss([], [], [], [[g_f]], dt, inputs=["theta_ref"], outputs=["P_ff"], name="feedforward")
    s_ref = control.summing_junction(inputs=["P_c", "P_ff", "d_P"], output="P_ref", dt=dt, name="P_sum")
    closed = control.interconnect([Pd, Co, Ci, Ff, s_ref], inputs=["theta_ref", "d_P"] + dist,
                                  outputs=["theta", "dp", "P_ref", act, "P_c"], name="closed_loop", check_unused=False)
    # angle loop broken at P_ref: L = −(P_c / P_ref) with θ_ref = 0
    G_open = control.interconnect([Pd, Ci], inputs=["P_ref"], outputs=["theta_meas"], name="G_theta", check_unused=False)
    C_theta = control.ss([[1.0]], [[-dt * ki]], [[1.0]], [[-kp]], dt, inputs=["theta_meas"], outputs=["P_c"],
                         name="angle_pi_fb")
    L_theta = -control.interconnect([G_open, C_theta], inputs=["P_ref"], outputs=["P_c"], name="L_theta", check_unused=False)
    # pressure loop broken at the current command (outer loop open, P_ref = 0)
    Ci_fb = control.ss([[1.0]], [[-dt * pg.ki, 0.0]], [[1.0]], [[-pg.kp, g_w]], dt,
                       inputs=["dp_meas", "omega"], outputs=["i_fb"], name="pressure_pi_fb")
    L_p = -control.interconnect([Pd, Ci_fb], inputs=[act], outputs=["i_fb"], name="L_p", check_unused=False)
    return Loops(sys, Pd, L_theta, L_p, closed, dt)


def bandwidth_hz(model, theta: float, p=None, **inputs) -> float:
    """The plant's bandwidth at θ [Hz]: the largest natural frequency |λ|/2π of the linearised plant
    seen through the drive, i.e. with the drive's current loop (state ``motor.i``, τ_i) taken as
    instantaneous (singular perturbation ``i = i_cmd``) and the sensors' lags removed the same way.

    At the standard rung this is the oil/pump-inertia mode (~56 Hz at 60°, 2 kg); a discrete controller
    must sample well above it (:func:`.control_law.check_rate`).
    """
    # the same matrices as linearize(), without building a python-control system (whose import costs ~2.7 s
    # and which every closed-loop scene's rate check would otherwise pay)
    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    x, u = model.operating_point(theta, p=p, **inputs)
    A, B, C, D = jacobians(model, x, u, p)
    A, _, _, _, snames, _ = reduce_conserved(model, A, B, C, D)
    A = np.asarray(A)
    fast = [i for i, n in enumerate(snames) if signal_name(n) in ("motor_i", "sensor_theta", "sensor_dp")]
    slow = [i for i in range(A.shape[0]) if i not in fast]
    if fast:
        Aff = A[np.ix_(fast, fast)]
        A = A[np.ix_(slow, slow)] - A[np.ix_(slow, fast)] @ np.linalg.solve(Aff, A[np.ix_(fast, slow)])
    if A.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(A)))) / (2 * math.pi)
