"""High-level entry points: validate a scenario file, run it and write its results."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mr_cosim.orchestrator.checks import Resolver, check_scenario, load_component_infos, start_value_inputs
from mr_cosim.orchestrator.errors import Issue, ScenarioError
from mr_cosim.orchestrator.graph import AlgebraicLoopError, coupling_edges, stepping_order
from mr_cosim.orchestrator.kpi import GENERIC_KPIS, KpiFunction, check_kpi_kinds, compute_kpis
from mr_cosim.orchestrator.model_info import FmuInfo
from mr_cosim.orchestrator.output_dir import OutputLock, claim_output_dir, temporary_name
from mr_cosim.orchestrator.scenario import GaussSeidelSpec, Scenario, load_scenario
from mr_cosim.orchestrator.signals import SignalInputs, load_signal_inputs, unit_notes

if TYPE_CHECKING:
    from mr_cosim.orchestrator.master import RunResult


@dataclass
class Prepared:
    """A scenario validated against its FMUs, ready to run."""

    file: str | None
    scenario: Scenario
    raw: dict[str, Any]
    infos: dict[str, FmuInfo]
    warnings: list[str]
    #: checked signal inputs (scenario ``inputs``), read from their files
    signals: SignalInputs = field(default_factory=lambda: SignalInputs([]))
    #: what validate reports besides warnings: signal inputs, inputs kept at their start values
    notes: list[str] = field(default_factory=list)


def prepare(
    path: str | Path,
    overrides: list[str] | None = None,
    resolver: Resolver | None = None,
    kpi_registry: dict[str, KpiFunction] | None = None,
) -> Prepared:
    """Schema, FMU and wiring checks; raises :class:`ScenarioError` (exit code 2) on any problem."""
    if str(path).lower().endswith(".ssp"):
        from mr_cosim.orchestrator.ssp_import import load_ssp_scenario

        scenario, raw = load_ssp_scenario(path, overrides)
    else:
        scenario, raw = load_scenario(path, overrides)
    infos = load_component_infos(scenario, path, resolver)
    warnings = check_scenario(scenario, infos, path)
    check_kpi_kinds(scenario, kpi_registry or GENERIC_KPIS, str(path))
    signals = load_signal_inputs(scenario, path, infos)
    notes = unit_notes(scenario, infos) + start_value_inputs(scenario, infos)
    if isinstance(scenario.algorithm, GaussSeidelSpec) and scenario.algorithm.order is None:
        try:
            stepping_order(
                list(scenario.components), coupling_edges(scenario, infos, scenario.algorithm.break_connections)
            )
        except AlgebraicLoopError as err:
            raise ScenarioError(path, [Issue("$.algorithm", str(err))]) from None
    return Prepared(str(path), scenario, raw, infos, warnings, signals, notes)


def run_prepared(
    prep: Prepared,
    out_dir: str | Path | None,
    kpi_registry: dict[str, KpiFunction] | None = None,
    progress: bool = True,
    plots: bool = True,
    lock: OutputLock | None = None,
) -> tuple[RunResult, dict[str, Path]]:
    """Simulate and (if ``out_dir``) write results, KPIs, plots and the FMU log there.

    The output directory is claimed (:func:`claim_output_dir`: writable, locked against a second
    run) before any FMU loads, unless the caller passes the ``lock`` it already holds."""
    from mr_cosim.orchestrator.master import simulate  # (pandas, threadpoolctl: only when running)
    from mr_cosim.orchestrator.results import write_results

    own = lock is None and out_dir is not None
    if own:
        lock = claim_output_dir(out_dir)
    try:
        log_file = log_tmp = None
        if out_dir is not None:
            log_file = Path(out_dir) / "fmu.log"
            log_tmp = temporary_name(log_file)
        result = simulate(prep.scenario, prep.infos, log_file=log_tmp, progress=progress, signal_inputs=prep.signals)
        result.warnings = list(prep.warnings) + result.warnings
        paths: dict[str, Path] = {}
        if out_dir is not None:
            if log_tmp.exists():
                os.replace(log_tmp, log_file)
            kpis = compute_kpis(result.frame, prep.scenario, kpi_registry) if prep.scenario.kpis else {}
            paths = write_results(out_dir, result, prep.scenario, prep.raw, prep.infos, kpis, prep.file, plots)
            paths["log"] = log_file
        return result, paths
    finally:
        if own and lock is not None:
            lock.release()
