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

__all__ = ["control", "CONSERVED_OUTPUT", "ELIMINATED_STATE", "signal_name", "jacobians", "reduce_conserved",
           "linearize", "discretize", "encoder_augment", "measured_plant", "Loops", "loop_margins", "LinearLaw",
           "Z_THETA", "linear_law", "loops", "linear_push_dip", "bandwidth_hz", "closed_loop_bandwidth_hz",
           "stability_radius"]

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

    Raises
    ------
    InputError, SolverError
        As :meth:`PlantModel.operating_point` (an angle out of range, no steady state there).

    Examples
    --------
    The static gain from the current to the bend equals the slope dθ/di of the operating points (a central
    difference of two Newton solves), and the reduced no-load plant is stable:

    >>> import math
    >>> from hydrogrip.controllers.linearize import linearize
    >>> from hydrogrip.dynamics.plant import Fidelity, PlantModel
    >>> model = PlantModel(Fidelity.named("minimal", object="none"))
    >>> sys = linearize(model, math.radians(40.0))
    >>> sys.state_labels       # reservoir.V eliminated on the oil invariant
    ['finger_theta', 'motor_omega']
    >>> gain = sys.dcgain()[sys.output_labels.index("theta"), sys.input_labels.index("i_cmd")]
    >>> h = 1e-4
    >>> (_, ua), (_, ub) = (model.operating_point(math.radians(40.0) + d) for d in (-h, h))
    >>> bool(abs(gain - 2 * h / (ub[0] - ua[0])) <= 1e-6 * gain)
    True
    >>> bool(max(sys.poles().real) < 0)
    True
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


def encoder_augment(A, B, C, D, i_omega: int):
    """The sampled plant ``(A, B, C, D)`` with its speed row ``i_omega`` replaced by the encoder's reading of
    the noisy sensors: the loop integrates the shaft angle by the trapezoidal rule between samples, so the
    count difference over a sample reads, apart from its quantisation, ``(ω_k + ω_(k−1))/2``. One state is
    added, ``ω_(k−1)`` (last). Arrays; returns ``(A', B', C', D')``."""
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    if B.shape[0] != A.shape[0]:
        B = B.reshape(A.shape[0], -1)
    n, m = A.shape[0], B.shape[1]
    cw, dw = C[i_omega].copy(), D[i_omega].reshape(-1).copy()
    A2 = np.zeros((n + 1, n + 1))
    A2[:n, :n], A2[n, :n] = A, cw
    B2 = np.vstack([B, dw.reshape(1, m)])
    C2 = np.hstack([C, np.zeros((C.shape[0], 1))])
    C2[i_omega, :n], C2[i_omega, n] = 0.5 * cw, 0.5
    D2 = D.reshape(C.shape[0], m).copy()
    D2[i_omega] = 0.5 * dw
    return A2, B2, C2, D2


def measured_plant(model, Pd):
    """The discrete plant as the controller samples it: ``Pd`` itself, or with the encoder's speed
    (:func:`encoder_augment`) when the model's sensors are ``noisy``."""
    from .loop import noisy_readout

    if not noisy_readout(model):
        return Pd
    i = list(Pd.output_labels).index("omega")
    A, B, C, D = encoder_augment(Pd.A, Pd.B, Pd.C, Pd.D, i)
    out = control.ss(A, B, C, D, Pd.dt, states=list(Pd.state_labels) + ["encoder_omega_prev"],
                     inputs=list(Pd.input_labels), outputs=list(Pd.output_labels), name=Pd.name)
    return out


@dataclass
class Loops:
    """Linear discrete loops of the controller on the plant at one operating point."""

    plant: control.StateSpace          # continuous, reduced, named
    plant_d: control.StateSpace        # ZOH-discretised
    angle_loop: control.StateSpace     # L_θ(z): P_ref → (through inner loop, plant, angle PI) → P_c
    pressure_loop: control.StateSpace  # L_p(z): i_cmd → (plant, pressure PI + ω feedforward) → −i
    closed: control.StateSpace         # (theta_ref, d_P, F_d) → (theta, dp, i_cmd), with the exact df/dθ feedforward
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


@dataclass
class LinearLaw:
    """The control law linearised about an operating point (exact CasADi Jacobians of
    :meth:`Controller.update`): ``xc⁺ = A xc + Bm meas + Br ref``, ``i_cmd = C xc + Dm meas + Dr ref``
    (deviations; ``meas = [θ_meas, Δp_meas, ω]``, ``ref = [θ_ref, P_ff, K_P, K_I]``; ``P_ff`` enters the
    law where f(θ_ref) does, so it doubles as an injection point at the angle loop's output)."""

    A: np.ndarray
    Bm: np.ndarray
    Br: np.ndarray
    C: np.ndarray
    Dm: np.ndarray
    Dr: np.ndarray
    dt: float
    f_slope: float          # df/dθ at θ_ref [Pa/rad], exact

    def without(self, idx) -> "LinearLaw":
        keep = [j for j in range(self.A.shape[0]) if j not in set(idx)]
        return LinearLaw(self.A[np.ix_(keep, keep)], self.Bm[keep], self.Br[keep], self.C[:, keep], self.Dm,
                         self.Dr, self.dt, self.f_slope)

    def response(self, f) -> tuple[np.ndarray, np.ndarray]:
        """Frequency responses at ``f`` [Hz]: ``K`` (n_f × 3, meas → i_cmd) and ``R`` (n_f × 4, ref → i_cmd)."""
        z = np.exp(1j * 2 * np.pi * np.asarray(f) * self.dt)
        n = self.A.shape[0]
        M = z[:, None, None] * np.eye(n)[None] - self.A[None]
        Xm = np.linalg.solve(M, np.broadcast_to(self.Bm, (len(z),) + self.Bm.shape))
        Xr = np.linalg.solve(M, np.broadcast_to(self.Br, (len(z),) + self.Br.shape))
        return self.C[0] @ Xm + self.Dm[0][None], self.C[0] @ Xr + self.Dr[0][None]

    def ss(self, name="law"):
        """python-control system: inputs ``theta_ref, d_P, theta_meas, dp_meas, omega`` → ``i_cmd`` (the
        actuator's name is set by the caller); θ_ref drives both the reference and, through df/dθ, P_ff."""
        Bref = np.column_stack([self.Br[:, 0] + self.f_slope * self.Br[:, 1], self.Br[:, 1], self.Bm])
        Dref = np.column_stack([self.Dr[:, 0] + self.f_slope * self.Dr[:, 1], self.Dr[:, 1], self.Dm])
        return Bref, Dref


#: the law's state that is the angle integrator z_θ (dropped from the law with the angle PI open)
Z_THETA = 0


def linear_law(ctrl: Controller, x, u, theta_ref: float, p=None, kp=None, ki=None) -> LinearLaw:
    """:class:`LinearLaw` of ``ctrl`` at the plant's steady state ``(x, u)`` held at ``theta_ref`` [rad]
    with angle gains ``kp``, ``ki`` (default: the controller's, scheduled at θ_ref)."""
    model = ctrl.model
    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    y = np.asarray(model.out(x, u, p)).ravel()
    meas = ctrl.measure(y)
    k0, i0 = ctrl.gains_at(theta_ref)
    kp = float(k0) if kp is None else float(kp)
    ki = float(i0) if ki is None else float(ki)
    xc = ctrl.steady_state(x, u, theta_ref, p=p).vector()
    ref = np.array([theta_ref, float(ctrl.f(theta_ref)), kp, ki])
    A, Bm, Br, C, Dm, Dr = (np.asarray(M, dtype=float) for M in ctrl.update_jacobian(xc, meas, ref))
    return LinearLaw(A, Bm, Br, C, Dm, Dr, ctrl.dt, float(ctrl.f_slope(theta_ref)))


def loops(model, ctrl: Controller, theta: float, p=None, kp: float | None = None, ki: float | None = None,
          sys: control.StateSpace | None = None, **inputs) -> Loops:
    """Linear discrete loops at the operating point θ (plant parameters ``p``, controller nominal).

    The controller block is :func:`linear_law`, the exact linearisation of the law the closed loop runs
    (whatever its structure). ``kp``, ``ki`` override the angle gains (default: the controller's, scheduled
    at θ).
    """
    dt = ctrl.dt
    sys = sys if sys is not None else linearize(model, theta, p=p, **inputs)
    Pd = measured_plant(model, discretize(sys, dt, sys.nominals))
    if kp is None or ki is None:
        k0, i0 = ctrl.gains_at(theta)
        kp = float(k0) if kp is None else kp
        ki = float(i0) if ki is None else ki
    act = model.actuator
    dist = [n for n in model.input_names if n != act]
    law = linear_law(ctrl, sys.x_op, sys.u_op, theta, p=p, kp=kp, ki=ki)
    nxc = law.A.shape[0]
    xcn = [f"xc{j}" for j in range(nxc)]
    B, D = law.ss()
    law_sys = control.ss(law.A, B, law.C, D, dt, inputs=["theta_ref", "d_P", "theta_meas", "dp_meas", "omega"],
                         outputs=[act], states=xcn, name="law")
    closed = control.interconnect([Pd, law_sys], inputs=["theta_ref", "d_P"] + dist,
                                  outputs=["theta", "dp", act], name="closed_loop", check_unused=False)
    # angle loop broken at the angle PI's output: the law without the angle PI (K_P = K_I = 0, z_θ dropped)
    # from the injection d_P to θ_meas, closed with the PI  P_c = K_P e + z_θ,  z_θ⁺ = z_θ + T K_I e
    law0 = linear_law(ctrl, sys.x_op, sys.u_op, theta, p=p, kp=0.0, ki=0.0).without([Z_THETA])
    B0, D0 = law0.ss()
    law0_sys = control.ss(law0.A, B0, law0.C, D0, dt, inputs=["theta_ref", "P_c", "theta_meas", "dp_meas", "omega"],
                          outputs=[act], states=xcn[1:], name="law0")
    G_open = control.interconnect([Pd, law0_sys], inputs=["P_c"], outputs=["theta_meas"], name="G_theta",
                                  check_unused=False)
    C_theta = control.ss([[1.0]], [[-dt * ki]], [[1.0]], [[-kp]], dt, inputs=["theta_meas"], outputs=["P_out"],
                         name="angle_pi_fb")
    L_theta = -control.interconnect([G_open, C_theta], inputs=["P_c"], outputs=["P_out"], name="L_theta",
                                    check_unused=False)
    # inner loop broken at the current command (angle PI open): L = −(law0: meas → i) · (plant: i → meas)
    fb = control.ss(law0.A, law0.Bm, law0.C, law0.Dm, dt, inputs=["theta_meas", "dp_meas", "omega"],
                    outputs=["i_fb"], states=xcn[1:], name="law0_fb")
    L_p = -control.interconnect([Pd, fb], inputs=[act], outputs=["i_fb"], name="L_p", check_unused=False)
    return Loops(sys, Pd, L_theta, L_p, closed, dt)


def linear_push_dip(model, ctrl: Controller, theta: float, p=None, push: float = 20.0, duration: float = 1.0,
                    horizon: float = 3.0) -> float:
    """Largest |θ − θ_ref| [rad] of the *linear* sampled closed loop (:func:`loops`, ``closed``) under a push
    ``F_d`` = ``push`` [N] for ``duration`` [s] at the hold θ: the figure the tuner's model predicts. The hinge
    friction enters linearised at rest (the slope of its smooth tanh at θ̇ = 0, a stiff viscous damper), so the
    nonlinear plant, whose friction saturates once the fingers slide, dips further."""
    lp = loops(model, ctrl, theta, p=p)
    cl = lp.closed
    n = int(round(horizon / ctrl.dt))
    U = np.zeros((len(cl.input_labels), n))
    U[list(cl.input_labels).index("F_d"), 1:1 + int(round(duration / ctrl.dt))] = push
    r = control.forced_response(cl, T=np.arange(n) * ctrl.dt, U=U)
    return float(np.max(np.abs(np.asarray(r.outputs)[list(cl.output_labels).index("theta")])))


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


def closed_loop_bandwidth_hz(model, ctrl: Controller, theta: float, p=None, n: int = 400) -> tuple[float, float]:
    """``(bandwidth [Hz], largest closed-loop |pole|)`` of the sampled loop at the hold θ [rad]: the highest
    gain crossover of the angle loop (broken at the angle PI's output) and of the loop broken at the current
    command (angle PI open), both from the plant's ZOH discretisation at the controller's rate and the
    law's exact linearisation (:func:`linear_law`). Plant poles that are fast and well damped do not count:
    they have no crossover (a 10× sharper friction smoothing adds a stable pole near 750 Hz and no
    crossover). numpy only (no python-control), so a closed-loop scene can call it cheaply."""
    from scipy.linalg import expm

    from .tuning import closed_loop_matrix, margins_from_response, pi_response

    p = model.p_nominal if p is None else np.asarray(p, dtype=float)
    x, u = model.operating_point(theta, p=p)
    A, B, C, D = jacobians(model, x, u, p)
    A, B, C, D, snames, ynames = reduce_conserved(model, A, B, C, D)
    N = np.array([v.nominal for v in model.states if v.name in snames], dtype=float)
    dt = ctrl.dt
    iu = model.index("u", model.actuator)
    As, Bs = A * (N[None, :] / N[:, None]), B[:, [iu]] / N[:, None]
    nx = As.shape[0]
    M = np.zeros((nx + 1, nx + 1))
    M[:nx, :nx], M[:nx, nx:] = As * dt, Bs * dt
    E = expm(M)
    Ad = E[:nx, :nx] * (N[:, None] / N[None, :])
    Bd = E[:nx, nx] * N
    rows = [ynames.index(k) for k in ("theta_meas", "dp_meas", "omega")]
    Cm, Dm = C[rows], D[rows, iu]
    from .loop import noisy_readout

    if noisy_readout(model):       # the encoder's speed (measured_plant)
        Ad, Bd, Cm, Dm = encoder_augment(Ad, Bd[:, None], Cm, Dm[:, None], 2)
        Bd, Dm, nx = Bd[:, 0], Dm[:, 0], nx + 1
    f = np.logspace(-3, math.log10(0.999 / (2 * dt)), n)
    z = np.exp(1j * 2 * np.pi * f * dt)
    X = np.linalg.solve(z[:, None, None] * np.eye(nx)[None] - Ad[None], np.broadcast_to(Bd, (n, nx))[..., None])[..., 0]
    G = X @ Cm.T + Dm[None, :]
    kp, ki = (float(v) for v in ctrl.gains_at(theta))
    law0 = linear_law(ctrl, x, u, theta, p=p, kp=0.0, ki=0.0).without([Z_THETA])
    K, R = law0.response(f)
    KG = np.sum(K * G, axis=1)
    L_inner = -KG
    L_angle = pi_response(f, dt, kp, ki / kp if kp > 0 else 0.0) * G[:, 0] * R[:, 1] / (1.0 - KG)
    _, _, wc = margins_from_response(np.vstack([L_angle, L_inner]), f)
    bw = float(np.nanmax(wc)) if np.any(np.isfinite(wc)) else 0.0
    Mcl = closed_loop_matrix(Ad, Bd, Cm, Dm, law0, dt, kp, ki)
    return bw, stability_radius(Mcl, Ad)


def stability_radius(Mcl, Ad) -> float:
    """Largest |pole| of the sampled closed loop ``Mcl`` that counts for stability. A plant mode at z = 1 (of
    ``Ad``) that the feedback leaves at z = 1 is a quantity the plant conserves or only accumulates (the ball's
    slip distance, LuGre's pre-sliding invariant at rest), not a closed-loop instability: as many closed-loop
    poles at 1 as the plant has are left out."""
    lam = np.linalg.eigvals(Mcl)
    n_one = int(np.sum(np.abs(np.linalg.eigvals(Ad) - 1.0) < 1e-7))
    if n_one:
        at_one = np.argsort(np.abs(lam - 1.0))[:n_one]
        lam = np.delete(lam, [k for k in at_one if abs(lam[k] - 1.0) < 1e-7])
    return float(np.max(np.abs(lam)))
