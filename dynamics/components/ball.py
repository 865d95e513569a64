"""The object as a body: a rigid ball held by the fingertip pads (object level ``body``).

The ball (mass ``object.m``, radius ``ball.r``) hangs between the n fingers; the finger bases sit on a
circle of radius ``ball.R_g`` around the gripper axis. In each finger's plane (x outward from the
gripper axis through the finger base, y downward, origin at the finger base) the ball's centre is
``C_j = (−R_g + x_c + X cos φ_j, y)`` with φ_j = 2π j / n the finger's azimuth. With ``ball.x_c = 0`` the
object is the sphere; with ``x_c > 0`` the circle is the rounded bottom rim (radius r) of a flat-bottomed
cylinder of radius x_c + r standing on the pads (payload-test's stack of dumbbell plates): the same contact law,
the circle off the axis. ``object.clearance`` reports how far the rest of the finger keeps from the object's
whole shape (:func:`shape_distance`), which the pad-only contact does not resist. States: the height ``y`` and
its rate (every level), the sideways displacement ``X`` along finger 1's radial direction and its rate
(``n-fingers`` and ``mirror`` only), and per contact the LuGre bristle deflection ``z`` and the accumulated slip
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

from .. import static_model as sm
from ..parameters import ParamSet, param
from .interfaces import smooth_abs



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
    mu_k: float = param(0.7, "1", 0.0, 5.0, "kinetic friction coefficient (static: gripper.mu_f)",
                        "paper: μ = 0.7 (static); no kinetic value is published, so it is kept equal (a lower one "
                        "is a --set away)", estimate=True)
    v_st: float = param(1e-3, "m/s", 1e-7, 10.0, "Stribeck velocity", "estimate", estimate=True, lo_open=True)
    z_s: float = param(1e-4, "m", 1e-9, 1e-2, "pre-sliding displacement μ_s/σ0 of the bristle law",
                       "numerics: regularisation of stiction (estimate 0.1 mm)", lo_open=True)
    sigma1: float = param(5.0, "s/m", 0.0, 1e4, "bristle damping per unit normal force", "estimate", estimate=True)
    tau_z: float = param(0.01, "s", 1e-6, 10.0, "relaxation time of the bristle deflection out of contact",
                         "numerics (no force acts while it relaxes)", lo_open=True)
    v_s: float = param(1e-6, "m/s", 1e-12, 1.0, "smoothing speed of |v| in the bristle law", "numerics: smoothing",
                       lo_open=True)
    x_c: float = param(0.0, "m", 0.0, 1.0, "horizontal distance of the contact circle's centre from the gripper axis "
                       "(0: a sphere of radius r; R_o − r: a flat-bottomed cylinder of radius R_o standing on the "
                       "pads, its bottom rim rounded with radius r, such as a stack of dumbbell plates)",
                       "geometry of the object (0: the paper's 240 mm sphere)")
    k_s: float = param(1e6, "N/m", 1.0, 1e10, "stiffness of the support under the ball (a table)",
                       "estimate: a rigid table under a rubber-skinned ball", estimate=True)
    delta0: float = param(1e-3, "m", 0.0, 0.05, "squeeze of the grasp: the pads' penetration into the ball on its "
                          "support when the fingers have closed on it, before the support is removed (fixes the "
                          "rest state's friction forces)", "estimate: a firm close (30 N per pad at k_n)",
                          estimate=True)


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


def presliding(ds, z_s):
    """Bristle deflection left by a monotonic relative displacement ``ds`` from z = 0 at a sticking speed
    (|v| ≪ v_st, so μ(v) = μ_s): the LuGre rate ż = v − |v| z / z_s integrated over the path,
    ``z = sign(ds) z_s (1 − exp(−|ds|/z_s))`` [m] (C¹; |z| < z_s, so the friction stays inside the cone)."""
    # both branches are evaluated: each exponent is clamped where its branch is not taken (no overflow)
    up = z_s * (1 - ca.exp(-ca.fmax(ds, -30 * z_s) / z_s))
    down = -z_s * (1 - ca.exp(ca.fmin(ds, 30 * z_s) / z_s))
    return ca.if_else(ds >= 0, up, down)


def touch_height(theta, w, q, cx, r_eff):
    """Height ``y`` of a ball centre at horizontal position ``cx`` whose distance from the pad at bend θ is
    ``r_eff`` (the ball touches the pad with penetration r − r_eff), the ball above the pad: on the pad face
    (offset r_eff along the face's inner normal) where the foot of the centre falls on the pad, else on the
    tip end B (or the last hinge A). Closed form (a line or a circle), no iteration."""
    ax, ay, bx, by, _, _ = pad_kinematics(theta, w, q)
    ex, ey = bx - ax, by - ay
    L = ca.sqrt(ex * ex + ey * ey)
    nux, nuy = -ey / L, ex / L                       # the face's inner normal (towards the gripper axis)
    y_face = ay + (r_eff - (cx - ax) * nux) / nuy
    s_face = ((cx - ax) * ex + (y_face - ay) * ey) / (L * L)
    def on_point(px, py):
        return py - ca.sqrt(ca.fmax(r_eff * r_eff - (cx - px) ** 2, 0.0))
    return ca.if_else(s_face > 1, on_point(bx, by), ca.if_else(s_face < 0, on_point(ax, ay), y_face))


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
    :func:`~hydrogrip.dynamics.static_model.tip_position` (B is its tip, at ``contact_fraction`` of the last link)."""
    ns = int(q.n_s)
    js = ca.SX.sym("joints", ns)
    phi = q.tilt_sign * q.theta0
    L0, L = q.base_link_fraction * q.l0, q.link_fraction * q.l0
    x, y = -L0 * ca.sin(phi), L0 * ca.cos(phi)
    for k in range(ns):
        phi = phi + js[k]
        if k == ns - 1:
            ax, ay = x, y
            L = L * q.contact_fraction   # the pad ends at the tip (the static model's contact point)
        x = x - L * ca.sin(phi)
        y = y + L * ca.cos(phi)
    A, B = ca.vertcat(ax, ay), ca.vertcat(x, y)
    JA, JB = ca.jacobian(A, js), ca.jacobian(B, js)
    angles = ca.vertcat(*[float(wi) * theta for wi in w])
    sub = lambda e: ca.substitute(e, js, angles)  # noqa: E731
    A, B, JA, JB = sub(A), sub(B), sub(JA), sub(JB)
    return A[0], A[1], B[0], B[1], JA, JB


def chain_points(theta, w, q):
    """Points of the finger short of the pad, at total bend θ (finger plane): the ends and midpoints of the base link
    and of every link before the last hinge A, as a list of ``(x, y)`` — where a link other than the pad would meet
    the object (the contact law acts on the pad alone)."""
    phi = q.tilt_sign * q.theta0
    L0, L = q.base_link_fraction * q.l0, q.link_fraction * q.l0
    x, y = -L0 * ca.sin(phi), L0 * ca.cos(phi)
    pts = [(x / 2, y / 2), (x, y)]
    for k in range(int(q.n_s) - 1):
        phi = phi + float(w[k]) * theta
        xm, ym = x - L / 2 * ca.sin(phi), y + L / 2 * ca.cos(phi)
        x, y = x - L * ca.sin(phi), y + L * ca.cos(phi)
        pts += [(xm, ym), (x, y)]
    return pts


def shape_distance(px, py, cx, cy, r, x_c):
    """Signed distance [m] of the point (px, py) from the object (finger plane; x outward, y downward), the
    object's contact circle centred at (cx, cy) with radius r. ``x_c = 0``: a sphere of radius r. ``x_c > 0``: a
    flat-bottomed cylinder of radius x_c + r about the gripper axis (at cx − x_c), reaching up without end, its
    bottom face at depth cy + r and its bottom rim rounded with radius r. Exact outside the object; inside, the
    depth to the nearest face."""
    dc = ca.sqrt((px - cx) ** 2 + (py - cy) ** 2) - r
    rho = px - (cx - x_c)                     # the point's distance from the gripper axis (in this plane)
    inner = ca.fmax(py - (cy + r), rho - (x_c + r))   # under the flat bottom, or outside the wall
    cyl = ca.if_else(rho <= x_c, inner, ca.if_else(py <= cy, rho - (x_c + r), dc))
    return ca.if_else(x_c > 0, cyl, dc)


def tip_face_clearance(bx, by, cx, cy, r, x_c):
    """Height [m] of a flat-bottomed object's bottom face above the pad's tip end B where B lies under it (``x_c >
    0`` and B within x_c of the axis; negative: the tip has risen into the face, which the rim contact does not
    see); 1 m otherwise (a sphere, or a tip outside the face)."""
    under = bx - (cx - x_c) < x_c
    return ca.if_else(ca.logic_and(x_c > 0, under), by - (cy + r), 1.0)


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


#: the ball's parameters and the gripper fields the body reads
BALL_FIELDS = ("r", "R_g", "x_c", "k_n", "eps_n", "c_hc", "mu_k", "v_st", "z_s", "sigma1", "tau_z", "v_s", "delta0", "k_s")
GRIPPER_FIELDS = ("n", "n_s", "g", "mu_f", "theta0", "l0", "base_link_fraction", "link_fraction", "contact_fraction",
                  "tilt_sign")


def build_body(c, w, m, F_d, F_h, tip, k: int):
    """The ``body`` level of the object component on its context ``c``: states, the pad contacts and the
    ball's equations; defines the port variables of ``tip`` (k entries, one per finger group)."""
    q = c.params("ball", *BALL_FIELDS)
    g = c.params("gripper", *GRIPPER_FIELDS)
    n = int(g.n)
    counts = [tip.count[j] for j in range(k)]       # fingers per group (n lumped, 1 each, or mirror pairs)
    y = c.state("object.y", "m", "height of the ball's centre below the finger bases (downward)", 0.1, nominal=0.1)
    vy = c.state("object.v", "m/s", "downward velocity of the ball", 0.0, nominal=0.1)
    sideways = k > 1
    if sideways:
        X = c.state("object.X", "m", "sideways displacement of the ball towards finger 1", 0.0, nominal=0.01)
        vX = c.state("object.vX", "m/s", "sideways velocity of the ball towards finger 1", 0.0, nominal=0.1)
    support = c.input("object.support", "1", "support under the ball (1 present, 0 removed)", 0.0, 0.0, 1.0)
    y_support = c.input("object.y_support", "m", "height of the ball's centre when resting on the support",
                        0.0, -10.0, 10.0)
    pre = ["contact."] if k == 1 else [f"contact{j + 1}." for j in range(k)]
    zs = [c.state(p + "z", "m", "bristle deflection of the pad friction (LuGre)", 0.0, nominal=1e-4) for p in pre]
    slips = [c.state(p + "slip", "m", "accumulated slip distance of the ball on the pad", 0.0, nominal=1e-3,
                     steady="held") for p in pre]
    wv = ca.DM(list(w))
    # the grasp's history, which fixes the friction forces at rest (a friction grasp is statically
    # indeterminate): the ball sat on its support at y_grasp, centred, the pads pressed into it by δ0 at the
    # present bend; the support was removed and the ball moved (X, y − y_grasp) relative to the pads, slowly
    # enough to stick, so each bristle holds the pre-sliding deflection of that displacement
    y_grasp = touch_height(tip.theta[0], w, g, -q.R_g + q.x_c, q.r - q.delta0)
    closure_text = ("friction grasp: the pads closed on the ball on its support with squeeze ball.delta0 at the "
                    "held bend, then the support was removed (each bristle: the pre-sliding deflection of the "
                    "ball's displacement since; on the support: none)")
    Fy_sum, FX_sum, rows = 0, 0, []
    Fx_tip, Fy_tip = [], []
    for j in range(k):
        phi = 2 * math.pi * j / n
        cx = -q.R_g + q.x_c + (X * math.cos(phi) if sideways else 0.0)
        vcx = vX * math.cos(phi) if sideways else 0.0
        theta, rate = tip.theta[j], tip.omega[j]
        geo = contact_geometry(theta, w, g, cx, y)
        vpx, vpy = ca.mtimes(geo["Jx"], wv) * rate, ca.mtimes(geo["Jy"], wv) * rate
        rvx, rvy = vcx - vpx, vy - vpy                      # ball relative to the pad point
        delta = q.r - geo["d"]
        delta_dot = -(rvx * geo["nx"] + rvy * geo["ny"])
        Fn = normal_force(delta, delta_dot, q.k_n, q.eps_n, q.c_hc)
        v = rvx * geo["tx"] + rvy * geo["ty"]               # slip velocity (+: towards the palm)
        Ft, zd = friction_force(Fn, v, zs[j], g.mu_f, q.mu_k, q.v_st, q.z_s, q.v_s, q.sigma1)
        fbx, fby = Fn * geo["nx"] + Ft * geo["tx"], Fn * geo["ny"] + Ft * geo["ty"]   # on the ball
        # out of contact the bristle relaxes on its own time scale (its LuGre rate, σ0|v|/μ, grows with the
        # speed of a ball falling away and would only add stiffness to a force that is zero)
        c.der(zs[j], ca.if_else(delta > 0, zd, -zs[j] / q.tau_z))
        ds = (X * math.cos(phi) * geo["tx"] if sideways else 0.0) + (y - y_grasp) * geo["ty"]
        c.rest_closure(zs[j], ca.if_else(delta > 0, zs[j] - (1 - support) * presliding(ds, q.z_s), zs[j]),
                       closure_text)
        c.der(slips[j], ca.if_else(delta > 0, smooth_abs(v, q.v_s), 0.0))
        Fy_sum = Fy_sum + counts[j] * fby
        if sideways:
            FX_sum = FX_sum + counts[j] * fbx * math.cos(phi)
        Fx_tip.append(-fbx + (F_h if (F_h is not None and j == 0) else 0.0))
        Fy_tip.append(-fby)
        # how far the rest of the finger stays from the object, and (a flat-bottomed object) the tip from its face
        clear = [shape_distance(px_, py_, cx, y, q.r, q.x_c) for px_, py_ in chain_points(theta, w, g)]
        # (the pad is pressed into the object's compliant skin by δ: the face beside it by the same depth)
        clear.append(tip_face_clearance(geo["bx"], geo["by"], cx, y, q.r, q.x_c) + ca.fmax(delta, 0.0))
        rows.append(dict(count=counts[j], Fn=Fn, Fu=-Ft, v=v, delta=delta, s=geo["s"], by=geo["by"],
                         clear=ca.mmin(ca.vertcat(*clear)),
                         power=(Fn - penalty_force(delta, q.k_n, q.eps_n)) * delta_dot, friction=-Ft * v,
                         pad=fbx * vpx + fby * vpy))
    c.define("tip", "F_x", Fx_tip)
    c.define("tip", "F_y", Fy_tip)
    c.define("tip", "s", [r["s"] for r in rows])
    c.define("tip", "F_n", [r["Fn"] for r in rows])
    c.define("tip", "F_t", [r["Fu"] for r in rows])

    # the support: the same normal law from below, on while object.support = 1
    Fs = support * normal_force(y - y_support, vy, q.k_s, q.eps_n, q.c_hc)
    mass = ca.fmax(m, 1e-3)  # a massless ball has no dynamics; 1 g keeps the equations regular
    c.der(y, vy)
    c.der(vy, (m * g.g + F_d + Fy_sum - Fs) / mass)
    if sideways:
        c.der(X, vX)
        # the support locates the ball sideways too (a cradle: without it a ball on its support and clear of the
        # pads would have no sideways rest), with the same stiffness and a critical damping
        FX_support = -support * (q.k_s * X + 2.0 * ca.sqrt(q.k_s * mass) * vX)
        c.der(vX, (FX_sum + FX_support) / mass)
        c.output("object.X_out", X, "m", "sideways displacement of the ball towards finger 1")
    c.output("object.height", y, "m", "height of the ball's centre below the finger bases")
    c.output("object.velocity", vy, "m/s", "downward velocity of the ball")
    c.output("object.support_force", Fs, "N", "upward force of the support on the ball")
    lowest_tip = ca.mmax(ca.vertcat(*[r["by"] for r in rows]))
    c.output("object.below_tips", y - lowest_tip, "m",
             "height of the ball's centre below the lowest tip end (> r: the ball has passed the fingers)")
    for r, p in zip(rows, pre):
        c.output(p + "F_n", r["Fn"], "N", "normal force between ball and pad")
        c.output(p + "F_t", r["Fu"], "N", "tangential force of the ball on the pad (+: towards the palm)")
        c.output(p + "slip_velocity", r["v"], "m/s", "ball velocity relative to the pad (+: towards the palm)")
        c.output(p + "penetration", r["delta"], "m", "penetration of ball and pad")
        c.output(p + "s", r["s"], "1", "contact point along the pad (0 last hinge, 1 tip end)")
        slide, palm = sm.friction_bounds(r["Fn"], r["Fu"], g.mu_f)
        c.output(p + "margin_slide", slide, "N",
                 "friction margin against sliding off the tips, μ_s F_n + F_t")
        c.output(p + "margin_palm", palm, "N",
                 "friction margin against being pushed towards the palm, μ_s F_n − F_t")
    c.output("object.clearance", ca.mmin(ca.vertcat(*[r["clear"] for r in rows])), "m",
             "smallest distance of the fingers from the object short of the pad contact (the links before the pad, and "
             "a flat-bottomed object's face above the tip); negative: a link passes into the object, which this "
             "model (contact on the pads alone) does not resist")
    c.output("object.contacts", sum(r["count"] * ca.if_else(r["delta"] > 0, 1.0, 0.0) for r in rows), "1",
             "number of pads touching the ball")
    # energy terms of the body (the whole grasp's balance, issue 24 item 8): the ball's kinetic energy and the pads'
    # penalty energy are stored; the Hunt–Crossley damping (F_n − f_e(δ)) δ̇ ≥ 0 and the friction work −F_t v
    # (the LuGre law's, including the bristles' small reversible share, ≤ μ_s F_n z_s per pad) are losses; gravity,
    # the push F_d and the support (an environment: its compression is not stored here, so removing it loses no
    # energy from the balance) do work on the ball. The fingers count the work their tips do on the ball as
    # "object" power (finger.py); that work now arrives in the ball, so the ball's "object" term takes it back
    # (−Σ f·v_pad) and adds what the ball gives the environment: the sum is the work on gravity, push and support.
    kinetic = 0.5 * mass * (vy * vy + (vX * vX if sideways else 0.0))
    elastic = sum(r["count"] * penalty_energy(r["delta"], q.k_n, q.eps_n) for r in rows)
    damping = sum(r["count"] * r["power"] for r in rows)
    friction = sum(r["count"] * r["friction"] for r in rows)
    pads = sum(r["count"] * r["pad"] for r in rows)
    P_grav, P_push = m * g.g * vy, F_d * vy
    P_support = -Fs * vy + (FX_support * vX if sideways else 0.0)
    c.power("stored", kinetic + elastic)
    c.power("loss", damping + friction)
    c.power("object", -pads - (P_grav + P_push + P_support))
    c.output("object.energy", kinetic + elastic, "J", "energy stored in the body: the ball's kinetic energy and the "
             "pads' penalty energy")
    c.output("object.damping_power", damping, "W", "power dissipated by the contacts' Hunt–Crossley damping")
    c.output("object.friction_power", friction, "W", "power taken by the pads' friction, −F_t v (dissipated, but for "
             "the bristles' reversible share)")
    c.output("object.gravity_power", P_grav, "W", "rate of work of gravity on the ball, m g v")
    c.output("object.push_power", P_push, "W", "rate of work of the push F_d on the ball")
    c.output("object.support_power", P_support, "W", "rate of work of the support on the ball")
    c.output("object.pad_power", pads, "W", "rate of work of the pads on the ball through their motion, Σ f·v_pad")
    # steady-state start: touching the pad tips from above (lumped geometry), lowered into contact by the
    # sag that carries the weight on n pads tilted by β (sin β = rise / r); or resting on the support
    _, _, bx, by, _, _ = pad_kinematics(tip.theta[0], w, g)
    h = q.R_g - q.x_c + bx
    rise = ca.sqrt(ca.fmax(q.r ** 2 - h * h, 1e-8))
    sin_b = rise / q.r
    sag = m * g.g / (g.n * q.k_n * sin_b) + q.eps_n
    on_pads = y_grasp + ca.fmin(sag, 0.5 * q.r)
    on_support = y_support + m * g.g / q.k_s + q.eps_n
    c.guess(y, ca.if_else(support > 0.5, ca.fmin(on_support, on_pads), on_pads),
            retry=(-2e-4, 2e-4, -5e-4, 5e-4, -1e-3, 1e-3, -2e-3, 2e-3, 4e-3, 8e-3))


__all__ = ["BallParams", "penalty_force", "penalty_energy", "normal_force", "friction_mu", "bristle_rate", "friction_force", "presliding", "touch_height", "closest_on_segment", "pad_kinematics", "chain_points", "shape_distance", "tip_face_clearance", "contact_geometry", "BALL_FIELDS", "GRIPPER_FIELDS", "build_body"]
