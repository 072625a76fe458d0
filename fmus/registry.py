"""The subsystem FMUs this project builds: name -> slave module, class and data files.

The FMU name is the pythonfmu class name and so the FMI ``modelIdentifier`` (the binary is
``binaries/linux64/<name>.so``).  ``data_globs`` are file patterns in ``mr_cosim/data/`` copied into
the FMU's ``resources/data/`` folder (damper tables, P-LUTs) so file parameters resolve
inside the FMU.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FmuSpec:
    """Where an FMU's slave class lives and which shipped data files it needs."""

    name: str
    module: str
    data_globs: tuple[str, ...] = ()

    @property
    def class_name(self) -> str:
        return self.name


FMU_SPECS: tuple[FmuSpec, ...] = (
    FmuSpec("MRDamper", "mr_cosim.fmus.mr_damper_fmu", ("damper_*.json",)),
    FmuSpec("SprungBody", "mr_cosim.fmus.sprung_body_fmu"),
    FmuSpec("Wheel", "mr_cosim.fmus.wheel_fmu"),
    FmuSpec("FullCarBody", "mr_cosim.fmus.full_car_body_fmu"),
    FmuSpec("RoadSource", "mr_cosim.fmus.road_source_fmu", ("road_profile_*.csv",)),
    FmuSpec("TyreSoil", "mr_cosim.fmus.tyre_soil_fmu", ("plut_*.npz", "plut_*.json")),
    FmuSpec("TractionController", "mr_cosim.fmus.traction_controller_fmu", ("plut_*.npz", "plut_*.json")),
    FmuSpec(
        "QuarterCarNMPCController", "mr_cosim.fmus.nmpc_quarter_car_fmu", ("damper_*.json", "plut_*.npz", "plut_*.json")
    ),
    FmuSpec("FullCarNMPCController", "mr_cosim.fmus.nmpc_full_car_fmu", ("damper_*.json",)),
    FmuSpec("QuarterCarController", "mr_cosim.fmus.controller_quarter_car_fmu", ("damper_*.json",)),
    FmuSpec("FullCarController", "mr_cosim.fmus.controller_full_car_fmu"),
)

FMUS: dict[str, FmuSpec] = {spec.name: spec for spec in FMU_SPECS}


def fmu_names() -> tuple[str, ...]:
    """Names of all FMUs whose slave module exists in this checkout."""
    import importlib.util

    return tuple(s.name for s in FMU_SPECS if importlib.util.find_spec(s.module) is not None)


def spec(name: str) -> FmuSpec:
    """The :class:`FmuSpec` called ``name`` (KeyError naming the known FMUs otherwise)."""
    try:
        return FMUS[name]
    except KeyError:
        raise KeyError(f"unknown FMU {name!r}; known FMUs: {sorted(FMUS)}") from None
