"""Export a scenario as an SSP 1.0 package (``.ssp`` zip) that libcosim can run.

The archive holds ``SystemStructure.ssd`` and ``resources/<component FMU>.fmu``.  Per
component: connectors for every connected variable and parameter, a ParameterSet with the
scenario's start values, and the OSP annotation ``osp:StepSizeHint`` (its communication step).
The DefaultExperiment carries start/stop time and ``osp:FixedStepAlgorithm baseStepSize``.
libcosim's fixed-step algorithm is Jacobi-like (all due simulators step, then values are
transferred), so the export reproduces our ``jacobi`` scenario, not GS or iterative coupling.
One difference remains for multi-rate systems: libcosim makes a slower component's outputs
visible at the *end* of its macro step, our master right after the step is taken (held from the
sampling instant, the controller's ZOH of Eq. 6.8).
"""

from __future__ import annotations

import time
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from mr_cosim.orchestrator.model_info import FmuInfo
from mr_cosim.orchestrator.scenario import Scenario

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
_KIND = {
    "input": "input",
    "output": "output",
    "parameter": "parameter",
    "calculatedParameter": "calculatedParameter",
    "local": "output",
    "independent": "input",
}


def _el(parent: ET.Element | None, tag: str, **attrib: str) -> ET.Element:
    prefix, name = tag.split(":")
    qname = f"{prefix}:{name}"
    return ET.Element(qname, attrib) if parent is None else ET.SubElement(parent, qname, attrib)


def _fmt(value: object, fmi_type: str) -> str:
    if fmi_type == "Boolean":
        return "true" if value else "false"
    if fmi_type in ("Integer", "Enumeration"):
        return str(int(value))
    if fmi_type == "Real":
        return repr(float(value))
    return str(value)


def system_structure(scenario: Scenario, infos: dict[str, FmuInfo], sources: dict[str, str]) -> bytes:
    """The SystemStructure.ssd document (``sources``: component -> path inside the archive)."""
    root = _el(None, "ssd:SystemStructureDescription", version="1.0", name=scenario.name)
    for prefix, uri in NS.items():
        root.set(f"xmlns:{prefix}", uri)
    system = _el(root, "ssd:System", name=scenario.name)
    if scenario.description:
        system.set("description", scenario.description)
    elements = _el(system, "ssd:Elements")
    used: dict[str, set[str]] = {n: set() for n in scenario.components}
    for con in scenario.connections:
        used[con.source[0]].add(con.source[1])
        used[con.target[0]].add(con.target[1])
    for name, comp in scenario.components.items():
        info = infos[name]
        el = _el(elements, "ssd:Component", name=name, source=sources[name])
        el.set("type", "application/x-fmu-sharedlibrary")
        conns = _el(el, "ssd:Connectors")
        for var in sorted(used[name] | set(comp.parameters)):
            v = info.variables[var]
            c = _el(conns, "ssd:Connector", name=var, kind=_KIND.get(v.causality, "parameter"))
            _el(c, f"ssc:{'Integer' if v.type == 'Enumeration' else v.type}")
        if comp.parameters:
            binding = _el(_el(el, "ssd:ParameterBindings"), "ssd:ParameterBinding")
            pset = _el(
                _el(binding, "ssd:ParameterValues"), "ssv:ParameterSet", version="1.0", name=f"{name}_parameters"
            )
            params = _el(pset, "ssv:Parameters")
            for pname, value in comp.parameters.items():
                v = info.variables[pname]
                t = "Integer" if v.type == "Enumeration" else v.type
                _el(_el(params, "ssv:Parameter", name=pname), f"ssv:{t}", value=_fmt(value, v.type))
        ann = _el(_el(el, "ssd:Annotations"), "ssc:Annotation", type=OSP_ANNOTATION)
        _el(ann, "osp:StepSizeHint", value=repr(scenario.ratio(name) * scenario.step))
    connections = _el(system, "ssd:Connections")
    for con in scenario.connections:
        _el(
            connections,
            "ssd:Connection",
            startElement=con.source[0],
            startConnector=con.source[1],
            endElement=con.target[0],
            endConnector=con.target[1],
        )
    exp = _el(root, "ssd:DefaultExperiment", startTime=repr(scenario.start_time), stopTime=repr(scenario.stop_time))
    ann = _el(_el(exp, "ssd:Annotations"), "ssc:Annotation", type=OSP_ANNOTATION)
    _el(_el(ann, "osp:Algorithm"), "osp:FixedStepAlgorithm", baseStepSize=repr(scenario.step))
    raw = ET.tostring(root, encoding="utf-8")
    return minidom.parseString(raw).toprettyxml(indent="  ", encoding="UTF-8")


def export_ssp(scenario: Scenario, infos: dict[str, FmuInfo], out: str | Path) -> Path:
    """Write the ``.ssp`` archive; each distinct FMU file is stored once under resources/."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    by_path: dict[Path, str] = {}
    sources: dict[str, str] = {}
    for name, info in infos.items():
        if info.path not in by_path:
            stem = info.path.stem
            arc = f"resources/{stem}.fmu"
            k = 1
            while arc in by_path.values():
                arc = f"resources/{stem}_{k}.fmu"
                k += 1
            by_path[info.path] = arc
        sources[name] = by_path[info.path]
    ssd = system_structure(scenario, infos, sources)
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        entry = zipfile.ZipInfo("SystemStructure.ssd", date_time=time.localtime()[:6])
        entry.external_attr = 0o100644 << 16  # a regular file, rw-r--r-- (writestr's default is 0600)
        entry.compress_type = zipfile.ZIP_DEFLATED
        z.writestr(entry, ssd)
        for path, arc in by_path.items():
            z.write(path, arc)
    return out
