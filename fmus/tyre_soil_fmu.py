"""TyreSoil FMU: rigid wheel on soft soil with the P-LUT and a gentle slope (thesis Ch. 5).

Replaces the Wheel FMU in the off-road quarter car (Section 5.7.1); a thin wrapper over
:class:`mr_cosim.components.terrain.offroad_quarter_car.TyreSoilCorner`.  Per communication step, with the
inputs held: slip from ``omega`` and the wheel speed at the start of the step (Eq. 5.3,
regularised); the wheel-centre load ``F_z = (m_s + m_us) g - K_c (Z_s - Z_us) - F_d`` (Eq. 5.24)
with ``Z_us`` from the P-LUT sinkage, the algebraic loop closed inside the step (the soil is
softer than the suspension spring, so it must not be closed by the master); forces on the
slope (|slope| <= 10 deg, Section 5.6); speed update Eq. 5.1 with the along-travel sinkage rate
of Eq. 5.21; travel direction, static hold, dig-in and the stuck flag of
:mod:`mr_cosim.components.terrain.longitudinal_contact`.  At slope = 0 everything is exactly the flat model.  The model is discrete per
step (Euler speed update, backward-difference ``Zdot_us``), as in the thesis.

The P-LUT comes from ``plut_file`` (a ``.npz`` written by ``mr_cosim.datafiles.save_plut``: a name
shipped in resources/data or an absolute path) or, when it is empty, from
``mr_cosim.datafiles.cached_plut(soil)``: the thesis-grid table, generated on first use (2-3 min per
soil) and cached on disk (``$MR_COSIM_CACHE`` or ``~/.cache/mr-cosim``).
"""

from __future__ import annotations

from typing import Any

from mr_cosim.components.terrain.longitudinal_contact import DEFAULT_CONTACT, ContactSettings
from mr_cosim.components.terrain.offroad_quarter_car import TyreSoilCorner
from mr_cosim.components.terrain.plut import DEFAULT_ONLINE_TOL_N, EXACT_SINKAGE_RTOL
from mr_cosim.components.terrain.slope import MAX_SLOPE_DEG, check_slope
from mr_cosim.components.terrain.soil import soil_names
from mr_cosim.components.terrain.wheel_longitudinal import V_EPS_M_S
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
from mr_cosim.fmus.slave_base import ParameterError, SubsystemSlave
from mr_cosim.fmus.soil_plut import CODEGEN_DESCRIPTION, soil_plut
from mr_cosim.fmus.variables import input_, output, parameter

_DEFAULT = QuarterCarParams()


class TyreSoil(SubsystemSlave):
    """Rigid wheel on soft soil: P-LUT sinkage, drawbar pull, slope, longitudinal speed."""

    DESCRIPTION = "Rigid wheel on soft soil with P-LUT sinkage, slope and longitudinal motion (thesis Ch. 5)"
    VARIABLES = (
        parameter("soil", "dry_sand", "1", f"soil of the catalogue, one of {', '.join(soil_names())}", type="String"),
        parameter(
            "plut_file",
            "",
            "1",
            "P-LUT file (.npz): name in resources/data or absolute path; "
            "empty = the cached thesis-grid table of the soil (generated on first use)",
            type="String",
        ),
        parameter(
            "slope", 0.0, "rad", f"terrain slope along the travel, uphill positive, |slope| <= {MAX_SLOPE_DEG:g} deg"
        ),
        parameter("codegen", True, "1", CODEGEN_DESCRIPTION, type="Boolean"),
        parameter("m_s", _DEFAULT.m_s, "kg", "sprung (quarter body) mass, Table 4.1"),
        parameter("m_us", _DEFAULT.m_us, "kg", "unsprung (wheel) mass, Table 4.1"),
        parameter("K_c", _DEFAULT.K_c, "N/m", "suspension spring stiffness, Table 4.1"),
        parameter("g", _DEFAULT.g, "m/s2", "gravitational acceleration"),
        parameter("sr_eq", 0.0, "1", "slip at which the static equilibrium (Z_us = 0) is taken"),
        parameter("tol", DEFAULT_ONLINE_TOL_N, "N", "online P-LUT load tolerance before the bisection fallback"),
        parameter(
            "sinkage_rtol",
            EXACT_SINKAGE_RTOL,
            "1",
            "relative load residual |W - F_z| / F_z the accepted sinkage is refined to by Newton steps "
            "(a sinkage continuous in the load, which the iterative coupling needs); 0 keeps the P-LUT "
            "value within tol (thesis Appendix D)",
        ),
        parameter("V_x0", 0.0, "m/s", "initial wheel speed along the terrain"),
        parameter(
            "F_z_fixed",
            0.0,
            "N",
            "single wheel under this constant vertical load (Figs. 5.8-5.10; its weight "
            "down the slope is F_z_fixed sin(slope), the mass m_s + m_us); 0 = quarter car, load from "
            "Z_s and F_d (Eq. 5.24)",
        ),
        parameter(
            "v_stick",
            DEFAULT_CONTACT.v_stick_m_s,
            "m/s",
            "Karnopp stick band: below this body speed the soil "
            "holds the wheel while it can react the along-slope load",
        ),
        parameter(
            "dig_ratio",
            DEFAULT_CONTACT.dig_ratio,
            "1",
            "dig-in: depth excavated per metre of slip displacement at standstill (0 = off)",
        ),
        parameter("v_stuck", DEFAULT_CONTACT.v_stuck_m_s, "m/s", "a driven wheel slower than this is not advancing"),
        parameter("t_stuck_hold", DEFAULT_CONTACT.t_stuck_hold_s, "s", "not advancing for this long = stuck"),
        input_("Z_s", 0.0, "m", "sprung-mass displacement from static equilibrium"),
        input_("F_d", 0.0, "N", "damper force, positive when resisting extension"),
        input_("omega", 0.0, "rad/s", "wheel angular velocity"),
        input_("Z_r", 0.0, "m", "terrain height under the wheel"),
        output("Z_us", "m", "unsprung displacement from the static equilibrium on the soil"),
        output("Zdot_us", "m/s", "unsprung velocity (backward difference of Z_us)"),
        output("F_z", "N", "wheel-centre load pressed into the soil (Eq. 5.24)"),
        output("z0", "m", "sinkage (normal to the terrain)"),
        output("W", "N", "vertical soil reaction (rotated back from the slope)"),
        output("F_x", "N", "net longitudinal force along the slope (drawbar pull minus gravity component)"),
        output("V_x", "m/s", "wheel speed along the terrain (Eqs. 5.1, 5.21)"),
        output("V_slope", "m/s", "along-slope travel (body) speed, the speed the slip is taken from"),
        output("slip", "1", "slip ratio used over the last step (Eq. 5.3)"),
        output("torque", "N.m", "driving torque on the wheel"),
        output("n_fallback", "1", "number of P-LUT lookups that needed the bisection fallback"),
        output("z_dig", "m", "dig-in (excavation) depth below the static rut"),
        output("held", "1", "1 while the soil holds the body at rest (static hold)"),
        output("stuck", "1", "1 while the driven wheel has not advanced for t_stuck_hold"),
        output("t_stuck", "s", "simulation time at which the wheel first became stuck (-1: never)"),
    )

    def initialise(self) -> None:
        try:
            self.theta = check_slope(float(self.values["slope"]))
        except ValueError as exc:
            raise ParameterError("slope", f"|slope| <= {MAX_SLOPE_DEG:g} deg ({exc})", self.values["slope"]) from None
        params = QuarterCarParams(
            m_s=self.positive("m_s"), m_us=self.positive("m_us"), K_c=self.positive("K_c"), g=self.positive("g")
        )
        plut = soil_plut(self, codegen=bool(self.values["codegen"]))
        self.plut = plut
        v_stick = self.positive("v_stick")
        if v_stick >= V_EPS_M_S:
            raise ParameterError("v_stick", f"a speed below the slip regularisation {V_EPS_M_S} m/s", v_stick)
        dig = self.positive("dig_ratio", allow_zero=True)
        if dig > 0.1:
            raise ParameterError("dig_ratio", "a value in [0, 0.1]", dig)
        contact = ContactSettings(
            v_stick_m_s=v_stick,
            dig_ratio=dig,
            v_stuck_m_s=self.positive("v_stuck"),
            t_stuck_hold_s=self.positive("t_stuck_hold"),
        )
        self.F_fixed = self.positive("F_z_fixed", allow_zero=True)
        self.corner = TyreSoilCorner(
            plut,
            params,
            V0_m_s=self.finite("V_x0"),
            sr_eq=self.finite("sr_eq"),
            tol_N=self.positive("tol"),
            exact_rtol=self.positive("sinkage_rtol", allow_zero=True) or None,
            contact=contact,
            weight_N=self.F_fixed if self.F_fixed > 0.0 else None,
        )
        self.t0 = None
        self.n_fallback = 0
        eq = self.corner.vertical.equilibrium
        F0 = self.F_fixed if self.F_fixed > 0.0 else eq.F_z_static_N
        self.values.update(
            {
                "Z_us": 0.0,
                "Zdot_us": 0.0,
                "F_z": F0,
                "z0": eq.z_eq_m,
                "W": F0,
                "F_x": eq.Fx_N,
                "V_x": self.corner.V_x_m_s,
                "V_slope": self.corner.V_body_m_s,
                "slip": eq.sr,
                "torque": 0.0,
                "n_fallback": 0.0,
                "z_dig": 0.0,
                "held": 0.0,
                "stuck": 0.0,
                "t_stuck": -1.0,
            }
        )

    def step(self, t: float, dt: float) -> None:
        v = self.values
        if self.F_fixed > 0.0:
            out = self.corner.step(dt, float(v["omega"]), self.theta, F_z_N=self.F_fixed, Z_r_m=float(v["Z_r"]))
        else:
            out = self.corner.step(
                dt, float(v["omega"]), self.theta, Z_s_m=float(v["Z_s"]), F_d_N=float(v["F_d"]), Z_r_m=float(v["Z_r"])
            )
        self.n_fallback += int(out.fallback)
        if self.t0 is None:
            self.t0 = t
        v.update(
            {
                "Z_us": out.Z_us_m,
                "Zdot_us": out.Zdot_us_m_s,
                "F_z": out.F_z_N,
                "z0": out.z_m,
                "W": out.W_N,
                "F_x": out.Fx_N,
                "V_x": out.V_x_m_s,
                "V_slope": out.V_slope_m_s,
                "slip": out.sr,
                "torque": out.torque_Nm,
                "n_fallback": float(self.n_fallback),
                "z_dig": out.z_dig_m,
                "held": float(out.held),
                "stuck": float(out.stuck),
                "t_stuck": out.t_stuck_s + self.t0 if out.t_stuck_s >= 0.0 else -1.0,
            }
        )

    def get_internal_state(self) -> Any:
        return {"corner": self.corner.get_state(), "n_fallback": self.n_fallback, "t0": self.t0}

    def set_internal_state(self, state: Any) -> None:
        self.corner.set_state(state["corner"])
        self.n_fallback = int(state["n_fallback"])
        self.t0 = state.get("t0")
