"""Initialise a scenario's FMUs without stepping (``cosim validate``): load every shared library,
instantiate with the scenario's values, enter and exit initialisation with the connected values
propagated as the master does, check the outputs are finite, then terminate and free.

Each FMU's own reason (its log message) is reported; an FMU that fails does not stop the others
from being tried.  Nothing is stepped and no file is written.
"""

from __future__ import annotations

import numpy as np

from mr_cosim.orchestrator.errors import Issue, SimulationError
from mr_cosim.orchestrator.model_info import FmuInfo
from mr_cosim.orchestrator.scenario import Scenario
from mr_cosim.orchestrator.system import build_system


def _issue(err: SimulationError, phase: str) -> Issue:
    var = f" (variable '{err.variable}')" if err.variable else ""
    return Issue(f"$.components.{err.component}", f"{phase} failed{var}: {err.detail}")


def probe_initialisation(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[Issue]:
    """Problems found while loading and initialising (empty: every FMU initialised)."""
    messages: dict[str, list[str]] = {}

    def sink(instance: str, status: str, category: str, message: str) -> None:
        if status in ("Warning", "Discard", "Error", "Fatal"):
            messages.setdefault(instance, []).append(message.strip())

    try:
        system = build_system(scenario, infos, log_sink=sink, logging_on=False, needed=set())
    except SimulationError as err:
        return [_issue(err, "loading")]
    issues: list[Issue] = []
    failed: set[str] = set()

    def each(phase: str, action) -> None:  # noqa: ANN001
        for inst in system.instances:
            if inst.name in failed:
                continue
            try:
                action(inst)
            except SimulationError as err:
                failed.add(inst.name)
                issues.append(_issue(err, phase))

    def start_values(inst) -> None:  # noqa: ANN001
        inst.time = scenario.start_time
        inst.call("setupExperiment", startTime=scenario.start_time, stopTime=scenario.stop_time)
        for name, value in scenario.components[inst.name].parameters.items():
            inst.set_start_value(name, value)

    def propagate() -> None:
        for _ in range(min(scenario.initialisation.max_iterations, 50)):
            before = system.y.copy()
            each("reading outputs during initialisation", lambda i: i.get_outputs(system.y))
            each("setting inputs during initialisation", lambda i: i.set_inputs(system.y))
            if np.array_equal(before, system.y, equal_nan=True):
                break

    try:
        each("setting start values", start_values)
        each("fmi2EnterInitializationMode", lambda i: i.call("enterInitializationMode"))
        propagate()
        each("fmi2ExitInitializationMode", lambda i: i.call("exitInitializationMode"))
        propagate()
        for name in system.nonfinite():
            comp, var = name.split(".", 1)
            if comp not in failed:
                issues.append(Issue(f"$.components.{comp}", f"output '{var}' is not finite after initialisation"))
    finally:
        system.close()
    for issue in issues:  # add warnings the FMU logged but did not put into its failure message
        comp = issue.json_path.rsplit(".", 1)[-1]
        extra = [m for m in messages.get(comp, []) if m and m not in issue.message]
        if extra:
            issues[issues.index(issue)] = Issue(issue.json_path, f"{issue.message}; FMU log: {'; '.join(extra[:3])}")
    return issues
