"""Units with dimension algebra (issue 30 item 5): one parser (dynamics/units.py, pint's definitions) for Python
and the FMU; derived units parse; every Real variable of every FMU carries a unit its UnitDefinitions resolve.

Sources: pint's own conversions (a second implementation: ``pint.UnitRegistry().Quantity(1, ...).to(...)``, with
pint's stock definitions, not this module's reading of them) and hand-computed factors (rpm = 2π/60 rad/s,
cm³/rev = 1e-6/(2π) m³/rad, 1 bar = 1e5 Pa, 1 g·cm² = 1e-7 kg·m², 1 cSt = 1e-6 m²/s, 1 inch = 0.0254 m).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass

import pytest

from hydrogrip.dynamics import units
from hydrogrip.dynamics.parameters import ParamSet, param, parse_value

pint = pytest.importorskip("pint")
STOCK = pint.UnitRegistry()   # pint as shipped: the independent conversion


# --- derived units parse at import -------------------------------------------------------------------------
@dataclass(frozen=True)
class _Derived(ParamSet):
    k_s: float = param(1e12, "Pa/m3", 0.0, 1e18, "spring stiffness of an accumulator", "test")
    G: float = param(1e-12, "m3/(s.Pa)", 0.0, 1.0, "a leakage conductance", "test")
    c: float = param(1e-3, "N.m.s/rad", 0.0, 1.0, "a rotary damping", "test")
    h: float = param(10.0, "W/(m2.K)", 0.0, 1e6, "a film coefficient", "test")


def test_a_parameter_in_a_derived_unit_is_declared_at_import_and_converts():
    """``param(…, "Pa/m3")`` was refused at import (a closed table); the class above was made at import. A value
    with a unit converts by the dimension algebra: 1 MPa/cm3 = 1e6 / 1e-6 Pa/m3 = 1e12 Pa/m3 (by hand).
    Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    p = _Derived().with_strings({"k_s": "2 MPa/cm3", "G": "3 mm3/(s.MPa)", "h": "5 mW/(cm2.K)"})
    assert p.k_s == pytest.approx(2e12, rel=1e-15)
    assert p.G == pytest.approx(3e-9 / 1e6, rel=1e-15)
    assert p.h == pytest.approx(5e-3 / 1e-4, rel=1e-15)
    with pytest.raises(Exception, match="not a unit of Pa/m3"):
        _Derived().with_strings({"k_s": "2 MPa"})


# --- conversions against pint itself and by hand ------------------------------------------------------------
#: (hydrogrip spelling, the same unit in pint's stock notation, its SI unit in pint's notation)
AGAINST_PINT = [
    ("MPa", "megapascal", "pascal"), ("cm3", "centimeter**3", "meter**3"), ("rpm", "revolution/minute", "radian/second"),
    ("deg", "degree", "radian"), ("mN.m/A", "millinewton*meter/ampere", "newton*meter/ampere"),
    ("kPa", "kilopascal", "pascal"), ("mH", "millihenry", "henry"), ("g.cm2", "gram*centimeter**2", "kilogram*meter**2"),
    ("MPa/(rad.s)", "megapascal/(radian*second)", "pascal/(radian*second)"), ("cSt", "centistokes", "meter**2/second"),
    ("deg/s", "degree/second", "radian/second"), ("bar", "bar", "pascal"), ("kHz", "kilohertz", "hertz"),
]


@pytest.mark.parametrize("ours,stock,si", AGAINST_PINT)
def test_factors_equal_pints_own_conversion(ours, stock, si):
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    expect = STOCK.Quantity(1.0, stock).to(si).magnitude
    assert units.unit(ours).factor == pytest.approx(expect, rel=1e-14)


@pytest.mark.parametrize("ours,si,factor", [
    ("rpm", "rad/s", 2 * math.pi / 60), ("cm3/rev", "m3/rad", 1e-6 / (2 * math.pi)), ("bar", "Pa", 1e5),
    ("g.cm2", "kg.m2", 1e-7), ("cSt", "m2/s", 1e-6), ("inch", "m", 0.0254), ("MPa/cm3", "Pa/m3", 1e12),
    ("mN.m", "N.m", 1e-3), ("ms", "s", 1e-3), ("deg", "rad", math.pi / 180)])
def test_factors_by_hand(ours, si, factor):
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    assert units.to_si(1.0, ours, si) == pytest.approx(factor, rel=1e-14)


def test_decimal_factors_are_exact_so_range_ends_typed_in_display_units_pass():
    """(0.01 m)³ is 1.0000000000000002e-06 in binary arithmetic; the factor is the decimal 1e-06 (the old table's
    number) so that a range end typed in the display unit passes its own range: 20 cm3 for the reservoir margin
    declared [0, 20e-6] m3, 180 deg for θ declared [0, π] rad.
    Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    from hydrogrip.dynamics.quantities import QUANTITIES as Q

    assert units.unit("cm3").factor == 1e-6 and units.unit("g.cm2").factor == 1e-7
    assert Q["reservoir_margin"].check_display(20.0) <= 20e-6
    assert Q["theta"].check_display(180.0) == pytest.approx(math.pi, rel=1e-16)


@pytest.mark.parametrize("name,exps", [
    ("Pa", {"kg": 1, "m": -1, "s": -2}), ("m3/(s.Pa)", {"m": 4, "kg": -1, "s": 1}),
    ("N.m/A", {"kg": 1, "m": 2, "s": -2, "A": -1}), ("rad/s2", {"rad": 1, "s": -2}), ("1", {}),
    ("Pa/m3", {"kg": 1, "m": -4, "s": -2}), ("K/W", {"K": 1, "kg": -1, "m": -2, "s": 3}),
    ("V.s/rad", {"kg": 1, "m": 2, "s": -2, "A": -1, "rad": -1})])
def test_si_base_exponents_by_hand(name, exps):
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    assert dict(units.unit(name).exponents) == exps


def test_dimension_errors_and_unknown_units():
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    with pytest.raises(units.UnitError, match="not a unit of m3"):
        units.to_si(1.0, "MPa", "m3")
    with pytest.raises(units.UnitError, match="not a unit of Hz"):   # the radian is a dimension (as in FMI)
        units.to_si(1.0, "rad/s", "Hz")
    with pytest.raises(units.UnitError, match="unknown unit"):
        units.unit("flurlong")
    with pytest.raises(units.UnitError, match="unknown unit"):
        units.unit("m3/s/Pa")
    assert not units.same_dimension("rad", "1") and units.same_dimension("rpm", "rad/s")


@pytest.mark.parametrize("name,rate", [("K", "K/s"), ("rad/s", "rad/s2"), ("m3", "m3/s"), ("1", "1/s"),
                                       ("m3/(s.Pa)", "m3/(s2.Pa)"), ("Pa", "Pa/s")])
def test_rate_unit_is_the_unit_over_a_second(name, rate):
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    assert units.rate_unit(name) == rate
    e, r = dict(units.unit(name).exponents), dict(units.unit(rate).exponents)
    e["s"] = e.get("s", 0) - 1
    assert r == {k: v for k, v in e.items() if v}


def test_display_names_are_kept():
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    assert units.DISPLAY == {"rad": "deg", "Pa": "MPa", "rad/s": "rpm", "m3": "cm3"}
    for si, d in units.DISPLAY.items():
        assert units.same_dimension(si, d)


def test_parse_value_uses_the_same_parser():
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    assert parse_value("3.5 MPa", "Pa", "x") == 3.5e6
    assert parse_value({"value": 30, "unit": "rpm"}, "rad/s", "x") == pytest.approx(math.pi, rel=1e-15)


def test_the_fmu_has_no_unit_table_of_its_own():
    """One table: the FMU writer's base-unit exponents and derivative units come from dynamics/units.py.
    Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    from hydrogrip.fmu import model_description, spec

    assert not hasattr(model_description, "_DERIVED")
    assert model_description.base_exponents("Pa/m3") == dict(units.unit("Pa/m3").exponents)
    assert spec._rate_unit("K") == "K/s"


# --- every variable of every FMU carries a unit -------------------------------------------------------------
def _reals(path):
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    defs = {}
    for u in root.iter("Unit"):
        b = u.find("BaseUnit")
        defs[u.get("name")] = {k: float(v) for k, v in (b.attrib if b is not None else {}).items()}
    reals = [(sv.get("name"), sv.find("Real")) for sv in root.iter("ScalarVariable") if sv.find("Real") is not None]
    reals += [(v.get("name"), v) for v in root.iter("Float64")]  # FMI 3
    return reals, defs


def _check_units(path):
    reals, defs = _reals(path)
    missing = [n for n, r in reals if not r.get("unit") and not r.get("declaredType")]
    assert missing == []
    for n, r in reals:
        u = r.get("unit")
        if u is None:
            continue
        assert u in defs, (n, u)
        expect = {k: float(v) for k, v in units.unit(u).exponents}
        if units.unit(u).factor != 1.0:
            expect["factor"] = units.unit(u).factor
        # the written exponents equal pint's stock dimensionality (radian counted apart, as FMI does)
        assert defs[u] == expect, (n, u)
    return dict((n, r.get("unit")) for n, r in reals)


@pytest.fixture(scope="module", params=[2, 3])
def thermal_fmu(tmp_path_factory, request):
    from hydrogrip.dynamics.plant import Fidelity, PlantModel, PlantParams
    from hydrogrip.fmu.export import export_fmu
    from hydrogrip.fmu.spec import plant_spec

    m = PlantModel(Fidelity.named("standard", thermal="two-node"), PlantParams())
    x0, u0 = m.rest_state(0.0)
    return str(export_fmu(plant_spec(m, x0, u0, identifier="hg_thermal"), tmp_path_factory.mktemp("th") / "th.fmu",
                          fmi_version=request.param))


def test_every_variable_of_the_thermal_plant_fmu_has_a_unit(thermal_fmu):
    """The thermal FMU's ``der(motor.T_w)`` had no unit (the FMU's own rate table lacked K); every Real variable
    carries one now, resolved in UnitDefinitions with pint's exponents.
    Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    got = _check_units(thermal_fmu)
    assert got["der(motor.T_w)"] == "K/s" and got["der(motor.T_h)"] == "K/s"
    assert got["motor.T_w"] == "K"
    assert len(got) > 50


@pytest.mark.parametrize("version", ["2", "3"])
def test_every_variable_of_the_controller_fmu_has_a_unit(tmp_path, version):
    """Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    from hydrogrip.cli import main

    out = tmp_path / "ctrl.fmu"
    assert main(["export-fmu", "--what", "controller", "--fmi-version", version, "--out", str(out)]) == 0
    got = _check_units(out)
    assert len(got) > 5


def test_a_second_process_reads_the_resolved_units_without_pint(tmp_path):
    """What pint resolved is kept beside the compiled-code cache: the first process imports pint, the second,
    meeting the same spellings, does not (pint costs about 2 s to import); with the cache off, every process does.
    Check: interface — the unit machinery (parsing, display names, the FMU's units)"""
    import os
    import subprocess
    import sys

    code = ("import sys; import hydrogrip.dynamics.quantities, hydrogrip.dynamics.plant; "
            "print('pint' in sys.modules)")

    def run(cache):
        env = dict(os.environ, HYDROGRIP_JIT_CACHE=cache)
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                              check=True).stdout.strip()

    cache = str(tmp_path / "jit")
    assert run(cache) == "True"
    assert any(f.startswith("units-") for f in os.listdir(cache))
    assert run(cache) == "False"
    assert run("off") == "True"
