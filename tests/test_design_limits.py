"""hydrogrip.design: the stress model of the fingertip parts, the plant's oil budget, the checks of the optimum
in the plant and in a dynamic scene, failed optimisations, and the Pareto front.

Independent sources: the paper's FEM table of maximum stresses (its rows and materials), the scaling laws of
the plate, beam and thin-wall formulas written out here, the plant's own Newton steady state (its reservoir
volume and its oil-budget check), IPOPT's infeasibility on a design pinned at the paper's values.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from hydrogrip import design
from hydrogrip.cli import main
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams

PAPER_TABLE = {  # the paper's Table of maximum stresses [MPa] at 2, 3, 4 MPa (a = 5 mm, b = 4 mm, d = 15 mm)
    "cap": (124.8, 153.4, 235.4), "hinge": (82.3, 114.4, 170.3), "tube": (3.3, 3.9, 4.9)}
FEM = SimpleNamespace(a=5e-3, b=4e-3, d=15e-3)


def _pinned(**kw):
    """A problem with a, b, d pinned at the paper's values (bounds 1e-9 wide)."""
    b = {"gripper.a": 5e-3, "gripper.b": 4e-3, "gripper.d": 15e-3}
    return design.DesignProblem(bounds={k: (v * (1 - 1e-9), v * (1 + 1e-9)) for k, v in b.items()}, **kw)


def test_stress_model_reproduces_the_papers_table():
    """Source: paper — the FEM table of maximum stresses (cap, hinge, tube at 2, 3, 4 MPa; A5052 260 MPa, NBR
    12.7 MPa). On the FEM's geometry the model's one coefficient per part is the least-squares fit
    k = Σ σ_i p_i / Σ p_i² (written out here); its residuals on the rows are at most 11.4 % (cap, 3 MPa), 7.5 %
    (hinge, 3 MPa) and 20.8 % (tube, 2 MPa), and at most 6.7 % on the 4 MPa row that sets the limit."""
    p = np.array([2.0, 3.0, 4.0])
    worst = {"cap": 0.114, "hinge": 0.076, "tube": 0.208}
    assert design.STRENGTH == {"cap": 260e6, "hinge": 260e6, "tube": 12.7e6}
    for part, row in PAPER_TABLE.items():
        s = np.array(row)
        k = float(p @ s / (p @ p))                                   # MPa per MPa on the FEM geometry
        model = np.array([float(design.part_stress(part, P * 1e6, FEM)) / 1e6 for P in p])
        assert model == pytest.approx(k * p, rel=1e-12)
        rel = (model - s) / s
        assert np.max(np.abs(rel)) <= worst[part]
        assert abs(rel[2]) <= 0.067
        assert rel == pytest.approx(np.array(design.STRESS_RESIDUAL[part]), abs=1e-12)
    # the tube's coefficient against the thin-wall formula σ = p a/b (its own 1): 1.05
    assert design.STRESS_COEF["tube"] == pytest.approx(1.0, abs=0.05)


def test_stress_model_scales_as_its_formulas():
    """Source: analytic — circular plate σ ∝ p a² (cap), hinge bending moment ∝ p a² d, thin-wall hoop σ = k p a/b.
    Doubling a quadruples the cap and hinge stresses and doubles the tube's; doubling d doubles only the hinge's;
    doubling b halves only the tube's; every stress is proportional to the pressure."""
    def sig(part, p=2e6, **g):
        return float(design.part_stress(part, p, SimpleNamespace(**dict(vars(FEM), **g))))

    a, b, d = FEM.a, FEM.b, FEM.d
    assert sig("cap", a=2 * a) == pytest.approx(4 * sig("cap"), rel=1e-12)
    assert sig("hinge", a=2 * a) == pytest.approx(4 * sig("hinge"), rel=1e-12)
    assert sig("tube", a=2 * a) == pytest.approx(2 * sig("tube"), rel=1e-12)
    assert sig("hinge", d=2 * d) == pytest.approx(2 * sig("hinge"), rel=1e-12)
    assert sig("cap", d=2 * d) == pytest.approx(sig("cap"), rel=1e-12)
    assert sig("tube", b=2 * b) == pytest.approx(0.5 * sig("tube"), rel=1e-12)
    assert sig("cap", b=2 * b) == pytest.approx(sig("cap"), rel=1e-12)
    for part in design.PARTS:
        assert sig(part, p=3.7e6) == pytest.approx(3.7 / 2.0 * sig(part), rel=1e-12)
    # the tube's formula: σ = k p a/b with the fitted k
    assert sig("tube", p=1e6, a=7e-3, b=3e-3) == pytest.approx(design.STRESS_COEF["tube"] * 1e6 * 7 / 3, rel=1e-12)
    # the limit follows the cap: a 1.5× bore at the default factor is admitted to 4 MPa / 2.25
    lim = design.stress_pressure_limit(SimpleNamespace(a=1.5 * a, b=b, d=d), design.PAPER_SAFETY_FACTOR)
    assert lim == pytest.approx(4e6 / 2.25, rel=1e-12)


def test_the_papers_finger_is_admitted_to_4_mpa():
    """Source: paper — the FEM check admitted the paper's finger at 4.0 MPa (cap 235.4 of 260 MPa: a margin of 1.105).
    The default safety factor (1.141) is that margin within the fit's 3.2 % residual on the 4 MPa row; with it the
    stress-limited pressure of the paper's geometry is 4 MPa, and IPOPT, with the design pinned there (and the
    motor's rating lifted, which alone stops the paper's motor near 3.4 MPa), holds at 4.0 MPa and finds 4.1 MPa
    infeasible (exit code 2). With S = 1 the limit is 260 MPa / k_cap = 4.566 MPa."""
    S = design.PAPER_SAFETY_FACTOR
    assert S == pytest.approx(260.0 / 235.4, rel=0.035)
    assert design.stress_pressure_limit(FEM, S) == pytest.approx(4.0e6, rel=1e-12)
    assert design.stress_pressure_limit(FEM, 1.0) == pytest.approx(260e6 / design.STRESS_COEF["cap"], rel=1e-12)
    assert 260.0 / design.STRESS_COEF["cap"] == pytest.approx(4.566, abs=1e-3)
    lifted = replace(design.MotorRating.of_plant(PlantParams()), i_cont=1e3, T_max=1e9)
    ok = design.optimize(_pinned(pressure=4.0e6, p_max=5e6, rating=lifted))
    assert ok.failure() is None
    assert ok.limits["optimum"]["stress"]["cap"]["margin_mpa"] >= 0.0
    bad = design.optimize(_pinned(pressure=4.1e6, p_max=5e6, rating=lifted))
    assert bad.failure() is not None and bad.failure()[0] == 2
    assert "cap stress" in bad.worst[0]


def test_oil_budget_is_the_plants():
    """Source: independent — the plant's Newton steady state (PlantModel.operating_point, membrane reservoir).
    On a design other than the paper's (a = 7, b = 3, d = 18 mm), the optimiser's reservoir_left at the unloaded
    finger pressure equals the plant's reservoir volume at its steady state, for the air-laden and the
    constant-bulk oil, at 40° and 70° (to 1e-9 of V0); with incompressible oil it is V0 − n a² π d θ."""
    sets = {"gripper.a": 7e-3, "gripper.b": 3e-3, "gripper.d": 18e-3}
    plant = PlantParams().with_overrides(sets)
    g = SimpleNamespace(**plant.gripper.values())
    oil = SimpleNamespace(**plant.oil.values())
    for level in ("air", "constant-bulk"):
        model = PlantModel(Fidelity.named("standard", oil=level, object="none"), plant)
        for deg in (40.0, 70.0):
            th = math.radians(deg)
            x, u = model.operating_point(th)
            V_plant = model.outputs_at(x, u)["reservoir.volume"]
            V = float(design.reservoir_left(th, design.free_high_side_pressure(th, g), g, oil, level))
            assert V == pytest.approx(V_plant, abs=1e-9 * g.V0)
    th = math.radians(70.0)
    assert float(design.reservoir_left(th, 2e6, g, oil, "incompressible")) == pytest.approx(
        g.V0 - g.n * g.a ** 2 * math.pi * g.d * th, rel=1e-12)


def test_optimum_reaches_every_angle_in_the_plant_and_the_old_budget_does_not():
    """Source: independent — the plant's steady states (its own oil-budget check) on the optimised design.
    With the stresses loosened (S = 0.5) the oil budget binds the max-payload optimum. With the plant's budget
    (air, 1 cm³ margin) every angle of 40–70° has a steady state for air-laden and constant-bulk oil, unloaded and
    holding the optimum payload, each with ≥ 1 cm³ − 1e-6 cm³ left unloaded. The budget the optimiser used before
    (incompressible oil, no margin) gives an optimum whose 70° steady state the plant refuses (must fail)."""
    prob = design.DesignProblem(safety_factor=0.5)
    res = design.optimize(prob)
    assert res.failure() is None
    assert any("oil budget" in a for a in res.active)
    chk = design.operating_check(prob, res.optimum_design, payload=res.optimum_objective)
    assert chk["all_ok"], [p for p in chk["points"] if not p["ok"]]
    assert {p["oil"] for p in chk["points"]} == {"air", "constant-bulk"}
    assert len(chk["points"]) == 4 * prob.n_theta
    unloaded = [p for p in chk["points"] if p["object"] == "none"]
    assert min(p["reservoir_cm3"] for p in unloaded) >= 1.0 - 1e-6
    old = design.DesignProblem(safety_factor=0.5, oil_level="incompressible", reservoir_margin=0.0)
    r_old = design.optimize(old)
    assert r_old.failure() is None
    chk_old = design.operating_check(old, r_old.optimum_design, levels=("air",), thetas=[math.radians(70.0)])
    assert not chk_old["all_ok"]
    assert "reservoir" in chk_old["points"][0]["error"]


def test_cli_optimize_reports_pressure_stresses_and_checks(capsys):
    """Check: interface — `optimize --json` has the objective's pressure at the top, each part's stress and
    margin at the optimum (within the limit: margin ≥ −1e-6 MPa), the plant check (every steady state found) and
    the dynamic check (held null with the reason when there is no payload-test scene; with it, the 82.66 kg optimum
    is held at rest on the paper's object, the stack of plates, at 2.0 MPa)."""
    rc = main(["optimize", "--json", "--quiet"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["pressure_mpa"] == pytest.approx(2.0)
    opt = out["optimum"]
    assert set(opt["stress"]) == {"cap", "hinge", "tube"}
    for v in opt["stress"].values():
        assert v["margin_mpa"] >= -1e-6
        assert v["margin_mpa"] == pytest.approx(v["strength_mpa"] / out["safety_factor"] - v["stress_mpa"], abs=1e-6)
    assert opt["pressure_limit_mpa"] >= out["pressure_mpa"] * (1 - 1e-6)
    assert opt["plant_check"]["all_ok"] is True
    dc = opt["dynamic_check"]
    from hydrogrip import scenes
    if design.DYNAMIC_SCENE not in scenes.REGISTRY:
        assert dc == {"held": None, "mass_kg": pytest.approx(opt["objective"]), "dp_mpa": 2.0,
                      "scene": "payload-test", "reason": "payload-test scene not available"}
    else:
        assert dc["scene"] == "payload-test" and (dc["held"] in (True, False) or dc["reason"])
        # the optimum holds its own payload on the paper's object at the objective's pressure (at rest, not sliding)
        assert dc["held"] is True and dc["verdict"] == "held" and dc["mass_kg"] == pytest.approx(opt["objective"])


def test_dynamic_check_passes_the_design_mass_and_pressure(monkeypatch):
    """Check: interface — with a payload-test scene registered, dynamic_check runs it with the design's
    parameters, the mass and the pressure, and reports the scene's own ``held`` metric (true and false)."""
    from hydrogrip import scenes

    fake = scenes.Scene("payload-test", "test double", object="weight-contact", defaults={"dp_target": 1e6})
    monkeypatch.setitem(scenes.REGISTRY, "payload-test", fake)
    seen = {}

    def run(sc, *, params=None, options=None, **args):
        seen.update(args, a=params.gripper.a)
        return SimpleNamespace(metrics={"held": args["mass"] < 50.0, "slip_mm": 0.0})

    monkeypatch.setattr(scenes, "run", run)
    prob = design.DesignProblem()
    d = dict(prob.baseline(), **{"gripper.a": 6e-3})
    out = design.dynamic_check(prob, d, 30.0, 2.5e6)
    assert seen == {"mass": 30.0, "dp_target": 2.5e6, "a": 6e-3}
    assert out["held"] is True and out["mass_kg"] == 30.0 and out["dp_mpa"] == 2.5 and out["scene"] == "payload-test"
    assert design.dynamic_check(prob, d, 60.0, 2.5e6)["held"] is False


def test_infeasible_optimisation_exits_2_with_one_line(capfd):
    """Check: interface — `optimize --objective min-pressure --masses-kg 900`: IPOPT proves it infeasible; exit 2,
    the status in one error line, no "optimum" on stdout, CasADi's NaN warnings only in the native-log summary."""
    rc = main(["optimize", "--objective", "min-pressure", "--masses-kg", "900", "--quiet"])
    cap = capfd.readouterr()
    assert rc == 2
    assert "optimum" not in cap.out
    errs = [ln for ln in cap.err.splitlines() if "error:" in ln]
    assert len(errs) == 1 and "Infeasible_Problem_Detected" in errs[0]
    raw = [ln for ln in cap.err.splitlines() if ln.startswith("CasADi - ")]
    assert raw == []


def test_non_converged_optimisation_exits_1(monkeypatch, capsys):
    """Check: interface — a result IPOPT did not converge (Maximum_Iterations_Exceeded) is a failure with exit 1
    and one line; a converged one whose constraint violation is above 1e-6 fails as well (must fail)."""
    res = design.optimize(_pinned())
    assert res.failure() is None
    bad = replace(res, converged=False, status="Maximum_Iterations_Exceeded")
    assert bad.failure()[0] == 1 and "Maximum_Iterations_Exceeded" in bad.failure()[1]
    assert replace(res, constraint_violation=1e-3).failure()[0] == 1
    monkeypatch.setattr(design, "optimize", lambda *a, **k: bad)
    rc = main(["optimize", "--quiet"])
    cap = capsys.readouterr()
    assert rc == 1
    assert cap.out == "" and len(cap.err.strip().splitlines()) == 1 and "Maximum_Iterations_Exceeded" in cap.err


@pytest.mark.parametrize("argv, flag", [
    (["--safety-factor", "0.1"], "--safety-factor"),
    (["--reservoir-margin-cm3", "-1"], "--reservoir-margin-cm3"),
    (["--pareto-mpa", "9"], "--pareto-mpa"),
    (["--objective", "min-pressure", "--pareto-mpa", "2"], "--pareto-mpa"),
])
def test_cli_new_flags_bad_input(capsys, argv, flag):
    """Check: interface — the new flags' bad values: one line naming the flag, exit 2, no traceback."""
    rc = main(["optimize", "--quiet"] + argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert flag in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_pareto_row_matches_its_parts(tmp_path):
    """Check: consistency — a Pareto row at 2 MPa is the max-payload optimum at 2 MPa beside the paper's design at
    2 MPa (20.83 kg), with the hold current and power of the closed-form hold at 2 MPa; the plot is written."""
    prob = design.DesignProblem()
    rows = design.pareto(prob, [2.0e6])
    r = rows[0]
    res = design.optimize(prob)
    _, i, _, pw = design.DesignEvaluator(prob).hold(prob.baseline(), 2.0e6)
    assert r["optimum_kg"] == pytest.approx(res.optimum_objective, rel=1e-9)
    assert r["paper_kg"] == pytest.approx(20.83, abs=0.01)
    assert r["hold_current_a"] == pytest.approx(i, rel=1e-12) and r["hold_power_w"] == pytest.approx(pw, rel=1e-12)
    assert r["motor_continuous"] is True and "short_hold" not in r
    path = design.pareto_plot(rows, str(tmp_path / "p.png"))
    assert open(path, "rb").read(4) == b"\x89PNG"


def test_cli_warns_when_the_plant_or_the_scene_refuses_the_optimum(monkeypatch, capsys):
    """Check: interface — a plant check with a refused steady state and a dynamic check that dropped the payload
    each give one warning line (text) and an entry in the JSON's ``warnings``; passing checks give none."""
    bad_pc = {"rung": "standard", "all_ok": False, "reservoir_min_cm3": None, "points": [
        {"oil": "air", "object": "none", "theta_deg": 70.0, "ok": False, "error": "infeasible start"}]}
    monkeypatch.setattr(design, "operating_check", lambda *a, **k: bad_pc)
    monkeypatch.setattr(design, "dynamic_check", lambda prob, d, m, p: {
        "held": False, "mass_kg": m, "dp_mpa": p / 1e6, "scene": "payload-test", "reason": None})
    rc = main(["optimize", "--quiet", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert len(out["warnings"]) == 2
    assert "no steady state at 1 of 1" in out["warnings"][0] and "dropped" in out["warnings"][1]
    ok_pc = dict(bad_pc, all_ok=True, points=[dict(bad_pc["points"][0], ok=True)])
    monkeypatch.setattr(design, "operating_check", lambda *a, **k: ok_pc)
    monkeypatch.setattr(design, "dynamic_check", lambda prob, d, m, p: {
        "held": True, "mass_kg": m, "dp_mpa": p / 1e6, "scene": "payload-test", "reason": None})
    main(["optimize", "--quiet"])
    assert "warning" not in capsys.readouterr().out
