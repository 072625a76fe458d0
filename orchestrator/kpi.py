"""KPI post-processing hook: signal name + KPI kind -> number, computed on the recorded frame.

The orchestrator ships only generic statistics (:data:`GENERIC_KPIS`); domain KPIs (ride
comfort, energy …) are plugged in by the caller as extra registry entries.  A KPI function
takes ``(time_s: ndarray, values: ndarray, **options)`` and returns a float.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from mr_cosim.orchestrator.errors import Issue, ScenarioError
from mr_cosim.orchestrator.scenario import Scenario

if TYPE_CHECKING:
    import pandas as pd

KpiFunction = Callable[..., float]


def _rms(t: np.ndarray, x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


GENERIC_KPIS: dict[str, KpiFunction] = {
    "rms": _rms,
    "peak": lambda t, x: float(np.max(np.abs(x))),
    "mean": lambda t, x: float(np.mean(x)),
    "min": lambda t, x: float(np.min(x)),
    "max": lambda t, x: float(np.max(x)),
    "std": lambda t, x: float(np.std(x)),
    "final": lambda t, x: float(x[-1]),
}


def check_kpi_kinds(scenario: Scenario, registry: dict[str, KpiFunction], file: str | None = None) -> None:
    issues = [
        Issue(f"$.kpis[{i}].kind", f"unknown KPI kind '{k.kind}'; expected one of {sorted(registry)}")
        for i, k in enumerate(scenario.kpis)
        if k.kind not in registry
    ]
    if issues:
        raise ScenarioError(file, issues)


def compute_kpis(
    frame: pd.DataFrame, scenario: Scenario, registry: dict[str, KpiFunction] | None = None
) -> dict[str, float | str]:
    """Evaluate the scenario's KPIs on ``frame``; a failing KPI reports its error as a string."""
    registry = GENERIC_KPIS if registry is None else registry
    out: dict[str, float | str] = {}
    t = frame["time"].to_numpy()
    for spec in scenario.kpis:
        x = frame[spec.signal].to_numpy()
        if len(x) == 0:
            out[spec.name] = "no samples recorded"
            continue
        try:
            value = float(registry[spec.kind](t, x, **spec.options))
        except Exception as err:  # noqa: BLE001 - reported in kpis.json, the run itself is fine
            out[spec.name] = f"error: {type(err).__name__}: {err}"
            continue
        out[spec.name] = value if np.isfinite(value) else f"error: non-finite value {value}"
    return out
