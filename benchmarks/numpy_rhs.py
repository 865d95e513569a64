"""An independent plain-numpy right-hand side of the hydrogrip plant (benchmark baseline only).

This is the ONE deliberate second copy of the equations (docs/architecture.md: nothing else
re-implements the equations; an independent baseline in benchmarks/ is the exception).
It is written from the component docstrings (dc_motor, pump, oil_volume, reservoir, finger, contact,
sensors), the static model's docstring and docs/model.md (§2.6b, the ball body), with every derivative taken by hand — it does not call
CasADi. ``tests/dynamics/test_numpy_rhs.py`` checks it equals ``PlantModel.ode`` at random states to
~1e-10 relative, so a scipy ``solve_ivp`` on it is a fair, independent baseline.

Equations (SI; per finger ``A1 = a² π d``):

* motor ``ideal``: ``i = clip(i_cmd, ±i_max)``, no friction; ``current-loop``: ``di/dt = (clip(i_cmd) − i)/τ_i``;
  ``rl``: ``L di/dt = u − R i − K_t ω``; friction ``τ_f = b_m ω + T_c tanh(ω/ω_s)`` (not ideal);
  shaft ``(J_m + J_p) dω/dt = K_t i − τ_f − τ_pump``.
* pump ``leakage``: ``Q = D_r ω − K_l Δp``, ``K_l = K_leak ν_ref/ν``,
  ``τ_pump = D_r Δp + b_p ω + (T_c + C_f D_r (√(Δp² + s²) − s)) tanh(ω/ω_s)``; ``ideal``: no leakage/friction.
* reservoir ``membrane``: ``dV_r/dt = −Q``, ``p_low = dW_r/dV`` with
  ``W_r = μ_sr/2 (2λ² + λ⁻⁴ − 3) π R² t``, ``λ = L(h)/(2R)``, ``h = 3V/(2πR²)``,
  ``L = π/2 (3(R + h) − √((R + 3h)(h + 3R)))``; ``tank``: constant ``p_tank``.
* high side (compressible): ``dV_oil/dt = Q``; ``ΔV = V_oil − V_h``, ``V_h = V_port + V_line + Σ a² π (l0 + d θ_j)``;
  ``constant-bulk``: ``p = β ΔV / V_nom``; ``air``: ``c1 p + c2 p/(p_a + p) = ΔV`` (quadratic root),
  ``c1 = V_nom/β_L + V_line/β_line``, ``c2 = α0 V_nom``, ``V_nom = V_port + V_line + n a² π l0``.
* fingers: load ``L_j = F_x (dx/dθ) + F_y (dy/dθ)`` of the tip kinematics (base link at θ0, n_s links, link k at
  ``θ0 + Σ_{i≤k} w_i θ``), ``F_x = k_c ε softplus((x(θ_c) − x(θ))/ε) (+F_h on finger 1)``, ``F_y = (m g + F_d)/n``;
  ``lumped``/``n-fingers``: ``(J/n) θ̈ = A1 p_h − μ_sf ζ_f(θ) + L − (b/n) θ̇ − (τ_c/n) tanh(θ̇/θ̇_s)``;
  ``quasi-static``: ``p_h = (μ_sf ζ_f − L)/A1`` and ``n A1 dθ/dt = Q``.
  ``ζ_f(θ) = ∫∫ (λ − λ⁻³) ∂λ/∂θ l0 (a + r) dr dφ`` with ``λ = 1 + (d + (a + r) sin φ) θ / l0``.
* sensors ``lag``: ``τ_θ ṡ_θ = θ̄ − s_θ``, ``τ_p ṡ_p = Δp − s_p``.
* limits (issue 12): drive voltage ``u = sat(u_d)``, ``sat(v) = v − ε sp((v − V)/ε) + ε sp((−V − v)/ε)``,
  ``ε = dV_s``; ``ideal``: ``i = i_ref − (u_d − u)/R`` with ``u_d = R i_ref + K_t ω``; ``current-loop``:
  ``u_d = R i + K_t ω + L (i_ref − i)/τ_i``, ``di/dt = (i_ref − i)/τ_i + (u − u_d)/L``; ``rl``: ``u = clip(u, ±V)``;
  thermal ``two-node``: ``R(T_w) = R (1 + α (T_w − T_ref))``, ``C_w Ṫ_w = R(T_w) i² − (T_w − T_h)/R_wh``,
  ``C_h Ṫ_h = (T_w − T_h)/R_wh − (T_h − T_amb)/R_ha``, ``C_w = τ_w/R_wh``, ``C_h = τ_h/R_ha``.
  Relief valve: ``q_rv = K_rv ε sp((Δp − p_crack)/ε)`` high → low. Vapour floor of the oil law:
  ``p = f + (p_lin − f + √((p_lin − f)² + ε²))/2``, ``f = p_vap − p_atm``. Joint stops per finger
  (``k = k_stop/n``, ``b = b_stop/n``): ``τ = k ε (h(s_lo) − h(s_hi)) − b θ̇ (e^{min(s_hi,0)} + e^{min(s_lo,0)})``,
  ``h(s) = e^{min(s,0)} + max(s,0)``, ``s_hi = (θ − θ_max)/ε``, ``s_lo = (θ_min − θ)/ε`` (the spring part also
  at the quasi-static level). Viscosity (Walther/ASTM D341) through (40 °C, ν_40), (100 °C, ν_100):
  ``log10 log10(ν_cSt + 0.7) = A − B log10 T``; pump viscous friction ``b_p ν/ν_fric``.
  ``rl`` current limiter: ``u = clip(sp_clip(clip(u, ±V), u_−, u_+; L di_s/τ_i), ±V)``,
  ``u_± = R i + K_t ω + L (±i_max − i)/τ_i``.
* object ``body`` (docs/model.md §2.6b): a ball (m, r) centred at ``C_j = (−R_g + x_c + X cos φ_j, y)`` in finger j's
  plane (φ_j = 2πj/n; X only at ``n-fingers`` and ``mirror``, whose group j stands for fingers j and n − j). Pad = last link from the last hinge A to the tip end B;
  ``s* = clamp((C − A)·(B − A)/|B − A|², 0, 1)``, ``P = A + s*(B − A)``, ``d = |C − P|``, ``δ = r − d``,
  ``n = (C − P)/d``, ``t`` = n turned +90°, flipped to point from B towards A. ``v_P = ((1 − s*) dA/dθ + s* dB/dθ) θ̇``,
  relative velocity ``v_rel = v_C − v_P``, ``δ̇ = −v_rel·n``, slip ``v = v_rel·t``.
  Hunt–Crossley ``F_n = f_e(δ) max(1 + c_hc δ̇, 0)``, ``f_e`` = 0 | ``k_n δ²/(2ε_n)`` | ``k_n (δ − ε_n/2)``;
  LuGre ``ż = v − σ0 |v|_s z/μ(v)``, ``|v|_s = √(v² + v_s²) − v_s``, ``σ0 = μ_s/z_s``,
  ``μ(v) = μ_k + (μ_s − μ_k) e^{−(v/v_st)²}``, ``F_t = −F_n (σ0 z + σ1 ż)``; out of contact ``ż = −z/τ_z``, no slip.
  Ball: ``m ÿ = m g + F_d + Σ count_j (F_n n + F_t t)_y − support · F_n(y − y_support, ẏ)`` (the support's law
  with its stiffness k_s), ``m Ẍ = Σ (F_n n + F_t t)_x cos φ_j − support (k_s X + 2 √(k_s m) Ẋ)``; the tip feels the opposite force at P (+F_h on finger 1): finger load
  ``L = F_x (dP/dθ)_x + F_y (dP/dθ)_y`` with ``dP/dθ = (1 − s*) dA/dθ + s* dB/dθ``.
"""

from __future__ import annotations

import math

import numpy as np


def _softplus(z):
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


def _sp(z):
    return max(z, 0.0) + math.log1p(math.exp(-abs(z)))


def _walther_nu(T, nu40, nu100):
    y40 = math.log10(math.log10(nu40 * 1e6 + 0.7))
    y100 = math.log10(math.log10(nu100 * 1e6 + 0.7))
    B = (y40 - y100) / (math.log10(373.15) - math.log10(313.15))
    A = y40 + B * math.log10(313.15)
    return (10.0 ** (10.0 ** (A - B * math.log10(T))) - 0.7) * 1e-6


class NumpyPlant:
    """Plain-numpy ODE of the plant for a :class:`~hydrogrip.dynamics.plant.Fidelity` and ``PlantParams``.

    ``rhs(t, x, u)`` returns ẋ in the same state order as ``PlantModel(fidelity, params).state_names``
    (checked by the test, from :attr:`state_names`); ``theta(x)`` and ``dp(x, u)`` give the two judged outputs.
    """

    def __init__(self, fidelity, params):
        self.fid = fidelity
        P = params
        g = P.gripper
        self.n = int(g.n)
        self.ns = int(g.n_s)
        self.g, self.mo, self.pu, self.oil, self.fi, self.ob, self.se = (
            g, P.motor, P.pump, P.oil, P.finger, P.object, P.sensor)
        self.rv = P.relief
        self.th = P.thermal
        self.nu = _walther_nu(P.oil.T, P.oil.nu_40, P.oil.nu_100)
        self.w = np.asarray(P.w, dtype=float)
        self.cw = np.cumsum(self.w)                       # Σ_{i≤k} w_i
        L = np.full(self.ns, g.link_fraction * g.l0)
        L[-1] *= g.contact_fraction
        self.L0 = g.base_link_fraction * g.l0
        self.L = L
        self.phi0 = g.tilt_sign * g.theta0
        self.A1 = g.a ** 2 * math.pi * g.d
        # ζ_f quadrature over the tube's annular cross-section: the integrand depends on (r, φ) only through the
        # height y = (a + r) sin φ, so ∫∫ … (a + r) dr dφ = ∫ G(y) chord(y) dy, outer disk minus inner disk, each by
        # Gauss–Chebyshev of the second kind (weight √(1 − t²), the chord's shape) at the model's node count
        # (the same node count keeps the baselines' cost per RHS fair; the rule is checked against the polar
        # product rule in tests/dynamics/test_static_model.py)
        nq = int(g.n_quad)
        k = np.arange(1, nq + 1)
        t, wt = np.cos(k * math.pi / (nq + 1)), math.pi / (nq + 1) * np.sin(k * math.pi / (nq + 1)) ** 2
        Ro = g.a + g.b
        y = np.concatenate([Ro * t, g.a * t])
        self._dl = (g.d + y) / g.l0
        self._wq = np.concatenate([2.0 * Ro ** 2 * wt, -2.0 * g.a ** 2 * wt]) * g.l0
        self.V_dead = self.oil.V_port + self.oil.V_line
        self.V_nom = self.V_dead + self.n * g.a ** 2 * math.pi * g.l0
        # state layout (same order as the CasADi assembly)
        names = []
        if fidelity.fingers == "n-fingers":
            self.groups = [(1, f"finger{j + 1}.") for j in range(self.n)]
        elif fidelity.fingers == "mirror":        # finger 1, the pairs {j, n+2-j}, and finger n/2+1 alone (even n)
            self.groups = [(2 - (j == 0) - (2 * j == self.n), f"finger{j + 1}.") for j in range(self.n // 2 + 1)]
        else:
            self.groups = [(self.n, "finger.")]
        for _, pre in self.groups:
            names.append(pre + "theta")
            if fidelity.fingers != "quasi-static":
                names.append(pre + "omega")
        if fidelity.oil != "incompressible":
            names.append("high.V_oil")
        names += ["reservoir.V", "motor.omega"]
        if fidelity.motor != "ideal":
            names.append("motor.i")
        self.body = fidelity.object == "body"
        if self.body:
            self.bl = P.ball
            k = len(self.groups)
            names += ["object.y", "object.v"] + (["object.X", "object.vX"] if k > 1 else [])
            pre = ["contact."] if k == 1 else [f"contact{j + 1}." for j in range(k)]
            names += [p + "z" for p in pre] + [p + "slip" for p in pre]
            self._cpre = pre
        if fidelity.sensors == "lag":
            names += ["sensor.theta", "sensor.dp"]
        if getattr(fidelity, "thermal", "off") == "two-node":
            names += ["motor.T_w", "motor.T_h"]
        self.state_names = names
        self._ix = {nm: k for k, nm in enumerate(names)}
        self.input_names = ["u" if fidelity.motor == "rl" else "i_cmd", "F_d"] + (
            ["F_h"] if fidelity.fingers in ("n-fingers", "mirror") else []) + (
            ["object.support", "object.y_support"] if self.body else [])
        self._xc = self._tip_x(self.ob.theta_c)
        self.nfev = 0

    # --- static-model pieces -------------------------------------------------------------------
    def zeta_f(self, th):
        lam = 1.0 + self._dl * th
        return float(np.dot(self._wq, (lam - lam ** -3) * self._dl))

    def _angles(self, th):
        return self.phi0 + self.cw * th

    def _tip_x(self, th):
        return -self.L0 * math.sin(self.phi0) - float(np.dot(self.L, np.sin(self._angles(th))))

    def _tip(self, th):
        ph = self._angles(th)
        s, c = np.sin(ph), np.cos(ph)
        x = -self.L0 * math.sin(self.phi0) - float(np.dot(self.L, s))
        dxdth = -float(np.dot(self.L * c, self.cw))
        dydth = -float(np.dot(self.L * s, self.cw))
        return x, dxdth, dydth

    def _pad(self, th):
        """Last hinge A, tip end B and their rates dA/dθ, dB/dθ at total bend θ (joints w θ)."""
        ph = self._angles(th)
        s, c = np.sin(ph), np.cos(ph)
        bx = -self.L0 * math.sin(self.phi0) - float(np.dot(self.L, s))
        by = self.L0 * math.cos(self.phi0) + float(np.dot(self.L, c))
        ax, ay = bx + self.L[-1] * s[-1], by - self.L[-1] * c[-1]
        dbx, dby = -float(np.dot(self.L * c, self.cw)), -float(np.dot(self.L * s, self.cw))
        dax, day = dbx + self.L[-1] * c[-1] * self.cw[-1], dby + self.L[-1] * s[-1] * self.cw[-1]
        return (ax, ay), (bx, by), (dax, day), (dbx, dby)

    def _penalty(self, delta, delta_dot, k=None):
        """Hunt–Crossley normal force with the C¹ penalty elastic part (stiffness ``k``, default the pads' k_n)."""
        b = self.bl
        k = b.k_n if k is None else k
        if delta <= 0:
            return 0.0
        fe = k * delta * delta / (2 * b.eps_n) if delta < b.eps_n else k * (delta - b.eps_n / 2)
        return fe * max(1.0 + b.c_hc * delta_dot, 0.0)

    def _body(self, x, thetas, rates, u):
        """Per finger group the tip load L_j, and the ball's state derivatives {name: value}."""
        b, g, ix = self.bl, self.g, self._ix
        y, vy = x[ix["object.y"]], x[ix["object.v"]]
        side = len(self.groups) > 1
        X, vX = (x[ix["object.X"]], x[ix["object.vX"]]) if side else (0.0, 0.0)
        F_d = u[1]
        F_h = u[2] if side else 0.0
        support, y_sup = u[-2], u[-1]
        mu_s = g.mu_f
        sig0 = mu_s / b.z_s
        d_out, loads = {}, []
        Fy_sum = FX_sum = 0.0
        for j, ((cnt, _), th, om, pre) in enumerate(zip(self.groups, thetas, rates, self._cpre)):
            phi = 2.0 * math.pi * j / self.n
            cx = -b.R_g + b.x_c + X * math.cos(phi)
            vcx = vX * math.cos(phi)
            (ax, ay), (bx, by), (dax, day), (dbx, dby) = self._pad(th)
            ex, ey = bx - ax, by - ay
            sc = min(max(((cx - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
            px, py = ax + sc * ex, ay + sc * ey
            d = math.hypot(cx - px, y - py)
            nx, ny = (cx - px) / max(d, 1e-12), (y - py) / max(d, 1e-12)
            tx, ty = -ny, nx
            if tx * (ax - bx) + ty * (ay - by) < 0:
                tx, ty = -tx, -ty
            jx, jy = (1 - sc) * dax + sc * dbx, (1 - sc) * day + sc * dby      # dP/dθ of the material point
            rvx, rvy = vcx - jx * om, vy - jy * om
            delta = b.r - d
            Fn = self._penalty(delta, -(rvx * nx + rvy * ny))
            v = rvx * tx + rvy * ty
            z = x[ix[pre + "z"]]
            vabs = math.sqrt(v * v + b.v_s ** 2) - b.v_s
            mu = b.mu_k + (mu_s - b.mu_k) * math.exp(-(v / b.v_st) ** 2)
            zd = v - sig0 * vabs * z / mu
            Ft = -Fn * (sig0 * z + b.sigma1 * zd)
            fx, fy = Fn * nx + Ft * tx, Fn * ny + Ft * ty      # on the ball
            d_out[pre + "z"] = zd if delta > 0 else -z / b.tau_z
            d_out[pre + "slip"] = vabs if delta > 0 else 0.0
            Fy_sum += cnt * fy
            FX_sum += cnt * fx * math.cos(phi)
            loads.append((-fx + (F_h if j == 0 else 0.0)) * jx + (-fy) * jy)
        Fs = support * self._penalty(y - y_sup, vy, b.k_s)
        mass = max(self.ob.m, 1e-3)
        d_out["object.y"] = vy
        d_out["object.v"] = (self.ob.m * g.g + F_d + Fy_sum - Fs) / mass
        if side:
            d_out["object.X"] = vX
            # the support's cradle: a spring k_s and a critical damping 2 √(k_s m) towards the axis
            d_out["object.vX"] = (FX_sum - support * (b.k_s * X + 2.0 * math.sqrt(b.k_s * mass) * vX)) / mass
        return loads, d_out

    def membrane_pressure(self, V):
        g = self.g
        R = g.R
        h = 3.0 * V / (2.0 * math.pi * R ** 2)
        sq = math.sqrt((R + 3.0 * h) * (h + 3.0 * R))
        Lh = math.pi / 2.0 * (3.0 * (R + h) - sq)
        dL_dh = math.pi / 2.0 * (3.0 - (3.0 * h + 5.0 * R) / sq)
        lam = Lh / (2.0 * R)
        dW_dlam = g.mu_sr * (2.0 * lam - 2.0 * lam ** -5) * math.pi * R ** 2 * g.t
        return dW_dlam * dL_dh / (2.0 * R) * 3.0 / (2.0 * math.pi * R ** 2)

    def _load(self, th, F_d, F_extra):
        x, dx, dy = self._tip(th)
        if self.fid.object == "none":
            Fx, Fy = F_extra, 0.0
        else:
            ob = self.ob
            Fx = ob.k_c * ob.eps_c * _softplus((self._xc - x) / ob.eps_c) + F_extra
            Fy = (ob.m * self.g.g + F_d) / self.n
        return Fx * dx + Fy * dy

    def _oil_pressure(self, dV):
        o = self.oil
        if self.fid.oil == "constant-bulk":
            return dV * o.beta / self.V_nom
        c1 = self.V_nom / o.beta_L + o.V_line / o.beta_line
        c2 = o.alpha0 * self.V_nom
        pa = o.p_atm
        B = c1 * pa + c2 - dV
        disc = math.sqrt(B * B + 4.0 * c1 * dV * pa)
        return 2.0 * dV * pa / (B + disc) if B > 0 else (disc - B) / (2.0 * c1)

    def _floored(self, p_lin):
        f = self.oil.p_vap - self.oil.p_atm
        z = p_lin - f
        return f + 0.5 * (z + math.sqrt(z * z + self.oil.eps_vap ** 2))

    def _stop(self, th, om):
        """(spring torque, damping torque) of the joint stops on one finger."""
        fi = self.fi
        k, b, e = fi.k_stop / self.n, fi.b_stop / self.n, fi.eps_stop
        s_hi, s_lo = (th - fi.theta_max) / e, (fi.theta_min - th) / e
        h = lambda s: math.exp(min(s, 0.0)) + max(s, 0.0)  # noqa: E731
        spring = k * e * (h(s_lo) - h(s_hi))
        damp = b * (math.exp(min(s_hi, 0.0)) + math.exp(min(s_lo, 0.0))) * om
        return spring, damp

    def _sat(self, v):
        V, e = self.mo.V_supply, self.mo.dV_s
        return v - e * _sp((v - V) / e) + e * _sp((-V - v) / e)

    # --- the ODE ---------------------------------------------------------------------------------
    def rhs(self, t, x, u):
        """ẋ = f(x, u) (``t`` unused; inputs ``u`` in :attr:`input_names` order)."""
        self.nfev += 1
        fid, g, mo, pu, fi = self.fid, self.g, self.mo, self.pu, self.fi
        ix = self._ix
        xd = np.zeros(len(x))
        act, F_d = u[0], u[1]
        F_h = u[2] if len(u) > 2 else 0.0
        n, A1 = self.n, self.A1
        omega = x[ix["motor.omega"]]
        V_r = x[ix["reservoir.V"]]
        p_low = self.membrane_pressure(V_r) if fid.reservoir == "membrane" else self.res_p_tank
        thetas = [x[ix[pre + "theta"]] for _, pre in self.groups]
        if self.body:
            rates = [x[ix[pre + "omega"]] for _, pre in self.groups]
            loads, body_d = self._body(x, thetas, rates, u)
            for k, val in body_d.items():
                xd[ix[k]] = val
        else:
            loads = [self._load(th, F_d, F_h if k == 0 else 0.0) for k, th in enumerate(thetas)]
        if fid.oil == "incompressible":
            th = thetas[0]
            p_h = (g.mu_sf * self.zeta_f(th) - loads[0] - self._stop(th, 0.0)[0]) / A1
        else:
            V_h = self.V_dead + sum(cnt * g.a ** 2 * math.pi * (g.l0 + g.d * th)
                                    for (cnt, _), th in zip(self.groups, thetas))
            p_h = self._floored(self._oil_pressure(x[ix["high.V_oil"]] - V_h))
        dp = p_h - p_low
        # pump
        if fid.pump == "leakage":
            K_l = pu.K_leak * pu.nu_ref / self.nu
            Q = pu.D_r * omega - K_l * dp
            sabs = math.sqrt(dp * dp + pu.dp_s ** 2) - pu.dp_s
            tau_p = (pu.D_r * dp + pu.b_p * self.nu / pu.nu_fric * omega
                     + (pu.T_c + pu.C_f * pu.D_r * sabs) * math.tanh(omega / pu.omega_s))
        else:
            Q = pu.D_r * omega
            tau_p = pu.D_r * dp
        if getattr(fid, "relief", "none") == "valve":
            rv = self.rv
            Q = Q - rv.K_rv * rv.dp_rv_s * _sp((dp - rv.p_crack) / rv.dp_rv_s)
        # motor
        thermal = getattr(fid, "thermal", "off") == "two-node"
        T_w = x[ix["motor.T_w"]] if thermal else self.th.T_amb
        R = mo.R * (1.0 + mo.alpha_cu * (T_w - mo.T_ref))
        if fid.motor == "ideal":
            i_ref = min(max(act, -mo.i_max), mo.i_max)
            u_d = R * i_ref + mo.K_t * omega
            i = i_ref - (u_d - self._sat(u_d)) / R
            tau_f = 0.0
        else:
            i = x[ix["motor.i"]]
            if fid.motor == "current-loop":
                loop = (min(max(act, -mo.i_max), mo.i_max) - i) / mo.tau_i
                u_d = R * i + mo.K_t * omega + mo.L * loop
                xd[ix["motor.i"]] = loop + (self._sat(u_d) - u_d) / mo.L
            else:
                u_c = min(max(act, -mo.V_supply), mo.V_supply)
                u_hi = R * i + mo.K_t * omega + mo.L * (mo.i_max - i) / mo.tau_i
                u_lo = R * i + mo.K_t * omega + mo.L * (-mo.i_max - i) / mo.tau_i
                e = mo.L * mo.di_s / mo.tau_i
                u_a = u_c - e * _sp((u_c - u_hi) / e) + e * _sp((u_lo - u_c) / e)
                u_a = min(max(u_a, -mo.V_supply), mo.V_supply)
                xd[ix["motor.i"]] = (u_a - R * i - mo.K_t * omega) / mo.L
            tau_f = mo.b_m * omega + mo.T_c * math.tanh(omega / mo.omega_s)
        if thermal:
            Tw, Th = x[ix["motor.T_w"]], x[ix["motor.T_h"]]
            th_ = self.th
            q_wh = (Tw - Th) / th_.R_th_wh
            xd[ix["motor.T_w"]] = (R * i * i - q_wh) / (th_.tau_w / th_.R_th_wh)
            xd[ix["motor.T_h"]] = (q_wh - (Th - th_.T_amb) / th_.R_th_ha) / (th_.tau_h / th_.R_th_ha)
        xd[ix["motor.omega"]] = (mo.K_t * i - tau_f - tau_p) / (mo.J_m + pu.J_p)
        xd[ix["reservoir.V"]] = -Q
        # fingers
        if fid.fingers == "quasi-static":
            xd[ix["finger.theta"]] = Q / (n * A1)
        else:
            J, damp, fric = fi.J_theta / n, fi.b_theta / n, fi.tau_c / n
            for (cnt, pre), th, load in zip(self.groups, thetas, loads):
                om = x[ix[pre + "omega"]]
                spring, sdamp = self._stop(th, om)
                xd[ix[pre + "theta"]] = om
                xd[ix[pre + "omega"]] = (A1 * p_h - g.mu_sf * self.zeta_f(th) + load - damp * om
                                         - fric * math.tanh(om / fi.thetadot_s) + spring - sdamp) / J
            xd[ix["high.V_oil"]] = Q
        if fid.sensors == "lag":
            th_mean = sum(cnt * th for (cnt, _), th in zip(self.groups, thetas)) / n
            xd[ix["sensor.theta"]] = (th_mean - x[ix["sensor.theta"]]) / self.se.tau_theta
            xd[ix["sensor.dp"]] = (dp - x[ix["sensor.dp"]]) / self.se.tau_p
        return xd

    @property
    def res_p_tank(self):
        raise NotImplementedError("tank reservoir: pass ReservoirParams (not needed by the benchmarks)")

    # --- judged outputs ----------------------------------------------------------------------------
    def theta(self, x):
        """Mean finger bend [rad] along a trajectory ``x`` (N × nx) or at one state."""
        x = np.atleast_2d(x)
        return sum(cnt * x[:, self._ix[pre + "theta"]] for cnt, pre in self.groups) / self.n

    def dp(self, x, u):
        """Pump differential pressure [Pa] at each row of ``x`` with inputs ``u`` (rows or one vector)."""
        x = np.atleast_2d(x)
        u = np.broadcast_to(np.atleast_2d(u), (x.shape[0], len(self.input_names)))
        out = np.empty(x.shape[0])
        g, ix = self.g, self._ix
        for k in range(x.shape[0]):
            xk = x[k]
            p_low = self.membrane_pressure(xk[ix["reservoir.V"]])
            thetas = [xk[ix[pre + "theta"]] for _, pre in self.groups]
            if self.fid.oil == "incompressible":
                load = self._load(thetas[0], u[k, 1], u[k, 2] if u.shape[1] > 2 else 0.0)
                p_h = (g.mu_sf * self.zeta_f(thetas[0]) - load - self._stop(thetas[0], 0.0)[0]) / self.A1
            else:
                V_h = self.V_dead + sum(cnt * g.a ** 2 * math.pi * (g.l0 + g.d * th)
                                        for (cnt, _), th in zip(self.groups, thetas))
                p_h = self._floored(self._oil_pressure(xk[ix["high.V_oil"]] - V_h))
            out[k] = p_h - p_low
        return out
