"""Damping demand -> coil current: invert the MR damper model over current (Section 3.5).

The skyhook family (Eqs. 2.2-2.5) asks for a damper force (or a damping coefficient times the
measured rate).  A semi-active damper can only give forces between its 0 A and 1.1 A curves at
the measured deflection ``x_rel`` [m] and rate ``v_rel`` [m/s], so the demand is clipped to
that band and mapped to the current whose model force equals it:

1. the model force ``F(x, v, i)`` is evaluated on a current grid (the table's rows and the
   midpoints between them; the parameters are piecewise linear in current), its running
   maximum along the direction in which it grows with current makes the sequence monotone;
2. the bracketing grid cell is refined by :func:`scipy.optimize.brentq` on the exact force.

Only memoryless laws can be inverted (NonlinHBV, modNonlinHBV with a given acceleration sign,
NVEP, modNVEP); Bouc-Wen's force depends on its hysteretic states, so it is refused.
Sign convention (docs/ARCHITECTURE.md): ``F_d`` resists extension, so a dissipative demand has
the sign of ``v_rel``; the force grows with current in the direction of the motion, and a demand
below the 0 A force in that direction (e.g. against the motion) maps to the lowest current.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A
from mr_cosim.components.damper.mr_damper import model_force
from mr_cosim.components.damper.table import DamperTable

#: Models whose force is a function of (x, v, i) only (plus the HBV acceleration sign).
INVERTIBLE_MODELS = ("NonlinHBV", "modNonlinHBV", "NVEP", "modNVEP")


class ForceToCurrent:
    """Map a demanded damper force [N] to the current [A] that produces it (clipped to bounds)."""

    def __init__(
        self,
        model: str,
        table: DamperTable,
        *,
        i_min_A: float = CURRENT_MIN_A,
        i_max_A: float = CURRENT_MAX_A,
        xtol_A: float = 1e-6,
    ) -> None:
        if model not in INVERTIBLE_MODELS:
            raise ValueError(
                f"model: the force-to-current map needs a memoryless damper law, one of "
                f"{INVERTIBLE_MODELS}; got {model!r}"
            )
        if table.model != model:
            raise ValueError(f"table: expected a {model!r} table, got {table.model!r}")
        if not (math.isfinite(i_min_A) and math.isfinite(i_max_A) and 0.0 <= i_min_A < i_max_A):
            raise ValueError(f"i_min_A/i_max_A: expected 0 <= i_min_A < i_max_A, got {i_min_A}, {i_max_A}")
        if not (xtol_A > 0.0):
            raise ValueError(f"xtol_A: expected a tolerance > 0 A, got {xtol_A}")
        self.model = model
        self.table = table
        self.i_min_A = float(i_min_A)
        self.i_max_A = float(i_max_A)
        self.xtol_A = float(xtol_A)
        rows = np.asarray(table.current_A, dtype=float)
        mids = 0.5 * (rows[1:] + rows[:-1]) if rows.size > 1 else np.zeros(0)
        grid = np.unique(np.concatenate([rows, mids, [self.i_min_A, self.i_max_A]]))
        self.grid_A = grid[(grid >= self.i_min_A) & (grid <= self.i_max_A)]
        self._grid_params = table.at(self.grid_A)

    def force(self, x_rel: float, v_rel: float, current_A: float, accel_sign: float = 1.0) -> float:
        """Model force [N] at ``current_A`` (parameters interpolated over current, Section 3.5)."""
        return float(
            model_force(self.model, x_rel, v_rel, self.table.at_scalar(float(current_A)), accel_sign=accel_sign)
        )

    def force_band(self, x_rel: float, v_rel: float, accel_sign: float = 1.0) -> tuple[float, float]:
        """Forces [N] at the lowest and highest current for this motion."""
        return (self.force(x_rel, v_rel, self.i_min_A, accel_sign), self.force(x_rel, v_rel, self.i_max_A, accel_sign))

    def current(self, force_N: float, x_rel: float, v_rel: float, accel_sign: float = 1.0) -> float:
        """Current [A] in ``[i_min_A, i_max_A]`` whose model force at (x_rel, v_rel) is ``force_N``.

        Demands outside the achievable band give the nearest bound (so a demand against the
        motion gives ``i_min_A``); the band's direction is the sign of ``F(i_max) - F(i_min)``.
        """
        for name, value in (("force_N", force_N), ("x_rel", x_rel), ("v_rel", v_rel)):
            if not math.isfinite(value):
                raise ValueError(f"{name}: expected a finite value, got {value!r}")
        grid_forces = np.asarray(
            model_force(self.model, x_rel, v_rel, self._grid_params, accel_sign=accel_sign), dtype=float
        )
        spread = float(grid_forces[-1] - grid_forces[0])
        if spread == 0.0:  # the current has no authority at this motion
            return self.i_min_A
        direction = 1.0 if spread > 0.0 else -1.0  # the way the force grows with current
        monotone = np.maximum.accumulate(direction * grid_forces)
        demand = direction * force_N
        if demand <= monotone[0]:
            return self.i_min_A
        if demand >= monotone[-1]:
            return self.i_max_A
        k = int(np.searchsorted(monotone, demand, side="left"))  # monotone[k-1] < demand <= monotone[k]
        lo, hi = float(self.grid_A[k - 1]), float(self.grid_A[k])
        f_lo = direction * self.force(x_rel, v_rel, lo, accel_sign) - demand
        f_hi = direction * self.force(x_rel, v_rel, hi, accel_sign) - demand
        if f_lo >= 0.0:
            return lo
        if f_hi <= 0.0:  # non-monotone cell (running maximum): take its upper end
            return hi
        root = brentq(lambda i: direction * self.force(x_rel, v_rel, i, accel_sign) - demand, lo, hi, xtol=self.xtol_A)
        return float(min(max(root, self.i_min_A), self.i_max_A))

    def current_for_damping(
        self, damping_Ns_per_m: float, x_rel: float, v_rel: float, accel_sign: float = 1.0
    ) -> float:
        """Current [A] for a damping-coefficient demand: force ``c * v_rel`` (c >= 0 N s/m)."""
        if not (math.isfinite(damping_Ns_per_m) and damping_Ns_per_m >= 0.0):
            raise ValueError(f"damping_Ns_per_m: expected a finite coefficient >= 0 N s/m, got {damping_Ns_per_m!r}")
        return self.current(damping_Ns_per_m * v_rel, x_rel, v_rel, accel_sign)
