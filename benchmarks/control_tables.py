"""The tables of docs/control.md, written from commands (``python benchmarks/control_tables.py --help``).

Each cell is a number a command prints; the table says which command. Two kinds of rows:

* **cheap** rows — the closed-loop scenes (``hydrogrip simulate disturbance|step`` with the column's law, ideal and
  noisy sensors, seed 0): a few seconds each; ``tests/controllers/test_control_tables.py`` re-runs them and
  compares them with the recorded figures, so a changed default fails a test instead of leaving an old number;
* **expensive** rows — the worst margins and the linear current noise of each law over the tuner's default
  robust set with the noisy sensors (python-control at every point, ``controllers.tuning.verify_design``):
  minutes per column, re-run by ``--all`` only.

``--write`` runs the cheap rows (and with ``--all`` the expensive ones), records every figure at full precision in
``benchmarks/results/control_tables.json`` and rewrites the tables between the markers of docs/control.md;
``--check`` re-runs the cheap rows and exits 1 when one differs from the record by more than its tolerance.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
RECORD = os.path.join(HERE, "results", "control_tables.json")
DOC = os.path.join(ROOT, "docs", "control.md")
BEGIN, END = "<!-- control_tables: begin (written by benchmarks/control_tables.py --write; do not edit) -->", \
    "<!-- control_tables: end -->"

#: relative tolerance of a re-run cheap figure against the record (the runs are deterministic: seed 0, the same
#: compiled loop; 1e-6 absorbs the last bits of a different machine's libm)
RTOL, ATOL = 1e-6, 1e-9


def columns() -> dict:
    """The laws compared: scene arguments of each column (the structures of docs/control.md)."""
    from hydrogrip.closed_loop import FIXED_OIL_TUNED, PAPER_LAW, STRUCTURE, TEMPERATURE_TUNED, TUNED

    # A and B keep the pressure loop the fixed-oil tune gave them (their columns compare the outer structure)
    return {
        "A": dict(PAPER_LAW, kp_p=FIXED_OIL_TUNED["kp_p"], ki_p=FIXED_OIL_TUNED["ki_p"]),
        "B": dict(kp=7.5e4, ki=4.71e4, kp_p=FIXED_OIL_TUNED["kp_p"], ki_p=FIXED_OIL_TUNED["ki_p"], load_ff=1.0,
                  k_speed=0.0),
        "C": dict(TUNED, **STRUCTURE),
        "C-fixed-oil": dict(FIXED_OIL_TUNED, **STRUCTURE),
        "C-T": dict(TEMPERATURE_TUNED, **STRUCTURE),
    }


HEADERS = {"A": "A `pressure` (paper law)", "B": "B `load-ff`, no speed feedback",
           "C": "**C** default (`tune --component sensors=noisy`)",
           "C-fixed-oil": "C, former default (`tune --robust fixed-oil`)",
           "C-T": "C from `tune` (ideal sensors, oil.T −20…120 °C in the set)"}
#: columns whose expensive rows are not computed (B: no speed feedback, its current break has no margin at all)
NO_EXPENSIVE = ("B",)

#: cheap rows: (key, label, scene, sensors, metric, format); ``sensors`` None = the scene's default level
CHEAP = (
    ("dip_ideal", "push: max dip [deg], scene's sensors", "disturbance", None, "max_angle_deviation_deg", "{:.3f}"),
    ("back02_ideal", "push: back within 0.2° after [s]", "disturbance", None, "recovery_time_fine_s", "{:.3g}"),
    ("dip_noisy", "push: max dip of the true angle [deg], noisy sensors", "disturbance", "noisy",
     "max_angle_deviation_deg", "{:.3f}"),
    ("back02_noisy", "push: back within 0.2° after [s], noisy", "disturbance", "noisy", "recovery_time_fine_s", "{:.3g}"),
    ("i_noise", "hold: current noise rms [A], noisy", "disturbance", "noisy", "current_noise_rms_a", "{:.3f}"),
    ("i_noise_pct", "hold: current noise [% of the hold current], noisy", "disturbance", "noisy", "current_noise_pct",
     "{:.1f}"),
    ("p_noise", "hold: P_ref noise rms [MPa], noisy", "disturbance", "noisy", "p_ref_noise_rms_mpa", "{:.4f}"),
    ("step_os", "step 60° → 65°: overshoot [%], scene's sensors (lag)", "step", None, "overshoot_pct", "{:.2f}"),
    ("step_slip", "step: slide of the ball along the pads [mm], lag", "step", None, "slip_mm", "{:.3f}"),
    ("step_os_noisy", "step 60° → 65°: overshoot [%], noisy", "step", "noisy", "overshoot_pct", "{:.2f}"),
    ("step_slip_noisy", "step: slide of the ball along the pads [mm], noisy", "step", "noisy", "slip_mm", "{:.3f}"),
    ("step_settle_noisy", "step: settling time into 2 % [s], noisy", "step", "noisy", "settling_time_s", "{:.3g}"),
    ("step_v", "step: peak drive voltage [V], noisy", "step", "noisy", "peak_voltage_v", "{:.2f}"),
    ("step75_slip", "former step 60° → 75°: slide of the ball [mm], lag", "step75", None, "slip_mm", "{:.2f}"),
    ("step75_onset", "former step: θ where the pads reach the friction cone [deg]", "step75", None,
     "cone_onset_deg", "{:.1f}"),
)

#: scenes of the cheap rows run with other arguments than their defaults: name → (scene, arguments, flags)
VARIANTS = {"step75": ("step", {"theta_ref": math.radians(75.0)}, "--theta-ref-deg 75")}


def cone_onset_deg(run) -> float | None:
    """θ [deg] at the first sample where the worst pad's slide margin μ_s F_n + F_t is within 1 % of μ_s F_n (the
    pad's tangential load on Coulomb's cone: the ball starts to slide); None if it never gets there."""
    import numpy as np

    res = run.result
    cone = run.model.params.gripper.mu_f * res.output("contact.F_n")
    on = np.nonzero(res.output("contact.margin_slide") <= 0.01 * cone)[0]
    return float(math.degrees(res.output("theta")[on[0]])) if on.size else None

#: expensive rows: (key, label, verified key, format)
EXPENSIVE = (
    ("pm", "angle loop worst PM [deg], noisy sensors, default set", "phase_margin_deg", "{:.1f}"),
    ("gm", "angle loop worst GM [dB]", "gain_margin_db", "{:.1f}"),
    ("ppm", "current-break loop worst PM [deg]", "pressure_phase_margin_deg", "{:.1f}"),
    ("pgm", "current-break loop worst GM [dB]", "pressure_gain_margin_db", "{:.1f}"),
    ("lin_noise", "linear current noise, worst [% of the hold]", "linear_current_noise_pct", "{:.1f}"),
    ("radius", "largest closed-loop |pole|", "max_pole_radius", "{:.6f}"),
)


def scene_args(col: dict) -> dict:
    return {k: v for k, v in col.items()}


def command(scene: str, col: dict, sensors: str | None) -> str:
    """The ``hydrogrip simulate`` command line of one cheap cell."""
    flags = {"kp": "--kp", "ki": "--ki", "kp_p": "--pressure-kp", "ki_p": "--pressure-ki", "load_ff": "--load-ff",
             "k_speed": "--speed-feedback-nms-per-rad"}
    parts = [f"hydrogrip simulate {scene} --json --seed 0"] + [f"{flags[k]} {v:g}" for k, v in col.items()]
    if sensors:
        from hydrogrip import scenes

        ov = dict(x.split("=") for x in (scenes.get(scene).default_overrides or "").split(",") if x)
        ov["sensors"] = sensors
        parts.append("--component " + " --component ".join(f"{k}={v}" for k, v in ov.items()))
    return " ".join(parts)


def run_cheap(keys=None) -> dict:
    """The cheap rows: ``{column: {row key: value}}`` (SI as the metrics give them)."""
    from hydrogrip import scenes

    out: dict = {}
    cache: dict = {}
    for cname, col in columns().items():
        out[cname] = {}
        for key, _, scene, sensors, metric, _ in CHEAP:
            if keys is not None and key not in keys:
                continue
            ck = (cname, scene, sensors)
            if ck not in cache:
                name, extra = (VARIANTS[scene][0], VARIANTS[scene][1]) if scene in VARIANTS else (scene, {})
                ov = None
                if sensors:
                    ov = dict(x.split("=") for x in (scenes.get(name).default_overrides or "").split(",") if x)
                    ov["sensors"] = sensors
                r = scenes.run(name, overrides=ov, seed=0, **dict(scene_args(col), **extra))
                cache[ck] = dict(r.metrics, cone_onset_deg=cone_onset_deg(r) if scene in VARIANTS else None)
            v = cache[ck].get(metric)
            out[cname][key] = None if v is None else float(v)
    return out


def run_expensive() -> dict:
    """The expensive rows: verify_design of each column's law over the default robust set, noisy sensors."""
    from hydrogrip.controllers.control_law import AngleGains, ControllerParams, PressureGains
    from hydrogrip.controllers.tuning import (LoopDesign, RobustSet, Specs, TuneResult, plant_points, verify_design)
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    import numpy as np

    model = PlantModel(Fidelity.named("standard", "sensors=noisy", object="weight-contact"))
    out = {}
    for cname, col in columns().items():
        if cname in NO_EXPENSIVE:
            continue
        structure = "load-ff" if col.get("load_ff", 0.0) >= 0.5 else "pressure"
        cp = ControllerParams(k_speed=float(col.get("k_speed", 0.0)))
        d = lambda kp, ki: LoopDesign(kp, ki, float("nan"), float("nan"), float("nan"), (0.0, 0.0), True)  # noqa: E731
        res = TuneResult(d(col["kp"], col["ki"]), d(col["kp_p"], col["ki_p"]), None, Specs(current_noise_pct=10.0),
                         1000.0, 0, [], structure=structure, params=cp)
        ctrl = res.controller(model)
        f = np.logspace(-3, math.log10(0.999 / (2 * ctrl.dt)), 600)
        pts, _ = plant_points(model, ctrl, RobustSet(), f)
        v, _ = verify_design(model, res, pts, f)
        out[cname] = {key: float(v[vk]) for key, _, vk, _ in EXPENSIVE if vk in v}
        out[cname]["worst_point"] = v["worst_point"]
        print(f"  {cname}: {out[cname]}", file=sys.stderr)
    return out


#: the slow-mode computation: modes slower than this time constant [s] are listed
SLOW_TAU_S = 5.0


def slow_modes(name: str = "C", theta_deg: float = 60.0, mass_kg: float = 2.0, push_n: float = 20.0,
               push_s: float = 1.0) -> dict:
    """The slow closed-loop modes of a column's law (issue 26 item 6), on the tuner's plant (standard rung,
    weight-contact object, noisy sensors) at (θ, m), with the law's pressure integrator and without it (K_ip = 0).

    For each closed-loop pole λ of ``linearize.loops(...).closed`` with τ = −T/ln|λ| > :data:`SLOW_TAU_S`: τ [s],
    |λ| and its modal share of θ [deg], i_cmd [A] and Δp [Pa] at the end of a ``push_n`` [N] push lasting
    ``push_s`` [s] from rest, ``(C v)(wᴴ B)/(wᴴ v) · F · Σ_{k<n} λᵏ`` with v, w the right and left eigenvectors
    (scipy.linalg.eig). With K_ip = 0 the pressure integrator z_p is frozen: its eigenvalue 1 has a residue of
    exactly zero (uncontrollable) and is left out. Also the angle PI's zero, τ_i = K_P/K_I [s], and the largest θ
    deviation of the linear loop under that push [deg] (``control.forced_response``, 3 s)."""
    import numpy as np
    import scipy.linalg
    import control

    from hydrogrip.controllers.control_law import AngleGains, Controller, ControllerParams, PressureGains
    from hydrogrip.controllers.linearize import loops
    from hydrogrip.dynamics.plant import Fidelity, PlantModel

    col = columns()[name]
    model = PlantModel(Fidelity.named("standard", "sensors=noisy", object="weight-contact"))
    th = math.radians(theta_deg)
    p = model.p_nominal.copy()
    p[model.index("p", "object.m")] = mass_kg
    out = {"law": name, "theta_deg": theta_deg, "mass_kg": mass_kg, "push_n": push_n, "push_s": push_s,
           "pi_zero_tau_s": col["kp"] / col["ki"]}
    # the nonlinear dip on the same plant (as tune's nonlinear_dip_same_plant_deg): the linear model has the hinge
    # friction linearised at rest (the slope of its smooth tanh at θ̇ = 0), the nonlinear one saturates
    from hydrogrip import scenes

    nl = scenes.run("disturbance", fidelity=model.fidelity, seed=0, mass=mass_kg, theta_ref=th, push=push_n,
                    push_duration=push_s, **col).metrics
    out["nonlinear_dip_same_plant_deg"] = float(nl["max_angle_deviation_deg"])
    for label, kip in (("with_z_p", col["ki_p"]), ("without_z_p", 0.0)):
        ctrl = Controller(model, AngleGains(kp=col["kp"], ki=col["ki"]), PressureGains(kp=col["kp_p"], ki=kip),
                          ControllerParams(k_speed=col["k_speed"]), structure="load-ff")
        cl = loops(model, ctrl, th, p=p).closed
        dt = ctrl.dt
        A, B, C = (np.asarray(M, dtype=float) for M in (cl.A, cl.B, cl.C))
        lam, W, V = scipy.linalg.eig(A, left=True, right=True)
        iF = list(cl.input_labels).index("F_d")
        outs = list(cl.output_labels)
        n = int(round(push_s / dt))
        modes, live, total = [], [], 0.0
        for j in np.argsort(-np.abs(lam)):
            v, w = V[:, j], W[:, j]
            gain = (np.conj(w) @ B[:, iF]) / (np.conj(w) @ v)
            if gain == 0.0:            # uncontrollable from the push (the frozen z_p)
                continue
            share = (C @ v) * gain * push_n * (1.0 - lam[j] ** n) / (1.0 - lam[j])
            total = total + share[outs.index("theta")]
            r = float(abs(lam[j]))
            live.append(r)
            if r == 0.0 or -dt / math.log(r) <= SLOW_TAU_S:
                continue
            modes.append({"abs_z": r, "tau_s": -dt / math.log(r),
                          "theta_deg": float(math.degrees(abs(share[outs.index("theta")]))),
                          "i_cmd_a": float(abs(share[outs.index(model.actuator)])),
                          "dp_pa": float(abs(share[outs.index("dp")]))})
        T = np.arange(int(round(3.0 / dt))) * dt
        U = np.zeros((len(cl.input_labels), len(T)))
        U[iF, 1:1 + n] = push_n
        y = np.asarray(control.forced_response(cl, T=T, U=U).outputs)[outs.index("theta")]
        # the modes' θ shares summed over every mode against the time-stepped response at the push's end
        out[label] = {"ki_p": kip, "modes": modes, "linear_dip_deg": float(math.degrees(np.max(np.abs(y)))),
                      "largest_abs_z": max(live), "slowest_tau_s": -dt / math.log(max(live)),
                      "modal_sum_theta_deg": float(math.degrees(np.real(total))),
                      "forced_theta_at_push_end_deg": float(math.degrees(y[n + 1]))}
    return out


#: the laws whose slow modes the page lists
SLOW_LAWS = ("C", "C-fixed-oil")


def run_slow() -> dict:
    return {c: slow_modes(c) for c in SLOW_LAWS}


def _flat(d, prefix=""):
    """``{"a/b/0/c": number}`` of a nested record (the slow-mode figures, compared like the cheap rows)."""
    out = {}
    items = d.items() if isinstance(d, dict) else enumerate(d)
    for k, v in items:
        key = f"{prefix}{k}"
        if isinstance(v, (dict, list)):
            out.update(_flat(v, key + "/"))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = float(v)
    return out


def render(record: dict) -> str:
    """The markdown of the tables from a record."""
    cols = list(columns())
    lines = [BEGIN, "", "| | " + " | ".join(HEADERS[c] for c in cols) + " |", "|---|" + "---|" * len(cols)]
    gains = record.get("gains", {})
    lines.append("| gains K_P [Pa/rad], K_I [Pa/(rad·s)] | " + " | ".join(
        f"{gains[c]['kp']:.3g}, {gains[c]['ki']:.3g}" for c in cols) + " |")

    def cell(v, fmt):
        if v is None:
            return "—"
        if isinstance(v, float) and math.isinf(v):
            return "never"
        return fmt.format(v)

    for key, label, *_rest in CHEAP:
        fmt = _rest[-1]
        lines.append(f"| {label} | " + " | ".join(cell(record["cheap"][c].get(key), fmt) for c in cols) + " |")
    exp = record.get("expensive")
    if exp:
        for key, label, _, fmt in EXPENSIVE:
            lines.append(f"| {label} | " + " | ".join(cell(exp.get(c, {}).get(key), fmt) for c in cols) + " |")
    lines += ["", "Commands (seed 0; the cheap rows, re-run by `tests/controllers/test_control_tables.py`):", ""]
    for c in cols:
        col = columns()[c]
        lines.append(f"* {c}: `{command('disturbance', col, 'noisy')}` (and `step`, `step {VARIANTS['step75'][2]}`, "
                     "and without `--component` for the scene's sensors)")
    lines += ["", "Expensive rows: `python benchmarks/control_tables.py --write --all` (`verify_design` over "
              "`RobustSet()` with `sensors=noisy`, python-control at every point).", ""]
    slow = record.get("slow_modes")
    if slow:
        first = next(iter(slow.values()))
        lines += [f"Slow closed-loop modes (τ > {SLOW_TAU_S:g} s) at ({first['theta_deg']:g}°, {first['mass_kg']:g} kg), "
                  "tuner's plant (standard rung, weight-contact, noisy sensors), and each mode's share at the end of "
                  f"the {first['push_n']:g} N, {first['push_s']:g} s push (`control_tables.slow_modes`: residues "
                  "of `linearize.loops(...).closed` from its left and right eigenvectors; their sum over every mode "
                  "equals the time-stepped response at that sample, column \"check\"):", "",
                  "| law | pressure integrator K_ip [A/(Pa·s)] | angle PI zero K_P/K_I [s] | mode τ [s] (\\|z\\|) "
                  "| θ share [deg] | i_cmd share [A] | Δp share [Pa] | slowest τ [s] | linear push dip [deg] "
                  "| nonlinear dip, same plant [deg] | check: Σ modes / time-stepped θ at the push's end [deg] |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        for law, rec in slow.items():
            for label in ("with_z_p", "without_z_p"):
                r = rec[label]
                ms = r["modes"]
                lines.append(
                    f"| {law} | {r['ki_p']:.3g} | {rec['pi_zero_tau_s']:.3g} | "
                    + ("; ".join(f"{m['tau_s']:.3g} ({m['abs_z']:.7f})" for m in ms) or "none") + " | "
                    + ("; ".join(f"{m['theta_deg']:.2g}" for m in ms) or "—") + " | "
                    + ("; ".join(f"{m['i_cmd_a']:.2g}" for m in ms) or "—") + " | "
                    + ("; ".join(f"{m['dp_pa']:.2g}" for m in ms) or "—") + " | "
                    + f"{r['slowest_tau_s']:.3g} | {r['linear_dip_deg']:.5f} | "
                    + (f"{rec['nonlinear_dip_same_plant_deg']:.4f}" if label == "with_z_p" else "") + " | "
                    f"{r['modal_sum_theta_deg']:.6g} / {r['forced_theta_at_push_end_deg']:.6g} |")
        lines += ["", "Slow modes: `python benchmarks/control_tables.py --write` (cheap, re-run by the test).", ""]
    lines.append(END)
    return "\n".join(lines)


README = os.path.join(ROOT, "README.md")
README_BEGIN, README_END = "<!-- control_figures: begin (written by benchmarks/control_tables.py --write) -->", \
    "<!-- control_figures: end -->"


def render_readme(record: dict) -> str:
    """The README's control figures (the default law's column of the record), between their markers."""
    c, e = record["cheap"]["C"], (record.get("expensive") or {}).get("C", {})
    g = record["gains"]["C"]
    text = (f"  The default law (C, K_P {g['kp']:.3g} Pa/rad, K_I {g['ki']:.3g} Pa/(rad·s)): the 20 N push dips θ "
            f"{c['dip_ideal']:.3f}° ({c['dip_noisy']:.3f}° with `--component sensors=noisy`, current noise "
            f"{c['i_noise_pct']:.1f} % of the hold current); the step 60° → 65° overshoots {c['step_os']:.2f} % and "
            f"the ball slides {c['step_slip']:.3f} mm")
    if e:
        text += (f"; worst margins over the tuner's set with the noisy sensors PM {e['pm']:.1f}°, GM {e['gm']:.1f} dB "
                 f"(current break {e['ppm']:.1f}°, {e['pgm']:.1f} dB)")
    return f"  {README_BEGIN}\n{text}.\n  {README_END}"


def write_doc(record: dict, path: str = DOC) -> None:
    from hydrogrip.dynamics.simulate import write_atomic

    text = open(path, encoding="utf-8").read()
    block = render(record)
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n## Structures with the sensors' noise (generated)\n\n" + block + "\n"
    write_atomic(path, lambda fh: fh.write(text))
    if path == DOC:
        write_readme(record)


def write_readme(record: dict, path: str = README) -> None:
    """Replace the README's control figures between their markers (refused when the markers are missing)."""
    from hydrogrip.dynamics.simulate import write_atomic

    text = open(path, encoding="utf-8").read()
    if README_BEGIN not in text or README_END not in text:
        raise SystemExit(f"{path}: the control_figures markers are missing")
    a = text.index(README_BEGIN)
    a = text.rindex("\n", 0, a) + 1
    b = text.index(README_END) + len(README_END)
    text = text[:a] + render_readme(record) + text[b:]
    write_atomic(path, lambda fh: fh.write(text))


def differences(fresh: dict, record: dict) -> list[str]:
    """Cheap figures that differ from the record by more than the tolerance."""
    bad = []
    for c, rows in fresh.items():
        for k, v in rows.items():
            r = record["cheap"].get(c, {}).get(k)
            if (v is None) != (r is None):
                bad.append(f"{c}/{k}: {v} vs recorded {r}")
            elif v is not None and not (v == r or abs(v - r) <= ATOL + RTOL * abs(r)):
                bad.append(f"{c}/{k}: {v:.6g} vs recorded {r:.6g}")
    return bad


def slow_differences(fresh: dict, record: dict) -> list[str]:
    """Slow-mode figures that differ from the record by more than the tolerance (the linear algebra of one
    deterministic linearisation: the same relative tolerance as the cheap rows, 1e-12 absolute for the residues)."""
    a, b = _flat(fresh), _flat(record.get("slow_modes", {}))
    bad = [f"slow/{k}: missing from the record" for k in a if k not in b]
    bad += [f"slow/{k}: {a[k]:.6g} vs recorded {b[k]:.6g}" for k in a
            if k in b and not abs(a[k] - b[k]) <= 1e-12 + RTOL * abs(b[k])]
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Write or check the tables of docs/control.md from commands.")
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", action="store_true", help="run the rows, record them, rewrite docs/control.md's tables")
    g.add_argument("--check", action="store_true", help="re-run the cheap rows; exit 1 when one differs from the record")
    ap.add_argument("--all", action="store_true", help="with --write: the expensive rows too (minutes per column)")
    args = ap.parse_args(argv)
    if args.check:
        record = json.load(open(RECORD, encoding="utf-8"))
        bad = differences(run_cheap(), record) + slow_differences(run_slow(), record)
        for b in bad:
            print(b)
        print("control tables: " + ("ok" if not bad else f"{len(bad)} figure(s) changed; run --write"))
        return 1 if bad else 0
    record = json.load(open(RECORD, encoding="utf-8")) if os.path.exists(RECORD) else {}
    record["cheap"] = run_cheap()
    record["slow_modes"] = run_slow()
    record["gains"] = {c: {"kp": col["kp"], "ki": col["ki"], "kp_p": col["kp_p"], "ki_p": col["ki_p"]}
                       for c, col in columns().items()}
    if args.all:
        record["expensive"] = run_expensive()
    from hydrogrip.dynamics.simulate import write_atomic

    write_atomic(RECORD, lambda fh: fh.write(json.dumps(record, indent=1, default=float)))
    write_doc(record)
    print(f"wrote {RECORD}, {DOC} and the control figures of {README}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
