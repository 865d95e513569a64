"""modelDescription.xml (FMI 2.0 and 3.0) and buildDescription.xml, written from an FmuSpec.

Units: every unit string comes from :mod:`hydrogrip.dynamics.units`; ``UnitDefinitions`` gives its SI
base-unit exponents and the display units hydrogrip uses (deg, MPa, rpm, cm3) with FMI's
``display = factor * value + offset`` convention.
"""

from __future__ import annotations

import datetime as _dt
from xml.sax.saxutils import quoteattr

from hydrogrip import __version__
from hydrogrip.dynamics import units

from .spec import FmuSpec

__all__ = ["base_exponents", "model_description", "LOG_CATEGORIES", "build_description"]

def base_exponents(unit: str) -> dict:
    """Exponents of the SI base units of a unit string like ``m3/(s.Pa)`` or ``N.m.s/rad`` — from the one unit
    parser (:mod:`hydrogrip.dynamics.units`, pint's dimensions), not a table of this module."""
    return dict(units.unit(unit).exponents)


def _units_used(spec: FmuSpec) -> list[str]:
    seen = []
    for v in spec.variables:
        if v.unit and v.unit not in seen:
            seen.append(v.unit)
    return seen


def _unit_definitions(spec: FmuSpec) -> str:
    out = ["  <UnitDefinitions>"]
    for u in _units_used(spec):
        uu = units.unit(u)
        attrs = " ".join(f'{k}="{v}"' for k, v in uu.exponents)
        if uu.factor != 1.0:  # FMI: value in the base units = factor * value
            attrs += ("" if not attrs else " ") + f'factor="{uu.factor!r}"'
        d = units.display_unit(u)
        if d != u and not units.same_dimension(d, u):
            raise ValueError(f"display unit {d} is not a unit of {u}")
        out.append(f"    <Unit name={quoteattr(u)}>")
        out.append(f"      <BaseUnit {attrs}/>" if attrs else "      <BaseUnit/>")
        if d != u:
            out.append(f'      <DisplayUnit name={quoteattr(d)} factor="{1.0 / units.unit(d).factor!r}"/>')
        out.append("    </Unit>")
    out.append("  </UnitDefinitions>")
    return "\n".join(out)


def _attrs(**kw) -> str:
    return " ".join(f"{k}={quoteattr(str(v))}" for k, v in kw.items() if v is not None)


def _num(v):
    return None if v is None else repr(float(v))


def _var_attrs2(v) -> tuple[str, str]:
    """(ScalarVariable attributes, Real attributes) for FMI 2."""
    sv = _attrs(name=v.name, valueReference=v.vr, description=v.description or None, causality=v.causality,
                variability=v.variability, initial=v.initial)
    real = _attrs(declaredType=None, unit=v.unit, displayUnit=v.display_unit, min=_num(v.lo), max=_num(v.hi),
                  nominal=_num(v.nominal), derivative=None, start=_num(v.start))
    return sv, real


def _deps_attr(deps: list[int], kinds=None) -> str:
    return f'dependencies="{" ".join(str(d) for d in deps)}"'


def model_description(spec: FmuSpec, fmi_version: int, sources: list[str]) -> str:
    return _md2(spec, sources) if fmi_version == 2 else _md3(spec)


def _header_common(spec: FmuSpec) -> dict:
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    return dict(modelName=spec.model_name, description=spec.description,
                generationTool=f"hydrogrip {__version__} (CasADi C code + hydrogrip FMI layer)",
                generationDateAndTime=now, variableNamingConvention="flat")


def _vendor(spec: FmuSpec) -> str:
    import json
    return ('  <VendorAnnotations>\n    <Tool name="hydrogrip">\n      <hydrogrip '
            f'{_attrs(meta=json.dumps(spec.meta, sort_keys=True, default=str))}/>\n    </Tool>\n  </VendorAnnotations>')


def _enum_types(spec: FmuSpec, version: int) -> str:
    """TypeDefinitions of the enumerations (the initialisation mode)."""
    from .spec import INIT_ITEMS, INIT_TYPE

    if not any(v.declared_type for v in spec.by_kind("e")):
        return ""
    items = "\n".join(f"        <Item {_attrs(name=n, value=v, description=d)}/>" for n, v, d in INIT_ITEMS)
    if version == 2:
        return (f"  <TypeDefinitions>\n    <SimpleType name={quoteattr(INIT_TYPE)}>\n      <Enumeration>\n"
                f"{items}\n      </Enumeration>\n    </SimpleType>\n  </TypeDefinitions>")
    items = items.replace("        <Item", "      <Item")
    return f"  <TypeDefinitions>\n    <EnumerationType name={quoteattr(INIT_TYPE)}>\n{items}\n    </EnumerationType>\n  </TypeDefinitions>"


#: the log categories the C layer uses (fmu/c: hg_logf's category argument), declared in the modelDescription;
#: fmi2SetDebugLogging / fmi3SetDebugLogging take these names
LOG_CATEGORIES = (
    ("logEvents", "initialisation results (the steady state found, with its eigenvalues) and other events"),
    ("logStatusError", "calls that return Error: wrong call order, values outside their range, a failed "
                       "initialisation with its reason"),
    ("logStatusDiscard", "co-simulation steps that return Discard (the solver could not reach the step's end)"),
    ("logSolver", "the steady-state solver's search (scan, roots passed over) and the co-simulation solver's "
                  "statistics"),
)


def _log_categories() -> str:
    rows = "\n".join(f"    <Category {_attrs(name=n, description=d)}/>" for n, d in LOG_CATEGORIES)
    return f"  <LogCategories>\n{rows}\n  </LogCategories>"


def _dep_attr(deps, index=None) -> str:
    """``dependencies`` of a ModelStructure unknown; None: the attribute is left out (all knowns)."""
    if deps is None:
        return ""
    return f' dependencies="{" ".join(str(index[d] if index else d) for d in deps)}"'


def _md2(spec: FmuSpec, sources: list[str]) -> str:
    index = {v.vr: k + 1 for k, v in enumerate(spec.variables)}  # FMI 2 refers to variables by 1-based index
    head = _header_common(spec)
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="2.0" {_attrs(guid=spec.token, **head)} numberOfEventIndicators="0">']
    files = "\n".join(f'      <File name="{s}"/>' for s in sources)
    common = dict(modelIdentifier=spec.identifier, canNotUseMemoryManagementFunctions="true",
                  canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                  providesDirectionalDerivative="true" if "dir" in spec.functions else "false")
    if spec.me:
        L.append(f"  <ModelExchange {_attrs(**common, completedIntegratorStepNotNeeded='false')}>")
        L.append(f"    <SourceFiles>\n{files}\n    </SourceFiles>\n  </ModelExchange>")
    L.append(f"  <CoSimulation {_attrs(**common, canHandleVariableCommunicationStepSize='true', canInterpolateInputs='false', maxOutputDerivativeOrder='0', canRunAsynchronuously='false')}>")
    L.append(f"    <SourceFiles>\n{files}\n    </SourceFiles>\n  </CoSimulation>")
    L.append(_unit_definitions(spec))
    if _enum_types(spec, 2):
        L.append(_enum_types(spec, 2))
    L.append(_log_categories())
    ex = spec.experiment
    L.append(f"  <DefaultExperiment {_attrs(**{k: repr(float(v)) for k, v in ex.items()})}/>")
    L.append(_vendor(spec))
    L.append("  <ModelVariables>")
    for k, v in enumerate(spec.variables):
        sv, real = _var_attrs2(v)
        L.append(f"    <!-- {k + 1} -->")
        if v.kind == "e":
            en = _attrs(declaredType=v.declared_type, min=v.lo, max=v.hi, start=int(v.start))
            tag = "Enumeration" if v.declared_type else "Integer"
            L.append(f"    <ScalarVariable {sv}>\n      <{tag} {en}/>\n    </ScalarVariable>")
            continue
        if v.derivative_of is not None:
            real = (real + " " if real else "") + f'derivative="{index[v.derivative_of]}"'
        L.append(f"    <ScalarVariable {sv}>\n      <Real {real}/>\n    </ScalarVariable>")
    L.append("  </ModelVariables>")
    L.append("  <ModelStructure>")

    def unknowns(tag, deps):
        L.append(f"    <{tag}>")
        for vr, d in deps.items():
            L.append(f'      <Unknown index="{index[vr]}"{_dep_attr(d, index)}/>')
        L.append(f"    </{tag}>")

    unknowns("Outputs", spec.output_deps)
    if spec.derivative_deps:
        unknowns("Derivatives", spec.derivative_deps)
    unknowns("InitialUnknowns", dict(sorted(spec.initial_deps.items(), key=lambda kv: index[kv[0]])))
    L.append("  </ModelStructure>")
    L.append("</fmiModelDescription>")
    return "\n".join(L) + "\n"


def _md3(spec: FmuSpec) -> str:
    head = _header_common(spec)
    L = ['<?xml version="1.0" encoding="UTF-8"?>',
         f'<fmiModelDescription fmiVersion="3.0" {_attrs(instantiationToken=spec.token, **head)}>']
    common = dict(modelIdentifier=spec.identifier, canGetAndSetFMUState="true", canSerializeFMUState="true",
                  providesDirectionalDerivatives="true" if "dir" in spec.functions else "false")
    if spec.me:
        L.append(f"  <ModelExchange {_attrs(**common, needsCompletedIntegratorStep='true')}/>")
    L.append(f"  <CoSimulation {_attrs(**common, canHandleVariableCommunicationStepSize='true', hasEventMode='false', maxOutputDerivativeOrder='0')}/>")
    L.append(_unit_definitions(spec))
    if _enum_types(spec, 3):
        L.append(_enum_types(spec, 3))
    L.append(_log_categories())
    L.append(f"  <DefaultExperiment {_attrs(**{k: repr(float(v)) for k, v in spec.experiment.items()})}/>")
    L.append("  <ModelVariables>")
    for v in spec.variables:
        if v.kind == "e":
            a = _attrs(name=v.name, valueReference=v.vr, description=v.description or None, causality=v.causality,
                       variability=v.variability, declaredType=v.declared_type, min=v.lo, max=v.hi, start=int(v.start))
            L.append(f"    <{'Enumeration' if v.declared_type else 'Int64'} {a}/>")
            continue
        a = _attrs(name=v.name, valueReference=v.vr, description=v.description or None, causality=v.causality,
                   variability=v.variability, initial=v.initial, unit=v.unit if v.kind != "time" else "s",
                   displayUnit=v.display_unit, min=_num(v.lo), max=_num(v.hi), nominal=_num(v.nominal),
                   derivative=v.derivative_of, start=_num(v.start))
        L.append(f"    <Float64 {a}/>")
    L.append("  </ModelVariables>")
    L.append("  <ModelStructure>")
    for vr, d in spec.output_deps.items():
        L.append(f'    <Output valueReference="{vr}"{_dep_attr(d)}/>')
    for vr, d in spec.derivative_deps.items():
        L.append(f'    <ContinuousStateDerivative valueReference="{vr}"{_dep_attr(d)}/>')
    for vr, d in sorted(spec.initial_deps.items()):
        L.append(f'    <InitialUnknown valueReference="{vr}"{_dep_attr(d)}/>')
    L.append("  </ModelStructure>")
    import json
    L.append('  <Annotations>\n    <Annotation type="org.hydrogrip">\n      <hydrogrip '
             f'{_attrs(meta=json.dumps(spec.meta, sort_keys=True, default=str))}/>\n    </Annotation>\n  </Annotations>')
    L.append("</fmiModelDescription>")
    return "\n".join(L) + "\n"


def build_description(spec: FmuSpec, sources: list[str]) -> str:
    """FMI 3 ``sources/buildDescription.xml``."""
    files = "\n".join(f'      <SourceFile name="{s}"/>' for s in sources)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{spec.identifier}">\n'
            '    <SourceFileSet language="C99">\n'
            f"{files}\n"
            '      <PreprocessorDefinition name="_POSIX_C_SOURCE" value="200809L"/>\n'
            "    </SourceFileSet>\n"
            '    <Library name="m"/>\n'
            "  </BuildConfiguration>\n</fmiBuildDescription>\n")
