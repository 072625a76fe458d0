"""Shared core of the linear vehicle-subsystem FMUs (SprungBody, Wheel, FullCarBody).

The subsystem is a :class:`mr_cosim.components.vehicle.discretise.StateSpace` advanced by
:class:`mr_cosim.components.vehicle.discretise.DiscreteLTI`: exact zero-order hold over whatever communication
step the master chooses (one matrix exponential per distinct step length, cached), so the
states are integrated exactly for piecewise-constant inputs (thesis Method 2, Eqs. 4.6-4.9 and
4.26-4.31).  The FMU's inputs/outputs map one-to-one onto the state space's named inputs and a
subset of its named outputs.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from mr_cosim.components.vehicle.discretise import DiscreteLTI, StateSpace
from mr_cosim.fmus.slave_base import SubsystemSlave


def feedthrough(system: StateSpace, outputs: tuple[str, ...]) -> dict[str, tuple[str, ...]]:
    """Inputs with direct feed-through (non-zero ``D`` entries) for each named output."""
    deps = {}
    for name in outputs:
        row = system.D[system.output_index(name)]
        deps[name] = tuple(system.input_names[j] for j in np.flatnonzero(row != 0.0))
    return deps


class LtiSubsystemSlave(SubsystemSlave):
    """A linear subsystem FMU; subclasses define :meth:`build_system` and the name lists."""

    #: FMU input names in the order of ``StateSpace.input_names``.
    INPUTS: ClassVar[tuple[str, ...]] = ()
    #: FMU outputs (names of ``StateSpace.output_names``).
    OUTPUTS: ClassVar[tuple[str, ...]] = ()
    #: Parameters holding the initial state, in ``StateSpace.state_names`` order.
    INITIAL_STATE_PARAMETERS: ClassVar[tuple[str, ...]] = ()

    def build_system(self) -> StateSpace:
        """Validate the parameters and return the continuous subsystem."""
        raise NotImplementedError

    def initialise(self) -> None:
        system = self.build_system()
        x0 = np.array([self.finite(n) for n in self.INITIAL_STATE_PARAMETERS])
        self.lti = DiscreteLTI(system, x0)
        self._out_idx = np.array([system.output_index(n) for n in self.OUTPUTS])
        self._write_outputs(self.lti.output(self._inputs()))

    def _inputs(self) -> np.ndarray:
        return np.array([float(self.values[n]) for n in self.INPUTS])

    def _write_outputs(self, y: np.ndarray) -> None:
        values = self.values
        for name, value in zip(self.OUTPUTS, y[self._out_idx].tolist()):  # Python floats
            values[name] = value

    def step(self, t: float, dt: float) -> None:
        self._write_outputs(self.lti.step(self._inputs(), dt))

    def refresh_outputs(self) -> None:
        self._write_outputs(self.lti.output(self._inputs()))

    def get_internal_state(self) -> Any:
        return {"x": self.lti.state}

    def set_internal_state(self, state: Any) -> None:
        self.lti.state = np.asarray(state["x"], dtype=float)
