"""The object as a body: a rigid ball held by the fingertip pads (object level ``body``).

The ball (mass ``object.m``, radius ``ball.r``) hangs between the n fingers; the finger bases sit on a
circle of radius ``ball.R_g`` around the gripper axis. In each finger's plane (x outward from the
gripper axis through the finger base, y downward, origin at the finger base) the ball's centre is
``C_j = (−R_g + X cos φ_j, y)`` with φ_j = 2π j / n the finger's azimuth. States: the height ``y`` and
its rate (every level), the sideways displacement ``X`` along finger 1's radial direction and its rate
(``n-fingers`` only), and per contact the LuGre bristle deflection ``z`` and the accumulated slip
distance.

Geometry. The pad is the last link, the segment from the last hinge A to the tip end B. The contact
point is the point P of that segment closest to C (parameter s ∈ [0, 1] along A→B, clamped), so the
contact is on the pad face while the ball's centre projects onto it and on the tip edge B otherwise:
the distance ``d = |C − P|`` is a C¹ function of θ and of the ball's position, and the penetration
``δ = r − d`` makes a tip unable to pass through the ball at any angle. The unit normal on the ball is
``n = (C − P)/d``; the tangent ``t`` is n turned so that its component along B→A (towards the palm) is
positive.

Laws (functions below, each tested against an independent source):

* normal force, Hunt–Crossley with a C¹ penalty elastic part regularised on its own length ε_n:
  ``F_n = f_e(δ) · max(1 + c δ̇, 0)``, ``f_e = 0`` (δ ≤ 0), ``k δ²/(2ε_n)`` (0 < δ < ε_n),
  ``k (δ − ε_n/2)`` (δ ≥ ε_n). F_n(0) = 0 exactly; f_e → k max(δ, 0) as ε_n → 0.
* tangential force, LuGre with a load-proportional bristle (a regularised Coulomb law with
  stiction): ``ż = v − σ0 |v| z / μ(v)``, ``μ(v) = μ_k + (μ_s − μ_k) exp(−(v/v_st)²)``,
  ``F_t = −F_n (σ0 z + σ1 ż)`` on the ball along t, with v the ball's velocity relative to the pad
  point along t, σ0 = μ_s / z_s. At constant load below μ_s F_n the ball sticks (ż = 0 at v = 0 for
  any |z| < μ_s/σ0); beyond it the contact slides at the kinetic coefficient. z_s (the pre-sliding
  displacement) is the regularisation length of the friction law. Out of contact (δ ≤ 0) the bristle
  relaxes, ``ż = −z/τ_z``, and carries no force.

The ball does not spin (no rotation state: with symmetric contacts the friction moments about its
centre cancel; with a sideways push they do not, which is neglected). Out-of-plane components of the
sideways displacement at fingers 2 … n are neglected (second order in X).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from ..parameters import ParamSet, param
from .interfaces import smooth_abs

#: state-name suffixes of the body's path states: fixed at their start value in a steady-state solve
HELD_SUFFIXES = (".z", ".slip")


@dataclass(frozen=True)
class BallParams(ParamSet):
    """The ball and its contact with the pads (defaults: a 240 mm sphere, estimated contact)."""

    r: float = param(0.12, "m", 0.005, 1.0, "radius of the ball",
                     "paper: FEM with a 240 mm diameter sphere", lo_open=False)
    R_g: float = param(0.186, "m", 0.0, 2.0, "radius of the circle of finger bases around the gripper axis",
                       "estimate: the open fingers (θ = 0) clear a 240 mm ball by 4.4 mm", estimate=True)
    k_n: float = param(3e4, "N/m", 1.0, 1e9, "normal contact stiffness of pad and ball", "estimate (old object.k_c)",
                       estimate=True)
    eps_n: float = param(1e-5, "m", 1e-9, 1e-2, "smoothing length of the normal penalty (C¹ at δ = 0)",
                         "numerics: regularisation", lo_open=True)
    c_hc: float = param(5.0, "s/m", 0.0, 1e3, "Hunt–Crossley damping factor", "estimate: e ≈ 0.8 at 0.1 m/s",
                        estimate=True)
    mu_k: float = param(0.6, "1", 0.0, 5.0, "kinetic friction coefficient (static: gripper.mu_f)", "estimate",
                        estimate=True)
    v_st: float = param(1e-3, "m/s", 1e-7, 10.0, "Stribeck velocity", "estimate", estimate=True, lo_open=True)
    z_s: float = param(1e-4, "m", 1e-9, 1e-2, "pre-sliding displacement μ_s/σ0 of the bristle law",
                       "numerics: regularisation of stiction (estimate 0.1 mm)", lo_open=True)
    sigma1: float = param(5.0, "s/m", 0.0, 1e4, "bristle damping per unit normal force", "estimate", estimate=True)
    tau_z: float = param(0.01, "s", 1e-6, 10.0, "relaxation time of the bristle deflection out of contact",
                         "numerics (no force acts while it relaxes)", lo_open=True)
    v_s: float = param(1e-6, "m/s", 1e-12, 1.0, "smoothing speed of |v| in the bristle law", "numerics: smoothing",
                       lo_open=True)


# ------------------------------------------------------------------------------------------------
# Laws (CasADi expressions; also evaluate on floats)
# ------------------------------------------------------------------------------------------------
def penalty_force(delta, k, eps):
    """C¹ elastic penalty f_e(δ) [N]: 0, k δ²/(2ε), k(δ − ε/2) on δ ≤ 0, (0, ε), ≥ ε."""
    return ca.if_else(delta <= 0, 0.0, ca.if_else(delta < eps, k * delta * delta / (2 * eps), k * (delta - eps / 2)))


def penalty_energy(delta, k, eps):
    """∫_0^δ f_e [J]."""
    return ca.if_else(delta <= 0, 0.0, ca.if_else(delta < eps, k * delta ** 3 / (6 * eps),
                                                   k * (delta * delta / 2 - eps * delta / 2 + eps * eps / 6)))


def normal_force(delta, delta_dot, k, eps, c):
    """Hunt–Crossley normal force F_n = f_e(δ) max(1 + c δ̇, 0) [N] (δ̇ > 0: approaching)."""
    return penalty_force(delta, k, eps) * ca.fmax(1 + c * delta_dot, 0.0)


def friction_mu(v, mu_s, mu_k, v_st):
    """Stribeck curve μ(v) = μ_k + (μ_s − μ_k) exp(−(v/v_st)²)."""
    return mu_k + (mu_s - mu_k) * ca.exp(-(v / v_st) ** 2)


def bristle_rate(v, z, mu_s, mu_k, v_st, z_s, v_s):
    """LuGre ż = v − σ0 |v| z / μ(v) with σ0 = μ_s / z_s [m/s]."""
    sigma0 = mu_s / z_s
    return v - sigma0 * smooth_abs(v, v_s) * z / friction_mu(v, mu_s, mu_k, v_st)


def friction_force(Fn, v, z, mu_s, mu_k, v_st, z_s, v_s, sigma1):
    """Tangential force on the ball along t, F_t = −F_n (σ0 z + σ1 ż) [N], and ż."""
    zd = bristle_rate(v, z, mu_s, mu_k, v_st, z_s, v_s)
    return -Fn * (mu_s / z_s * z + sigma1 * zd), zd


def closest_on_segment(cx, cy, ax, ay, bx, by):
    """Point of segment A→B closest to C: ``(s, px, py, d)`` with s ∈ [0, 1] and d = |C − P| [m]."""
    ex, ey = bx - ax, by - ay
    s = ((cx - ax) * ex + (cy - ay) * ey) / (ex * ex + ey * ey)
    s = ca.fmin(ca.fmax(s, 0.0), 1.0)
    px, py = ax + s * ex, ay + s * ey
    d = ca.sqrt((cx - px) ** 2 + (cy - py) ** 2)
    return s, px, py, d


# ------------------------------------------------------------------------------------------------
# Pad kinematics
# ------------------------------------------------------------------------------------------------
def pad_kinematics(theta, w, q):
    """Last hinge A and tip end B of the pad at total bend θ, with their Jacobian rows ∂/∂θ_i:
    ``(ax, ay, bx, by, JA (2 × n_s), JB (2 × n_s))``. Same link chain as the static model's
    :func:`~hydrogrip.dynamics.static_model.tip_position` (with the pad's full length)."""
    ns = int(q.n_s)
    js = ca.SX.sym("joints", ns)
    phi = q.tilt_sign * q.theta0
    L0, L = q.base_link_fraction * q.l0, q.link_fraction * q.l0
    x, y = -L0 * ca.sin(phi), L0 * ca.cos(phi)
    for k in range(ns):
        phi = phi + js[k]
        if k == ns - 1:
            ax, ay = x, y
        x = x - L * ca.sin(phi)
        y = y + L * ca.cos(phi)
    A, B = ca.vertcat(ax, ay), ca.vertcat(x, y)
    JA, JB = ca.jacobian(A, js), ca.jacobian(B, js)
    angles = ca.vertcat(*[float(wi) * theta for wi in w])
    sub = lambda e: ca.substitute(e, js, angles)  # noqa: E731
    A, B, JA, JB = sub(A), sub(B), sub(JA), sub(JB)
    return A[0], A[1], B[0], B[1], JA, JB


def contact_geometry(theta, w, q, cx, cy):
    """Contact of the ball centred at (cx, cy) with the pad at θ (finger plane): returns a dict with
    s, P, d, the unit normal on the ball n, tangent t (towards the palm), and the Jacobian rows of the
    material point P (``Jx``, ``Jy``, 1 × n_s)."""
    ax, ay, bx, by, JA, JB = pad_kinematics(theta, w, q)
    s, px, py, d = closest_on_segment(cx, cy, ax, ay, bx, by)
    dsafe = ca.fmax(d, 1e-12)
    nx, ny = (cx - px) / dsafe, (cy - py) / dsafe
    # tangent: n turned by +90°, then oriented towards the palm (positive component along B→A)
    tx, ty = -ny, nx
    sgn = ca.if_else(tx * (ax - bx) + ty * (ay - by) >= 0, 1.0, -1.0)
    tx, ty = sgn * tx, sgn * ty
    J = (1 - s) * JA + s * JB
    return dict(s=s, px=px, py=py, d=d, nx=nx, ny=ny, tx=tx, ty=ty, Jx=J[0, :], Jy=J[1, :],
                ax=ax, ay=ay, bx=bx, by=by)


class Body:
    """Declares the ball's states on a builder, gives each finger its contact forces, then writes the
    ball's equations and outputs (:meth:`finish`)."""

    def __init__(self, b, bp: BallParams, q_obj, g, w, groups, sideways: bool):
        self.b, self.g, self.w, self.groups = b, g, w, groups
        self.q = b.params("ball", bp)
        self.q_obj = q_obj
        self.y = b.state("object.y", "m", "height of the ball's centre below the finger bases (downward)", 0.1,
                         nominal=0.1)
        self.vy = b.state("object.v", "m/s", "downward velocity of the ball", 0.0, nominal=0.1)
        if sideways:
            self.X = b.state("object.X", "m", "sideways displacement of the ball towards finger 1", 0.0, nominal=0.01)
            self.vX = b.state("object.vX", "m/s", "sideways velocity of the ball towards finger 1", 0.0,
                              nominal=0.1)
        else:
            self.X, self.vX = None, None
        n = int(g.n)
        self.support = b.input("object.support", "1", "support under the ball (1 present, 0 removed)", 0.0, 0.0, 1.0)
        self.y_support = b.input("object.y_support", "m", "height of the ball's centre when resting on the support",
                                 0.0, -10.0, 10.0)
        self.pre = [pre.replace("finger", "contact") for _, pre in groups]
        self.z = [b.state(p + "z", "m", "bristle deflection of the pad friction (LuGre)", 0.0, nominal=1e-4)
                  for p in self.pre]
        self.slip = [b.state(p + "slip", "m", "accumulated slip distance of the ball on the pad", 0.0, nominal=1e-3)
                     for p in self.pre]
        self.Fy_sum, self.FX_sum = 0, 0
        self.rows = []
        self.n = n

    def tip(self, k, theta, rate):
        """Forces of the ball on finger group k's pad point: ``(F_x, F_y, Jx, Jy)`` (x outward, y down)."""
        q, g, b = self.q, self.g, self.b
        count = self.groups[k][0]
        phi = 2 * math.pi * k / self.n if count == 1 else 0.0
        cx = -q.R_g + (self.X * math.cos(phi) if self.X is not None else 0.0)
        vcx = self.vX * math.cos(phi) if self.X is not None else 0.0
        geo = contact_geometry(theta, self.w, g, cx, self.y)
        wv = ca.DM(list(self.w))
        vpx, vpy = ca.mtimes(geo["Jx"], wv) * rate, ca.mtimes(geo["Jy"], wv) * rate
        rvx, rvy = vcx - vpx, self.vy - vpy                       # ball relative to the pad point
        delta = q.r - geo["d"]
        delta_dot = -(rvx * geo["nx"] + rvy * geo["ny"])
        Fn = normal_force(delta, delta_dot, q.k_n, q.eps_n, q.c_hc)
        v = rvx * geo["tx"] + rvy * geo["ty"]                      # slip velocity (+: towards the palm)
        z = self.z[k]
        Ft, zd = friction_force(Fn, v, z, g.mu_f, q.mu_k, q.v_st, q.z_s, q.v_s, q.sigma1)
        # force on the ball; the tip feels the opposite
        fbx, fby = Fn * geo["nx"] + Ft * geo["tx"], Fn * geo["ny"] + Ft * geo["ty"]
        # out of contact the bristle relaxes on its own time scale (its LuGre rate, σ0|v|/μ, grows with the
        # speed of a ball falling away and would only add stiffness to a force that is zero)
        b.der(z, ca.if_else(delta > 0, zd, -z / q.tau_z))
        b.der(self.slip[k], ca.if_else(delta > 0, smooth_abs(v, q.v_s), 0.0))
        self.Fy_sum = self.Fy_sum + count * fby
        if self.X is not None:
            self.FX_sum = self.FX_sum + count * fbx * math.cos(phi)
        Fu = -Ft                                                   # tangential force on the tip, towards the palm
        self.rows.append(dict(count=count, Fn=Fn, Ft=Ft, Fu=Fu, v=v, delta=delta, s=geo["s"],
                              by=geo["by"], margin_slide=g.mu_f * Fn + Fu, margin_palm=g.mu_f * Fn - Fu))
        return -fbx, -fby, geo["Jx"], geo["Jy"]

    def finish(self, F_d):
        """The ball's equations of motion and outputs."""
        b, q, g, m = self.b, self.q, self.g, self.q_obj.m
        # the support: the same penalty law from below, on while object.support = 1
        pen = self.y - self.y_support
        Fs = self.support * normal_force(pen, self.vy, q.k_n, q.eps_n, q.c_hc)
        mass = ca.fmax(m, 1e-3)  # a massless ball has no dynamics; 1 g keeps the equations regular
        b.der(self.y, self.vy)
        b.der(self.vy, (m * g.g + F_d + self.Fy_sum - Fs) / mass)
        if self.X is not None:
            b.der(self.X, self.vX)
            b.der(self.vX, self.FX_sum / mass)
            b.output("object.X_out", self.X, "m", "sideways displacement of the ball towards finger 1")
        b.output("object.height", self.y, "m", "height of the ball's centre below the finger bases")
        b.output("object.velocity", self.vy, "m/s", "downward velocity of the ball")
        b.output("object.support_force", Fs, "N", "upward force of the support on the ball")
        lowest_tip = ca.mmax(ca.vertcat(*[r["by"] for r in self.rows]))
        b.output("object.below_tips", self.y - lowest_tip, "m",
                 "height of the ball's centre below the lowest tip end (> r: the ball has passed the fingers)")
        for r, pre in zip(self.rows, self.pre):
            b.output(pre + "F_n", r["Fn"], "N", "normal force between ball and pad")
            b.output(pre + "F_t", r["Fu"], "N", "tangential force of the ball on the pad (+: towards the palm)")
            b.output(pre + "slip_velocity", r["v"], "m/s", "ball velocity relative to the pad (+: towards the palm)")
            b.output(pre + "penetration", r["delta"], "m", "penetration of ball and pad")
            b.output(pre + "s", r["s"], "1", "contact point along the pad (0 last hinge, 1 tip end)")
            b.output(pre + "margin_slide", r["margin_slide"], "N",
                     "friction margin against sliding off the tips, μ_s F_n + F_t")
            b.output(pre + "margin_palm", r["margin_palm"], "N",
                     "friction margin against being pushed towards the palm, μ_s F_n − F_t")
        in_contact = [ca.if_else(r["delta"] > 0, 1.0, 0.0) for r in self.rows]
        b.output("object.contacts", sum(r["count"] * c for r, c in zip(self.rows, in_contact)), "1",
                 "number of pads touching the ball")

    def margins(self):
        """Worst margins over the contacts (slide, palm) [N]."""
        sl = ca.mmin(ca.vertcat(*[r["margin_slide"] for r in self.rows]))
        pa = ca.mmin(ca.vertcat(*[r["margin_palm"] for r in self.rows]))
        return sl, pa

    def rest_guess(self, theta):
        """Newton start for the ball's height at bend θ [m]: touching the pad tips from above (lumped
        geometry) lowered into contact by the sag that carries the weight, or resting on the support when it is there and higher."""
        q, g = self.q, self.g
        _, _, bx, by, _, _ = pad_kinematics(theta, self.w, g)
        h = q.R_g + bx
        rise = ca.sqrt(ca.fmax(q.r ** 2 - h * h, 1e-8))
        # the penetration that carries the weight on n pads tilted by β (sin β = rise / r), reached by sinking
        # δ / sin β; at least 1.5 mm so that the Newton start is in contact
        sin_b = rise / q.r
        delta = self.q_obj.m * g.g / (g.n * q.k_n * sin_b) + q.eps_n
        on_pads = by - rise + ca.fmin(ca.fmax(delta / sin_b, 1.5e-3), 0.5 * q.r)
        # on the support: its height plus the penetration that carries the weight
        on_support = self.y_support + self.q_obj.m * g.g / q.k_n + q.eps_n
        return ca.if_else(self.support > 0.5, ca.fmin(on_support, on_pads), on_pads)
