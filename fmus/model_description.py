"""Post-build fix-up of a pythonfmu ``modelDescription.xml``.

pythonfmu 0.7.0 writes no units, no ``UnitDefinitions``, and a ``ModelStructure`` with
``Outputs`` but without dependencies and without ``InitialUnknowns`` (pythonfmu issues
#131/#193; fmpy's validator then reports "ModelStructure/InitialUnknowns does not contain the
expected set of variables").  :func:`fix_model_description` rewrites it from the FMU's
declared interface (:class:`mr_cosim.fmus.variables.FmuVariable`):

* ``unit`` on every Real and a matching ``UnitDefinitions`` block (FMI 2.0 §2.2.2);
* ``ModelStructure/Outputs`` with ``dependencies`` = the inputs with direct feed-through
  (``depends_on``), ``dependenciesKind`` = "dependent";
* ``ModelStructure/InitialUnknowns``: every output with ``initial`` calculated/approx and
  every calculatedParameter, depending on the inputs it feeds through plus all
  parameters (the outputs are computed from parameters in ``exitInitializationMode``).
"""

from __future__ import annotations

from collections.abc import Iterable
from xml.dom.minidom import parseString
from xml.etree import ElementTree as ET

from mr_cosim.fmus.variables import UNIT_DEFINITIONS, FmuVariable

# FMI 2.0 order of the children of fmiModelDescription.
_ORDER = (
    "ModelExchange",
    "CoSimulation",
    "UnitDefinitions",
    "TypeDefinitions",
    "LogCategories",
    "DefaultExperiment",
    "VendorAnnotations",
    "ModelVariables",
    "ModelStructure",
)
_BASE_UNIT_KEYS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")


def _index_by_name(root: ET.Element) -> dict[str, int]:
    variables = root.find("ModelVariables")
    if variables is None:
        raise ValueError("modelDescription.xml has no ModelVariables")
    return {sv.get("name"): i + 1 for i, sv in enumerate(variables.findall("ScalarVariable"))}


def _dependencies(var: FmuVariable, index: dict[str, int], extra: Iterable[str] = ()) -> str:
    names = list(dict.fromkeys([*var.depends_on, *extra]))
    for name in names:
        if name not in index:
            raise ValueError(f"output {var.name!r} depends on undeclared variable {name!r}")
    return " ".join(str(i) for i in sorted(index[n] for n in names))


def fix_model_description(xml_bytes: bytes, variables: Iterable[FmuVariable]) -> bytes:
    """Return ``xml_bytes`` with units, UnitDefinitions and a complete ModelStructure."""
    declared = {v.name: v for v in variables}
    root = ET.fromstring(xml_bytes)
    index = _index_by_name(root)
    missing = set(declared) ^ set(index)
    if missing:
        raise ValueError(f"declared and built variables differ: {sorted(missing)}")

    used_units: set[str] = set()
    for sv in root.find("ModelVariables").findall("ScalarVariable"):
        var = declared[sv.get("name")]
        real = sv.find("Real")
        if real is not None:
            real.set("unit", var.unit)
            used_units.add(var.unit)

    for tag in ("UnitDefinitions", "ModelStructure"):
        for old in root.findall(tag):
            root.remove(old)

    units = ET.Element("UnitDefinitions")
    for name in sorted(used_units):
        unit = ET.SubElement(units, "Unit", name=name)
        exponents = UNIT_DEFINITIONS[name]
        attrs = {
            k: repr(float(v)) if k in ("factor", "offset") else str(int(v))
            for k, v in exponents.items()
            if k in _BASE_UNIT_KEYS
        }
        ET.SubElement(unit, "BaseUnit", attrs)

    parameters = [n for n, v in declared.items() if v.causality == "parameter"]
    structure = ET.Element("ModelStructure")
    outputs = [v for v in declared.values() if v.causality == "output"]
    if outputs:
        node = ET.SubElement(structure, "Outputs")
        for var in sorted(outputs, key=lambda v: index[v.name]):
            ET.SubElement(node, "Unknown", _unknown_attrs(index[var.name], _dependencies(var, index)))
    initial_unknowns = [
        v
        for v in declared.values()
        if (v.causality == "output" and v.resolved_initial in ("approx", "calculated"))
        or v.causality == "calculatedParameter"
    ]
    if initial_unknowns:
        node = ET.SubElement(structure, "InitialUnknowns")
        for var in sorted(initial_unknowns, key=lambda v: index[v.name]):
            deps = _dependencies(var, index, parameters)
            ET.SubElement(node, "Unknown", _unknown_attrs(index[var.name], deps))

    children = [c for c in list(root)]
    for child in children:
        root.remove(child)
    children += [units, structure]
    children.sort(key=lambda c: _ORDER.index(c.tag) if c.tag in _ORDER else len(_ORDER))
    for child in children:
        root.append(child)
    pretty = parseString(ET.tostring(root, encoding="utf-8")).toprettyxml(indent="  ", encoding="UTF-8")
    return b"\n".join(line for line in pretty.splitlines() if line.strip()) + b"\n"


def _unknown_attrs(index: int, dependencies: str) -> dict[str, str]:
    kinds = " ".join("dependent" for _ in dependencies.split())
    return {"index": str(index), "dependencies": dependencies, "dependenciesKind": kinds}
