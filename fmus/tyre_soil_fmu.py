"""TyreSoil FMU: rigid wheel on soft soil with the P-LUT and a gentle slope (thesis Ch. 5).

Replaces the Wheel FMU in the off-road quarter car (Section 5.7.1).  Per communication step,
with the inputs held:

1. slip ``sr`` from the wheel's angular velocity ``omega`` and the wheel speed ``V_x`` at the
   start of the step (Eq. 5.3, regularised for omega -> 0, :mod:`components.wheel_longitudinal`);
2. wheel-centre load ``F_z = (m_s + m_us) g - K_c (Z_s - Z_us) - F_d`` (Eq. 5.24) with the
   unsprung height from the P-LUT sinkage ``Z_us = Z_r - (z(F_z, sr) - z_eq)``: the algebraic
   loop is solved inside the step (:class:`components.offroad_quarter_car.QuasiStaticUnsprung`),
   ``Zdot_us`` is its backward difference;
3. forces on the slope ``slope`` (|slope| <= 10 deg, Section 5.6,
   :func:`components.slope.slope_wheel_forces`): drawbar pull along the slope minus the gravity
   component, soil reaction rotated back to the vertical;
4. speed update ``V_x <- V_x + F_x / (m_s + m_us) dt`` (Eq. 5.1) plus the along-travel sinkage
   rate ``zdot sin(slope)`` (Eq. 5.21).

The vertical quasi-static coupling uses the flat P-LUT at the vertical load (Section 5.7.1 is
stated for flat ground; cos(slope) >= 0.985 within the 10 deg limit); the slope acts on the
longitudinal forces and speed.  At slope = 0 everything is exactly the flat model.

The P-LUT comes from ``plut_file`` (a ``.npz`` written by ``cosim.datafiles.save_plut``, a name
shipped in resources/data or an absolute path) or, when it is empty, is generated at
initialisation for the chosen soil on a coarse grid (loads of Section 5.5, slips -1 ... 0.99 in
steps of 0.05; a few seconds, cached per process).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from components.offroad_quarter_car import QuasiStaticUnsprung
from components.plut import DEFAULT_ONLINE_TOL_N, PLUT, generate_plut
from components.quarter_car import QuarterCarParams
from components.slope import MAX_SLOPE_DEG, check_slope, slope_wheel_forces
from components.soil import get_soil, soil_names
from components.wheel_longitudinal import slip_ratio, velocity_update
from cosim.datafiles import load_plut
from fmus.slave_base import ParameterError, SubsystemSlave
from fmus.variables import input_, output, parameter

_DEFAULT = QuarterCarParams()
#: Slip grid of the P-LUT generated when no file is given.
COARSE_SLIPS = np.round(np.arange(-1.0, 0.99 + 1e-9, 0.05), 10)
_GENERATED: dict[str, PLUT] = {}


def generated_plut(soil_name: str) -> PLUT:
    """Coarse P-LUT for a catalogue soil, generated once per process."""
    if soil_name not in _GENERATED:
        _GENERATED[soil_name] = generate_plut(get_soil(soil_name), slips=COARSE_SLIPS, workers=1, progress=False)
    return _GENERATED[soil_name]


class TyreSoil(SubsystemSlave):
    """Rigid wheel on soft soil: P-LUT sinkage, drawbar pull, slope, longitudinal speed."""

    DESCRIPTION = "Rigid wheel on soft soil with P-LUT sinkage, slope and longitudinal motion (thesis Ch. 5)"
    VARIABLES = (
        parameter("soil", "dry_sand", "1", f"soil of the catalogue, one of {', '.join(soil_names())}", type="String"),
        parameter("plut_file", "", "1", "P-LUT file (.npz): name in resources/data or absolute path; "
                  "empty = generate a coarse table for the soil at initialisation", type="String"),
        parameter("slope", 0.0, "rad", f"terrain slope along the travel, uphill positive, |slope| <= {MAX_SLOPE_DEG:g} deg"),
        parameter("m_s", _DEFAULT.m_s, "kg", "sprung (quarter body) mass, Table 4.1"),
        parameter("m_us", _DEFAULT.m_us, "kg", "unsprung (wheel) mass, Table 4.1"),
        parameter("K_c", _DEFAULT.K_c, "N/m", "suspension spring stiffness, Table 4.1"),
        parameter("g", _DEFAULT.g, "m/s2", "gravitational acceleration"),
        parameter("sr_eq", 0.0, "1", "slip at which the static equilibrium (Z_us = 0) is taken"),
        parameter("tol", DEFAULT_ONLINE_TOL_N, "N", "online P-LUT load tolerance before the bisection fallback"),
        parameter("V_x0", 0.0, "m/s", "initial wheel speed along the terrain"),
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
        output("slip", "1", "slip ratio used over the last step (Eq. 5.3)"),
        output("torque", "N.m", "driving torque on the wheel"),
        output("n_fallback", "1", "number of P-LUT lookups that needed the bisection fallback"),
    )

    def initialise(self) -> None:
        soil_name = str(self.values["soil"])
        if soil_name not in soil_names():
            raise ParameterError("soil", f"one of {list(soil_names())}", soil_name)
        try:
            self.theta = check_slope(float(self.values["slope"]))
        except ValueError as exc:
            raise ParameterError("slope", f"|slope| <= {MAX_SLOPE_DEG:g} deg ({exc})", self.values["slope"]) from None
        params = QuarterCarParams(m_s=self.positive("m_s"), m_us=self.positive("m_us"), K_c=self.positive("K_c"),
                                  g=self.positive("g"))
        tol = self.positive("tol")
        if str(self.values["plut_file"]):
            path = self.data_file("plut_file")
            try:
                plut = load_plut(path, expected_soil=soil_name)
            except (OSError, ValueError) as exc:
                raise ParameterError("plut_file", f"a P-LUT file for soil {soil_name!r} ({exc})", path) from None
        else:
            plut = generated_plut(soil_name)
        self.plut = plut
        self.radius = plut.wheel.radius_m
        self.mass = params.m_s + params.m_us
        self.unsprung = QuasiStaticUnsprung(plut, params, sr_eq=self.finite("sr_eq"), tol_N=tol)
        self.tol = tol
        self.v_body = self.finite("V_x0")
        self.v_wheel = self.v_body
        self.z_prev: float | None = None
        self.fallback0 = plut.fallback_count
        self.n_fallback = 0
        eq = self.unsprung.equilibrium
        self.values.update({"Z_us": 0.0, "Zdot_us": 0.0, "F_z": eq.F_z_static_N, "z0": eq.z_eq_m,
                            "W": eq.F_z_static_N, "F_x": eq.Fx_N, "V_x": self.v_wheel, "slip": eq.sr,
                            "torque": 0.0, "n_fallback": 0.0})

    def step(self, t: float, dt: float) -> None:
        v = self.values
        sr = float(slip_ratio(float(v["omega"]), self.v_wheel, self.radius))
        before = self.plut.fallback_count
        us = self.unsprung.step_coupled(float(v["Z_s"]), float(v["F_d"]), sr, dt, float(v["Z_r"]))
        if us.F_z_N > 0.0:
            sf = slope_wheel_forces(self.plut, us.F_z_N, sr, self.theta, self.tol)
            fx, z, w, torque = sf.Fx_net_N, sf.z_m, sf.W_vertical_N, sf.torque_Nm
        else:  # lift-off: no soil contact
            fx, z, w, torque = 0.0, 0.0, 0.0, 0.0
        self.n_fallback += self.plut.fallback_count - before
        self.v_body = velocity_update(self.v_body, fx, self.mass, dt)  # Eq. 5.1
        zdot = 0.0 if self.z_prev is None else (z - self.z_prev) / dt
        self.v_wheel = self.v_body + zdot * math.sin(self.theta)  # Eq. 5.21
        self.z_prev = z
        v.update({"Z_us": us.Z_us_m, "Zdot_us": us.Zdot_us_m_s, "F_z": us.F_z_N, "z0": z, "W": w, "F_x": fx,
                  "V_x": self.v_wheel, "slip": sr, "torque": torque, "n_fallback": float(self.n_fallback)})

    def get_internal_state(self) -> Any:
        return {"unsprung": self.unsprung.get_state(), "v_body": self.v_body, "v_wheel": self.v_wheel,
                "z_prev": self.z_prev, "n_fallback": self.n_fallback}

    def set_internal_state(self, state: Any) -> None:
        self.unsprung.set_state(dict(state["unsprung"]))
        self.v_body = float(state["v_body"])
        self.v_wheel = float(state["v_wheel"])
        self.z_prev = None if state["z_prev"] is None else float(state["z_prev"])
        self.n_fallback = int(state["n_fallback"])
