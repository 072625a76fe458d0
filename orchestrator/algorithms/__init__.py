"""Master algorithms: Jacobi, Gauss–Seidel and the iterative (re-stepping) scheme."""

from __future__ import annotations

from mr_cosim.orchestrator.algorithms.base import MasterAlgorithm, StepStatistics
from mr_cosim.orchestrator.algorithms.gauss_seidel import GaussSeidel
from mr_cosim.orchestrator.algorithms.iterative import Iterative
from mr_cosim.orchestrator.algorithms.jacobi import Jacobi
from mr_cosim.orchestrator.scenario import GaussSeidelSpec, IterativeSpec, JacobiSpec


def make_algorithm(system, n_steps: int) -> MasterAlgorithm:  # noqa: ANN001 - System (avoid cycle)
    """The scenario's algorithm bound to ``system``; statistics sized for ``n_steps`` macro steps."""
    spec = system.scenario.algorithm
    if isinstance(spec, JacobiSpec):
        return Jacobi(system, n_steps)
    if isinstance(spec, GaussSeidelSpec):
        return GaussSeidel(system, n_steps)
    if isinstance(spec, IterativeSpec):
        return Iterative(system, n_steps)
    raise TypeError(f"unknown algorithm spec {spec!r}")


__all__ = ["MasterAlgorithm", "StepStatistics", "Jacobi", "GaussSeidel", "Iterative", "make_algorithm"]
