"""Jacobi: every due component reads the start-of-step outputs, then all step, then all publish."""

from __future__ import annotations

from mr_cosim.orchestrator.algorithms.base import MasterAlgorithm
from mr_cosim.orchestrator.algorithms.plan import StepPlan


class Jacobi(MasterAlgorithm):
    name = "jacobi"

    def __init__(self, system, n_steps: int):  # noqa: ANN001
        super().__init__(system, n_steps)
        self._due = self.due(self.instances)
        self._due_with_inputs = [[i for i in due if i.inputs] for due in self._due]
        self.one_sweep_per_step()

    def step(self, n: int, t: float) -> None:
        phase = n % self.period
        due = self._due[phase]
        y = self.y
        for inst in self._due_with_inputs[phase]:
            inst.set_inputs(y)
        for inst in due:
            inst.do_step(t)
        for inst in due:
            inst.get_outputs(y)

    def plan(self) -> StepPlan:
        return StepPlan(jacobi=True, period=self.period, schedule=self.schedule(self._due))
