"""TractionController FMU: torque-limited slip-controlled wheel drive on soft soil.

A thin wrapper over :class:`mr_cosim.components.control.traction.TractionController`: from the measured travel
speed ``V_slope`` and wheel-centre load ``F_z`` (TyreSoil outputs) it commands the wheel angular velocity
``omega`` (TyreSoil input) that holds the slip of peak drawbar pull of the load, capped by the wheel
torque ``T_max`` and by ``omega_max``.  Sampled data: the command at ``t`` comes from the inputs at
``t`` (direct feed-through) and is held over the step.  The P-LUT is the TyreSoil one: ``plut_file`` or
the cached thesis-grid table of ``soil``.
"""

from __future__ import annotations

from typing import Any

from mr_cosim.components.control.traction import MAX_SLIP_TARGET
from mr_cosim.components.control.traction import TractionController as _Drive
from mr_cosim.components.terrain.slope import MAX_SLOPE_DEG, check_slope
from mr_cosim.components.terrain.soil import soil_names
from mr_cosim.components.terrain.wheel_longitudinal import OMEGA_30KMH_RAD_S
from mr_cosim.fmus.slave_base import ParameterError, SubsystemSlave
from mr_cosim.fmus.soil_plut import CODEGEN_DESCRIPTION, soil_plut
from mr_cosim.fmus.variables import input_, output, parameter

_IN = ("V_slope", "F_z")


class TractionController(SubsystemSlave):
    """Slip-of-peak-pull wheel drive with a torque cap (omega command for TyreSoil)."""

    DESCRIPTION = "Torque-limited slip-controlled wheel drive on soft soil (peak drawbar-pull slip, Eqs. 5.3, 5.13)"
    VARIABLES = (
        parameter("soil", "dry_sand", "1", f"soil of the catalogue, one of {', '.join(soil_names())}", type="String"),
        parameter(
            "plut_file",
            "",
            "1",
            "P-LUT file (.npz): name in resources/data or absolute path; "
            "empty = the cached thesis-grid table of the soil",
            type="String",
        ),
        parameter("slope", 0.0, "rad", f"terrain slope (normal load F_z cos slope), |slope| <= {MAX_SLOPE_DEG:g} deg"),
        parameter("T_max", 1500.0, "N.m", "maximum wheel torque"),
        parameter("codegen", True, "1", CODEGEN_DESCRIPTION, type="Boolean"),
        parameter("omega_max", OMEGA_30KMH_RAD_S, "rad/s", "maximum wheel angular velocity (profile 1 = 30 km/h)"),
        parameter(
            "slip_target",
            0.0,
            "1",
            f"fixed slip target in (0, {MAX_SLIP_TARGET}]; 0 = slip of peak drawbar pull of the load",
        ),
        input_("V_slope", 0.0, "m/s", "measured travel speed along the terrain (TyreSoil.V_slope)"),
        input_("F_z", 0.0, "N", "measured wheel-centre load (TyreSoil.F_z)"),
        output("omega", "rad/s", "commanded wheel angular velocity", depends_on=_IN),
        output("slip_cmd", "1", "slip the command aims at (after the torque limit)", depends_on=_IN),
        output("torque_cmd", "N.m", "wheel torque expected at that slip and load", depends_on=_IN),
        output("torque_limited", "1", "1 while the torque cap lowers the slip target", depends_on=_IN),
    )

    def initialise(self) -> None:
        try:
            theta = check_slope(float(self.values["slope"]))
        except ValueError as exc:
            raise ParameterError("slope", f"|slope| <= {MAX_SLOPE_DEG:g} deg ({exc})", self.values["slope"]) from None
        target = self.positive("slip_target", allow_zero=True)
        if target > MAX_SLIP_TARGET:
            raise ParameterError("slip_target", f"0 (peak pull) or a slip in (0, {MAX_SLIP_TARGET}]", target)
        plut = soil_plut(self, codegen=bool(self.values["codegen"]))
        self.drive = _Drive(
            plut,
            T_max_Nm=self.positive("T_max"),
            omega_max_rad_s=self.positive("omega_max"),
            slip_target=target if target > 0.0 else None,
            slope_rad=theta,
        )
        self.refresh_outputs()

    def refresh_outputs(self) -> None:
        c = self.drive.command(float(self.values["V_slope"]), float(self.values["F_z"]))
        self.values.update(
            {
                "omega": c.omega_rad_s,
                "slip_cmd": c.slip_target,
                "torque_cmd": c.torque_Nm,
                "torque_limited": float(c.torque_limited),
            }
        )

    def step(self, t: float, dt: float) -> None:
        if self._outputs_stale:  # a get since the last set evaluated the command for these inputs
            self.refresh_outputs()

    def get_internal_state(self) -> Any:
        return {}

    def set_internal_state(self, state: Any) -> None:
        pass
