"""Rigid wheel on gently sloped soft soil, |theta| <= 10 deg (thesis Section 5.6, Eqs. 5.14–5.21).

Eqs. 5.14–5.21 are inconsistent as printed (e.g. Eq. 5.15 makes the parallel component larger
than the load itself); their stated intent is implemented here (docs/models.md §8, correction 5):

1. Rotate the wheel-centre load ``F_z`` (vertical, ground frame GIRF) into the sloped terrain
   frame (STRF): normal ``F_n = F_z cos theta``, parallel ``F_par = F_z sin theta``
   (downslope-pointing gravity component for an uphill ``theta > 0``).
2. Solve the sinkage for the normal component (P-LUT or bisection) and evaluate the flat
   rigid-wheel model there: soil normal reaction ``W_n = W(z)`` and drawbar pull along the slope
   ``F_x1`` (Eq. 5.13).
3. Subtract the gravity component along the slope from the drawbar pull:
   ``F_x = F_x1 - F_par`` — the net along-slope force driving the wheel (Eq. 5.18's intent: uphill
   loses thrust, downhill gains it).
4. Rotate the soil reaction back to the ground frame for the vertical reaction
   ``W = W_n cos theta + F_x1 sin theta`` (Eq. 5.17's intent) and the horizontal component
   ``F_X = F_x1 cos theta - W_n sin theta``.
5. The sinkage is normal to the slope, so its rate has a component in the direction of travel,
   ``Zdot_x = zdot sin theta`` (Eqs. 5.19/5.20: ``Z_x = z cos(phi)`` with ``phi = 90 deg -/+ theta``
   for both signs). It enters the wheel speed (Eq. 5.21), see
   :func:`mr_cosim.components.terrain.wheel_longitudinal.simulate_longitudinal`.

Sign convention: ``theta > 0`` is uphill in the direction of travel. At ``theta = 0`` every
expression reduces exactly (bit for bit) to the flat model because cos 0 = 1 and sin 0 = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from mr_cosim.components.terrain.plut import DEFAULT_ONLINE_TOL_N, PLUT

__all__ = [
    "MAX_SLOPE_DEG",
    "MAX_SLOPE_RAD",
    "check_slope",
    "slope_load_components",
    "SlopeForces",
    "slope_wheel_forces",
    "sinkage_rate_along_travel",
]

#: Largest slope magnitude the method is defined for (Section 5.6: "gently sloping").
MAX_SLOPE_DEG = 10.0
MAX_SLOPE_RAD = math.radians(MAX_SLOPE_DEG)


def check_slope(theta_rad: float) -> float:
    """Return ``theta_rad`` as float, refusing |theta| > 10 deg or non-finite values."""
    th = float(theta_rad)
    if not math.isfinite(th):
        raise ValueError(f"slope theta_rad must be finite, got {theta_rad!r}")
    if abs(th) > MAX_SLOPE_RAD * (1.0 + 1e-12):
        raise ValueError(
            f"slope theta_rad = {th:.6g} rad ({math.degrees(th):.3g} deg) is outside the gentle-slope "
            f"range |theta| <= {MAX_SLOPE_DEG:g} deg of the sloped-terrain model (Section 5.6)"
        )
    return th


def slope_load_components(F_z_N: float, theta_rad: float) -> tuple[float, float]:
    """(F_n, F_par) [N]: wheel-centre load rotated into the sloped frame (Eqs. 5.14/5.15 intent)."""
    th = check_slope(theta_rad)
    F = float(F_z_N)
    return F * math.cos(th), F * math.sin(th)


class SlopeForces(NamedTuple):
    """Wheel forces on a slope (all [N] except z)."""

    z_m: float
    """sinkage normal to the slope [m]"""
    F_normal_N: float
    """load component normal to the slope"""
    F_parallel_N: float
    """load (gravity) component along the slope, positive downslope for uphill travel"""
    Fx_slope_N: float
    """drawbar pull along the slope from the flat model at the normal load (F_x1)"""
    Fx_net_N: float
    """net along-slope force F_x1 - F_par (drives the longitudinal motion)"""
    W_vertical_N: float
    """soil reaction rotated back to the vertical (Eq. 5.17 intent)"""
    Fx_horizontal_N: float
    """soil reaction rotated back to the horizontal"""
    torque_Nm: float
    """driving torque [N m]"""
    fallback: bool
    """P-LUT bisection fallback ran"""
    status: int
    """mr_cosim.components.terrain.sinkage status code"""


def slope_wheel_forces(
    plut: PLUT,
    F_z_N: float,
    sr: float,
    theta_rad: float,
    tol_N: float = DEFAULT_ONLINE_TOL_N,
) -> SlopeForces:
    """Forces of the rigid wheel on a slope from the P-LUT (steps 1–4 of the module docstring)."""
    th = check_slope(theta_rad)
    c, s = math.cos(th), math.sin(th)
    F = float(F_z_N)
    Fn, Fpar = F * c, F * s
    ws = plut.evaluate_scalar(Fn, sr, tol_N)
    Fx1, Wn = ws.Fx_N, ws.W_N
    return SlopeForces(
        z_m=ws.z_m,
        F_normal_N=Fn,
        F_parallel_N=Fpar,
        Fx_slope_N=Fx1,
        Fx_net_N=Fx1 - Fpar,
        W_vertical_N=Wn * c + Fx1 * s,
        Fx_horizontal_N=Fx1 * c - Wn * s,
        torque_Nm=ws.torque_Nm,
        fallback=ws.fallback,
        status=ws.status,
    )


def sinkage_rate_along_travel(zdot_m_s: float, theta_rad: float) -> float:
    """Zdot_x = zdot sin(theta) [m/s] (Eqs. 5.19/5.20 differentiated)."""
    return float(zdot_m_s) * math.sin(check_slope(theta_rad))
