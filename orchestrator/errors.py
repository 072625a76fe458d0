"""Exceptions raised by the orchestrator, each naming where the problem is."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Issue:
    """One problem in a scenario: the JSON path (``$.components.m1.step``) and the message."""

    json_path: str
    message: str

    def format(self, file: str | Path | None) -> str:
        where = f"{file}: " if file else ""
        return f"{where}{self.json_path}: {self.message}"


class ScenarioError(Exception):
    """A scenario is malformed or inconsistent with its FMUs (CLI exit code 2).

    Raised before any FMU is instantiated; ``issues`` lists every problem found.
    """

    exit_code = 2

    def __init__(self, file: str | Path | None, issues: list[Issue]):
        self.file = str(file) if file is not None else None
        self.issues = list(issues)
        super().__init__("\n".join(i.format(self.file) for i in self.issues))


class SimulationError(Exception):
    """A run stopped early: an FMU returned discard/error/fatal or produced a non-finite output.

    ``component``, ``time_s`` and ``variable`` say where; the partial results stay valid.
    """

    exit_code = 1

    def __init__(self, component: str, time_s: float, message: str, variable: str | None = None):
        self.component = component
        self.time_s = float(time_s)
        self.variable = variable
        self.detail = message
        var = f", variable '{variable}'" if variable else ""
        super().__init__(f"component '{component}' at t = {self.time_s:.6g} s{var}: {message}")


class FmuTerminated(SimulationError):
    """An FMU ended the simulation: fmi2DoStep returned fmi2Discard and fmi2GetBooleanStatus
    (fmi2Terminated) is true (FMI 2.0 §4.2.3).  ``time_s`` is its fmi2LastSuccessfulTime.

    Not a failure: like FMPy, the master stops there and the run counts as complete."""

    exit_code = 0


class LoadError(SimulationError):
    """An FMU could not be loaded, instantiated or initialised (nothing was stepped)."""
