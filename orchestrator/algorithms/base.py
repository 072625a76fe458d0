"""Common machinery of the master algorithms: multi-rate schedule and statistics.

Multi-rate: component *i* steps every ``ratio_i`` base steps, from the base-step instant
``t_n`` over ``ratio_i * h``.  Between its steps its outputs stay in the signal vector
unchanged (zero-order hold) and its inputs are only read at its own step instants (sampling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import reduce

import numpy as np

from mr_cosim.orchestrator.algorithms.plan import GROUP, StepPlan
from mr_cosim.orchestrator.fmu_instance import FmuInstance


@dataclass
class StepStatistics:
    """Per-macro-step counters (preallocated)."""

    iterations: np.ndarray
    nonconverged_steps: int = 0
    max_residual: float = 0.0
    #: iterative steps restarted without the IQN-ILS pairs kept from earlier steps
    reuse_restarts: int = 0
    #: iterative steps the quasi-Newton iteration left unconverged and the bracketing solved
    bracketed_steps: int = 0
    first_nonconverged_times: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def summary(self, n_done: int) -> dict:
        it = self.iterations[:n_done]
        out = {
            "macro_steps": int(n_done),
            "iterations_total": int(it.sum()),
            "iterations_mean": float(it.mean()) if n_done else 0.0,
            "iterations_max": int(it.max()) if n_done else 0,
            "nonconverged_steps": int(self.nonconverged_steps),
            "max_final_residual_scaled": float(self.max_residual),
            "notes": list(self.notes),
        }
        if self.reuse_restarts:
            out["reuse_restarts"] = int(self.reuse_restarts)
        if self.bracketed_steps:
            out["bracketed_steps"] = int(self.bracketed_steps)
        if self.first_nonconverged_times:
            out["first_nonconverged_times_s"] = self.first_nonconverged_times[:10]
        return out


class MasterAlgorithm:
    """Base class: ``step(n, t)`` advances the system from base step ``n`` (time ``t``)."""

    name = "base"

    def __init__(self, system, n_steps: int):  # noqa: ANN001 - mr_cosim.orchestrator.system.System
        self.system = system
        self.y = system.y
        self.instances: list[FmuInstance] = system.instances
        ratios = [i.ratio for i in self.instances]
        self.period = reduce(math.lcm, ratios, 1)
        self.stats = StepStatistics(iterations=np.zeros(max(n_steps, 1), dtype=np.int32))
        self.stats_offset = 0

    def due(self, order: list) -> list[list]:
        """For each phase n % period: the entries of ``order`` due to step (entries have .ratio)."""
        return [[u for u in order if p % u.ratio == 0] for p in range(self.period)]

    def step(self, n: int, t: float) -> None:
        raise NotImplementedError

    def plan(self) -> StepPlan | None:
        """The macro step as data for the compiled loop (:mod:`mr_cosim.orchestrator.algorithms.plan`),
        or None if this algorithm has none (the Python loop runs it)."""
        return None

    def schedule(self, due: list[list]) -> tuple[tuple[int, ...], ...]:
        """``due`` (per phase, instances or the group) as instance indices (the group: GROUP)."""
        index = {id(inst): i for i, inst in enumerate(self.instances)}
        return tuple(tuple(index.get(id(u), GROUP) for u in units) for units in due)

    def one_sweep_per_step(self) -> None:
        """For algorithms that never iterate: every macro step counts 1 sweep (set once here,
        instead of per step)."""
        self.stats.iterations[:] = 1

    def record_iterations(self, n: int, k: int) -> None:
        j = n - self.stats_offset
        if 0 <= j < len(self.stats.iterations):
            self.stats.iterations[j] = k

    def describe(self) -> dict:
        return {"name": self.name}
