"""Write a run's results: CSV, Parquet, metadata JSON, iterations, KPIs JSON and plots."""

from __future__ import annotations

import json
import platform
import shutil
import sys
import tempfile
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mr_cosim.orchestrator.master import RunResult
from mr_cosim.orchestrator.model_info import FmuInfo
from mr_cosim.orchestrator.output_dir import atomic_path, replace_directory, write_text_atomic
from mr_cosim.orchestrator.scenario import PlotSpec, Scenario

_PACKAGES = ("mr-cosim", "numpy", "scipy", "pandas", "pyarrow", "fmpy", "pythonfmu", "pydantic", "matplotlib")


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def run_metadata(
    result: RunResult,
    scenario: Scenario,
    raw: dict[str, Any],
    infos: dict[str, FmuInfo],
    scenario_file: str | None = None,
) -> dict[str, Any]:
    return {
        "complete": result.complete,
        "error": result.error,
        "failure": result.failure,
        "exit_code": result.exit_code,
        "scenario_file": scenario_file,
        "scenario": raw,
        "resolved": scenario.model_dump(mode="json", by_alias=True),
        "fmus": {
            name: {
                "path": str(i.path),
                "guid": i.guid,
                "sha256": i.sha256,
                "model_name": i.md.modelName,
                "generation_tool": i.md.generationTool,
                "step_s": scenario.ratio(name) * scenario.step,
                "parameters": scenario.components[name].parameters,
            }
            for name, i in infos.items()
        },
        "versions": package_versions(),
        "platform": platform.platform(),
        "command": sys.argv,
        "algorithm": result.algorithm,
        "statistics": result.statistics,
        "initialisation": result.initialisation,
        "wall_time_s": result.wall_time_s,
        "simulated_time_s": result.simulated_time_s,
        "real_time_factor": result.real_time_factor,
        "samples": int(len(result.frame)),
        "signal_inputs": result.signal_inputs,
        "warnings": result.warnings,
        "terminated_by": result.statistics.get("terminated_by"),
        "divergence": result.statistics.get("divergence"),
    }


def write_results(
    out_dir: str | Path,
    result: RunResult,
    scenario: Scenario,
    raw: dict[str, Any],
    infos: dict[str, FmuInfo],
    kpis: dict[str, Any] | None = None,
    scenario_file: str | None = None,
    plots: bool = True,
) -> dict[str, Path]:
    """Write every output file into ``out_dir``; returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "csv": out / "results.csv",
        "parquet": out / "results.parquet",
        "metadata": out / "metadata.json",
        "iterations": out / "iterations.csv",
    }
    frame = result.frame
    # every file goes to a temporary name first and is renamed into place; metadata.json last
    with atomic_path(paths["csv"]) as tmp:
        frame.to_csv(tmp, index=False)  # shortest round-trip repr of every float64
    with atomic_path(paths["parquet"]) as tmp:
        frame.to_parquet(tmp, index=False)
    n = len(result.iterations)
    with atomic_path(paths["iterations"]) as tmp:
        pd.DataFrame(
            {"time": scenario.start_time + np.arange(n) * scenario.step, "iterations": result.iterations}
        ).to_csv(tmp, index=False)
    meta = run_metadata(result, scenario, raw, infos, scenario_file)
    if kpis is not None:
        paths["kpis"] = out / "kpis.json"
        write_text_atomic(paths["kpis"], json.dumps({"complete": result.complete, "kpis": kpis}, indent=2) + "\n")
        meta["kpis"] = kpis
    numeric = [c for c in frame.columns if c != "time" and frame[c].dtype != object]
    if plots and len(frame) > 1 and numeric:
        from mr_cosim.orchestrator.plots import write_plots  # (matplotlib: only when plotting)

        specs = (
            scenario.plots
            if scenario.plots is not None
            else [PlotSpec(signals=numeric[:8], title=scenario.name, fft=True)]
        )
        staging = Path(tempfile.mkdtemp(prefix=".plots.tmp-", dir=out))
        try:
            meta["plots"] = [str(p.name) for p in write_plots(frame, specs, staging)]
            replace_directory(staging, out / "plots")
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    write_text_atomic(paths["metadata"], json.dumps(meta, indent=2, default=_json_default) + "\n")
    return paths


def _json_default(obj: Any) -> Any:
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return str(obj)
