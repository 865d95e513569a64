"""``hydrogrip static``: the paper's static model at one operating point (θ, P[, m]).

Evaluates, for the chosen parameter set and joint weights w,

* the free-bending pressure f(θ) (eq. (26)), the pump pressure that holds the fingers at θ
  with no object;
* the payload window [m_low, m_high] at (θ, P): the masses for which the contact force F_x that solves
  the balance equation (eq. (25)) satisfies the friction condition
  −μ_f F_v ≤ F_u ≤ μ_f F_v (eq. (29)); m_high is the maximum payload;
* with ``--mass-kg``: the grasp window [P_low, P_high] (pressures that hold m at θ), and at (θ, P, m) the
  contact force F_x, the tip-frame forces F_v (grasp force) and F_u, and the friction margin
  μ_f F_v − |F_u| (≥ 0: the object is held).

SI inside; the flags and the output use deg, MPa, kg and N.
"""

from __future__ import annotations

import argparse
import json
import math

from hydrogrip.dynamics.quantities import QUANTITIES, domain_warnings

__all__ = ["FLAGS", "check_range", "register", "evaluate", "format_table", "run"]

#: the operating-point flags and their quantities (units and valid ranges: dynamics/quantities.py)
FLAGS = {"--angle-deg": QUANTITIES["theta_grasp"], "--pressure-mpa": QUANTITIES["pressure"],
         "--mass-kg": QUANTITIES["mass"]}


def check_range(flag: str, value: float) -> float:
    """``value`` (in the flag's display unit) in SI if it lies in the flag's range, else :class:`InputError`
    naming the flag, the quantity, its unit and its valid range."""
    return FLAGS[flag].check_display(value, flag)


def register(subparsers) -> None:
    """Add the ``static`` sub-command."""
    p = subparsers.add_parser(
        "static",
        help="static model at one (θ, P[, m]): f(θ), payload window, grasp window, friction margin",
        description="The paper's static model (Yamamoto et al. 2026, section 2) at one operating point: "
                    "the free-bending pressure f(θ), the payload window [m_low, m_high] at (θ, P) "
                    "(m_high = maximum payload), and with --mass-kg the grasp window [P_low, P_high] "
                    "and the contact forces and friction margin at (θ, P, m).",
        epilog="JSON output (--json): one object; masses in kg, pressures in MPa, forces in N, angles in "
               "deg (the unit is the key's suffix). A window is [low, high] or null when empty; a high "
               "end of null means unbounded (then max_payload_kg is null and max_payload_unbounded true). Exit code 2 on invalid input.",
    )
    p.add_argument("--angle-deg", type=FLAGS["--angle-deg"].argtype("--angle-deg"), required=True, metavar="DEG",
                   help=FLAGS["--angle-deg"].help())
    p.add_argument("--pressure-mpa", type=FLAGS["--pressure-mpa"].argtype("--pressure-mpa"), required=True,
                   metavar="MPA", help=FLAGS["--pressure-mpa"].help() + " (P = p_high − p_low; the static model "
                   "was checked against FEM up to 4 MPa: above, the result carries a warning)")
    p.add_argument("--mass-kg", type=FLAGS["--mass-kg"].argtype("--mass-kg"), default=None, metavar="KG",
                   help=FLAGS["--mass-kg"].help() + "; adds the grasp window, contact forces and friction margin")
    p.add_argument("--w", default="fem", metavar="W",
                   help="joint weights w (Δθ_i = w_i Δθ, Σw = 1): 'fem' (−0.2, 0, 0.1, 0.3, 0.8; "
                        "default), 'uniform', or n_s comma-separated numbers (write --w=-0.2,0,... "
                        "when the first is negative)")
    p.add_argument("--params", default="paper", metavar="SET",
                   help="parameter set: 'paper' (a = 5 mm, b = 4 mm; default; alias 'default'), 'table1' "
                        "(a = 4 mm, b = 5 mm as printed), or a .toml/.json parameter file (the format of "
                        "every command: set, w, [gripper] … tables; values with units)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=run)


def _num(x):
    """A float for JSON: None for NaN; ±inf is not valid JSON and is returned as None as well."""
    x = float(x)
    return x if math.isfinite(x) else None


def _window(lo, hi, scale=1.0):
    """[low, high] in display units, None if empty (NaN), high None if unbounded."""
    lo, hi = float(lo), float(hi)
    if math.isnan(lo) or math.isnan(hi):
        return None
    return [lo / scale, _num(hi / scale)]


def evaluate(angle_deg: float, pressure_mpa: float, mass_kg=None, w="fem", params="paper") -> dict:
    """The static model at one operating point, as a dict in display units (deg, MPa, kg, N).

    Parameters
    ----------
    angle_deg : float
        Bend angle θ [deg], 0 < θ ≤ 180.
    pressure_mpa : float
        Pump differential pressure P [MPa], 0 ≤ P ≤ 20.
    mass_kg : float or None
        Object mass m [kg], 0 ≤ m ≤ 1000; None for no object.
    w : str or sequence
        Joint weights (see :func:`hydrogrip.dynamics.static_model.joint_weights`).
    params : str
        Parameter set name or file.

    Returns
    -------
    dict
        Keys carry their unit as a suffix (``_deg``, ``_mpa``, ``_kg``, ``_n``).

    Raises
    ------
    InputError
        An input is outside its valid range (the message names the flag, its unit and range).
    """
    check_range("--angle-deg", angle_deg)
    check_range("--pressure-mpa", pressure_mpa)
    if mass_kg is not None:
        check_range("--mass-kg", mass_kg)
    from hydrogrip.dynamics.static_model import StaticModel, tip_angle  # heavy import (CasADi)

    model = StaticModel(params, w)
    th = math.radians(angle_deg)
    P = pressure_mpa * 1e6
    lo, hi = model.payload_window(P, th)
    out = {
        "params": params if isinstance(params, str) else "custom",
        "w": [float(x) for x in model.w],
        "angle_deg": angle_deg,
        "pressure_mpa": pressure_mpa,
        "mass_kg": mass_kg,
        "tip_angle_deg": math.degrees(float(tip_angle(th, model.params))),
        "free_bending_pressure_mpa": float(model.f(th)) / 1e6,
        "max_payload_kg": _num(hi),
        "max_payload_unbounded": bool(math.isinf(float(hi))),
        "payload_window_kg": _window(lo, hi),
    }
    if mass_kg is not None:
        q = model.params
        plo, phi = model.grasp_window(mass_kg, th)
        Fx = float(model.contact_force(th, mass_kg, P))
        Fy = mass_kg * q.g / q.n
        al = float(tip_angle(th, q))
        margin = float(model.friction_margin(th, mass_kg, Fx))
        out.update({
            "grasp_window_mpa": _window(plo, phi, 1e6),
            "contact_force_n": Fx,
            "vertical_tip_force_n": Fy,
            "normal_force_n": float(model.normal_force(th, mass_kg, Fx)),
            "tangential_force_n": Fx * math.sin(al) - Fy * math.cos(al),
            "friction_margin_n": margin,
            "holds": bool(margin >= 0.0),
        })
    # results outside the validated domain are computed, and say so
    out["warnings"] = domain_warnings(pressure=P, friction_margin=out.get("friction_margin_n"))
    return out


def _fmt(x, digits=4):
    return "—" if x is None else f"{x:.{digits}g}"


def _fmt_window(win, unit):
    if win is None:
        return "none"
    hi = "∞" if win[1] is None else _fmt(win[1])
    return f"{_fmt(win[0])} … {hi} {unit}"


def format_table(r: dict) -> str:
    """A short human-readable table of :func:`evaluate`'s result, units on every line."""
    w = ", ".join(f"{x:g}" for x in r["w"])
    rows = [
        ("parameter set", r["params"], ""),
        ("joint weights w", f"({w})", ""),
        ("bend angle θ", _fmt(r["angle_deg"]), "deg"),
        ("tip angle α = θ + θ0", _fmt(r["tip_angle_deg"]), "deg"),
        ("pump pressure P", _fmt(r["pressure_mpa"]), "MPa"),
        ("free-bending pressure f(θ)", _fmt(r["free_bending_pressure_mpa"]), "MPa"),
        ("payload window [m_low, m_high]", _fmt_window(r["payload_window_kg"], "kg"), ""),
        ("max payload m_high", "∞ (unbounded)" if r["max_payload_unbounded"] else _fmt(r["max_payload_kg"]),
         "" if r["max_payload_unbounded"] else "kg"),
    ]
    if r["mass_kg"] is not None:
        rows += [
            ("object mass m", _fmt(r["mass_kg"]), "kg"),
            ("grasp window [P_low, P_high]", _fmt_window(r["grasp_window_mpa"], "MPa"), ""),
            ("contact force F_x", _fmt(r["contact_force_n"]), "N"),
            ("grasp force F_v", _fmt(r["normal_force_n"]), "N"),
            ("tangential force F_u", _fmt(r["tangential_force_n"]), "N"),
            ("friction margin μ_f F_v − |F_u|", _fmt(r["friction_margin_n"]), "N"),
            ("held without slip", "yes" if r["holds"] else "no", ""),
        ]
    width = max(len(name) for name, _, _ in rows)
    return "\n".join(f"{name:<{width}}  {val} {unit}".rstrip() for name, val, unit in rows)


def run(args: argparse.Namespace) -> int:
    """Handler of ``hydrogrip static``."""
    r = evaluate(args.angle_deg, args.pressure_mpa, args.mass_kg, args.w, args.params)
    if args.json:
        print(json.dumps(r, allow_nan=False))
    else:
        print(format_table(r))
        for w in r["warnings"]:
            print(f"warning: {w}")
    return 0
