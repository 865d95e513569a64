"""Gain tuning from the exact linearisation: phase margin ≥ 60°, gain margin ≥ 10 dB, fastest crossover.

Method (loop shaping on frequency responses, robust over a set of plants):

1. Linearise the plant (:func:`.linearize.linearize`) at every point of a :class:`RobustSet` — bend
   angles θ, payloads m and a parameter spread (μ_sf, μ_sr ±20 %, K_leak ×0.5…2, bulk modulus
   ×0.3…1) — discretise with ZOH at the controller rate and evaluate, once, the frequency responses
   i_cmd → Δp_meas and i_cmd → θ_meas on a log grid up to Nyquist.
2. **Pressure loop**: a PI ``C_p(z) = K_pp (1 + T ω_i/(z − 1))`` (the forward-Euler integrator of the
   controller) is parametrised by its nominal crossover f_c (K_pp = 1/|C_p G|(f_c)) and the ratio
   r = 2π f_c/ω_i. For a grid of (f_c, r) the margins of ``L_p = C_p G_{i→Δp}`` are found at every
   plant of the set; the design is the largest f_c whose *worst* margins meet the specs.
3. **Angle loop**, with the pressure loop closed:
   ``G_θ = G_{i→θ} (g_ff + C_p)/(1 + C_p G_{i→Δp})`` (g_ff = ∂i_ff/∂P_ref, the torque feedforward), and the
   paper's PI ``C_θ = K_P (1 + T ω_i/(z − 1))`` tuned the same way on ``L_θ = C_θ G_θ``.
4. When no single (K_P, K_I) meets the specs over every θ, a :class:`GainSchedule` over θ_ref is tuned
   (one pair per θ of the set, robust over the masses and the spread at that θ).

The margins of the chosen design are then recomputed with python-control
(:func:`control.stability_margins` on the interconnected discrete loops of
:func:`.linearize.loops`) at **every** point, and the minima of those are the reported worst case (the fast
frequency-response margins only guide the search); the closed loop's eigenvalues are checked inside the unit
circle, and :func:`failed_specs` names every spec the verified figures miss.

**The sensors the scene runs.** The plant is linearised with its sensors' level: ``lag`` adds the sensors'
lag states, ``noisy`` also the encoder's reading (:func:`.linearize.measured_plant`) and the noise spectra of
the read-out (:func:`noise_psd`). With ``Specs.current_noise_pct`` the rms current the noise causes through
the linear loop (:meth:`PlantPoint.noise_current`) is a constraint of both searches (pressure loop with the
angle PI open, :func:`pressure_noise_constraint`; angle loop, :func:`noise_constraint`), at every point in % of
its hold current. The default spread visits the ends of ``oil.T``'s range and the bend sensor's 10–20 ms lag
(:data:`DEFAULT_SPREAD`).

The same PI search works on any SISO plant (:func:`tune_siso`, used by the golden test on 1/(s + 1)³).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from hydrogrip.dynamics.errors import HydrogripError, InputError

from ._lazy import lazy_module
from .control_law import (AngleGains, Controller, ControllerParams, GainSchedule, PressureGains, _check_limits,
                          check_rate)
from .linearize import (closed_loop_bandwidth_hz, discretize, linearize, loop_margins, loops, signal_name,
                        stability_radius)

control = lazy_module("control")  # python-control, imported when first used


@dataclass(frozen=True)
class Specs:
    """Loop specifications: phase margin [deg] and gain margin [dB] (both minima)."""

    phase_margin_deg: float = 60.0
    gain_margin_db: float = 10.0
    #: largest rms current noise [% of the hold current] that the sensors' noise may cause through the linear
    #: loop at any point of the set (:meth:`PlantPoint.noise_current`); None: no constraint. Applies only to a
    #: model whose sensors are ``noisy`` (the others have no noise to pass on)
    current_noise_pct: float | None = None

    def __post_init__(self):
        # the ranges of the one declaration (dynamics/quantities.py), which tune's flags use too
        from hydrogrip.dynamics.quantities import QUANTITIES as Q

        Q["phase_margin"].check(self.phase_margin_deg, "phase margin spec")
        Q["gain_margin"].check(self.gain_margin_db, "gain margin spec")
        if self.current_noise_pct is not None:
            Q["current_noise_pct"].check(self.current_noise_pct, "current-noise spec")


#: the oil temperature's declared range [K] (``oil.T``: −20 … 120 °C), the ends of which the spread visits
OIL_T_RANGE = (253.15, 393.15)

#: parameter spread: each variant a tuple of ``(model parameter, factor)`` pairs or ``(model parameter, "=",
#: value)`` triples (SI), applied together; variants whose parameters the model does not have (the sensor lag
#: with ideal sensors) are left out by :func:`plant_points`
DEFAULT_SPREAD = (
    (),
    (("gripper.mu_sf", 0.8),), (("gripper.mu_sf", 1.2),),
    (("gripper.mu_sr", 0.8),), (("gripper.mu_sr", 1.2),),
    (("pump.K_leak", 0.5),), (("pump.K_leak", 2.0),),
    (("oil.beta", 0.3),),
    (("gripper.mu_sf", 1.2), ("gripper.mu_sr", 1.2), ("pump.K_leak", 0.5), ("oil.beta", 0.3)),
    (("gripper.mu_sf", 0.8), ("gripper.mu_sr", 0.8), ("pump.K_leak", 2.0), ("oil.beta", 0.3)),
    # the oil temperature over oil.T's range (the viscosity sets the leakage and the pump's viscous friction)
    (("oil.T", "=", OIL_T_RANGE[0]),), (("oil.T", "=", OIL_T_RANGE[1]),),
    # the bend sensor's RC lag over docs/parameters.md §7.2's 10–20 ms (levels lag and noisy)
    (("sensor.tau_theta", "=", 0.010),), (("sensor.tau_theta", "=", 0.020),),
)


#: the default spread without the oil-temperature extremes (the set the scenes' default gains were tuned over)
FIXED_OIL_SPREAD = tuple(sp for sp in DEFAULT_SPREAD if not any(it[0] == "oil.T" for it in sp))


def spread_values(model, spread: tuple, p=None) -> dict:
    """The parameter values [SI] of one spread variant: ``{name: value}`` from the nominal (or ``p``) values.
    ``oil.beta`` also scales ``oil.beta_L`` (the air rung's liquid modulus). Raises :class:`InputError` for a
    parameter the model does not have."""
    p = model.p_nominal if p is None else p
    out = {}
    for item in spread:
        name = item[0]
        names = [name] + (["oil.beta_L"] if name == "oil.beta" else [])
        # only the parameters this model uses (the oil's stiffness is beta or beta_L, by oil level)
        names = [nm for nm in names if nm in model.param_names]
        if not names:
            raise InputError(f"spread: the model has no parameter '{name}' (fidelity {model.fidelity})")
        for nm in names:
            if len(item) == 3 and item[1] == "=":
                out[nm] = float(item[2])
            else:
                out[nm] = float(p[model.index("p", nm)]) * float(item[1])
    return out


def spread_applies(model, spread: tuple) -> bool:
    """True when every parameter of the variant is one of the model's."""
    return all(item[0] in model.param_names or (item[0] == "oil.beta" and "oil.beta_L" in model.param_names)
               for item in spread)


def spread_label(spread: tuple) -> str:
    return ", ".join(f"{it[0]}={it[2]:g}" if len(it) == 3 else f"{it[0]}×{it[1]:g}" for it in spread) or "nominal"


@dataclass(frozen=True)
class RobustSet:
    """Operating points and parameter spread the design must hold over.

    Attributes
    ----------
    theta_deg : tuple
        Bend angles [deg].
    mass_kg : tuple
        Payloads [kg] (plant parameter ``object.m``).
    spread : tuple
        Parameter variants: each a tuple of ``(parameter, factor)`` pairs (``()`` is nominal).
        ``oil.beta`` also scales ``oil.beta_L`` (the air rung's liquid modulus).
    """

    theta_deg: tuple = (30.0, 40.0, 50.0, 60.0, 70.0, 80.0)
    mass_kg: tuple = (0.0, 2.0, 10.0, 20.0)
    spread: tuple = DEFAULT_SPREAD

    @classmethod
    def small(cls) -> "RobustSet":
        """A reduced set (corners only) for quick runs and tests."""
        return cls(theta_deg=(30.0, 60.0, 80.0), mass_kg=(0.0, 20.0),
                   spread=((), (("gripper.mu_sf", 0.8), ("pump.K_leak", 2.0), ("oil.beta", 0.3)),
                           (("gripper.mu_sf", 1.2), ("gripper.mu_sr", 1.2), ("pump.K_leak", 0.5))))

    @classmethod
    def fixed_oil(cls) -> "RobustSet":
        """The default set without the oil-temperature extremes (:data:`FIXED_OIL_SPREAD`)."""
        return cls(spread=FIXED_OIL_SPREAD)

    @classmethod
    def nominal_only(cls, theta_deg: float, mass_kg: float) -> "RobustSet":
        return cls(theta_deg=(theta_deg,), mass_kg=(mass_kg,), spread=((),))

    def size(self) -> int:
        return len(self.theta_deg) * len(self.mass_kg) * len(self.spread)


#: step of the pressure gains [A/Pa], [A/(Pa·s)] used to split the law into its parts (the law is linear in
#: them, so the split is exact)
_DK = 1e-6


@dataclass
class PlantPoint:
    """One linearised plant of the robust set, its frequency responses and the law linearised there.

    ``G_m`` (n_f × 3) is i_cmd → (θ_meas, Δp_meas, ω); ``laws`` are the control law's exact linearisations
    (:func:`.linearize.linear_law`) with the angle PI open (K_P = K_I = 0, z_θ dropped) and the pressure
    gains (0, 0), (δ, 0), (0, δ): the law is linear in those gains, so any pressure design follows exactly.
    """

    theta: float
    mass: float
    spread: tuple
    p: np.ndarray
    G_dp: np.ndarray        # i_cmd → Δp_meas  [Pa/A]
    G_th: np.ndarray        # i_cmd → θ_meas   [rad/A]
    G_m: np.ndarray         # i_cmd → (θ_meas, Δp_meas, ω)
    laws: tuple             # (base, d_kp, d_ki) LinearLaw
    responses: tuple        # per law: (K (n_f × 3), R (n_f × 4)) on the tuner's grid
    dp_op: float            # Δp at the operating point [Pa]
    Pd: object = None       # the discretised plant (control.StateSpace)
    sys: object = None      # the continuous linearisation

    S: np.ndarray | None = None     # two-sided PSD of the read-out noise on (θ_meas, Δp_meas, ω), n_f × 3
    i_op: float = float("nan")      # hold current at the operating point [A]

    def label(self) -> str:
        return f"θ={math.degrees(self.theta):.0f}°, m={self.mass:g} kg, {spread_label(self.spread)}"

    def noise_parts(self, kpp: float, kip: float):
        """What :meth:`noise_current` needs for any angle PI: (K_θ, R, N_rest, D0, R·G_θ) over the grid."""
        K, R = self.inner(kpp, kip)
        N_rest = np.abs(K[:, 1]) ** 2 * self.S[:, 1] + np.abs(K[:, 2]) ** 2 * self.S[:, 2]
        D0 = 1.0 - np.sum(K * self.G_m, axis=1)
        return K[:, 0], R, N_rest, D0, R * self.G_m[:, 0]

    def noise_current(self, kpp: float, kip: float, C_theta: np.ndarray, f: np.ndarray) -> float:
        """rms of the current command [A] that the read-out noise causes through the linear closed loop:
        ``i = K_tot n / (1 − K_tot G)`` with ``K_tot`` the law's measurement → current response with the angle
        PI ``C_θ`` closed, integrated over the two-sided PSD ``S`` (0 … Nyquist, doubled)."""
        if self.S is None:
            return 0.0
        return float(noise_rms(*self.noise_parts(kpp, kip), self.S[:, 0], C_theta, f))

    def _parts(self):
        (K0, R0), (K1, R1), (K2, R2) = self.responses
        return K0, R0[:, 1], (K1 - K0) / _DK, (R1[:, 1] - R0[:, 1]) / _DK, (K2 - K0) / _DK, (R2[:, 1] - R0[:, 1]) / _DK

    def inner(self, kpp: float, kip: float):
        """(K, R_P) of the law without the angle PI for pressure gains (kpp, kip): meas → i and the
        angle PI's output → i."""
        K0, R0, Kk, Rk, Ki, Ri = self._parts()
        return K0 + kpp * Kk + kip * Ki, R0 + kpp * Rk + kip * Ri

    def inner_loop(self, kpp: float, kip: float) -> np.ndarray:
        """The loop broken at the current command (angle PI open): ``L = −K G``."""
        K, _ = self.inner(kpp, kip)
        return -np.sum(K * self.G_m, axis=1)

    def angle_plant(self, kpp: float, kip: float) -> np.ndarray:
        """What the angle PI sees: its output → θ_meas with the rest of the law and the plant closed."""
        K, R = self.inner(kpp, kip)
        return self.G_m[:, 0] * R / (1.0 - np.sum(K * self.G_m, axis=1))

    def law(self, kpp: float, kip: float):
        """The linearised law (angle PI open) for pressure gains (kpp, kip)."""
        from .linearize import LinearLaw

        b, k, i = self.laws
        mix = lambda a, x, y: a + kpp / _DK * (x - a) + kip / _DK * (y - a)  # noqa: E731
        return LinearLaw(*(mix(getattr(b, n), getattr(k, n), getattr(i, n)) for n in ("A", "Bm", "Br", "C", "Dm", "Dr")),
                         b.dt, b.f_slope)


@dataclass
class LoopDesign:
    """A PI design for one loop: gains, nominal crossover and worst-case margins over the set."""

    kp: float
    ki: float
    crossover_hz: float            # nominal crossover
    phase_margin_deg: float        # worst over the set
    gain_margin_db: float          # worst over the set
    crossover_range_hz: tuple      # (min, max) over the set
    feasible: bool
    worst_point: str = ""


@dataclass
class TuneResult:
    """What :func:`tune` found. Gains SI: K_P [Pa/rad], K_I [Pa/(rad·s)], pressure K_pp [A/Pa], K_ip [A/(Pa·s)]."""

    angle: LoopDesign
    pressure: LoopDesign
    schedule: GainSchedule | None
    specs: Specs
    rate_hz: float
    n_points: int
    skipped: list
    verified: dict = field(default_factory=dict)   # python-control margins of the final design, worst case
    per_point: list = field(default_factory=list)
    wall_s: float = 0.0
    objective: str = "crossover"
    structure: str = "pressure"
    params: ControllerParams | None = None
    closed_loop: dict = field(default_factory=dict)  # nonlinear closed-loop figures (design point, worst corner)
    noise: dict = field(default_factory=dict)        # the current-noise spec: linear figures and what binds

    def controller(self, model, **kw) -> Controller:
        """A :class:`Controller` with these gains (the schedule when one was needed)."""
        angle = self.schedule if self.schedule is not None else AngleGains(kp=self.angle.kp, ki=self.angle.ki)
        kw.setdefault("structure", self.structure)
        base = (self.params or ControllerParams()).replace(rate_hz=self.rate_hz)
        limits = kw.pop("limits", {})
        return Controller(model, angle, PressureGains(kp=self.pressure.kp, ki=self.pressure.ki),
                          base.replace(**limits) if limits else base, **kw)

    def summary(self) -> dict:
        """Flat dict for the CLI's JSON (SI gains, margins in deg/dB, frequencies in Hz)."""
        v = self.verified or {}
        d = {"kp": self.angle.kp, "ki": self.angle.ki,
             "phase_margin_deg": v.get("phase_margin_deg", self.angle.phase_margin_deg),
             "gain_margin_db": v.get("gain_margin_db", self.angle.gain_margin_db),
             "crossover_hz": self.angle.crossover_hz,
             "crossover_range_hz": list(self.angle.crossover_range_hz),
             "worst_point": v.get("worst_point", self.angle.worst_point),
             # with the verification: every spec met at every point by python-control's margins
             "feasible": (not v["failed_specs"]) if "failed_specs" in v else
             bool(self.angle.feasible and self.pressure.feasible),
             "failed_specs": v.get("failed_specs", []),
             "n_checked_python_control": v.get("n_checked_python_control"),
             "fast_vs_python_control_max_pm_difference_deg": v.get("fast_vs_python_control_max_pm_difference_deg"),
             "worst_pressure_point": v.get("worst_pressure_point", self.pressure.worst_point),
             "pressure_kp": self.pressure.kp, "pressure_ki": self.pressure.ki,
             "pressure_phase_margin_deg": v.get("pressure_phase_margin_deg", self.pressure.phase_margin_deg),
             "pressure_gain_margin_db": v.get("pressure_gain_margin_db", self.pressure.gain_margin_db),
             "pressure_crossover_hz": self.pressure.crossover_hz,
             "rate_hz": self.rate_hz, "objective": self.objective, "n_points": self.n_points, "n_skipped": len(self.skipped),
             "spec_phase_margin_deg": self.specs.phase_margin_deg, "spec_gain_margin_db": self.specs.gain_margin_db,
             "spec_current_noise_pct": self.specs.current_noise_pct,
             "linear_current_noise_pct_worst": v.get("linear_current_noise_pct"),
             "closed_loop_stable": v.get("stable"), "max_closed_loop_pole_radius": v.get("max_pole_radius"),
             "structure": self.structure, "wall_s": self.wall_s}
        # the verdict reads the margins printed beside it (the verified ones where verify_design ran) against
        # the specs printed beside it; a margin that was not computed (NaN: given gains) keeps its design flag
        def meets(value, spec, design_flag):
            return bool(design_flag) if not math.isfinite(value) else bool(value >= spec)
        margins_met = (meets(d["phase_margin_deg"], self.specs.phase_margin_deg, self.angle.feasible)
                       and meets(d["gain_margin_db"], self.specs.gain_margin_db, self.angle.feasible)
                       and meets(d["pressure_phase_margin_deg"], self.specs.phase_margin_deg, self.pressure.feasible)
                       and meets(d["pressure_gain_margin_db"], self.specs.gain_margin_db, self.pressure.feasible))
        # … and every other spec the verification names (the current noise with noisy sensors)
        d["feasible"] = bool(margins_met and not d["failed_specs"])
        if self.closed_loop:
            d["closed_loop"] = self.closed_loop
        if self.noise:
            d["noise"] = self.noise
        if self.schedule is not None:
            d["schedule"] = {"theta_deg": [math.degrees(t) for t in self.schedule.theta],
                             "kp": list(self.schedule.kp), "ki": list(self.schedule.ki)}
        return d


# ---------------------------------------------------------------------------------------------
# Margins on frequency-response arrays (vectorised over plants)
# ---------------------------------------------------------------------------------------------
def noise_rms(Kth, R, N_rest, D0, RG, S_th, C_theta, f):
    """rms of the current [A] from the noise of the read-out for angle PI responses ``C_theta`` (last axis: the
    frequency grid ``f`` [Hz]; leading axes broadcast over plants): the square root of
    ``2 ∫_0^Nyquist (|K_θ − R C_θ|² S_θ + N_rest) / |D0 + R G_θ C_θ|² df``."""
    num = np.abs(Kth - R * C_theta) ** 2 * S_th + N_rest
    return np.sqrt(2.0 * np.trapezoid(num / np.abs(D0 + RG * C_theta) ** 2, f, axis=-1))


def noise_psd(model, p, dt: float, f: np.ndarray):
    """(n_f × 3) two-sided PSD of the read-out noise on (θ_meas [rad²/Hz], Δp_meas [Pa²/Hz], ω [(rad/s)²/Hz])
    at the sample rate, or None when the model's sensors are not ``noisy``: the two AR(1) noises of
    :mod:`~hydrogrip.dynamics.components.sensors` and the encoder's quantisation, ``(q/T)(ε_(k−1) − ε_k)`` with
    the sub-count positions ε independent and uniform (the shaft moves many counts per sample or the noise
    dithers it): ``(q/T)² T/12 · |1 − e^(−jωT)|²``."""
    from hydrogrip.dynamics.components import sensors as sn

    from .loop import noisy_readout, sensor_value

    if not noisy_readout(model):
        return None
    v = lambda n: sensor_value(model, n, p)  # noqa: E731
    q = sn.encoder_quantum(v("counts_per_rev"))
    z = np.exp(-1j * 2 * np.pi * f * dt)
    S_w = (q / dt) ** 2 * dt / 12.0 * np.abs(1.0 - z) ** 2
    return np.column_stack([sn.ar1_psd(f, dt, v("sigma_theta"), v("tau_theta")),
                            sn.ar1_psd(f, dt, v("sigma_p"), v("tau_p")), S_w])


def margins_from_response(L: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Worst phase margin [deg], gain margin [dB] and the gain crossover [Hz] of loops ``L`` (rows) on
    the frequency grid ``f`` [Hz] (log-spaced; linear interpolation in log f between grid points).

    PM is the smallest over all gain crossovers (inf if |L| never crosses 1); GM the smallest over all
    crossings of the phase through −180° (mod 360°; inf if none). The crossover reported is the highest.
    Vectorised over the rows.
    """
    L = np.atleast_2d(L)
    lm = np.log10(np.abs(L) + 1e-300)
    ph = np.degrees(np.unwrap(np.angle(L), axis=1))
    return _margins_logphase(lm, ph, f)


def _margins_logphase(lm: np.ndarray, ph: np.ndarray, f: np.ndarray):
    """:func:`margins_from_response` from log10|L| and the unwrapped phase [deg] (rows: loops)."""
    lf = np.log10(f)
    P = lm.shape[0]
    pm = np.full(P, np.inf)
    gm = np.full(P, np.inf)
    wc = np.full(P, -np.inf)
    i, k = np.nonzero(np.sign(lm[:, :-1]) * np.sign(lm[:, 1:]) < 0)
    if i.size:
        a = lm[i, k] / (lm[i, k] - lm[i, k + 1])
        phase = ph[i, k] + a * (ph[i, k + 1] - ph[i, k])
        m = (phase + 180.0) % 360.0
        m = np.where(m > 180.0, m - 360.0, m)
        np.minimum.at(pm, i, m)
        np.maximum.at(wc, i, 10 ** (lf[k] + a * (lf[k + 1] - lf[k])))
    q = (ph + 180.0) / 360.0
    fq = np.floor(q)
    i, k = np.nonzero(fq[:, :-1] != fq[:, 1:])
    if i.size:
        level = np.maximum(fq[i, k], fq[i, k + 1])
        a = (level - q[i, k]) / (q[i, k + 1] - q[i, k])
        mag = lm[i, k] + a * (lm[i, k + 1] - lm[i, k])
        np.minimum.at(gm, i, -20.0 * mag)
    wc = np.where(np.isfinite(wc), wc, np.nan)
    return pm, gm, wc


def freq_response(sys, f: np.ndarray) -> np.ndarray:
    """Frequency response of a SISO state-space system at ``f`` [Hz] (batched linear solves;
    z = e^{jωT} for a discrete system)."""
    A, B, C, D = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C, sys.D))
    w = 2 * np.pi * np.asarray(f)
    s = np.exp(1j * w * sys.dt) if sys.isdtime(strict=True) else 1j * w
    n = A.shape[0]
    if n == 0:
        return np.full(len(f), D[0, 0], dtype=complex)
    X = np.linalg.solve(s[:, None, None] * np.eye(n)[None] - A[None], np.broadcast_to(B[:, 0], (len(s), n))[..., None])
    return X[..., 0] @ C[0] + D[0, 0]


def pi_response(f: np.ndarray, dt: float | None, kp: float, wi: float) -> np.ndarray:
    """Frequency response of ``kp (1 + T wi/(z − 1))`` (discrete, forward Euler) or ``kp (1 + wi/s)``."""
    w = 2 * np.pi * f
    if dt:
        z = np.exp(1j * w * dt)
        return kp * (1.0 + dt * wi / (z - 1.0))
    return kp * (1.0 + wi / (1j * w))


OBJECTIVES = ("crossover", "integral")


def pi_search(G: np.ndarray, f: np.ndarray, dt: float | None, specs: Specs, nominal: int = 0,
              f_candidates=None, ratios=(0.1, 0.3, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0),
              objective: str = "crossover", L0=None, constraint=None) -> LoopDesign:
    """Fastest PI for loops ``L0[i] + C G[i]`` (``L0`` default 0) (rows of G: plants; ``nominal`` row sets K_P) meeting ``specs``
    at every plant. ``objective="crossover"``: the largest nominal crossover f_c, and at that f_c the
    largest K_I; ``"integral"``: the largest K_I (fastest rejection of a constant load), then f_c.
    Without a feasible design, the one with the best worst-case margins (``feasible=False``).
    ``constraint`` ``(callable, limit)``: a design is feasible only when ``max(callable(C, kp, ki)) ≤ limit`` as
    well (``C`` the PI's response on ``f``, ``kp``, ``ki`` its gains; the current noise of the read-out,
    :func:`noise_constraint`, :func:`pressure_noise_constraint`)."""
    if objective not in OBJECTIVES:
        raise InputError(f"objective '{objective}' must be one of {', '.join(OBJECTIVES)}")
    G = np.atleast_2d(G)
    f_max = f[-1]
    if f_candidates is None:
        f_candidates = np.logspace(math.log10(f[0] * 10), math.log10(f_max / 3), 70)
    best, fallback = None, None
    quiet, quietest = None, None    # the margin-feasible design with the least constraint value
    lmG = np.log10(np.abs(G) + 1e-300)
    phG = np.degrees(np.unwrap(np.angle(G), axis=1))
    for fc in f_candidates:
        kfc = int(np.clip(np.searchsorted(f, fc), 1, len(f) - 1))
        # interpolate |G_nom| at fc in log-log
        a = (math.log10(fc) - math.log10(f[kfc - 1])) / (math.log10(f[kfc]) - math.log10(f[kfc - 1]))
        g = G[nominal]
        Gfc = 10 ** ((1 - a) * np.log10(abs(g[kfc - 1])) + a * np.log10(abs(g[kfc]))) * \
            np.exp(1j * ((1 - a) * np.angle(g[kfc - 1]) + a * np.angle(g[kfc])))
        for r in ratios:
            wi = 2 * np.pi * fc / r
            c1 = pi_response(np.array([fc]), dt, 1.0, wi)[0]
            kp = 1.0 / abs(c1 * Gfc)
            C = pi_response(f, dt, kp, wi)
            # |C G| and ∠(C G) from G's precomputed log-magnitude and unwrapped phase (∠C ∈ (−90°, 0])
            if L0 is None:
                pm, gm, wc = _margins_logphase(lmG + np.log10(np.abs(C))[None, :],
                                               phG + np.degrees(np.angle(C))[None, :], f)
            else:
                pm, gm, wc = margins_from_response(L0 + C[None, :] * G, f)
            wpm, wgm = float(np.min(pm)), float(np.min(gm))
            ok = wpm >= specs.phase_margin_deg and wgm >= specs.gain_margin_db and np.all(np.isfinite(wc))
            quiet_design = False
            if ok and constraint is not None:
                cval = float(np.max(constraint[0](C, kp, kp * wi)))
                if quiet is None or cval < quiet:
                    quiet, quiet_design = cval, True
                ok = cval <= constraint[1]
            worst = int(np.argmin(pm)) if wpm < specs.phase_margin_deg else int(np.argmin(gm))
            d = LoopDesign(kp=float(kp), ki=float(kp * wi), crossover_hz=float(fc), phase_margin_deg=wpm,
                           gain_margin_db=wgm, crossover_range_hz=(float(np.nanmin(wc)), float(np.nanmax(wc))),
                           feasible=bool(ok), worst_point=str(worst))
            # "crossover": fastest crossover first, at equal crossover the strongest integral action;
            # "integral": the largest K_I (load-disturbance rejection), then the fastest crossover
            if quiet_design:
                quietest = d
            if ok and best is not None:
                key_new = (fc, d.ki) if objective == "crossover" else (d.ki, fc)
                key_old = (best.crossover_hz, best.ki) if objective == "crossover" else (best.ki, best.crossover_hz)
                if key_new > key_old:
                    best = d
            elif ok:
                best = d
            if fallback is None or (min(wpm, 90) + min(wgm, 30)) > (min(fallback.phase_margin_deg, 90) +
                                                                  min(fallback.gain_margin_db, 30)):
                fallback = d
    if best is not None:
        return best
    return quietest if quietest is not None else fallback


def tune_siso(G, specs: Specs | None = None, dt: float | None = None, f_range=(1e-3, None), n: int = 1200) -> LoopDesign:
    """Fastest PI ``K_P (1 + ω_i/s)`` (or its forward-Euler discrete form) for one SISO LTI plant."""
    specs = specs or Specs()
    dt = dt if dt is not None else (G.dt if G.isdtime(strict=True) else None)
    f_hi = f_range[1] or (0.999 / (2 * dt) if dt else 1e3)
    f = np.logspace(math.log10(f_range[0]), math.log10(f_hi), n)
    resp = np.asarray(control.frequency_response(G, 2 * np.pi * f).complex).reshape(-1)
    return pi_search(resp[None, :], f, dt, specs)


# ---------------------------------------------------------------------------------------------
# The gripper
# ---------------------------------------------------------------------------------------------
def _p_variant(model, mass: float, spread: tuple) -> np.ndarray:
    p = model.p_nominal.copy()
    p[model.index("p", "object.m")] = mass
    for nm, v in spread_values(model, spread).items():
        p[model.index("p", nm)] = v
    return p


def plant_points(model, ctrl: Controller, robust: RobustSet, f: np.ndarray, F_d: float = 0.0, progress=None):
    """Linearise and evaluate the frequency responses at every point of ``robust``, and linearise the
    control law of ``ctrl`` (its structure, limits and options; gains split as in :class:`PlantPoint`) there.

    Points without a steady state, or whose holding pressure is outside the controller's range, are
    skipped (returned in the second list with the reason). ``progress(done, total)`` is called after each
    point (the command line's progress).
    """
    from .linearize import Z_THETA, linear_law

    from .linearize import measured_plant

    pts, skipped = [], []
    z = np.exp(1j * 2 * np.pi * f * ctrl.dt)
    act = signal_name(model.actuator)
    ctrls = [ctrl.replace(pressure=PressureGains(kp=a, ki=b)) for a, b in ((0.0, 0.0), (_DK, 0.0), (0.0, _DK))]
    spreads = [sp for sp in robust.spread if spread_applies(model, sp)]
    total, done = len(robust.theta_deg) * len(robust.mass_kg) * len(spreads), 0
    for th_deg in robust.theta_deg:
        th = math.radians(th_deg)
        for m in robust.mass_kg:
            for sp in spreads:
                if progress is not None:
                    progress(done, total)
                done += 1
                p = _p_variant(model, m, sp)
                try:
                    sys = linearize(model, th, p=p, F_d=F_d) if "F_d" in model.input_names else linearize(model, th, p=p)
                except HydrogripError as e:
                    skipped.append((th_deg, m, sp, f"no steady state: {e}"))
                    continue
                y = dict(zip(sys.output_labels, sys.y_op))
                dp = float(y["dp"])
                if not (ctrl.params.p_min <= dp <= ctrl.params.p_limit):
                    skipped.append((th_deg, m, sp, f"holding Δp = {dp / 1e6:.3g} MPa is outside the pressure range"))
                    continue
                Pd = measured_plant(model, discretize(sys, ctrl.dt, sys.nominals))
                iu = Pd.input_labels.index(act)
                A, B, C, D = np.asarray(Pd.A), np.asarray(Pd.B)[:, iu], np.asarray(Pd.C), np.asarray(Pd.D)[:, iu]
                n = A.shape[0]
                M = z[:, None, None] * np.eye(n)[None] - A[None]
                X = np.linalg.solve(M, np.broadcast_to(B, (len(z), n))[..., None])[..., 0]
                rows = [Pd.output_labels.index(k) for k in ("theta_meas", "dp_meas", "omega")]
                R = X @ C[rows].T + D[rows][None, :]
                laws = tuple(linear_law(c, sys.x_op, sys.u_op, th, p=p, kp=0.0, ki=0.0).without([Z_THETA])
                             for c in ctrls)
                i_op = float(np.asarray(sys.u_op)[model.index("u", model.actuator)])
                pts.append(PlantPoint(th, m, sp, p, R[:, 1], R[:, 0], R, laws, tuple(lw.response(f) for lw in laws),
                                      dp, Pd, sys, noise_psd(model, p, ctrl.dt, f), i_op))
    if progress is not None:
        progress(total, total)
    return pts, skipped


def failed_specs(verified: dict, specs: Specs) -> list[str]:
    """The specs the verified worst case misses, each with its number (empty: every spec is met at every point
    of the set, python-control's margins, a stable closed loop everywhere)."""
    out = []
    for key, what, spec, unit in (("phase_margin_deg", "angle-loop PM", specs.phase_margin_deg, "deg"),
                                  ("gain_margin_db", "angle-loop GM", specs.gain_margin_db, "dB"),
                                  ("pressure_phase_margin_deg", "pressure-loop PM", specs.phase_margin_deg, "deg"),
                                  ("pressure_gain_margin_db", "pressure-loop GM", specs.gain_margin_db, "dB")):
        v = verified.get(key)
        if v is not None and not v >= spec:
            out.append(f"{what} {v:.1f} {unit} < {spec:g} {unit}")
    n = verified.get("linear_current_noise_pct")
    if specs.current_noise_pct is not None and n is not None and not n <= specs.current_noise_pct:
        out.append(f"current noise {n:.1f} % > {specs.current_noise_pct:g} % of the hold current "
                   f"({verified.get('linear_current_noise_point')})")
    if verified.get("stable") is False:
        out.append(f"closed loop unstable (largest |pole| {verified['max_pole_radius']:.6f})")
    return out


def noise_constraint(pts, pressure: LoopDesign, f, specs: Specs):
    """``(callable, limit)`` for :func:`pi_search` of the angle loop: the rms current noise of every point in %
    of its hold current for an angle PI response ``C`` (None without the spec or without noisy sensors)."""
    if specs.current_noise_pct is None or any(pt.S is None for pt in pts):
        return None
    parts = [pt.noise_parts(pressure.kp, pressure.ki) for pt in pts]
    Kth, R, N_rest, D0, RG = (np.array([pa[j] for pa in parts]) for j in range(5))
    S_th = np.array([pt.S[:, 0] for pt in pts])
    i_op = np.abs(np.array([pt.i_op for pt in pts]))
    return (lambda C, kp=None, ki=None: 100.0 * noise_rms(Kth, R, N_rest, D0, RG, S_th, C[None, :], f) / i_op,
            float(specs.current_noise_pct))


def pressure_noise_constraint(pts, f, specs: Specs):
    """``(callable, limit)`` for :func:`pi_search` of the pressure loop: the rms current noise of every point in
    % of its hold current with the angle PI open, for pressure gains ``(kp, ki)`` (None without the spec or
    without noisy sensors). The law is linear in the pressure gains (:class:`PlantPoint`), so the parts are
    computed once."""
    if specs.current_noise_pct is None or any(pt.S is None for pt in pts):
        return None
    parts = [pt._parts() for pt in pts]
    K0, Kk, Ki = (np.array([pa[j] for pa in parts]) for j in (0, 2, 4))
    G = np.array([pt.G_m for pt in pts])
    S = np.array([pt.S for pt in pts])
    i_op = np.abs(np.array([pt.i_op for pt in pts]))

    def value(C, kp, ki):
        K = K0 + kp * Kk + ki * Ki
        num = np.sum(np.abs(K) ** 2 * S, axis=2)
        den = np.abs(1.0 - np.sum(K * G, axis=2)) ** 2
        return 100.0 * np.sqrt(2.0 * np.trapezoid(num / den, f, axis=-1)) / i_op
    return value, float(specs.current_noise_pct)


def _angle_plants(pts, f, dt, pressure: LoopDesign) -> np.ndarray:
    return np.array([pt.angle_plant(pressure.kp, pressure.ki) for pt in pts])


def tune(model, theta: float = math.radians(60.0), mass: float = 2.0, robust: RobustSet | None = None,
         specs: Specs | None = None, rate_hz: float = 1000.0, schedule: str = "auto", verify: bool = True,
         n_freq: int = 600, pressure: PressureGains | None = None, objective: str = "crossover",
         structure: str = "pressure", params: ControllerParams | None = None, progress=None) -> TuneResult:
    """Tune the pressure loop and the paper's angle PI at (θ, m), robust over ``robust``.

    Parameters
    ----------
    model : PlantModel
        Any rung with an object (``object=weight-contact``).
    theta, mass : float
        Nominal design point [rad], [kg]: the crossover is placed on this plant.
    robust : RobustSet
        Default: θ 30–80°, m 0–20 kg, the parameter spread of :data:`DEFAULT_SPREAD`.
    specs : Specs
    rate_hz : float
        Controller sample rate [Hz].
    schedule : {"auto", "never", "always"}
        Tune a gain schedule over θ when one pair does not meet the specs everywhere (``auto``).
    verify : bool
        Recompute the final margins with python-control on the interconnected loops at every point.
    pressure : PressureGains, optional
        Keep these pressure-loop gains instead of tuning them.
    objective : {"crossover", "integral"}
        What "best" means for the angle loop among the designs that meet the specs everywhere: the
        fastest crossover (the issue's spec, default) or the largest K_I (load rejection).
    structure : {"load-ff", "pressure"}
        The control law's structure (:data:`.control_law.STRUCTURES`); its exact linearisation is tuned.
    params : ControllerParams, optional
        The law's limits and options (``k_speed``, ``load_gain`` …); ``rate_hz`` overrides its rate.
    progress : callable, optional
        ``progress(done, total)`` over the points of the robust set as they are linearised.
    """
    t0 = time.perf_counter()
    from hydrogrip.dynamics.quantities import QUANTITIES as Q  # the one declaration of ranges and units

    theta = Q["theta_design"].check(theta, "tune: theta")
    mass = Q["mass"].check(mass, "tune: mass")
    rate_hz = Q["rate_hz"].check(rate_hz, "tune: rate_hz")
    specs = specs or Specs()
    robust = robust or RobustSet()
    if schedule not in ("auto", "never", "always"):
        raise InputError(f"schedule '{schedule}' must be auto, never or always")
    if model.fidelity.object == "none":
        raise InputError("tune needs a plant with an object (object=weight-contact)")
    cparams = (params or ControllerParams()).replace(rate_hz=rate_hz)
    ctrl = Controller(model, params=cparams, structure=structure)
    dt = ctrl.dt
    # the sample rate is checked after the design, against the closed loop's crossovers (a stable fast plant
    # pole above Nyquist needs no sampling: the design works on the exact ZOH discretisation)
    f = np.logspace(-3, math.log10(0.999 / (2 * dt)), n_freq)
    # nominal point first so that it sets the gains
    nom_set = RobustSet(theta_deg=(math.degrees(theta),), mass_kg=(mass,), spread=((),))
    nom, sk = plant_points(model, ctrl, nom_set, f)
    if not nom:
        raise InputError(f"no operating point at θ = {math.degrees(theta):.1f} deg, m = {mass:g} kg: {sk[0][3]}")
    pts, skipped = plant_points(model, ctrl, robust, f, progress=progress)
    pts = nom + pts
    # --- pressure loop
    if pressure is None:
        # the loop broken at the current command is affine in the pressure PI: L = L0 + C_p G_e (exact parts
        # of the law's linearisation; for the pressure structure L0 = 0 and G_e = G_{i→Δp})
        if structure == "pressure":
            L0 = np.array([pt.inner_loop(0.0, 0.0) for pt in pts])
            Ge = np.array([pt.inner_loop(1.0, 0.0) for pt in pts]) - L0
            pdesign = pi_search(Ge, f, dt, specs, L0=None if np.max(np.abs(L0)) == 0 else L0,
                                constraint=pressure_noise_constraint(pts, f, specs))
        else:
            # the inner PI is designed on the pressure loop alone (i_cmd → Δp_meas, load feedforward off),
            # then the angle loop on the whole law; verify_design checks every loop of the whole law
            pdesign = pi_search(np.array([pt.G_dp for pt in pts]), f, dt, specs,
                                constraint=pressure_noise_constraint(pts, f, specs))
    else:
        pdesign = LoopDesign(pressure.kp, pressure.ki, float("nan"), float("nan"), float("nan"),
                             (float("nan"), float("nan")), True)
    # --- angle loop
    Ga = _angle_plants(pts, f, dt, pdesign)
    constraint = noise_constraint(pts, pdesign, f, specs)
    adesign = pi_search(Ga, f, dt, specs, objective=objective, constraint=constraint)
    noise_info = {}
    if constraint is not None:
        free = pi_search(Ga, f, dt, specs, objective=objective)
        lin = constraint[0](pi_response(f, dt, adesign.kp, adesign.ki / adesign.kp if adesign.kp > 0 else 0.0))
        lin_free = constraint[0](pi_response(f, dt, free.kp, free.ki / free.kp if free.kp > 0 else 0.0))
        # (the pressure design already met its share: the noise with the angle PI open, same spec)
        noise_info = {"spec_current_noise_pct": specs.current_noise_pct,
                      "linear_current_noise_pct_worst_one_pair": float(np.max(lin)),
                      "without_noise_spec": {"kp": free.kp, "ki": free.ki, "crossover_hz": free.crossover_hz,
                                             "linear_current_noise_pct_worst": float(np.max(lin_free))},
                      "binding": ("current noise" if (free.crossover_hz, free.ki) != (adesign.crossover_hz, adesign.ki)
                                  else "margins")}
    adesign.worst_point = pts[int(adesign.worst_point)].label() if adesign.worst_point.isdigit() else ""
    pdesign.worst_point = pts[int(pdesign.worst_point)].label() if pdesign.worst_point.isdigit() else ""
    sched = None
    if schedule == "always" or (schedule == "auto" and not adesign.feasible and len(robust.theta_deg) > 1):
        ths, kps, kis, feas = [], [], [], []
        for th_deg in sorted(robust.theta_deg):
            idx = [i for i, pt in enumerate(pts[1:], 1) if abs(math.degrees(pt.theta) - th_deg) < 1e-9]
            if not idx:
                continue
            # nominal plant at this θ: first point there with the design mass if present
            cand = [i for i in idx if abs(pts[i].mass - mass) < 1e-12 and pts[i].spread == ()] or idx
            order = [cand[0]] + [i for i in idx if i != cand[0]]
            d = pi_search(Ga[order], f, dt, specs, objective=objective,
                          constraint=noise_constraint([pts[i] for i in order], pdesign, f, specs))
            ths.append(math.radians(th_deg))
            kps.append(d.kp)
            kis.append(d.ki)
            feas.append(d.feasible)
        if ths:
            sched = GainSchedule(tuple(ths), tuple(kps), tuple(kis))
            k_nom, i_nom = sched.at(theta)
            adesign = LoopDesign(float(k_nom), float(i_nom), adesign.crossover_hz, adesign.phase_margin_deg,
                                 adesign.gain_margin_db, adesign.crossover_range_hz, bool(all(feas)), "")
    res = TuneResult(adesign, pdesign, sched, specs, rate_hz, len(pts), skipped, objective=objective,
                     structure=structure, params=cparams, noise=noise_info)
    bw, radius = closed_loop_bandwidth_hz(model, res.controller(model), theta, p=_p_variant(model, mass, ()))
    if radius < 1.0:
        check_rate(rate_hz, bw, "closed-loop")
    if verify:
        res.verified, res.per_point = verify_design(model, res, pts, f)
        res.verified["failed_specs"] = failed_specs(res.verified, specs)
        if res.noise and "linear_current_noise_pct" in res.verified:
            res.noise["linear_current_noise_pct_worst"] = res.verified["linear_current_noise_pct"]
            res.noise["linear_current_noise_worst_point"] = res.verified["linear_current_noise_point"]
        if sched is not None:
            res.angle.phase_margin_deg = res.verified["phase_margin_deg"]
            res.angle.gain_margin_db = res.verified["gain_margin_db"]
            res.angle.feasible = bool(res.verified["phase_margin_deg"] >= specs.phase_margin_deg
                                      and res.verified["gain_margin_db"] >= specs.gain_margin_db)
    res.wall_s = time.perf_counter() - t0
    return res


def closed_loop_matrix(A, B, Cm, Dmi, law, dt: float, kp: float, ki: float) -> np.ndarray:
    """State matrix of the discrete closed loop: plant ``(A, B)`` with measurement rows ``Cm``, feedthrough
    ``Dmi`` (θ_meas, Δp_meas, ω), the law's exact linearisation with the angle PI open (``law``), and the
    angle PI ``P_c = K_P e + z_θ``, ``z_θ⁺ = z_θ + T K_I e`` at the injection point. States [x, xc, z_θ]."""
    Al, Bl, Cl, Dl = law.A, law.Bm, law.C[0], law.Dm[0]
    bP, dP = law.Br[:, 1], law.Dr[0, 1]            # the angle PI's output enters where P_ff does
    n, nl = A.shape[0], Al.shape[0]
    # i = Dl (Cm x + Dmi i) + Cl xl + dP (z_θ − kp θ_meas): solve the algebraic loop through the feedthrough
    cth = Cm[0]
    denom = 1.0 - Dl @ Dmi + dP * kp * Dmi[0]
    g = np.concatenate([Dl @ Cm - dP * kp * cth, Cl, [dP]]) / denom
    ym = np.hstack([Cm, np.zeros((3, nl + 1))]) + np.outer(Dmi, g)      # meas as a function of the state
    e = -ym[0]                                                           # e = −θ_meas (deviation)
    M = np.zeros((n + nl + 1, n + nl + 1))
    M[:n, :n] = A
    M[:n] += np.outer(B, g)
    M[n:n + nl, n:n + nl] = Al
    M[n:n + nl] += Bl @ ym + np.outer(bP, kp * e + np.eye(n + nl + 1)[-1])
    M[-1] = dt * ki * e
    M[-1, -1] += 1.0
    return M


def closed_loop_radius(pt: PlantPoint, act: str, dt: float, kp: float, ki: float, kpp: float, kip: float) -> float:
    """Largest |pole| of the discrete closed loop (:func:`closed_loop_matrix`) at one point."""
    Pd = pt.Pd
    A, B, C = np.asarray(Pd.A), np.asarray(Pd.B)[:, Pd.input_labels.index(act)], np.asarray(Pd.C)
    D = np.asarray(Pd.D)[:, Pd.input_labels.index(act)]
    rows = [Pd.output_labels.index(k) for k in ("theta_meas", "dp_meas", "omega")]
    M = closed_loop_matrix(A, B, C[rows], D[rows], pt.law(kpp, kip), dt, kp, ki)
    return stability_radius(M, A)


def verify_design(model, res: TuneResult, pts, f, n_check: int | None = None) -> tuple[dict, list]:
    """Margins and closed-loop poles of the final design at every plant point, by python-control.

    At every point the loops are rebuilt independently by python-control (:func:`.linearize.loops`,
    ``interconnect`` of the discretised plant and the law's linearisation) and their margins computed by
    :func:`control.stability_margins` (:func:`.linearize.loop_margins`); the reported worst margins are the
    minima of those over the whole set. The tuner's fast frequency-response margins are kept beside them
    (``fast_*``: they guide the search only) with the largest difference between the two. The closed loop's
    eigenvalues (all inside the unit circle ⇔ stable) and, with noisy sensors, the linear current noise are
    computed at every point too. ``n_check`` limits the python-control check to that many points (the worst
    by the fast margins; None: every point, the default).
    """
    ctrl = res.controller(model)
    dt = ctrl.dt
    act = signal_name(model.actuator)
    kpp, kip = res.pressure.kp, res.pressure.ki
    kps, kis = ctrl.gains_at(np.array([pt.theta for pt in pts]))
    La, Lp = [], []
    for j, pt in enumerate(pts):
        Gth = pt.angle_plant(kpp, kip)
        La.append(pi_response(f, dt, float(kps[j]), float(kis[j] / kps[j]) if kps[j] > 0 else 0.0) * Gth)
        Lp.append(pt.inner_loop(kpp, kip))
    pa, ga, wa = margins_from_response(np.array(La), f)
    pp, gp, wp = margins_from_response(np.array(Lp), f)
    radii = [closed_loop_radius(pt, act, dt, float(kps[j]), float(kis[j]), kpp, kip) for j, pt in enumerate(pts)]
    noise = [pt.noise_current(kpp, kip, pi_response(f, dt, float(kps[j]), float(kis[j] / kps[j]) if kps[j] > 0
                                                    else 0.0), f) for j, pt in enumerate(pts)]
    rows = []
    for j, pt in enumerate(pts):
        rows.append(dict(point=pt.label(), theta_deg=math.degrees(pt.theta), mass_kg=pt.mass,
                         spread=[list(x) for x in pt.spread],
                         fast_phase_margin_deg=float(pa[j]), fast_gain_margin_db=float(ga[j]), crossover_hz=float(wa[j]),
                         fast_pressure_phase_margin_deg=float(pp[j]), fast_pressure_gain_margin_db=float(gp[j]),
                         pressure_crossover_hz=float(wp[j]), max_pole_radius=radii[j],
                         hold_current_a=pt.i_op))
        if pt.S is not None:
            rows[-1].update(linear_current_noise_rms_a=noise[j],
                            linear_current_noise_pct=100.0 * noise[j] / abs(pt.i_op))
    if n_check is None:
        check = list(range(len(pts)))
    else:
        check = sorted({int(j) for arr in (pa, ga, pp, gp) for j in np.argsort(arr)[:n_check]})
    for j in check:
        pt = pts[j]
        lp = loops(model, ctrl, pt.theta, p=pt.p, sys=pt.sys)
        ma = loop_margins(lp.angle_loop, dt, f_min=f[0], n=len(f))
        mp = loop_margins(lp.pressure_loop, dt, f_min=f[0], n=len(f))
        rows[j]["python_control"] = {"angle": ma, "pressure": mp}
        rows[j].update(phase_margin_deg=ma["phase_margin_deg"], gain_margin_db=ma["gain_margin_db"],
                       pressure_phase_margin_deg=mp["phase_margin_deg"], pressure_gain_margin_db=mp["gain_margin_db"])
    checked = [rows[j] for j in check]

    def arg(key):
        return check[int(np.argmin([r[key] for r in checked]))]

    jp, jg, jpp, jpg = arg("phase_margin_deg"), arg("gain_margin_db"), arg("pressure_phase_margin_deg"), \
        arg("pressure_gain_margin_db")
    fin = lambda a, b: abs(a - b) if (np.isfinite(a) and np.isfinite(b)) else (0.0 if a == b else float("inf"))  # noqa: E731
    diff_pm = max(max(fin(r["phase_margin_deg"], r["fast_phase_margin_deg"]),
                      fin(r["pressure_phase_margin_deg"], r["fast_pressure_phase_margin_deg"])) for r in checked)
    worst = {"phase_margin_deg": rows[jp]["phase_margin_deg"], "gain_margin_db": rows[jg]["gain_margin_db"],
             "pressure_phase_margin_deg": rows[jpp]["pressure_phase_margin_deg"],
             "pressure_gain_margin_db": rows[jpg]["pressure_gain_margin_db"],
             "worst_point": pts[jp].label(), "worst_gain_point": pts[jg].label(),
             "worst_pressure_point": pts[jpp].label(), "worst_pressure_gain_point": pts[jpg].label(),
             "worst": {"theta": pts[jp].theta, "mass": pts[jp].mass, "spread": [list(x) for x in pts[jp].spread]},
             "fast_phase_margin_deg": float(np.min(pa)), "fast_gain_margin_db": float(np.min(ga)),
             "fast_pressure_phase_margin_deg": float(np.min(pp)), "fast_pressure_gain_margin_db": float(np.min(gp)),
             "fast_vs_python_control_max_pm_difference_deg": float(diff_pm),
             "max_pole_radius": float(max(radii)), "n_checked_python_control": len(check), "n_points": len(pts)}
    if any(pt.S is not None for pt in pts):
        jn = int(np.argmax([r.get("linear_current_noise_pct", -1.0) for r in rows]))
        worst.update(linear_current_noise_pct=rows[jn]["linear_current_noise_pct"],
                     linear_current_noise_rms_a=rows[jn]["linear_current_noise_rms_a"],
                     linear_current_noise_point=pts[jn].label())
    worst["stable"] = bool(worst["max_pole_radius"] < 1.0)
    return worst, rows


__all__ = ["Specs", "RobustSet", "TuneResult", "LoopDesign", "tune", "tune_siso", "pi_search",
           "margins_from_response", "pi_response", "freq_response", "closed_loop_radius", "plant_points", "verify_design", "DEFAULT_SPREAD",
           "noise_psd", "noise_rms", "noise_constraint", "spread_values", "spread_label", "OIL_T_RANGE",
           "FIXED_OIL_SPREAD", "failed_specs", "pressure_noise_constraint",
           "_check_limits", "spread_applies", "PlantPoint", "OBJECTIVES", "closed_loop_matrix"]
