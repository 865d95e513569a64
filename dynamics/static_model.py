"""The paper's static model (Yamamoto et al. 2026, section 2), written once in CasADi symbolics.

Everything here is a function of a parameter namespace ``q`` (numbers or SX symbols, see
:mod:`hydrogrip.dynamics.symbolic`) so that the dynamic plant reuses the very same expressions.

Equations (paper numbering by label):

* finger volume ``Q = n a² π (l0 + d θ)`` (eq. (2))
* finger stretch ``λ_f = (l0 + (d + (a + r) sin φ) θ)/l0`` (eq. (8)), neo-Hookean strain energy with
  λ2 = 1, λ3 = 1/λ_f, ``ζ_f(θ) = ∫∫ (λ_f − λ_f⁻³) ∂λ_f/∂θ · l0 (a + r) dr dφ`` (eq. (10)); the integrand
  depends on r and φ only through y = (a + r) sin φ, so the double integral is one over the height y across
  the tube's annular cross-section, weighted by its chord, done by Gauss–Chebyshev (:func:`_finger_integral`);
* reservoir: ``V = V0 − a² π d n θ``, ``h = 3V/(2πR²)``, Ramanujan's half perimeter
  ``L(h) = π/2 (3(R + h) − √((R + 3h)(h + 3R)))``, ``λ_r = L/(2R)``, biaxial neo-Hookean energy
  ``W_r = μ_sr/2 (2λ_r² + λ_r⁻⁴ − 3) π R² t`` and ``ζ_r = 2(λ_r − λ_r⁻⁵) dλ_r/dθ π R² t`` (eq. (18)),
  with the derivative taken exactly by CasADi;
* the balance (eq. (25))
  ``P(θ, m, F_x) = [n μ_sf ζ_f + μ_sr ζ_r − (n F_x J_x + m g J_y) w] / (n a² π d)``;
* the friction condition (eq. (29)) ``−μ_f F_v ≤ F_u ≤ μ_f F_v`` with
  ``F_v = F_x cos α + F_y sin α``, ``F_u = F_x sin α − F_y cos α``, ``F_y = m g/n``, α the tip angle.

Geometry reading (the default; docs/paper_reproduction.md): a fixed base link of length l0/6 inclined by θ0 *inward* from the
downward vertical, then n_s = 5 hinged links of l0/6; link k lies at θ0 + Σ_{i≤k} θ_i from the downward
vertical, so the tip link lies at α = θ + θ0. Coordinates: x outward from the gripper axis, y downward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import casadi as ca
import numpy as np

from .parameters import ParamSet, ParameterError, _fmt_range, param, parse_value, read_parameter_file
from .symbolic import symbols

__all__ = ["GripperParams", "PAPER", "TABLE1", "PARAMETER_SETS", "WEIGHTS", "joint_weights", "resolve_params",
           "finger_area", "finger_volume", "zeta_f", "finger_strain_energy", "reservoir_volume",
           "reservoir_stretch", "reservoir_strain_energy", "membrane_pressure", "zeta_r", "free_bending_pressure",
           "link_lengths", "tip_position", "tip_kinematics", "tip_angle", "balance_pressure", "contact_forces",
           "friction_bounds", "friction_margin", "StaticModel"]


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GripperParams(ParamSet):
    """Table 1 of the paper plus the documented finger-geometry reading (SI units)."""

    n: int = param(4, "1", 1, 64, "number of fingers on one flow path", "paper Table 1", integer=True)
    n_s: int = param(5, "1", 1, 20, "number of hinge joints per finger", "paper Table 1", integer=True)
    theta0: float = param(math.radians(20.0), "rad", 0.0, math.radians(80.0),
                          "inclination of the finger's base link", "paper Table 1")
    l0: float = param(0.180, "m", 0.01, 1.0, "initial finger length", "paper Table 1")
    a: float = param(5e-3, "m", 0.5e-3, 50e-3, "inner radius of the rubber tube (used as a radius in the equations)",
                     "fabrication text: NBR tube φ18 mm, 4 mm wall ⇒ 5 mm (Table 1 prints 4 mm); docs/parameters.md §1")
    b: float = param(4e-3, "m", 0.2e-3, 50e-3, "wall thickness of the rubber tube",
                     "fabrication text: 4 mm thick (Table 1 prints 5 mm); docs/parameters.md §1")
    d: float = param(15e-3, "m", 0.0, 0.1, "distance between hinge plate and rubber tube", "paper Table 1")
    R: float = param(24e-3, "m", 1e-3, 0.5, "radius of the reservoir sheet", "paper Table 1")
    t: float = param(1e-3, "m", 0.05e-3, 20e-3, "thickness of the reservoir sheet", "paper Table 1")
    V0: float = param(17.8e-6, "m3", 0.0, 1e-3, "initial oil volume stored in the reservoir", "paper Table 1",
                    lo_open=True)
    mu_sf: float = param(1.15e6, "Pa", 1e4, 1e8, "initial shear modulus of the finger tube (neo-Hookean)",
                         "paper Table 1", lo_open=True)
    mu_sr: float = param(1.15e6, "Pa", 0.0, 1e8, "initial shear modulus of the reservoir sheet (neo-Hookean)",
                         "paper Table 1")
    mu_f: float = param(0.7, "1", 0.0, 5.0, "static friction coefficient at the fingertip", "paper Table 1")
    g: float = param(9.81, "m/s2", 0.0, 100.0, "gravitational acceleration", "standard (not printed in the paper)")
    base_link_fraction: float = param(1.0 / 6.0, "1", 0.0, 1.0,
                                      "length of the fixed base link as a fraction of l0",
                                      "assumed reading, docs/paper_reproduction.md (reproduces the reported payloads)")
    link_fraction: float = param(1.0 / 6.0, "1", 0.001, 1.0, "length of each hinged link as a fraction of l0",
                                 "assumed reading, docs/paper_reproduction.md")
    contact_fraction: float = param(1.0, "1", 0.0, 1.0,
                                    "where the contact sits along the last link (1 = at its end)",
                                    "assumed reading, docs/paper_reproduction.md")
    tilt_sign: int = param(1, "1", -1, 1, "+1: base link inclined inward (towards the object), -1: outward",
                           "assumed reading, docs/paper_reproduction.md", integer=True)
    tip_angle_sign: int = param(1, "1", -1, 1,
                                "friction angle α = θ + s·θ0 (+1: tip-link angle, the default reading; -1: literal θ − θ0)",
                                "assumed reading, docs/paper_reproduction.md", integer=True)
    n_quad: int = param(16, "1", 2, 256, "Gauss–Chebyshev points per disk of the ζ_f quadrature (the tube's annular "
                        "cross-section as the outer disk minus the inner one)", "numerics: within rounding (8e-16) of "
                        "the polar double integral on the paper's geometry over −5° … 150°, 1.2e-7 at the thickest "
                        "wall the ranges allow (b = 50 mm on a = 5 mm; 24 points give 4e-12 there); tested", integer=True)

    def __post_init__(self):
        super().__post_init__()
        for name in ("tilt_sign", "tip_angle_sign"):
            if getattr(self, name) not in (-1, 1):
                raise ParameterError(f"GripperParams.{name} = {getattr(self, name)} must be -1 or +1")
        if self.base_link_fraction + self.n_s * self.link_fraction > 1.0 + 1e-9:
            raise ParameterError(
                "GripperParams: base_link_fraction + n_s·link_fraction = "
                f"{self.base_link_fraction + self.n_s * self.link_fraction:.4g} exceeds 1 (links longer than l0)")


#: The default reading: a = 5 mm, b = 4 mm (fabrication text), base link + 5 links of l0/6, α = θ + θ0.
PAPER = GripperParams()
#: Table 1 exactly as printed (a = 4 mm, b = 5 mm).
TABLE1 = PAPER.replace(a=4e-3, b=5e-3)

PARAMETER_SETS: dict[str, GripperParams] = {"paper": PAPER, "table1": TABLE1}

#: Joint weight vectors w (Δθ_i = w_i Δθ, Σ w_i = 1).
WEIGHTS: dict[str, tuple[float, ...]] = {
    "fem": (-0.2, 0.0, 0.1, 0.3, 0.8),
    "uniform": (0.2, 0.2, 0.2, 0.2, 0.2),
}


def joint_weights(spec, n_s: int = 5) -> np.ndarray:
    """Resolve a joint-weight spec (``"fem"``, ``"uniform"``, or a sequence) to a validated vector."""
    if isinstance(spec, str):
        if spec == "uniform":
            return np.full(n_s, 1.0 / n_s)
        if spec not in WEIGHTS:
            try:
                spec = [float(s) for s in spec.split(",")]
            except ValueError:
                raise ParameterError(f"joint weights w: unknown name '{spec}' (known: fem, uniform, "
                                     "or comma-separated numbers summing to 1)") from None
        else:
            spec = WEIGHTS[spec]
    w = np.asarray(spec, dtype=float).ravel()
    if w.size != n_s:
        raise ParameterError(f"joint weights w: {w.size} values given, the finger has n_s = {n_s} joints")
    if not np.all(np.isfinite(w)):
        raise ParameterError("joint weights w: every value must be finite")
    if abs(w.sum() - 1.0) > 1e-9:
        raise ParameterError(f"joint weights w [1]: must sum to 1, got Σw = {w.sum():.6g}")
    return w


def resolve_params(spec) -> GripperParams:
    """A parameter set by name (``paper``, ``table1``), a :class:`GripperParams`, or a TOML/JSON file.

    A file may name a base set (``set = "table1"``) and override any field, with units
    (``a = "5 mm"``); fields can also sit in a ``[gripper]`` table.
    """
    if isinstance(spec, GripperParams):
        return spec
    from .parameters import canonical_set, is_parameter_file

    if isinstance(spec, str) and not is_parameter_file(spec):
        return PARAMETER_SETS[canonical_set(spec)]
    if not is_parameter_file(spec):
        raise ParameterError(f"parameter set {spec!r} must be a set name ({', '.join(PARAMETER_SETS)}), a "
                             ".toml/.json file or a GripperParams")
    from .plant import PlantParams  # the one file format: every group is checked, the gripper one is used

    base, _w, per_group = read_parameter_file(spec, PlantParams.group_classes())
    try:
        return PARAMETER_SETS[base].with_strings(per_group.get("gripper", {}))
    except ParameterError as e:
        raise ParameterError(f"{spec}: {e}") from None


# --------------------------------------------------------------------------------------------
# Equations (functions of θ and a parameter namespace q)
# --------------------------------------------------------------------------------------------
def finger_area(q):
    """a² π d: finger volume per radian of total bend, per finger [m³/rad]."""
    return q.a ** 2 * math.pi * q.d


def finger_volume(theta, q):
    """Oil volume of one finger, a² π (l0 + d θ) [m³] (eq. (2), per finger)."""
    return q.a ** 2 * math.pi * (q.l0 + q.d * theta)


def _quadrature(q):
    """Gauss–Chebyshev nodes of the second kind on [−1, 1], ``n_quad`` of them: ``t_k = cos(kπ/(n + 1))`` and
    weights ``π/(n + 1) sin²(kπ/(n + 1))``, exact for ``∫ f(t) √(1 − t²) dt`` with f a polynomial of degree
    up to 2n − 1."""
    n = int(q.n_quad)
    k = np.arange(1, n + 1)
    return np.cos(k * math.pi / (n + 1)), math.pi / (n + 1) * np.sin(k * math.pi / (n + 1)) ** 2


def _finger_integral(theta, q, integrand):
    """∫_0^{2π}∫_0^b integrand(λ, ∂λ/∂θ) l0 (a + r) dr dφ over the tube wall, with λ = 1 + (d + y) θ / l0.

    The integrand depends on (r, φ) only through the height y = (a + r) sin φ, and (a + r) dr dφ is the area
    element of the annulus a ≤ ρ ≤ R = a + b; so the integral is ``l0 ∫ G(y) c(y) dy`` with the annulus's chord
    ``c(y) = 2√(R² − y²) − 2√(a² − y²)`` (the second term for |y| < a only): the outer disk's integral minus the
    inner disk's, each ``2ρ² ∫_{−1}^{1} G(ρ t) √(1 − t²) dt`` — Gauss–Chebyshev of the second kind, whose weight
    is that chord exactly. G is analytic while λ > 0, so the rule converges geometrically: 2 × 16 nodes give
    ζ_f to rounding (≤ 2e-15) on the paper's geometry, where the product rule of Gauss–Legendre in r and the
    trapezoid in φ needed 8 × 24 nodes (104 after merging equal sin φ) for the same.

    The 2·n_quad nodes are one vector (CasADi when θ or a parameter is symbolic, numpy otherwise, with θ
    broadcast over the trailing axes).
    """
    t, w = _quadrature(q)
    R = q.a + q.b
    symbolic = any(isinstance(v, (ca.SX, ca.MX, ca.DM)) for v in (theta, q.a, q.b, q.d, q.l0))
    if symbolic:
        t, w = ca.DM(t), ca.DM(w)
        y = ca.vertcat(R * t, q.a * t)
        W = ca.vertcat(2.0 * R ** 2 * w, -2.0 * q.a ** 2 * w)
    else:
        theta = np.asarray(theta, dtype=float)
        shape = (-1,) + (1,) * theta.ndim
        y = np.concatenate([R * t, q.a * t]).reshape(shape)
        W = np.concatenate([2.0 * R ** 2 * w, -2.0 * q.a ** 2 * w]).reshape(shape)
    dl = (q.d + y) / q.l0
    lam = 1.0 + dl * theta
    vals = W * integrand(lam, dl)
    total = ca.sum1(vals) if symbolic else np.sum(vals, axis=0)
    return q.l0 * total


def zeta_f(theta, q):
    """ζ_f(θ) of eq. (10) [m³] (ΔW_f = μ_sf ζ_f Δθ)."""
    return _finger_integral(theta, q, lambda lam, dl: (lam - lam ** -3) * dl)


def finger_strain_energy(theta, q):
    """Neo-Hookean strain energy of one finger tube, W_f = ∫ μ_sf/2 (λ² + 1 + λ⁻² − 3) dV [J]."""
    return q.mu_sf / 2.0 * _finger_integral(theta, q, lambda lam, dl: lam ** 2 + lam ** -2 - 2.0)


def reservoir_volume(theta, q):
    """Oil left in the reservoir at total bend θ (incompressible), V0 − n a² π d θ [m³]."""
    return q.V0 - q.n * finger_area(q) * theta


def reservoir_stretch(V, q):
    """Membrane stretch λ_r(V) = L(h)/(2R) with h = 3V/(2πR²) and Ramanujan's L(h) [1]."""
    h = 3.0 * V / (2.0 * math.pi * q.R ** 2)
    L = math.pi / 2.0 * (3.0 * (q.R + h) - ca.sqrt((q.R + 3.0 * h) * (h + 3.0 * q.R)))
    return L / (2.0 * q.R)


def reservoir_strain_energy(V, q):
    """Biaxial neo-Hookean energy of the sheet, μ_sr/2 (2λ_r² + λ_r⁻⁴ − 3) π R² t [J]."""
    lam = reservoir_stretch(V, q)
    return q.mu_sr / 2.0 * (2.0 * lam ** 2 + lam ** -4 - 3.0) * math.pi * q.R ** 2 * q.t


def _derivative(fun, x, q):
    """Exact derivative d fun(x, q)/dx by CasADi, for SX or numeric x."""
    xs = ca.SX.sym("x")
    dexpr = ca.jacobian(fun(xs, q), xs)
    return ca.substitute(dexpr, xs, ca.SX(x) if not isinstance(x, ca.SX) else x)


def membrane_pressure(V, q):
    """Gauge pressure of the low side set by the membrane, p_m(V) = dW_r/dV [Pa].

    Positive when the sheet is stretched (it pushes oil into the pump's low side). With this model it rises
    monotonically with V (checked to 1000·V0; there is no balloon-like pressure peak), apart from a −0.32 kPa
    dip near V = 0.08 cm³ that comes from Ramanujan's λ_r(0) = 0.996.
    """
    return _derivative(reservoir_strain_energy, V, q)


def zeta_r(theta, q):
    """ζ_r(θ) of eq. (18) [m³] (ΔW_r = μ_sr ζ_r Δθ); negative while the sheet relaxes."""
    lam_of_theta = lambda th, qq: reservoir_stretch(reservoir_volume(th, qq), qq)  # noqa: E731
    lam = lam_of_theta(theta, q)
    dlam = _derivative(lam_of_theta, theta, q)
    return 2.0 * (lam - lam ** -5) * dlam * math.pi * q.R ** 2 * q.t


def free_bending_pressure(theta, q):
    """f(θ) = (n μ_sf ζ_f + μ_sr ζ_r)/(n a² π d) [Pa] (eq. (26))."""
    return (q.n * q.mu_sf * zeta_f(theta, q) + q.mu_sr * zeta_r(theta, q)) / (q.n * finger_area(q))


def link_lengths(q) -> list:
    """Base link then the n_s hinged links (the last one up to the contact point) [m]."""
    lengths = [q.base_link_fraction * q.l0] + [q.link_fraction * q.l0] * int(q.n_s)
    lengths[-1] = lengths[-1] * q.contact_fraction
    return lengths


def tip_position(joint_angles, q):
    """Fingertip (x outward, y downward) from the finger base for joint angles θ_1..θ_ns [m]."""
    phi = q.tilt_sign * q.theta0
    lengths = link_lengths(q)
    x = -lengths[0] * ca.sin(phi)
    y = lengths[0] * ca.cos(phi)
    for k in range(int(q.n_s)):
        phi = phi + joint_angles[k]
        x = x - lengths[k + 1] * ca.sin(phi)
        y = y + lengths[k + 1] * ca.cos(phi)
    return x, y


def tip_kinematics(theta, w, q):
    """Tip position and the Jacobians at joint angles θ_i = w_i θ.

    Returns ``(x, y, Jx, Jy)`` with ``Jx``, ``Jy`` row vectors ∂x/∂θ_i, ∂y/∂θ_i (eq. (20)); note
    ``Jx·w = dx/dθ``. ``w`` is a sequence of numbers or a CasADi column.
    """
    js = ca.SX.sym("joints", int(q.n_s))
    xs, ys = tip_position(js, q)
    Jx = ca.jacobian(xs, js)
    Jy = ca.jacobian(ys, js)
    if isinstance(w, (ca.SX, ca.MX)):  # symbolic joint weights (hydrogrip.design varies them)
        angles = w * theta
    else:
        angles = ca.vertcat(*[float(wi) * theta for wi in w])
    sub = lambda e: ca.substitute(e, js, angles)  # noqa: E731
    return sub(xs), sub(ys), sub(Jx), sub(Jy)


def tip_angle(theta, q):
    """Angle α of the contact (tip) link used in the friction condition [rad]."""
    return theta + q.tip_angle_sign * q.theta0


def balance_pressure(theta, m, Fx, w, q):
    """P(θ, m, F_x) of eq. (25) [Pa]: pump differential pressure p_high − p_low."""
    _, _, Jx, Jy = tip_kinematics(theta, w, q)
    wv = ca.DM(np.asarray(w, dtype=float))
    load = q.n * Fx * ca.mtimes(Jx, wv) + m * q.g * ca.mtimes(Jy, wv)
    return (q.n * q.mu_sf * zeta_f(theta, q) + q.mu_sr * zeta_r(theta, q) - load) / (q.n * finger_area(q))


def contact_forces(theta, Fx, Fy, q):
    """(F_v, F_u): normal and tangential tip force in the tip frame (eq. (29)) [N]."""
    al = tip_angle(theta, q)
    Fv = Fx * ca.cos(al) + Fy * ca.sin(al)
    Fu = Fx * ca.sin(al) - Fy * ca.cos(al)
    return Fv, Fu


def friction_bounds(F_n, F_t, mu):
    """The two friction bounds of a contact, ``(μ F_n + F_t, μ F_n − F_t)`` [N] (same unit as the forces).

    ``F_n`` is the normal (grasp) force, ``F_t`` the tangential force (+: towards the palm), ``mu`` the static
    friction coefficient [1]. The contact holds when both are ≥ 0: the first is the margin against sliding
    off the tips, the second against being pushed towards the palm. The one definition of the friction
    margin in the package (the static model, the fingers' outputs, the design problem and the interval
    coefficients below all call it); their minimum is μ F_n − |F_t|.
    """
    return mu * F_n + F_t, mu * F_n - F_t


def friction_margin(theta, Fx, Fy, q):
    """μ_f F_v − |F_u| [N]: ≥ 0 when the tip holds without slipping (the smaller of :func:`friction_bounds`)."""
    Fv, Fu = contact_forces(theta, Fx, Fy, q)
    return ca.fmin(*friction_bounds(Fv, Fu, q.mu_f))


# --------------------------------------------------------------------------------------------
# Numeric, vectorised evaluation
# --------------------------------------------------------------------------------------------
def _interval(k0, k1, lo=0.0):
    """The set {x ≥ lo : k0_j + k1_j x ≥ 0 for all j} as (low, high); NaN, NaN where empty.

    ``k0``, ``k1`` have shape (J, N). Exact (closed form), vectorised.
    """
    k0 = np.asarray(k0, dtype=float)
    k1 = np.asarray(k1, dtype=float)
    low = np.full(k0.shape[1:], float(lo))
    high = np.full(k0.shape[1:], np.inf)
    empty = np.zeros(k0.shape[1:], dtype=bool)
    scale = np.maximum(np.abs(k0), 1.0)
    for j in range(k0.shape[0]):
        a0, a1 = k0[j], k1[j]
        flat = np.abs(a1) <= 1e-14 * scale[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            root = -a0 / a1
        low = np.where(~flat & (a1 > 0), np.maximum(low, root), low)
        high = np.where(~flat & (a1 < 0), np.minimum(high, root), high)
        empty |= flat & (a0 < 0)
    empty |= low > high
    return np.where(empty, np.nan, low), np.where(empty, np.nan, high)


def _affine_parts(expr, s):
    """Split an SX expression that is affine in the scalar symbol ``s`` into (expr|_{s=0}, ∂expr/∂s).

    Raises ``ValueError`` if ``expr`` is not affine in ``s`` (the slope still depends on ``s``).
    """
    slope = ca.jacobian(expr, s)
    if ca.depends_on(slope, s):
        raise ValueError(f"expression is not affine in {s}")
    return ca.substitute(expr, s, ca.SX(0.0)), slope


class StaticModel:
    """The static model for one parameter set and joint-weight vector, as CasADi Functions.

    The parameters are an input of every Function (vector ``p``, names :attr:`param_names`), so the
    same Functions serve nominal evaluation and parameter spreads. Numeric methods take arrays,
    broadcast them, and evaluate whole grids in one vectorised CasADi call (no Python loop per point).

    Speed: every quantity that depends on θ alone (ζ_f, ζ_r, J_x·w, J_y·w, the tip angle) is the
    expensive part. The friction bounds μ_f F_v ± F_u ≥ 0 are affine in m at fixed (θ, P) and affine in
    P at fixed (θ, m), with coefficients that are themselves affine in the other variable, so
    :meth:`payload_window`, :meth:`max_payload`, :meth:`grasp_window` and :meth:`payload_map` evaluate
    the θ-only coefficient Functions once per *distinct* θ and finish with numpy broadcasting. The
    coefficients are split exactly (symbolic Jacobian of an affine expression), so the result equals the
    direct per-point evaluation to rounding.

    Parameters
    ----------
    params : GripperParams or str
        Parameter set (``"paper"``, ``"table1"``, a file, or an object).
    w : str or sequence
        Joint weights: ``"fem"``, ``"uniform"``, or n_s numbers summing to 1.
    """

    @classmethod
    def shared(cls, params, w) -> "StaticModel":
        """One instance per (parameter set, joint weights), built once and shared (it is not changed after
        construction): the CasADi graph work of building one is not repeated by callers that create many
        controllers or scenes (its cost: benchmarks/README.md, "Timing notes")."""
        params = resolve_params(params)
        return _shared_static_model(params, tuple(joint_weights(w, params.n_s)))

    def __init__(self, params="paper", w="fem"):
        self.params = resolve_params(params)
        self.w = joint_weights(w, self.params.n_s)
        sp = symbols(self.params)
        self._sym = sp
        self.param_names = sp.names
        self.p = np.array(sp.values)
        q = sp.ns
        th, m, Fx, P = (ca.SX.sym(s) for s in ("theta", "m", "Fx", "P"))
        pv = sp.vector
        A = q.n * finger_area(q)
        x, y, Jx, Jy = tip_kinematics(th, self.w, q)
        wv = ca.DM(self.w)
        jxw, jyw = ca.mtimes(Jx, wv), ca.mtimes(Jy, wv)
        elastic = q.n * q.mu_sf * zeta_f(th, q) + q.mu_sr * zeta_r(th, q)
        F = lambda name, ins, outs, inames, onames: ca.Function(name, ins + [pv], outs, inames + ["p"], onames)  # noqa: E731
        self.fn = {
            "f": F("f", [th], [elastic / A], ["theta"], ["P"]),
            "zeta_f": F("zeta_f", [th], [zeta_f(th, q)], ["theta"], ["zeta_f"]),
            "zeta_r": F("zeta_r", [th], [zeta_r(th, q)], ["theta"], ["zeta_r"]),
            "Q": F("Q", [th], [q.n * finger_volume(th, q)], ["theta"], ["Q"]),
            "W_f": F("W_f", [th], [finger_strain_energy(th, q)], ["theta"], ["W_f"]),
            # Jacobians as columns so that a vectorised call stacks one column per θ
            "tip": F("tip", [th], [x, y, Jx.T, Jy.T], ["theta"], ["x", "y", "Jx", "Jy"]),
            "balance": F("balance", [th, m, Fx], [balance_pressure(th, m, Fx, self.w, q)],
                         ["theta", "m", "Fx"], ["P"]),
            "Fx": F("Fx", [th, m, P], [(elastic - m * q.g * jyw - P * A) / (q.n * jxw)],
                    ["theta", "m", "P"], ["Fx"]),
            "margin": F("margin", [th, m, Fx], [friction_margin(th, Fx, m * q.g / q.n, q)],
                        ["theta", "m", "Fx"], ["margin"]),
            "Fv": F("Fv", [th, m, Fx], [contact_forces(th, Fx, m * q.g / q.n, q)[0]],
                    ["theta", "m", "Fx"], ["Fv"]),
        }
        # friction bounds μF_v ± F_u ≥ 0 are affine in m (at fixed P) and in P (at fixed m)
        Fx_m = (elastic - P * A) / (q.n * jxw), -q.g * jyw / (q.n * jxw)        # F_x = c0 + c1 m
        Fx_P = (elastic - m * q.g * jyw) / (q.n * jxw), -A / (q.n * jxw)        # F_x = c0 + c1 P
        pk0, pk1 = self._bound_coeffs(th, Fx_m, (0.0, q.g / q.n), q)
        wk0, wk1 = self._bound_coeffs(th, Fx_P, (m * q.g / q.n, 0.0), q)
        self.fn["payload_coeffs"] = F("payload_coeffs", [th, P], [pk0, pk1], ["theta", "P"], ["k0", "k1"])
        self.fn["window_coeffs"] = F("window_coeffs", [th, m], [wk0, wk1], ["theta", "m"], ["k0", "k1"])
        # θ-only parts: k0 = k0_0(θ) + k0_s(θ)·s with s = P (payload) or m (grasp window); k1 = k1(θ)
        self.fn["payload_theta"] = F("payload_theta", [th], [*_affine_parts(pk0, P), pk1],
                                     ["theta"], ["k0_0", "k0_P", "k1"])
        self.fn["window_theta"] = F("window_theta", [th], [*_affine_parts(wk0, m), wk1],
                                    ["theta"], ["k0_0", "k0_m", "k1"])

    @staticmethod
    def _bound_coeffs(th, Fx_affine, Fy_affine, q):
        """Coefficients (k0, k1) of the two friction bounds μ_f F_v ± F_u ≥ 0, affine in one variable."""
        al = tip_angle(th, q)
        fx0, fx1 = Fx_affine
        fy0, fy1 = Fy_affine
        fv0, fv1 = fx0 * ca.cos(al) + fy0 * ca.sin(al), fx1 * ca.cos(al) + fy1 * ca.sin(al)
        fu0, fu1 = fx0 * ca.sin(al) - fy0 * ca.cos(al), fx1 * ca.sin(al) - fy1 * ca.cos(al)
        return [ca.vertcat(*friction_bounds(fv0, fu0, q.mu_f)), ca.vertcat(*friction_bounds(fv1, fu1, q.mu_f))]

    # -- evaluation helpers -------------------------------------------------------------------
    def _call(self, name: str, *args, p=None):
        """Evaluate Function ``name`` over broadcast array arguments; returns arrays of that shape.

        Scalar inputs given as a 1×N row make CasADi evaluate the Function N times in one call; outputs
        with k rows come back with shape (k,) + the broadcast shape.
        """
        arrs = np.broadcast_arrays(*[np.asarray(a, dtype=float) for a in args])
        shape = arrs[0].shape
        n = max(int(np.prod(shape)), 1)
        if int(np.prod(shape)) == 0:
            raise ValueError(f"StaticModel.{name}: empty input")
        pv = self.p if p is None else np.asarray(p, dtype=float).reshape(-1, 1)
        outs = self.fn[name](*[a.reshape(1, n) for a in arrs], pv)
        outs = outs if isinstance(outs, tuple) else (outs,)
        res = []
        for o in outs:
            o = np.asarray(o)
            rows = o.shape[0]
            res.append(o.reshape(shape) if rows == 1 else o.reshape((rows,) + shape))
        return res[0] if len(res) == 1 else tuple(res)

    #: distinct θ from which a one-output θ-only Function is evaluated by compiled C (:meth:`_columns`): a
    #: prefiltered reference step asks f(θ_ref) at ~2000 distinct θ, 14 ms in CasADi's interpreter (1452
    #: instructions a point), most of the controller's set-up in the ``step`` scene
    COMPILED_FROM = 256

    def _columns(self, name: str):
        """Function ``name`` (θ, p) -> one row, as a gcc-compiled column map over θ (None without gcc or when it
        cannot be built); built once per static model and Function."""
        cache = self.__dict__.setdefault("_column_maps", {})
        if name not in cache:
            cache[name] = None
            f = self.fn[name]
            if f.n_in() == 2 and f.n_out() == 1 and f.size1_out(0) == 1 and f.size1_in(0) == 1:
                from . import compiled as cc

                if cc.have_gcc():
                    th, dummy, P = ca.SX.sym("theta"), ca.SX.sym("unused"), ca.SX.sym("p", f.size1_in(1))
                    g = ca.Function(f"static_{name}_columns", [th, dummy, P], [f(th, P)])
                    try:
                        cache[name] = cc.ColumnMap(g)
                    except (OSError, ValueError, RuntimeError):
                        cache[name] = None
        return cache[name]

    def _call_theta(self, name: str, theta):
        """Evaluate a θ-only Function once per distinct θ and scatter the results back to θ's shape (compiled C
        over many distinct θ, the same arithmetic as CasADi's evaluation)."""
        theta = np.asarray(theta, dtype=float)
        uniq, inverse = np.unique(theta.ravel(), return_inverse=True)
        cols = self._columns(name) if uniq.size >= self.COMPILED_FROM else None
        if cols is not None:
            y = cols(uniq[:, None], np.zeros((uniq.size, 1)), np.asarray(self.p, dtype=float).ravel())[:, 0]
            return y[inverse].reshape(theta.shape)
        outs = self._call(name, uniq)
        outs = outs if isinstance(outs, tuple) else (outs,)
        res = [o[..., inverse].reshape(o.shape[:-1] + theta.shape) for o in outs]
        return res[0] if len(res) == 1 else tuple(res)

    # -- public numeric API (SI) ----------------------------------------------------------------
    def f(self, theta):
        """No-load pressure f(θ) [Pa] (eq. (26))."""
        return self._call_theta("f", _chk("f", theta=theta))

    def zeta_f(self, theta):
        """ζ_f(θ) [m³]."""
        return self._call_theta("zeta_f", _chk("zeta_f", theta=theta))

    def zeta_r(self, theta):
        """ζ_r(θ) [m³]."""
        return self._call_theta("zeta_r", _chk("zeta_r", theta=theta))

    def finger_oil_volume(self, theta):
        """Q(θ) = n a² π (l0 + dθ), oil in all fingers [m³]."""
        return self._call_theta("Q", _chk("finger_oil_volume", theta=theta))

    def reservoir_oil_volume(self, theta):
        """V(θ) = V0 − n a² π d θ [m³]."""
        q = self.params
        return reservoir_volume(_chk("reservoir_oil_volume", theta=theta), self.params)

    def pressure(self, theta, m, Fx):
        """P(θ, m, F_x) [Pa] (eq. (25))."""
        return self._call("balance", *_chk("pressure", theta=theta, m=m, Fx=Fx))

    def contact_force(self, theta, m, P):
        """F_x that solves the balance equation at (θ, m, P) [N]."""
        return self._call("Fx", *_chk("contact_force", theta=theta, m=m, P=P))

    def friction_margin(self, theta, m, Fx):
        """μ_f F_v − |F_u| [N]."""
        return self._call("margin", *_chk("friction_margin", theta=theta, m=m, Fx=Fx))

    def normal_force(self, theta, m, Fx):
        """F_v, the grasp (normal) force at the tip [N]."""
        return self._call("Fv", *_chk("normal_force", theta=theta, m=m, Fx=Fx))

    def payload_window(self, P, theta):
        """The masses (m_low, m_high) [kg] held at pressure P [Pa] and angle θ [rad]; NaN where none.

        The window can be two-sided: too light an object at a given pressure breaks the upper friction
        bound (F_u > μ_f F_v). Exact (closed form): each bound μ_f F_v ± F_u ≥ 0 is affine in m.
        """
        P, theta = np.broadcast_arrays(*_chk("payload_window", P=P, theta=theta))
        k0_0, k0_P, k1 = self._call_theta("payload_theta", theta)
        return _interval(k0_0 + k0_P * P, k1, lo=0.0)

    def max_payload(self, P, theta):
        """Largest mass held without slip at (P [Pa], θ [rad]) [kg]; NaN where no mass is held."""
        return self.payload_window(*_chk("max_payload", P=P, theta=theta))[1]

    def payload_map(self, theta_grid, P_grid):
        """Payload window on the tensor grid θ × P: (m_low, m_high) [kg], each of shape (len θ, len P).

        Identical to ``payload_window(P_grid[None, :], theta_grid[:, None])``; the θ-only terms are
        evaluated once per θ of the grid.

        Parameters
        ----------
        theta_grid : array_like, shape (Nθ,)
            Bending angles [rad].
        P_grid : array_like, shape (NP,)
            Pump differential pressures [Pa].
        """
        th, P = (a.ravel() for a in _chk("payload_map", theta_grid=theta_grid, P_grid=P_grid))
        return self.payload_window(P[None, :], th[:, None])

    def grasp_window(self, m, theta):
        """Pressure interval (P_low, P_high) [Pa] in which mass m [kg] is held at θ [rad]; NaN if none.

        Exact (closed form): each friction bound is affine in P at fixed (θ, m); P ≥ 0.
        """
        m, theta = np.broadcast_arrays(*_chk("grasp_window", m=m, theta=theta))
        k0_0, k0_m, k1 = self._call_theta("window_theta", theta)
        return _interval(k0_0 + k0_m * m, k1, lo=0.0)

    def tip(self, theta):
        """Tip position and Jacobians at θ: (x, y, Jx, Jy) [m, m, m/rad, m/rad], Jx, Jy of shape (n_s, ...)."""
        return self._call_theta("tip", _chk("tip", theta=theta))

    @cached_property
    def dQ_dtheta(self) -> float:
        """n a² π d [m³/rad]."""
        q = self.params
        return q.n * finger_area(q)


#: the quantity (range, unit) of each argument name of the public methods (SI)
_ARG_QUANTITY = {"theta": "theta", "theta_grid": "theta", "P": "model_pressure", "P_grid": "model_pressure", "m": "mass",
                 "Fx": "contact_force"}


def _chk(method: str, **args):
    """Check the arguments of ``StaticModel.<method>`` against their quantities (SI): an InputError names
    the argument, its unit and valid range — and says so when the value looks like degrees or MPa."""
    from .quantities import QUANTITIES

    out = [QUANTITIES[_ARG_QUANTITY[k]].check_array(v, f"StaticModel.{method}: {k}") for k, v in args.items()]
    return out[0] if len(out) == 1 else out


@lru_cache(maxsize=16)
def _shared_static_model(params, w: tuple) -> StaticModel:
    return StaticModel(params, w)
