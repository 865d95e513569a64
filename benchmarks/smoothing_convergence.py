"""Smoothing constants that decide physics, shown converged (issue 24, item 7).

Two smoothing lengths of the drive train change what the gripper does, not only how smoothly it does it:

* the **friction speed scale** ω_s of the smooth Coulomb friction ``T tanh(ω/ω_s)`` of the pump (``pump.omega_s``)
  and of the motor (``motor.omega_s``). At a hold the pump turns only as fast as its leakage needs — 2.35 rad/s at
  60° in 20 °C oil, 0.089 rad/s in −20 °C oil (the viscosity is 35× higher, the leakage 35× lower) — so with
  ω_s = 1 rad/s the cold hold sees only tanh(0.089) ≈ 9 % of the Coulomb friction and its hold current is ~25 %
  low. Measured: the hold current at steady state (``PlantModel.operating_point``) of the unloaded fingers at 60°,
  of the tune's worst corner (20 kg on the weight contact at 80°), and of the disturbance scene's hold (the 2 kg
  ball as a body at 60°, oil=air), in 20 °C and −20 °C oil, as ω_s is halved nine times from 1 rad/s — the
  pump's alone, the motor's alone and both together;
* the **relief valve's rounding** ``relief.dp_rv_s`` of its cracking kink: the softplus lets the valve pass oil
  below cracking (K_rv dp_rv_s ln 2 ≈ 0.7 cm³/s at cracking with 1e4 Pa, as much as the pump's leakage).
  Measured: the unloaded fingers against their joint stop under a constant current (3.8, 3.9, 3.95, 4.0 A, from
  37 kPa below to 39 kPa above cracking), the settled Δp, pump speed and relief flow after 20 s (CVODES,
  rtol 1e-8), as dp_rv_s is halved five times from 1e4 Pa. It also sets how close to cracking a steady hold may
  be: ``operating_point`` refuses Δp above p_crack − 40 dp_rv_s (3.6 MPa at 1e4 Pa).

Each series is judged by the change per halving: *converged* from the first factor after which every further
halving changes the quantity by ≤ TOL = 0.2 % of its finest value. The defaults (rows ``default``) should lie in that
range: ``relief.dp_rv_s`` does (1e3 Pa, lowered from 1e4 Pa by this study); the friction speed scales (1 rad/s) do
at 20 °C but not in −20 °C oil, where the converged range starts at 1/64 rad/s. They were not lowered: with ω_s ≤
0.5 rad/s the steady-state Newton of ``operating_point`` fails at some holds (rows with an empty current), and the
change moves the cold plant the tuner's robust set is built on (the smoothing acts as a viscous damping
(T_c + C_f D_r Δp)/ω_s at the creeping cold hold). Closed loop at the default and at ω_s = 0.01 rad/s in the same
run: ``grasp`` (the motor reverses) in 20 °C oil and ``disturbance`` in −20 °C oil, solve wall time, RK4
right-hand-side count, verdicts.

Run: ``python benchmarks/smoothing_convergence.py`` (project installed; ~1 minute). Writes
``benchmarks/results/smoothing_convergence.csv`` and ``smoothing_convergence.md``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent / "results"
TOL = 2e-3
T_ROOM, T_COLD = 293.15, 253.15
OMEGA_S0 = 1.0                         # [rad/s] the old default of pump.omega_s and motor.omega_s
OMEGA_HALVINGS = 9
DP_RV_S0 = 1e4                         # [Pa] the old default of relief.dp_rv_s
DP_HALVINGS = 5
RELIEF_CURRENTS = (3.8, 3.9, 3.95, 4.0)   # [A]


def _hold_cases():
    """``(name, build(params) -> model, theta [rad])`` of the holds whose current is measured."""
    from hydrogrip import scenes
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    def none(P):
        return PlantModel(Fidelity.named("standard", object="none"), P)

    def worst(P):
        return PlantModel(Fidelity.named("standard", object="weight-contact"), P.with_overrides({"object.m": 20.0}))

    def body(P):
        sc = scenes.get("disturbance")
        a, P2 = scenes.resolve_args(sc, {}, P)
        return scenes.build_model(sc, None, None, P2)

    return (("fingers 60 deg, no object", none, math.radians(60.0)),
            ("20 kg weight contact, 80 deg", worst, math.radians(80.0)),
            ("2 kg ball body, 60 deg (disturbance hold)", body, math.radians(60.0)))


def friction_rows(default_pump: float, default_motor: float) -> list[dict]:
    from hydrogrip.dynamics.errors import SolverError
    from hydrogrip.dynamics.plant import PlantParams

    rows = []
    factors = [2.0 ** -k for k in range(OMEGA_HALVINGS + 1)]
    series = (("pump.omega_s", ("pump.omega_s",)), ("motor.omega_s", ("motor.omega_s",)),
              ("both", ("pump.omega_s", "motor.omega_s")))
    for case, build, th in _hold_cases():
        for T in (T_ROOM, T_COLD):
            for label, names in series:
                values = [(f"{f:g}", OMEGA_S0 * f) for f in factors]
                values.append(("default", None))
                for tag, w in values:
                    over = {"oil.T": T}
                    for n in names:
                        over[n] = w if w is not None else (default_pump if n.startswith("pump") else default_motor)
                    m = build(PlantParams().with_overrides(over))
                    try:
                        x, u = m.operating_point(th)
                        y = m.outputs_at(x, u)
                    except SolverError:          # the steady-state Newton did not converge: recorded as such
                        y = {"motor.current": math.nan, "omega": math.nan, "dp": math.nan}
                    rows.append({"study": "friction", "case": case, "oil_c": round(T - 273.15, 2), "series": label,
                                 "factor": tag, "value": over[names[0]], "unit": "rad/s",
                                 "current_a": float(y["motor.current"]), "omega_rad_s": float(y["omega"]),
                                 "dp_mpa": float(y["dp"]) / 1e6, "relief_cm3_s": None})
    return rows


def relief_rows(default_dp: float) -> list[dict]:
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
    from hydrogrip.dynamics.simulate import SimOptions, simulate

    rows = []
    values = [(f"{2.0 ** -k:g}", DP_RV_S0 * 2.0 ** -k) for k in range(DP_HALVINGS + 1)] + [("default", default_dp)]
    for tag, s in values:
        m = PlantModel(Fidelity.named("standard", object="none"), PlantParams().with_overrides({"relief.dp_rv_s": s}))
        x0, _ = m.rest_state(0.0)
        for i in RELIEF_CURRENTS:
            r = simulate(m, x0, {"i_cmd": [(0.0, 0.0), (0.05, i)]}, 20.0, SimOptions(rtol=1e-8, atol=1e-10, dt_out=0.1))
            f = r.final()
            rows.append({"study": "relief", "case": f"joint stop, {i:g} A", "oil_c": 20.0, "series": "relief.dp_rv_s",
                         "factor": tag, "value": s, "unit": "Pa", "current_a": i, "omega_rad_s": float(f["omega"]),
                         "dp_mpa": float(f["dp"]) / 1e6, "relief_cm3_s": float(f["relief.flow"]) * 1e6})
    return rows


#: [rad/s] a friction speed scale inside the converged range of every hold measured (cold oil included), tried in
#: the closed loop against the default
OMEGA_S_CONVERGED = 0.01


def closed_loop_rows(default_pump: float, default_motor: float) -> list[dict]:
    from hydrogrip import scenes
    from hydrogrip.dynamics.plant import PlantParams

    rows = []
    for scene, T in (("grasp", T_ROOM), ("disturbance", T_COLD)):
        for tag, wp, wm in (("default", default_pump, default_motor),
                            ("converged", OMEGA_S_CONVERGED, OMEGA_S_CONVERGED)):
            P = PlantParams().with_overrides({"oil.T": T, "pump.omega_s": wp, "motor.omega_s": wm})
            scenes.run(scene, params=P, t_end=0.05)                  # compile outside the timing
            t0 = time.perf_counter()
            sr = scenes.run(scene, params=P)
            wall = time.perf_counter() - t0
            st = sr.result.stats
            rows.append({"scene": scene, "oil_c": round(T - 273.15, 2), "omega_s": f"{tag} ({wp:g}, {wm:g} rad/s)",
                         "wall_s": wall, "rhs": st.get("rhs"), "substeps_max": st.get("substeps_max"),
                         "held": sr.metrics.get("held"), "final_current_a": float(sr.result.output("motor.current")[-1]),
                         "max_angle_deviation_deg": sr.metrics.get("max_angle_deviation_deg")})
    return rows


def converged_from(vals: list[float]) -> int | None:
    """Index of the first value after which every further halving changes the series by ≤ TOL of its finest value
    (``None``: not even the last halving is that small)."""
    v = np.asarray(vals, dtype=float)
    d = np.abs(np.diff(v)) / max(abs(v[-1]), 1e-300)
    ok = d <= TOL
    k = len(ok)
    while k > 0 and ok[k - 1]:
        k -= 1
    return None if k == len(ok) else k


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-closed-loop", action="store_true", help="skip the closed-loop cost rows")
    a = ap.parse_args(argv)
    from hydrogrip.dynamics.plant import PlantParams

    D = PlantParams()
    t0 = time.perf_counter()
    rows = friction_rows(D.pump.omega_s, D.motor.omega_s) + relief_rows(D.relief.dp_rv_s)
    loops = [] if a.no_closed_loop else closed_loop_rows(D.pump.omega_s, D.motor.omega_s)
    OUT.mkdir(exist_ok=True)
    with open(OUT / "smoothing_convergence.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    fmt = lambda v: "—" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))  # noqa: E731
    lines = ["# Smoothing constants that decide physics: convergence", "",
             f"`python benchmarks/smoothing_convergence.py` — {time.perf_counter() - t0:.0f} s wall. Defaults: "
             f"pump.omega_s = {D.pump.omega_s:g} rad/s, motor.omega_s = {D.motor.omega_s:g} rad/s, relief.dp_rv_s = "
             f"{D.relief.dp_rv_s:g} Pa. A series is converged from the first factor after which every halving "
             f"changes it by ≤ {TOL:.1%} of its finest value; factors are of the old defaults (1 rad/s, 1e4 Pa).", ""]
    groups = {}
    for r in rows:
        groups.setdefault((r["study"], r["case"], r["oil_c"], r["series"]), []).append(r)
    lines += ["## Verdicts", "", "| study | case | oil [°C] | series | quantity | at the old default | finest | "
              "converged from | default | default − finest |", "|---|---|---|---|---|---|---|---|---|---|"]
    for (study, case, oil, series), rs in groups.items():
        grid = [r for r in rs if r["factor"] != "default"]
        dflt = next(r for r in rs if r["factor"] == "default")
        qty = "current_a" if study == "friction" else "omega_rad_s"
        vals = [r[qty] for r in grid]
        k = converged_from(vals)
        lines.append(f"| {study} | {case} | {oil:g} | {series} | {qty} | {vals[0]:.6g} | {vals[-1]:.6g} | "
                     f"{'not converged' if k is None else grid[k]['factor'] + ' (' + format(grid[k]['value'], 'g') + ')'} "
                     f"| {dflt['value']:g} | {(dflt[qty] - vals[-1]) / vals[-1]:+.2e} |")
    lines += ["", "## Every point", "", "| study | case | oil [°C] | series | factor | value | unit | current [A] | "
              "ω [rad/s] | Δp [MPa] | relief [cm³/s] |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r[k]) for k in ("study", "case", "oil_c", "series", "factor", "value", "unit",
                                                            "current_a", "omega_rad_s", "dp_mpa", "relief_cm3_s")) + " |")
    if loops:
        lines += ["", "## Closed loop at the default friction speed scale and at a converged one (same run, compiled "
                  "code warm)", "",
                  "| scene | oil [°C] | ω_s (pump, motor) | solve wall [s] | RK4 rhs | substeps max | held | final "
                  "current [A] | max angle deviation [deg] |", "|---|---|---|---|---|---|---|---|---|"]
        for r in loops:
            lines.append("| " + " | ".join(fmt(r[k]) for k in ("scene", "oil_c", "omega_s", "wall_s", "rhs",
                                                                "substeps_max", "held", "final_current_a",
                                                                "max_angle_deviation_deg")) + " |")
    (OUT / "smoothing_convergence.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
