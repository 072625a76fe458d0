"""FullCarController FMU: full-car PID and adaptive cascade PID (thesis Section 7.2, Fig. 7.2).

``mode``:

* ``passive_soft`` / ``passive_hard``: MRPassive 0 A / ``I_hard`` = 1 A at every corner (Section 6.2),
  with the 30 s hard-current flag;
* ``pid``: one PID on the heave acceleration ``Zdd_b``, the same current to the four corners
  (Section 7.2.1; ``K_P``, ``K_I``, ``K_D``, ``T_f``);
* ``cascade``: heave PID (``K_P``, ``K_I``, ``K_D``) -> front/rear pitch PIDs (``K_P_pitch`` ...)
  -> an adaptive PID per corner on the roll acceleration (``P1`` ... ``D3``, ``x_norm``,
  ``v_norm``, shared by the corners, Section 7.2.3).  Corner signs as in
  :mod:`mr_cosim.components.control.classical.full_car` (pitch > 0 nose down presses the front down, roll > 0
  left up presses the right side down).

Inputs from the FullCarBody FMU: ``Zdd_b`` [m/s2], ``phidd``, ``thetadd`` [rad/s2],
``x_rel_<c>`` [m], ``v_rel_<c>`` [m/s] for corners FL, FR, RL, RR.  Outputs ``I_cmd_<c>`` [A] in
``[I_min, I_max]`` for the four MRDamper FMUs.  For per-corner skyhook-family laws on the full car
use four QuarterCarController FMUs instead.

Step semantics as the QuarterCarController (:mod:`mr_cosim.fmus.controller_common`): the command at t is
computed from the inputs at t (feed-through) and held over [t, t + h]; doStep advances the loop
states to t + h.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pythonfmu.enums import Fmi2Status

from mr_cosim.components.control.classical import AdaptiveCascadePID, FullCarPID, MRPassive
from mr_cosim.components.vehicle.full_car import CORNERS
from mr_cosim.fmus.controller_common import (
    HardCurrentTimer,
    adaptive_gains,
    adaptive_parameters,
    bounds_parameters,
    current_bounds,
    pid_gains,
    pid_parameters,
    status_outputs,
)
from mr_cosim.fmus.slave_base import SubsystemSlave
from mr_cosim.fmus.variables import input_, output, parameter

MODES = ("passive_soft", "passive_hard", "pid", "cascade")
INPUTS = ("Zdd_b", "phidd", "thetadd", *(f"x_rel_{c}" for c in CORNERS), *(f"v_rel_{c}" for c in CORNERS))
OUTPUTS = tuple(f"I_cmd_{c}" for c in CORNERS)


class FullCarController(SubsystemSlave):
    """Full-car controller: MRPassive, full-car PID (heave) or adaptive cascade PID (Fig. 7.2)."""

    DESCRIPTION = "Full-car MR damper controller: MRPassive, heave PID, adaptive cascade PID (thesis Section 7.2)"
    DEFAULT_STEP_S = 0.01
    DEFAULT_STOP_S = 3.0
    VARIABLES = (
        parameter("mode", "passive_soft", "1", f"control law, one of {', '.join(MODES)}", type="String"),
        *bounds_parameters(),
        *pid_parameters("", "heave acceleration"),
        *pid_parameters("_pitch", "pitch-loop error (cascade middle loop)"),
        *adaptive_parameters("cascade roll-loop adaptive PID"),
        input_("Zdd_b", 0.0, "m/s2", "body heave acceleration"),
        input_("phidd", 0.0, "rad/s2", "body pitch acceleration (nose down positive)"),
        input_("thetadd", 0.0, "rad/s2", "body roll acceleration (left side up positive)"),
        *(input_(f"x_rel_{c}", 0.0, "m", f"damper deflection at corner {c}") for c in CORNERS),
        *(input_(f"v_rel_{c}", 0.0, "m/s", f"damper deflection rate at corner {c}") for c in CORNERS),
        *(
            output(n, "A", f"commanded damper current at corner {n[-2:]}, held over the step", depends_on=INPUTS)
            for n in OUTPUTS
        ),
        *status_outputs(),
    )

    def initialise(self) -> None:
        mode = self.choice("mode", MODES)
        i_min, i_max = current_bounds(self)
        i_hard = self.in_range("I_hard", i_min, i_max)
        self.timer = HardCurrentTimer(i_hard, self.positive("hard_limit"))
        tf = self.positive("T_f")
        if mode in ("passive_soft", "passive_hard"):
            self.ctl = MRPassive(
                i_min if mode == "passive_soft" else i_hard,
                hard_threshold_A=i_hard,
                i_min_A=i_min,
                i_max_A=i_max,
                warn=False,
            )
        elif mode == "pid":
            kp, ki, kd = pid_gains(self)
            self.ctl = FullCarPID(kp, ki, kd, tf_s=tf, i_min_A=i_min, i_max_A=i_max)
        else:
            self.ctl = AdaptiveCascadePID(
                pid_gains(self), pid_gains(self, "_pitch"), adaptive_gains(self), tf_s=tf, i_min_A=i_min, i_max_A=i_max
            )
        self.refresh_outputs()
        self.values["time_at_hard"], self.values["hard_limit_exceeded"] = self.timer.time_s, self.timer.exceeded

    def _write(self, currents: Any) -> None:
        currents = np.broadcast_to(np.asarray(currents, dtype=float), (4,))
        for name, value in zip(OUTPUTS, currents):
            self.values[name] = float(value)

    def _measurements(self) -> dict[str, float]:
        return {n: float(self.values[n]) for n in INPUTS}

    def refresh_outputs(self) -> None:
        self._write(self.ctl.output(self._measurements()))

    def step(self, t: float, dt: float) -> None:
        currents = np.broadcast_to(np.asarray(self.ctl.step(self._measurements(), dt), dtype=float), (4,))
        self._write(currents)
        if self.timer.advance(float(currents.max()), dt):
            self.log(
                f"a corner current at or above {self.timer.threshold_A} A for more than {self.timer.limit_s} s "
                f"at t = {t + dt:.6g} s: the RD-8041 may run at the hard current for at most 30 s "
                "(Section 6.2.1); hard_limit_exceeded = 1",
                Fmi2Status.warning,
            )
        self.values["time_at_hard"], self.values["hard_limit_exceeded"] = self.timer.time_s, self.timer.exceeded

    def get_internal_state(self) -> Any:
        return {"controller": self.ctl.get_state(), "timer": self.timer.get_state()}

    def set_internal_state(self, state: Any) -> None:
        self.ctl.set_state(state["controller"])
        self.timer.set_state(state["timer"])
