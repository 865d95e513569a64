"""The grasped object: its weight, an external vertical force, and a smooth unilateral contact.

Levels
------
``none``
    No object: F_x = F_y = 0.
``weight-contact``
    The object's weight m g plus a downward external force F_d(t) are shared equally by the n
    fingertips (the paper's assumption): ``F_y = (m g + F_d)/n`` on every tip. The object sits on the
    gripper axis; the tip touches its surface at the contact angle θ_c, and the penetration
    ``δ = x_tip(θ_c) − x_tip(θ)`` gives the outward contact force
    ``F_x = k_c ε softplus(δ/ε)`` (smooth, unilateral, C∞). An optional sideways force F_h on finger 1
    (input of the n-finger rung) adds to that finger's F_x.

``body``
    The object as a rigid ball with its own states, touching each pad (:mod:`.ball`): states, laws and
    outputs there.

Port: ``tip`` (see :class:`GraspedObject`); :func:`tip_forces` is the same law for one tip. The object also
defines, per tip, the contact point ``s`` along the last link (1: the tip; the fingers take the force
there) and the normal and tangential forces ``F_n``, ``F_t`` of its contact frame (the friction margins
μ_f F_n ± F_t): at ``none`` and ``weight-contact`` the paper's tip frame, F_v and F_u (eq. (29)).

Outputs per finger: the tip-frame forces F_v, F_u and the friction margin μ_f F_v − |F_u| [N]
(negative = slipping; eq. (29)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import static_model as sm
from ..parameters import ParamSet, param
from . import ball
from .interfaces import Component, Port
from .limits import softplus

__all__ = ["LEVELS", "ObjectParams", "tip_forces", "GraspedObject"]

LEVELS = ("none", "weight-contact", "body")


@dataclass(frozen=True)
class ObjectParams(ParamSet):
    """Object and contact (defaults: the paper's 2 kg medicine ball, an assumed contact)."""

    m: float = param(2.0, "kg", 0.0, 1000.0, "object mass", "paper: 2 kg medicine ball (closed-loop test)")
    theta_c: float = param(math.radians(45.0), "rad", 0.0, math.pi, "total bend angle at which the tips touch the object",
                           "assumed (object size)", estimate=True)
    k_c: float = param(3e4, "N/m", 1.0, 1e8, "contact stiffness of tip and object surface", "estimate", estimate=True)
    eps_c: float = param(2e-4, "m", 1e-7, 1e-2, "smoothing length of the unilateral contact", "numerics: smoothing", lo_open=True)


def tip_forces(level: str, q, g, theta, w, F_d, F_extra=0.0):
    """Forces of the object on one fingertip at total bend θ: returns (F_x, F_y, x, y, Jx, Jy)."""
    x, y, Jx, Jy = sm.tip_kinematics(theta, w, g)
    if level == "none":
        return 0.0 + F_extra, 0.0, x, y, Jx, Jy
    xc, _, _, _ = sm.tip_kinematics(q.theta_c, w, g)
    Fx = q.k_c * q.eps_c * softplus((xc - x) / q.eps_c) + F_extra
    Fy = (q.m * g.g + F_d) / g.n
    return Fx, Fy, x, y, Jx, Jy


class GraspedObject(Component):
    """Port ``tip`` (one entry per finger group, sized by the fingers it is connected to): reads the tips'
    bend and position, defines the forces of the object on them. Inputs ``F_d`` [N] (external downward
    force on the object) and, with more than one tip (n-finger rung), ``F_h`` [N] (sideways push on
    finger 1's tip)."""

    LEVELS = LEVELS
    USES = {"none": (), "weight-contact": ("m", "theta_c", "k_c", "eps_c"), "body": ("m",)}
    #: the weight's share per tip and the tip position at contact (finger geometry of Table 1)
    GRIPPER = ("n", "g", "n_s", "theta0", "l0", "base_link_fraction", "link_fraction", "contact_fraction", "tilt_sign")
    PARAMS = {"ball": ball.BallParams}

    def ports(self):
        return {"tip": Port("tip", size=None, description="the fingertips")}

    def build(self, c):
        q = c.params("object", *self.USES[self.level])
        tip = c.port("tip")
        k = c.port_size("tip")
        F_d = c.input("F_d", "N", "external downward force on the object", 0.0, -1e5, 1e5)
        F_h = c.input("F_h", "N", "sideways (outward) force on finger 1's tip", 0.0, -1e5, 1e5) if k > 1 else None
        extra = [F_h if (F_h is not None and j == 0) else 0.0 for j in range(k)]
        if self.level == "body":
            ball.build_body(c, self.plant_params.w, q.m, F_d, F_h, tip, k)
            return
        if self.level == "none":
            Fx, Fy = [0.0 + e for e in extra], [0.0] * k
        else:
            g = c.params("gripper", *self.GRIPPER)
            xc, _, _, _ = sm.tip_kinematics(q.theta_c, self.plant_params.w, g)
            Fx = [q.k_c * q.eps_c * softplus((xc - tip.x[j]) / q.eps_c) + extra[j] for j in range(k)]
            Fy = [(q.m * g.g + F_d) / g.n] * k
        c.define("tip", "F_x", Fx)
        c.define("tip", "F_y", Fy)
        c.define("tip", "s", [1.0] * k)
        # the paper's tip frame: F_v = F_x cos α + F_y sin α, F_u = F_x sin α − F_y cos α, α = θ + s θ0
        ga = c.params("gripper", "theta0", "tip_angle_sign")
        frame = [sm.contact_forces(tip.theta[j], Fx[j], Fy[j], ga) for j in range(k)]
        c.define("tip", "F_n", [f[0] for f in frame])
        c.define("tip", "F_t", [f[1] for f in frame])
