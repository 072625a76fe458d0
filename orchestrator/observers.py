"""Observers of the stepping loop: what runs after (and before) each macro step.

The stepping loop (the Python loop of :func:`mr_cosim.orchestrator.master.simulate` and the compiled loop
of :mod:`mr_cosim.orchestrator.native_loop` alike) calls, for recorded step ``m`` (``m = 0`` at
``start_time``, then every macro step after it; settle steps are not observed):

* every :class:`Observer` with ``m == 0`` or ``m % observer.every == 0``:
  ``observe(m, t)``, after the master's finiteness check of the signal vector;
* every :class:`StepHook` before each macro step ``n`` (settle included): ``before_step(n, t)``,
  e.g. values of master-level signal inputs written into the signal vector or set on an FMU.

An observer that can say what it reads as data returns a :class:`RecordProgram` from
:meth:`Observer.record_program`; the compiled loop then runs it without calling Python (the
:class:`~mr_cosim.orchestrator.recorder.Recorder` does this).  Any other observer or hook is called back
from the compiled loop through a C function pointer, so a new observer never needs C code; an
exception it raises ends the run as in the Python loop.  Observers that read types the program
cannot hold (e.g. String outputs) keep them on the Python side: return a program for the numeric
part, or ``None`` and record in :meth:`Observer.observe`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RecordProgram:
    """One row per observed step, as data the compiled loop executes.

    Row ``rows[0]`` (while ``rows[0] < len(time)``): ``time[row] = t0 + m * h``;
    ``data[row, copy_cols] = y[copy_slots]``; the inputs of ``refresh`` instances set again
    where they changed (``FmuInstance.set_inputs_if_changed``); then per ``reads`` entry
    ``(instance, kind, port, cols)`` one batched fmi2Get<kind> of ``port`` into ``data[row, cols]``;
    ``rows[0] += 1``.
    """

    time: np.ndarray
    data: np.ndarray
    rows: np.ndarray  # int64, one element: rows written so far
    t0: float
    h: float
    copy_cols: np.ndarray
    copy_slots: np.ndarray
    refresh: list = field(default_factory=list)  # FmuInstance
    reads: list = field(default_factory=list)  # (FmuInstance, kind, port, columns)


class Observer:
    """Base class of an observer (see the module docstring)."""

    #: observe every this many recorded steps
    every: int = 1

    def observe(self, m: int, t: float) -> None:
        raise NotImplementedError

    def record_program(self) -> RecordProgram | None:
        """The observer as data for the compiled loop, or None (called back instead)."""
        return None


class StepHook:
    """Called before each macro step (see the module docstring)."""

    def before_step(self, n: int, t: float) -> None:
        raise NotImplementedError
