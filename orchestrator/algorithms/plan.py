"""What a macro step does, as data: the interface between the algorithms and the compiled loop.

An algorithm describes its macro step with :class:`StepPlan` (:meth:`MasterAlgorithm.plan`);
its own ``step`` method is the readable Python reference of the same sequence, and the compiled
loop (:mod:`mr_cosim.orchestrator.native_loop`) executes the plan.  The three step shapes:

* ``jacobi``: every due instance sets its inputs from the start-of-step signal vector, then
  all step, then all publish their outputs;
* otherwise, unit by unit in ``schedule`` order: set inputs, fmi2DoStep, get outputs
  (Gauss–Seidel), where the entry ``GROUP`` stands for one step of the iterative group
  (:class:`GroupPlan`: save the members' states, guess the interface, sweep the members, and
  hand back to Python when the first sweep does not converge).

Instances are referred to by their index in ``system.instances``; signals by their slot in the
signal vector ``y``.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the schedule entry of the iterative group
GROUP = -1


@dataclass(frozen=True)
class MemberPlan:
    """One group member's part of a sweep."""

    instance: int
    #: per input port (in the instance's port order): per value, the index into
    #: :attr:`GroupPlan.blend_slots` of its blended source, or -1 (plain ``y[slot]``)
    blend: tuple[tuple[int, ...], ...]
    #: set the end-of-step inputs again before reading the outputs (feedthrough outputs at t + h)
    refresh: bool


@dataclass(frozen=True)
class GroupPlan:
    """The iterative group's macro step (:class:`mr_cosim.orchestrator.algorithms.iterative.Iterative`)."""

    members: tuple[MemberPlan, ...]
    #: slots of the interface values (member outputs read before they are produced in a sweep)
    interface: tuple[int, ...]
    #: slots whose start-of-step value enters blended inputs: ``blend * y + (1 - blend) * y_start``
    blend_slots: tuple[int, ...]
    input_blend: float
    predictor: str  # "constant" | "linear" | "quadratic"
    atol: float
    rtol: float


@dataclass(frozen=True)
class StepPlan:
    """A macro step: at base step ``n`` the units ``schedule[n % period]`` are due, in order."""

    jacobi: bool
    period: int
    schedule: tuple[tuple[int, ...], ...]
    group: GroupPlan | None = None
