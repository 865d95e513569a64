"""The friction grasp's closed forms against independent computations (issue 24).

* :func:`~hydrogrip.dynamics.components.ball.presliding` (the rest closure of a bristle) against scipy's
  integration of the LuGre bristle law along a monotonic path;
* :func:`~hydrogrip.dynamics.components.ball.touch_height` (where the ball's surface meets the pad) against a
  brute-force root of the distance from the ball's centre to the pad segment (scipy's brentq);
* :func:`~hydrogrip.object_report.sliding_split` against a path whose gross and pre-sliding parts are known.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from hydrogrip.dynamics.components import ball
from hydrogrip.dynamics.plant import PlantParams
from hydrogrip.object_report import sliding_split


@pytest.mark.parametrize("ds", [-3e-4, -5e-5, 2e-5, 1e-4, 6e-4])
def test_presliding_closure_equals_the_integrated_bristle_law(ds):
    """The closure z(Δs) equals the bristle law ż = v − σ0 |v| z / μ_s (σ0 = μ_s / z_s, sticking speed so μ = μ_s)
    integrated by scipy's solve_ivp along a monotonic path of length Δs at constant speed, from z = 0.

    Source: independent — scipy.integrate.solve_ivp of the LuGre law written out here
    """
    z_s = 1e-4
    v = 1e-5 * math.copysign(1.0, ds)        # 10 µm/s, far below the Stribeck speed
    T = abs(ds) / abs(v)
    sol = solve_ivp(lambda t, z: [v - abs(v) * z[0] / z_s], (0.0, T), [0.0], rtol=1e-11, atol=1e-16)
    z_ref = float(sol.y[0, -1])
    z = float(ca.evalf(ball.presliding(ds, z_s)))
    assert z == pytest.approx(z_ref, rel=1e-8, abs=1e-15)
    assert abs(z) < z_s                      # inside the cone: |F_t| = μ_s F_n |z| / z_s < μ_s F_n


@pytest.mark.parametrize("deg", [30.0, 45.0, 60.0, 75.0])
@pytest.mark.parametrize("squeeze", [0.0, 1e-3])
def test_touch_height_is_the_root_of_the_ball_to_pad_distance(deg, squeeze):
    """touch_height (closed form: a line offset or a circle about the tip end) equals the height y at which the
    distance from the ball's centre (−R_g, y) to the pad segment A–B is r − δ0, found by scipy's brentq on that
    distance computed here point by point (closest point of a segment), the ball above the pad.

    Source: independent — scipy.optimize.brentq on the segment distance written out here
    """
    P = PlantParams()
    g, q = P.gripper, P.ball
    th = math.radians(deg)
    ax, ay, bx, by, _, _ = (ball.pad_kinematics(th, P.w, g))
    ax, ay, bx, by = (float(ca.evalf(v)) for v in (ax, ay, bx, by))
    cx, r_eff = -q.R_g, q.r - squeeze

    def dist(y):
        ex, ey = bx - ax, by - ay
        s = min(max(((cx - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
        return math.hypot(cx - (ax + s * ex), y - (ay + s * ey))
    y_closed = float(ca.evalf(ball.touch_height(th, P.w, g, cx, r_eff)))
    # the ball above the pad: search upwards of the pad's highest point, where the distance falls to r_eff
    lo, hi = min(ay, by) - 2 * q.r, max(ay, by)
    ys = np.linspace(lo, hi, 4001)
    d = np.array([dist(y) - r_eff for y in ys])
    k = int(np.flatnonzero(np.diff(np.sign(d)) != 0)[-1])   # the crossing nearest the pad from above
    y_ref = brentq(lambda y: dist(y) - r_eff, ys[k], ys[k + 1], xtol=1e-14)
    assert y_closed == pytest.approx(y_ref, abs=1e-9)


def test_sliding_split_of_a_known_path():
    """A contact first stores 80 µm in its bristle while the ball moves 80 µm (pre-sliding), then slides 5 mm with
    the bristle saturated (gross sliding): the split gives 5.08 mm of path, 5.00 mm gross, 0.08 mm pre-sliding.

    Check: consistency — the split against the path it was built from (Δpath = Δz while sticking, Δz = 0 while
    sliding)
    """
    n1, n2 = 80, 500
    z = np.concatenate([np.linspace(0.0, 80e-6, n1 + 1), np.full(n2, 80e-6)])
    slip = np.concatenate([np.linspace(0.0, 80e-6, n1 + 1), 80e-6 + np.linspace(1e-5, 5e-3, n2)])
    path, gross = sliding_split(slip, z)
    stored = z[n1] - z[0]                                  # what the bristle took while sticking
    total = slip[-1] - slip[0]
    assert path == pytest.approx(total, rel=1e-12)
    assert gross == pytest.approx(total - stored, rel=1e-9)
    assert path - gross == pytest.approx(stored, rel=1e-6)


def _f(e):
    return float(ca.evalf(e))


def test_penalty_force_is_c1_and_tends_to_the_linear_spring():
    """The C¹ penalty f_e(δ): 0 at δ ≤ 0; at δ = ε_n both pieces equal k ε_n / 2 with slope k on both sides; beyond,
    f_e = k (δ − ε_n/2), so f_e − k δ = −k ε_n / 2 → 0 as ε_n → 0 (the hard spring k max(δ, 0)).

    Source: analytic — the piecewise formula's values and one-sided slopes written out
    """
    k, eps = 3e4, 1e-5
    assert _f(ball.penalty_force(-1e-6, k, eps)) == 0.0
    h = 1e-12
    left = (_f(ball.penalty_force(eps - h, k, eps)) - _f(ball.penalty_force(eps - 2 * h, k, eps))) / h
    right = (_f(ball.penalty_force(eps + 2 * h, k, eps)) - _f(ball.penalty_force(eps + h, k, eps))) / h
    assert _f(ball.penalty_force(eps, k, eps)) == pytest.approx(k * eps / 2, rel=1e-12)
    assert left == pytest.approx(k, rel=1e-3) and right == pytest.approx(k, rel=1e-3)
    for e in (1e-5, 1e-6, 1e-7):
        assert _f(ball.penalty_force(1e-3, k, e)) - k * 1e-3 == pytest.approx(-k * e / 2, rel=1e-9)


def test_penalty_energy_is_the_integral_of_the_force():
    """∫_0^δ f_e = the declared energy at δ inside and beyond the smoothing length (scipy's quad of the force).

    Source: independent — scipy.integrate.quad of penalty_force
    """
    from scipy.integrate import quad

    k, eps = 3e4, 1e-5
    for d in (4e-6, 1e-5, 3e-4):
        ref, _ = quad(lambda x: _f(ball.penalty_force(x, k, eps)), 0.0, d, points=[eps] if d > eps else None,
                      epsabs=1e-18, epsrel=1e-12)
        assert _f(ball.penalty_energy(d, k, eps)) == pytest.approx(ref, rel=1e-9)


def test_stribeck_curve_limits():
    """μ(v) = μ_k + (μ_s − μ_k) exp(−(v/v_st)²): μ_s at rest, μ_k far beyond v_st, the value at v = v_st written out.

    Source: analytic — the Stribeck formula at its limits
    """
    mu_s, mu_k, v_st = 0.7, 0.5, 1e-3
    assert _f(ball.friction_mu(0.0, mu_s, mu_k, v_st)) == pytest.approx(mu_s, rel=1e-15)
    assert _f(ball.friction_mu(50 * v_st, mu_s, mu_k, v_st)) == pytest.approx(mu_k, rel=1e-12)
    assert _f(ball.friction_mu(v_st, mu_s, mu_k, v_st)) == pytest.approx(mu_k + (mu_s - mu_k) * math.exp(-1.0),
                                                                         rel=1e-14)


def test_bristle_at_steady_sliding():
    """At a constant sliding speed the bristle settles where ż = 0: z = sign(v) z_s μ(v)/μ_s (LuGre's steady
    state), so the friction σ0 z = μ(v) — the kinetic coefficient at speed; the rate there is zero to rounding.

    Source: analytic — the LuGre steady state z_ss = sign(v) μ(v) / σ0 with σ0 = μ_s / z_s
    """
    mu_s, mu_k, v_st, z_s, v_s = 0.7, 0.5, 1e-3, 1e-4, 1e-9
    for v in (-0.02, 2e-4, 0.05):
        mu = mu_k + (mu_s - mu_k) * math.exp(-(v / v_st) ** 2)
        vabs = math.sqrt(v * v + v_s * v_s) - v_s
        z_ss = v / (mu_s / z_s * vabs / mu)               # ż = 0 with the smoothed |v|
        assert abs(_f(ball.bristle_rate(v, z_ss, mu_s, mu_k, v_st, z_s, v_s))) <= 1e-12 * abs(v)
        # σ0 z = μ(v) |v| / |v|_s: the smoothing of |v| (v_s) shifts it by v_s / |v| relative
        assert z_ss * mu_s / z_s == pytest.approx(math.copysign(mu, v), rel=2 * v_s / abs(v) + 1e-12)


def test_hunt_crossley_factor():
    """F_n = f_e(δ) max(1 + c δ̇, 0): approaching raises it by 1 + c δ̇, separating lowers it, and fast separation
    gives exactly 0 (no pull).

    Source: analytic — the Hunt–Crossley factor written out
    """
    k, eps, c, d = 3e4, 1e-5, 5.0, 2e-4
    fe = k * (d - eps / 2)
    for dd in (0.1, -0.1, -0.5):
        assert _f(ball.normal_force(d, dd, k, eps, c)) == pytest.approx(fe * max(1 + c * dd, 0.0), rel=1e-12)


def test_closest_point_on_the_pad_against_sampling():
    """The closest point of a segment to a point (clamped projection) against a brute-force search over 20,001
    points of the segment: the same distance within the sampling's resolution, and the fraction s in [0, 1].

    Source: independent — brute-force distances computed here with numpy.hypot
    """
    rng = np.random.default_rng(7)
    for _ in range(20):
        ax, ay, bx, by, cx, cy = rng.uniform(-0.2, 0.2, 6)
        s, px, py, d = (_f(v) for v in ball.closest_on_segment(cx, cy, ax, ay, bx, by))
        t = np.linspace(0.0, 1.0, 20001)
        dd = np.hypot(cx - (ax + t * (bx - ax)), cy - (ay + t * (by - ay)))
        assert 0.0 <= s <= 1.0
        # the sampled minimum overestimates by at most h²/(8 d) (h the sampling step; a parabola about the foot)
        h = math.hypot(bx - ax, by - ay) / 20000
        assert d <= float(dd.min()) + 1e-15
        assert float(dd.min()) - d <= h * h / (8 * d) + h * 1e-9 + 1e-15


def test_contact_frame_is_orthonormal_and_the_tangent_points_to_the_palm():
    """contact_geometry's normal n and tangent t are unit vectors with n·t = 0, and t has a positive component
    along B → A (towards the palm), at several bends and ball heights.

    Source: analytic — orthonormality and orientation of the contact frame, written out
    """
    P = PlantParams()
    for deg, y in ((40.0, 0.12), (60.0, 0.115), (75.0, 0.13)):
        g = ball.contact_geometry(math.radians(deg), P.w, P.gripper, -P.ball.R_g, y)
        nx, ny, tx, ty = (_f(g[k]) for k in ("nx", "ny", "tx", "ty"))
        ax, ay, bx, by = (_f(g[k]) for k in ("ax", "ay", "bx", "by"))
        assert math.hypot(nx, ny) == pytest.approx(1.0, abs=1e-12)
        assert math.hypot(tx, ty) == pytest.approx(1.0, abs=1e-12)
        assert abs(nx * tx + ny * ty) < 1e-12
        assert tx * (ax - bx) + ty * (ay - by) > 0


@pytest.mark.parametrize("ds", [1e-7, -1e-7, 2e-6])
def test_presliding_is_elastic_for_small_displacements(ds):
    """For |Δs| ≪ z_s the bristle follows the displacement: z = Δs − sign(Δs) Δs²/(2 z_s) + O(Δs³/z_s²) (the
    Taylor series of z_s (1 − e^{−|Δs|/z_s})), so the friction is a spring of stiffness σ0 F_n.

    Source: analytic — the Taylor series of the pre-sliding integral
    """
    z_s = 1e-4
    taylor = ds - math.copysign(ds * ds / (2 * z_s), ds)
    assert float(ca.evalf(ball.presliding(ds, z_s))) == pytest.approx(taylor, abs=abs(ds) ** 3 / z_s ** 2)


def test_friction_at_rest_is_the_bristle_spring():
    """At zero slip speed the bristle does not move (ż = 0 for any z) and the friction on the ball is the bristle's
    spring alone, F_t = −F_n μ_s z / z_s: at z = ±z_s/2 half the Coulomb bound μ_s F_n, opposing the deflection.

    Source: analytic — the LuGre law at v = 0 written out (σ0 = μ_s / z_s)
    """
    mu_s, mu_k, v_st, z_s, v_s, sig1, Fn = 0.7, 0.7, 1e-3, 1e-4, 1e-6, 5.0, 40.0
    for z in (z_s / 2, -z_s / 2, 0.9 * z_s):
        Ft, zd = (float(ca.evalf(e)) for e in ball.friction_force(Fn, 0.0, z, mu_s, mu_k, v_st, z_s, v_s, sig1))
        assert zd == 0.0
        assert Ft == pytest.approx(-Fn * mu_s * z / z_s, rel=1e-14)
    Ft, _ = (float(ca.evalf(e)) for e in ball.friction_force(Fn, 0.0, z_s / 2, mu_s, mu_k, v_st, z_s, v_s, sig1))
    assert abs(Ft) == pytest.approx(0.5 * mu_s * Fn, rel=1e-14)


@pytest.mark.parametrize("pt", [(-0.05, 0.16), (-0.07, 0.139), (-0.058, 0.145), (-0.04, 0.10), (-0.09, 0.20),
                                (-0.062, 0.1395), (-0.075, 0.125)])
def test_shape_distance_of_the_plates_against_sampling(pt):
    """The plates' signed distance (a flat-bottomed cylinder of radius R_o = x_c + r, bottom rim rounded with r)
    outside the object equals the smallest distance to a dense sampling of its outline in the finger plane (the
    wall, the quarter-circle rim, the bottom face); inside, it is negative. And for x_c = 0 it is the sphere's
    |P − C| − r.

    Source: independent — brute-force distance to 40,000 sampled outline points, written in the test
    """
    import numpy as np

    R_g, x_c, r, yc = 0.186, 0.115, 0.010, 0.138
    cx = -R_g + x_c                       # rim circle's centre (finger plane: x outward, y down, base at 0)
    axis = cx - x_c
    wall = np.column_stack([np.full(10000, axis + x_c + r), np.linspace(yc - 0.3, yc, 10000)])
    a = np.linspace(0.0, math.pi / 2, 10000)
    rim = np.column_stack([cx + r * np.cos(a), yc + r * np.sin(a)])
    bottom = np.column_stack([np.linspace(axis - 0.2, cx, 20000), np.full(20000, yc + r)])
    outline = np.vstack([wall, rim, bottom])
    px, py = pt
    d = float(ca.evalf(ball.shape_distance(px, py, cx, yc, r, x_c)))
    brute = float(np.min(np.hypot(outline[:, 0] - px, outline[:, 1] - py)))
    inside = (px - axis <= x_c + r) and (py <= yc + r) and not (px - axis > x_c and py > yc
                                                                   and math.hypot(px - cx, py - yc) > r)
    if inside:
        assert d < 0 and abs(d) <= brute + 1e-6
    else:
        assert d == pytest.approx(brute, abs=2e-5)
    sphere = float(ca.evalf(ball.shape_distance(px, py, -R_g, 0.12, 0.12, 0.0)))
    assert sphere == pytest.approx(math.hypot(px + R_g, py - 0.12) - 0.12, abs=1e-15)


def test_tip_face_clearance_is_the_tip_height_under_the_face():
    """A tip inside the plates' rim radius reports the height of the bottom face above it (+: clear); outside the
    rim, or for a sphere, 1 m (not under a face).

    Source: analytic — the face at depth y_c + r, written out
    """
    cx, yc, r, x_c = -0.071, 0.138, 0.01, 0.115
    axis = cx - x_c
    f = lambda bx, by, xc=x_c: float(ca.evalf(ball.tip_face_clearance(bx, by, cx, yc, r, xc)))  # noqa: E731
    assert f(axis + 0.10, 0.150) == pytest.approx(0.150 - (yc + r), abs=1e-15)
    assert f(axis + 0.10, 0.145) == pytest.approx(-0.003, abs=1e-15)
    assert f(axis + 0.12, 0.145) == 1.0
    assert f(axis + 0.10, 0.145, 0.0) == 1.0
