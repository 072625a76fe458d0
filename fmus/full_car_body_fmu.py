"""FullCarBody FMU: heave/pitch/roll body of the 7-DoF full car, Method 2 (thesis Eqs. 4.26-4.29).

Body coordinates ``q = [Z_b, phi, theta]`` (heave [m], pitch [rad] nose-down positive, roll
[rad] left-side-up positive, :mod:`mr_cosim.components.vehicle.full_car`), driven by the four damper forces
``F_d_<corner>`` and wheel motions ``Z_w_<corner>``, ``Zdot_w_<corner>`` (corners FL, FR, RL,
RR).  It outputs the damper deflections ``x_rel_<corner>`` / rates ``v_rel_<corner>`` (Eq. 4.17)
for the MRDamper FMUs and the body corner heights ``z_corner_<corner>`` (``T_G^T q``) for the
Wheel FMUs (``Z_s`` input with ``spring_ratio = h_c``, ``damper_ratio = h_d``).  Exact
zero-order hold over any communication step.
"""

from __future__ import annotations

import numpy as np

from mr_cosim.components.vehicle.discretise import StateSpace
from mr_cosim.components.vehicle.full_car import BODY_STATES, CORNERS, FullCarParams, body_state_space
from mr_cosim.fmus.lti_slave import LtiSubsystemSlave, feedthrough
from mr_cosim.fmus.variables import FmuVariable, input_, output, parameter

_DEFAULT = FullCarParams()
_BODY_OUT = ("Z_b", "phi", "theta", "Zdot_b", "phidot", "thetadot", "Zdd_b", "phidd", "thetadd")
_CORNER_OUT = ("x_rel", "v_rel", "z_corner", "zdot_corner")
_OUTPUTS = _BODY_OUT + tuple(f"{b}_{c}" for b in _CORNER_OUT for c in CORNERS)
_INPUTS = tuple(f"{b}_{c}" for b in ("F_d", "Z_w", "Zdot_w") for c in CORNERS)
_DEPS = feedthrough(body_state_space(_DEFAULT), _OUTPUTS)
_BODY_DOC = {
    "Z_b": ("m", "body heave at the centre of mass, positive up"),
    "phi": ("rad", "body pitch, nose down positive"),
    "theta": ("rad", "body roll, left side up positive"),
    "Zdot_b": ("m/s", "heave velocity"),
    "phidot": ("rad/s", "pitch rate"),
    "thetadot": ("rad/s", "roll rate"),
    "Zdd_b": ("m/s2", "heave acceleration"),
    "phidd": ("rad/s2", "pitch acceleration"),
    "thetadd": ("rad/s2", "roll acceleration"),
}
_CORNER_DOC = {
    "x_rel": ("m", "damper deflection T_d^T q - h_d Z_w at corner {c} (Eq. 4.17, extension positive)"),
    "v_rel": ("m/s", "damper deflection rate at corner {c}"),
    "z_corner": ("m", "body height above corner {c}, T_G^T q (Wheel FMU input Z_s)"),
    "zdot_corner": ("m/s", "body vertical velocity above corner {c}"),
}
_IN_DOC = {
    "F_d": ("N", "damper force at corner {c}, positive when resisting extension"),
    "Z_w": ("m", "wheel displacement at corner {c} (Wheel FMU Z_us)"),
    "Zdot_w": ("m/s", "wheel velocity at corner {c} (Wheel FMU Zdot_us)"),
}


def _variables() -> tuple[FmuVariable, ...]:
    out: list[FmuVariable] = [
        parameter("M_b", _DEFAULT.M_b, "kg", "body mass, Table 8.2"),
        parameter(
            "J_pitch",
            _DEFAULT.J_pitch,
            "kg.m2",
            "body pitch inertia (Table 8.2, see mr_cosim.components.vehicle.full_car)",
        ),
        parameter(
            "J_roll",
            _DEFAULT.J_roll,
            "kg.m2",
            "body roll inertia (Table 8.2, see mr_cosim.components.vehicle.full_car)",
        ),
        parameter("l_f", _DEFAULT.l_f, "m", "centre of mass to front axle"),
        parameter("l_r", _DEFAULT.l_r, "m", "centre of mass to rear axle"),
    ]
    for i, c in enumerate(CORNERS):
        out += [
            parameter(f"K_c_{c}", float(_DEFAULT.K_c[i]), "N/m", f"suspension spring stiffness at corner {c}"),
            parameter(
                f"half_track_{c}",
                float(_DEFAULT.half_track[i]),
                "m",
                f"lateral distance of wheel {c} from the centre line",
            ),
            parameter(f"h_c_{c}", float(_DEFAULT.h_c[i]), "1", f"spring force ratio at corner {c} (Section 4.3.1)"),
            parameter(f"h_d_{c}", float(_DEFAULT.h_d[i]), "1", f"damper force ratio at corner {c} (Section 4.3.1)"),
        ]
    for name in BODY_STATES:
        unit, desc = _BODY_DOC[name]
        out.append(parameter(f"{name}0", 0.0, unit, f"initial {desc}"))
    for name in _INPUTS:
        base, c = name.rsplit("_", 1)
        unit, desc = _IN_DOC[base]
        out.append(input_(name, 0.0, unit, desc.format(c=c)))
    for name in _OUTPUTS:
        if name in _BODY_DOC:
            unit, desc = _BODY_DOC[name]
        else:
            base, c = name.rsplit("_", 1)
            unit, desc = _CORNER_DOC[base]
            desc = desc.format(c=c)
        out.append(output(name, unit, desc, depends_on=_DEPS[name]))
    return tuple(out)


class FullCarBody(LtiSubsystemSlave):
    """Full-car body (heave, pitch, roll), Method 2 Eqs. 4.26-4.29, exact ZOH over any step."""

    DESCRIPTION = "Full-car body heave/pitch/roll driven by four damper forces and wheel motions (Eqs. 4.26-4.29)"
    INPUTS = _INPUTS
    OUTPUTS = _OUTPUTS
    INITIAL_STATE_PARAMETERS = tuple(f"{n}0" for n in BODY_STATES)
    VARIABLES = _variables()

    def build_system(self) -> StateSpace:
        corner = lambda base, **kw: np.array([self.positive(f"{base}_{c}", **kw) for c in CORNERS])  # noqa: E731
        params = FullCarParams(
            M_b=self.positive("M_b"),
            J_pitch=self.positive("J_pitch"),
            J_roll=self.positive("J_roll"),
            K_c=corner("K_c"),
            l_f=self.positive("l_f"),
            l_r=self.positive("l_r"),
            half_track=corner("half_track"),
            h_c=corner("h_c"),
            h_d=corner("h_d"),
        )
        return body_state_space(params)
