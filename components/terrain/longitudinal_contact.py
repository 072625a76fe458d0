"""Longitudinal wheel–soil contact in both travel directions, with static hold, dig-in and a stuck flag.

Thesis Sections 5.2, 5.3 and 5.6 (Eqs. 5.1, 5.3, 5.13, 5.18 intent); the rigid-wheel forces come from
the P-LUT (:mod:`mr_cosim.components.terrain.plut`), which describes a wheel travelling *forwards*.

1. **Travel frame.** The Wong–Reece model is evaluated in the frame of the actual direction of
   travel ``d = sign(V)`` (``sign(omega)`` at ``V = 0``): ``V' = |V|``, ``omega' = d omega`` and the slip
   of Eq. 5.3 ``sr = (omega' R - V') / max(omega' R, v_eps)`` clipped to [-5, 1] (driving and braking;
   a wheel turning against its travel skids at least as hard as a locked one, hence the
   ``max(omega' R, v_eps)``: continuous in omega and V, equal to the thesis formula whenever
   ``omega' R >= v_eps``). The drawbar pull and torque are mapped back with ``d``: the contact
   patch, the compaction resistance (``-p sin theta`` of Eq. 5.13) and the bulldozing resistance
   sit on the side the wheel travels towards and always oppose the motion. ``(omega, V) ->
   (-omega, -V)`` mirrors every force exactly.
2. **Static hold / stick–slip (Karnopp 1985).** The travel-frame force jumps at ``V = 0`` (the
   contact moves from the front to the rear of the wheel). Following Karnopp's stick–slip model
   (D. Karnopp, "Computer simulation of stick-slip friction in mechanical dynamic systems",
   J. Dyn. Syst. Meas. Control 107 (1985) 100–103) the body velocity is held at exactly zero while
   ``|V| < v_stick`` and the net along-slope force is inside the band the soil can react,
   ``F(+v_stick) - F_par <= 0 <= F(-v_stick) - F_par`` (soil force evaluated at the band edges);
   otherwise the wheel breaks away with the force at the edge it leaves through. A step that
   carries the velocity through zero stops at zero (the next step decides stick or reversal), so
   the 1 ms explicit update neither chatters nor injects energy: in stick the velocity, hence the
   power of every force, is zero; the zero-crossing stop only removes kinetic energy.
3. **Dig-in.** A wheel whose surface slips over the soil excavates it (slip sinkage as soil
   transport, Lyasko 2010, "Slip sinkage effect in soil–vehicle mechanics", J. Terramechanics 47,
   21–31). Rate form: the excavation depth ``z_dig`` below the static rut grows with the slip
   velocity and is left behind as the wheel travels over one contact length ``L = R sin theta_0``::

       dz_dig/dt = kappa |omega R - V| - (|V| / L) z_dig,        0 <= z + z_dig <= R

   (``kappa`` = depth excavated per metre of slip displacement at standstill; a travelling wheel
   keeps ``z_dig = kappa |omega R - V| L / |V|``, millimetres, while one spinning in place digs
   down at ``kappa omega R``). The static slip sinkage at a steady slip is already in the P-LUT
   (Eq. 5.6's ``theta_M(sr)``); ``z_dig`` adds the progressive part. The wheel centre drops by
   ``z_dig`` (the surface under it is lowered) and the wall of the hole in front of it resists
   leaving it with the Rankine passive earth pressure of a Mohr–Coulomb soil,
   ``R_b = b (gamma z_dig^2 K_p / 2 + 2 c z_dig sqrt(K_p))``, ``K_p = tan^2(45 deg + phi/2)``
   (Wong, *Theory of Ground Vehicles*, 4th ed., 2008, Ch. 2, passive failure and bulldozing).
4. **Stuck.** The wheel is *stuck* once it has been driven (``|omega R| > v_drive``) with the body
   slower than ``v_stuck`` for ``t_stuck_hold`` without a break; the time the stuck interval began is
   latched (:attr:`LongitudinalContact.t_stuck_s`, ``-1`` while never stuck).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

from mr_cosim.components.terrain.plut import DEFAULT_ONLINE_TOL_N, PLUT, WheelState
from mr_cosim.components.terrain.soil import Soil
from mr_cosim.components.terrain.wheel_longitudinal import SR_MIN, V_EPS_M_S

__all__ = [
    "ContactSettings",
    "DEFAULT_CONTACT",
    "travel_slip",
    "rut_wall_resistance_N",
    "ContactStep",
    "LongitudinalContact",
    "DEFAULT_RHO_KG_M3",
]

#: Bulk density used for the rut-wall resistance when the soil gives none [kg/m^3].
DEFAULT_RHO_KG_M3 = 1500.0


@dataclass(frozen=True)
class ContactSettings:
    """Parameters of :class:`LongitudinalContact` (module docstring).

    Attributes:
        v_stick_m_s: Karnopp stick band half-width [m/s] (below the slip regularisation ``v_eps``).
        dig_ratio: ``kappa`` [-], depth excavated per metre of slip displacement at standstill;
            0 switches dig-in off.
        v_stuck_m_s: body speed below which a driven wheel counts as not advancing [m/s].
        t_stuck_hold_s: how long that must last before the wheel is flagged stuck [s].
        v_drive_m_s: wheel surface speed ``|omega R|`` above which the wheel counts as driven [m/s].
    """

    v_stick_m_s: float = 1e-3
    dig_ratio: float = 1e-3
    v_stuck_m_s: float = 0.05
    t_stuck_hold_s: float = 1.0
    v_drive_m_s: float = 0.1

    def __post_init__(self) -> None:
        for name in ("v_stick_m_s", "v_stuck_m_s", "t_stuck_hold_s", "v_drive_m_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"ContactSettings.{name} must be a finite value > 0, got {v!r}")
        if not (math.isfinite(self.dig_ratio) and 0.0 <= self.dig_ratio <= 0.1):
            raise ValueError(f"ContactSettings.dig_ratio must be in [0, 0.1], got {self.dig_ratio!r}")
        if self.v_stick_m_s >= V_EPS_M_S:
            raise ValueError(
                f"ContactSettings.v_stick_m_s must be below the slip regularisation "
                f"{V_EPS_M_S} m/s, got {self.v_stick_m_s!r}"
            )


DEFAULT_CONTACT = ContactSettings()


def travel_slip(
    omega_rad_s: float, V_m_s: float, radius_m: float, v_eps_m_s: float = V_EPS_M_S, sr_min: float = SR_MIN
) -> tuple[float, float]:
    """(sr, d): slip of Eq. 5.3 in the travel frame and the travel direction d = +-1 (module docstring)."""
    w, v = float(omega_rad_s), float(V_m_s)
    if not (math.isfinite(w) and math.isfinite(v)):
        raise ValueError(f"omega_rad_s and V_m_s must be finite, got {omega_rad_s!r}, {V_m_s!r}")
    d = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else (-1.0 if w < 0.0 else 1.0))
    vt = d * w * float(radius_m)
    sr = (vt - d * v) / max(vt, v_eps_m_s)
    return min(max(sr, sr_min), 1.0), d


def rut_wall_resistance_N(soil: Soil, width_m: float, depth_m: float, g: float = 9.81) -> float:
    """Rankine passive resistance of a soil wall of height ``depth_m`` across the wheel width [N]."""
    h = max(float(depth_m), 0.0)
    if h == 0.0:
        return 0.0
    kp = math.tan(math.pi / 4.0 + soil.phi_rad / 2.0) ** 2
    rho = soil.rho_kg_m3 if soil.rho_kg_m3 is not None else DEFAULT_RHO_KG_M3
    return float(width_m) * (0.5 * rho * g * h * h * kp + 2.0 * soil.c_Pa * h * math.sqrt(kp))


class ContactStep(NamedTuple):
    """One :meth:`LongitudinalContact.advance` (forces along the terrain, + = forwards)."""

    Fx_net_N: float
    """net along-slope force on the corner: soil tangential force minus F_par [N]"""
    Fx_soil_N: float
    """soil tangential force (drawbar pull, or the static reaction while held) [N]"""
    V_body_m_s: float
    """body speed after the step [m/s]"""
    held: bool
    """Karnopp stick: the body is held at V = 0"""
    z_dig_m: float
    """excavation depth after the step [m]"""
    rut_resistance_N: float
    """rut-wall resistance magnitude used [N]"""
    stuck: bool
    t_stuck_s: float


@dataclass
class LongitudinalContact:
    """Direction-aware longitudinal contact state of one wheel (module docstring).

    Args:
        plut: P-LUT of the soil/wheel (forward-travel forces).
        settings: :class:`ContactSettings`.
        V0_m_s: initial body speed [m/s].
        tol_N: online P-LUT tolerance [N].
        g: gravitational acceleration for the rut-wall weight term [m/s^2].
    """

    plut: PLUT
    settings: ContactSettings = DEFAULT_CONTACT
    V0_m_s: float = 0.0
    tol_N: float = DEFAULT_ONLINE_TOL_N
    g: float = 9.81

    def __post_init__(self) -> None:
        if not isinstance(self.plut, PLUT):
            raise TypeError(f"plut must be a mr_cosim.components.terrain.plut.PLUT, got {type(self.plut).__name__}")
        if not isinstance(self.settings, ContactSettings):
            raise TypeError(f"settings must be a ContactSettings, got {type(self.settings).__name__}")
        self.reset()

    def reset(self) -> None:
        self.V_body_m_s = float(self.V0_m_s)
        self.z_dig_m = 0.0
        self.time_s = 0.0
        self.slow_since_s: float | None = None
        self.stuck = False
        self.t_stuck_s = -1.0

    def get_state(self) -> dict[str, Any]:
        return {
            "V_body_m_s": self.V_body_m_s,
            "z_dig_m": self.z_dig_m,
            "time_s": self.time_s,
            "slow_since_s": self.slow_since_s,
            "stuck": self.stuck,
            "t_stuck_s": self.t_stuck_s,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.V_body_m_s = float(state["V_body_m_s"])
        self.z_dig_m = float(state["z_dig_m"])
        self.time_s = float(state["time_s"])
        self.slow_since_s = None if state["slow_since_s"] is None else float(state["slow_since_s"])
        self.stuck = bool(state["stuck"])
        self.t_stuck_s = float(state["t_stuck_s"])

    # ------------------------------------------------------------------ forces
    def soil_force(self, F_n_N: float, omega_rad_s: float, V_m_s: float) -> tuple[float, float, WheelState]:
        """(soil tangential force [N], sr, P-LUT state) at speed V in the travel frame (point 1)."""
        sr, d = travel_slip(omega_rad_s, V_m_s, self.plut.wheel.radius_m)
        ws = self.plut.evaluate_scalar(F_n_N, sr, self.tol_N)
        return d * ws.Fx_N, sr, ws

    def rut_resistance_N(self) -> float:
        """Rankine resistance of the wall of the dug hole [N] (point 3)."""
        return rut_wall_resistance_N(self.plut.soil, self.plut.wheel.width_m, self.z_dig_m, self.g)

    # ------------------------------------------------------------------- step
    def advance(
        self,
        dt_s: float,
        omega_rad_s: float,
        F_n_N: float,
        F_par_N: float,
        mass_kg: float,
        ws: WheelState,
        sr: float,
        V_slip_m_s: float | None = None,
    ) -> ContactStep:
        """Advance the body speed, the dig-in depth and the stuck flag over ``dt_s``.

        Args:
            dt_s: step [s].
            omega_rad_s: wheel angular velocity held over the step [rad/s].
            F_n_N: load normal to the terrain [N] (0 = lifted off: no soil force).
            F_par_N: along-slope gravity on the corner, positive downslope for uphill travel [N].
            mass_kg: longitudinal mass (Eq. 5.1) [kg].
            ws, sr: P-LUT state and slip at the start of the step (from :meth:`soil_force`, or any
                caller that evaluated the table at the same speed).
            V_slip_m_s: speed the slip was taken from (default the body speed); it decides the
                travel direction of ``ws``.
        """
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
        st = self.settings
        V = self.V_body_m_s
        Vs = V if V_slip_m_s is None else float(V_slip_m_s)
        R = self.plut.wheel.radius_m
        Rb = self.rut_resistance_N() if F_n_N > 0.0 else 0.0
        held = False
        if F_n_N <= 0.0:
            Fs = 0.0
            Fnet = -F_par_N
            V_new = V + Fnet / mass_kg * dt_s
        elif abs(V) < st.v_stick_m_s:
            # Karnopp: soil force at both edges of the stick band
            Fp = self.soil_force(F_n_N, omega_rad_s, st.v_stick_m_s)[0] - Rb - F_par_N
            Fm = self.soil_force(F_n_N, omega_rad_s, -st.v_stick_m_s)[0] + Rb - F_par_N
            if Fp <= 0.0 <= Fm:
                held, Fnet, Fs, V_new = True, 0.0, F_par_N, 0.0
            else:
                Fnet = Fp if Fp > 0.0 else Fm
                Fs = Fnet + F_par_N
                V_new = V + Fnet / mass_kg * dt_s
        else:
            _, d = travel_slip(omega_rad_s, Vs, R)
            Fs = d * ws.Fx_N - math.copysign(Rb, V)
            Fnet = Fs - F_par_N
            V_new = V + Fnet / mass_kg * dt_s
            if V_new * V < 0.0:
                V_new = 0.0  # through zero: stop there, the next step decides stick or reversal
        # dig-in (exact for the step with the speeds held)
        kappa = st.dig_ratio
        if kappa > 0.0 and F_n_N > 0.0:
            vj = abs(omega_rad_s * R - V)
            z_tot = min(max(ws.z_m + self.z_dig_m, 0.0), R)
            L = max(R * math.sin(math.acos(1.0 - z_tot / R)), 1e-3)
            rate = abs(V) / L
            if rate > 0.0:
                z_inf = kappa * vj / rate
                self.z_dig_m = z_inf + (self.z_dig_m - z_inf) * math.exp(-rate * dt_s)
            else:
                self.z_dig_m += kappa * vj * dt_s
            self.z_dig_m = min(max(self.z_dig_m, 0.0), max(R - ws.z_m, 0.0))
        # stuck detection
        t0 = self.time_s
        self.time_s = t0 + dt_s
        driven = abs(omega_rad_s * R) > st.v_drive_m_s
        if driven and abs(V_new) < st.v_stuck_m_s:
            if self.slow_since_s is None:
                self.slow_since_s = t0
            self.stuck = self.time_s - self.slow_since_s >= st.t_stuck_hold_s - 1e-12
            if self.stuck and self.t_stuck_s < 0.0:
                self.t_stuck_s = self.slow_since_s
        else:
            self.slow_since_s = None
            self.stuck = False
        self.V_body_m_s = V_new
        return ContactStep(Fnet, Fs, V_new, held, self.z_dig_m, Rb, self.stuck, self.t_stuck_s)
