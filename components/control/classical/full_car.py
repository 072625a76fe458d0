"""Full-car PID and adaptive cascade PID (thesis Section 7.2, Fig. 7.2).

Corner order FL, FR, RL, RR; body signs of :mod:`mr_cosim.components.vehicle.full_car`: heave ``Z_b`` up, pitch
``phi > 0`` nose down, roll ``theta > 0`` left side up (= right side down; the thesis's
"clockwise about x ... downward pressure on the right hand side", Section 7.2.2).

**Full-car PID** (Section 7.2.1): one PID on the heave acceleration ``Zdd_b`` [m/s^2], set point 0,
the same current to all four corners.

**Adaptive cascade PID** (Section 7.2.2, Fig. 7.2), three loops:

1. heave (outer): PID, ``e_h = 0 - Zdd_b`` -> pitch set point ``r_h`` [m/s^2 or rad/s^2, as the
   thesis mixes them; the gains absorb the units];
2. pitch (middle), one PID for the front and one for the rear (shared gains).  The thesis counts
   "positive downward pressure on the corner" as positive: positive pitch presses the front down,
   so ``e_front = r_h - phidd`` and ``e_rear = r_h + phidd`` -> roll set points ``r_f``, ``r_r``;
3. roll (inner), an adaptive PID (Eqs. 6.4-6.6) per corner on its own ``x_rel``/``v_rel``; positive
   roll presses the right side down: ``e_FL = r_f + thetadd``, ``e_FR = r_f - thetadd``,
   ``e_RL = r_r + thetadd``, ``e_RR = r_r - thetadd``.  Its output is the corner current, clipped
   to 0 ... 1.1 A with clamping anti-windup.

Every loop uses :class:`mr_cosim.components.control.classical.pid.PIDLoop` (derivative on the filtered process
variable: ``Zdd_b``, ``+-phidd``, ``-+thetadd``).  The outer loops are unsaturated (their
outputs are set points).  As in Section 7.2.3 the four corners share one set of adaptive gain
components.  :data:`PITCH_SIGN` and :data:`ROLL_SIGN` are the process-variable signs per corner
(``e = r - sign * acceleration``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from mr_cosim.components.control.classical.adaptive_pid import AdaptiveGains
from mr_cosim.components.control.classical.base import Controller, check_dt, finite
from mr_cosim.components.control.classical.pid import DEFAULT_TF_S, PIDLoop
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A
from mr_cosim.components.vehicle.full_car import CORNERS

#: Process-variable sign of the pitch loop per corner: +1 front (pressed down by phi > 0), -1 rear.
PITCH_SIGN = {"FL": 1.0, "FR": 1.0, "RL": -1.0, "RR": -1.0}
#: Process-variable sign of the roll loop per corner: +1 right (pressed down by theta > 0), -1 left.
ROLL_SIGN = {"FL": -1.0, "FR": 1.0, "RL": -1.0, "RR": 1.0}
AXLES = ("front", "rear")
_AXLE_OF = {"FL": "front", "FR": "front", "RL": "rear", "RR": "rear"}


class FullCarPID(Controller):
    """One PID on the heave acceleration ``Zdd_b``, the same current to every corner (Section 7.2.1)."""

    MEASUREMENTS: ClassVar[tuple[str, ...]] = ("Zdd_b",)
    STATE_KEYS: ClassVar[tuple[str, ...]] = PIDLoop.STATE_KEYS

    def __init__(
        self,
        kp: float,
        ki: float,
        kd: float,
        *,
        tf_s: float = DEFAULT_TF_S,
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
    ) -> None:
        super().__init__(i_min_A, i_max_A)
        self.kp, self.ki, self.kd = finite("kp", kp), finite("ki", ki), finite("kd", kd)
        self.loop = PIDLoop(tf_s, (self.i_min_A, self.i_max_A))

    def output(self, measurements: Mapping[str, float]) -> np.ndarray:
        pv = self.measurements(measurements)["Zdd_b"]
        return np.full(4, self.loop.evaluate(0.0, pv, self.kp, self.kd).command)

    def step(self, measurements: Mapping[str, float], dt: float) -> np.ndarray:
        dt = check_dt(dt)
        pv = self.measurements(measurements)["Zdd_b"]
        out = self.loop.evaluate(0.0, pv, self.kp, self.kd)
        self.loop.advance(out, pv, self.ki, dt)
        return np.full(4, out.command)

    def get_state(self) -> dict[str, float]:
        return self.loop.get_state()

    def set_state(self, state: Mapping[str, float]) -> None:
        self.loop.set_state(state)


class AdaptiveCascadePID(Controller):
    """Heave -> pitch -> roll cascade with an adaptive PID per corner (Section 7.2.2, Fig. 7.2)."""

    MEASUREMENTS: ClassVar[tuple[str, ...]] = (
        "Zdd_b",
        "phidd",
        "thetadd",
        *(f"x_rel_{c}" for c in CORNERS),
        *(f"v_rel_{c}" for c in CORNERS),
    )

    def __init__(
        self,
        heave: tuple[float, float, float],
        pitch: tuple[float, float, float],
        roll: AdaptiveGains,
        *,
        tf_s: float = DEFAULT_TF_S,
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
    ) -> None:
        super().__init__(i_min_A, i_max_A)
        if len(heave) != 3 or len(pitch) != 3:
            raise ValueError("heave/pitch: expected (kp, ki, kd) triples")
        self.heave_gains = tuple(finite(f"heave[{k}]", g) for k, g in enumerate(heave))
        self.pitch_gains = tuple(finite(f"pitch[{k}]", g) for k, g in enumerate(pitch))
        if not isinstance(roll, AdaptiveGains):
            raise ValueError(f"roll: expected AdaptiveGains, got {type(roll).__name__}")
        self.roll_gains = roll
        self.loops: dict[str, PIDLoop] = {"heave": PIDLoop(tf_s)}
        for axle in AXLES:
            self.loops[f"pitch_{axle}"] = PIDLoop(tf_s)
        for c in CORNERS:
            self.loops[f"roll_{c}"] = PIDLoop(tf_s, (self.i_min_A, self.i_max_A))
        self.STATE_KEYS = tuple(f"{name}.{k}" for name in self.loops for k in PIDLoop.STATE_KEYS)

    def _evaluate(self, measurements: Mapping[str, float]) -> list[tuple[str, object, float, float]]:
        """[(loop name, LoopOutput, pv, ki)] in cascade order (heave, pitch front/rear, roll FL..RR)."""
        m = self.measurements(measurements)
        kp, ki, kd = self.heave_gains
        heave = self.loops["heave"].evaluate(0.0, m["Zdd_b"], kp, kd)
        rows = [("heave", heave, m["Zdd_b"], ki)]
        kp, ki, kd = self.pitch_gains
        pitch_out = {}
        for axle, sign in (("front", 1.0), ("rear", -1.0)):
            pv = sign * m["phidd"]
            out = self.loops[f"pitch_{axle}"].evaluate(heave.command, pv, kp, kd)
            pitch_out[axle] = out.command
            rows.append((f"pitch_{axle}", out, pv, ki))
        for c in CORNERS:
            pv = ROLL_SIGN[c] * m["thetadd"]
            kp, ki, kd = self.roll_gains.gains(m[f"x_rel_{c}"], m[f"v_rel_{c}"])
            out = self.loops[f"roll_{c}"].evaluate(pitch_out[_AXLE_OF[c]], pv, kp, kd)
            rows.append((f"roll_{c}", out, pv, ki))
        return rows

    def errors(self, measurements: Mapping[str, float]) -> dict[str, float]:
        """Loop errors at the present state (heave, pitch_front/rear, roll_FL..RR)."""
        return {name: out.error for name, out, _, _ in self._evaluate(measurements)}

    def output(self, measurements: Mapping[str, float]) -> np.ndarray:
        rows = self._evaluate(measurements)
        return np.array([out.command for _, out, _, _ in rows[3:]])

    def step(self, measurements: Mapping[str, float], dt: float) -> np.ndarray:
        dt = check_dt(dt)
        rows = self._evaluate(measurements)
        for name, out, pv, ki in rows:
            self.loops[name].advance(out, pv, ki, dt)
        return np.array([out.command for _, out, _, _ in rows[3:]])

    def get_state(self) -> dict[str, float]:
        return {f"{name}.{k}": v for name, loop in self.loops.items() for k, v in loop.get_state().items()}

    def set_state(self, state: Mapping[str, float]) -> None:
        for name, loop in self.loops.items():
            loop.set_state(state, prefix=f"{name}.")
