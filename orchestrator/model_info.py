"""What the master needs to know about one FMU, read from its modelDescription.xml (fmpy)."""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # fmpy (and numpy under it) load when a model description is first read
    from fmpy.model_description import ModelDescription, ModelVariable

#: FMI 2.0 types the master can connect and record (Enumeration is carried as an Integer).
NUMERIC_TYPES = ("Real", "Integer", "Boolean", "Enumeration")


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass
class FmuInfo:
    """Variables, capabilities and direct-feedthrough structure of one FMU file."""

    path: Path
    md: ModelDescription
    sha256: str
    variables: dict[str, ModelVariable]
    #: output name -> names of inputs it depends on directly (FMI 2.0 ModelStructure).
    dependencies: dict[str, frozenset[str]] = field(default_factory=dict)
    validation_warnings: list[str] = field(default_factory=list)

    @property
    def guid(self) -> str:
        return self.md.guid

    @property
    def model_identifier(self) -> str:
        return self.md.coSimulation.modelIdentifier

    @property
    def can_get_set_state(self) -> bool:
        return bool(self.md.coSimulation.canGetAndSetFMUstate)

    def by_causality(self, causality: str) -> list[ModelVariable]:
        return [v for v in self.md.modelVariables if v.causality == causality]

    @property
    def inputs(self) -> list[ModelVariable]:
        return self.by_causality("input")

    @property
    def outputs(self) -> list[ModelVariable]:
        return self.by_causality("output")

    def has_feedthrough(self, output: str, input_name: str, override: bool | None = None) -> bool:
        """Does ``output`` depend directly (same instant) on ``input_name``?"""
        if override is not None:
            return override
        deps = self.dependencies.get(output)
        return True if deps is None else input_name in deps


def load_fmu_info(path: str | Path) -> FmuInfo:
    """Read an FMU's model description; a description fmpy rejects is read leniently with warnings."""
    path = Path(path)
    notes: list[str] = []
    from fmpy import read_model_description
    from fmpy.model_description import ValidationError

    try:
        md = read_model_description(str(path), validate=True)
    except ValidationError as err:
        notes = [str(p) for p in getattr(err, "problems", [str(err)])]
        warnings.warn(f"{path.name}: modelDescription.xml has problems: {'; '.join(notes)}", stacklevel=2)
        md = read_model_description(str(path), validate=False)
    if md.coSimulation is None:
        raise ValueError(f"{path}: the FMU does not support FMI 2.0 Co-Simulation")
    if not str(md.fmiVersion).startswith("2."):
        raise ValueError(f"{path}: fmiVersion {md.fmiVersion} is not supported (expected FMI 2.0)")
    variables = {v.name: v for v in md.modelVariables}
    deps: dict[str, frozenset[str]] = {}
    for unknown in md.outputs:
        if unknown.dependencies is not None:  # None = depends on all inputs (FMI 2.0 §2.2.8)
            deps[unknown.variable.name] = frozenset(d.name for d in unknown.dependencies if d.causality == "input")
    return FmuInfo(
        path=path, md=md, sha256=file_sha256(path), variables=variables, dependencies=deps, validation_warnings=notes
    )
