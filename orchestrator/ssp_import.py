"""Read an SSP 1.0 package (``.ssp`` zip) into a scenario, as libcosim and OMSimulator run it.

Supported (SSP 1.0, the parts libcosim reads): one ``ssd:System`` of FMU components
(``source`` = a path inside the archive); ``ssd:Connections`` between component connectors
(an optional ``ssc:LinearTransformation`` with factor 1 and offset 0 only); parameter bindings on
components and on the system, inline (``ssd:ParameterValues``) or in ``.ssv`` files, with
``prefix`` and an optional parameter mapping (``ssd:ParameterMapping``, inline or ``.ssm``:
renames and ``ssc:LinearTransformation`` of Real values); ``ssd:DefaultExperiment``
start/stop time; the OSP annotations ``osp:FixedStepAlgorithm baseStepSize`` and per component
``osp:StepSizeHint``.  The algorithm is ``jacobi`` (libcosim's fixed-step master).  Inputs left
unconnected keep their modelDescription start value (as libcosim and OMSimulator do).
Anything else that changes the meaning (nested systems, system connectors, a non-trivial
connection transformation, an SSP 2.0 namespace) is refused with the file and element named.

The FMUs are extracted once per package content into a cache folder (``ssp_cache_dir``).
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any
from xml.etree import ElementTree as ET

from mr_cosim.orchestrator.errors import Issue, ScenarioError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


def ssp_cache_dir() -> Path:
    """Where packages are extracted (override with ``COSIM_SSP_CACHE``)."""
    return Path(os.environ.get("COSIM_SSP_CACHE") or Path(tempfile.gettempdir()) / "cosim_ssp")


class _Package:
    def __init__(self, path: Path):
        self.path = path
        self.issues: list[Issue] = []
        try:
            self.zip = zipfile.ZipFile(path)
        except (OSError, zipfile.BadZipFile) as err:
            raise ScenarioError(
                path,
                [Issue("$", f"cannot open the SSP package: {err}; expected a zip archive with SystemStructure.ssd")],
            ) from None
        self.names = set(self.zip.namelist())

    def error(self, where: str, message: str) -> None:
        self.issues.append(Issue(where, message))

    def xml(self, name: str) -> ET.Element:
        if name not in self.names:
            raise ScenarioError(self.path, [Issue(name, "not found in the package")])
        try:
            return ET.fromstring(self.zip.read(name))
        except ET.ParseError as err:
            raise ScenarioError(self.path, [Issue(name, f"invalid XML: {err}")]) from None


def _number(text: str | None, where: str, pkg: _Package) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        pkg.error(where, f"expected a number, got {text!r}")
        return None
    if not math.isfinite(value):
        pkg.error(where, f"expected a finite number, got {text!r}")
        return None
    return value


def _osp(element: ET.Element, tag: str) -> ET.Element | None:
    for ann in element.iter(_q(SSC, "Annotation")):
        found = ann.find(f".//{_q(OSP, tag)}")
        if found is not None:
            return found
    return None


def _values(pset: ET.Element, where: str, pkg: _Package) -> dict[str, tuple[str, str]]:
    """ssv:ParameterSet -> {name: (type, raw value)}."""
    out: dict[str, tuple[str, str]] = {}
    for p in pset.iter(_q(SSV, "Parameter")):
        name = p.get("name")
        typed = next(((t, p.find(_q(SSV, t))) for t in _TYPES if p.find(_q(SSV, t)) is not None), None)
        if not name or typed is None:
            pkg.error(
                f"{where}/Parameter[{name}]",
                "expected a name and one of ssv:Real/Integer/Boolean/String/Enumeration with a value",
            )
            continue
        out[name] = (typed[0], typed[1].get("value"))
    return out


def _mapping(binding: ET.Element, where: str, pkg: _Package) -> dict[str, tuple[str, float, float]]:
    """ssd:ParameterMapping -> {source name: (target name, factor, offset)}."""
    pm = binding.find(_q(SSD, "ParameterMapping"))
    if pm is None:
        return {}
    src = pm.get("source")
    root = pkg.xml(_member(src, where, pkg)) if src else pm.find(_q(SSM, "ParameterMapping"))
    if root is None:
        return {}
    out = {}
    for entry in root.iter(_q(SSM, "MappingEntry")):
        s, t = entry.get("source"), entry.get("target")
        factor, offset = 1.0, 0.0
        lin = entry.find(_q(SSC, "LinearTransformation"))
        if lin is not None:
            factor = _number(lin.get("factor", "1"), f"{where}/MappingEntry[{s}]", pkg) or 0.0
            offset = _number(lin.get("offset", "0"), f"{where}/MappingEntry[{s}]", pkg) or 0.0
        others = [c.tag.split("}")[-1] for c in entry if c.tag != _q(SSC, "LinearTransformation")]
        if others:
            pkg.error(
                f"{where}/MappingEntry[{s}]",
                f"{others[0]} is not supported; expected a rename or an ssc:LinearTransformation",
            )
        if s and t:
            out[s] = (t, factor, offset)
    return out


def _member(source: str, where: str, pkg: _Package) -> str:
    """An archive member named by a ``source`` attribute (relative to the archive root)."""
    ref = source[len("file:") :] if source.startswith("file:") else source
    while ref.startswith("./"):
        ref = ref[2:]
    name = str(PurePosixPath(ref))
    if name not in pkg.names:
        pkg.error(where, f"source '{source}' is not in the package")
    return name


def _bindings(element: ET.Element, where: str, pkg: _Package) -> dict[str, tuple[str, str]]:
    """Every parameter value bound on ``element`` (prefix and mapping applied)."""
    out: dict[str, tuple[str, str]] = {}
    pbs = element.find(_q(SSD, "ParameterBindings"))
    if pbs is None:
        return out
    for k, b in enumerate(pbs.findall(_q(SSD, "ParameterBinding"))):
        here = f"{where}/ParameterBinding[{k}]"
        if b.get("source"):
            name = _member(b.get("source"), here, pkg)
            if name not in pkg.names:
                continue
            root = pkg.xml(name)
            pset = root if root.tag == _q(SSV, "ParameterSet") else root.find(f".//{_q(SSV, 'ParameterSet')}")
        else:
            pset = b.find(f"{_q(SSD, 'ParameterValues')}/{_q(SSV, 'ParameterSet')}")
        if pset is None:
            pkg.error(here, "expected an ssv:ParameterSet (inline or in the .ssv named by source)")
            continue
        values = _values(pset, here, pkg)
        mapping = _mapping(b, here, pkg)
        prefix = b.get("prefix", "")
        for name, (typ, raw) in values.items():
            if name in mapping:
                target, factor, offset = mapping[name]
                if (factor, offset) != (1.0, 0.0):
                    if typ != "Real":
                        pkg.error(here, f"a linear transformation of {typ} parameter '{name}' is not defined")
                        continue
                    raw = repr(float(raw) * factor + offset)
                name = target
            if prefix:
                if not name.startswith(prefix):
                    continue  # (a binding with a prefix applies only to the names that carry it)
                name = name[len(prefix) :]
            out[name] = (typ, raw)
    return out


def _typed(typ: str, raw: str | None, where: str, pkg: _Package) -> Any:
    if raw is None:
        pkg.error(where, "the parameter has no value")
        return None
    if typ == "Real":
        return _number(raw, where, pkg)
    if typ == "Integer":
        try:
            return int(raw)
        except ValueError:
            pkg.error(where, f"expected an integer, got {raw!r}")
            return None
    if typ == "Boolean":
        if raw not in ("true", "false", "1", "0"):
            pkg.error(where, f"expected true or false, got {raw!r}")
        return raw in ("true", "1")
    return raw  # String; Enumeration: an item name, resolved against the FMU below


def _extract(pkg: _Package) -> Path:
    digest = hashlib.sha256(pkg.path.read_bytes()).hexdigest()[:20]
    target = ssp_cache_dir() / digest
    done = target / ".complete"
    if not done.exists():
        staging = Path(tempfile.mkdtemp(prefix=f".{digest}-", dir=_mkdir(ssp_cache_dir())))
        for name in pkg.names:
            p = PurePosixPath(name)
            if p.is_absolute() or ".." in p.parts:
                raise ScenarioError(pkg.path, [Issue(name, "unsafe path in the package")])
        pkg.zip.extractall(staging)
        (staging / ".complete").write_text("")
        try:
            os.replace(staging, target)
        except OSError:  # another process extracted it meanwhile
            import shutil

            shutil.rmtree(staging, ignore_errors=True)
    return target


def _mkdir(p: Path) -> Path:
    p.mkdir(parents=True, exist_ok=True)
    return p


def scenario_dict_from_ssp(path: str | Path) -> dict[str, Any]:
    """The raw scenario (as a JSON scenario would hold it) of the SSP package at ``path``;
    component ``fmu`` paths point into the extracted package."""
    path = Path(path)
    pkg = _Package(path)
    root = pkg.xml("SystemStructure.ssd")
    system, elements = _system_of(root, path, pkg)
    base = _extract(pkg)
    components: dict[str, Any] = {}
    infos: dict[str, Any] = {}
    system_values = _bindings(system, "ssd:System", pkg)
    for el in elements.findall(_q(SSD, "Component")) if elements is not None else []:
        name = el.get("name") or ""
        comp = _component(el, name, base, pkg, system_values, infos)
        if comp is not None:
            components[name] = comp
    connections = _connections(system, pkg)
    _keep_start_values(components, infos, connections, pkg)
    data: dict[str, Any] = {
        "name": system.get("name") or root.get("name") or path.stem,
        "components": components,
        "connections": connections,
        "algorithm": {"name": "jacobi"},
    }
    if system.get("description"):
        data["description"] = system.get("description")
    _experiment(root, pkg, data)
    if pkg.issues:
        raise ScenarioError(path, pkg.issues)
    return data


def _system_of(root: Any, path: Path, pkg: _Package) -> tuple[Any, Any]:
    """The package's ``ssd:System`` and its ``ssd:Elements`` (FMU components only)."""
    if root.tag != _q(SSD, "SystemStructureDescription"):
        ns = root.tag.split("}")[0].lstrip("{") if "}" in root.tag else "(none)"
        raise ScenarioError(
            path,
            [
                Issue(
                    "SystemStructure.ssd",
                    f"root element {root.tag.split('}')[-1]} in "
                    f"namespace {ns}; expected ssd:SystemStructureDescription of SSP 1.0 ({SSD})",
                )
            ],
        )
    system = root.find(_q(SSD, "System"))
    if system is None:
        raise ScenarioError(path, [Issue("SystemStructure.ssd", "no ssd:System element")])
    elements = system.find(_q(SSD, "Elements"))
    if elements is not None and elements.find(_q(SSD, "System")) is not None:
        pkg.error("ssd:System/ssd:Elements", "nested systems are not supported; expected FMU components only")
    return system, elements


def _component(
    el: Any, name: str, base: Path, pkg: _Package, system_values: dict[str, Any], infos: dict[str, Any]
) -> dict[str, Any] | None:
    """One ``ssd:Component`` as a scenario component (its FMU, parameter values, OSP step hint);
    ``None`` (with the problem recorded) when it cannot be one."""
    from mr_cosim.orchestrator.model_info import load_fmu_info

    where = f"ssd:Component[{name}]"
    kind = el.get("type", "application/x-fmu-sharedlibrary")
    if kind != "application/x-fmu-sharedlibrary":
        pkg.error(where, f"type '{kind}' is not supported; expected application/x-fmu-sharedlibrary")
        return None
    source = el.get("source") or ""
    member = _member(source, where, pkg)
    if member not in pkg.names:
        return None
    fmu = base / member
    try:
        infos[name] = load_fmu_info(fmu)
    except Exception as err:  # noqa: BLE001 - reported with the element
        pkg.error(where, f"cannot read {source}: {err}")
        return None
    values = {k.split(".", 1)[1]: v for k, v in system_values.items() if k.startswith(f"{name}.")}
    values.update(_bindings(el, where, pkg))
    params: dict[str, Any] = {}
    for pname, (typ, raw) in values.items():
        value = _typed(typ, raw, f"{where}/{pname}", pkg)
        var = infos[name].variables.get(pname)
        if typ == "Enumeration" and var is not None and var.declaredType is not None:
            items = {it.name: int(it.value) for it in var.declaredType.items}
            if value not in items:
                pkg.error(
                    f"{where}/{pname}",
                    f"'{value}' is not an item of {var.declaredType.name}; expected one of {sorted(items)}",
                )
                continue
            value = items[value]
        if value is not None:
            params[pname] = value
    comp: dict[str, Any] = {"fmu": str(fmu), "parameters": params}
    hint = _osp(el, "StepSizeHint")
    if hint is not None:
        comp["step"] = _number(hint.get("value"), f"{where}/osp:StepSizeHint", pkg)
    return comp


def _connections(system: Any, pkg: _Package) -> list[dict[str, str]]:
    """The ``ssd:Connection`` elements between components (no system connectors, no transforms)."""
    connections = []
    cons = system.find(_q(SSD, "Connections"))
    for k, c in enumerate(cons.findall(_q(SSD, "Connection")) if cons is not None else []):
        where = f"ssd:Connection[{k}]"
        a, b = c.get("startElement"), c.get("endElement")
        if not a or not b:
            pkg.error(
                where, "a connection to a system connector is not supported; expected startElement and endElement"
            )
            continue
        lin = c.find(_q(SSC, "LinearTransformation"))
        if lin is not None and (float(lin.get("factor", "1")), float(lin.get("offset", "0"))) != (1.0, 0.0):
            pkg.error(where, "a linear transformation on a connection is not supported")
        connections.append({"from": f"{a}.{c.get('startConnector')}", "to": f"{b}.{c.get('endConnector')}"})
    return connections


def _keep_start_values(
    components: dict[str, Any], infos: dict[str, Any], connections: list[dict[str, str]], pkg: _Package
) -> None:
    """Inputs nobody drives keep their start value (as libcosim and OMSimulator run them)."""
    driven = {c["to"] for c in connections}
    for name, info in infos.items():
        for v in info.inputs:
            if (
                f"{name}.{v.name}" not in driven
                and v.name not in components[name]["parameters"]
                and v.start is not None
            ):
                components[name]["parameters"][v.name] = _typed(
                    "Integer" if v.type == "Enumeration" else v.type,
                    str(v.start).lower() if v.type == "Boolean" else str(v.start),
                    f"{name}.{v.name}",
                    pkg,
                )


def _experiment(root: Any, pkg: _Package, data: dict[str, Any]) -> None:
    """Start and stop time of the default experiment and the OSP base step, where given."""
    exp = root.find(_q(SSD, "DefaultExperiment"))
    if exp is None:
        return
    for key, attr in (("start_time", "startTime"), ("stop_time", "stopTime")):
        value = _number(exp.get(attr), f"ssd:DefaultExperiment/@{attr}", pkg)
        if value is not None:
            data[key] = value
    algo = _osp(exp, "FixedStepAlgorithm")
    if algo is not None:
        data["step"] = _number(algo.get("baseStepSize"), "osp:FixedStepAlgorithm/@baseStepSize", pkg)


def load_ssp_scenario(path: str | Path, overrides: list[str] | None = None):  # noqa: ANN201
    """:func:`mr_cosim.orchestrator.scenario.load_scenario` for an SSP package: (Scenario, raw dict)."""
    from mr_cosim.orchestrator.scenario import apply_overrides, scenario_from_dict

    data = apply_overrides(scenario_dict_from_ssp(path), overrides or [], path)
    missing = [
        Issue(f"$.{key}", f"the package has no {what}; give one with --set {key}=SECONDS")
        for key, what in (
            ("step", "base step (osp:FixedStepAlgorithm baseStepSize)"),
            ("stop_time", "stopTime in ssd:DefaultExperiment"),
        )
        if key not in data
    ]
    if missing:
        raise ScenarioError(path, missing)
    return scenario_from_dict(data, path), data
