"""Jacobi: every due component reads the start-of-step outputs, then all step, then all publish."""
from __future__ import annotations

from orchestrator.algorithms.base import MasterAlgorithm


class Jacobi(MasterAlgorithm):
    name = "jacobi"

    def __init__(self, system, n_steps: int):  # noqa: ANN001
        super().__init__(system, n_steps)
        self._due = self.due(self.instances)

    def step(self, n: int, t: float) -> None:
        due = self._due[n % self.period]
        y = self.y
        for inst in due:
            inst.set_inputs(y)
        for inst in due:
            inst.do_step(t)
        for inst in due:
            inst.get_outputs(y)
        self.record_iterations(n, 1)
