"""The gripper's controllers: the paper's 2-DOF angle loop around an inner pressure loop, in discrete time.

Signal flow at each sample ``k`` (period ``T = 1/rate_hz``, the command held over the sample, ZOH)::

    θ_ref ─► angle loop (2-DOF, eq. (30)) ─► P_ref ─► pressure loop ─► i_cmd ─► plant
               ▲ θ_meas (mean bend)                             ▲ Δp_meas, ω

**Angle loop** (paper eq. (30)): ``P_ref = f(θ_ref) + K_P θ_e + K_I ∫θ_e``, with
``θ_e = θ_ref − θ_meas`` the error to the mean finger angle and ``f`` the no-load curve of the static
model (eq. (26)), evaluated once per reference value (not per sample). ``P_ref`` is clamped
to ``[p_min, p_limit]``; ``p_limit`` defaults to the FEM-safe 3.5 MPa (FEM table: 235 MPa in the A5052
cap at 4 MPa against a 260 MPa strength) and a limit above 4.0 MPa needs ``allow_above_fem=True``.

**Pressure loop**: torque feedforward ``i_ff = [D_r P_ref (1 + C_f) + T_c tanh(ω_h/ω_s) + b ω_h]/K_t``
(pump torque at Δp = P_ref plus motor and pump friction at the holding speed ω_h = K_l P_ref/D_r that
replaces the leakage, docs/parameters.md §9.8) and PI on the measured
differential pressure, ``i_cmd = clip(i_ff + K_pp e_p + K_ip ∫e_p, ±i_limit)``, ``e_p = P_ref − Δp_meas``.

**Pressure relief**: the limit bounds the command P_ref; an external load can still push Δp above it
(the pump is back-driven only through its friction and inertia), so the current is also capped at
``i_b(p_limit) + k_relief (p_limit − Δp_meas)``, with ``i_b(p) = [D_r p (1 − C_f) − T_c]/K_t`` the
current that balances a pump back-driven at Δp = p: above the limit the motor lets the pump turn
backwards and the oil out, like a relief valve. (In a forward hold the cap binds
``(i_ff − i_b)/k_relief`` ≈ 25 kPa below the limit.)

**Anti-windup** (both integrators): ``conditional`` integration (the integrator holds while the output
is saturated and the error would drive it further), ``back-calculation`` (``ż = K_I e + (u_sat − u)/T_t``
with ``T_t = K_P/K_I``, the integral time) or ``none``.

The integrators are stored as their contribution to the output (``z_θ`` [Pa], ``z_p`` [A]), so a gain
change does not bump the command. The update is one CasADi Function (:meth:`Controller.update`), used
numerically by the Python stepping loop and symbolically by the fast fixed-step loop of
:mod:`hydrogrip.controllers.loop`: one law, two consumers.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.parameters import ParamSet
from hydrogrip.dynamics.parameters import param, param_of
from hydrogrip.dynamics.quantities import QUANTITIES
from hydrogrip.dynamics.static_model import StaticModel

#: FEM-safe differential pressure (paper's FEM table: 235 MPa von Mises in the A5052 cap at 4 MPa).
FEM_SAFE_PRESSURE = 3.5e6
#: Pressure the FEM table was computed for; a limit above it needs an explicit override.
FEM_TABLE_PRESSURE = 4.0e6

#: controller-gain units that the shared unit table does not define (yet); see :func:`param`
#: units of the controller gains (defined in :mod:`hydrogrip.dynamics.units`)
GAIN_UNITS = ("Pa/rad", "Pa/(rad.s)", "A/Pa", "A/(Pa.s)")


ANTI_WINDUP = ("conditional", "back-calculation", "none")
FEEDFORWARD = ("no-load", "none")
#: controller structures (see the module docstring and docs/control.md)
STRUCTURES = ("load-ff", "pressure")


@dataclass(frozen=True)
class AngleGains(ParamSet):
    """PI gains of the paper's angle loop (eq. (30))."""

    # unit and range: the one declaration (QUANTITIES "kp"/"ki"), which the CLI flags use too
    kp: float = param_of(QUANTITIES["kp"], 1.0e6, "tuned: hydrogrip tune", "proportional gain K_P")
    ki: float = param_of(QUANTITIES["ki"], 2.0e6, "tuned: hydrogrip tune", "integral gain K_I")


@dataclass(frozen=True)
class PressureGains(ParamSet):
    """PI gains of the inner pressure loop (Δp_ref → motor current)."""

    kp: float = param(2.0e-7, "A/Pa", 0.0, 1e-3, "proportional gain on the Δp error", "tuned: hydrogrip tune")
    ki: float = param(2.0e-5, "A/(Pa.s)", 0.0, 1.0, "integral gain on the Δp error", "tuned: hydrogrip tune")


@dataclass(frozen=True)
class ControllerParams(ParamSet):
    """Sample rate and limits of the discrete controller."""

    rate_hz: float = param_of(QUANTITIES["rate_hz"], 1000.0, "assumed: 1 kHz", "controller sample rate (ZOH on the plant)")
    p_limit: float = param(FEM_SAFE_PRESSURE, "Pa", 1e4, 5e7, "largest differential pressure commanded",
                           "paper FEM table: 235 MPa in the A5052 cap at 4 MPa vs 260 MPa strength ⇒ 3.5 MPa")
    p_min: float = param(0.0, "Pa", -5e7, 5e7, "smallest differential pressure commanded", "assumed: no suction")
    i_limit: float = param(8.0, "A", 0.0, 1000.0, "current command limit of the controller",
                           "motor drive setting, docs/parameters.md §3", lo_open=True)
    k_relief: float = param(3e-5, "A/Pa", 0.0, 1.0, "gain of the pressure relief: the current is held below "
                            "i_b(p_limit) − k_relief (Δp_meas − p_limit)",
                            "assumed: 30 A per MPa over the limit (back-drives the pump at once)")
    ref_tau: float = param(0.0, "s", 0.0, 100.0, "time constant of the first-order reference prefilter on θ_ref "
                           "(0 = none, the paper's law)", "assumed: off")
    v_supply: float = param(24.0, "V", 0.1, 1000.0, "drive supply voltage: the current is capped so that "
                            "the drive voltage R i + K_e ω stays within ±v_supply", "maxon EC 45 flat 70 W, 24 V winding (drive supply)")
    omega_limit: float = param(1047.0, "rad/s", 1.0, 1e5, "largest pump shaft speed: above it the current is cut "
                               "to the torque balance at the measured Δp", "assumed: 10 000 rpm")
    k_omega: float = param(2e-3, "N.m.s/rad", 0.0, 10.0, "gain of the speed cap (motor torque cut per rad/s over "
                           "the limit)", "assumed: 2 mN·m per rad/s (0.05 A per rad/s)")
    k_speed: float = param(0.0, "N.m.s/rad", 0.0, 10.0, "speed feedback of the inner loop: the current gets "
                           "k_speed/K_t (ω_h(P_ref) − ω), ω_h the speed that replaces the leakage at P_ref",
                           "assumed: off")
    load_gain: float = param(1.0, "1", 0.0, 1.0, "share α of the load-pressure estimate fed forward by the "
                             "load-ff structure (1 = all of it)", "assumed: 1")
    d_tau: float = param(0.0, "s", 0.0, 10.0, "time constant of the first-order filter on the load-pressure "
                         "estimate Δp_meas − f(θ_meas) of the load-ff structure (0 = unfiltered)", "assumed: unfiltered")


@dataclass(frozen=True)
class GainSchedule:
    """Angle-loop gains scheduled on θ_ref [rad] (linear interpolation, held beyond the ends)."""

    theta: tuple
    kp: tuple
    ki: tuple

    def __post_init__(self):
        th, kp, ki = (np.asarray(v, dtype=float) for v in (self.theta, self.kp, self.ki))
        if not (th.ndim == 1 and th.size >= 1 and th.shape == kp.shape == ki.shape):
            raise InputError("GainSchedule: theta, kp and ki must be equal-length sequences")
        if np.any(np.diff(th) <= 0):
            raise InputError("GainSchedule: theta [rad] must increase strictly")
        if np.any(kp < 0) or np.any(ki < 0) or not np.all(np.isfinite(np.r_[kp, ki])):
            raise InputError("GainSchedule: gains kp [Pa/rad] and ki [Pa/(rad.s)] must be finite and >= 0")

    def at(self, theta_ref) -> tuple[np.ndarray, np.ndarray]:
        th = np.asarray(theta_ref, dtype=float)
        return (np.interp(th, self.theta, self.kp), np.interp(th, self.theta, self.ki))


@dataclass
class ControllerState:
    """The controller's memory between samples (SI)."""

    z_theta: float = 0.0  #: angle-loop integrator, as its contribution to P_ref [Pa]
    z_p: float = 0.0      #: pressure-loop integrator, as its contribution to i_cmd [A]
    i_prev: float = 0.0   #: last current command [A]
    d_hat: float = 0.0    #: filtered load-pressure estimate Δp_meas − f(θ_meas) [Pa] (load-ff with d_tau > 0)

    UNITS = {"z_theta": "Pa", "z_p": "A", "i_prev": "A", "d_hat": "Pa"}
    SIZE = 4

    def vector(self) -> np.ndarray:
        return np.array([self.z_theta, self.z_p, self.i_prev, self.d_hat])

    @classmethod
    def from_vector(cls, v) -> "ControllerState":
        v = np.asarray(v, dtype=float).ravel()
        return cls(*(float(a) for a in v[:cls.SIZE]))


#: names of the controller's logged signals (rows of the update's ``log`` output)
LOG_NAMES = ("P_ref", "P_unsat", "i_cmd", "i_ff", "theta_e", "p_sat", "i_sat", "d_load", "v_cap")
LOG_UNITS = ("Pa", "Pa", "A", "A", "rad", "1", "1", "Pa", "1")


def _check_limits(cp: ControllerParams, allow_above_fem: bool):
    if cp.p_limit > FEM_TABLE_PRESSURE and not allow_above_fem:
        raise InputError(f"pressure limit {cp.p_limit / 1e6:.3g} MPa is above the {FEM_TABLE_PRESSURE / 1e6:.1f} MPa "
                         "the fingertip parts were checked for (FEM table: 235 MPa in the A5052 cap at 4 MPa vs "
                         "260 MPa strength); pass allow_above_fem=True (CLI --allow-above-fem) to override")
    if cp.p_min >= cp.p_limit:
        raise InputError(f"p_min = {cp.p_min / 1e6:.3g} MPa must be below p_limit = {cp.p_limit / 1e6:.3g} MPa")


class Controller:
    """The cascaded discrete controller for one plant (its nominal parameters feed the feedforward).

    Parameters
    ----------
    model : PlantModel
        The plant whose *nominal* parameters (D_r, C_f, K_t, friction, static model) the feedforward
        uses. The controller does not see the parameter spread of a robustness run.
    angle : AngleGains or GainSchedule
    pressure : PressureGains
    params : ControllerParams
    anti_windup : {"conditional", "back-calculation", "none"}
    feedforward : {"no-load", "none"}
        ``no-load``: the paper's f(θ_ref); ``none``: pure PI (for comparison).
    friction_ff : bool
        Add the motor and pump friction torque expected while holding P_ref to the current feedforward.
    allow_above_fem : bool
        Permit ``p_limit`` above 4.0 MPa.
    """

    def __init__(self, model, angle: AngleGains | GainSchedule | None = None, pressure: PressureGains | None = None,
                 params: ControllerParams | None = None, anti_windup: str = "conditional",
                 feedforward: str = "no-load", friction_ff: bool = True, allow_above_fem: bool = False,
                 structure: str = "pressure"):
        self.model = model
        if structure not in STRUCTURES:
            raise InputError(f"structure '{structure}' is unknown (valid: {', '.join(STRUCTURES)})")
        self.structure = structure
        self.angle = angle if angle is not None else AngleGains()
        self.pressure = pressure or PressureGains()
        self.params = params or ControllerParams()
        if anti_windup not in ANTI_WINDUP:
            raise InputError(f"anti_windup '{anti_windup}' is unknown (valid: {', '.join(ANTI_WINDUP)})")
        if feedforward not in FEEDFORWARD:
            raise InputError(f"feedforward '{feedforward}' is unknown (valid: {', '.join(FEEDFORWARD)})")
        _check_limits(self.params, allow_above_fem)
        self.anti_windup, self.feedforward, self.friction_ff = anti_windup, feedforward, bool(friction_ff)
        self.allow_above_fem = bool(allow_above_fem)
        for name in ("theta_meas", "dp_meas", "omega"):
            model.index("y", name)

    # ------------------------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        return 1.0 / self.params.rate_hz

    def replace(self, **kw) -> "Controller":
        """A copy with some of the constructor arguments changed."""
        args = dict(angle=self.angle, pressure=self.pressure, params=self.params, anti_windup=self.anti_windup,
                    feedforward=self.feedforward, friction_ff=self.friction_ff,
                    allow_above_fem=self.allow_above_fem, structure=self.structure)
        args.update(kw)
        return Controller(self.model, **args)

    @cached_property
    def static(self) -> StaticModel:
        return StaticModel.shared(self.model.params.gripper, self.model.params.w)

    def f(self, theta_ref) -> np.ndarray:
        """Feedforward pressure f(θ_ref) [Pa] (no-load curve; 0 for ``feedforward='none'``)."""
        th = np.asarray(theta_ref, dtype=float)
        if self.feedforward == "none":
            return np.zeros_like(th)
        return np.asarray(self.static.f(th), dtype=float)

    def gains_at(self, theta_ref) -> tuple[np.ndarray, np.ndarray]:
        """(K_P [Pa/rad], K_I [Pa/(rad·s)]) at θ_ref (scheduled or constant)."""
        th = np.asarray(theta_ref, dtype=float)
        if isinstance(self.angle, GainSchedule):
            return self.angle.at(th)
        return np.full(th.shape, self.angle.kp), np.full(th.shape, self.angle.ki)

    def prefilter(self, theta_ref) -> np.ndarray:
        """θ_ref per sample through the reference prefilter (exact discretisation of 1/(τ s + 1), started at
        the first sample's value); unchanged when ``ref_tau`` = 0."""
        th = np.asarray(theta_ref, dtype=float).ravel()
        tau = self.params.ref_tau
        if tau <= 0 or th.size < 2:
            return th
        a = math.exp(-self.dt / tau)
        from scipy.signal import lfilter

        y, _ = lfilter([1.0 - a], [1.0, -a], th[1:], zi=[a * th[0]])
        return np.concatenate([th[:1], y])

    def reference_table(self, theta_ref) -> np.ndarray:
        """Rows ``[θ_ref, f(θ_ref), K_P, K_I]`` per sample (after the prefilter); f and the gains are
        evaluated once per distinct θ_ref (one vectorised call)."""
        th = self.prefilter(theta_ref)
        uniq, inv = np.unique(th, return_inverse=True)
        ff = self.f(uniq)
        kp, ki = self.gains_at(uniq)
        return np.column_stack([th, ff[inv], kp[inv], ki[inv]])

    @cached_property
    def _ff_constants(self):
        P = self.model.params
        fid = self.model.fidelity
        Tc = (P.motor.T_c if fid.motor != "ideal" else 0.0) + (P.pump.T_c if fid.pump == "leakage" else 0.0)
        b = (P.motor.b_m if fid.motor != "ideal" else 0.0) + (P.pump.b_p if fid.pump == "leakage" else 0.0)
        Cf = P.pump.C_f if fid.pump == "leakage" else 0.0
        K_l = P.pump.K_leak * P.pump.nu_ref / P.oil.nu if fid.pump == "leakage" else 0.0
        return dict(D_r=P.pump.D_r, C_f=Cf, K_t=P.motor.K_t, T_c=Tc, b=b, omega_s=P.pump.omega_s, K_l=K_l,
                    R=P.motor.R)

    def current_feedforward(self, P_ref, omega=None):
        """i_ff = [D_r P_ref (1 + C_f) + T_c tanh(ω_h/ω_s) + b ω_h]/K_t [A] (SX or numbers).

        ω_h = K_l P_ref / D_r is the speed at which the pump's leakage is replaced while Δp = P_ref is
        held, so the friction term is the *expected* holding friction: a function of the reference, not
        of the measured speed (feeding the measured ω through the steep smooth Coulomb term would be a
        positive speed feedback of up to T_c/(ω_s K_t) ≈ 0.2 A per rad/s near standstill).
        ``omega`` is accepted for signature compatibility and not used.
        """
        c = self._ff_constants
        tau = c["D_r"] * P_ref * (1.0 + c["C_f"])
        if self.friction_ff:
            w_h = c["K_l"] * P_ref / c["D_r"]
            tau = tau + c["T_c"] * ca.tanh(w_h / c["omega_s"]) + c["b"] * w_h
        return tau / c["K_t"]

    def backdrive_current(self, dp):
        """Current at which a pump back-driven by Δp = dp is in torque balance,
        ``[D_r dp (1 − C_f) − T_c]/K_t`` [A] (friction then opposes the oil pushing the rotor backwards)."""
        c = self._ff_constants
        return (c["D_r"] * dp * (1.0 - c["C_f"]) - c["T_c"]) / c["K_t"]

    # ------------------------------------------------------------------------------------------
    @cached_property
    def update(self) -> ca.Function:
        """``update(xc, meas, ref) -> (xc_next, i_cmd, log)``.

        ``xc = [z_θ, z_p, i_prev]``, ``meas = [θ_meas, Δp_meas, ω]``, ``ref = [θ_ref, f(θ_ref), K_P, K_I]``;
        ``log`` rows are :data:`LOG_NAMES`.
        """
        (xc, meas, ref), outs = self.update_expressions()
        return ca.Function("controller_update", [xc, meas, ref], list(outs),
                           ["xc", "meas", "ref"], ["xc_next", "i_cmd", "log"])

    def update_expressions(self, params=None, pressure=None):
        """The control law as SX expressions: ``((xc, meas, ref), (xc_next, i_cmd, log))``.

        ``params`` (fields of :class:`ControllerParams`) and ``pressure`` (``kp``, ``ki``) default to this
        controller's own values; pass namespaces of SX symbols to keep limits and gains free (the
        controller FMU does, so that they are FMU parameters).
        """
        T = self.dt
        cp = self.params if params is None else params
        pg = self.pressure if pressure is None else pressure
        c = self._ff_constants
        xc, meas, ref = ca.SX.sym("xc", ControllerState.SIZE), ca.SX.sym("meas", 3), ca.SX.sym("ref", 4)
        z_th, z_p, d_prev = xc[0], xc[1], xc[3]
        th_m, dp_m, om = meas[0], meas[1], meas[2]
        th_ref, ff, kp, ki = ref[0], ref[1], ref[2], ref[3]
        # --- load-pressure estimate (load-ff): the measured Δp minus the no-load pressure at the measured angle
        if self.structure == "load-ff":
            d_raw = dp_m - self.f_symbolic(th_m)
            if isinstance(cp.d_tau, (int, float)) and cp.d_tau == 0:
                d_f = d_raw
            else:
                a = ca.exp(-T / ca.fmax(cp.d_tau, 1e-300))
                d_f = a * d_prev + (1 - a) * d_raw
            d_load = cp.load_gain * d_f
        else:
            d_f = d_load = ca.SX(0)
        # --- angle loop
        e = th_ref - th_m
        P_u = ff + kp * e + z_th + d_load
        P_ref = ca.fmin(ca.fmax(P_u, cp.p_min), cp.p_limit)
        # --- pressure loop
        ep = P_ref - dp_m
        i_ff = self.current_feedforward(P_ref, om)
        i_u = i_ff + pg.kp * ep + z_p
        if not (isinstance(cp.k_speed, (int, float)) and cp.k_speed == 0):
            # speed feedback: damps the rotor about the speed that replaces the leakage at P_ref
            i_u = i_u + cp.k_speed / c["K_t"] * (c["K_l"] * P_ref / c["D_r"] - om)
        # pressure relief: when the measured Δp exceeds the limit (an external load pushes the fingers
        # open), cap the current so that the pump is back-driven and lets the oil out
        i_relief = self.backdrive_current(cp.p_limit) + cp.k_relief * (cp.p_limit - dp_m)
        # speed limit: above omega_limit cut the current to the torque balance at the measured Δp
        i_speed = (c["D_r"] * dp_m * (1.0 + c["C_f"]) + c["T_c"]) / c["K_t"] + cp.k_omega / c["K_t"] * (cp.omega_limit - om)
        # drive voltage: |R i + K_e ω| ≤ V_supply (K_e = K_t in SI)
        i_vhi = (cp.v_supply - c["K_t"] * om) / c["R"]
        i_vlo = (-cp.v_supply - c["K_t"] * om) / c["R"]
        i_hi = ca.fmin(ca.fmin(ca.fmin(i_relief, i_speed), i_vhi), cp.i_limit)
        i_lo = ca.fmax(i_vlo, -cp.i_limit)
        i_cmd = ca.fmin(ca.fmax(i_u, i_lo), i_hi)
        z_p_n = self._integrate(z_p, pg.ki * ep, i_u, i_cmd, pg.kp, pg.ki, T, ep)
        # the angle integrator holds while P_ref is clamped, and also while the current is (cascade
        # anti-windup: the inner loop cannot deliver what a larger P_ref would ask for)
        z_th_n = self._integrate(z_th, ki * e, P_u, P_ref, kp, ki, T, e, inner=i_u - i_cmd)
        v_cap = ca.logic_or(i_u > i_vhi, i_u < i_vlo)
        log = ca.vertcat(P_ref, P_u, i_cmd, i_ff, e, ca.fabs(P_u - P_ref) > 0, ca.fabs(i_u - i_cmd) > 0, d_load, v_cap)
        return (xc, meas, ref), (ca.vertcat(z_th_n, z_p_n, i_cmd, d_f), i_cmd, log)

    @cached_property
    def update_jacobian(self) -> ca.Function:
        """Exact Jacobians of the law (CasADi): ``(xc, meas, ref) -> (A, Bm, Br, C, Dm, Dr)`` with
        ``xc_next ≈ A xc + Bm meas + Br ref`` and ``i_cmd ≈ C xc + Dm meas + Dr ref`` about the point
        (:func:`hydrogrip.controllers.linearize.linear_law` uses it: the tuner's linear controller is this
        graph's linearisation, not a copy). Kept on the model per control law, like the compiled closed-loop
        sample: every closed-loop scene run checks its rate on it (what building it costs:
        benchmarks/README.md, "Timing notes")."""
        def build():
            (xc, meas, ref), (xn, i, _) = self.update_expressions()
            return ca.Function("law_jacobian", [xc, meas, ref],
                               [ca.jacobian(xn, xc), ca.jacobian(xn, meas), ca.jacobian(xn, ref),
                                ca.jacobian(i, xc), ca.jacobian(i, meas), ca.jacobian(i, ref)],
                               ["xc", "meas", "ref"], ["A", "Bm", "Br", "C", "Dm", "Dr"])
        key = (self.pressure, self.params, self.anti_windup, self.feedforward, self.friction_ff, self.structure)
        return self.model.derived.get(("law_jacobian",) + key, build)

    @cached_property
    def f_slope(self) -> ca.Function:
        """df/dθ [Pa/rad] of the feedforward, exact (CasADi's derivative of the static model's f; kept on the
        model per feedforward)."""
        def build():
            th = ca.SX.sym("theta")
            return ca.Function("df_dtheta", [th], [ca.jacobian(self.f_symbolic(th), th)])
        return self.model.derived.get(("law_f_slope", self.feedforward), build)

    def f_symbolic(self, theta):
        """f(θ) [Pa] of the no-load curve as a CasADi expression (0 for ``feedforward='none'``)."""
        if self.feedforward == "none":
            return ca.SX(0) * theta
        return self.static.fn["f"](theta, self.static.p)

    def _integrate(self, z, rate, u_unsat, u_sat, kp, ki, T, e, inner=None):
        """One integrator step with the anti-windup; ``inner`` is the excess of a downstream saturation
        (the current clamp seen by the angle loop), counted with the same sign as the output's."""
        if self.anti_windup == "none":
            return z + T * rate
        if self.anti_windup == "conditional":
            excess = u_unsat - u_sat
            up, down = excess > 0, excess < 0
            if inner is not None:
                up, down = ca.logic_or(up, inner > 0), ca.logic_or(down, inner < 0)
            # hold while saturated and the error drives the output further into saturation
            hold = ca.logic_or(ca.logic_and(up, e > 0), ca.logic_and(down, e < 0))
            return ca.if_else(hold, z, z + T * rate)
        # back-calculation with tracking time T_t = K_P/K_I (the integral time), at least one sample
        Tt = ca.fmax(kp / ca.fmax(ki, 1e-300), T)
        return z + T * rate + (u_sat - u_unsat) * T / Tt

    # ------------------------------------------------------------------------------------------
    def measure(self, y) -> np.ndarray:
        """``[θ_meas, Δp_meas, ω]`` from a plant output vector."""
        m = self.model
        y = np.asarray(y).ravel()
        return np.array([y[m.index("y", "theta_meas")], y[m.index("y", "dp_meas")], y[m.index("y", "omega")]])

    def steady_state(self, x, u, theta_ref: float, p=None) -> ControllerState:
        """Controller state that reproduces the plant's held input at rest in ``(x, u)`` (bumpless start):
        P_ref equals the measured Δp and i_cmd the held current, whatever the error θ_ref − θ."""
        m = self.model
        y = np.asarray(m.out(x, u, m.p_nominal if p is None else p)).ravel()
        th, dp, om = self.measure(y)
        ff = float(self.f(theta_ref))
        P_ref = dp
        if not (self.params.p_min <= P_ref <= self.params.p_limit):
            raise InputError(f"holding θ_ref = {math.degrees(theta_ref):.1f} deg needs Δp = {dp / 1e6:.3f} MPa, "
                             f"outside the controller's range [{self.params.p_min / 1e6:.3g}, "
                             f"{self.params.p_limit / 1e6:.3g}] MPa")
        i0 = float(u[m.index("u", m.actuator)])
        i_ff = float(self.current_feedforward(P_ref, om))
        kp, _ = self.gains_at(theta_ref)
        d = float(dp - float(self.f(th))) if self.structure == "load-ff" else 0.0
        # bumpless: P_ref = f(θ_ref) + K_P (θ_ref − θ) + z_θ + α d equals the held Δp, and i_cmd the held current
        return ControllerState(z_theta=float(P_ref - ff - float(kp) * (theta_ref - th) - self.params.load_gain * d),
                               z_p=float(i0 - i_ff), i_prev=i0, d_hat=d)

    def describe(self) -> dict:
        """Gains, limits and options with units (for reports and JSON)."""
        d = {"rate_hz": self.params.rate_hz, "p_limit_pa": self.params.p_limit, "p_min_pa": self.params.p_min,
             "i_limit_a": self.params.i_limit, "anti_windup": self.anti_windup, "feedforward": self.feedforward,
             "structure": self.structure, "v_supply_v": self.params.v_supply,
             "omega_limit_rad_s": self.params.omega_limit, "ref_tau_s": self.params.ref_tau,
             "pressure_kp_a_per_pa": self.pressure.kp, "pressure_ki_a_per_pa_s": self.pressure.ki}
        if isinstance(self.angle, GainSchedule):
            d["schedule"] = {"theta_rad": list(self.angle.theta), "kp": list(self.angle.kp), "ki": list(self.angle.ki)}
        else:
            d["kp"], d["ki"] = self.angle.kp, self.angle.ki
        return d


def check_rate(rate_hz: float, bandwidth_hz: float, what: str = "plant"):
    """Error when the sample rate is below twice ``bandwidth_hz`` (Nyquist); warning below ten times."""
    if rate_hz < 2.0 * bandwidth_hz:
        raise InputError(f"controller rate {rate_hz:g} Hz is below twice the {what} bandwidth "
                         f"({bandwidth_hz:.3g} Hz): the sampled loop cannot follow it")
    if rate_hz < 10.0 * bandwidth_hz:
        warnings.warn(f"controller rate {rate_hz:g} Hz is less than 10x the {what} bandwidth ({bandwidth_hz:.3g} Hz); "
                      "expect sampling delay to eat phase margin", RuntimeWarning, stacklevel=2)


def with_gains(ctrl: Controller, kp: float | None = None, ki: float | None = None) -> Controller:
    """A copy of ``ctrl`` with constant angle-loop gains (validated, units Pa/rad and Pa/(rad·s))."""
    base = ctrl.angle if isinstance(ctrl.angle, AngleGains) else AngleGains()
    ch = {}
    if kp is not None:
        ch["kp"] = float(kp)
    if ki is not None:
        ch["ki"] = float(ki)
    return ctrl.replace(angle=base.replace(**ch) if ch else base)


__all__ = ["AngleGains", "PressureGains", "ControllerParams", "GainSchedule", "ControllerState", "Controller",
           "check_rate", "with_gains", "FEM_SAFE_PRESSURE", "FEM_TABLE_PRESSURE", "LOG_NAMES", "LOG_UNITS",
           "ANTI_WINDUP", "FEEDFORWARD", "STRUCTURES", "GAIN_UNITS"]
