"""hydrogrip.design: IPOPT design optimisation on the static model.

Independent sources: the closed-form payload window of :class:`StaticModel` (no optimisation), an analytic
optimum of the pump displacement, the plant's own Newton steady state (quasi-static rung) for the hold
current, a fixed-point solution of the winding-temperature equation, and closed-form dense grids/multistarts.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hydrogrip import design
from hydrogrip.cli import main
from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
from hydrogrip.dynamics.static_model import StaticModel


def test_epigraph_payload_equals_closed_form_window():
    """Check: consistency — the closed-form payload window of StaticModel (an exact interval, no optimiser).
    With the design pinned at the paper's values, IPOPT's epigraph optimum s = min_k m_k equals the smallest
    upper end of the closed-form payload window (StaticModel.max_payload, an interval computed exactly)."""
    a = 5e-3
    prob = design.DesignProblem(vary=("gripper.a",), bounds={"gripper.a": (a * (1 - 1e-9), a * (1 + 1e-9))})
    res = design.optimize(prob)
    ref = StaticModel("paper", "fem").max_payload(2.0e6, prob.thetas)
    assert res.converged
    assert res.optimum_objective == pytest.approx(float(np.min(ref)), rel=1e-6)
    # paper's number for the 70° end (Fig. 8: 20 kg; ours 20.83 kg, docs/paper_reproduction.md)
    assert 19.0 < res.optimum_objective < 22.0


def test_pump_displacement_analytic_optimum():
    """Source: analytic — the minimiser D* of the hold torque over D_r in closed form.
    Hold current over D_r alone: K_t i = D Δp + C_f D |Δp|_s + b K_l Δp / D + T_c (tanh → 1 at these speeds)
    is minimal at D* = √(b K_l Δp / (Δp + C_f |Δp|_s)), b = b_p + b_m. Δp is the pressure that holds the
    mass (the closed-form lower end of the grasp window)."""
    th, m = math.radians(50.0), 2.0
    prob = design.DesignProblem(objective="hold-current", vary=("pump.D_r",), bounds={"pump.D_r": (2e-10, 1e-7)},
                                masses=(m,), theta_range=(th, th), n_theta=1)
    res = design.optimize(prob)
    P = PlantParams()
    dp = float(StaticModel("paper", "fem").grasp_window(m, th)[0])
    K_l = P.pump.K_leak * P.pump.nu_ref / P.oil.nu
    b = P.pump.b_p + P.motor.b_m
    sabs = math.sqrt(dp ** 2 + P.pump.dp_s ** 2) - P.pump.dp_s
    D_star = math.sqrt(b * K_l * dp / (dp + P.pump.C_f * sabs))
    i_star = (2 * math.sqrt(b * K_l * dp * (dp + P.pump.C_f * sabs)) + P.pump.T_c + P.motor.T_c) / P.motor.K_t
    assert res.converged
    assert res.optimum_design["pump.D_r"] == pytest.approx(D_star, rel=1e-5)
    assert res.optimum_objective == pytest.approx(i_star, rel=1e-7)


def test_hold_current_matches_plant_steady_state():
    """Source: independent — the plant's Newton steady state of the full quasi-static model.
    The closed-form hold current equals the current the quasi-static plant (current-loop motor, leakage pump)
    needs to hold the fingers at θ, found by the plant's own Newton steady-state solver."""
    model = PlantModel(Fidelity.named("minimal", motor="current-loop", object="none"), PlantParams())
    prob = design.DesignProblem()
    ev = design.DesignEvaluator(prob)
    sm_ = StaticModel("paper", "fem")
    for deg in (30.0, 60.0):
        th = math.radians(deg)
        x, u = model.operating_point(th)
        i_plant = u[model.index("u", "i_cmd")]
        dp = model.outputs_at(x, u)["dp"]
        assert dp == pytest.approx(float(sm_.f(th)), rel=1e-9)     # no load: Δp = f(θ)
        _, i_cf, _, _ = ev.hold(prob.baseline(), dp)
        assert i_cf == pytest.approx(i_plant, rel=1e-6)


def test_winding_temperature_solves_its_equation():
    """Source: independent — fixed-point iteration of the thermal balance.
    T_w − T_amb = i² R25 (1 + α (T_w − T_ref)) R_th, checked by fixed-point iteration (independent of the closed
    form); at the continuous current the winding stays below the 125 °C limit."""
    r = design.MotorRating()
    K_t, R = 40.4e-3, 0.573
    for i in (1.0, r.i_cont):
        T = r.T_amb
        for _ in range(200):
            T = r.T_amb + i * i * R * (1 + r.alpha_cu * (T - r.T_ref)) * (r.R_th_wh + r.R_th_ha)
        assert float(design.winding_temperature(i * K_t, K_t, R, r)) == pytest.approx(T, rel=1e-10)
    assert T < r.T_max


def test_thermal_constraint_is_the_thermal_levels_steady_state():
    """Source: analytic — the two-node network's steady state T_w = T_amb + R (1 + α (T_w − T_ref)) i² (R_th_wh + R_th_ha),
    solved here by fixed-point iteration from the plant's thermal and motor parameters.
    With thermal data other than the defaults (40 °C ambient, a housing–ambient resistance of 5 K/W), the
    optimiser's winding-temperature constraint at a hold equals that analytic steady state, and so does the
    winding temperature of the plant's ``two-node`` thermal level at its own steady state (the plant's Newton
    solver) at the same hold: the constraint reads the thermal component, not a second copy of its data."""
    plant = PlantParams().with_overrides({"thermal.T_amb": 313.15, "thermal.R_th_ha": 5.0})
    prob = design.DesignProblem(plant=plant)
    ev = design.DesignEvaluator(prob)
    model = PlantModel(Fidelity.named("minimal", motor="current-loop", object="none", thermal="two-node"), plant)
    tp, mo = plant.thermal, plant.motor
    for deg in (30.0, 60.0):
        x, u = model.operating_point(math.radians(deg))
        y = model.outputs_at(x, u)
        _, i, T_c, _ = ev.hold(prob.baseline(), y["dp"])
        assert i == pytest.approx(y["motor.current"], rel=1e-6)
        T = tp.T_amb
        for _ in range(200):
            T = tp.T_amb + i * i * mo.R * (1 + mo.alpha_cu * (T - mo.T_ref)) * (tp.R_th_wh + tp.R_th_ha)
        assert T - tp.T_amb > 1.0                                   # a measurable heating, not the ambient
        assert T_c + 273.15 == pytest.approx(T, rel=1e-9)
        assert y["motor.winding_temp"] == pytest.approx(T, rel=1e-9)
    assert prob.rating.T_max == pytest.approx(tp.T_w_max - 273.15)


def test_max_payload_optimum_is_verified():
    """Source: independent — closed-form evaluation of the optimum, multistarts and dense closed-form grids.
    The default problem: IPOPT converges, improves on the paper's design under the same constraints, its
    optimum is feasible in the closed-form evaluation with the same objective, and neither multistarts nor
    dense grids on the two-variable slices find anything better."""
    res = design.optimize(design.DesignProblem(), multistart=2, grid=7)
    assert res.converged and res.constraint_violation < 1e-8
    assert res.baseline_feasible
    assert res.optimum_objective > 1.5 * res.baseline_objective
    assert res.kkt["closed_form_feasible"]
    assert res.kkt["closed_form_objective"] == pytest.approx(res.optimum_objective, rel=1e-6)
    assert not any(m["better_than_optimum"] for m in res.multistart)
    assert all(m["converged"] for m in res.multistart)
    assert not any(g["better_than_optimum"] for g in res.grid)


def test_cli_optimize_json(capsys, tmp_path):
    """Check: interface — `optimize --json` prints baseline, optimum, kkt and iterations, and writes plots."""
    rc = main(["optimize", "--json", "--quiet", "--vary", "gripper.a,gripper.b", "--plot-dir", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert set(out) >= {"baseline", "optimum", "kkt", "iterations"}
    assert out["kkt"]["converged"] is True
    assert out["optimum"]["objective"] > out["baseline"]["objective"]
    assert out["baseline"]["design"]["gripper.a_mm"] == pytest.approx(5.0)
    assert (tmp_path / "design_payload.png").stat().st_size > 0


@pytest.mark.parametrize("argv, flag", [
    (["--vary", "gripper.q"], "--vary"),
    (["--pressure-mpa", "4.5"], "--pressure-mpa"),
    (["--angle-range-deg", "70,40"], "--angle-range-deg"),
    (["--bounds", "gripper.a=9:3"], "--bounds"),
    (["--masses-kg", "-1"], "--masses-kg"),
])
def test_cli_optimize_bad_input(capsys, argv, flag):
    """Check: interface — bad flags: one line naming the flag, exit 2, no traceback."""
    rc = main(["optimize", "--quiet"] + argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert flag in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
