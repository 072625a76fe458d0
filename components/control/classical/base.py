"""Common interface of the semi-active controllers (thesis Chapters 6-7).

Every controller is a sampled-data law with explicit state:

* ``MEASUREMENTS``: the names (SI units, see each class) it reads from a mapping;
* ``output(measurements)``: the command [A] at the present state, without advancing it;
* ``step(measurements, dt)``: the command computed from the measurements at the sampling
  instant (held over ``[t, t + dt]``, zero-order hold, Eq. 6.8) -- the same value ``output``
  gives -- after which the internal state (integrators, filters, timers) is advanced exactly
  to ``t + dt`` with the measurements held.  Any ``dt > 0`` works;
* ``get_state()`` / ``set_state(d)``: every internal state as a plain ``{name: float}`` dict
  (FMU serialisation); a round trip continues bit-identically.

Commands are clipped to ``[i_min_A, i_max_A]`` (0 ... 1.1 A, Section 3.5).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A


def check_current_bounds(i_min_A: float, i_max_A: float) -> tuple[float, float]:
    """Validated ``(i_min_A, i_max_A)`` with ``0 <= i_min_A < i_max_A``."""
    if not (math.isfinite(i_min_A) and math.isfinite(i_max_A) and 0.0 <= i_min_A < i_max_A):
        raise ValueError(
            f"i_min_A/i_max_A: expected finite bounds 0 <= i_min_A < i_max_A [A], got {i_min_A!r}, {i_max_A!r}"
        )
    return float(i_min_A), float(i_max_A)


def check_dt(dt: float) -> float:
    """A finite step ``dt > 0`` [s]."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt: expected a finite controller step > 0 s, got {dt!r}")
    return float(dt)


def nonneg(name: str, value: float) -> float:
    """A finite parameter >= 0."""
    value = float(value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"{name}: expected a finite value >= 0, got {value!r}")
    return value


def positive(name: str, value: float) -> float:
    """A finite parameter > 0."""
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name}: expected a finite value > 0, got {value!r}")
    return value


def finite(name: str, value: float) -> float:
    """A finite parameter."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite value, got {value!r}")
    return value


class Controller:
    """Base class: measurement checking, clipping and the state-dict contract."""

    #: Measurement names the controller reads (subclasses override).
    MEASUREMENTS: ClassVar[tuple[str, ...]] = ()
    #: Internal state names (stored as attributes ``_<name>``, floats).
    STATE_KEYS: ClassVar[tuple[str, ...]] = ()

    def __init__(self, i_min_A: float = CURRENT_MIN_A, i_max_A: float = CURRENT_MAX_A) -> None:
        self.i_min_A, self.i_max_A = check_current_bounds(i_min_A, i_max_A)

    def measurements(self, values: Mapping[str, float]) -> dict[str, float]:
        """The needed measurements as floats; ``ValueError`` naming a missing/non-finite one."""
        out = {}
        for name in self.MEASUREMENTS:
            if name not in values:
                raise ValueError(
                    f"measurements: {type(self).__name__} needs {name!r} (expected keys {list(self.MEASUREMENTS)})"
                )
            value = float(values[name])
            if not math.isfinite(value):
                raise ValueError(f"measurements[{name!r}]: expected a finite value, got {value!r}")
            out[name] = value
        return out

    def clip(self, current_A: float) -> float:
        """``current_A`` clipped to ``[i_min_A, i_max_A]``."""
        return min(max(float(current_A), self.i_min_A), self.i_max_A)

    def get_state(self) -> dict[str, float]:
        """Every internal state as ``{name: float}`` (see ``STATE_KEYS``)."""
        return {key: float(getattr(self, f"_{key}")) for key in self.STATE_KEYS}

    def set_state(self, state: Mapping[str, float]) -> None:
        """Restore :meth:`get_state` output; ``ValueError`` naming missing or non-finite keys."""
        missing = [k for k in self.STATE_KEYS if k not in state]
        if missing:
            raise ValueError(
                f"state: missing keys {missing} for {type(self).__name__} (expected {list(self.STATE_KEYS)})"
            )
        for key in self.STATE_KEYS:
            value = float(state[key])
            if math.isnan(value):
                raise ValueError(f"state[{key!r}]: expected a number, got NaN")
            setattr(self, f"_{key}", value)
