"""docs/cosimulation.md's measured figures are the records the benchmark scripts wrote (no hand-copied numbers):
the body FMU's rest table (benchmarks/fmu_body_rest.py) and the masters' table on the scene's SSP archive
(benchmarks/ssp_cosim.py). Cheap: nothing is re-run here (the scripts' ``--check`` re-runs them)."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "cosimulation.md"


def _script(name):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_body_rest_table_is_the_record():
    """The table between the fmu_body_rest markers is the rendering of benchmarks/results/fmu_body_rest.json,
    and the record holds what the doc says of it: every rest the native rule finds the FMU finds within 1e-6 rad
    (read in Initialization Mode and after it, CS and ME), every case the native rule refuses the FMU refuses,
    the push's errors are below 1e-6 of the excursion; a record with one FMU rest moved by 1e-5 rad fails the
    same comparison (must-fail).

    Check: consistency — the doc against the script's record.
    """
    mod = _script("fmu_body_rest")
    rec = json.loads((ROOT / "benchmarks" / "results" / "fmu_body_rest.json").read_text())
    assert mod.doc_block(rec) in DOC.read_text()

    def agree(rows):
        for r in rows:
            for k in ("CS_init_rad", "CS_run_rad", "ME_init_rad", "ME_run_rad"):
                if math.isfinite(r["native_rad"]) != math.isfinite(r[k]):
                    return False
                if math.isfinite(r["native_rad"]) and not abs(r[k] - r["native_rad"]) <= 1e-6:
                    return False
        return True

    assert agree(rec["rests"]) and sum(math.isfinite(r["native_rad"]) for r in rec["rests"]) >= 5
    moved = [dict(r) for r in rec["rests"]]
    k = next(i for i, r in enumerate(moved) if math.isfinite(r["native_rad"]))
    moved[k]["ME_init_rad"] += 1e-5
    assert not agree(moved)
    for kind, errs in rec["push"]["runs"].items():
        assert max(errs.values()) <= 1e-6, (kind, errs)


def test_ssp_masters_table_is_the_record():
    """The table between the ssp_cosim markers is the rendering of benchmarks/results/ssp_cosim.json, whose errors
    are of the excursion (the record's own excursion, θ and Δp both > 0), and the 0.25 ms archive runs (libcosim,
    fmpy; the disturbance scene's and the other closed-loop scenes') are within the 1 % of the excursion the
    archive is tested to.

    Check: consistency — the doc against the script's record.
    """
    path = ROOT / "benchmarks" / "results" / "ssp_cosim.json"
    if not path.exists():
        pytest.fail("benchmarks/results/ssp_cosim.json is missing: run python benchmarks/ssp_cosim.py --write")
    mod = _script("ssp_cosim")
    rec = json.loads(path.read_text())
    assert f"{mod.BEGIN}\n{mod.render(rec)}\n{mod.END}" in DOC.read_text()
    assert rec["excursion"]["theta_deg"] > 0 and rec["excursion"]["dp_mpa"] > 0
    fine = [r for r in rec["rows"] if r["step_ms"] == 0.25 and "SSP archive" in r["master"]]
    assert len(fine) == 2 and all(max(r["theta"], r["dp"]) <= 0.01 for r in fine)
    others = rec.get("other", [])
    assert {o["scene"] for o in others} == {"horizontal-disturbance", "step"}
    for o in others:
        assert o["excursion"]["theta_deg"] > 0 and len(o["rows"]) == 2
        assert all(max(r["theta"], r["dp"]) <= 0.01 for r in o["rows"]), o["scene"]
