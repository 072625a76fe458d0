"""MRPassive: constant-current damper operation (thesis Section 6.2).

* MRPassive - Soft (Section 6.2.2): 0 A, the Newtonian-like lowest damping; runs indefinitely.
* MRPassive - Hard (Section 6.2.1): 1 A.  The RD-8041 may run at this current for at most 30 s
  (Lord tech sheet): the controller counts the continuous time spent at or above
  ``hard_threshold_A`` and raises the ``limit_exceeded`` flag (and a
  :class:`HardCurrentLimitWarning`, once) when it passes ``hard_limit_s``.  The current itself is
  not changed: the flag is a report, the user decides.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import ClassVar

from mr_cosim.components.control.classical.base import Controller, check_dt, nonneg, positive
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A

SOFT_CURRENT_A = 0.0
HARD_CURRENT_A = 1.0
#: Longest continuous operation at the hard current (RD-8041 tech sheet, Section 6.2.1) [s].
HARD_LIMIT_S = 30.0


class HardCurrentLimitWarning(UserWarning):
    """MRPassive - Hard ran longer than the damper's 30 s limit at 1 A."""


class MRPassive(Controller):
    """Constant current ``current_A`` [A]; tracks time at high current (Section 6.2)."""

    MEASUREMENTS: ClassVar[tuple[str, ...]] = ()
    STATE_KEYS: ClassVar[tuple[str, ...]] = ("time_at_high_current_s", "limit_exceeded")

    def __init__(
        self,
        current_A: float = SOFT_CURRENT_A,
        *,
        hard_threshold_A: float = HARD_CURRENT_A,
        hard_limit_s: float = HARD_LIMIT_S,
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
        warn: bool = True,
    ) -> None:
        super().__init__(i_min_A, i_max_A)
        current_A = nonneg("current_A", current_A)
        if not (self.i_min_A <= current_A <= self.i_max_A):
            raise ValueError(f"current_A: expected a current in [{self.i_min_A}, {self.i_max_A}] A, got {current_A!r}")
        self.current_A = current_A
        self.hard_threshold_A = positive("hard_threshold_A", hard_threshold_A)
        self.hard_limit_s = positive("hard_limit_s", hard_limit_s)
        self.warn = bool(warn)
        self._time_at_high_current_s = 0.0
        self._limit_exceeded = 0.0

    @classmethod
    def soft(cls, **kwargs: float) -> MRPassive:
        """MRPassive - Soft, 0 A (Section 6.2.2)."""
        return cls(SOFT_CURRENT_A, **kwargs)

    @classmethod
    def hard(cls, **kwargs: float) -> MRPassive:
        """MRPassive - Hard, 1 A (Section 6.2.1)."""
        return cls(HARD_CURRENT_A, **kwargs)

    @property
    def limit_exceeded(self) -> bool:
        """True once the time at or above ``hard_threshold_A`` passed ``hard_limit_s``."""
        return self._limit_exceeded > 0.0

    @property
    def time_at_high_current_s(self) -> float:
        return self._time_at_high_current_s

    def output(self, measurements: Mapping[str, float] | None = None) -> float:
        return self.current_A

    def step(self, measurements: Mapping[str, float] | None, dt: float) -> float:
        dt = check_dt(dt)
        if self.current_A >= self.hard_threshold_A:
            self._time_at_high_current_s += dt
        else:
            self._time_at_high_current_s = 0.0
        if self._time_at_high_current_s > self.hard_limit_s and not self.limit_exceeded:
            self._limit_exceeded = 1.0
            if self.warn:
                warnings.warn(
                    f"MRPassive: {self.current_A} A held for more than {self.hard_limit_s} s "
                    "(RD-8041 limit at the hard current, Section 6.2.1)",
                    HardCurrentLimitWarning,
                    stacklevel=2,
                )
        return self.current_A
