"""The Python API: run, validate, build FMUs and sweep, one call each.

Every function takes the same inputs as the matching ``cosim`` command and raises
:class:`mr_cosim.orchestrator.errors.ScenarioError` (a one-line-per-problem report naming the file
and the JSON path) where the command would exit with code 2.  A run that stops early (an FMU
error, a non-finite output) does not raise: its :class:`SimulationResult` says
``complete=False`` and carries the error, as ``results/…/metadata.json`` does.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

Overrides = Mapping[str, Any] | Sequence[str] | None


@dataclass(frozen=True)
class SimulationResult:
    """What one run produced (the in-memory twin of a results folder)."""

    #: recorded signals, one row per communication point; column ``time`` [s] first
    frame: pd.DataFrame
    #: KPIs of the scenario's ``kpis`` section (name -> value), empty if it has none
    kpis: dict[str, Any]
    #: everything ``metadata.json`` holds: scenario, FMU hashes, versions, statistics, timing
    metadata: dict[str, Any]
    #: the run reached ``stop_time``
    complete: bool
    #: why the run stopped early (``None`` when complete)
    error: str | None
    #: the results folder, when one was written
    out_dir: Path | None = None
    #: files written, by kind (``csv``, ``parquet``, ``metadata``, ``kpis``, ``log``, …)
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second of the run."""
        return float(self.metadata["real_time_factor"])


@dataclass(frozen=True)
class Validation:
    """A scenario that passed every check, with what the checks noted."""

    scenario_file: Path
    n_components: int
    n_connections: int
    algorithm: str
    n_steps: int
    step_s: float
    warnings: list[str]


def _override_list(overrides: Overrides) -> list[str]:
    """``{"ctl.prediction": "on_road"}`` or ``["ctl.prediction=on_road"]`` -> ``--set`` strings."""
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        raise TypeError("overrides: expected a mapping or a list of 'key=value' strings, got one string")
    return [str(o) for o in overrides]


def _prepare(scenario: str | Path, overrides: Overrides):  # noqa: ANN202 - runner.Prepared
    from mr_cosim.commands.run import builtin_fmu, kpi_registry
    from mr_cosim.orchestrator.runner import prepare

    registry = kpi_registry()
    return prepare(Path(scenario), _override_list(overrides), builtin_fmu, registry), registry


def validate(scenario: str | Path, overrides: Overrides = None) -> Validation:
    """Check a scenario against the schema and its FMUs (``cosim validate``); raises
    :class:`~mr_cosim.orchestrator.errors.ScenarioError` listing every problem."""
    prep, _ = _prepare(scenario, overrides)
    sc = prep.scenario
    return Validation(
        Path(scenario),
        len(sc.components),
        len(sc.connections),
        sc.algorithm.name,
        sc.n_steps(),
        sc.step,
        list(prep.warnings),
    )


def run(
    scenario: str | Path,
    overrides: Overrides = None,
    *,
    out: str | Path | None = None,
    plots: bool = False,
    progress: bool = False,
) -> SimulationResult:
    """Run a scenario (``cosim run``) and return its signals, KPIs and metadata.

    ``overrides`` are ``--set`` values (``{"road.speed": 13.4}``); ``out`` writes the usual results
    folder as well (nothing is written without it).
    """
    from mr_cosim.orchestrator.kpi import compute_kpis
    from mr_cosim.orchestrator.results import run_metadata
    from mr_cosim.orchestrator.runner import run_prepared

    prep, registry = _prepare(scenario, overrides)
    result, files = run_prepared(prep, out, registry, progress=progress, plots=plots)
    kpis = compute_kpis(result.frame, prep.scenario, registry) if prep.scenario.kpis else {}
    meta = run_metadata(result, prep.scenario, prep.raw, prep.infos, prep.file)
    meta["kpis"] = kpis
    return SimulationResult(
        result.frame, kpis, meta, result.complete, result.error, Path(out) if out is not None else None, dict(files)
    )


def build_fmus(
    names: Iterable[str] | None = None, out: str | Path | None = None, *, force: bool = False
) -> dict[str, Path]:
    """Build the project's FMUs (``cosim build``; default: all) and return name -> ``.fmu`` path.
    Up-to-date builds are reused unless ``force``."""
    from mr_cosim.fmus.builder import build_all

    return {r.name: r.path for r in build_all(names, out, force=force)}


def sweep(
    sweep_file: str | Path, *, workers: int = 1, out: str | Path | None = None, progress: bool = False
) -> pd.DataFrame:
    """Run a parameter sweep (``cosim sweep``) and return its tidy table (one row per case);
    the case folders and the table files go to ``out`` (default ``results/sweeps/<stem>``).

    ``workers=1`` runs the cases one by one in this process; more workers run them on a local
    Dask cluster, which needs the ``sweep`` extra: ``pip install 'mr-cosim[sweep]'``.
    """
    from mr_cosim.commands.sweep import run_sweep

    table, _, _ = run_sweep(
        Path(sweep_file),
        workers=workers,
        serial=workers == 1,
        out=Path(out) if out is not None else None,
        progress=progress,
    )
    return table


__all__ = ["SimulationResult", "Validation", "build_fmus", "run", "sweep", "validate"]
