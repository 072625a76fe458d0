"""SprungBody FMU: the quarter-car sprung mass of Method 2 (thesis Eqs. 4.6-4.7).

``m_s Z''_s = -K_c (Z_s - Z_us) - F_d`` (Eq. 4.1), states ``[Z_s, Zdot_s]`` advanced by exact
zero-order hold over any communication step (:mod:`mr_cosim.fmus.lti_slave`).  Inputs come from the
Wheel FMU (``Z_us``, ``Zdot_us``) and the MRDamper FMU (``F_d``); the outputs ``x_rel`` and
``v_rel`` feed the damper.  Displacements are positive up from static equilibrium.
"""

from __future__ import annotations

from mr_cosim.components.vehicle.discretise import StateSpace
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams, sprung_state_space
from mr_cosim.fmus.lti_slave import LtiSubsystemSlave, feedthrough
from mr_cosim.fmus.variables import input_, output, parameter

_DEFAULT = QuarterCarParams()
_OUTPUTS = ("Z_s", "Zdot_s", "Zdd_s", "x_rel", "v_rel")
_DEPS = feedthrough(sprung_state_space(_DEFAULT.m_s, _DEFAULT.K_c), _OUTPUTS)
_OUT_DOC = {
    "Z_s": ("m", "sprung-mass displacement from static equilibrium, positive up"),
    "Zdot_s": ("m/s", "sprung-mass velocity"),
    "Zdd_s": ("m/s2", "sprung-mass acceleration (Eq. 4.1)"),
    "x_rel": ("m", "suspension deflection Z_s - Z_us (extension positive)"),
    "v_rel": ("m/s", "suspension deflection rate Zdot_s - Zdot_us"),
}


class SprungBody(LtiSubsystemSlave):
    """Quarter-car sprung mass (Method 2, Eqs. 4.6-4.7), exact ZOH over any step."""

    DESCRIPTION = "Quarter-car sprung mass m_s on spring K_c and damper force F_d (thesis Eqs. 4.6-4.7)"
    INPUTS = ("F_d", "Z_us", "Zdot_us")
    OUTPUTS = _OUTPUTS
    INITIAL_STATE_PARAMETERS = ("Z_s0", "Zdot_s0")
    VARIABLES = (
        parameter("m_s", _DEFAULT.m_s, "kg", "sprung (quarter body) mass, Table 4.1"),
        parameter("K_c", _DEFAULT.K_c, "N/m", "suspension spring stiffness, Table 4.1"),
        parameter("Z_s0", 0.0, "m", "initial sprung-mass displacement from equilibrium"),
        parameter("Zdot_s0", 0.0, "m/s", "initial sprung-mass velocity"),
        input_("F_d", 0.0, "N", "damper force, positive when resisting extension"),
        input_("Z_us", 0.0, "m", "unsprung-mass displacement from equilibrium (Wheel FMU)"),
        input_("Zdot_us", 0.0, "m/s", "unsprung-mass velocity (Wheel FMU)"),
        *(output(n, _OUT_DOC[n][0], _OUT_DOC[n][1], depends_on=_DEPS[n]) for n in _OUTPUTS),
    )

    def build_system(self) -> StateSpace:
        return sprung_state_space(self.positive("m_s"), self.positive("K_c"))
