"""Wheel FMU: unsprung mass on a spring tyre, Method 2 (thesis Eqs. 4.8-4.9, 4.30-4.31).

``m_us Z''_us = h_c^2 K_c (Z_s - Z_us) + h_d F_d - K_t (Z_us - Z_r)``.  With
``spring_ratio = damper_ratio = 1`` this is the quarter-car wheel (Eq. 4.2); for a full-car
corner set them to the corner's ``h_c``/``h_d`` (0.65, Section 4.3.1) and feed the body corner
height ``z_corner`` of the FullCarBody FMU into ``Z_s`` (Eq. 4.30).  States
``[Z_us, Zdot_us]`` advanced by exact zero-order hold over any communication step.
"""

from __future__ import annotations

from mr_cosim.components.vehicle.discretise import StateSpace
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams, unsprung_state_space
from mr_cosim.fmus.lti_slave import LtiSubsystemSlave, feedthrough
from mr_cosim.fmus.variables import input_, output, parameter

_DEFAULT = QuarterCarParams()
_OUTPUTS = ("Z_us", "Zdot_us", "Zdd_us")
_DEPS = feedthrough(unsprung_state_space(_DEFAULT.m_us, _DEFAULT.K_c, _DEFAULT.K_t), _OUTPUTS)


class Wheel(LtiSubsystemSlave):
    """Unsprung mass with a linear spring tyre (Method 2, Eqs. 4.8-4.9), one per corner."""

    DESCRIPTION = "Unsprung mass m_us on tyre stiffness K_t under suspension spring and damper force (Eqs. 4.8-4.9)"
    INPUTS = ("F_d", "Z_s", "Z_r")
    OUTPUTS = _OUTPUTS
    INITIAL_STATE_PARAMETERS = ("Z_us0", "Zdot_us0")
    VARIABLES = (
        parameter("m_us", _DEFAULT.m_us, "kg", "unsprung (wheel) mass, Table 4.1"),
        parameter("K_c", _DEFAULT.K_c, "N/m", "suspension spring stiffness, Table 4.1"),
        parameter("K_t", _DEFAULT.K_t, "N/m", "tyre vertical stiffness, Table 4.1"),
        parameter(
            "spring_ratio",
            1.0,
            "1",
            "spring force ratio h_c (1 quarter car, 0.65 full car); effective spring h_c^2 K_c",
        ),
        parameter("damper_ratio", 1.0, "1", "damper force ratio h_d (1 quarter car, 0.65 full car)"),
        parameter("Z_us0", 0.0, "m", "initial unsprung-mass displacement from equilibrium"),
        parameter("Zdot_us0", 0.0, "m/s", "initial unsprung-mass velocity"),
        input_("F_d", 0.0, "N", "damper force, positive when resisting extension"),
        input_("Z_s", 0.0, "m", "sprung-mass (or body corner) displacement from equilibrium"),
        input_("Z_r", 0.0, "m", "road height under the tyre"),
        output(
            "Z_us", "m", "unsprung-mass displacement from static equilibrium, positive up", depends_on=_DEPS["Z_us"]
        ),
        output("Zdot_us", "m/s", "unsprung-mass velocity", depends_on=_DEPS["Zdot_us"]),
        output("Zdd_us", "m/s2", "unsprung-mass acceleration (Eq. 4.2)", depends_on=_DEPS["Zdd_us"]),
        output(
            "F_t",
            "N",
            "dynamic tyre load K_t (Z_r - Z_us), positive when compressed beyond static",
            depends_on=("Z_r",),
        ),
    )

    def build_system(self) -> StateSpace:
        h_c = self.positive("spring_ratio")
        return unsprung_state_space(
            self.positive("m_us"),
            h_c**2 * self.positive("K_c"),
            self.positive("K_t"),
            damper_ratio=self.positive("damper_ratio"),
        )

    def _write_outputs(self, y) -> None:  # type: ignore[override]
        super()._write_outputs(y)
        self.values["F_t"] = float(self.values["K_t"]) * (float(self.values["Z_r"]) - float(self.values["Z_us"]))
