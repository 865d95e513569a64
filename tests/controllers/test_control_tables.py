"""docs/control.md's generated tables against the commands that give them (benchmarks/control_tables.py)."""

import importlib.util
import json
import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _tables():
    spec = importlib.util.spec_from_file_location("control_tables", os.path.join(ROOT, "benchmarks", "control_tables.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ct():
    return _tables()


@pytest.fixture(scope="module")
def record(ct):
    with open(ct.RECORD, encoding="utf-8") as fh:
        return json.load(fh)


def test_doc_tables_are_the_rendering_of_the_record(ct, record):
    """Check: consistency — the block between the markers of docs/control.md is exactly what the script renders
    from its record (nobody edited a number by hand)."""
    text = open(ct.DOC, encoding="utf-8").read()
    assert ct.BEGIN in text and ct.END in text
    block = text[text.index(ct.BEGIN):text.index(ct.END) + len(ct.END)]
    assert block == ct.render(record)


def test_readme_control_figures_are_the_rendering_of_the_record(ct, record):
    """Check: consistency — the README's control figures between their markers are what the script renders from
    the same record as docs/control.md (the default law's column)."""
    text = open(ct.README, encoding="utf-8").read()
    assert ct.README_BEGIN in text and ct.README_END in text
    a = text.rindex("\n", 0, text.index(ct.README_BEGIN)) + 1
    block = text[a:text.index(ct.README_END) + len(ct.README_END)]
    assert block == ct.render_readme(record)
    assert f"{record['cheap']['C']['dip_ideal']:.3f}°" in block


def test_cheap_rows_match_a_fresh_run(ct, record):
    """Every cheap figure of the table re-run now (the scenes with each column's law, ideal and noisy sensors,
    seed 0) equals the recorded one within the stated tolerance: a changed default fails here.

    Source: tool — ``hydrogrip.scenes.run`` (the commands the table names), against the record."""
    fresh = ct.run_cheap()
    assert set(fresh) == set(record["cheap"])
    assert ct.differences(fresh, record) == []


def test_a_changed_figure_is_reported(ct, record):
    """The comparison must fail when a figure moves beyond the tolerance.

    Check: consistency — a recorded dip shifted by 1e-4 relative is named."""
    fresh = json.loads(json.dumps(record["cheap"]))
    fresh["C"]["dip_ideal"] *= 1.0 + 1e-4
    bad = ct.differences(fresh, record)
    assert len(bad) == 1 and bad[0].startswith("C/dip_ideal")


def test_gains_of_the_columns_are_the_defaults(ct, record):
    """Check: consistency — the gains recorded for column C are the scenes' defaults (TUNED) and column A the
    paper law's; a changed default gain shows up here."""
    from hydrogrip.closed_loop import PAPER_LAW, TUNED

    assert record["gains"]["C"] == {k: TUNED[k] for k in ("kp", "ki", "kp_p", "ki_p")}
    assert (record["gains"]["A"]["kp"], record["gains"]["A"]["ki"]) == (PAPER_LAW["kp"], PAPER_LAW["ki"])


def test_slow_modes_match_a_fresh_run_and_a_changed_one_is_reported(ct, record):
    """The slow-mode figures of the page (``control_tables.slow_modes``) re-run now equal the record; a residue
    moved by 1e-4 relative is named.

    Source: tool — the linearisation and scipy's eigendecomposition re-run, against the record."""
    fresh = ct.run_slow()
    assert ct.slow_differences(fresh, record) == []
    moved = json.loads(json.dumps(fresh))
    moved["C"]["with_z_p"]["modes"][0]["theta_deg"] *= 1.0 + 1e-4
    bad = ct.slow_differences(moved, record)
    assert len(bad) == 1 and "theta_deg" in bad[0]


def test_slow_modes_are_negligible_and_their_residues_add_up(record):
    """Issue 26 item 6, the justification of the slow closed-loop poles: (a) the modal shares are right — summed
    over every mode they give the time-stepped linear response at the push's end; (b) each slow mode's share of θ
    is below 0.1 % of the linear push dip and its share of i_cmd below 10 µA.

    Source: independent — the eigendecomposition's residues against ``control.forced_response`` (time stepping) of
    the same loop; bounds: 0.1 % of the dip, 10 µA (1e-5 of the ≈ 1 A hold current)."""
    slow = record["slow_modes"]
    assert set(slow) >= {"C"}
    for law, rec in slow.items():
        for label in ("with_z_p", "without_z_p"):
            r = rec[label]
            assert r["modal_sum_theta_deg"] == pytest.approx(r["forced_theta_at_push_end_deg"], rel=1e-6)
            for m in r["modes"]:
                assert m["tau_s"] > 5.0
                assert m["theta_deg"] <= 1e-3 * r["linear_dip_deg"], (law, label, m)
                assert m["i_cmd_a"] <= 1e-5, (law, label, m)
    # the default law keeps slow modes with and without its pressure integrator (τ > 5 s): the pair of
    # integrators is not their only cause (the angle PI's own zero, K_P/K_I, is ≈ 29 s)
    c = slow["C"]
    assert c["with_z_p"]["modes"] and c["without_z_p"]["modes"]
    assert c["pi_zero_tau_s"] == pytest.approx(record["gains"]["C"]["kp"] / record["gains"]["C"]["ki"], rel=1e-12)
