"""The discrete Method-2 quarter car the NMPC predicts with and the off-road plant steps:
thesis Eqs. 6.9-6.12, the exact zero-order hold of the coupled subsystems of Eqs. 4.6-4.9, and
the discrete current lag of Eqs. 6.13-6.14.  SI units.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mr_cosim.components.damper.current_lag import TAU_S
from mr_cosim.components.vehicle.discretise import StateSpace, zoh
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams, method2_state_spaces


def _as_matrix(name: str, value: object, shape: tuple[int, int]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and shape[1] == 1:
        arr = arr.reshape(-1, 1)
    if arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: matrix contains non-finite entries")
    return arr


@dataclass(frozen=True)
class CoupledDiscreteQuarterCar:
    """Discrete Method-2 quarter-car matrices, thesis Eqs. 6.9-6.12 (ZOH of Eqs. 4.6-4.9).

    Sprung system (state ``x_s = [Z_s, Zdot_s]``, input ``F_d``, disturbance
    ``w_s = [Z_us, Zdot_us]``): ``A_d`` (2x2), ``B_d`` (2x1), ``G_d`` (2x2) and the output
    matrices ``C_d`` (7x2), ``D_d`` (7x1), ``G_d1`` (7x2) (unchanged by ZOH).
    Unsprung system (state ``x_u = [Z_us, Zdot_us]``, input ``F_d``, disturbance
    ``w_u = [Z_s, Z_r]``): ``A_d1`` (2x2), ``B_d1`` (2x1), ``G_k`` (2x2).
    Current lag (Eqs. 6.13-6.14): time constant ``tau_s`` of ``1/(tau s + 1)`` (ZOH via
    :func:`mr_cosim.components.damper.current_lag.lag_step`; ``C_m = 1``, ``D_m = 0``).
    """

    dt_s: float
    A_d: np.ndarray
    B_d: np.ndarray
    G_d: np.ndarray
    C_d: np.ndarray
    D_d: np.ndarray
    G_d1: np.ndarray
    A_d1: np.ndarray
    B_d1: np.ndarray
    G_k: np.ndarray
    tau_s: float = TAU_S

    def __post_init__(self) -> None:
        if not (np.isfinite(self.dt_s) and self.dt_s > 0.0):
            raise ValueError(f"dt_s: expected a positive step in s, got {self.dt_s}")
        shapes = {
            "A_d": (2, 2),
            "B_d": (2, 1),
            "G_d": (2, 2),
            "C_d": (7, 2),
            "D_d": (7, 1),
            "G_d1": (7, 2),
            "A_d1": (2, 2),
            "B_d1": (2, 1),
            "G_k": (2, 2),
        }
        for name, shape in shapes.items():
            object.__setattr__(self, name, _as_matrix(name, getattr(self, name), shape))
        if not (np.isfinite(self.tau_s) and self.tau_s > 0.0):
            raise ValueError(f"tau_s: expected a positive lag time constant in s, got {self.tau_s}")

    @property
    def A_m(self) -> float:
        """Discrete current-lag state matrix of Eq. 6.13, ``exp(-dt/tau)``."""
        return float(np.exp(-self.dt_s / self.tau_s))

    @property
    def B_m(self) -> float:
        """Discrete current-lag input matrix of Eq. 6.13, ``1 - exp(-dt/tau)``."""
        return 1.0 - self.A_m


def _split_zoh(ss: StateSpace, dt_s: float) -> tuple[np.ndarray, ...]:
    """ZOH of one Method-2 subsystem; split the input columns into ``u = F_d`` and ``omega``."""
    Ad, Bd = zoh(ss.A, ss.B, dt_s)
    return Ad, Bd[:, :1], Bd[:, 1:], ss.C, ss.D[:, :1], ss.D[:, 1:]


def discretise_quarter_car(
    params: QuarterCarParams | None = None, dt_s: float = 1e-3, tau_s: float = TAU_S
) -> CoupledDiscreteQuarterCar:
    """Eqs. 6.9-6.12 from the vehicle model's Method-2 subsystems (Eqs. 4.6-4.9), exact ZOH.

    Uses :func:`mr_cosim.components.vehicle.quarter_car.method2_state_spaces` and
    :func:`mr_cosim.components.vehicle.discretise.zoh` -- the same matrices the plant steppers use.
    """
    sprung, unsprung = method2_state_spaces(params or QuarterCarParams())
    A_d, B_d, G_d, C_d, D_d, G_d1 = _split_zoh(sprung, dt_s)
    A_d1, B_d1, G_k, _, _, _ = _split_zoh(unsprung, dt_s)
    return CoupledDiscreteQuarterCar(
        dt_s=dt_s, A_d=A_d, B_d=B_d, G_d=G_d, C_d=C_d, D_d=D_d, G_d1=G_d1, A_d1=A_d1, B_d1=B_d1, G_k=G_k, tau_s=tau_s
    )


__all__ = ["CoupledDiscreteQuarterCar", "discretise_quarter_car"]
