"""The soft fingers: n fiber-reinforced NBR tubes on one flow path.

Generalised coordinate: the total bend θ of a finger (joint angles θ_i = w_i θ, eq. weight). Per finger,
with ``A_1 = a² π d``, elastic torque ``μ_sf ζ_f(θ)`` (eq. dw_f) and the tip-force load
``L = (F_x J_x + F_y J_y) w`` (virtual work of the object on the tip, eq. jacobian):

Levels
------
``quasi-static``
    No inertia: ``A_1 p_h = μ_sf ζ_f(θ) − L`` gives the high-side pressure, and incompressible
    continuity ``n A_1 dθ/dt = q_in`` the motion (requires oil ``incompressible``). One state θ.
``lumped``
    All fingers alike, one θ with inertia and Kelvin–Voigt damping:
    ``(J/n) θ̈ = A_1 p_h − μ_sf ζ_f(θ) + L − (b/n) θ̇ − (τ_c/n) tanh(θ̇/θ̇_s)`` (PARAMETERS.md §9.6 per
    finger). States θ, θ̇.
``n-fingers``
    The same equation for each finger j with its own θ_j, all sharing p_h (asymmetric loads such as a
    sideways push on finger 1). States θ_j, θ̇_j.

The volume the fingers hold is ``Σ a² π (l0 + d θ_j)`` (eq. volume). At rest the lumped balance is the
static model's eq. (balance_equation) exactly.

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

from .. import static_model as sm
from ..parameters import ParamSet, param
from . import contact
from .interfaces import ModelBuilder, smooth_sign
from .limits import exp_ramp, exp_ramp_integral, exp_ramp_slope

LEVELS = ("quasi-static", "lumped", "n-fingers")


@dataclass(frozen=True)
class FingerParams(ParamSet):
    """Finger dynamics, totals over the n fingers (PARAMETERS.md §7.1, §10; estimates)."""

    J_theta: float = param(4e-3, "kg.m2", 1e-7, 1.0, "inertia in the total-bend coordinate, all fingers",
                           "estimate: PARAMETERS.md §7.1", estimate=True, lo_open=True)
    b_theta: float = param(0.14, "N.m.s/rad", 0.0, 100.0, "Kelvin–Voigt damping, all fingers",
                           "estimate: tan δ = 0.2 at 5 Hz, PARAMETERS.md §7.1", estimate=True)
    tau_c: float = param(0.08, "N.m", 0.0, 10.0, "hinge Coulomb friction, all fingers", "estimate: PARAMETERS.md §7.1", estimate=True)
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


class Fingers:
    """Declares the finger states on a builder; :meth:`finish` writes their equations."""

    def __init__(self, b: ModelBuilder, level: str, ps: FingerParams, g, w, theta_start: float):
        self.b, self.level, self.g, self.w = b, level, g, w
        self.q = b.params("finger", ps)
        n = int(g.n)
        if level == "n-fingers":
            self.groups = [(1, f"finger{j + 1}.") for j in range(n)]
        elif level in ("lumped", "quasi-static"):
            self.groups = [(n, "finger.")]
        else:
            raise ValueError(level)
        self.theta, self.rate = [], []
        for count, pre in self.groups:
            th = b.state(pre + "theta", "rad", "total bend angle of " + ("finger " + pre[6:-1] if count == 1 else "each finger"),
                         theta_start, nominal=1.0)
            self.theta.append(th)
            if level != "quasi-static":
                self.rate.append(b.state(pre + "omega", "rad/s", "bend rate", 0.0, nominal=1.0))
        self.A1 = sm.finger_area(g)
        #: geometric oil volume of all fingers [m³]
        self.volume = sum(count * sm.finger_volume(th, g) for (count, _), th in zip(self.groups, self.theta))
        #: mean bend angle over the n fingers [rad]
        self.theta_mean = sum(count * th for (count, _), th in zip(self.groups, self.theta)) / n

    def finish(self, obj_level, obj_q, F_d, F_h=None, p_h=None, q_in=None):
        """Write the finger equations.

        Dynamic levels take the high-side pressure ``p_h`` and return the flow into the fingers [m³/s];
        ``quasi-static`` takes the net flow ``q_in`` into the high side and returns ``p_h`` [Pa].
        """
        b, g, q, A1 = self.b, self.g, self.q, self.A1
        n = int(g.n)
        wv = ca.DM(list(self.w))
        flow, margins, p_out = 0, [], None
        for k, ((count, pre), th) in enumerate(zip(self.groups, self.theta)):
            extra = F_h if (F_h is not None and k == 0) else 0.0
            Fx, Fy, x, y, Jx, Jy = contact.tip_forces(obj_level, obj_q, g, th, self.w, F_d, extra)
            jxw, jyw = ca.mtimes(Jx, wv), ca.mtimes(Jy, wv)
            load = Fx * jxw + Fy * jyw                      # generalised force of the object on the finger
            elastic = g.mu_sf * sm.zeta_f(th, g)
            b.add_power("stored", count * sm.finger_strain_energy(th, g))
            k_s, eps = q.k_stop / n, q.eps_stop
            s_hi, s_lo = (th - q.theta_max) / eps, (q.theta_min - th) / eps
            stop = stop_spring(q, th, n)                                   # spring part of the stops
            b.add_power("stored", count * k_s * eps * eps * (exp_ramp_integral(s_hi) + exp_ramp_integral(s_lo)))
            if self.level == "quasi-static":
                p_out = (elastic - load - stop) / A1
                rate = q_in / (n * A1)
                b.der(th, rate)
            else:
                rate = self.rate[k]
                J, damp, fric = q.J_theta / n, q.b_theta / n, q.tau_c / n
                friction = damp * rate + fric * smooth_sign(rate, q.thetadot_s)
                stop_damp = q.b_stop / n * (exp_ramp_slope(s_hi) + exp_ramp_slope(s_lo)) * rate
                b.der(th, rate)
                b.der(rate, (A1 * p_h - elastic + load - friction + stop - stop_damp) / J)
                b.add_power("loss", count * stop_damp * rate)
                flow = flow + count * A1 * rate
                b.add_power("stored", count * 0.5 * J * rate * rate)
                b.add_power("loss", count * friction * rate)
            b.add_power("object", -count * load * rate)   # power the tip delivers to the object/environment
            Fv, Fu = sm.contact_forces(th, Fx, Fy, g)
            margins.append(g.mu_f * Fv - ca.fabs(Fu))
            if k == 0:
                b.output("contact.F_x", Fx, "N", "outward tip force from the object (finger 1)")
                b.output("contact.F_v", Fv, "N", "normal (grasp) force in the tip frame (finger 1)")
                b.output("contact.F_u", Fu, "N", "tangential force in the tip frame (finger 1)")
        margin = margins[0] if len(margins) == 1 else ca.mmin(ca.vertcat(*margins))
        b.output("slip_margin", margin, "N", "friction margin μ_f F_v − |F_u|, worst finger (< 0: slipping)")
        b.output("theta", self.theta_mean, "rad", "mean finger bend angle")
        if len(self.groups) > 1:
            for (count, pre), th in zip(self.groups, self.theta):
                b.output(pre + "angle", th, "rad", "bend angle of " + pre[:-1])
        return p_out if self.level == "quasi-static" else flow
