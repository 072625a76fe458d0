"""Torque-limited slip-controlled drive for a wheel on soft soil (thesis Sections 5.2, 5.3).

The thesis drives the wheel with prescribed angular-velocity profiles (Section 5.2) and notes that
the fixed omega over-rotates the wheel at the start. This drive instead holds the slip of Eq. 5.3
at the slip of **peak drawbar pull** of the current load (Eq. 5.13 evaluated on the P-LUT), capped
so that the wheel torque ``T(F_n, sr)`` stays at or below ``T_max``, and so that ``omega <= omega_max``:

* target slip ``s* = argmax_sr DP(F_n, sr)`` over the table's slips in [0, 1], interpolated in load
  and capped at :data:`MAX_SLIP_TARGET`;
* torque limit: the largest ``s <= s*`` with ``T(F_n, s) <= T_max`` (bisection, T rises with slip);
* angular velocity: the exact inverse of the regularised slip (``v_eps``, Eq. 5.3),
  ``omega R = max(V / (1 - s), V + s v_eps)`` with ``V = max(V_x, 0)``, clipped to ``[0, omega_max]``.

Forward drive only (``V_x < 0`` is treated as standstill: the wheel keeps turning forwards).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mr_cosim.components.terrain.plut import PLUT
from mr_cosim.components.terrain.wheel_longitudinal import OMEGA_30KMH_RAD_S, V_EPS_M_S

__all__ = ["peak_pull_slips", "TractionCommand", "TractionController", "MAX_SLIP_TARGET"]

#: Highest slip the drive aims at (near sr = 1 the wheel spins without advancing).
MAX_SLIP_TARGET = 0.9


def peak_pull_slips(plut: PLUT) -> tuple[np.ndarray, np.ndarray]:
    """(loads [N], slip of peak drawbar pull at each load) from the table's sinkage (Eq. 5.13)."""
    mask = (plut.slips >= 0.0) & (plut.slips <= 1.0)
    s = plut.slips[mask]
    FF, SS = np.meshgrid(plut.loads_N, s, indexing="ij")
    fx = plut.model.forces(plut.z_m[:, mask], SS).Fx_N
    return plut.loads_N.copy(), s[np.argmax(fx, axis=1)]


@dataclass(frozen=True)
class TractionCommand:
    """One command of :class:`TractionController`."""

    omega_rad_s: float
    slip_target: float
    """slip the command aims at (after the torque limit)"""
    torque_Nm: float
    """wheel torque expected at that slip and load [N m]"""
    torque_limited: bool


class TractionController:
    """Slip-of-peak-pull drive with a torque cap (module docstring).

    Args:
        plut: P-LUT of the soil/wheel.
        T_max_Nm: maximum wheel torque [N m], > 0.
        omega_max_rad_s: maximum angular velocity [rad/s], > 0 (default profile 1's 20.8325 rad/s).
        slip_target: fixed slip target in (0, 1), or ``None`` for the peak-pull slip of the load.
        slope_rad: terrain slope; the load normal to the terrain is ``F_z cos(slope)``.
    """

    def __init__(
        self,
        plut: PLUT,
        T_max_Nm: float = 1500.0,
        omega_max_rad_s: float = OMEGA_30KMH_RAD_S,
        slip_target: float | None = None,
        slope_rad: float = 0.0,
    ) -> None:
        if not isinstance(plut, PLUT):
            raise TypeError(f"plut must be a mr_cosim.components.terrain.plut.PLUT, got {type(plut).__name__}")
        for name, v in (("T_max_Nm", T_max_Nm), ("omega_max_rad_s", omega_max_rad_s)):
            if not (math.isfinite(float(v)) and float(v) > 0.0):
                raise ValueError(f"{name} must be a finite value > 0, got {v!r}")
        if slip_target is not None and not (0.0 < float(slip_target) <= MAX_SLIP_TARGET):
            raise ValueError(f"slip_target must be in (0, {MAX_SLIP_TARGET}] or None (peak pull), got {slip_target!r}")
        self.plut = plut
        self.T_max_Nm = float(T_max_Nm)
        self.omega_max_rad_s = float(omega_max_rad_s)
        self.slip_target = None if slip_target is None else float(slip_target)
        self.cos_slope = math.cos(float(slope_rad))
        self._loads, self._s_peak = peak_pull_slips(plut)

    def peak_slip(self, F_n_N: float) -> float:
        """Slip of peak drawbar pull at the normal load F_n [N] (linear in load between grid rows)."""
        if self.slip_target is not None:
            return self.slip_target
        return min(float(np.interp(max(float(F_n_N), 0.0), self._loads, self._s_peak)), MAX_SLIP_TARGET)

    def command(self, V_x_m_s: float, F_z_N: float) -> TractionCommand:
        """Angular velocity for the measured wheel speed V_x [m/s] and wheel-centre load F_z [N]."""
        V, F = float(V_x_m_s), float(F_z_N)
        if not (math.isfinite(V) and math.isfinite(F)):
            raise ValueError(f"V_x_m_s and F_z_N must be finite, got {V_x_m_s!r}, {F_z_N!r}")
        R = self.plut.wheel.radius_m
        Fn = F * self.cos_slope
        s = self.peak_slip(Fn)
        limited = False
        T = self.plut.evaluate_scalar(Fn, s).torque_Nm if Fn > 0.0 else 0.0
        if T > self.T_max_Nm:
            limited = True
            lo, hi = 0.0, s
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                if self.plut.evaluate_scalar(Fn, mid).torque_Nm > self.T_max_Nm:
                    hi = mid
                else:
                    lo = mid
                if hi - lo < 1e-4:
                    break
            s = lo
            T = self.plut.evaluate_scalar(Fn, s).torque_Nm
        Vp = max(V, 0.0)
        vt = max(Vp / (1.0 - s), Vp + s * V_EPS_M_S)
        omega = min(max(vt / R, 0.0), self.omega_max_rad_s)
        return TractionCommand(omega, s, T, limited)
