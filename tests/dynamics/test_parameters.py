"""Parameters as data: validation of GripperParams, named sets, parameter files, joint weights.

Every error a user can cause must name the field, its unit and its valid range.
"""

from __future__ import annotations

import math

import pytest

from hydrogrip.dynamics.errors import InputError
from hydrogrip.dynamics.parameters import ParameterError, describe, parse_value
from hydrogrip.dynamics.static_model import (PAPER, PARAMETER_SETS, TABLE1, GripperParams, joint_weights,
                                             resolve_params)

FIELDS = GripperParams.names()


def _range_text(name):
    m = GripperParams.spec(name)
    unit = "" if m["unit"] == "1" else f" {m['unit']}"   # a dimensionless range carries no unit
    return f"{'(' if m['lo_open'] else '['}{m['lo']:g}, {m['hi']:g}]{unit}"


def test_every_field_carries_unit_bounds_description_and_source():
    """Check: interface — parameter declarations, parsing and their error messages."""
    for row in describe(PAPER):
        assert row["unit"] and row["description"] and row["source"], row["name"]
        m = GripperParams.spec(row["name"])
        assert m["lo"] <= getattr(PAPER, row["name"]) <= m["hi"]


def test_named_sets_differ_only_in_the_tube_size():
    """Source: paper — the `table1` set is Table 1 as printed (a = 4 mm, b = 5 mm); `default` differs only in the tube
    size read from Sec. 3.1 (φ18 × 4 mm)."""
    assert "paper" in PARAMETER_SETS and "table1" in PARAMETER_SETS
    assert (PAPER.a, PAPER.b) == (5e-3, 4e-3)               # fabrication text: φ18 mm tube, 4 mm wall
    assert (TABLE1.a, TABLE1.b) == (4e-3, 5e-3)             # Table 1 as printed
    differ = {n for n in FIELDS if getattr(PAPER, n) != getattr(TABLE1, n)}
    assert differ == {"a", "b"}
    # Table 1 values shared by both sets (SI)
    assert PAPER.theta0 == pytest.approx(math.radians(20)) and PAPER.l0 == 0.180 and PAPER.d == 15e-3
    assert PAPER.R == 24e-3 and PAPER.t == 1e-3 and PAPER.V0 == pytest.approx(17.8e-6)
    assert (PAPER.n, PAPER.n_s, PAPER.mu_sf, PAPER.mu_sr, PAPER.mu_f) == (4, 5, 1.15e6, 1.15e6, 0.7)


@pytest.mark.parametrize("name", FIELDS)
def test_out_of_range_value_names_field_unit_and_range(name):
    """Check: interface — parameter declarations, parsing and their error messages."""
    m = GripperParams.spec(name)
    bad = m["hi"] + max(1.0, abs(m["hi"]))                   # above the upper bound (whole for integers)
    with pytest.raises(ParameterError) as e:
        PAPER.replace(**{name: int(bad) if m["integer"] else bad})
    msg = str(e.value)
    assert f"GripperParams.{name}" in msg and _range_text(name) in msg


@pytest.mark.parametrize("name", ["a", "mu_sf", "V0", "theta0"])
def test_non_finite_and_below_range_values_are_rejected(name):
    """Check: interface — parameter declarations, parsing and their error messages."""
    m = GripperParams.spec(name)
    for bad in (math.nan, math.inf, m["lo"] - 1.0):
        with pytest.raises(ParameterError) as e:
            PAPER.replace(**{name: bad})
        assert name in str(e.value) and _range_text(name) in str(e.value)


def test_open_lower_bound_excludes_the_bound():
    """Check: interface — parameter declarations, parsing and their error messages."""
    assert GripperParams.spec("mu_sf")["lo_open"]
    with pytest.raises(ParameterError, match=r"\(10000, 1e\+08\] Pa"):
        PAPER.replace(mu_sf=1e4)


def test_sign_fields_must_be_plus_or_minus_one():
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match="tilt_sign"):
        PAPER.replace(tilt_sign=0)


def test_links_longer_than_the_finger_are_rejected():
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match="exceeds 1"):
        PAPER.replace(link_fraction=0.2)                     # 1/6 + 5·0.2 > 1


def test_parameter_error_is_an_input_error():
    """Check: interface — parameter declarations, parsing and their error messages."""
    # the CLI turns any HydrogripError (InputError ⊂ HydrogripError) into one line and exit code 2
    assert issubclass(ParameterError, InputError)


# --------------------------------------------------------------------------------------------
# values with units
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("raw, si_unit, expected", [
    ("5 mm", "m", 5e-3), ("20 deg", "rad", math.radians(20)), ("1.15 MPa", "Pa", 1.15e6),
    ("17.8 cm3", "m3", 17.8e-6), ({"value": 4, "unit": "mm"}, "m", 4e-3), (0.7, "1", 0.7), ("0.005", "m", 0.005),
])
def test_parse_value_converts_to_si(raw, si_unit, expected):
    """Check: interface — parameter declarations, parsing and their error messages."""
    assert parse_value(raw, si_unit, "x") == pytest.approx(expected, rel=1e-15)


def test_parse_value_rejects_a_unit_of_the_wrong_dimension():
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match=r"GripperParams\.a: unit 'MPa' is not a unit of m"):
        parse_value("5 MPa", "m", "GripperParams.a")
    with pytest.raises(ParameterError, match="unknown unit"):
        parse_value("5 flurlong", "m", "GripperParams.a")
    # any unit pint knows parses now (dynamics/units.py): an inch is 25.4 mm exactly (by definition)
    assert parse_value("5 inch", "m", "GripperParams.a") == pytest.approx(5 * 0.0254, rel=1e-15)


# --------------------------------------------------------------------------------------------
# parameter files
# --------------------------------------------------------------------------------------------
def _write(tmp_path, text, name="params.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_file_overrides_with_units(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    path = _write(tmp_path, 'set = "table1"\nmu_f = 0.5\n[gripper]\na = "4.5 mm"\n'
                            'mu_sf = { value = 1.2, unit = "MPa" }\ntheta0 = "25 deg"\n')
    ps = resolve_params(path)
    assert ps.a == pytest.approx(4.5e-3) and ps.b == TABLE1.b          # b from the base set
    assert ps.mu_sf == pytest.approx(1.2e6) and ps.mu_f == 0.5
    assert ps.theta0 == pytest.approx(math.radians(25))


def test_json_file(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    path = _write(tmp_path, '{"a": "5 mm", "n": 3}', "p.json")
    ps = resolve_params(path)
    assert ps.a == 5e-3 and ps.n == 3 and isinstance(ps.n, int)


def test_file_with_a_wrong_unit_names_file_field_unit_and_range(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    path = _write(tmp_path, 'a = "5 MPa"\n')
    with pytest.raises(ParameterError) as e:
        resolve_params(path)
    msg = str(e.value)
    assert path in msg and "GripperParams.a" in msg and "MPa" in msg
    assert "[0.0005, 0.05] m" in msg


def test_file_with_an_out_of_range_value_names_file_field_and_range(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    path = _write(tmp_path, '[gripper]\nb = "90 mm"\n')
    with pytest.raises(ParameterError) as e:
        resolve_params(path)
    msg = str(e.value)
    assert path in msg and "GripperParams.b = 0.09 m" in msg and "[0.0002, 0.05] m" in msg


def test_file_with_an_unknown_field_lists_the_known_ones(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match=r"no parameter 'radius'.*known: .*\ba\b"):
        resolve_params(_write(tmp_path, "radius = 1\n"))


def test_file_with_an_unknown_base_set(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match="unknown base set 'paperz'"):
        resolve_params(_write(tmp_path, 'set = "paperz"\n'))


def test_unreadable_and_missing_files(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match="cannot be parsed"):
        resolve_params(_write(tmp_path, "a = = 5\n"))
    with pytest.raises(ParameterError, match="does not exist"):
        resolve_params(str(tmp_path / "missing.toml"))


def test_unknown_set_name():
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match=r"unknown parameter set 'papr' \(known: paper, table1"):
        resolve_params("papr")


def test_cross_field_check_sees_all_overrides_together(tmp_path):
    """Check: interface — parameter declarations, parsing and their error messages."""
    # shortening the links and lengthening the base link is valid only as a pair
    path = _write(tmp_path, "base_link_fraction = 0.5\nlink_fraction = 0.1\n")
    ps = resolve_params(path)
    assert ps.base_link_fraction + ps.n_s * ps.link_fraction == pytest.approx(1.0)


# --------------------------------------------------------------------------------------------
# joint weights
# --------------------------------------------------------------------------------------------
def test_named_and_explicit_joint_weights():
    """Check: interface — parameter declarations, parsing and their error messages."""
    assert joint_weights("fem").tolist() == [-0.2, 0.0, 0.1, 0.3, 0.8]
    assert joint_weights("uniform").tolist() == [0.2] * 5
    assert joint_weights("0.1,0.2,0.3,0.2,0.2").sum() == pytest.approx(1.0)


@pytest.mark.parametrize("spec, pattern", [
    ("0.3,0.3,0.3,0.3,0.3", r"w \[1\]: must sum to 1, got Σw = 1\.5"),
    ("0.5,0.5", r"2 values given, the finger has n_s = 5"),
    ("femm", r"unknown name 'femm'"),
    ([0.2, 0.2, math.nan, 0.2, 0.4], r"finite"),
])
def test_bad_joint_weights(spec, pattern):
    """Check: interface — parameter declarations, parsing and their error messages."""
    with pytest.raises(ParameterError, match=pattern):
        joint_weights(spec)
