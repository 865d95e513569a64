"""Circuit files (dynamics/circuit.py), connection sets with more than two ports, the new in-line components
(accumulator, check valve, release valve) and ``hydrogrip system show`` / ``simulate --system`` /
``export-fmu --system`` + ``check-fmu``.

Independent sources, per test: conservation of volume on a node (the release valve's flow leaves one node and
reaches the other, by hand: K_rel u Δp), the accumulator's spring law at rest (V = C_a p, analytic) and its
power balance (p·dV/dt = stored rate + loss, by hand), the plant's own ODE (a rest has ẋ = 0), the file's own
text (line numbers counted in the test), and the FMU against the native model (check-fmu's comparisons).
"""

from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pytest

from hydrogrip.cli import main
from hydrogrip.dynamics import circuit
from hydrogrip.dynamics.plant import PlantModel

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "circuits"
FILES = ("paper_gripper", "check_valve_accumulator_hose", "three_fingers", "release_valve")


def _model(name, rung="standard", **over):
    c = circuit.load(EXAMPLES / f"{name}.toml")
    return c.model(c.fidelity(rung, {"object": "weight-contact", **over}))


def _json(capsys, argv, rc=0):
    got = main(argv)
    out = capsys.readouterr().out
    assert got == rc, out
    return json.loads(out)


# --- every example: simulate, initialise, linearise, export an FMU that passes check-fmu --------------------------
@pytest.mark.parametrize("name", FILES)
def test_each_example_simulates_through_the_cli(capsys, name):
    """simulate free-bending --system FILE (0.3 s): it runs, the fingers bend under the scene's 1 A (θ rises), and
    the run used the file's states.

    Check: interface — the command's happy path; the fingers bend under current."""
    d = _json(capsys, ["simulate", "free-bending", "--system", str(EXAMPLES / f"{name}.toml"), "--t-end-s", "0.3",
                       "--json", "--quiet"])
    assert d["system"]["name"] == circuit.load(EXAMPLES / f"{name}.toml").name
    assert d["metrics"]["theta_final_deg"] > d["metrics"]["theta_initial_deg"] + 1.0


#: known defect (issue 30): the unified rest rule's line-search Newton takes no step from the generic start of the
#: check valve's cavity pressure (no shortened step lowers max|r|: 221 at every scan angle), so rest_state(0) finds no
#: rest for that circuit; operating_point (CasADi's full-step Newton) does. Not papered over: strict xfail
_REST_XFAIL = {"check_valve_accumulator_hose": "the rest rule's Newton takes no step from the check valve's generic "
                                               "start (issue 30, open)"}


@pytest.mark.parametrize("name", [pytest.param(f, marks=pytest.mark.xfail(reason=_REST_XFAIL[f], strict=True))
                                  if f in _REST_XFAIL else f for f in FILES])
def test_each_example_initialises_and_linearises(name):
    """rest_state(0) is a rest (every |ẋ|/nominal ≤ 1e-8 /s, from the ODE itself); the linearisation at 40° has
    finite A, B and no eigenvalue with real part above 1e-6 /s (the held bend is stable; the conserved oil gives the
    one zero eigenvalue the reduction removes).

    Source: analytic — a rest makes the plant's ODE vanish (ẋ = 0)."""
    from hydrogrip.controllers.linearize import linearize

    m = _model(name)
    x, u = m.rest_state(0.0)
    xd = m.derivatives(x, u)
    assert np.max(np.abs(xd) / np.array([v.nominal for v in m.states])) <= 1e-8
    sys_ = linearize(m, math.radians(40.0))
    assert np.all(np.isfinite(sys_.A)) and np.all(np.isfinite(sys_.B))
    assert np.max(np.linalg.eigvals(sys_.A).real) <= 1e-6


@pytest.mark.parametrize("name", [pytest.param(f, marks=pytest.mark.xfail(reason=_REST_XFAIL[f], strict=True))
                                  if f in _REST_XFAIL else f for f in FILES])
def test_each_example_exports_an_fmu_that_passes_check_fmu(capsys, tmp_path, name):
    """export-fmu --system FILE (gcc -O0, the suite's level), then check-fmu over 0.1 s: fmpy's validation, the
    FMU against the native model rebuilt from the circuit text inside the FMU (model exchange, co-simulation, the
    steady-state initialisation); ``passed`` is check-fmu's verdict from those numbers and their tolerances.

    Source: independent — the native model (Python CasADi against the FMU's generated C)."""
    fmu = tmp_path / f"{name}.fmu"
    info = _json(capsys, ["export-fmu", "--system", str(EXAMPLES / f"{name}.toml"), "--out", str(fmu), "--json",
                          "--quiet"])
    assert info["n_states"] == _model(name).n_states
    rep = _json(capsys, ["check-fmu", str(fmu), "--t-end-s", "0.1", "--json", "--quiet"])
    assert rep["passed"] and rep["valid"], rep["failures"]
    kinds = {r["kind"] for r in rep["runs"]}
    assert {"ModelExchange", "CoSimulation", "Initialisation"} <= kinds
    assert all(r["passed"] == (not r["failures"]) for r in rep["runs"])


# --- connection sets with three ports -----------------------------------------------------------------------------
def test_release_valve_flow_leaves_one_node_and_reaches_the_other():
    """Opening the release valve (u = 1) changes the high side's oil balance by −K_rel (p_high − p_low) and the
    reservoir's by the same +, exactly: flows on each three-port node sum to zero.

    Source: conservation — volume on each node; the valve's law written here (K_rel u Δp)."""
    m = _model("release_valve")
    x, u = m.operating_point(math.radians(50.0))
    x = x * 1.01
    u1 = u.copy()
    u1[m.index("u", "u_release")] = 1.0
    d0, d1 = m.derivatives(x, u), m.derivatives(x, u1)
    y = m.outputs_at(x, u1)
    K = m.p_nominal[m.index("p", "release.K_rel")]
    q = K * (y["p_high"] - y["p_low"])
    assert q > 0
    ih, ir = m.index("x", "high.V_oil"), m.index("x", "reservoir.V")
    assert d1[ih] - d0[ih] == pytest.approx(-q, rel=1e-12)
    assert d1[ir] - d0[ir] == pytest.approx(q, rel=1e-12)
    assert y["release.flow"] == pytest.approx(q, rel=1e-14)


def test_system_show_prints_a_three_port_node_with_its_balance(capsys):
    """system show --json of the release-valve circuit: the high-side node holds relief.high, oil.pump and
    release.high (the file's line 11 of connections), the oil defines the pressure, two ports define the flow and
    the third (the oil) takes the balance; the paper's gripper has one set per connection line (its 11 lines
    share no port).

    Check: interface — the connection table against the circuit files' text."""
    path = EXAMPLES / "release_valve.toml"
    d = _json(capsys, ["system", "show", str(path), "--json"])
    node = next(s for s in d["connection_sets"] if "release.high" in s["ports"])
    assert node["ports"] == ["relief.high", "oil.pump", "release.high"]
    assert node["defined_by"]["p"] == ["oil.pump"] and sorted(node["defined_by"]["q"]) == sorted(["relief.high", "release.high"])
    lines = path.read_text().splitlines()
    assert '"release.high"' in lines[node["line"] - 1]
    paper = EXAMPLES / "paper_gripper.toml"
    n_lines = sum(1 for ln in paper.read_text().splitlines() if ln.strip().startswith('["'))
    assert len(_json(capsys, ["system", "show", str(paper), "--json"])["connection_sets"]) == n_lines == 11
    assert main(["system", "show", str(path)]) == 0
    out = capsys.readouterr().out
    assert "relief.high, oil.pump, release.high" in out and "(balance: oil.pump)" in out


# --- the accumulator: in line at every rung ---------------------------------------------------------------------
@pytest.mark.parametrize("rung, way", [("minimal", "backward"), ("standard", "forward"), ("full", "forward")])
def test_accumulator_in_line_at_every_rung(rung, way):
    """The accumulator between the node and the fingers (no hose) assembles at every rung with the causality that
    fits; at the rest under a held bend it holds V = C_a p_high; its power balance closes: p·dV/dt = d/dt(V²/2C_a)
    + R_a (dV/dt)² at a generic state.

    Source: analytic — the spring law V = C_a p and the power balance, written here."""
    from hydrogrip.dynamics.assembly import System
    from hydrogrip.dynamics.components.accumulator import Accumulator
    from hydrogrip.dynamics.plant import GRIPPER, Fidelity, PlantParams

    system = GRIPPER.extend(components={"acc": Accumulator}, levels={"acc": "spring"},
                            remove=[("oil.fingers", "fingers.port")],
                            connections=[("oil.fingers", "acc.a"), ("acc.b", "fingers.port")])
    assert isinstance(system, System)
    m = PlantModel(Fidelity.named(rung), PlantParams(), system=system)
    assert m.causality == {"acc": way}
    x, u = m.operating_point(math.radians(60.0))
    C = m.p_nominal[m.index("p", "accumulator.C_a")]
    R = m.p_nominal[m.index("p", "accumulator.R_a")]
    y = m.outputs_at(x, u)
    iv = m.index("x", "acc.V")
    assert x[iv] == pytest.approx(C * y["p_high"], rel=1e-9)
    x2 = x.copy()
    x2[iv] *= 0.8
    Vd = m.derivatives(x2, u)[iv]
    p = m.outputs_at(x2, u)["p_high"]
    assert Vd == pytest.approx((p - x2[iv] / C) / R, rel=1e-12)
    assert p * Vd == pytest.approx(x2[iv] / C * Vd + R * Vd * Vd, rel=1e-12)


# --- the check valve: a rest chosen, not assumed -------------------------------------------------------------------
@pytest.mark.xfail(reason=_REST_XFAIL["check_valve_accumulator_hose"], strict=True)
def test_check_valve_rest_is_chosen_and_reported():
    """The cavity's rest is the homotopy choice (cavity at the reservoir side's pressure), reported by rest_choices;
    the cavity-held level puts it at check.p_hold = 0.3 MPa instead, declared (shown at a held bend of 0.3 rad).
    Both are rests (ẋ = 0 to 1e-8 of nominal per second).

    Source: analytic — a rest makes the ODE vanish; the declared value."""
    c = circuit.load(EXAMPLES / "check_valve_accumulator_hose.toml")
    m = c.model(c.fidelity("standard", {"object": "weight-contact"}))
    assert m.rest_choices["check.p"].startswith("homotopy: ")
    x, u = m.rest_state(0.0)
    y = m.outputs_at(x, u)
    assert x[m.index("x", "check.p")] == pytest.approx(y["p_low"], rel=1e-9)
    nom = np.array([v.nominal for v in m.states])
    assert np.max(np.abs(m.derivatives(x, u)) / nom) <= 1e-8
    text = c.text.replace('type = "check_valve:cavity"', 'type = "check_valve:cavity-held"\np_hold = "0.3 MPa"')
    c2 = circuit.parse(text, "held.toml")
    m2 = c2.model(c2.fidelity("standard", {"object": "weight-contact"}))
    assert m2.rest_choices["check.p"].startswith("declared: ")
    x2, u2 = m2.operating_point(0.3)   # a held bend (the scan of rest_state(0) is not reached by every Newton here)
    assert x2[m2.index("x", "check.p")] == pytest.approx(3e5, rel=1e-12)
    assert np.max(np.abs(m2.derivatives(x2, u2)) / nom) <= 1e-8


def test_hose_in_the_example_is_an_algebraic_loop_at_minimal_named_by_file_and_line(capsys, tmp_path):
    """At minimal the hose (next to quasi-static fingers) closes a loop through the pump's leakage: the error names
    the file and a connection line of the loop, one line, exit 2.

    Check: interface — the line named holds one of the loop's ports."""
    path = EXAMPLES / "check_valve_accumulator_hose.toml"
    assert main(["system", "show", str(path), "--fidelity", "minimal"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "algebraic loop" in err
    line = int(err.split(f"{path}:")[1].split(":")[0])
    loop_ports = err.split("algebraic loop: ")[1].split(" (")[0].split(" → ")
    assert any(".".join(p.split(".")[:2]) in path.read_text().splitlines()[line - 1] for p in loop_ports)


# --- errors: file and line ---------------------------------------------------------------------------------------
BAD = {
    "unknown type": ('[components.valve]\ntype = "valvez"\n', 'type = "valvez"', "unknown type 'valvez'"),
    "unknown level": ('[components.hose]\ntype = "hose:turbulent"\n', 'type = "hose:turbulent"',
                      "unknown level 'turbulent'"),
    "unknown port": ("", '"pump.c"', "has no port 'c'"),
    "bad parameter": ('[components.hose]\ntype = "hose"\nR_h = "5 kg"\n', 'R_h = "5 kg"', "R_h"),
    "syntax": ("[components.hose\n", "[components.hose", "not valid TOML"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_assembly_errors_name_the_file_and_line(capsys, tmp_path, case):
    """A broken copy of the paper's gripper file: one line ``FILE:LINE: …`` naming the line the test finds by its
    text, exit 2, no traceback.

    Check: interface — the line counted here in the broken file's text."""
    extra, marker, message = BAD[case]
    text = (EXAMPLES / "paper_gripper.toml").read_text()
    if case == "unknown port":
        text = text.replace('["relief.high", "oil.pump"],', '["relief.high", "oil.pump"],\n  ["pump.c", "oil.pump"],')
    text += "\n" + extra
    path = tmp_path / "bad.toml"
    path.write_text(text)
    want = next(i for i, ln in enumerate(text.splitlines(), start=1) if marker in ln)
    assert main(["system", "show", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert f"{path}:{want}:" in err and message in err
    assert main(["simulate", "free-bending", "--system", str(path), "--t-end-s", "0.1"]) == 2
    assert f"{path}:{want}:" in capsys.readouterr().err


def test_a_component_class_by_its_import_path_is_the_same_model():
    """``type = "hydrogrip.dynamics.components.release_valve.ReleaseValve:linear"`` (a class of your own, by its import
    path) builds the model the short name builds, bit for bit.

    Check: consistency — the registered short name, a second route to the same class."""
    text = (EXAMPLES / "release_valve.toml").read_text()
    dotted = text.replace('type = "release_valve:linear"',
                          'type = "hydrogrip.dynamics.components.release_valve.ReleaseValve:linear"')
    assert dotted != text
    a = _model("release_valve")
    c = circuit.parse(dotted, "dotted.toml")
    b = c.model(c.fidelity("standard", {"object": "weight-contact"}))
    x, u = a.operating_point(0.5)
    u[a.index("u", "u_release")] = 0.4
    assert a.param_names == b.param_names and np.array_equal(a.derivatives(x, u), b.derivatives(x, u))


def test_the_line_counts_the_architecture_page_quotes_are_the_files():
    """docs/architecture.md says what adding each example component took, in lines: those are the files' lengths.

    Check: consistency — the files, counted here."""
    import re

    doc = (ROOT / "docs" / "architecture.md").read_text()
    quoted = dict(re.findall(r"`(\w+\.py)`,? \(?(\d+) lines", doc))
    quoted.update({f: n for f, n in re.findall(r"is `dynamics/components/(\w+\.py)`\n?\((\d+) lines\)", doc)})
    assert {"accumulator.py", "check_valve.py", "release_valve.py"} <= set(quoted)
    for f, n in quoted.items():
        assert len((ROOT / "dynamics" / "components" / f).read_text().splitlines()) == int(n), f


def test_tune_on_a_circuit_file_with_the_valve_shut_gives_the_built_in_gains(capsys):
    """tune --system release_valve.toml: with the release valve shut (u_release = 0 at the design point) the
    linearised loop is the built-in plant's, so the gains are the same to rounding (1e-9 relative).

    Check: consistency — the built-in plant (tune without --system)."""
    argv = ["tune", "--robust", "none", "--no-closed-loop", "--json", "--quiet"]
    a = _json(capsys, argv + ["--system", str(EXAMPLES / "release_valve.toml")])
    b = _json(capsys, argv)
    assert a["feasible"] == b["feasible"]
    for k in ("kp", "ki", "pressure_kp", "pressure_ki", "phase_margin_deg"):
        assert a[k] == pytest.approx(b[k], rel=1e-9), k


def test_export_ssp_takes_the_circuit(capsys, tmp_path):
    """export-ssp --system release_valve.toml: the archive's plant FMU is the circuit's (it has the release valve's
    input u_release, which the built-in plant has not) and carries the file's text.

    Check: interface — the circuit file's component input in the archive."""
    import io
    import zipfile

    out = tmp_path / "rv.ssp"
    _json(capsys, ["export-ssp", "--system", str(EXAMPLES / "release_valve.toml"), "--out", str(out), "--json",
                   "--quiet"])
    z = zipfile.ZipFile(out)
    plant = zipfile.ZipFile(io.BytesIO(z.read("resources/plant.fmu")))
    md = plant.read("modelDescription.xml").decode()
    assert 'name="u_release"' in md and "release_valve:linear" in md
    assert "u_release" not in PlantModel().input_names


def test_the_check_valve_holds_the_grip_without_power():
    """Held at 60° and the current cut: without the valve the back-driven pump lets the fingers open (below 20° within
    1 s); with it the fingers' oil can only go into the valve's cavity, so the bend lost is at most the oil the cavity
    took, V_c Δp_c / β, over the fingers' displacement n a² π d per radian.

    Source: conservation — the trapped oil (the cavity's compression is its only way out)."""
    from hydrogrip.dynamics.simulate import InputSchedule, SimOptions, simulate

    runs = {}
    for name in ("paper_gripper", "check_valve_accumulator_hose"):
        c = circuit.load(EXAMPLES / f"{name}.toml")
        m = c.model(c.fidelity("standard", {"object": "none"}))
        x0, _ = m.operating_point(math.radians(60.0))
        res = simulate(m, x0, InputSchedule({"i_cmd": [(0.0, 0.0)]}), 1.0, SimOptions())
        runs[name] = (m, res)
    m, res = runs["paper_gripper"]
    assert math.degrees(res.x[-1, m.index("x", "finger.theta")]) < 20.0
    m, res = runs["check_valve_accumulator_hose"]
    it, ic = m.index("x", "finger.theta"), m.index("x", "check.p")
    P = m.params
    g = P.gripper
    dtheta = res.x[0, it] - res.x[-1, it]
    cavity_oil = P.sets()["check"].V_c * (res.x[-1, ic] - res.x[0, ic]) / P.oil.beta
    assert 0.0 <= dtheta <= cavity_oil / (g.n * g.a ** 2 * math.pi * g.d)


def test_montecarlo_on_a_circuit_file_varies_its_own_parameter(capsys, tmp_path):
    """montecarlo --system release_valve.toml may vary release.K_rel (a parameter only the circuit has): two runs
    complete; the same --vary without --system is refused (the built-in plant has no such parameter).

    Check: interface — the study runs on the circuit's model."""
    argv = ["montecarlo", "--object", "weight-contact", "--runs", "2", "--t-end-s", "1.5", "--vary",
            "release.K_rel=lognormal:nom:0.5", "--workers", "1", "--no-plots", "--force", "--json", "--quiet"]
    d = _json(capsys, argv + ["--system", str(EXAMPLES / "release_valve.toml"), "--out", str(tmp_path / "a")])
    assert d["batch"]["computed_runs"] == 2 and d["quantiles_over"] == "2 ok runs"
    assert main(argv + ["--out", str(tmp_path / "b")]) == 2
    assert "release.K_rel" in capsys.readouterr().err


def test_calibrate_on_a_circuit_file_finds_its_accumulator_back(capsys, tmp_path):
    """simulate --system … --out trace.csv (0.3 s of free-bending with the file's C_a = 1e-12 m3/Pa), then calibrate
    --system … --estimate accumulator.C_a from 1.5e-12: the fit returns 1e-12 to 1e-4 (the CSV's printed digits
    limit it).

    Check: consistency — the trace simulated from the file's own value is fitted back to it."""
    path = str(EXAMPLES / "check_valve_accumulator_hose.toml")
    trace = tmp_path / "trace.csv"
    assert main(["simulate", "free-bending", "--system", path, "--t-end-s", "0.3", "--out", str(trace), "--quiet"]) == 0
    capsys.readouterr()
    d = _json(capsys, ["calibrate", "--system", path, "--data", str(trace), "--scene", "free-bending", "--estimate",
                       "accumulator.C_a", "--set", "accumulator.C_a=1.5e-12", "--json", "--quiet"])
    assert d["estimates"]["accumulator.C_a"]["value"] == pytest.approx(1e-12, rel=1e-4)


@pytest.mark.parametrize("rung", ["minimal", "standard", "full"])
def test_check_valve_at_every_rung_rests_where_the_plain_line_does(rung):
    """The check valve alone in the suction line (no hose, no accumulator) assembles at every rung; its homotopy rest
    at 0 A is a rest and puts the fingers where the plain line's rest does (to 1e-6 rad: the cavity's compressed oil,
    V_c p/β, is all that differs).

    Source: independent — the plant without the valve."""
    from hydrogrip.dynamics.components.check_valve import CheckValve
    from hydrogrip.dynamics.plant import GRIPPER, Fidelity

    s = GRIPPER.extend(components={"check": CheckValve}, levels={"check": "cavity"},
                       remove=[("relief.pump_a", "pump.a")], connections=[("relief.pump_a", "check.a"),
                                                                           ("check.b", "pump.a")])
    m, base = PlantModel(Fidelity.named(rung), system=s), PlantModel(Fidelity.named(rung))
    x, u = m.rest_state(0.0)
    xb, _ = base.rest_state(0.0)
    assert np.max(np.abs(m.derivatives(x, u)) / np.array([v.nominal for v in m.states])) <= 1e-8
    th = [i for i, n in enumerate(base.state_names) if n.endswith(".theta") and n.startswith("finger")]
    assert np.max(np.abs(x[th] - xb[th])) <= 1e-6
