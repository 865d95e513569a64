"""The soft fingers: n fiber-reinforced NBR tubes on one flow path.

Generalised coordinate: the total bend θ of a finger (joint angles θ_i = w_i θ, eq. (21)). Per finger,
with ``A_1 = a² π d``, elastic torque ``μ_sf ζ_f(θ)`` (eq. (9)) and the tip-force load
``L = (F_x J_x + F_y J_y) w`` (virtual work of the object on the tip, eq. (20)):

Levels
------
``quasi-static``
    No inertia: ``A_1 p_h = μ_sf ζ_f(θ) − L`` gives the high-side pressure, and incompressible
    continuity ``n A_1 dθ/dt = q_in`` the motion (requires oil ``incompressible``). One state θ.
``lumped``
    All fingers alike, one θ with inertia and Kelvin–Voigt damping:
    ``(J/n) θ̈ = A_1 p_h − μ_sf ζ_f(θ) + L − (b/n) θ̇ − (τ_c/n) tanh(θ̇/θ̇_s)`` (docs/parameters.md §9.6 per
    finger). States θ, θ̇.
``n-fingers``
    The same equation for each finger j with its own θ_j, all sharing p_h (asymmetric loads such as a
    sideways push on finger 1). States θ_j, θ̇_j.
``mirror``
    ``n-fingers`` reduced by the gripper's mirror symmetry about finger 1's plane: the plant's only
    asymmetric input, the sideways push ``F_h``, acts on finger 1 along its radial direction, and the ball
    moves only along it, so fingers j and n + 2 − j (azimuths ±2π(j − 1)/n) move alike from a symmetric
    start. ⌊n/2⌋ + 1 groups — fingers 1, {2, n}, {3, n − 1}, … (and n/2 + 1 alone for even n) — each standing
    for its ``count`` fingers: for n = 4, three groups (fingers 1, {2, 4}, 3) instead of four. The same
    equations and outputs as ``n-fingers`` for groups 1 … ⌊n/2⌋ + 1 (``fingerK.*``, ``contactK.*``, group K
    standing for finger K and its mirror image), with fewer states; it agrees with ``n-fingers`` to
    round-off (tested).

The volume the fingers hold is ``Σ a² π (l0 + d θ_j)`` (eq. (2)). At rest the lumped balance is the
static model's eq. (25) exactly.

Joint stops (every level): the exoskeleton's hinges limit the total bend to ``[θ_min, θ_max]``. Each
finger gets the stiff smooth stop torque of :mod:`.limits`' C¹ ramp ``h``,
``τ_stop = −k ε h((θ − θ_max)/ε) + k ε h((θ_min − θ)/ε) − b θ̇ (h'((θ − θ_max)/ε) + h'((θ_min − θ)/ε))``
(per finger ``k = k_stop/n``, ``b = b_stop/n``, ``ε = eps_stop``), stored energy
``k ε² (H((θ − θ_max)/ε) + H((θ_min − θ)/ε))`` and loss ``b θ̇² (h' + h')``. Inside the range the
torque is exp(−distance/ε): exactly zero more than ~40 ε from a stop; at a stop it is the hard stop
``k·penetration`` plus ``k ε`` (0.01 N·m per finger at the defaults), which vanishes as ``ε → 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import static_model as sm
from ..parameters import ParamSet, param
from .interfaces import Component, Port, smooth_sign
from .limits import exp_ramp, exp_ramp_integral, exp_ramp_slope

__all__ = ["LEVELS", "GRIPPER_FIELDS", "FingerParams", "stop_spring", "Fingers", "finger_groups"]

LEVELS = ("quasi-static", "lumped", "n-fingers", "mirror")
#: the paper's finger geometry and materials (Table 1 and the documented finger reading) the fingers use
GRIPPER_FIELDS = ("n", "n_s", "theta0", "l0", "a", "b", "d", "mu_sf", "mu_f", "base_link_fraction", "link_fraction",
                  "contact_fraction", "tilt_sign", "tip_angle_sign", "n_quad")


@dataclass(frozen=True)
class FingerParams(ParamSet):
    """Finger dynamics, totals over the n fingers (docs/parameters.md §7.1, §10; estimates)."""

    J_theta: float = param(4e-3, "kg.m2", 1e-7, 1.0, "inertia in the total-bend coordinate, all fingers",
                           "estimate: docs/parameters.md §7.1", estimate=True, lo_open=True)
    b_theta: float = param(0.14, "N.m.s/rad", 0.0, 100.0, "Kelvin–Voigt damping, all fingers",
                           "estimate: tan δ = 0.2 at 5 Hz, docs/parameters.md §7.1", estimate=True)
    tau_c: float = param(0.08, "N.m", 0.0, 10.0, "hinge Coulomb friction, all fingers", "estimate: docs/parameters.md §7.1", estimate=True)
    thetadot_s: float = param(0.05, "rad/s", 1e-5, 10.0, "rate scale of the smooth hinge friction", "numerics: smoothing", lo_open=True)
    theta_min: float = param(-0.0872664625997165, "rad", -1.0, 0.5, "joint stop: smallest total bend (−5°)",
                             "estimate: hinge plates close a little past straight", estimate=True)
    theta_max: float = param(2.6179938779914944, "rad", 0.5, 4.0, "joint stop: largest total bend (150°)",
                             "estimate: hinge plates collide", estimate=True)
    k_stop: float = param(4000.0, "N.m/rad", 1e-3, 1e7, "joint-stop stiffness, all fingers", "estimate: stiff against "
                          "the fingers' ~6 N.m/rad (0.2° per finger at 4 MPa)", estimate=True, lo_open=True)
    b_stop: float = param(6.0, "N.m.s/rad", 0.0, 1e4, "joint-stop damping, all fingers",
                          "estimate: damping ratio ≈ 0.75 at the stop", estimate=True)
    eps_stop: float = param(1e-5, "rad", 1e-8, 0.1, "rounding length of the joint stops", "numerics: smoothing",
                            lo_open=True)


def stop_spring(q, theta, n):
    """Spring part of the joint stops on one finger [N·m] (``q``: finger parameter namespace)."""
    k_s, eps = q.k_stop / n, q.eps_stop
    return k_s * eps * (exp_ramp((q.theta_min - theta) / eps) - exp_ramp((theta - q.theta_max) / eps))


class Fingers(Component):
    """Ports: ``port`` (chamber, to the high-side node), ``tip`` (one entry per finger group, to the object)
    and ``bend`` (angle signal: the mean bend, to the sensors).

    Dynamic levels read the chamber pressure and define the chamber's volume, flow and rest pressure;
    ``quasi-static`` defines the pressure (its static balance) and reads the flow.
    """

    LEVELS = LEVELS
    STOPS = ("theta_min", "theta_max", "k_stop", "eps_stop")
    USES = {"quasi-static": STOPS, "lumped": ("J_theta", "b_theta", "tau_c", "thetadot_s", "b_stop") + STOPS,
            "n-fingers": ("J_theta", "b_theta", "tau_c", "thetadot_s", "b_stop") + STOPS,
            "mirror": ("J_theta", "b_theta", "tau_c", "thetadot_s", "b_stop") + STOPS}
    #: the paper's finger geometry and materials this component reads (Table 1)
    GRIPPER = GRIPPER_FIELDS

    def __init__(self, name, level, params):
        super().__init__(name, level, params)
        n = int(params.gripper.n)
        self.groups = [(count, f"finger{j + 1}.") for j, count in enumerate(finger_groups(n, level))] \
            if level in ("n-fingers", "mirror") else [(n, "finger.")]

    def ports(self):
        return {"port": Port("chamber", description="to the high-side node"),
                "tip": Port("tip", size=len(self.groups), description="fingertips (one per finger group)"),
                "bend": Port("angle", description="mean bend angle (to a sensor)")}

    def build(self, c):
        level, w = self.level, self.plant_params.w
        q = c.params("finger", *self.USES[level])
        g = c.params("gripper", *self.GRIPPER)
        n = int(g.n)
        c.bend_range("finger.theta_min", "finger.theta_max")     # the joint stops bound every steady state's bend
        theta, rates = [], []
        for count, pre in self.groups:
            th = c.state(pre + "theta", "rad", "total bend angle of " + ("finger " + pre[6:-1] if count == 1 else "each finger"),
                         0.0, nominal=1.0, steady="bend")
            theta.append(th)
            if level != "quasi-static":
                rates.append(c.state(pre + "omega", "rad/s", "bend rate", 0.0, nominal=1.0,
                                     steady=("symmetric", q.J_theta / n, "N.m")))   # residual as a torque
        A1 = sm.finger_area(g)
        ch, tip = c.port("port"), c.port("tip")
        c.define("port", "V", sum(count * sm.finger_volume(th, g) for (count, _), th in zip(self.groups, theta)))
        c.define("port", "V_nom", n * g.a ** 2 * np.pi * g.l0)   # straight fingers
        theta_mean = sum(count * th for (count, _), th in zip(self.groups, theta)) / n
        c.define("bend", "theta", theta_mean)
        kin = [sm.tip_kinematics(th, w, g) for th in theta]
        # the last hinge's Jacobian: the object's force acts at the point s of the last link (s = 1: the tip)
        hinge = [_last_hinge_jacobian(th, w, g) for th in theta]
        c.define("tip", "theta", theta)
        c.define("tip", "count", [float(count) for count, _ in self.groups])
        c.define("tip", "x", [k[0] for k in kin])
        c.define("tip", "y", [k[1] for k in kin])
        wv = ca.DM(list(w))
        flow, margins, omegas = 0, [], []
        for k, ((count, pre), th) in enumerate(zip(self.groups, theta)):
            Fx, Fy, s_k = tip.F_x[k], tip.F_y[k], tip.s[k]
            _, _, Jx, Jy = kin[k]
            JAx, JAy = hinge[k]
            Jx, Jy = (1 - s_k) * JAx + s_k * Jx, (1 - s_k) * JAy + s_k * Jy   # the material point of the contact
            jxw, jyw = ca.mtimes(Jx, wv), ca.mtimes(Jy, wv)
            load = Fx * jxw + Fy * jyw                      # generalised force of the object on the finger
            elastic = g.mu_sf * sm.zeta_f(th, g)
            stop = stop_spring(q, th, n)                     # spring part of the joint stops
            s_hi, s_lo = (th - q.theta_max) / q.eps_stop, (q.theta_min - th) / q.eps_stop
            c.power("stored", count * q.k_stop / n * q.eps_stop ** 2 * (exp_ramp_integral(s_hi) + exp_ramp_integral(s_lo)))
            if k == 0:   # the pressure that holds finger 1 at rest here (static balance)
                p_static = (elastic - load - stop) / A1
                c.define("port", "p_rest", p_static)
            c.power("stored", count * sm.finger_strain_energy(th, g))
            if level == "quasi-static":
                c.define("port", "p", p_static)
                rate = ch.q / (n * A1)
                c.der(th, rate)
                omegas.append(rate)
            else:
                rate = rates[k]
                omegas.append(rate)
                J, damp, fric = q.J_theta / n, q.b_theta / n, q.tau_c / n
                friction = damp * rate + fric * smooth_sign(rate, q.thetadot_s)
                stop_damp = q.b_stop / n * (exp_ramp_slope(s_hi) + exp_ramp_slope(s_lo)) * rate
                c.der(th, rate)
                c.der(rate, (A1 * ch.p - elastic + load - friction + stop - stop_damp) / J)
                c.power("loss", count * stop_damp * rate)
                flow = flow + count * A1 * rate
                c.power("stored", count * 0.5 * J * rate * rate)
                c.power("loss", count * friction * rate)
            c.power("object", -count * load * rate)   # power the tip delivers to the object/environment
            Fv, Fu = sm.contact_forces(th, Fx, Fy, g)
            # the two friction bounds in the object's contact frame (normal F_n, tangential F_t towards the palm)
            margins.append(sm.friction_bounds(tip.F_n[k], tip.F_t[k], g.mu_f))
            if k == 0:
                c.output("contact.F_x", Fx, "N", "outward tip force from the object (finger 1)")
                c.output("contact.F_v", Fv, "N", "normal (grasp) force in the tip frame (finger 1)")
                c.output("contact.F_u", Fu, "N", "tangential force in the tip frame (finger 1)")
        c.define("tip", "omega", omegas)
        if level != "quasi-static":
            c.define("port", "q", flow)
        slide = ca.mmin(ca.vertcat(*[m[0] for m in margins]))
        palm = ca.mmin(ca.vertcat(*[m[1] for m in margins]))
        c.output("slip_margin", ca.fmin(slide, palm), "N",
                 "friction margin μ_f F_v − |F_u|, worst finger (< 0: slipping)")
        c.output("margin_slide", slide, "N", "friction margin against sliding off the tips, μ_f F_n + F_t, worst finger")
        c.output("margin_palm", palm, "N", "friction margin against being pushed towards the palm, μ_f F_n − F_t, "
                 "worst finger")
        c.output("theta", theta_mean, "rad", "mean finger bend angle")
        if len(self.groups) > 1:
            for (count, pre), th in zip(self.groups, theta):
                c.output(pre + "angle", th, "rad", "bend angle of " + pre[:-1])


def finger_groups(n: int, level: str) -> list[int]:
    """How many fingers each finger group stands for, group j at azimuth 2π j / n: ``n-fingers`` one group
    per finger; ``mirror`` the groups j = 0 … ⌊n/2⌋ of fingers j and n − j (0-based; one finger at j = 0 and,
    for even n, at j = n/2). The counts add up to n."""
    if level == "n-fingers":
        return [1] * n
    if level == "mirror":
        return [1 if (j == 0 or 2 * j == n) else 2 for j in range(n // 2 + 1)]
    raise ValueError(f"finger groups: level '{level}' keeps all fingers in one group (n-fingers or mirror only)")


def _last_hinge_jacobian(theta, w, g):
    """Rows ∂(x, y)/∂θ_i of the last hinge (the pad's inner end) at joint angles w θ."""
    from .ball import pad_kinematics

    _, _, _, _, JA, _ = pad_kinematics(theta, w, g)
    return JA[0, :], JA[1, :]
