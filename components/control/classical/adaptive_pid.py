"""Adaptive PID (thesis Section 6.4, Eqs. 6.4-6.6).

The gains follow the normalised magnitudes of the damper deflection and rate::

    K_P = P1 + P2 |x_rel|' + P3 |v_rel|'        (Eq. 6.4)
    K_I = I1 + I2 |x_rel|' + I3 |v_rel|'        (Eq. 6.5)
    K_D = D1 + D2 |x_rel|' + D3 |v_rel|'        (Eq. 6.6)

with ``x_rel = Z_s - Z_us`` [m] and ``v_rel = Zdot_s - Zdot_us`` [m/s].  The thesis does not print
its normalisation; we use the rule of its NMPC output normalisation (Section 6.6: twice the
absolute maximum of the MRPassive response): ``|x_rel|' = |x_rel| / x_norm`` and
``|v_rel|' = |v_rel| / v_norm`` with defaults ``x_norm = 0.037 m`` and ``v_norm = 1.6 m/s``
(twice the MRPassive-soft maxima 0.0183 m and 0.796 m/s on the 30 mph, 0.02 m step bump, modNVEP
damper, mr_cosim.components.vehicle.reference).  The magnitudes are not clipped at 1, so the gains keep growing
linearly beyond.  Every component must be >= 0 (Section 6.4.1: lower bounds of zero keep the
gains non-negative for any motion); with ``x_rel = v_rel = 0`` the gains are ``P1, I1, D1``, the
static PID.  The loop itself is :class:`mr_cosim.components.control.classical.pid.PIDLoop` (set point 0 on
``Zdd_s``, clamping anti-windup, derivative on the filtered measurement, current 0 ... 1.1 A).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

from mr_cosim.components.control.classical.base import Controller, check_dt, finite, nonneg, positive
from mr_cosim.components.control.classical.pid import DEFAULT_TF_S, LoopOutput, PIDLoop
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A

#: Default normalisation of |x_rel| [m] and |v_rel| [m/s] (see the module docstring).
X_NORM_M = 0.037
V_NORM_MPS = 1.6
COMPONENT_NAMES = ("P1", "P2", "P3", "I1", "I2", "I3", "D1", "D2", "D3")


@dataclass(frozen=True)
class AdaptiveGains:
    """Gain components of Eqs. 6.4-6.6 (all >= 0) and the normalisation [m], [m/s]."""

    P1: float = 0.0
    P2: float = 0.0
    P3: float = 0.0
    I1: float = 0.0
    I2: float = 0.0
    I3: float = 0.0
    D1: float = 0.0
    D2: float = 0.0
    D3: float = 0.0
    x_norm_m: float = X_NORM_M
    v_norm_mps: float = V_NORM_MPS

    def __post_init__(self) -> None:
        for name in COMPONENT_NAMES:
            nonneg(f"AdaptiveGains.{name}", getattr(self, name))
        positive("AdaptiveGains.x_norm_m", self.x_norm_m)
        positive("AdaptiveGains.v_norm_mps", self.v_norm_mps)

    def gains(self, x_rel: float, v_rel: float) -> tuple[float, float, float]:
        """``(K_P, K_I, K_D)`` at deflection ``x_rel`` [m] and rate ``v_rel`` [m/s] (Eqs. 6.4-6.6)."""
        xn = abs(finite("x_rel", x_rel)) / self.x_norm_m
        vn = abs(finite("v_rel", v_rel)) / self.v_norm_mps
        return (
            self.P1 + self.P2 * xn + self.P3 * vn,
            self.I1 + self.I2 * xn + self.I3 * vn,
            self.D1 + self.D2 * xn + self.D3 * vn,
        )

    @classmethod
    def from_sequence(cls, values: list[float] | tuple[float, ...], **norms: float) -> AdaptiveGains:
        """From ``[P1, P2, P3, I1, I2, I3, D1, D2, D3]``."""
        if len(values) != 9:
            raise ValueError(f"values: expected the 9 components {COMPONENT_NAMES}, got {len(values)}")
        return cls(**dict(zip(COMPONENT_NAMES, map(float, values))), **norms)


class AdaptivePID(Controller):
    """Adaptive PID on the sprung-mass acceleration, set point 0 (Section 6.4)."""

    MEASUREMENTS: ClassVar[tuple[str, ...]] = ("Zdd_s", "x_rel", "v_rel")
    STATE_KEYS: ClassVar[tuple[str, ...]] = PIDLoop.STATE_KEYS

    def __init__(
        self,
        gains: AdaptiveGains,
        *,
        tf_s: float = DEFAULT_TF_S,
        setpoint: float = 0.0,
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
    ) -> None:
        super().__init__(i_min_A, i_max_A)
        if not isinstance(gains, AdaptiveGains):
            raise ValueError(f"gains: expected AdaptiveGains, got {type(gains).__name__}")
        self.gains = gains
        self.setpoint = finite("setpoint", setpoint)
        self.loop = PIDLoop(tf_s, (self.i_min_A, self.i_max_A))
        self.last_gains: tuple[float, float, float] = (gains.P1, gains.I1, gains.D1)

    def evaluate(self, measurements: Mapping[str, float]) -> tuple[LoopOutput, tuple[float, float, float]]:
        m = self.measurements(measurements)
        k = self.gains.gains(m["x_rel"], m["v_rel"])
        return self.loop.evaluate(self.setpoint, m["Zdd_s"], k[0], k[2]), k

    def output(self, measurements: Mapping[str, float]) -> float:
        return self.evaluate(measurements)[0].command

    def step(self, measurements: Mapping[str, float], dt: float) -> float:
        dt = check_dt(dt)
        out, k = self.evaluate(measurements)
        self.loop.advance(out, float(measurements["Zdd_s"]), k[1], dt)
        self.last_gains = k
        return out.command

    def get_state(self) -> dict[str, float]:
        return self.loop.get_state()

    def set_state(self, state: Mapping[str, float]) -> None:
        self.loop.set_state(state)
