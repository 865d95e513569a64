"""Gradient-based design of the gripper with CasADi + IPOPT (exact derivatives) on the static model.

The paper's static model (:mod:`hydrogrip.dynamics.static_model`) is written in CasADi symbolics, so the
design parameters can be symbols too: :class:`DesignProblem` builds one NLP whose decision variables are the
chosen design parameters (scaled by their baseline values) plus the epigraph variables of the objective, and
solves it with ``casadi.nlpsol("ipopt")`` with exact first and second derivatives.

Objectives (all over a grid of bend angles θ_k spanning ``theta_range``):

``max-payload``
    Maximise the payload held at *every* θ_k at the pressure ``pressure``: one payload variable m_k per angle
    with the two friction-window constraints μ_f F_v ± F_u ≥ 0 (eq. (29), F_x from the balance
    equation), and the epigraph s ≤ m_k; maximise s. At a fixed design the optimal m_k is the closed-form
    upper end of the payload window (:meth:`StaticModel.max_payload`), which the tests check.
``min-pressure``
    Minimise the largest pump pressure needed to hold each mass of ``masses`` at each θ_k: one pressure
    variable P_kj per (angle, mass) in its grasp window, s ≥ P_kj; minimise s.
``hold-current`` / ``hold-power``
    As ``min-pressure``, but minimise the largest steady motor current (or copper power) of those holds.
``grasp-area``
    Maximise the graspable area in the (θ, P) plane for the first mass of ``masses``: Σ_k w_k (P_hi,k − P_lo,k)
    with both ends in the grasp window and 0 ≤ P_lo ≤ P_hi ≤ p_max, P_hi within the motor's continuous
    rating (trapezoid weights w_k in θ; the window must be non-empty at every θ_k).

Constraints (every objective): pressures ≤ ``p_max`` (4 MPa: the highest pressure of the paper's FEM stress
check, so the stress model does not extrapolate in pressure); at every hold the stresses of the fingertip cap,
the fingertip hinge and the rubber tube × ``safety_factor`` ≤ their materials' strength (the paper's FEM table,
scaled with a, b and d: :func:`part_stress`); at every hold the motor current ≤ its continuous rating and the
steady winding temperature ≤ its maximum (:class:`MotorRating`: the datasheet's continuous current, and the
steady state of the plant's own two-node thermal component for the winding temperature); the plant's oil budget
at every angle of the range, unloaded and at every hold: the reservoir keeps ``reservoir_margin`` after giving the
fingers' bend volume and the high side's compression at the hold's finger pressure (:func:`reservoir_left`, oil
level ``oil_level``, default ``air`` as the scenes); geometry a + b + c_min ≤ d (the tube stays clear of the hinge
plate); the largest stretch of the finger tube and of the reservoir sheet ≤ ``stretch_max``; and, for
``max-payload``, every mass of ``masses`` must be graspable at every θ_k at some P ≤ p_max (the friction
condition on a grid of angles and masses).

Hold current (quasi-static, steady hold, no flow into the fingers): the pump turns just fast enough to
make up its leakage, ω = K_l Δp / D_r with K_l = K_leak ν_ref/ν, and the motor supplies the pump's torque
plus its own friction (the torque laws of the ``leakage`` pump and ``current-loop`` motor):
``K_t i = D_r Δp + (b_p + b_m) ω + (T_c,p + C_f D_r |Δp|_s) tanh(ω/ω_s) + T_c,m tanh(ω/ω_s)``.
A motor constant K_t other than the datasheet's is a different winding of the same motor: R ∝ K_t² and the
continuous current ∝ 1/K_t (same copper volume), so the continuous *torque* and the copper loss at a given
torque do not change with K_t.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import casadi as ca
import numpy as np

from hydrogrip.dynamics import static_model as sm
from hydrogrip.dynamics import units
from hydrogrip.dynamics.errors import InputError, SolverError
from hydrogrip.dynamics.plant import PlantParams

__all__ = ["OBJECTIVES", "OBJECTIVE_UNITS", "IPOPT_TOL", "IPOPT_CONSTR_VIOL_TOL", "DesignVar", "VARIABLES", "W_LO",
           "W_HI", "FEM_PRESSURES", "FEM_STRESS", "FEM_GEOMETRY", "STRENGTH", "MATERIAL", "PARTS", "STRESS_FORMULA",
           "stress_shape", "STRESS_COEF", "STRESS_RESIDUAL", "part_stress", "stress_pressure_limit",
           "PAPER_SAFETY_FACTOR", "stress_report", "OIL_LEVELS", "hold_high_side_pressure",
           "free_high_side_pressure", "reservoir_left", "MotorRating", "DesignProblem", "friction_terms",
           "hold_torque", "hold_current", "winding_temperature", "copper_power", "DesignResult", "design_display",
           "IterationCallback", "DesignNLP", "DesignEvaluator", "optimize", "limits_report", "plant_parameters",
           "CHECK_RUNG", "operating_check", "DYNAMIC_SCENE", "dynamic_check", "grid_check", "PAPER_PRESSURES",
           "pareto", "pareto_plot", "plots"]

OBJECTIVES = ("max-payload", "min-pressure", "hold-current", "hold-power", "grasp-area")
#: sense and display unit of each objective
OBJECTIVE_UNITS = {"max-payload": "kg", "min-pressure": "MPa", "hold-current": "A", "hold-power": "W",
                   "grasp-area": "MPa.deg"}
_MAXIMISE = {"max-payload", "grasp-area"}
#: IPOPT's tolerances of the design NLP (named in the JSON's kkt block beside "converged")
IPOPT_TOL = 1e-10
IPOPT_CONSTR_VIOL_TOL = 1e-9


@dataclass(frozen=True)
class DesignVar:
    """One selectable design variable: where it lives, its SI unit, display unit and default bounds (SI)."""

    name: str
    unit: str
    display: str
    lo: float
    hi: float
    description: str


#: Selectable design variables and their default bounds. Bounds are engineering ranges around the paper's
#: design (fabricable NBR tubes, the EC 45 flat winding range of docs/parameters.md §3, small gear pumps).
VARIABLES: dict[str, DesignVar] = {v.name: v for v in (
    DesignVar("gripper.a", "m", "mm", 3e-3, 10e-3, "inner radius of the finger tube"),
    DesignVar("gripper.b", "m", "mm", 2e-3, 8e-3, "wall thickness of the finger tube"),
    DesignVar("gripper.l0", "m", "mm", 0.12, 0.25, "initial finger length"),
    DesignVar("gripper.d", "m", "mm", 10e-3, 30e-3, "distance between hinge plate and tube"),
    DesignVar("gripper.R", "m", "mm", 15e-3, 40e-3, "radius of the reservoir sheet"),
    DesignVar("gripper.t", "m", "mm", 0.5e-3, 3e-3, "thickness of the reservoir sheet"),
    DesignVar("gripper.V0", "m3", "cm3", 5e-6, 40e-6, "initial oil volume in the reservoir"),
    DesignVar("pump.D_r", "m3/rad", "cm3/rev", 0.05e-6 / (2 * math.pi), 1.0e-6 / (2 * math.pi),
              "pump displacement"),
    DesignVar("motor.K_t", "N.m/A", "mN.m/A", 15e-3, 120e-3, "motor torque constant (winding of the same motor)"),
)}
#: ``w`` (joint weights) is selectable too: n_s variables in [W_LO, W_HI] with Σ w = 1.
W_LO, W_HI = -0.5, 1.0


# ------------------------------------------------------------------------------------------------
# Stresses of the fingertip parts: the paper's FEM table, scaled with the geometry
# ------------------------------------------------------------------------------------------------
#: The paper's FEM stress check (its Table "Comparison of maximum stress and material fracture strength"): the
#: largest stress [Pa] in the fingertip cap, the fingertip hinge and the rubber tube at the driving pressures
#: ``FEM_PRESSURES`` [Pa], computed on the paper's finger (``FEM_GEOMETRY`` [m]).
FEM_PRESSURES = (2.0e6, 3.0e6, 4.0e6)
FEM_STRESS = {"cap": (124.8e6, 153.4e6, 235.4e6), "hinge": (82.3e6, 114.4e6, 170.3e6), "tube": (3.3e6, 3.9e6, 4.9e6)}
FEM_GEOMETRY = {"a": 5e-3, "b": 4e-3, "d": 15e-3}
#: strength [Pa] and material of each part (the paper's table: A5052 260 MPa, NBR 70 Shore A 12.7 MPa)
STRENGTH = {"cap": 260e6, "hinge": 260e6, "tube": 12.7e6}
MATERIAL = {"cap": "A5052", "hinge": "A5052", "tube": "NBR"}
PARTS = ("cap", "hinge", "tube")
#: the formula each part's stress follows, σ = k · p · shape (shape in :func:`stress_shape`)
STRESS_FORMULA = {"cap": "k p (a/a_FEM)^2 (circular plate of radius a, the paper's cap thickness)",
                  "hinge": "k p (a/a_FEM)^2 (d/d_FEM) (the hinge's bending moment p pi a^2 d, the paper's section)",
                  "tube": "k p a/b (thin-wall hoop stress)"}


def stress_shape(part: str, g):
    """The geometric factor of ``part``'s stress per pressure [1]; numbers or CasADi symbols in ``g``.

    * cap: a circular plate loaded by the pressure over the bore, σ ∝ p a²/h² (Roark; h, the cap's thickness,
      is the paper's and not a design variable): ``(a/a_FEM)²``;
    * hinge: the fingertip hinge carries the moment of the pressure's force on the cap about the hinge plate,
      p π a² · d, on the paper's section: ``(a/a_FEM)² (d/d_FEM)``;
    * tube: thin-wall hoop stress σ = p a/b: ``a/b`` (so its coefficient is comparable with the formula's 1).
    """
    a0, d0 = FEM_GEOMETRY["a"], FEM_GEOMETRY["d"]
    if part == "cap":
        return (g.a / a0) ** 2
    if part == "hinge":
        return (g.a / a0) ** 2 * (g.d / d0)
    if part == "tube":
        return g.a / g.b
    raise InputError(f"stress model: unknown part '{part}' (valid: {', '.join(PARTS)})")


def _fit_stress_model():
    """One coefficient per part, least squares on the paper's three rows (the FEM's geometry): σ_i ≈ k p_i s_FEM.
    Returns ``({part: k}, {part: (relative residual per row)})``."""
    fem = SimpleNamespace(**FEM_GEOMETRY)
    p = np.asarray(FEM_PRESSURES, dtype=float)
    coef, resid = {}, {}
    for part in PARTS:
        x = p * float(stress_shape(part, fem))
        y = np.asarray(FEM_STRESS[part], dtype=float)
        k = float(x @ y / (x @ x))
        coef[part] = k
        resid[part] = tuple(float(v) for v in (k * x - y) / y)
    return coef, resid


#: fitted coefficients [1] and their relative residuals on the paper's rows (model − FEM)/FEM
STRESS_COEF, STRESS_RESIDUAL = _fit_stress_model()


def part_stress(part: str, p, g):
    """Largest stress [Pa] of ``part`` at driving pressure ``p`` [Pa] on the geometry ``g`` (numbers or SX)."""
    return STRESS_COEF[part] * p * stress_shape(part, g)


def stress_pressure_limit(g, safety_factor: float):
    """The largest pressure [Pa] at which every part's stress × ``safety_factor`` ≤ its strength (numbers or SX)."""
    lims = [STRENGTH[k] / (safety_factor * STRESS_COEF[k] * stress_shape(k, g)) for k in PARTS]
    if any(isinstance(v, (ca.SX, ca.MX)) for v in lims):
        out = lims[0]
        for v in lims[1:]:
            out = ca.fmin(out, v)
        return out
    return float(min(lims))


#: the default safety factor: the margin the paper accepted. It judged its finger fit for 4 MPa (cap 235.4 MPa in
#: A5052 of 260 MPa); the factor that admits the paper's geometry up to exactly 4 MPa in this model is
#: min over parts of strength / σ_model(4 MPa) (the cap's 260/227.8 = 1.141; the FEM's own row gives 1.105, the
#: difference is the fit's residual on that row).
PAPER_SAFETY_FACTOR = float(min(STRENGTH[k] / part_stress(k, 4.0e6, SimpleNamespace(**FEM_GEOMETRY)) for k in PARTS))


def stress_report(p: float, g, safety_factor: float) -> dict:
    """Each part's stress at ``p`` [Pa] on ``g``: MPa, strength, the factor of safety strength/σ and the margin
    strength/S − σ [MPa] (≥ 0: within the limit)."""
    out = {}
    for k in PARTS:
        sig = float(part_stress(k, p, g))
        out[k] = {"material": MATERIAL[k], "formula": STRESS_FORMULA[k], "stress_mpa": sig / 1e6,
                  "strength_mpa": STRENGTH[k] / 1e6,
                  "factor_of_safety": STRENGTH[k] / sig if sig > 0 else None,
                  "margin_mpa": round((STRENGTH[k] / safety_factor - sig) / 1e6, 6) + 0.0}   # to 1 Pa
    return out


# ------------------------------------------------------------------------------------------------
# The plant's oil budget
# ------------------------------------------------------------------------------------------------
#: oil levels the budget knows (the plant's high-side levels, :mod:`hydrogrip.dynamics.components.oil_volume`)
OIL_LEVELS = ("incompressible", "constant-bulk", "air")


def hold_high_side_pressure(theta, P, g):
    """Finger (high-side) gauge pressure [Pa] of a hold at pump pressure ``P`` [Pa] and bend θ [rad]: the pump
    pressure plus the reservoir's (low-side) pressure, ``P − μ_sr ζ_r(θ)/(n a² π d)`` (the static balance's
    reservoir term, docs/model.md; ζ_r < 0, so the fingers see more than P)."""
    return P - g.mu_sr * sm.zeta_r(theta, g) / (g.n * sm.finger_area(g))


def free_high_side_pressure(theta, g):
    """Finger gauge pressure [Pa] that holds the unloaded fingers at θ [rad]: μ_sf ζ_f(θ)/(a² π d) (the finger
    component's ``p_rest`` with no load)."""
    return g.mu_sf * sm.zeta_f(theta, g) / sm.finger_area(g)


def reservoir_left(theta, p_high, g, oil, level: str = "air"):
    """Oil left in the reservoir [m³] at bend θ [rad] with the high side at gauge pressure ``p_high`` [Pa].

    The plant's own budget (:meth:`PlantModel._check_oil_budget`): the reservoir gives the fingers' bend
    volume n a² π d θ (:func:`static_model.finger_volume`) and the high side's compression volume G(p_high)
    (:func:`oil_volume.compression` of the oil level, at the plant's nominal high-side volume: port + line +
    straight fingers)."""
    from hydrogrip.dynamics.components import oil_volume

    if level not in OIL_LEVELS:
        raise InputError(f"--oil '{level}': unknown oil level (valid: {', '.join(OIL_LEVELS)})")
    V_straight = g.n * sm.finger_volume(0.0, g)
    comp = 0.0 if level == "incompressible" else oil_volume.compression(level, oil, p_high,
                                                                      oil.V_port + oil.V_line + V_straight)
    return sm.reservoir_volume(theta, g) - comp


@dataclass(frozen=True)
class MotorRating:
    """Continuous rating and thermal data of the motor at a hold.

    Units: ``i_cont`` [A], ``R_th_wh`` and ``R_th_ha`` [K/W], temperatures [°C], ``alpha_cu`` [1/K].
    ``i_cont`` is the datasheet's continuous current (maxon EC 45 flat 70 W, 24 V; docs/parameters.md §3).
    The thermal values are the plant's own: :meth:`of_plant` takes them from the thermal component
    (``thermal.R_th_wh``, ``thermal.R_th_ha``, ``thermal.T_amb``, ``thermal.T_w_max``) and the motor
    (``motor.alpha_cu``, ``motor.T_ref``), so the constraint's winding temperature is the steady state of
    the ``two-node`` thermal level: ``T_w − T_amb = i² R (1 + α (T_w − T_ref)) (R_th_wh + R_th_ha)``
    (copper loss only, as the model), in closed form.
    """

    i_cont: float = 3.29        # nominal (max. continuous) current [A], datasheet
    R_th_wh: float = 6.64       # thermal resistance winding–housing [K/W]
    R_th_ha: float = 2.55       # thermal resistance housing–ambient [K/W]
    T_max: float = 125.0        # max winding temperature [°C]
    T_amb: float = 25.0         # ambient temperature [°C]
    alpha_cu: float = 0.0039    # temperature coefficient of copper resistance [1/K]
    T_ref: float = 25.0         # winding temperature at which the motor's R is given [°C]

    @classmethod
    def of_plant(cls, plant: PlantParams, i_cont: float = 3.29) -> "MotorRating":
        """The rating with the thermal data of ``plant``'s thermal component and motor."""
        th, mo = plant.thermal, plant.motor
        return cls(i_cont=float(i_cont), R_th_wh=float(th.R_th_wh), R_th_ha=float(th.R_th_ha),
                   T_max=float(th.T_w_max) - 273.15, T_amb=float(th.T_amb) - 273.15,
                   alpha_cu=float(mo.alpha_cu), T_ref=float(mo.T_ref) - 273.15)


@dataclass
class DesignProblem:
    """A design optimisation problem (SI units throughout).

    Parameters
    ----------
    objective : str
        One of :data:`OBJECTIVES`.
    vary : tuple of str
        Names from :data:`VARIABLES`, and/or ``"w"`` (the joint weights).
    bounds : dict
        ``{name: (lo, hi)}`` [SI] replacing the default bounds of :data:`VARIABLES`.
    pressure : float
        Pump pressure of ``max-payload`` [Pa].
    masses : tuple
        Masses [kg]: the targets of ``min-pressure``/``hold-*``/``grasp-area``, and the masses that must
        stay graspable for ``max-payload``.
    theta_range : (float, float)
        Angle range [rad]; ``n_theta`` equally spaced angles.
    p_max : float
        Largest admissible pressure [Pa] (4 MPa: the top of the paper's FEM stress check; above it the stress
        model would extrapolate in pressure as well).
    clearance : float
        c_min in a + b + c_min ≤ d [m] (assumed 1 mm).
    stretch_max : float
        Largest stretch of the finger tube and of the reservoir sheet [1] (assumed 2.0).
    safety_factor : float
        S in S σ_part(P) ≤ strength_part at every hold [1]; default :data:`PAPER_SAFETY_FACTOR` (1.141, the
        margin the paper accepted: it admits the paper's finger up to exactly 4 MPa).
    reservoir_margin : float
        Oil the reservoir must keep at every angle and hold [m³] (assumed 1 cm³: about twice the extra
        compression of doubling the entrained air, 0.5 → 1 %, on a 100 cm³ high side at 2 MPa).
    oil_level : str
        Oil level of the budget's compression (:data:`OIL_LEVELS`; default ``air``, the scenes' level).
    """

    objective: str = "max-payload"
    vary: tuple = ("gripper.a", "gripper.b", "gripper.d")
    bounds: dict = field(default_factory=dict)
    pressure: float = 2.0e6
    masses: tuple = (2.0, 6.0, 10.0)
    theta_range: tuple = (math.radians(40.0), math.radians(70.0))
    n_theta: int = 7
    p_max: float = 4.0e6
    clearance: float = 1e-3
    stretch_max: float = 2.0
    safety_factor: float = PAPER_SAFETY_FACTOR
    reservoir_margin: float = 1.0e-6
    oil_level: str = "air"
    plant: PlantParams = field(default_factory=PlantParams)
    rating: MotorRating | None = None

    def __post_init__(self):
        if self.rating is None:      # the plant's thermal component and motor (MotorRating.of_plant)
            self.rating = MotorRating.of_plant(self.plant)
        if self.objective not in OBJECTIVES:
            raise InputError(f"--objective '{self.objective}' is unknown (valid: {', '.join(OBJECTIVES)})")
        self.vary = tuple(self.vary)
        if not self.vary:
            raise InputError("--vary: name at least one design variable "
                             f"(valid: {', '.join(list(VARIABLES) + ['w'])})")
        for v in self.vary:
            if v not in VARIABLES and v != "w":
                raise InputError(f"--vary: unknown design variable '{v}' (valid: {', '.join(list(VARIABLES) + ['w'])})")
        if len(set(self.vary)) != len(self.vary):
            raise InputError("--vary: a design variable is named twice")
        from hydrogrip.dynamics.quantities import QUANTITIES as Q

        for k, (lo, hi) in self.bounds.items():
            if k not in VARIABLES:
                raise InputError(f"--bounds: unknown design variable '{k}' (valid: {', '.join(VARIABLES)})")
            q = self.bound_quantity(k)  # the parameter's own declaration
            for end, val in (("low", lo), ("high", hi)):
                q.check(val, f"--bounds {k} {end}")
            if not lo < hi:
                raise InputError(f"--bounds {k}: need low < high, got ({q.from_si(lo):g}, {q.from_si(hi):g}) "
                                 f"{q.shown}; valid range {q.range_text()}")
        lo, hi = self.theta_range
        Q["design_angle"].check(lo, "--angle-range-deg low")
        Q["design_angle"].check(hi, "--angle-range-deg high")
        if not lo <= hi:
            raise InputError("--angle-range-deg: need low ≤ high, got "
                             f"{math.degrees(lo):g}, {math.degrees(hi):g} deg")
        Q["n_angles"].check(self.n_theta, "--n-angles")
        Q["design_pressure"].check(self.p_max, "--p-max-mpa")
        Q["design_pressure"].check(self.pressure, "--pressure-mpa")
        if self.pressure > self.p_max:
            raise InputError(f"--pressure-mpa = {self.pressure / 1e6:g} MPa is above --p-max-mpa = "
                             f"{self.p_max / 1e6:g} MPa; valid range (0, --p-max-mpa]")
        if not self.masses:
            raise InputError(f"--masses-kg: give at least one mass in {Q['design_mass'].range_text()}")
        for m in self.masses:
            Q["design_mass"].check(m, "--masses-kg")
        Q["safety_factor"].check(self.safety_factor, "--safety-factor")
        Q["reservoir_margin"].check(self.reservoir_margin, "--reservoir-margin-cm3")
        if self.oil_level not in OIL_LEVELS:
            raise InputError(f"--oil '{self.oil_level}': unknown oil level (valid: {', '.join(OIL_LEVELS)})")

    # -- variables ----------------------------------------------------------------------------------
    def bound_quantity(self, name: str):
        """The declared range of design variable ``name`` as a :class:`~hydrogrip.dynamics.quantities.Quantity`:
        the plant parameter's own declaration (its field in ``PlantParams``), shown in the variable's display
        unit — ``--bounds`` is checked against it."""
        g, f = name.split(".")
        v = VARIABLES[name]
        return type(getattr(self.plant, g)).spec(f)["quantity"].with_(name=name, display=v.display,
                                                                      description=v.description)

    def var_bounds(self, name: str) -> tuple[float, float]:
        v = VARIABLES[name]
        return self.bounds.get(name, (v.lo, v.hi))

    def baseline(self) -> dict:
        """The paper's design (SI): every variable of :data:`VARIABLES` and w."""
        P = self.plant
        out = {}
        for name in VARIABLES:
            g, f = name.split(".")
            out[name] = float(getattr(getattr(P, g), f))
        out["w"] = tuple(float(x) for x in P.w)
        return out

    @property
    def thetas(self) -> np.ndarray:
        lo, hi = self.theta_range
        return np.linspace(lo, hi, int(self.n_theta))

    def theta_weights(self) -> np.ndarray:
        """Trapezoid weights over the angle grid [deg] (for the graspable area)."""
        th = np.degrees(self.thetas)
        if th.size == 1:
            return np.ones(1)
        w = np.zeros_like(th)
        dt = np.diff(th)
        w[:-1] += dt / 2
        w[1:] += dt / 2
        return w


# ------------------------------------------------------------------------------------------------
# The physics as functions of a design namespace (numbers or SX)
# ------------------------------------------------------------------------------------------------
def _namespace(prob: DesignProblem, design: dict):
    """Parameter namespaces (gripper, pump, oil, motor) with the design's values (numbers or SX) put in."""
    P = prob.plant
    g = SimpleNamespace(**P.gripper.values())
    for k in ("n", "n_s", "n_quad", "tilt_sign", "tip_angle_sign"):
        setattr(g, k, int(getattr(P.gripper, k)))
    pu = SimpleNamespace(**P.pump.values())
    oil = SimpleNamespace(**P.oil.values())
    mo = SimpleNamespace(**P.motor.values())
    groups = {"gripper": g, "pump": pu, "motor": mo}
    for name, val in design.items():
        if name == "w":
            continue
        grp, f = name.split(".")
        setattr(groups[grp], f, val)
    return g, pu, oil, mo


def _tip_jacobians(theta, w, g):
    """(J_x·w, J_y·w) at joint angles w θ: dx/dθ and dy/dθ of the tip [m/rad] (eq. (20))."""
    _, _, Jx, Jy = sm.tip_kinematics(theta, w, g)
    wv = w if isinstance(w, (ca.SX, ca.MX)) else ca.DM(np.asarray(w, dtype=float))
    return ca.mtimes(Jx, wv), ca.mtimes(Jy, wv)


def friction_terms(theta, m, P, g, w):
    """The two friction bounds (μ_f F_v − F_u, μ_f F_v + F_u) [N] at (θ, m, P); both ≥ 0 when held.

    F_x solves the balance equation (eq. (25)) at (θ, m, P); F_y = m g/n; α = θ + s θ0.
    """
    th = ca.SX(float(theta)) if not isinstance(theta, (ca.SX, ca.MX)) else theta
    A = g.n * sm.finger_area(g)
    elastic = g.n * g.mu_sf * sm.zeta_f(th, g) + g.mu_sr * sm.zeta_r(th, g)
    jxw, jyw = _tip_jacobians(th, w, g)
    Fx = (elastic - m * g.g * jyw - P * A) / (g.n * jxw)
    Fy = m * g.g / g.n
    Fv, Fu = sm.contact_forces(th, Fx, Fy, g)
    slide, palm = sm.friction_bounds(Fv, Fu, g.mu_f)
    return palm, slide


def hold_torque(dp, pu, oil, mo):
    """Motor torque K_t i [N·m] of a steady hold at pump pressure Δp [Pa] (no net flow; see module doc)."""
    from hydrogrip.dynamics.components.viscosity import viscosity

    nu = viscosity(oil.T, oil.nu_40, oil.nu_100)   # the oil's viscosity at its temperature (Walther)
    K_l = pu.K_leak * pu.nu_ref / nu
    omega = K_l * dp / pu.D_r
    sabs = ca.sqrt(dp * dp + pu.dp_s ** 2) - pu.dp_s
    return (pu.D_r * dp + (pu.b_p * nu / pu.nu_fric + mo.b_m) * omega + (pu.T_c + pu.C_f * pu.D_r * sabs) * ca.tanh(omega / pu.omega_s)
            + mo.T_c * ca.tanh(omega / mo.omega_s))


def hold_current(dp, pu, oil, mo):
    """Steady motor current [A] of a hold at pump pressure Δp [Pa]."""
    return hold_torque(dp, pu, oil, mo) / mo.K_t


def winding_temperature(torque, K_t0, R0, rating: MotorRating):
    """Steady winding temperature [°C] at motor torque [N·m] (copper loss; the winding's K_t does not matter).

    With R ∝ K_t², i²R = (τ/K_t)² R0 (K_t/K_t0)² = (τ/K_t0)² R0: evaluated on the datasheet winding.
    Returns +inf-like large values past thermal runaway (denominator ≤ 0) through a large positive number.
    """
    i0 = torque / K_t0
    x = i0 * i0 * R0 * (rating.R_th_wh + rating.R_th_ha)
    dT_ref = rating.T_amb - rating.T_ref
    # T − T_amb = x (1 + α (T − T_ref)) ⇒ T − T_amb = x (1 + α dT_ref)/(1 − α x)
    return rating.T_amb + x * (1.0 + rating.alpha_cu * dT_ref) / (1.0 - rating.alpha_cu * x)


def copper_power(torque, K_t0, R0, rating: MotorRating):
    """Copper loss [W] at motor torque [N·m] and the steady winding temperature."""
    T = winding_temperature(torque, K_t0, R0, rating)
    i0 = torque / K_t0
    return i0 * i0 * R0 * (1.0 + rating.alpha_cu * (T - rating.T_ref))


# ------------------------------------------------------------------------------------------------
@dataclass
class DesignResult:
    """Outcome of :func:`optimize` (SI inside; :meth:`as_dict` gives the JSON in display units)."""

    problem: DesignProblem
    baseline_design: dict
    baseline_objective: float
    optimum_design: dict
    optimum_objective: float
    converged: bool
    status: str
    constraint_violation: float
    iterations: int
    kkt: dict
    n_evals: dict
    wall: float
    multistart: list = field(default_factory=list)
    grid: list = field(default_factory=list)
    baseline_feasible: bool = True
    active: list = field(default_factory=list)
    #: the most violated constraint row at IPOPT's last iterate: (name, violation in the row's scaling)
    worst: tuple = ("", 0.0)
    #: the objective's pressure [Pa]: ``pressure`` for max-payload, else the optimum's largest hold pressure
    pressure: float = float("nan")
    #: stresses, pressure limits and holds of the paper's design and of the optimum (:func:`limits_report`)
    limits: dict = field(default_factory=dict)
    #: the optimum in the plant (:func:`operating_check`) and in a dynamic scene (:func:`dynamic_check`)
    plant_check: dict | None = None
    dynamic_check: dict | None = None

    #: IPOPT statuses that mean "no design meets the constraints" (a user error: exit 2)
    INFEASIBLE = ("Infeasible_Problem_Detected",)
    #: largest constraint violation (the NLP's scaled rows) a converged result may keep
    VIOLATION_TOL = 1e-6

    def failure(self):
        """``None`` when IPOPT converged to a point within :attr:`VIOLATION_TOL`; else ``(exit code, one line)``:
        2 when IPOPT proved the problem infeasible (the limits or targets asked for cannot be met: a user
        error), 1 for any other failure (the solver did not converge)."""
        if self.converged and self.constraint_violation <= self.VIOLATION_TOL:
            return None
        name, v = self.worst
        where = f"; most violated: {name} by {v:.3g}" if name else ""
        if self.status in self.INFEASIBLE:
            return 2, (f"IPOPT: {self.status} after {self.iterations} iterations: no design within the bounds meets "
                       f"every constraint{where} (relax --masses-kg, --p-max-mpa, --safety-factor or --bounds)")
        return 1, (f"IPOPT did not converge: {self.status} after {self.iterations} iterations, constraint violation "
                   f"{self.constraint_violation:.3g}{where}; no optimum")

    def as_dict(self) -> dict:
        prob = self.problem
        unit = OBJECTIVE_UNITS[prob.objective]
        fail = self.failure()
        out = {
            "objective_name": prob.objective,
            "objective_unit": unit,
            "sense": "maximise" if prob.objective in _MAXIMISE else "minimise",
            "pressure_mpa": float(self.pressure) / 1e6 if np.isfinite(self.pressure) else None,
            "safety_factor": float(prob.safety_factor),
            "reservoir_margin_cm3": float(prob.reservoir_margin) * 1e6,
            "oil_level": prob.oil_level,
            "baseline": {"objective": _obj_display(self.baseline_objective, prob.objective),
                         "feasible": self.baseline_feasible,
                         "design": design_display(self.baseline_design, prob.vary)},
            "optimum": {"objective": _obj_display(self.optimum_objective, prob.objective),
                        "design": design_display(self.optimum_design, prob.vary),
                        "active_constraints": self.active},
            "kkt": dict(self.kkt, converged=bool(self.converged), status=self.status,
                        constraint_violation=float(self.constraint_violation)),
            "failure": None if fail is None else {"exit_code": fail[0], "message": fail[1]},
            "iterations": int(self.iterations),
            "evaluations": self.n_evals,
            "wall_s": round(self.wall, 3),
            "multistart": self.multistart,
            "grid_check": self.grid,
        }
        for key in ("baseline", "optimum"):
            if key in self.limits:
                out[key].update(self.limits[key])
        if self.plant_check is not None:
            out["optimum"]["plant_check"] = self.plant_check
        if self.dynamic_check is not None:
            out["optimum"]["dynamic_check"] = self.dynamic_check
        return out


def _obj_display(v, objective):
    if v is None or not np.isfinite(v):
        return None
    u = OBJECTIVE_UNITS[objective]
    if u == "MPa":
        return float(v) / 1e6
    if u == "MPa.deg":
        return float(v) / 1e6
    return float(v)


def design_display(design: dict, vary) -> dict:
    """Design values in display units, keys with the unit (``gripper.a_mm``)."""
    out = {}
    for name in vary:
        if name == "w":
            out["w"] = [round(float(x), 6) for x in design["w"]]
            continue
        v = VARIABLES[name]
        out[f"{name}_{v.display.replace('/', '_per_').replace('.', '')}"] = float(units.from_si(design[name], v.display))
    return out


class IterationCallback(ca.Callback):
    """An IPOPT ``iteration_callback`` for an NLP of ``nx`` variables and ``ng`` constraints: takes nlpsol's
    outputs (x, f, g, lam_x, lam_g) at every iterate and calls :meth:`on_iterate` with them (a list of DM in
    ``casadi.nlpsol_out()`` order). Keep a reference to it while the solver lives (CasADi holds a weak one)."""

    def __init__(self, nx: int, ng: int, name: str = "iterations"):
        ca.Callback.__init__(self)
        self.nx, self.ng = int(nx), int(ng)
        self.construct(name, {})

    def on_iterate(self, arg) -> None:
        raise NotImplementedError

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.dense(1)
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.on_iterate(arg)
        return [0]


class _Progress(IterationCallback):
    """IPOPT iteration callback: one progress line on stderr (overwritten in place)."""

    def __init__(self, nx, ng, label, stream, sign):
        self.label, self.stream, self.sign, self.k = label, stream, sign, 0
        super().__init__(nx, ng, "progress")

    def on_iterate(self, arg):
        self.k += 1
        if self.stream is not None:
            f = self.sign * float(arg[1])  # in the NLP's scaling (MPa for pressures)
            self.stream.write(f"\r{self.label}: IPOPT iteration {self.k:3d}, objective {f:.6g}   ")
            self.stream.flush()


def _budget_row(prob: DesignProblem, g, oil, theta, p_high):
    """The oil-budget constraint row [cm³], ≤ 0 when the reservoir keeps ``prob.reservoir_margin``."""
    return (prob.reservoir_margin - reservoir_left(theta, p_high, g, oil, prob.oil_level)) * 1e6


class DesignNLP:
    """The NLP of a :class:`DesignProblem`: built once, solved from any start.

    Decision vector ``z = [design (scaled: value/baseline), objective variables…]``.
    """

    def __init__(self, prob: DesignProblem):
        self.prob = prob
        base = prob.baseline()
        self.base = base
        zs, lbz, ubz, z0 = [], [], [], []
        design = {}
        self.slots = {}
        for name in prob.vary:
            if name == "w":
                n_s = prob.plant.gripper.n_s
                wz = ca.SX.sym("w", n_s)
                design["w"] = wz
                self.slots["w"] = (len(z0), n_s)
                zs.append(wz)
                lbz += [W_LO] * n_s
                ubz += [W_HI] * n_s
                z0 += list(base["w"])
                continue
            s = ca.SX.sym(name)
            lo, hi = prob.var_bounds(name)
            b0 = base[name]
            design[name] = s * b0
            self.slots[name] = (len(z0), 1)
            zs.append(s)
            lbz.append(lo / b0)
            ubz.append(hi / b0)
            z0.append(min(max(1.0, lo / b0), hi / b0))
        self.n_design = len(z0)
        zd = ca.vertcat(*zs)
        g, pu, oil, mo = _namespace(prob, design)
        w = design.get("w", np.asarray(prob.plant.w))
        K_t0, R0 = float(prob.plant.motor.K_t), float(prob.plant.motor.R)
        rating = prob.rating
        cons, lbg, ubg, names = [], [], [], []

        def add(expr, lo, hi, label):
            cons.append(expr)
            lbg.append(lo)
            ubg.append(hi)
            names.append(label)

        # --- design constraints (independent of the objective)
        add((g.a + g.b + prob.clearance - g.d) * 1e3, -ca.inf, 0.0, "geometry a + b + c_min <= d [mm]")
        th_max = float(prob.theta_range[1])
        add(1.0 + (g.d + g.a + g.b) * th_max / g.l0, -ca.inf, prob.stretch_max, "finger stretch <= stretch_max")
        add(sm.reservoir_stretch(g.V0, g), -ca.inf, prob.stretch_max, "reservoir stretch <= stretch_max")
        for th in prob.thetas:     # the plant's oil budget with the fingers unloaded at every angle
            add(_budget_row(prob, g, oil, th, free_high_side_pressure(th, g)), -ca.inf, 0.0,
                f"oil budget, unloaded, theta = {math.degrees(th):.1f} deg: reservoir keeps its margin [cm3]")
        if "w" in design:
            add(ca.sum1(design["w"]), 1.0, 1.0, "sum w = 1")
        ys, ylb, yub, y0 = [], [], [], []
        thetas = prob.thetas
        obj = prob.objective
        scale_N = 10.0  # friction constraints in units of 10 N
        self.layout = {}
        holds = []  # (pressure expression) of every hold, for the motor and stress constraints
        budget = []  # (θ, pump pressure expression) of every hold, for the oil budget

        def friction(th, m, P, label):
            lo_, hi_ = friction_terms(th, m, P, g, w)
            add(lo_ / scale_N, 0.0, ca.inf, f"friction mu Fv - Fu >= 0 ({label})")
            add(hi_ / scale_N, 0.0, ca.inf, f"friction mu Fv + Fu >= 0 ({label})")

        if obj == "max-payload":
            s = ca.SX.sym("s")
            mk = ca.SX.sym("m", thetas.size)
            ys += [s, mk]
            ylb += [0.0] * (1 + thetas.size)
            yub += [1e3] * (1 + thetas.size)
            y0 += [max(prob.masses)] * (1 + thetas.size)
            for k, th in enumerate(thetas):
                friction(th, mk[k], prob.pressure, f"theta = {math.degrees(th):.1f} deg, payload")
                add(s - mk[k], -ca.inf, 0.0, "epigraph s <= m_k")
                budget.append((th, prob.pressure))
            holds.append(prob.pressure)
            f = -s
            self.layout["m"] = (self.n_design + 1, thetas.size)
            extra_masses = prob.masses
        else:
            extra_masses = ()
        if obj in ("min-pressure", "hold-current", "hold-power"):
            s = ca.SX.sym("s")
            Pk = ca.SX.sym("P", thetas.size * len(prob.masses))
            ys += [s, Pk]
            ylb += [0.0] * (1 + Pk.numel())
            yub += [prob.p_max / 1e6] * (1 + Pk.numel())
            y0 += [prob.p_max / 1e6 / 2] * (1 + Pk.numel())
            j = 0
            for th in thetas:
                for m in prob.masses:
                    Pj = Pk[j] * 1e6
                    friction(th, m, Pj, f"theta = {math.degrees(th):.1f} deg, m = {m:g} kg")
                    if obj == "min-pressure":
                        add(Pk[j] - s, -ca.inf, 0.0, "epigraph P_kj <= s")
                    elif obj == "hold-current":
                        add(hold_current(Pj, pu, oil, mo) - s, -ca.inf, 0.0, "epigraph i_kj <= s")
                    else:
                        tq = hold_torque(Pj, pu, oil, mo)
                        add(copper_power(tq, K_t0, R0, rating) - s, -ca.inf, 0.0, "epigraph power_kj <= s")
                    holds.append(Pj)
                    budget.append((th, Pj))
                    j += 1
            f = s
            self.layout["P"] = (self.n_design + 1, Pk.numel())
            if obj != "min-pressure":
                yub[0] = 1e3
        if obj == "grasp-area":
            m = prob.masses[0]
            Plo = ca.SX.sym("Plo", thetas.size)
            Phi = ca.SX.sym("Phi", thetas.size)
            ys += [Plo, Phi]
            ylb += [0.0] * (2 * thetas.size)
            yub += [prob.p_max / 1e6] * (2 * thetas.size)
            y0 += [prob.p_max / 1e6 * 0.3] * thetas.size + [prob.p_max / 1e6 * 0.7] * thetas.size
            for k, th in enumerate(thetas):
                friction(th, m, Plo[k] * 1e6, f"theta = {math.degrees(th):.1f} deg, low end")
                friction(th, m, Phi[k] * 1e6, f"theta = {math.degrees(th):.1f} deg, high end")
                add(Plo[k] - Phi[k], -ca.inf, 0.0, "P_lo <= P_hi")
                holds.append(Phi[k] * 1e6)
                budget.append((th, Phi[k] * 1e6))
            wq = ca.DM(prob.theta_weights())
            f = -ca.dot(wq, Phi - Plo)
            self.layout["Plo"] = (self.n_design, thetas.size)
            self.layout["Phi"] = (self.n_design + thetas.size, thetas.size)
        # graspability of the mass grid (max-payload): a pressure P_kj ≤ p_max that holds m_j at θ_k
        if extra_masses:
            Pg = ca.SX.sym("Pg", thetas.size * len(extra_masses))
            ys.append(Pg)
            ylb += [0.0] * Pg.numel()
            yub += [prob.p_max / 1e6] * Pg.numel()
            y0 += [prob.p_max / 1e6 / 2] * Pg.numel()
            j = 0
            for th in thetas:
                for m in extra_masses:
                    friction(th, m, Pg[j] * 1e6, f"theta = {math.degrees(th):.1f} deg, m = {m:g} kg graspable")
                    holds.append(Pg[j] * 1e6)
                    budget.append((th, Pg[j] * 1e6))
                    j += 1
        # motor limits at every hold: continuous current (as torque: the rating is K_t-independent) and
        # winding temperature
        tau_cont = rating.i_cont * K_t0
        for Ph in holds:
            tq = hold_torque(Ph, pu, oil, mo)
            add(tq / tau_cont, -ca.inf, 1.0, "motor hold current <= continuous rating")
            add((winding_temperature(tq, K_t0, R0, rating) - rating.T_max) / 100.0, -ca.inf, 0.0,
                "winding temperature <= T_max")
            for part in PARTS:   # the stresses at the hold's pressure
                add(prob.safety_factor * part_stress(part, Ph, g) / STRENGTH[part], -ca.inf, 1.0,
                    f"{part} stress x safety factor <= {MATERIAL[part]} strength")
        for th, Ph in budget:
            add(_budget_row(prob, g, oil, th, hold_high_side_pressure(th, Ph, g)), -ca.inf, 0.0,
                f"oil budget at a hold, theta = {math.degrees(th):.1f} deg: reservoir keeps its margin [cm3]")
        zy = ca.vertcat(*ys) if ys else ca.SX(0, 1)
        self.z = ca.vertcat(zd, zy)
        self.f = f
        self.g = ca.vertcat(*cons)
        self.lbz = np.array(lbz + ylb, dtype=float)
        self.ubz = np.array(ubz + yub, dtype=float)
        self.z0_design = np.array(z0, dtype=float)
        self.y0 = np.array(y0, dtype=float)
        self.lbg, self.ubg = np.array(lbg, dtype=float), np.array(ubg, dtype=float)
        self.con_names = names
        self.sign = -1.0 if obj in _MAXIMISE else 1.0
        #: the NLP's objective is in MPa (min-pressure) or MPa·deg (grasp-area); reported in SI (Pa, Pa·deg)
        self.obj_scale = 1e6 if obj in ("min-pressure", "grasp-area") else 1.0
        self.fg = ca.Function("design_fg", [self.z], [self.f, self.g])
        self._solvers = {}

    def solver(self, progress_stream=None, label="optimize"):
        key = id(progress_stream)
        if key not in self._solvers:
            opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": IPOPT_TOL,
                    "ipopt.constr_viol_tol": IPOPT_CONSTR_VIOL_TOL, "ipopt.max_iter": 500, "ipopt.sb": "yes",
                    "ipopt.mu_strategy": "adaptive"}
            cb = None
            if progress_stream is not None:
                cb = _Progress(self.z.numel(), self.g.numel(), label, progress_stream, self.sign)
                opts["iteration_callback"] = cb
            S = ca.nlpsol("design", "ipopt", {"x": self.z, "f": self.f, "g": self.g}, opts)
            self._solvers[key] = (S, cb)
        return self._solvers[key][0]

    def design_of(self, zd) -> dict:
        """The design (SI) of a decision vector's design part, with the other variables at baseline."""
        d = dict(self.base)
        for name, (i, n) in self.slots.items():
            if name == "w":
                d["w"] = tuple(float(x) for x in zd[i:i + n])
            else:
                d[name] = float(zd[i]) * self.base[name]
        return d

    def scaled(self, design: dict) -> np.ndarray:
        out = np.zeros(self.n_design)
        for name, (i, n) in self.slots.items():
            if name == "w":
                out[i:i + n] = design["w"]
            else:
                out[i] = design[name] / self.base[name]
        return out

    def warm_start(self, zd) -> np.ndarray:
        """Objective variables at a design start: the closed-form windows there (payloads at the window's
        upper end, pressures at its lower end, area ends at both ends), clipped to their bounds; the
        generic values where a window is empty. Starting an epigraph inside its windows keeps IPOPT away
        from degenerate points such as a window pinched to one pressure."""
        prob = self.prob
        y = self.y0.copy()
        if not hasattr(self, "_ev"):
            self._ev = DesignEvaluator(prob)
        (m_lo, m_hi), pw, _ = self._ev.windows(self.design_of(zd))
        off = self.n_design
        nth = prob.thetas.size
        lo_b, hi_b = self.lbz[off:], self.ubz[off:]

        def put(i, v):
            if np.isfinite(v):
                y[i] = min(max(v, lo_b[i]), hi_b[i])

        if prob.objective == "max-payload":
            for k in range(nth):
                put(1 + k, m_hi[k] * (1 - 1e-6))
            if np.all(np.isfinite(m_hi)):
                put(0, float(np.min(m_hi)) * (1 - 1e-6))
            j = 1 + nth
            for k in range(nth):
                for m in prob.masses:
                    put(j, pw[m][0][k] / 1e6)
                    j += 1
        elif prob.objective in ("min-pressure", "hold-current", "hold-power"):
            j = 1
            for k in range(nth):
                for m in prob.masses:
                    put(j, pw[m][0][k] / 1e6)
                    j += 1
        elif prob.objective == "grasp-area":
            lo, hi = pw[prob.masses[0]]
            top = min(prob.p_max, self._ev.motor_pressure_limit(self.design_of(zd))) * (1 - 1e-6)
            for k in range(nth):
                put(k, lo[k] / 1e6)
                put(nth + k, min(hi[k], top) / 1e6)
        return y

    def solve(self, zd0=None, progress_stream=None, label="optimize"):
        """Solve from a design start (scaled); returns (z, objective (sign-corrected SI), stats, lam_g)."""
        S = self.solver(progress_stream, label)
        zd0 = self.z0_design if zd0 is None else np.asarray(zd0, dtype=float)
        z0 = np.concatenate([zd0, self.warm_start(zd0)])
        sol = S(x0=z0, lbx=self.lbz, ubx=self.ubz, lbg=self.lbg, ubg=self.ubg)
        if progress_stream is not None:
            progress_stream.write("\n")
            progress_stream.flush()
        st = S.stats()
        z = np.asarray(sol["x"]).ravel()
        obj = self.sign * float(sol["f"]) * self.obj_scale
        return z, obj, st, np.asarray(sol["lam_g"]).ravel()


# ------------------------------------------------------------------------------------------------
# Closed-form evaluation of a design (independent of the NLP's epigraph formulation)
# ------------------------------------------------------------------------------------------------
class DesignEvaluator:
    """Objective and constraints of a design in closed form: the friction windows are intervals in m or P
    (each bound affine in it), solved exactly as in :class:`StaticModel`; no optimisation inside.

    Used to check IPOPT's optimum (dense grids, 1-D sweeps), for the derivative-free baseline and for the
    payload-vs-angle plots. Every call counts one model evaluation in :attr:`n_evals`.
    """

    def __init__(self, prob: DesignProblem, thetas=None):
        self.prob = prob
        self.thetas = prob.thetas if thetas is None else np.asarray(thetas, dtype=float)
        self.n_evals = 0
        base = prob.baseline()
        self.base = base
        names = [v for v in prob.vary if v != "w"]
        self.names = names
        sym = {n: ca.SX.sym(n) for n in names}
        design = {n: sym[n] for n in names}
        has_w = "w" in prob.vary
        n_s = prob.plant.gripper.n_s
        wsym = ca.SX.sym("w", n_s) if has_w else None
        if has_w:
            design["w"] = wsym
        g, pu, oil, mo = _namespace(prob, design)
        w = wsym if has_w else np.asarray(prob.plant.w)
        m, P = ca.SX.sym("m"), ca.SX.sym("P")
        outs = []
        for th in self.thetas:
            lo_, hi_ = friction_terms(th, m, P, g, w)
            for e in (lo_, hi_):
                # affine in m at fixed P and in P at fixed m: k(m, P) = c0 + cm m + cP P
                c0 = ca.substitute(ca.substitute(e, m, ca.SX(0)), P, ca.SX(0))
                cm = ca.substitute(ca.jacobian(e, m), P, ca.SX(0))
                cP = ca.substitute(ca.jacobian(e, P), m, ca.SX(0))
                outs += [c0, cm, cP]
        th_max = float(prob.theta_range[1])
        dp = ca.SX.sym("dp")
        # the same scaling as the NLP's rows (mm, cm³, 1) so that one tolerance means the same everywhere
        cons = ca.vertcat((g.a + g.b + prob.clearance - g.d) * 1e3,
                          1.0 + (g.d + g.a + g.b) * th_max / g.l0 - prob.stretch_max,
                          sm.reservoir_stretch(g.V0, g) - prob.stretch_max,
                          *[_budget_row(prob, g, oil, th, free_high_side_pressure(th, g)) for th in self.thetas])
        ins = [ca.vertcat(*[sym[n] for n in names]) if names else ca.SX(0, 1)]
        if has_w:
            ins.append(wsym)
        else:
            ins.append(ca.SX.sym("w_unused", 0))
        self._coef = ca.Function("coef", ins, [ca.vertcat(*outs), cons])
        K_t0, R0 = float(prob.plant.motor.K_t), float(prob.plant.motor.R)
        tq = hold_torque(dp, pu, oil, mo)
        self._hold = ca.Function("hold", ins + [dp], [tq, hold_current(dp, pu, oil, mo),
                                                      winding_temperature(tq, K_t0, R0, prob.rating),
                                                      copper_power(tq, K_t0, R0, prob.rating)])
        # at a hold (θ, Δp): the budget row [cm³] (≤ 0 ok) and each part's S σ / strength (≤ 1 ok)
        th_s = ca.SX.sym("th")
        rows = [_budget_row(prob, g, oil, th_s, hold_high_side_pressure(th_s, dp, g))]
        rows += [prob.safety_factor * part_stress(k, dp, g) / STRENGTH[k] for k in PARTS]
        self._hold_rows = ca.Function("hold_rows", ins + [th_s, dp], [ca.vertcat(*rows)])
        self._stress_limit = ca.Function("stress_limit", ins, [stress_pressure_limit(g, prob.safety_factor)])
        self._has_w = has_w

    def _args(self, design):
        x = np.array([design[n] for n in self.names], dtype=float)
        w = np.asarray(design["w"], dtype=float) if self._has_w else np.zeros(0)
        return x, w

    def windows(self, design):
        """Per angle: payload window at prob.pressure (m_lo, m_hi), and grasp windows in P per mass."""
        x, w = self._args(design)
        coef, cons = self._coef(x, w)
        c = np.asarray(coef).reshape(len(self.thetas), 2, 3)  # [θ, bound, (c0, cm, cP)]
        P = self.prob.pressure
        k0 = (c[:, :, 0] + c[:, :, 2] * P).T
        k1 = c[:, :, 1].T
        m_lo, m_hi = sm._interval(k0, k1, lo=0.0)
        pw = {}
        for m in self.prob.masses:
            k0 = (c[:, :, 0] + c[:, :, 1] * m).T
            k1 = c[:, :, 2].T
            pw[m] = sm._interval(k0, k1, lo=0.0)
        return (m_lo, m_hi), pw, np.asarray(cons).ravel()

    def hold(self, design, dp):
        x, w = self._args(design)
        return [float(v) for v in self._hold(x, w, float(dp))]

    def hold_rows(self, design, thetas, dps) -> np.ndarray:
        """At holds (θ_i [rad], Δp_i [Pa]): rows (budget [cm³] ≤ 0, cap, hinge, tube S σ/strength ≤ 1), 4 × n."""
        thetas, dps = np.atleast_1d(np.asarray(thetas, float)), np.atleast_1d(np.asarray(dps, float))
        if thetas.size == 0:
            return np.zeros((4, 0))
        x, w = self._args(design)
        n = thetas.size
        maps = self.__dict__.setdefault("_hold_maps", {})
        F = maps.get(n)
        if F is None:
            F = maps[n] = self._hold_rows.map(n)
        return np.asarray(F(np.repeat(x[:, None], n, axis=1), np.repeat(w[:, None], n, axis=1),
                            thetas[None, :], dps[None, :])).reshape(4, n)

    def stress_limit(self, design) -> float:
        """The design's stress-limited pressure [Pa] (every part × safety factor at its strength)."""
        x, w = self._args(design)
        return float(self._stress_limit(x, w))

    def budget_pressure_limit(self, design, theta) -> float:
        """The largest pump pressure [Pa] at which a hold at θ keeps the reservoir's margin (bisection; the
        compression rises with the pressure); 0 when even Δp = 0 does not."""
        return _largest_ok(lambda p: self.hold_rows(design, [theta], [p])[0, 0] <= 0.0)

    def motor_pressure_limit(self, design) -> float:
        """The largest pressure [Pa] the motor holds within its continuous rating and winding temperature
        (bisection: the hold torque rises monotonically with Δp)."""
        r = self.prob.rating
        tau_cont = r.i_cont * float(self.prob.plant.motor.K_t)

        def ok(p):
            tq, _, T, _ = self.hold(design, p)
            return tq <= tau_cont and T <= r.T_max

        return _largest_ok(ok)

    def evaluate(self, design) -> tuple[float, bool, dict]:
        """(objective [SI], feasible, details) of a design, in closed form."""
        self.n_evals += 1
        prob = self.prob
        (m_lo, m_hi), pw, cons = self.windows(design)
        rating = prob.rating
        tau_cont = rating.i_cont * float(prob.plant.motor.K_t)
        feas = bool(np.all(cons <= 1e-8))  # IPOPT's constr_viol_tol is 1e-9 on the same rows
        if "w" in prob.vary:
            feas &= abs(sum(design["w"]) - 1.0) < 1e-9 and all(W_LO <= x <= W_HI for x in design["w"])
        for name in prob.vary:
            if name != "w":
                lo, hi = prob.var_bounds(name)
                feas &= lo * (1 - 1e-8) <= design[name] <= hi * (1 + 1e-8)
        holds = []
        at = []     # (θ, Δp) of every hold: oil budget, stresses
        shown = at  # the holds reported (grasp-area: the upper ends of its windows)
        obj = prob.objective
        th = self.thetas
        if obj == "max-payload":
            # +inf: no upper end (the tip self-locks at that angle); NaN: nothing is held there
            val = float(np.min(m_hi)) if not np.any(np.isnan(m_hi)) else -np.inf
            holds.append(prob.pressure)
            at += [(t, prob.pressure) for t in th]
            masses = prob.masses
        else:
            masses = prob.masses if obj != "grasp-area" else prob.masses[:1]
        need = []
        for m in masses:
            lo, hi = pw[m]
            ok = np.isfinite(lo) & (lo <= prob.p_max * (1 + 1e-8))
            feas &= bool(np.all(ok))
            need.append(lo)
            if obj != "grasp-area":
                # every constraint rises with Δp: the window's lower end is the hold to check
                at += [(t, p) for t, p in zip(th, lo) if np.isfinite(p)]
                if obj == "max-payload":
                    holds += [p for p in lo if np.isfinite(p)]
        if obj in ("min-pressure", "hold-current", "hold-power"):
            Pneed = np.concatenate(need)
            holds += list(Pneed[np.isfinite(Pneed)])
            Pw = float(np.max(Pneed)) if np.all(np.isfinite(Pneed)) else np.inf
            if obj == "min-pressure":
                val = Pw
            else:
                h = [self.hold(design, p) for p in Pneed[np.isfinite(Pneed)]]
                val = max(x[1] for x in h) if obj == "hold-current" else max(x[3] for x in h)
                if not np.all(np.isfinite(Pneed)):
                    val = np.inf
        elif obj == "grasp-area":
            lo, hi = pw[prob.masses[0]]
            top = min(prob.p_max, self.motor_pressure_limit(design), self.stress_limit(design))
            top = np.array([min(top, self.budget_pressure_limit(design, t)) for t in th])
            width = np.where(np.isfinite(lo), np.clip(np.minimum(hi, top) - lo, 0.0, None), 0.0)
            val = float(np.dot(prob.theta_weights(), width))
            feas &= bool(np.all(width > 0))
            shown = [(t, float(min(h, tp))) for t, h, tp in zip(th, hi, top) if np.isfinite(h)]
        if holds:   # the hold torque and winding temperature rise with Δp: the largest hold decides
            tq, i, T, pw_ = self.hold(design, max(holds))
            feas &= tq <= tau_cont * (1 + 1e-8) and T <= rating.T_max + 1e-6
        if at:
            rows = self.hold_rows(design, [a for a, _ in at], [b for _, b in at])
            feas &= bool(np.all(rows[0] <= 1e-8) and np.all(rows[1:] <= 1.0 + 1e-8))
        return val, bool(feas), {"m_lo": m_lo, "m_hi": m_hi, "constraints": cons, "holds": shown}

    def penalised(self, design) -> float:
        """Objective to *minimise* with a penalty (derivative-free baseline): +1e6 when infeasible."""
        val, feas, _ = self.evaluate(design)
        v = -val if self.prob.objective in _MAXIMISE else val
        return v if feas and np.isfinite(v) else 1e6


# ------------------------------------------------------------------------------------------------
def optimize(prob: DesignProblem, *, multistart: int = 0, grid: int = 0, seed: int = 0,
             progress_stream=None) -> DesignResult:
    """Solve a design problem with IPOPT from the paper's design; optionally verify the optimum.

    Parameters
    ----------
    multistart : int
        Extra IPOPT solves from random designs within the bounds (seeded).
    grid : int
        Points per axis of a dense closed-form grid on every two-variable slice through the optimum.
    """
    t0 = time.perf_counter()
    nlp = DesignNLP(prob)
    ev = DesignEvaluator(prob)
    base = prob.baseline()
    b_val, b_feas, _ = ev.evaluate(base)
    z, obj, st, lam_g = nlp.solve(None, progress_stream, "optimize")
    status = st.get("return_status", "?")
    converged = bool(st.get("success", False))
    it = int(st.get("iter_count", -1))
    zd = z[:nlp.n_design]
    opt = nlp.design_of(zd)
    f_, gv = nlp.fg(z)
    gv = np.asarray(gv).ravel()
    viol = float(max(0.0, np.max(np.maximum(nlp.lbg - gv, gv - nlp.ubg)))) if gv.size else 0.0
    viol = max(viol, float(np.max(np.maximum(nlp.lbz - z, z - nlp.ubz), initial=0.0)))
    active = sorted({nlp.con_names[i] for i in range(gv.size)
                     if abs(lam_g[i]) > 1e-8 and (abs(gv[i] - nlp.ubg[i]) < 1e-6 or abs(gv[i] - nlp.lbg[i]) < 1e-6)})
    for name, (i, n) in nlp.slots.items():
        for k in range(n):
            if abs(zd[i + k] - nlp.lbz[i + k]) < 1e-7:
                active.append(f"{name} at lower bound")
            elif abs(zd[i + k] - nlp.ubz[i + k]) < 1e-7:
                active.append(f"{name} at upper bound")
    kkt = {"ipopt_iterations": it}
    if "iterations" in st and st["iterations"]:
        its = st["iterations"]
        kkt["inf_du"] = float(its["inf_du"][-1])
        kkt["inf_pr"] = float(its["inf_pr"][-1])
    n_evals = {k: int(st.get(f"n_call_{k}", 0)) for k in ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")}
    e_val, e_feas, _ = ev.evaluate(opt)
    worst = ("", 0.0)
    if gv.size:
        over = np.maximum(nlp.lbg - gv, gv - nlp.ubg)
        i_w = int(np.argmax(over))
        if over[i_w] > 0:
            worst = (nlp.con_names[i_w], float(over[i_w]))
    res = DesignResult(prob, base, b_val if b_feas else b_val, opt, obj, converged, status, viol, it, kkt,
                       n_evals, 0.0, baseline_feasible=b_feas, active=sorted(set(active)), worst=worst)
    res.limits = {"baseline": limits_report(prob, ev, base), "optimum": limits_report(prob, ev, opt)}
    res.pressure = prob.pressure if prob.objective == "max-payload" else \
        (res.limits["optimum"]["hold_pressure_mpa"] or float("nan")) * 1e6
    if res.failure() is not None and prob.objective != "max-payload":
        res.pressure = float("nan")     # no optimum, so no pressure of its holds
    # what "converged" means, beside it: IPOPT's own criterion and its tolerances
    res.kkt.update(ipopt_tol=IPOPT_TOL, constr_viol_tol=IPOPT_CONSTR_VIOL_TOL,
                   converged_means="IPOPT's return status Solve_Succeeded: scaled KKT error <= ipopt_tol and "
                                   "constraint violation <= constr_viol_tol")
    res.kkt["closed_form_objective"] = _obj_display(e_val, prob.objective)
    res.kkt["closed_form_feasible"] = e_feas
    rng = np.random.default_rng(seed)
    for k in range(multistart):
        start = np.array([rng.uniform(nlp.lbz[i], nlp.ubz[i]) for i in range(nlp.n_design)])
        if "w" in nlp.slots:
            i, n = nlp.slots["w"]
            start[i:i + n] = rng.dirichlet(np.ones(n))
        zk, ok_, stk, _ = nlp.solve(start, None)
        res.multistart.append({"start": k, "objective": _obj_display(ok_, prob.objective),
                               "converged": bool(stk.get("success", False)),
                               "better_than_optimum": bool(stk.get("success", False)) and _better(ok_, obj, prob, 1e-6)})
    if grid > 1:
        res.grid = grid_check(prob, ev, opt, obj, grid)
    res.wall = time.perf_counter() - t0
    return res


def limits_report(prob: DesignProblem, ev: "DesignEvaluator", design: dict) -> dict:
    """The design's limits at its holds: the largest hold pressure [MPa] and each part's stress there with
    strength, factor of safety and margin (:func:`stress_report`); the stress-limited pressure and the
    design's admissible pressure min(p_max, stress limit) [MPa]; the geometric factor of each part relative to
    the FEM's geometry (how far the stress model extrapolates); and the reservoir's oil left at the worst hold
    and unloaded at the top of the range [cm³]."""
    g = _namespace(prob, {k: v for k, v in design.items() if k != "w"})[0]
    _, _, det = ev.evaluate(design)
    ev.n_evals -= 1      # a report, not a model evaluation of a method
    holds = det["holds"]
    p_hold = max((p for _, p in holds), default=float("nan"))
    fem = SimpleNamespace(**FEM_GEOMETRY)
    lim = stress_pressure_limit(g, prob.safety_factor)
    out = {"hold_pressure_mpa": p_hold / 1e6 if np.isfinite(p_hold) else None,
           "stress_limited_pressure_mpa": lim / 1e6,
           "pressure_limit_mpa": min(lim, prob.p_max) / 1e6,
           "stress": stress_report(p_hold, g, prob.safety_factor) if np.isfinite(p_hold) else None,
           "stress_geometry_factor": {k: float(stress_shape(k, g) / stress_shape(k, fem)) for k in PARTS}}
    th_top = float(prob.theta_range[1])
    left = float(reservoir_left(th_top, free_high_side_pressure(th_top, g), g, _namespace(prob, {})[2],
                                prob.oil_level))
    out["reservoir_left_unloaded_cm3"] = left * 1e6
    if holds:
        rows = ev.hold_rows(design, [t for t, _ in holds], [p for _, p in holds])
        out["reservoir_left_at_holds_min_cm3"] = float(prob.reservoir_margin * 1e6 - np.max(rows[0]))
    return out


def plant_parameters(prob: DesignProblem, design: dict) -> PlantParams:
    """The plant's parameters with a design's values put in (``w`` and every varied variable)."""
    sets = {k: float(v) for k, v in design.items() if k != "w" and k in prob.vary}
    plant = prob.plant
    if "w" in prob.vary:
        plant = replace(plant, w=tuple(float(x) for x in design["w"]))
    return plant.with_overrides(sets) if sets else plant


#: the plant's rung for :func:`operating_check` (the scenes' default rung, membrane reservoir)
CHECK_RUNG = "standard"


def operating_check(prob: DesignProblem, design: dict, levels=("air", "constant-bulk"), payload: float | None = None,
                    thetas=None) -> dict:
    """The design in the dynamic model: :meth:`PlantModel.operating_point` at every angle of the objective's
    range, for each oil level, with the fingers unloaded (``object=none``) and, given ``payload`` [kg], holding it
    (``object=weight-contact``, ``object.m`` = payload). Each point reports ``ok`` (the plant's steady state was
    found: its own oil budget, Newton solve and limits passed), the reservoir's oil [cm³] and Δp [MPa], or the
    plant's error. ``all_ok``: every point ok."""
    from hydrogrip.dynamics.errors import HydrogripError
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    thetas = prob.thetas if thetas is None else np.asarray(thetas, dtype=float)
    base = plant_parameters(prob, design)
    out = {"rung": CHECK_RUNG, "points": []}
    cases = [("none", base)]
    if payload is not None and np.isfinite(payload) and payload > 0:
        cases.append(("weight-contact", base.with_overrides({"object.m": float(payload)})))
    for level in levels:
        for obj, params in cases:
            model = PlantModel(Fidelity.named(CHECK_RUNG, oil=level, object=obj), params)
            for th in thetas:
                pt = {"oil": level, "object": obj, "theta_deg": float(math.degrees(th))}
                try:
                    x, u = model.operating_point(float(th))
                    y = model.outputs_at(x, u)
                    pt.update(ok=True, reservoir_cm3=float(y["reservoir.volume"]) * 1e6, dp_mpa=float(y["dp"]) / 1e6)
                except HydrogripError as e:
                    pt.update(ok=False, error=str(e))
                out["points"].append(pt)
    out["all_ok"] = all(p["ok"] for p in out["points"])
    ok_pts = [p for p in out["points"] if p["ok"]]
    out["reservoir_min_cm3"] = min((p["reservoir_cm3"] for p in ok_pts), default=None)
    return out


#: the scene that re-checks a max-payload optimum dynamically (the grasp issue's)
DYNAMIC_SCENE = "payload-test"


def dynamic_check(prob: DesignProblem, design: dict, mass: float, dp: float, options=None) -> dict:
    """Run :data:`DYNAMIC_SCENE` on the design holding ``mass`` [kg] at the pump pressure ``dp`` [Pa]:
    ``{held, mass_kg, dp_mpa, scene}`` (``held`` from the scene's own ``held`` metric), or ``held: None`` with the
    reason when the scene is not registered, takes neither a mass nor a pressure, or fails."""
    from hydrogrip import scenes
    from hydrogrip.dynamics.errors import HydrogripError

    out = {"held": None, "mass_kg": float(mass), "dp_mpa": float(dp) / 1e6, "scene": DYNAMIC_SCENE}
    if DYNAMIC_SCENE not in scenes.REGISTRY:
        scenes.names()   # the scene modules register on first use
    if DYNAMIC_SCENE not in scenes.REGISTRY:
        return dict(out, reason=f"{DYNAMIC_SCENE} scene not available")
    sc = scenes.get(DYNAMIC_SCENE)
    takes = set(sc.defaults) | set(sc.arguments())
    args = {}
    for key in ("mass", "mass_kg", "m"):
        if key in takes:
            args[key] = float(mass)
            break
    for key in ("dp_target", "dp", "dp_mpa"):
        if key in takes:
            args[key] = float(dp) / 1e6 if key.endswith("_mpa") else float(dp)
            break
    if len(args) < 2:
        return dict(out, reason=f"scene '{DYNAMIC_SCENE}' takes no mass or pressure argument "
                                f"(it takes: {', '.join(sorted(takes)) or 'none'})")
    try:
        sr = scenes.run(sc, params=plant_parameters(prob, design), options=options, **args)
    except HydrogripError as e:
        return dict(out, reason=f"scene '{DYNAMIC_SCENE}' failed: {e}")
    m = sr.metrics or {}
    # held: at rest at the end of the hold where the scene says so (payload-test's verdict), else not dropped
    held = (m["verdict"] == "held") if "verdict" in m else m.get("held")
    if held is None:
        return dict(out, reason=f"scene '{DYNAMIC_SCENE}' reports no 'held' metric")
    return dict(out, held=bool(held), reason=None, verdict=m.get("verdict"),
                metrics={k: v for k, v in sr.metrics.items() if isinstance(v, (int, float, bool)) or v is None})


def _largest_ok(ok, lo: float = 0.0, hi: float = 20e6, n: int = 60) -> float:
    """The largest pressure [Pa] in [lo, hi] where the monotone test ``ok`` holds (bisection, ``n`` halvings):
    ``lo`` when it fails there too (0 at the default), ``hi`` when it holds there."""
    if not ok(lo):
        return lo
    if ok(hi):
        return hi
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def _better(a, b, prob, rtol):
    """a better than b by more than rtol (relative)."""
    tol = rtol * max(abs(b), 1e-12)
    return a > b + tol if prob.objective in _MAXIMISE else a < b - tol


def grid_check(prob, ev, opt, obj, n):
    """Dense n×n grids of the closed-form objective on every pair of varied scalar variables through the
    optimum (others fixed); reports the best feasible grid value and whether it beats IPOPT's optimum."""
    names = [v for v in prob.vary if v != "w"]
    out = []
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]] or [(a, None) for a in names]
    for a, b in pairs:
        best = None
        ga = np.linspace(*prob.var_bounds(a), n)
        gb = np.linspace(*prob.var_bounds(b), n) if b else [None]
        for va in ga:
            for vb in gb:
                d = dict(opt)
                d[a] = float(va)
                if b:
                    d[b] = float(vb)
                val, feas, _ = ev.evaluate(d)
                if feas and np.isfinite(val) and (best is None or _better(val, best, prob, 0.0)):
                    best = val
        out.append({"variables": [a] + ([b] if b else []), "points": int(n * (n if b else 1)),
                    "best_feasible": _obj_display(best, prob.objective) if best is not None else None,
                    "better_than_optimum": bool(best is not None and _better(best, obj, prob, 1e-6))})
    return out


# ------------------------------------------------------------------------------------------------
#: the pressures of the paper's payload figures [Pa] (2 MPa: the 20 kg test; 3 and 3.5 MPa: Fig. 8 and the uniform-w
#: figure), reported in every Pareto front
PAPER_PRESSURES = (2.0e6, 3.0e6, 3.5e6)


def pareto(prob: DesignProblem, pressures) -> list[dict]:
    """Payload against hold current and copper power for the plant's motor: ``max-payload`` solved at each pump
    pressure [Pa] of ``pressures`` under the same limits (the stresses at that pressure), beside the paper's
    design at that pressure. The hold current and power of a hold depend on the pressure (and the pump and motor),
    not on a, b, d: each pressure is one point of the front. Rows (display units): pressure, hold current [A],
    copper power [W], winding temperature [°C], the paper's design and the optimum [kg], the gain [kg], the
    optimum's design and IPOPT's status; a row whose solve failed has ``optimum_kg`` None."""
    if prob.objective != "max-payload":
        raise InputError("--pareto-mpa: the front is of the max-payload objective (use --objective max-payload)")
    rows = []
    for P in sorted(float(p) for p in pressures):
        sub = replace(prob, pressure=P)
        res = optimize(sub)
        ev = DesignEvaluator(sub)
        tq, i, T, pw = ev.hold(res.baseline_design, P)
        fail = res.failure()
        opt = None if fail else float(res.optimum_objective)
        base = float(res.baseline_objective) if res.baseline_feasible else None
        row = {"pressure_mpa": P / 1e6, "rating_current_a": sub.rating.i_cont, "hold_current_a": i, "hold_power_w": pw, "winding_temp_c": T,
               "motor_continuous": bool(tq <= sub.rating.i_cont * float(prob.plant.motor.K_t) * (1 + 1e-8)
                                        and T <= sub.rating.T_max),
               "paper_kg": base, "paper_feasible": bool(res.baseline_feasible), "optimum_kg": opt,
               "gain_kg": (opt - base) if (opt is not None and base is not None) else None,
               "design": design_display(res.optimum_design, sub.vary) if opt is not None else None,
               "active_constraints": res.active if opt is not None else None,
               "status": res.status}
        if not row["motor_continuous"]:
            # beyond the motor's continuous rating: the same front for a short hold (stresses, oil budget and
            # friction only), so the paper's pressures above the rating still get their numbers
            short = replace(sub, rating=replace(sub.rating, i_cont=1e3, T_max=1e9))
            r2 = optimize(short)
            f2 = r2.failure()
            row["short_hold"] = {"paper_kg": float(r2.baseline_objective) if r2.baseline_feasible else None,
                                 "optimum_kg": None if f2 else float(r2.optimum_objective),
                                 "design": None if f2 else design_display(r2.optimum_design, sub.vary),
                                 "status": r2.status}
        rows.append(row)
    return rows


def pareto_plot(rows: list[dict], path: str) -> str:
    """Payload [kg] against hold current [A] (top axis: pump pressure) for the paper's design and the optimum."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hydrogrip.dynamics.simulate import write_atomic

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    i = [r["hold_current_a"] for r in rows]
    for key, lab, sty in (("paper_kg", "paper's design", "s--"), ("optimum_kg", "optimum at each pressure", "o-")):
        ax.plot(i, [np.nan if r[key] is None else r[key] for r in rows], sty, label=lab)
        short = [(r["hold_current_a"], r["short_hold"][key]) for r in rows
                 if r.get("short_hold") and r["short_hold"][key] is not None]
        if short:
            ax.plot(*zip(*short), sty[0], mfc="none", color=ax.lines[-1].get_color(),
                    label=lab + ", beyond the motor's continuous rating")
    if rows and rows[0].get("rating_current_a"):
        ax.axvline(rows[0]["rating_current_a"], color="0.5", lw=0.8, ls=":", label="motor's continuous current")
    for r in rows:
        kg = r["optimum_kg"] if r["optimum_kg"] is not None else (r.get("short_hold") or {}).get("optimum_kg")
        if kg is not None and any(abs(r["pressure_mpa"] * 1e6 - p) < 1.0 for p in PAPER_PRESSURES):
            ax.annotate(f"{r['pressure_mpa']:g} MPa", (r["hold_current_a"], kg), fontsize=7,
                        textcoords="offset points", xytext=(-10, -12))
    ax.set_xlabel("hold current of the motor [A]")
    ax.set_ylabel("max payload over the angle range [kg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    fig.tight_layout()
    write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=90, bbox_inches="tight"), mode="wb")
    plt.close(fig)
    return path


# ------------------------------------------------------------------------------------------------
def plots(res: DesignResult, folder: str) -> list[str]:
    """Objective against each variable near the optimum, and payload against angle before and after."""
    import os

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hydrogrip.dynamics.simulate import write_atomic

    prob = res.problem
    os.makedirs(folder, exist_ok=True)
    written = []
    ev = DesignEvaluator(prob)
    names = [v for v in prob.vary if v != "w"]
    unit = OBJECTIVE_UNITS[prob.objective]
    if names:
        fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 2.8), squeeze=False)
        for ax, name in zip(axes[0], names):
            v = VARIABLES[name]
            lo, hi = prob.var_bounds(name)
            c = res.optimum_design[name]
            xs = np.linspace(max(lo, c * 0.8), min(hi, c * 1.2), 61)
            vals, feas = [], []
            for x in xs:
                d = dict(res.optimum_design)
                d[name] = float(x)
                val, f_, _ = ev.evaluate(d)
                vals.append(_obj_display(val, prob.objective) if np.isfinite(val) else np.nan)
                feas.append(f_)
            vals, feas = np.array(vals, dtype=float), np.array(feas)
            xd = units.from_si(xs, v.display)
            ax.plot(xd, np.where(feas, vals, np.nan), "-", label="feasible")
            ax.plot(xd, np.where(~feas, vals, np.nan), ":", color="0.6", label="infeasible")
            ax.axvline(units.from_si(c, v.display), color="k", lw=0.8)
            ax.set_xlabel(f"{name} [{v.display}]")
            ax.set_ylabel(f"{prob.objective} [{unit}]")
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        path = os.path.join(folder, "design_sweeps.png")
        write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=90), mode="wb")
        plt.close(fig)
        written.append(path)
    th = np.linspace(max(prob.theta_range[0] - math.radians(10), math.radians(1)), prob.theta_range[1] + math.radians(10), 61)
    ev2 = DesignEvaluator(prob, thetas=th)
    fig, ax = plt.subplots(figsize=(4.8, 3.2))
    for d, lab, sty in ((res.baseline_design, "paper's design", "--"), (res.optimum_design, "optimum", "-")):
        (_, m_hi), _, _ = ev2.windows(d)
        ax.plot(np.degrees(th), m_hi, sty, label=lab)
    ax.axvspan(*np.degrees(prob.theta_range), color="0.9", zorder=0, label="design range")
    ax.set_xlabel("θ [deg]")
    ax.set_ylabel(f"max payload at {prob.pressure / 1e6:g} MPa [kg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(folder, "design_payload.png")
    write_atomic(path, lambda f: fig.savefig(f, format="png", dpi=90), mode="wb")
    plt.close(fig)
    written.append(path)
    return written
