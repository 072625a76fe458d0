"""QuarterCarController FMU: the classical semi-active controllers of one corner (thesis Ch. 6, 2.5.2).

One FMU for every quarter-car law, chosen by the ``mode`` parameter:

* ``passive_soft`` / ``passive_hard``: MRPassive 0 A / ``I_hard`` = 1 A (Section 6.2); the hard
  mode raises ``hard_limit_exceeded`` (and logs a warning once) after 30 s at 1 A;
* ``skyhook`` / ``groundhook`` / ``hybrid``: Eqs. 2.2-2.5 (``variant`` ``on_off`` or
  ``continuous``; ``c_sky``, ``c_gnd``, ``c_min``, ``mu``), the force demand mapped to a current
  through the damper model ``model`` of ``data_file`` (:class:`ForceToCurrent`);
* ``pid``: PID on ``Zdd_s``, set point 0 (Section 6.3; ``K_P``, ``K_I``, ``K_D``, ``T_f``);
* ``adaptive_pid``: Eqs. 6.4-6.6 (``P1`` ... ``D3``, ``x_norm``, ``v_norm``, ``T_f``).

Inputs: ``Zdd_s`` [m/s2] (SprungBody), ``Zdot_s`` [m/s] (SprungBody), ``Zdot_us`` [m/s] (Wheel),
``x_rel`` [m], ``v_rel`` [m/s] (SprungBody); each mode reads only those it needs.  Output:
``I_cmd`` [A] in ``[I_min, I_max]`` for the MRDamper FMU, plus the adaptive gains in use.
For a full-car corner feed ``zdot_corner_<c>`` as ``Zdot_s`` and the wheel's ``Zdot_us``.

Step semantics (:mod:`mr_cosim.fmus.controller_common`): ``I_cmd`` at communication point t is computed from
the inputs at t (direct feed-through); ``doStep(t, h)`` holds that command over [t, t + h] (it is
the output after the step) and advances the integrator, derivative filter and hard-current timer
to t + h.  Any communication step works (the orchestrator default is 10 ms, Eq. 6.8).
"""

from __future__ import annotations

from typing import Any

from pythonfmu.enums import Fmi2Status

from mr_cosim.components.control.classical import PID, AdaptivePID, ForceToCurrent, HookController, MRPassive
from mr_cosim.components.control.classical.current_map import INVERTIBLE_MODELS
from mr_cosim.components.control.classical.skyhook import HOOK_VARIANTS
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
from mr_cosim.fmus.mr_damper_fmu import DEFAULT_DATA_FILE, DEFAULT_MODEL, load_damper_table
from mr_cosim.fmus.slave_base import SubsystemSlave
from mr_cosim.fmus.variables import input_, output, parameter

MODES = ("passive_soft", "passive_hard", "skyhook", "groundhook", "hybrid", "pid", "adaptive_pid")
INPUTS = ("Zdd_s", "Zdot_s", "Zdot_us", "x_rel", "v_rel")


class QuarterCarController(SubsystemSlave):
    """Quarter-car semi-active controller: MRPassive, skyhook family, PID or adaptive PID."""

    DESCRIPTION = "Quarter-car MR damper controller: MRPassive, skyhook/groundhook/hybrid, PID, adaptive PID"
    DEFAULT_STEP_S = 0.01
    DEFAULT_STOP_S = 3.0
    VARIABLES = (
        parameter("mode", "passive_soft", "1", f"control law, one of {', '.join(MODES)}", type="String"),
        parameter(
            "variant", "on_off", "1", f"skyhook family variant, one of {', '.join(HOOK_VARIANTS)}", type="String"
        ),
        *bounds_parameters(),
        *pid_parameters(),
        *adaptive_parameters(),
        parameter("c_sky", 3000.0, "N.s/m", "skyhook damping K_d,sky (Eq. 2.2)"),
        parameter("c_gnd", 3000.0, "N.s/m", "groundhook damping K_d,gnd (Eq. 2.3)"),
        parameter("c_min", 0.0, "N.s/m", "minimum damping demand K_d,min (Eqs. 2.2-2.5)"),
        parameter("mu", 0.5, "1", "hybrid ratio of skyhook to groundhook (Eq. 2.4)"),
        parameter(
            "model",
            DEFAULT_MODEL,
            "1",
            f"damper model inverted by the skyhook family, one of {', '.join(INVERTIBLE_MODELS)}",
            type="String",
        ),
        parameter(
            "data_file",
            DEFAULT_DATA_FILE,
            "1",
            "damper parameter table file (JSON) for the skyhook "
            "family: a name shipped in resources/data or an absolute path",
            type="String",
        ),
        input_("Zdd_s", 0.0, "m/s2", "sprung-mass acceleration (PID process variable)"),
        input_("Zdot_s", 0.0, "m/s", "sprung-mass (body corner) velocity"),
        input_("Zdot_us", 0.0, "m/s", "unsprung-mass velocity"),
        input_("x_rel", 0.0, "m", "damper deflection Z_s - Z_us (extension positive)"),
        input_("v_rel", 0.0, "m/s", "damper deflection rate Zdot_s - Zdot_us"),
        output(
            "I_cmd", "A", "commanded damper current, held over the step (clipped to [I_min, I_max])", depends_on=INPUTS
        ),
        output(
            "K_P_eff", "1", "proportional gain in use [A/(m/s2)] (adaptive: Eq. 6.4)", depends_on=("x_rel", "v_rel")
        ),
        output("K_I_eff", "1", "integral gain in use [A/(m/s2 s)] (adaptive: Eq. 6.5)", depends_on=("x_rel", "v_rel")),
        output(
            "K_D_eff", "1", "derivative gain in use [A s/(m/s2)] (adaptive: Eq. 6.6)", depends_on=("x_rel", "v_rel")
        ),
        *status_outputs(),
    )

    def initialise(self) -> None:
        mode = self.choice("mode", MODES)
        variant = self.choice("variant", HOOK_VARIANTS)
        i_min, i_max = current_bounds(self)
        i_hard = self.in_range("I_hard", i_min, i_max)
        self.timer = HardCurrentTimer(i_hard, self.positive("hard_limit"))
        tf = self.positive("T_f")
        self.mode = mode
        if mode in ("passive_soft", "passive_hard"):
            self.ctl = MRPassive(
                i_min if mode == "passive_soft" else i_hard,
                hard_threshold_A=i_hard,
                i_min_A=i_min,
                i_max_A=i_max,
                warn=False,
            )
        elif mode in ("skyhook", "groundhook", "hybrid"):
            model = self.choice("model", INVERTIBLE_MODELS)
            table = load_damper_table(self.data_file("data_file"), model)
            mapper = ForceToCurrent(model, table, i_min_A=i_min, i_max_A=i_max)
            self.ctl = HookController(
                mapper,
                mode,
                variant,
                c_sky=self.positive("c_sky", allow_zero=True),
                c_gnd=self.positive("c_gnd", allow_zero=True),
                c_min=self.positive("c_min", allow_zero=True),
                mu=self.in_range("mu", 0.0, 1.0),
            )
        elif mode == "pid":
            kp, ki, kd = pid_gains(self)
            self.ctl = PID(kp, ki, kd, tf_s=tf, i_min_A=i_min, i_max_A=i_max)
        else:
            self.ctl = AdaptivePID(adaptive_gains(self), tf_s=tf, i_min_A=i_min, i_max_A=i_max)
        self.refresh_outputs()
        self._write_status()

    def _measurements(self) -> dict[str, float]:
        return {n: float(self.values[n]) for n in INPUTS}

    def _write_gains(self) -> None:
        if self.mode == "adaptive_pid":
            k = self.ctl.gains.gains(float(self.values["x_rel"]), float(self.values["v_rel"]))
        elif self.mode == "pid":
            k = (self.ctl.kp, self.ctl.ki, self.ctl.kd)
        else:
            k = (0.0, 0.0, 0.0)
        self.values["K_P_eff"], self.values["K_I_eff"], self.values["K_D_eff"] = map(float, k)

    def _write_status(self) -> None:
        self.values["time_at_hard"] = self.timer.time_s
        self.values["hard_limit_exceeded"] = self.timer.exceeded

    def refresh_outputs(self) -> None:
        self.values["I_cmd"] = float(self.ctl.output(self._measurements()))
        self._write_gains()

    def step(self, t: float, dt: float) -> None:
        m = self._measurements()
        self._write_gains()
        command = float(self.ctl.step(m, dt))
        self.values["I_cmd"] = command
        if self.timer.advance(command, dt):
            self.log(
                f"I_cmd = {command} A held for more than {self.timer.limit_s} s at t = {t + dt:.6g} s: the "
                "RD-8041 may run at the hard current for at most 30 s (Section 6.2.1); "
                "hard_limit_exceeded = 1",
                Fmi2Status.warning,
            )
        self._write_status()

    def get_internal_state(self) -> Any:
        return {"controller": self.ctl.get_state(), "timer": self.timer.get_state()}

    def set_internal_state(self, state: Any) -> None:
        self.ctl.set_state(state["controller"])
        self.timer.set_state(state["timer"])
