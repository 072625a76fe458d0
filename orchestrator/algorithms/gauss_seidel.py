"""Gauss–Seidel: components step in dependency order, each seeing its predecessors' new outputs.

The order comes from :func:`mr_cosim.orchestrator.graph.stepping_order` (ModelStructure dependencies,
rates, the scenario's ``break_connections``) unless the scenario gives ``order``.
"""

from __future__ import annotations

from mr_cosim.orchestrator.algorithms.base import MasterAlgorithm
from mr_cosim.orchestrator.algorithms.plan import StepPlan
from mr_cosim.orchestrator.graph import coupling_edges, stepping_order


class GaussSeidel(MasterAlgorithm):
    name = "gauss_seidel"

    def __init__(self, system, n_steps: int):  # noqa: ANN001
        super().__init__(system, n_steps)
        spec = system.scenario.algorithm
        names = [i.name for i in self.instances]
        if spec.order is not None:
            self.order = list(spec.order)
            self.dropped = []
        else:
            edges = coupling_edges(system.scenario, system.infos, spec.break_connections)
            self.order, self.dropped = stepping_order(names, edges, {i.name: i.ratio for i in self.instances})
        ordered = [system.by_name[n] for n in self.order]
        self._due = self.due(ordered)
        self.one_sweep_per_step()

    def step(self, n: int, t: float) -> None:
        y = self.y
        for inst in self._due[n % self.period]:
            if inst.inputs:
                inst.set_inputs(y)
            inst.do_step(t)
            inst.get_outputs(y)

    def plan(self) -> StepPlan:
        return StepPlan(jacobi=False, period=self.period, schedule=self.schedule(self._due))

    def describe(self) -> dict:
        return {
            "name": self.name,
            "order": self.order,
            "delayed_connections": sorted({e.connection.label() for e in self.dropped}),
        }
