"""PID on the sprung-mass acceleration (thesis Section 6.3, Eq. 2.1).

Parallel form ``u = K_P e + K_I int e dt + K_D de/dt`` with the process variable the sprung-mass
acceleration ``Zdd_s`` [m/s^2] and set point 0 (Section 6.3), so ``e = 0 - Zdd_s``; the
manipulated variable is the damper current, saturated to 0 ... 1.1 A (Fig. 6.1).

Discrete realisation (sampled data, any step ``dt``; state advanced exactly for held inputs):

* integral: the state is the integral contribution ``I = int K_I e dt`` [A] (so a gain that changes
  over time, as in the adaptive PID, is bumpless);
* **anti-windup by clamping** (conditional integration): the integral is frozen over a step whose
  unsaturated command is above ``i_max`` while ``K_I e > 0``, or below ``i_min`` while
  ``K_I e < 0``;
* **derivative on the filtered measurement** (no set-point kick): ``pv_f`` follows ``pv`` through a
  first-order low-pass of time constant ``T_f`` [s] (exact ZOH update
  ``pv_f <- pv + (pv_f - pv) exp(-dt / T_f)``) and ``D = -K_D (pv - pv_f) / T_f``, which is
  ``-K_D s/(T_f s + 1) pv``; at the first sample ``pv_f = pv`` (no start-up kick).

Units: ``K_P`` [A/(m/s^2)], ``K_I`` [A/(m/s^2 s)], ``K_D`` [A s/(m/s^2)].  The gains may have
either sign (the current is clipped); tuning bounds are the tuner's business.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

from mr_cosim.components.control.classical.base import Controller, check_dt, finite, positive
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A

#: Default derivative filter time constant [s] (twice the 10 ms controller step).
DEFAULT_TF_S = 0.02


@dataclass
class LoopOutput:
    """One evaluation of a PID loop."""

    error: float
    p: float
    i: float
    d: float
    unsaturated: float
    command: float


class PIDLoop:
    """One PID loop ``e = sp - pv`` with clamping anti-windup and filtered-measurement derivative.

    ``limits = (lo, hi)`` saturate the command (``None`` = unsaturated, e.g. a cascade set point).
    The state is ``integral`` (integral contribution, units of the command), ``pv_filtered`` and
    ``primed`` (0 before the first sample).
    """

    STATE_KEYS = ("integral", "pv_filtered", "primed")

    def __init__(self, tf_s: float = DEFAULT_TF_S, limits: tuple[float, float] | None = None) -> None:
        self.tf_s = positive("tf_s", tf_s)
        if limits is not None:
            lo, hi = float(limits[0]), float(limits[1])
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"limits: expected finite (lo, hi) with lo < hi, got {limits!r}")
            limits = (lo, hi)
        self.limits = limits
        self.integral = 0.0
        self.pv_filtered = 0.0
        self.primed = 0.0

    def evaluate(self, sp: float, pv: float, kp: float, kd: float) -> LoopOutput:
        """Command at the present state for set point ``sp`` and measurement ``pv`` (no advance)."""
        e = sp - pv
        pv_f = self.pv_filtered if self.primed else pv
        p = kp * e
        d = -kd * (pv - pv_f) / self.tf_s
        u = p + self.integral + d
        cmd = u if self.limits is None else min(max(u, self.limits[0]), self.limits[1])
        return LoopOutput(e, p, self.integral, d, u, cmd)

    def advance(self, out: LoopOutput, pv: float, ki: float, dt: float) -> None:
        """Advance the integral (clamped) and the filter over ``dt`` with ``pv`` held."""
        rate = ki * out.error
        frozen = self.limits is not None and (
            (out.unsaturated > self.limits[1] and rate > 0.0) or (out.unsaturated < self.limits[0] and rate < 0.0)
        )
        if not frozen:
            self.integral += rate * dt
        pv_f = self.pv_filtered if self.primed else pv
        self.pv_filtered = pv + (pv_f - pv) * math.exp(-dt / self.tf_s)
        self.primed = 1.0

    def get_state(self) -> dict[str, float]:
        return {"integral": float(self.integral), "pv_filtered": float(self.pv_filtered), "primed": float(self.primed)}

    def set_state(self, state: Mapping[str, float], prefix: str = "") -> None:
        for key in self.STATE_KEYS:
            if prefix + key not in state:
                raise ValueError(f"state: missing key {prefix + key!r}")
            value = float(state[prefix + key])
            if not math.isfinite(value):
                raise ValueError(f"state[{prefix + key!r}]: expected a finite value, got {value!r}")
            setattr(self, key, value)


class PID(Controller):
    """PID on ``measurement`` (default the sprung-mass acceleration ``Zdd_s``), set point 0 (Section 6.3)."""

    STATE_KEYS: ClassVar[tuple[str, ...]] = PIDLoop.STATE_KEYS

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        *,
        tf_s: float = DEFAULT_TF_S,
        setpoint: float = 0.0,
        measurement: str = "Zdd_s",
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
    ) -> None:
        super().__init__(i_min_A, i_max_A)
        self.kp, self.ki, self.kd = finite("kp", kp), finite("ki", ki), finite("kd", kd)
        self.setpoint = finite("setpoint", setpoint)
        self.measurement = str(measurement)
        self.MEASUREMENTS = (self.measurement,)
        self.loop = PIDLoop(tf_s, (self.i_min_A, self.i_max_A))

    def evaluate(self, measurements: Mapping[str, float]) -> LoopOutput:
        pv = self.measurements(measurements)[self.measurement]
        return self.loop.evaluate(self.setpoint, pv, self.kp, self.kd)

    def output(self, measurements: Mapping[str, float]) -> float:
        return self.evaluate(measurements).command

    def step(self, measurements: Mapping[str, float], dt: float) -> float:
        dt = check_dt(dt)
        pv = self.measurements(measurements)[self.measurement]
        out = self.loop.evaluate(self.setpoint, pv, self.kp, self.kd)
        self.loop.advance(out, pv, self.ki, dt)
        return out.command

    def get_state(self) -> dict[str, float]:
        return self.loop.get_state()

    def set_state(self, state: Mapping[str, float]) -> None:
        self.loop.set_state(state)
