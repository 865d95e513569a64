"""A closed-loop scene as an SSP 1.0 archive (System Structure and Parameterization): the plant FMU, the
controller FMU, their connections, one parameter set per component and the scene's time-varying input as a
system-level input connector with its time table, for co-simulation tools (libcosim, fmpy's SSP simulation, and
any other SSP importer). Written by ``hydrogrip export-ssp SCENE`` (hydrogrip.cmd_ssp).

Archive layout::

    SystemStructure.ssd           the system: a system connector F_d [N] (the push; F_h or theta_ref for other
                                  scenes) connected to plant.F_d, its table named by an ``org.hydrogrip.inputs``
                                  annotation; two components with a connector (and its unit) for every
                                  connected variable and a parameter connector for every parameter-set value
                                  of causality parameter; ``ssd:Units``; the DefaultExperiment with libcosim's
                                  fixed-step annotation (the step)
    resources/plant.fmu           FMI 2 co-simulation (the SSP tools read FMI 2)
    resources/controller.fmu
    resources/plant.ssv           the holding current i_cmd, init_mode = 2 (the states start at the scene's
                                  held steady state, the FMU's start values)
    resources/controller.ssv      the controller's gains, theta_ref, and its inputs' start values (the held
                                  measurements)
    resources/F_d.csv             the input's time table (``time,F_d``; each value holds until the next row)

Connections: plant ``theta``, ``dp`` (``theta_meas``, ``dp_meas`` when the sensors lag), ``omega`` →
controller ``theta``, ``dp``, ``omega``; controller ``i_cmd`` → plant ``i_cmd``.

Both SSP masters used here are Jacobi-type (each FMU sees the other's outputs of the previous
communication point), unlike the native loop's sample-and-hold order (measure at t_k, command from
t_k): see docs/cosimulation.md for the measured effect.
"""

from __future__ import annotations

import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

from hydrogrip.dynamics.simulate import write_atomic

__all__ = ["NS", "loop_connections", "system_structure", "table_csv", "read_tables", "table_value", "write_archive",
           "read_parameter_sets", "simulate_fmpy", "SYSTEM_CONNECTION", "prepare_for_libcosim", "simulate_libcosim"]

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')


def _fmu_variables(path) -> dict:
    from fmpy import read_model_description

    return {v.name: v for v in read_model_description(str(path)).modelVariables}


def loop_connections(plant_vars: dict, ctrl_vars: dict) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) of the closed loop."""
    outs = {n for n, v in plant_vars.items() if v.causality == "output"}
    meas = {"theta": "theta_meas" if "theta_meas" in outs else "theta",
            "dp": "dp_meas" if "dp_meas" in outs else "dp"}
    missing = [n for n in (*meas.values(), "i_cmd") if n not in plant_vars] + \
              [n for n in ("theta", "dp", "i_cmd") if n not in ctrl_vars]
    if missing:
        raise ValueError(f"the plant/controller FMUs lack the loop's variables {missing}")
    cons = [("plant", meas["theta"], "controller", "theta"), ("plant", meas["dp"], "controller", "dp"),
            ("controller", "i_cmd", "plant", "i_cmd")]
    if "omega" in ctrl_vars:  # the law's speed feedback and the drive's caps read the pump speed
        if "omega" not in outs:
            raise ValueError("the controller FMU takes the pump speed 'omega', which the plant FMU does not output")
        cons.insert(2, ("plant", "omega", "controller", "omega"))
    return cons


def _ssv(name: str, values: dict, variables: dict) -> str:
    rows = []
    for k, v in values.items():
        if k not in variables:
            raise ValueError(f"parameter set '{name}': the FMU has no variable '{k}'")
        typ = "Integer" if variables[k].type in ("Integer", "Enumeration") else "Real"
        val = int(v) if typ == "Integer" else repr(float(v))
        unit = f' unit={quoteattr(variables[k].unit)}' if typ == "Real" and getattr(variables[k], "unit", None) else ""
        rows.append(f'    <ssv:Parameter name={quoteattr(k)}><ssv:{typ} value="{val}"{unit}/></ssv:Parameter>')
    units = sorted({variables[k].unit for k in values if variables[k].type == "Real" and variables[k].unit})
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
            f'version="1.0" name={quoteattr(name)}>\n  <ssv:Parameters>\n' + "\n".join(rows) +
            "\n  </ssv:Parameters>\n" + _units_xml(units, "ssv") + "</ssv:ParameterSet>\n")


def _units_xml(units, prefix: str = "ssd") -> str:
    """``<prefix:Units>`` with each unit's SI base-unit exponents (the FMUs' own UnitDefinitions)."""
    from .model_description import base_exponents

    if not units:
        return ""
    rows = []
    for u in units:
        exps = " ".join(f'{k}="{v}"' for k, v in base_exponents(u).items())
        rows.append(f"    <ssc:Unit name={quoteattr(u)}><ssc:BaseUnit {exps}/></ssc:Unit>")
    return f"  <{prefix}:Units>\n" + "\n".join(rows) + f"\n  </{prefix}:Units>\n"


def _type(var) -> str:
    if var.type in ("Integer", "Enumeration"):
        return "<ssc:Integer/>"
    return f"<ssc:Real unit={quoteattr(var.unit)}/>" if getattr(var, "unit", None) else "<ssc:Real/>"


def _connector(name, kind, var) -> str:
    return f'          <ssd:Connector name={quoteattr(name)} kind="{kind}">{_type(var)}</ssd:Connector>'


def system_structure(conns, variables: dict, values: dict, step: float, t_end: float, name: str,
                     system_inputs: dict | None = None, description: str = "") -> str:
    """The SSD: one component per FMU with a connector for every connected variable (kind input/output,
    with its unit) and for every value of its parameter set that is not an input (kind parameter); the
    system-level inputs (``system_inputs``: name -> (unit, table file, interpolation)) as connectors of the
    system, their time tables named in an annotation; units declared; libcosim's fixed-step annotation."""
    system_inputs = system_inputs or {}
    units = set()
    comps = []
    for comp, vars_ in variables.items():
        cons, seen = [], set()
        for a, ca_, b, cb in conns:
            for who, conn, kind in ((a, ca_, "output"), (b, cb, "input")):
                if who == comp and conn not in seen:
                    seen.add(conn)
                    cons.append(_connector(conn, kind, vars_[conn]))
        for k in values.get(comp, {}):   # parameters set by the parameter set are parameter connectors
            if k not in seen and vars_[k].causality == "parameter":
                seen.add(k)
                cons.append(_connector(k, "parameter", vars_[k]))
        units |= {vars_[c].unit for c in seen if vars_[c].type == "Real" and getattr(vars_[c], "unit", None)}
        binding = (f'        <ssd:ParameterBindings>\n          <ssd:ParameterBinding source="resources/{comp}.ssv"/>\n'
                   '        </ssd:ParameterBindings>\n') if values.get(comp) else ""
        comps.append(f'      <ssd:Component name="{comp}" source="resources/{comp}.fmu" '
                     'type="application/x-fmu-sharedlibrary">\n        <ssd:Connectors>\n' + "\n".join(cons) +
                     "\n        </ssd:Connectors>\n" + binding + "      </ssd:Component>")
    sys_cons = "".join(f'      <ssd:Connector name={quoteattr(n)} kind="input"><ssc:Real unit={quoteattr(u)}/>'
                       "</ssd:Connector>\n" for n, (u, _, _) in system_inputs.items())
    units |= {u for u, _, _ in system_inputs.values()}
    links = "\n".join((f'      <ssd:Connection startElement="{a}" ' if a else "      <ssd:Connection ") +
                      f'startConnector="{ca_}" endElement="{b}" endConnector="{cb}"/>' for a, ca_, b, cb in conns)
    tables = "".join(f'          <hg:Input connector={quoteattr(n)} table={quoteattr(f)} interpolation={quoteattr(i)}/>\n'
                     for n, (_, f, i) in system_inputs.items())
    sys_ann = ('    <ssd:Annotations>\n      <ssc:Annotation type="org.hydrogrip.inputs">\n'
               f'        <hg:Inputs xmlns:hg="urn:hydrogrip:ssp">\n{tables}        </hg:Inputs>\n'
               "      </ssc:Annotation>\n    </ssd:Annotations>\n") if system_inputs else ""
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssd:SystemStructureDescription {NS} version="1.0" name={quoteattr(name)}>\n'
            f'  <ssd:System name={quoteattr(name)} description={quoteattr(description or "hydrogrip closed loop")}>\n'
            + (f"    <ssd:Connectors>\n{sys_cons}    </ssd:Connectors>\n" if sys_cons else "") +
            "    <ssd:Elements>\n" + "\n".join(comps) + "\n    </ssd:Elements>\n"
            "    <ssd:Connections>\n" + links + "\n    </ssd:Connections>\n" + sys_ann + "  </ssd:System>\n"
            + _units_xml(sorted(units)) +
            f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(t_end)!r}">\n'
            '    <ssd:Annotations>\n      <ssc:Annotation type="com.opensimulationplatform">\n'
            f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{float(step)!r}"/></osp:Algorithm>\n'
            "      </ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n"
            "</ssd:SystemStructureDescription>\n")


def table_csv(name: str, rows) -> str:
    """A time table ``time,<name>`` [s, SI]: the value holds from each time until the next (``previous``)."""
    return f"time,{name}\n" + "".join(f"{float(t)!r},{float(v)!r}\n" for t, v in rows)


def read_tables(ssp) -> dict:
    """``{connector: [(t, value), ...]}``: the system-level inputs' time tables of an archive."""
    import re

    out = {}
    with zipfile.ZipFile(ssp) as z:
        ssd = z.read("SystemStructure.ssd").decode()
        for m in re.finditer(r'<hg:Input connector="([^"]+)" table="([^"]+)"', ssd):
            lines = z.read(m.group(2)).decode().strip().splitlines()[1:]
            out[m.group(1)] = [tuple(float(c) for c in ln.split(",")) for ln in lines]
    return out


def table_value(rows, t: float) -> float:
    """The table's value at ``t`` (the last row at or before t, within 1e-12 s; 0 before the first)."""
    v = 0.0
    for tk, vk in rows:
        if tk <= t + 1e-12:
            v = vk
    return v


def write_archive(out, fmus: dict, values: dict, conns, *, step: float, t_end: float, name: str = "hydrogrip_loop",
                  system_inputs: dict | None = None, description: str = "") -> Path:
    """Write the SSP archive ``out`` (atomically) from FMI 2 co-simulation FMUs (``{component: path}``), their
    parameter sets (``{component: {variable: value}}``), the connections ``(start element or None for the
    system, start connector, end element, end connector)`` and the system-level inputs (``{name: (unit,
    rows)}``, each a time table)."""
    variables = {c: _fmu_variables(p) for c, p in fmus.items()}
    si = {n: (u, f"resources/{n}.csv", "previous") for n, (u, _) in (system_inputs or {}).items()}
    ssd = system_structure(conns, variables, values, step, t_end, name, si, description)
    files = {"SystemStructure.ssd": ssd.encode()}
    for c, vals in values.items():
        if vals:
            files[f"resources/{c}.ssv"] = _ssv(c, vals, variables[c]).encode()
    for n, (_, rows) in (system_inputs or {}).items():
        files[f"resources/{n}.csv"] = table_csv(n, rows).encode()
    for c, p in fmus.items():
        files[f"resources/{c}.fmu"] = Path(p).read_bytes()

    def writer(f):
        with zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
            for k, v in files.items():
                z.writestr(k, v)

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, writer, mode="wb")
    return out


def read_parameter_sets(ssp) -> dict:
    """``{component: {name: value}}`` from the archive's parameter bindings (read with fmpy's SSP reader)."""
    from fmpy.ssp.ssd import find_components, read_ssd

    ssd = read_ssd(str(ssp))
    out = {}
    for c in find_components(ssd.system):
        vals = {}
        for b in c.parameterBindings:
            for ps in b.parameterValues:
                for p in ps.parameters:
                    vals[p.name] = p.value
        out[c.name] = vals
    return out


def simulate_fmpy(ssp, t_end: float | None = None, step: float | None = None, start_connectors: bool = True):
    """Run the archive with fmpy's SSP master (``fmpy.ssp.simulation.simulate_ssp``).

    fmpy's master does not apply the SSD's own parameter bindings; they are passed to it as its
    ``parameter_set`` (names prefixed by the component, as it expects). The system-level inputs' time tables
    (``F_d`` …) are its ``input`` functions (read one step ahead: fmpy hands a system input on one step late). It starts every connector at 0; with ``start_connectors`` each
    component's connectors start instead at the values the initialised FMU reports (its computed outputs, the
    inputs as its parameter set started them) — what the SSD declares as their start values. Returns fmpy's
    result array (columns ``plant.theta``, ``controller.i_cmd`` …, the connector values after each step).
    """
    import re

    import fmpy.ssp.simulation as fs
    from fmpy.ssp.ssd import Parameter, ParameterSet

    with zipfile.ZipFile(ssp) as z:
        ssd_text = z.read("SystemStructure.ssd").decode()
    if t_end is None:
        t_end = float(re.search(r'stopTime="([^"]+)"', ssd_text).group(1))
    if step is None:
        step = float(re.search(r'baseStepSize="([^"]+)"', ssd_text).group(1))
    params = ParameterSet(name="bindings", parameters=[
        Parameter(name=f"{comp}.{k}", type="Real", value=v)
        for comp, vals in read_parameter_sets(ssp).items() for k, v in vals.items()])
    # fmpy's master puts a system input's value on the system connector at the start of a step and hands it to
    # the component only after that step: the table is read one step ahead, so the component sees the value
    # of t during [t, t + step), as libcosim's override gives it
    inputs = {n: (lambda rows: (lambda t: table_value(rows, t + step)))(rows) for n, rows in read_tables(ssp).items()}
    original = fs.instantiate_fmu

    def instantiate(component, *a, **kw):
        original(component, *a, **kw)
        if start_connectors:
            for c in component.connectors:
                if c.kind in ("input", "output"):
                    c.value = fs.get_value(component, c.name)

    fs.instantiate_fmu = instantiate
    try:
        return fs.simulate_ssp(str(ssp), stop_time=t_end, step_size=step, parameter_set=params, input=inputs)
    finally:
        fs.instantiate_fmu = original


SYSTEM_CONNECTION = r'\s*<ssd:Connection startConnector="([^"]+)" endElement="([^"]+)" endConnector="([^"]+)"/>'


def prepare_for_libcosim(folder) -> list[tuple[str, str, str]]:
    """libcosim's SSP loader refuses a connection that starts at a connector of the system (SSP's way to feed a
    system-level input, ``startElement`` left out): remove those connections from the unpacked archive in
    ``folder`` and return them as ``(system connector, component, connector)``, for the caller to drive the
    component's input from the connector's time table (:func:`read_tables`, libcosim's override manipulator)."""
    import re

    sd = Path(folder, "SystemStructure.ssd")
    text = sd.read_text()
    feeds = [m.groups() for m in re.finditer(SYSTEM_CONNECTION, text)]
    if feeds:
        sd.write_text(re.sub(SYSTEM_CONNECTION, "", text))
    return feeds


def simulate_libcosim(ssp, t_end: float, record=(("plant", "theta"), ("plant", "dp"), ("controller", "i_cmd"))):
    """Run the archive in libcosim (``CosimExecution.from_ssp_file``, its fixed-step algorithm and step from
    the archive's annotation). The system-level inputs' time tables are applied to the components' inputs
    they connect to with libcosim's override manipulator, before each step (the value at the step's start).
    Returns ``{"t": [...], "plant.theta": [...], ...}``, values after each step.

    libcosim aborts the process on FMUs it cannot load: call this in a process of its own
    (``python -m hydrogrip.fmu.libcosim_run --ssp``)."""
    import re
    import xml.etree.ElementTree as ET

    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    tables = read_tables(ssp)
    with zipfile.ZipFile(ssp) as z:
        ssd_text = z.read("SystemStructure.ssd").decode()
    step = float(re.search(r'baseStepSize="([^"]+)"', ssd_text).group(1))
    with tempfile.TemporaryDirectory(prefix="hydrogrip_ssp_") as d:
        with zipfile.ZipFile(ssp) as z:
            z.extractall(d)
        feeds = prepare_for_libcosim(d)
        ex = CosimExecution.from_ssp_file(d)
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        man = CosimManipulator.create_override()
        ex.add_manipulator(man)
        vrs = {}
        for comp in {c for c, _ in record} | {c for _, c, _ in feeds}:
            with zipfile.ZipFile(Path(d) / "resources" / f"{comp}.fmu") as zz:
                root = ET.fromstring(zz.read("modelDescription.xml"))
            vrs[comp] = {e.get("name"): int(e.get("valueReference")) for e in root.iter()
                         if e.get("valueReference") is not None}
        idx = {c: ex.slave_index_from_instance_name(c) for c in vrs}
        n = int(round(t_end / step))
        res = {"t": [], **{f"{c}.{v}": [] for c, v in record}, "ok": True, "step": step}
        for k in range(n):
            for src, comp, conn in feeds:
                man.slave_real_values(idx[comp], [vrs[comp][conn]], [table_value(tables.get(src, []), k * step)])
            if not ex.step():
                res["ok"] = False
                break
            res["t"].append((k + 1) * step)
            for c, v in record:
                res[f"{c}.{v}"].append(obs.last_real_values(idx[c], [vrs[c][v]])[0])
    return res
