"""The closed loop as an SSP 1.0 archive (System Structure and Parameterization): the plant FMU, the
controller FMU, their connections and one parameter set per component, for co-simulation tools
(libcosim, fmpy's SSP simulation, and any other SSP importer).

Archive layout::

    SystemStructure.ssd           the system: two components, their connectors and connections, the
                                  DefaultExperiment (with libcosim's fixed-step annotation: the step)
    resources/plant.fmu           FMI 2 co-simulation (the SSP tools read FMI 2)
    resources/controller.fmu
    resources/plant.ssv           parameter set of the plant (start values: parameters and the input
                                  i_cmd; with ``init = steady-state`` the plant solves its steady state
                                  for them in initialisation mode)
    resources/controller.ssv      the controller's gains, reference theta_ref and bumpless start state

Connections: plant ``theta``, ``dp`` (``theta_meas``, ``dp_meas`` when the sensors lag) → controller
``theta``, ``dp``; controller ``i_cmd`` → plant ``i_cmd``. ``theta_ref`` is a parameter-set value,
not a connector, so a master never overwrites it with an unconnected connector's default.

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
    return [("plant", meas["theta"], "controller", "theta"), ("plant", meas["dp"], "controller", "dp"),
            ("controller", "i_cmd", "plant", "i_cmd")]


def _ssv(name: str, values: dict, variables: dict) -> str:
    rows = []
    for k, v in values.items():
        if k not in variables:
            raise ValueError(f"parameter set '{name}': the FMU has no variable '{k}'")
        typ = "Integer" if variables[k].type in ("Integer", "Enumeration") else "Real"
        val = int(v) if typ == "Integer" else repr(float(v))
        rows.append(f'    <ssv:Parameter name={quoteattr(k)}><ssv:{typ} value="{val}"/></ssv:Parameter>')
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
            f'version="1.0" name={quoteattr(name)}>\n  <ssv:Parameters>\n' + "\n".join(rows) +
            "\n  </ssv:Parameters>\n</ssv:ParameterSet>\n")


def _connector(name, kind, var) -> str:
    return f'          <ssd:Connector name={quoteattr(name)} kind="{kind}"><ssc:Real/></ssd:Connector>'


def system_structure(conns, plant_vars, ctrl_vars, step: float, t_end: float, name: str) -> str:
    comps = []
    for comp, vars_ in (("plant", plant_vars), ("controller", ctrl_vars)):
        cons = []
        for a, ca_, b, cb in conns:
            if a == comp:
                cons.append(_connector(ca_, "output", vars_[ca_]))
            if b == comp:
                cons.append(_connector(cb, "input", vars_[cb]))
        comps.append(f'      <ssd:Component name="{comp}" source="resources/{comp}.fmu" '
                     'type="application/x-fmu-sharedlibrary">\n        <ssd:Connectors>\n' + "\n".join(cons) +
                     '\n        </ssd:Connectors>\n        <ssd:ParameterBindings>\n'
                     f'          <ssd:ParameterBinding source="resources/{comp}.ssv"/>\n'
                     '        </ssd:ParameterBindings>\n      </ssd:Component>')
    links = "\n".join(f'      <ssd:Connection startElement="{a}" startConnector="{ca_}" endElement="{b}" '
                      f'endConnector="{cb}"/>' for a, ca_, b, cb in conns)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            f'<ssd:SystemStructureDescription {NS} version="1.0" name={quoteattr(name)}>\n'
            f'  <ssd:System name={quoteattr(name)} description="hydrogrip plant FMU + controller FMU, closed loop">\n'
            "    <ssd:Elements>\n" + "\n".join(comps) + "\n    </ssd:Elements>\n"
            "    <ssd:Connections>\n" + links + "\n    </ssd:Connections>\n  </ssd:System>\n"
            f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{float(t_end)!r}">\n'
            '    <ssd:Annotations>\n      <ssc:Annotation type="com.opensimulationplatform">\n'
            f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{float(step)!r}"/></osp:Algorithm>\n'
            "      </ssc:Annotation>\n    </ssd:Annotations>\n  </ssd:DefaultExperiment>\n"
            "</ssd:SystemStructureDescription>\n")


def write_ssp(out, plant_fmu, controller_fmu, plant_values: dict, controller_values: dict, *, step: float,
              t_end: float, name: str = "hydrogrip_loop") -> Path:
    """Write the SSP archive ``out`` (atomically) from two FMI 2 co-simulation FMUs and their start values."""
    pv, cv = _fmu_variables(plant_fmu), _fmu_variables(controller_fmu)
    conns = loop_connections(pv, cv)
    ssd = system_structure(conns, pv, cv, step, t_end, name)
    files = {"SystemStructure.ssd": ssd.encode(),
             "resources/plant.ssv": _ssv("plant", plant_values, pv).encode(),
             "resources/controller.ssv": _ssv("controller", controller_values, cv).encode(),
             "resources/plant.fmu": Path(plant_fmu).read_bytes(),
             "resources/controller.fmu": Path(controller_fmu).read_bytes()}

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


def simulate_fmpy(ssp, t_end: float | None = None, step: float | None = None):
    """Run the archive with fmpy's SSP master (``fmpy.ssp.simulation.simulate_ssp``).

    fmpy's master does not apply the SSD's own parameter bindings; they are passed to it as its
    ``parameter_set`` (names prefixed by the component, as it expects). Returns fmpy's result array
    (columns ``plant.theta``, ``controller.i_cmd`` …, the connector values after each step).
    """
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter, ParameterSet

    import re

    with zipfile.ZipFile(ssp) as z:
        ssd_text = z.read("SystemStructure.ssd").decode()
    if t_end is None:
        t_end = float(re.search(r'stopTime="([^"]+)"', ssd_text).group(1))
    if step is None:
        step = float(re.search(r'baseStepSize="([^"]+)"', ssd_text).group(1))
    params = ParameterSet(name="bindings", parameters=[
        Parameter(name=f"{comp}.{k}", type="Real", value=v)
        for comp, vals in read_parameter_sets(ssp).items() for k, v in vals.items()])
    return simulate_ssp(str(ssp), stop_time=t_end, step_size=step, parameter_set=params)


def simulate_libcosim(ssp, t_end: float, record=(("plant", "theta"), ("plant", "dp"), ("controller", "i_cmd"))):
    """Run the archive in libcosim (``CosimExecution.from_ssp_file``, its fixed-step algorithm and step from
    the archive's annotation). Returns ``{"t": [...], "plant.theta": [...], ...}``, values after each step.

    libcosim aborts the process on FMUs it cannot load: call this in a process of its own
    (``python -m hydrogrip.fmu.libcosim_run --ssp``)."""
    import re

    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    with zipfile.ZipFile(ssp) as z:
        step = float(re.search(r'baseStepSize="([^"]+)"', z.read("SystemStructure.ssd").decode()).group(1))
        with tempfile.TemporaryDirectory(prefix="hydrogrip_ssp_") as d:
            z.extractall(d)
            ex = CosimExecution.from_ssp_file(d)
            obs = CosimObserver.create_last_value()
            ex.add_observer(obs)
            vrs = {}
            with zipfile.ZipFile(Path(d) / "resources" / "plant.fmu") as zp, \
                    zipfile.ZipFile(Path(d) / "resources" / "controller.fmu") as zc:
                import xml.etree.ElementTree as ET

                for comp, zz in (("plant", zp), ("controller", zc)):
                    root = ET.fromstring(zz.read("modelDescription.xml"))
                    vrs[comp] = {e.get("name"): int(e.get("valueReference")) for e in root.iter()
                                 if e.get("valueReference") is not None}
            idx = {c: ex.slave_index_from_instance_name(c) for c in ("plant", "controller")}
            n = int(round(t_end / step))
            res = {"t": [], **{f"{c}.{v}": [] for c, v in record}, "ok": True, "step": step}
            for k in range(n):
                if not ex.step():
                    res["ok"] = False
                    break
                res["t"].append((k + 1) * step)
                for c, v in record:
                    res[f"{c}.{v}"].append(obs.last_real_values(idx[c], [vrs[c][v]])[0])
    return res
