"""Longitudinal wheel motion and slip (thesis Section 5.2, Eqs. 5.1–5.3, 5.21).

* Eq. 5.1: ``V_x(t) = F_x(t) / (m_s + m_us) * dt + V_x(t - 1)`` (explicit, force held over the step).
* Eq. 5.2: ``V_t = omega R_u``.
* Eq. 5.3: ``sr = (omega R_u - V_x) / (omega R_u)``.

Slip regularisation (documented choice): the denominator is ``max(|omega R_u|, v_eps)`` with
``v_eps = 0.01 m/s`` and the result is clipped to ``[sr_min, 1]`` with ``sr_min = -5`` (the lower
end of the P-LUT grid). Consequences: a stationary wheel (omega = 0, V_x = 0) has sr = 0; a locked
wheel sliding forwards (omega = 0, V_x > 0) saturates at sr_min instead of -infinity; a spinning
wheel with V_x = 0 has sr = 1 exactly; above ``omega R_u = v_eps`` the thesis formula is unchanged.

Angular-velocity profiles (Section 5.2, Fig. 5.1; the figure is lost, ramp durations are
parameters): profile 1 constant 20.8325 rad/s (~30 km/h with R_u = 0.4 m), profile 2 a ramp up to
20 rad/s, profile 3 a ramp down to 0.

Sloped terrain (Eq. 5.21): the velocity state follows Eq. 5.1 with the net along-slope force of
:func:`mr_cosim.components.terrain.slope.slope_wheel_forces`, and the wheel speed adds the sinkage motion along the
direction of travel, ``V_x = V_body + Zdot_x``. (Eq. 5.21 as printed adds ``Zdot_x`` to the
velocity recursion every step, which would integrate a velocity into a velocity; adding it to the
output keeps its intent without accumulating it.)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mr_cosim.components.terrain.plut import DEFAULT_ONLINE_TOL_N, EXACT_SINKAGE_RTOL, PLUT, exact_load_tol
from mr_cosim.components.terrain.slope import check_slope

if TYPE_CHECKING:
    from mr_cosim.components.terrain.longitudinal_contact import ContactSettings

__all__ = [
    "OMEGA_30KMH_RAD_S",
    "V_EPS_M_S",
    "SR_MIN",
    "tangential_velocity",
    "slip_ratio",
    "slip_ratio_scalar",
    "velocity_update",
    "omega_profile_constant",
    "omega_profile_ramp_up",
    "omega_profile_ramp_down",
    "OMEGA_PROFILES",
    "LongitudinalRun",
    "simulate_longitudinal",
]

#: Profile 1 angular velocity [rad/s] (~30 km/h at R_u = 0.4 m).
OMEGA_30KMH_RAD_S = 20.8325
#: Slip denominator floor [m/s].
V_EPS_M_S = 0.01
#: Lower slip bound (P-LUT grid start).
SR_MIN = -5.0


def tangential_velocity(omega_rad_s: ArrayLike, radius_m: float) -> NDArray[np.float64]:
    """V_t = omega R_u [m/s] (Eq. 5.2)."""
    return np.asarray(omega_rad_s, dtype=float) * float(radius_m)


def slip_ratio(
    omega_rad_s: ArrayLike,
    V_x_m_s: ArrayLike,
    radius_m: float,
    v_eps_m_s: float = V_EPS_M_S,
    sr_min: float = SR_MIN,
) -> NDArray[np.float64]:
    """Slip ratio (Eq. 5.3) regularised for omega -> 0 (module docstring); never NaN/inf."""
    if not v_eps_m_s > 0.0:
        raise ValueError(f"v_eps_m_s must be > 0 m/s, got {v_eps_m_s}")
    if not sr_min < 0.0:
        raise ValueError(f"sr_min must be < 0, got {sr_min}")
    vt = tangential_velocity(omega_rad_s, radius_m)
    v = np.asarray(V_x_m_s, dtype=float)
    if not (np.all(np.isfinite(vt)) and np.all(np.isfinite(v))):
        raise ValueError("omega_rad_s and V_x_m_s must be finite")
    return np.clip((vt - v) / np.maximum(np.abs(vt), v_eps_m_s), sr_min, 1.0)


def slip_ratio_scalar(
    omega_rad_s: float,
    V_x_m_s: float,
    radius_m: float,
    v_eps_m_s: float = V_EPS_M_S,
    sr_min: float = SR_MIN,
) -> float:
    """:func:`slip_ratio` (Eq. 5.3) for one wheel in plain floats: the same IEEE operations, so
    the same value, without numpy's per-call cost on scalars (about 45 us -> 1 us)."""
    if not v_eps_m_s > 0.0:
        raise ValueError(f"v_eps_m_s must be > 0 m/s, got {v_eps_m_s}")
    if not sr_min < 0.0:
        raise ValueError(f"sr_min must be < 0, got {sr_min}")
    vt = float(omega_rad_s) * float(radius_m)
    v = float(V_x_m_s)
    if not (math.isfinite(vt) and math.isfinite(v)):
        raise ValueError("omega_rad_s and V_x_m_s must be finite")
    sr = (vt - v) / max(abs(vt), v_eps_m_s)
    return min(max(sr, sr_min), 1.0)


def velocity_update(V_prev_m_s: float, F_x_N: float, mass_kg: float, dt_s: float) -> float:
    """Eq. 5.1: V_x(t) = F_x / m * dt + V_x(t-1) [m/s]."""
    return float(F_x_N) / float(mass_kg) * float(dt_s) + float(V_prev_m_s)


def omega_profile_constant(t_s: ArrayLike, omega_rad_s: float = OMEGA_30KMH_RAD_S) -> NDArray[np.float64]:
    """Profile 1: constant angular velocity [rad/s]."""
    return np.full_like(np.asarray(t_s, dtype=float), float(omega_rad_s))


def omega_profile_ramp_up(
    t_s: ArrayLike, omega_end_rad_s: float = 20.0, ramp_s: float = 20.0, t_start_s: float = 0.0
) -> NDArray[np.float64]:
    """Profile 2: linear ramp from 0 to ``omega_end`` over ``ramp_s`` [rad/s]."""
    if ramp_s <= 0.0:
        raise ValueError(f"ramp_s must be > 0 s, got {ramp_s}")
    t = np.asarray(t_s, dtype=float)
    return float(omega_end_rad_s) * np.clip((t - t_start_s) / ramp_s, 0.0, 1.0)


def omega_profile_ramp_down(
    t_s: ArrayLike, omega_start_rad_s: float = OMEGA_30KMH_RAD_S, ramp_s: float = 20.0, t_start_s: float = 0.0
) -> NDArray[np.float64]:
    """Profile 3: linear ramp from ``omega_start`` down to 0 over ``ramp_s`` [rad/s]."""
    if ramp_s <= 0.0:
        raise ValueError(f"ramp_s must be > 0 s, got {ramp_s}")
    t = np.asarray(t_s, dtype=float)
    return float(omega_start_rad_s) * (1.0 - np.clip((t - t_start_s) / ramp_s, 0.0, 1.0))


OMEGA_PROFILES: dict[int, Callable[..., NDArray[np.float64]]] = {
    1: omega_profile_constant,
    2: omega_profile_ramp_up,
    3: omega_profile_ramp_down,
}


@dataclass(frozen=True)
class LongitudinalRun:
    """Time series of :func:`simulate_longitudinal` (arrays of length n_steps + 1)."""

    t_s: NDArray[np.float64]
    omega_rad_s: NDArray[np.float64]
    V_x_m_s: NDArray[np.float64]
    """wheel speed along the terrain [m/s] (Eq. 5.1 / 5.21)"""
    sr: NDArray[np.float64]
    Fx_N: NDArray[np.float64]
    """net longitudinal force used in the update [N]"""
    z_m: NDArray[np.float64]
    W_N: NDArray[np.float64]
    """vertical soil reaction (rotated back on a slope) [N]"""
    fallbacks: int
    """P-LUT fallback count during the run"""

    def time_to_reach(self, speed_m_s: float) -> float:
        """First time [s] at which V_x >= speed (``inf`` if never)."""
        idx = np.flatnonzero(self.V_x_m_s >= speed_m_s)
        return float(self.t_s[idx[0]]) if idx.size else math.inf


def simulate_longitudinal(
    plut: PLUT,
    F_z_N: float,
    omega_fn: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    t_end_s: float = 20.0,
    dt_s: float = 1e-3,
    V0_m_s: float = 0.0,
    mass_kg: float = 561.0 + 35.0,
    theta_rad: float | None = None,
    tol_N: float = DEFAULT_ONLINE_TOL_N,
    contact: ContactSettings | None = None,
    exact_rtol: float | None = EXACT_SINKAGE_RTOL,
) -> LongitudinalRun:
    """Single wheel under a constant vertical load and a prescribed omega(t) (Figs. 5.8–5.10).

    Flat terrain (``theta_rad=None``) uses the P-LUT forces and Eq. 5.1; a slope rotates the load
    (Section 5.6) and reports the wheel speed of Eq. 5.21. Slip is Eq. 5.3 (regularised) in the travel
    frame, evaluated from the along-slope body speed of the previous step
    (:mod:`mr_cosim.components.terrain.longitudinal_contact`).

    Args:
        plut: P-LUT of the soil/wheel.
        F_z_N: wheel-centre vertical load [N] (4000 N in Figs. 5.8–5.10).
        omega_fn: angular velocity profile, ``omega_fn(t_array) -> omega [rad/s]``.
        t_end_s, dt_s: duration and step [s].
        V0_m_s: initial wheel speed [m/s].
        mass_kg: m_s + m_us [kg] (Eq. 5.1; Table 4.1 default 596 kg).
        theta_rad: slope (|theta| <= 10 deg), ``None`` for the flat model.
        tol_N: P-LUT online tolerance [N].
        exact_rtol: relative load residual the sinkage is refined to (``None``: the P-LUT value
            within ``tol_N``), as the TyreSoil corner does.
        contact: :class:`mr_cosim.components.terrain.longitudinal_contact.ContactSettings` (travel direction, static
            hold, dig-in); default ``DEFAULT_CONTACT``.

    The along-slope gravity is ``F_z sin theta``: the single wheel's weight is the load it carries.
    """
    if not (dt_s > 0.0 and t_end_s > 0.0):
        raise ValueError(f"dt_s and t_end_s must be > 0 s, got dt_s={dt_s}, t_end_s={t_end_s}")
    if not mass_kg > 0.0:
        raise ValueError(f"mass_kg must be > 0 kg, got {mass_kg}")
    th = None if theta_rad is None else check_slope(theta_rad)
    n = int(round(t_end_s / dt_s))
    t = np.arange(n + 1) * dt_s
    om = np.asarray(omega_fn(t), dtype=float)
    if om.shape != t.shape or not np.all(np.isfinite(om)):
        raise ValueError("omega_fn must return finite angular velocities, one per time sample")
    from mr_cosim.components.terrain.longitudinal_contact import DEFAULT_CONTACT, LongitudinalContact, travel_slip

    R = plut.wheel.radius_m
    V = np.empty(n + 1)
    sr = np.empty(n + 1)
    Fx = np.empty(n + 1)
    z = np.empty(n + 1)
    W = np.empty(n + 1)
    f0 = plut.fallback_count
    lon = LongitudinalContact(plut, DEFAULT_CONTACT if contact is None else contact, float(V0_m_s), tol_N)
    v_wheel = float(V0_m_s)
    z_prev: float | None = None
    c, sin_th = (1.0, 0.0) if th is None else (math.cos(th), math.sin(th))
    F_par = float(F_z_N) * sin_th  # the single wheel's weight is its load
    F_n = float(F_z_N) * c
    for k in range(n + 1):
        V[k] = v_wheel
        v_slip = lon.V_body_m_s if abs(lon.V_body_m_s) >= lon.settings.v_stick_m_s else 0.0
        s, d = travel_slip(om[k], v_slip, R)
        sr[k] = s
        ws = plut.evaluate_scalar(F_n, s, tol_N, exact_load_tol(exact_rtol, F_n))
        step = lon.advance(dt_s, float(om[k]), F_n, F_par, mass_kg, ws, s, v_slip)  # Eq. 5.1 + hold
        zk = ws.z_m
        Fx[k], z[k] = step.Fx_net_N, zk
        W[k] = ws.W_N if th is None else ws.W_N * c + step.Fx_soil_N * sin_th
        if th is None:
            v_wheel = step.V_body_m_s
        else:
            zdot = 0.0 if z_prev is None else (zk - z_prev) / dt_s
            v_wheel = step.V_body_m_s + zdot * sin_th  # Eq. 5.21 (non-accumulating form)
        z_prev = zk
    return LongitudinalRun(t, om, V, sr, Fx, z, W, plut.fallback_count - f0)
