"""Smooth laws for the plant's physical limits: one place for the regularised ramps and clips.

Every limit of the plant (drive voltage, relief valve, vapour floor, joint stops) is a kink in the
physics; the solvers need it smooth. The regularising lengths here are numerics, never physics:
each law converges to its hard limit as its length ``eps`` shrinks (tests/dynamics/test_limits.py).
Three forms, chosen by what the law needs:

``soft_clip(v, lo, hi, eps)``
    ``v − eps·softplus((v − hi)/eps) + eps·softplus((lo − v)/eps)``: within ``eps·ln 2`` of
    ``clip(v, lo, hi)``, strictly inside ``(lo, hi)``, and equal to ``v`` to machine precision more
    than ~40 ``eps`` inside the band (exponential tail). Used where no energy integral is needed
    (the drive's voltage).
``exp_ramp(s)``, ``exp_ramp_integral(s)``
    ``h(s) = exp(min(s, 0)) + max(s, 0)``: C¹, ``h → 0`` exponentially for ``s → −∞`` and
    ``h = 1 + s`` for ``s ≥ 0``; its integral ``H(s) = exp(min(s, 0)) + max(s, 0)²/2 + max(s, 0)``
    is elementary, so a spring law ``k ε h(z/ε)`` has the stored energy ``k ε² H(z/ε)`` (the joint
    stops). The force at zero penetration is ``k ε`` and vanishes as ``ε → 0``.
``sqrt_ramp(z, eps)``, ``sqrt_ramp_integral(z, eps)``
    ``r(z) = (z + √(z² + ε²))/2``: smooth max(z, 0) with an algebraic tail ``ε²/(4|z|)``; its
    integral is elementary, which the vapour floor of the oil law needs (its stored energy is
    ``∫ p dG`` with a nonlinear ``G`` at the entrained-air level).

All functions accept CasADi symbols and plain floats (then they return CasADi DM scalars; use
``float(...)``).
"""

from __future__ import annotations

import casadi as ca

__all__ = ["softplus", "soft_clip", "exp_ramp", "exp_ramp_slope", "exp_ramp_integral", "sqrt_ramp",
           "sqrt_ramp_integral", "smooth_floor"]


def softplus(z):
    """Smooth max(z, 0): log(1 + e^z), written to avoid overflow (C∞ in z; dimensionless).

    The one definition in the package: the soft clip below, the relief valve's cracking law and the
    weight contact's penalty call it."""
    return ca.fmax(z, 0) + ca.log1p(ca.exp(-ca.fabs(z)))


def soft_clip(v, lo, hi, eps):
    """Smooth clamp of ``v`` to ``[lo, hi]`` with rounding length ``eps`` (same unit as ``v``)."""
    return v - eps * softplus((v - hi) / eps) + eps * softplus((lo - v) / eps)


def exp_ramp(s):
    """C¹ ramp ``exp(min(s, 0)) + max(s, 0)`` (dimensionless)."""
    return ca.exp(ca.fmin(s, 0)) + ca.fmax(s, 0)


def exp_ramp_slope(s):
    """Derivative of :func:`exp_ramp`: ``exp(min(s, 0))`` ∈ (0, 1]."""
    return ca.exp(ca.fmin(s, 0))


def exp_ramp_integral(s):
    """``∫_{−∞}^{s} exp_ramp``: ``exp(min(s, 0)) + max(s, 0)²/2 + max(s, 0)``."""
    sp = ca.fmax(s, 0)
    return ca.exp(ca.fmin(s, 0)) + 0.5 * sp * sp + sp


def sqrt_ramp(z, eps):
    """Smooth max(z, 0): ``(z + √(z² + ε²))/2``."""
    return 0.5 * (z + ca.sqrt(z * z + eps * eps))


def sqrt_ramp_integral(z, eps):
    """Antiderivative of :func:`sqrt_ramp` in z: ``z²/4 + (z √(z² + ε²) + ε² asinh(z/ε))/4``."""
    s = ca.sqrt(z * z + eps * eps)
    return 0.25 * z * z + 0.25 * (z * s + eps * eps * ca.asinh(z / eps))


def smooth_floor(p, floor, eps):
    """Smooth max(p, floor) = ``floor + r(p − floor)`` ≥ max(p, floor) (sqrt ramp, length ``eps``)."""
    return floor + sqrt_ramp(p - floor, eps)
