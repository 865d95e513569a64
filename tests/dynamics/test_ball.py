"""The object body's contact laws and geometry (dynamics/components/ball.py), each against an independent source.

* normal law: force at zero penetration (exactly 0 by construction, and ≤ 1 % of the hold force one ε_n
  deep), C¹ continuity at the joints (finite differences), Hunt–Crossley restitution against the exact
  first integral of m ẍ = −f_e(x)(1 + c ẋ) (Marhefka & Orin 1999: c(v_out − v_in) = ln((1 + c v_out)/(1 + c v_in)),
  independent of the elastic part), solved with brentq and compared to a scipy integration of the law;
* friction law: breakaway at μ_s F_n — a tangential force ramped slowly on a mass pressed with F_n moves it by
  no more than the pre-sliding length while F < μ_s F_n and slides once F > μ_s F_n (scipy integration);
* geometry: the distance from the ball's centre to the pad, for random θ and centres, against a brute-force
  minimum over 20 001 points of the pad computed with numpy from the link chain (an independent forward
  kinematics: cumulative angles, not CasADi).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from hydrogrip.dynamics import static_model as sm
from hydrogrip.dynamics.components import ball

F = lambda e: float(ca.DM(e))  # noqa: E731
BP = ball.BallParams()


def test_normal_force_zero_at_contact_and_c1():
    """F_n(0) = 0 exactly; one ε_n deep it is k ε_n/2, ≤ 1 % of the 2 kg ball's hold force (~17 N per pad);
    value and slope continuous at δ = 0 and δ = ε_n (C¹).
    Source: analytic — F_n(0) = 0, k ε/2 one ε deep, C¹ joints by finite differences, energy by the trapezoid rule
    """
    k, eps = BP.k_n, BP.eps_n
    assert F(ball.penalty_force(0.0, k, eps)) == 0.0
    assert F(ball.normal_force(0.0, 1.0, k, eps, BP.c_hc)) == 0.0
    assert F(ball.penalty_force(eps, k, eps)) <= 0.01 * 17.0
    h = eps * 1e-6
    for d0 in (0.0, eps):
        lo, hi = F(ball.penalty_force(d0 - h, k, eps)), F(ball.penalty_force(d0 + h, k, eps))
        assert abs(hi - lo) <= 1e-5 * k * eps
        s_lo = (F(ball.penalty_force(d0 - h, k, eps)) - F(ball.penalty_force(d0 - 2 * h, k, eps))) / h
        s_hi = (F(ball.penalty_force(d0 + 2 * h, k, eps)) - F(ball.penalty_force(d0 + h, k, eps))) / h
        assert abs(s_hi - s_lo) <= 1e-4 * k
    # deep in: the linear spring k(δ − ε/2); the energy is the integral of the force (trapezoid, independent)
    assert F(ball.penalty_force(1e-3, k, eps)) == pytest.approx(k * (1e-3 - eps / 2), rel=1e-12)
    d = np.linspace(0, 3 * eps, 30001)
    f = np.asarray(ball.penalty_force(ca.DM(d), k, eps)).ravel()
    assert F(ball.penalty_energy(3 * eps, k, eps)) == pytest.approx(np.trapezoid(f, d), rel=1e-6)


def _restitution_exact(c, v_in):
    """e from c(v_out − v_in) = ln((1 + c v_out)/(1 + c v_in)), v_out in (−1/c, 0)."""
    g = lambda vo: c * (vo - v_in) - math.log((1 + c * vo) / (1 + c * v_in))  # noqa: E731
    vo = brentq(g, -1 / c + 1e-12, -1e-12 * v_in, xtol=1e-15, rtol=1e-14)
    return -vo / v_in


@pytest.mark.parametrize("c, v_in, eps", [(5.0, 0.1, 1e-5), (20.0, 0.05, 1e-5), (5.0, 0.3, 1e-6)])
def test_hunt_crossley_restitution(c, v_in, eps):
    """A 2 kg mass hitting the pad at v_in (no gravity) leaves at e·v_in with the analytic e.
    Source: analytic — exact first integral of m ẍ = −f_e(x)(1 + c ẋ) (restitution solved by brentq) against scipy
    """
    k, m = BP.k_n, 2.0

    def rhs(t, s):
        return [s[1], -F(ball.normal_force(s[0], s[1], k, eps, c)) / m]

    def leave(t, s):
        return s[0] + 1e-12
    leave.terminal, leave.direction = True, -1
    sol = solve_ivp(rhs, (0, 1.0), [0.0, v_in], events=leave, rtol=1e-11, atol=1e-14, max_step=1e-4)
    e_num = -sol.y_events[0][0][1] / v_in
    assert e_num == pytest.approx(_restitution_exact(c, v_in), abs=2e-5)
    assert e_num < 1.0


def _breakaway_run(F_n, ramp, t_end, p=BP, mu_s=0.7):
    """Mass 1 kg pressed with F_n, tangential force ramp·t; states (x, v, z)."""
    def rhs(t, s):
        x, v, z = s
        Ft, zd = ball.friction_force(F_n, v, z, mu_s, p.mu_k, p.v_st, p.z_s, p.v_s, p.sigma1)
        return [v, (ramp * t + F(Ft)) / 1.0, F(zd)]
    return solve_ivp(rhs, (0, t_end), [0.0, 0.0, 0.0], method="LSODA", rtol=1e-9, atol=1e-12,
                     dense_output=True, max_step=0.05)


def test_friction_breakaway_at_static_coefficient():
    """Ramp 0.2 N/s against F_n = 10 N (μ_s F_n = 7 N at t = 35 s). Before breakaway the displacement is the
    LuGre pre-sliding curve x = −z_s ln(1 − F/(μ_s F_n)) (quasi-static solution of ż = v(1 − z σ0/μ_s),
    F = F_n σ0 z), within 10 % at 50 % and 90 % of μ_s F_n; 5 % past μ_s F_n it slides (moved ≫ z_s,
    faster than the Stribeck velocity). With the default |v| smoothing v_s = 1e-6 m/s the pre-sliding is
    shorter (smooth |v| < |v| at creep speeds), never longer.
    Source: analytic — LuGre pre-sliding x = −z_s ln(1 − F/μ_s F_n), breakaway at μ_s F_n (scipy LSODA)
    """
    ramp = 0.2
    sol = _breakaway_run(10.0, ramp, 37.0, p=BP.replace(v_s=1e-10))  # |v| smoothing well below the creep speed
    for frac in (0.5, 0.9):
        x = sol.sol(frac * 7.0 / ramp)[0]
        assert x == pytest.approx(-BP.z_s * math.log(1 - frac), rel=0.1)
    x_after, v_after = sol.sol(1.05 * 7.0 / ramp)[:2]
    assert x_after > 20 * BP.z_s and v_after > BP.v_st
    # stiction holds a constant sub-breakaway load: F ramps to 0.5 μ_s F_n over 0.5 s, then no creep from 1 s to 5 s
    def rhs(t, s):
        Ft, zd = ball.friction_force(10.0, s[1], s[2], 0.7, BP.mu_k, BP.v_st, BP.z_s, BP.v_s, BP.sigma1)
        return [s[1], 3.5 * min(t / 0.5, 1.0) + F(Ft), F(zd)]
    s2 = solve_ivp(rhs, (0, 5.0), [0, 0, 0], method="LSODA", rtol=1e-10, atol=1e-13, dense_output=True)
    assert abs(s2.sol(5.0)[0] - s2.sol(1.0)[0]) < 1e-3 * BP.z_s
    assert s2.sol(5.0)[0] < BP.z_s


def _chain_numpy(theta, w, q, npts):
    """Pad points by numpy forward kinematics (independent of the CasADi chain)."""
    L0, L = q.base_link_fraction * q.l0, q.link_fraction * q.l0
    phis = q.tilt_sign * q.theta0 + np.cumsum(np.asarray(w) * theta)
    x = -L0 * math.sin(q.tilt_sign * q.theta0) - L * np.sum(np.sin(phis[:-1]))
    y = L0 * math.cos(q.tilt_sign * q.theta0) + L * np.sum(np.cos(phis[:-1]))
    s = np.linspace(0, 1, npts)
    return x - s * L * math.sin(phis[-1]), y + s * L * math.cos(phis[-1]), (x, y)


def test_pad_distance_against_brute_force():
    """d(C, pad) for 60 random (θ, C) against the minimum over 20 001 pad points; Jacobian of the contact point
    against a finite difference of the numpy chain.
    Source: independent — numpy forward kinematics, minimum over 20 001 pad points, finite-difference Jacobian
    """
    q, w = sm.PAPER, sm.WEIGHTS["fem"]
    rng = np.random.default_rng(1)
    for _ in range(60):
        th = rng.uniform(0, math.radians(150))
        cx, cy = rng.uniform(-0.3, 0.05), rng.uniform(-0.05, 0.35)
        geo = ball.contact_geometry(th, w, q, cx, cy)
        px, py, _ = _chain_numpy(th, w, q, 20001)
        d_bf = np.min(np.hypot(px - cx, py - cy))
        assert F(geo["d"]) == pytest.approx(d_bf, abs=1e-7)
        s = F(geo["s"])
        h = 1e-7
        p1 = _chain_numpy(th + h, w, q, 2)
        p0 = _chain_numpy(th - h, w, q, 2)
        dx = ((1 - s) * p1[0][0] + s * p1[0][1] - (1 - s) * p0[0][0] - s * p0[0][1]) / (2 * h)
        jx = F(ca.mtimes(geo["Jx"], ca.DM(list(w))))
        assert jx == pytest.approx(dx, abs=1e-6)
