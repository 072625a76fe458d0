"""Declarative FMI 2.0 variable definitions for the subsystem FMUs.

Each FMU class lists its interface as a tuple of :class:`FmuVariable` (name, causality,
variability, initial, unit, description, start).  :class:`mr_cosim.fmus.slave_base.SubsystemSlave`
registers them with pythonfmu, and :mod:`mr_cosim.fmus.model_description` uses the same list to add
units, ``UnitDefinitions`` and the ``ModelStructure`` (Outputs and InitialUnknowns with
dependencies) to ``modelDescription.xml`` after the build.

Structured names follow the FMI 2.0 "structured" convention: ``F_d``, ``preview[3]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

Causality = Literal["parameter", "calculatedParameter", "input", "output", "local"]
Variability = Literal["constant", "fixed", "tunable", "discrete", "continuous"]
Initial = Literal["exact", "approx", "calculated"]
VarType = Literal["Real", "Integer", "Boolean", "String"]
Value = float | int | bool | str

#: Units used by the FMUs, as FMI 2.0 SI base-unit exponents (kg, m, s, A) and factor.
UNIT_DEFINITIONS: dict[str, dict[str, float]] = {
    "1": {},
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "s": {"s": 1},
    "1/s": {"s": -1},
    "Hz": {"s": -1},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N/m": {"kg": 1, "s": -2},
    "N.s/m": {"kg": 1, "s": -1},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "A": {"A": 1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "J": {"kg": 1, "m": 2, "s": -2},
    "W": {"kg": 1, "m": 2, "s": -3},
    "rad": {"rad": 1},
    "rad/s": {"rad": 1, "s": -1},
    "rad/s2": {"rad": 1, "s": -2},
    "deg": {"rad": 1, "factor": 0.017453292519943295},
    "m3": {"m": 3},
    "Pa": {"kg": 1, "m": -1, "s": -2},
}


@dataclass(frozen=True)
class FmuVariable:
    """One FMI 2.0 scalar variable of a subsystem FMU.

    ``unit`` must be a key of :data:`UNIT_DEFINITIONS` for Real variables ("1" for
    dimensionless).  ``depends_on`` lists the *input* names an output depends on
    directly (feed-through within the same communication point); outputs that only
    depend on internal states leave it empty.  ``None`` start values are allowed only
    for ``initial="calculated"`` outputs and locals.
    """

    name: str
    causality: Causality
    description: str
    unit: str = "1"
    start: Value | None = None
    type: VarType = "Real"
    variability: Variability | None = None
    initial: Initial | None = None
    depends_on: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not self.description:
            raise ValueError(f"variable {self.name!r}: a description is required")
        if self.type == "Real" and self.unit not in UNIT_DEFINITIONS:
            raise ValueError(f"variable {self.name!r}: unit {self.unit!r} is not one of {sorted(UNIT_DEFINITIONS)}")
        if self.causality in ("parameter", "input") and self.start is None:
            raise ValueError(f"variable {self.name!r}: {self.causality}s need a start value")

    @property
    def resolved_variability(self) -> Variability:
        """Variability with the FMU defaults: parameters fixed, Real signals continuous."""
        if self.variability is not None:
            return self.variability
        if self.causality in ("parameter", "calculatedParameter"):
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    @property
    def resolved_initial(self) -> Initial | None:
        """Initial attribute with the FMU defaults (exact for parameters, calculated outputs)."""
        if self.initial is not None:
            return self.initial
        if self.causality == "parameter":
            return "exact"
        if self.causality in ("output", "calculatedParameter"):
            return "calculated"
        if self.causality == "local":
            return "calculated" if self.start is None else "exact"
        return None  # inputs carry a start value but no initial attribute


def parameter(
    name: str, start: Value, unit: str, description: str, *, type: VarType = "Real", variability: Variability = "fixed"
) -> FmuVariable:
    """A fixed (set before initialisation) parameter."""
    return FmuVariable(name, "parameter", description, unit=unit, start=start, type=type, variability=variability)


def input_(name: str, start: Value, unit: str, description: str, *, type: VarType = "Real") -> FmuVariable:
    """A continuous input (zero-order hold over a communication step)."""
    return FmuVariable(name, "input", description, unit=unit, start=start, type=type)


def output(
    name: str, unit: str, description: str, *, depends_on: tuple[str, ...] = (), type: VarType = "Real"
) -> FmuVariable:
    """A calculated output; ``depends_on`` = inputs with direct feed-through."""
    return FmuVariable(name, "output", description, unit=unit, type=type, depends_on=depends_on)


def array_names(base: str, n: int) -> list[str]:
    """Structured element names ``base[1]`` … ``base[n]`` (FMI indices start at 1)."""
    return [f"{base}[{i}]" for i in range(1, n + 1)]
