"""Shared pieces of the controller FMUs: gain parameters, controller construction, stepping.

Step semantics of every controller FMU (sampled data, zero-order hold on the current, Eq. 6.8):
the command output at communication point ``t`` is computed from the inputs at ``t`` and the
controller state (direct feed-through: ``I_cmd`` depends on the inputs; reading it after setting
new inputs re-evaluates it without advancing time); ``doStep(t, h)`` computes that same command,
holds it over ``[t, t + h]`` (it is the output value after the step) and advances the internal
state (integrators, derivative filters, hard-current timer) exactly to ``t + h``.  A master that
sets the inputs at ``t`` and then reads the command (or steps the controller before the plant,
as the orchestrator does for a slower controller) applies the command over the same interval.
Commands are clipped to ``[I_min, I_max]`` (0 ... 1.1 A).
"""

from __future__ import annotations

from typing import Any

from mr_cosim.components.control.classical import AdaptiveGains
from mr_cosim.components.control.classical.adaptive_pid import COMPONENT_NAMES, V_NORM_MPS, X_NORM_M
from mr_cosim.components.control.classical.passive import HARD_CURRENT_A, HARD_LIMIT_S
from mr_cosim.components.control.classical.pid import DEFAULT_TF_S
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A
from mr_cosim.fmus.slave_base import SubsystemSlave
from mr_cosim.fmus.variables import FmuVariable, output, parameter

_GAIN_UNITS = {"P": "A/(m/s2)", "I": "A/(m/s2 s)", "D": "A s/(m/s2)"}


def bounds_parameters() -> tuple[FmuVariable, ...]:
    return (
        parameter("I_min", CURRENT_MIN_A, "A", "lowest commanded current (Section 3.5)"),
        parameter("I_max", CURRENT_MAX_A, "A", "highest commanded current (Section 3.5)"),
        parameter("I_hard", HARD_CURRENT_A, "A", "MRPassive - Hard current (Section 6.2.1)"),
        parameter(
            "hard_limit", HARD_LIMIT_S, "s", "longest continuous time at I_hard before the warning flag (RD-8041: 30 s)"
        ),
        parameter("T_f", DEFAULT_TF_S, "s", "derivative filter time constant of every PID loop"),
    )


def pid_parameters(prefix: str = "", what: str = "sprung-mass acceleration") -> tuple[FmuVariable, ...]:
    return (
        parameter(f"K_P{prefix}", 0.0, "1", f"proportional gain on the {what} [A/(m/s2)]"),
        parameter(f"K_I{prefix}", 0.0, "1", f"integral gain on the {what} [A/(m/s2 s)]"),
        parameter(f"K_D{prefix}", 0.0, "1", f"derivative gain on the filtered {what} [A s/(m/s2)]"),
    )


def adaptive_parameters(what: str = "adaptive PID") -> tuple[FmuVariable, ...]:
    out = [
        parameter(n, 0.0, "1", f"{what} gain component {n} >= 0 (Eqs. 6.4-6.6) [{_GAIN_UNITS[n[0]]}]")
        for n in COMPONENT_NAMES
    ]
    out += [
        parameter("x_norm", X_NORM_M, "m", "normalisation of |x_rel| in Eqs. 6.4-6.6"),
        parameter("v_norm", V_NORM_MPS, "m/s", "normalisation of |v_rel| in Eqs. 6.4-6.6"),
    ]
    return tuple(out)


def status_outputs() -> tuple[FmuVariable, ...]:
    return (
        output("time_at_hard", "s", "continuous time the command has been at or above I_hard"),
        output("hard_limit_exceeded", "1", "1 once time_at_hard passed hard_limit (Section 6.2.1 warning)"),
    )


def current_bounds(slave: SubsystemSlave) -> tuple[float, float]:
    return slave.current_bounds()


def adaptive_gains(slave: SubsystemSlave) -> AdaptiveGains:
    values = {n: slave.positive(n, allow_zero=True) for n in COMPONENT_NAMES}
    return AdaptiveGains(**values, x_norm_m=slave.positive("x_norm"), v_norm_mps=slave.positive("v_norm"))


def pid_gains(slave: SubsystemSlave, prefix: str = "") -> tuple[float, float, float]:
    return tuple(slave.finite(f"K_{k}{prefix}") for k in "PID")  # type: ignore[return-value]


class HardCurrentTimer:
    """Continuous time at or above ``I_hard`` per output and the 30 s flag (Section 6.2.1)."""

    def __init__(self, threshold_A: float, limit_s: float) -> None:
        self.threshold_A, self.limit_s = threshold_A, limit_s
        self.time_s = 0.0
        self.exceeded = 0.0

    def advance(self, max_current_A: float, dt: float) -> bool:
        """Advance over a step at ``max_current_A``; True when the flag was raised just now."""
        self.time_s = self.time_s + dt if max_current_A >= self.threshold_A else 0.0
        if self.time_s > self.limit_s and not self.exceeded:
            self.exceeded = 1.0
            return True
        return False

    def get_state(self) -> dict[str, float]:
        return {"time_s": self.time_s, "exceeded": self.exceeded}

    def set_state(self, state: dict[str, Any]) -> None:
        self.time_s, self.exceeded = float(state["time_s"]), float(state["exceeded"])
