"""Pre-lookup (P-LUT) method and the plain force LUT (thesis Section 5.5).

P-LUT (Section 5.5.1, Fig. 5.4): the static sinkage ``z_static(F_z, sr)`` is precomputed by
bisection (:func:`mr_cosim.components.terrain.sinkage.static_sinkage`) on the thesis grid

* slip ``sr`` = -5 … 0.99, step 0.01 (600 values);
* load zones [0.1:0.1:1], [2:1:10], [20:10:1000], [1050:50:7000], [7100:100:10000] N
  (268 values, denser near 0 N);

online it is interpolated bilinearly on this non-uniform grid (linear extrapolation outside),
the rigid-wheel model (:mod:`mr_cosim.components.terrain.tyre_soil`) is evaluated at the interpolated sinkage and,
when the load residual ``|W - F_z|`` exceeds the online tolerance, bisection seeded by the table
value takes over (the fallback; counted in :attr:`PLUT.fallback_count` and flagged per call).
Table and fallback use one root rule, the first root met as the wheel sinks from the surface
(:mod:`mr_cosim.components.terrain.sinkage`): a seeded result that is not that root is re-solved from the surface.
Where the sinkage is ill-conditioned (table compliance above :data:`SOFT_DZDF_M_PER_N`, W nearly
flat in z) the load tolerance is tightened to ``tol_N / |dF_x/dW|``, so F_x stays within ~``tol_N``
of the exact root's.

The bilinear interpolation is hand-coded on the stored grid (``numpy.searchsorted`` for arrays,
:mod:`bisect` for the single-wheel path): it is the same interpolant as
``scipy.interpolate.RegularGridInterpolator(method="linear", bounds_error=False,
fill_value=None)`` (tests check agreement to 1e-12), but ~20x cheaper per scalar call, which
matters for a 1 ms plant step (see ``benchmarks/tyre_soil_speed.py``).

Cells where the load exceeds the soil's capacity at that slip (``OVER_CAPACITY``: the wheel
would sink past its axle, e.g. Upland sandy loam at sr = -5 above ~6.4 kN) hold ``z = R_u`` and keep their
status; a lookup that lands there reports ``OVER_CAPACITY`` instead of a balanced load.

The plain LUT (:class:`ForceLUT`, Section 5.5.2) tabulates ``F_x`` and ``z`` directly and
interpolates both, without the force model; it is kept for the comparison of Figs. 5.5/5.6.

File I/O lives in :mod:`mr_cosim.datafiles` (``save_plut`` / ``load_plut``); this module only turns a
table into plain arrays and metadata and back.
"""

from __future__ import annotations

import bisect
import math
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mr_cosim.components.terrain.sinkage import (
    CONVERGED,
    LIFT_OFF,
    NOT_CONVERGED,
    OVER_CAPACITY,
    is_first_root,
    static_sinkage,
    static_sinkage_scalar,
)
from mr_cosim.components.terrain.soil import DEFAULT_WHEEL, Soil, Wheel
from mr_cosim.components.terrain.tyre_soil import RigidWheelModel

__all__ = [
    "THESIS_SLIPS",
    "DEFAULT_SLIPS",
    "THESIS_LOADS_N",
    "thesis_load_zones",
    "thesis_slips",
    "DEFAULT_TABLE_TOL_N",
    "DEFAULT_ONLINE_TOL_N",
    "PLUT",
    "PLUTEvaluation",
    "WheelState",
    "ForceLUT",
    "bilinear",
    "generate_plut",
    "generate_force_lut",
]

#: Tolerance used to generate tables [N] (Fig. 5.5 uses +/- 0.001 N).
DEFAULT_TABLE_TOL_N = 1e-3
#: Relative load residual of the exact sinkage (TyreSoil's default ``sinkage_rtol``): at the soft
#: soils' 4e-5 m/N compliance about 2e-10 m of sinkage at 5 kN, which a damper of 1e4 N s/m turns
#: into 2e-3 N over a 1 ms step, inside the co-simulation's interface tolerance (rtol 1e-6 of the
#: force scale).  The thesis's 0.1 N acceptance leaves 4e-6 m, and a switch between table value and
#: bisection fallback then moves the damper force by tens of newtons (docs/design-notes.md).
EXACT_SINKAGE_RTOL = 1e-9


def exact_load_tol(rtol: float | None, F_N: float) -> float | None:
    """Absolute load residual [N] of a relative one, ``rtol max(F, 1 N)`` (``None`` stays ``None``)."""
    return None if rtol is None else rtol * max(float(F_N), 1.0)


#: Newton steps of the exact sinkage (from the table's 0.1 N residual one usually suffices).
REFINE_STEPS = 8
#: Default online load tolerance [N] before the bisection fallback fires (Appendix D: 0.1 N).
DEFAULT_ONLINE_TOL_N = 0.1
#: Table compliance dz/dF_z [m/N] above which the online path checks the conditioning |dF_x/dW|
#: (W stiffness below 20 kN/m: near a fold of the sinkage root).
SOFT_DZDF_M_PER_N = 5e-5


def thesis_slips() -> NDArray[np.float64]:
    """Slip grid of Section 5.5.1: -5 … 0.99 step 0.01 (600 values, exact decimals)."""
    return np.round(np.arange(-500, 100) * 0.01, 2)


def thesis_load_zones() -> tuple[NDArray[np.float64], ...]:
    """The five load zones of Section 5.5.1 [N]."""
    return (
        np.round(np.arange(1, 11) * 0.1, 1),
        np.arange(2.0, 11.0, 1.0),
        np.arange(20.0, 1001.0, 10.0),
        np.arange(1050.0, 7001.0, 50.0),
        np.arange(7100.0, 10001.0, 100.0),
    )


THESIS_SLIPS: NDArray[np.float64] = thesis_slips()
#: The default slip grid: the thesis grid plus sr = 1.  The slip of Eq. 5.3 is clipped to 1 (a
#: spinning wheel that does not advance, e.g. starting from rest or sliding back uphill, the
#: main job's +4 deg dry-sand case), where the thesis grid (ending at 0.99) only extrapolates:
#: there every online evaluation missed the 0.1 N tolerance and fell back to bisection
#: (docs/design-notes.md).
DEFAULT_SLIPS: NDArray[np.float64] = np.append(THESIS_SLIPS, 1.0)
THESIS_LOADS_N: NDArray[np.float64] = np.concatenate(thesis_load_zones())


def _check_grid(name: str, g: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(g, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ValueError(f"{name} must be a 1-D grid of at least 2 values, got shape {a.shape}")
    if not np.all(np.isfinite(a)) or not np.all(np.diff(a) > 0.0):
        raise ValueError(f"{name} must be finite and strictly increasing")
    return a


def bilinear(
    x_grid: NDArray[np.float64],
    y_grid: NDArray[np.float64],
    table: NDArray[np.float64],
    x: ArrayLike,
    y: ArrayLike,
) -> NDArray[np.float64]:
    """Bilinear interpolation on a non-uniform rectilinear grid, linear extrapolation outside.

    Same interpolant as ``RegularGridInterpolator((x_grid, y_grid), table, method="linear",
    bounds_error=False, fill_value=None)``.
    """
    xa, ya = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    i = np.clip(np.searchsorted(x_grid, xa, side="right") - 1, 0, x_grid.size - 2)
    j = np.clip(np.searchsorted(y_grid, ya, side="right") - 1, 0, y_grid.size - 2)
    t = (xa - x_grid[i]) / (x_grid[i + 1] - x_grid[i])
    u = (ya - y_grid[j]) / (y_grid[j + 1] - y_grid[j])
    return (1.0 - t) * ((1.0 - u) * table[i, j] + u * table[i, j + 1]) + t * (
        (1.0 - u) * table[i + 1, j] + u * table[i + 1, j + 1]
    )


class PLUTEvaluation(NamedTuple):
    """Vectorised P-LUT result (arrays shaped like the broadcast inputs)."""

    z_m: NDArray[np.float64]
    """static sinkage used [m]"""
    W_N: NDArray[np.float64]
    """vertical reaction [N] (Eq. 5.12)"""
    Fx_N: NDArray[np.float64]
    """drawbar pull [N] (Eq. 5.13)"""
    torque_Nm: NDArray[np.float64]
    """driving torque [N m]"""
    residual_N: NDArray[np.float64]
    """W - F_z [N] at z_m"""
    fallback: NDArray[np.bool_]
    """True where the seeded bisection fallback ran"""
    status: NDArray[np.int8]
    """mr_cosim.components.terrain.sinkage status codes (CONVERGED, LIFT_OFF, OVER_CAPACITY, NOT_CONVERGED)"""


class WheelState(NamedTuple):
    """Single-wheel P-LUT result (floats)."""

    z_m: float
    W_N: float
    Fx_N: float
    torque_Nm: float
    residual_N: float
    fallback: bool
    status: int


class _ForcesMemo:
    """:class:`RigidWheelModel` stand-in for :func:`static_sinkage_scalar` that remembers the
    seed evaluation and the latest one, so the P-LUT fallback never evaluates the same
    ``(z, sr)`` twice (the force model is a pure function: the floats are the same)."""

    __slots__ = ("wheel", "_model", "_seed", "_last")

    def __init__(self, model: RigidWheelModel, z_m: float, sr: float, forces: tuple[float, float, float]) -> None:
        self.wheel = model.wheel
        self._model = model
        self._seed = (z_m, sr, forces)
        self._last = self._seed

    def forces_scalar(self, z_m: float, sr: float) -> tuple[float, float, float]:
        """(W [N], F_x [N], T [N m]) of :meth:`RigidWheelModel.forces_scalar`."""
        for zc, sc, forces in (self._last, self._seed):
            if zc == z_m and sc == sr:
                return forces
        forces = self._model.forces_scalar(z_m, sr)
        self._last = (z_m, sr, forces)
        return forces


@dataclass(eq=False)
class PLUT:
    """Static-sinkage table z_static(F_z, sr) with the model it was generated for.

    Attributes:
        soil, wheel: the soil and wheel the table belongs to.
        loads_N: load grid [N], strictly increasing (positive).
        slips: slip grid [-], strictly increasing.
        z_m: sinkage table [m], shape (len(loads_N), len(slips)).
        status: sinkage status per cell (mr_cosim.components.terrain.sinkage codes).
        residual_N: W - F_z per cell [N].
        tol_N: generation tolerance [N].
        n_nodes, pressure_form: force-model settings (:class:`RigidWheelModel`).
        fallback_count: number of online evaluations where the bisection fallback ran.
    """

    soil: Soil
    wheel: Wheel
    loads_N: NDArray[np.float64]
    slips: NDArray[np.float64]
    z_m: NDArray[np.float64]
    status: NDArray[np.int8]
    residual_N: NDArray[np.float64]
    tol_N: float
    n_nodes: int = 16
    pressure_form: Literal["bekker", "thesis_printed"] = "bekker"
    fallback_count: int = field(default=0, compare=False)
    #: online evaluations whose exact-sinkage refinement stopped short (the P-LUT value was kept)
    inexact_count: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        self.loads_N = _check_grid("loads_N", self.loads_N)
        self.slips = _check_grid("slips", self.slips)
        if self.loads_N[0] <= 0.0:
            raise ValueError("loads_N must be positive (F_z <= 0 is lift-off, handled without the table)")
        shape = (self.loads_N.size, self.slips.size)
        self.z_m = np.asarray(self.z_m, dtype=float)
        self.status = np.asarray(self.status, dtype=np.int8)
        self.residual_N = np.asarray(self.residual_N, dtype=float)
        for name in ("z_m", "status", "residual_N"):
            if getattr(self, name).shape != shape:
                raise ValueError(f"PLUT.{name} must have shape {shape}, got {getattr(self, name).shape}")
        if not np.all(np.isfinite(self.z_m)):
            raise ValueError("PLUT.z_m must be finite")
        if not (math.isfinite(self.tol_N) and self.tol_N > 0.0):
            raise ValueError(f"PLUT.tol_N must be > 0 N, got {self.tol_N}")
        self._model = RigidWheelModel(self.soil, self.wheel, int(self.n_nodes), self.pressure_form)
        self._loads_list = self.loads_N.tolist()
        self._slips_list = self.slips.tolist()
        self._z_rows = self.z_m.tolist()

    @property
    def model(self) -> RigidWheelModel:
        """The force model the table was generated with."""
        return self._model

    # -------------------------------------------------------------- lookups
    def sinkage(self, F_z_N: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """Interpolated static sinkage [m] (bilinear, linear extrapolation, clipped to [0, R_u]).

        ``F_z <= 0`` (lift-off) gives 0.
        """
        F = np.asarray(F_z_N, dtype=float)
        z = bilinear(self.loads_N, self.slips, self.z_m, F, sr)
        return np.where(F > 0.0, np.clip(z, 0.0, self.wheel.radius_m), 0.0)

    def sinkage_scalar(self, F_z_N: float, sr: float) -> float:
        """:meth:`sinkage` for one wheel (floats; bisect + bilinear in plain Python)."""
        F = float(F_z_N)
        if F <= 0.0:
            return 0.0
        s = float(sr)
        xs, ys, rows = self._loads_list, self._slips_list, self._z_rows
        i = min(max(bisect.bisect_right(xs, F) - 1, 0), len(xs) - 2)
        j = min(max(bisect.bisect_right(ys, s) - 1, 0), len(ys) - 2)
        x0, x1, y0, y1 = xs[i], xs[i + 1], ys[j], ys[j + 1]
        t = (F - x0) / (x1 - x0)
        u = (s - y0) / (y1 - y0)
        r0, r1 = rows[i], rows[i + 1]
        z = (1.0 - t) * ((1.0 - u) * r0[j] + u * r0[j + 1]) + t * ((1.0 - u) * r1[j] + u * r1[j + 1])
        R = self.wheel.radius_m
        return 0.0 if z < 0.0 else (R if z > R else z)

    # ------------------------------------------------------------- P-LUT path
    def evaluate(self, F_z_N: ArrayLike, sr: ArrayLike, tol_N: float = DEFAULT_ONLINE_TOL_N) -> PLUTEvaluation:
        """P-LUT forces for a batch of (F_z [N], sr): table sinkage -> force model -> fallback."""
        F, s = np.broadcast_arrays(np.asarray(F_z_N, dtype=float), np.asarray(sr, dtype=float))
        if not (np.all(np.isfinite(F)) and np.all(np.isfinite(s))):
            raise ValueError("F_z_N and sr must be finite")
        z = self.sinkage(F, s)
        W, Fx, T = self._model.forces(z, s)
        res = np.where(F > 0.0, W - F, 0.0)
        status = np.where(F > 0.0, CONVERGED, LIFT_OFF).astype(np.int8)
        bad = (F > 0.0) & (np.abs(res) > tol_N)
        if np.any(bad):
            self.fallback_count += int(np.count_nonzero(bad))
            # cold start: the first root from the surface, the rule the table was generated with
            sol = static_sinkage(self._model, F[bad], s[bad], tol_N=tol_N)
            z = z.copy()
            z[bad] = sol.z_m
            Wb, Fxb, Tb = self._model.forces(sol.z_m, s[bad])
            W, Fx, T = np.array(W), np.array(Fx), np.array(T)
            W[bad], Fx[bad], T[bad] = Wb, Fxb, Tb
            res = res.copy()
            res[bad] = sol.residual_N
            status[bad] = sol.status
        lift = F <= 0.0
        W, Fx, T = (np.where(lift, 0.0, a) for a in (W, Fx, T))
        return PLUTEvaluation(z, W, Fx, T, res, bad, status)

    def evaluate_scalar(
        self, F_z_N: float, sr: float, tol_N: float = DEFAULT_ONLINE_TOL_N, exact_N: float | None = None
    ) -> WheelState:
        """Single-wheel P-LUT path (the per-step cost of the TyreSoil FMU).

        ``exact_N``: the sinkage is the root of ``W(z) = F_z`` to ``exact_N`` [N], found by
        Newton steps from the table value (:meth:`solve_exact`); where that does not converge (counted in
        :attr:`inexact_count`) the P-LUT path below is kept (module docstring, "exact sinkage")."""
        if exact_N is not None:
            F, s = float(F_z_N), float(sr)
            if F > 0.0 and math.isfinite(F) and math.isfinite(s):
                root = self.solve_exact(s, F, 0.0, F, exact_N)
                if root is not None:
                    z, W, Fx, T = root
                    return WheelState(z, W, Fx, T, W - F, False, CONVERGED)
                self.inexact_count += 1
        return self._evaluate_scalar(F_z_N, sr, tol_N)

    def solve_exact(
        self, sr: float, target_N: float, K_N_per_m: float, F_guess_N: float, tol_N: float
    ) -> tuple[float, float, float, float] | None:
        """``(z, W, F_x, T)`` with ``|W(z, sr) + K z - target| <= tol_N``: Newton steps on the
        exact ``dW/dz`` (:meth:`RigidWheelModel.forces_slope_scalar`) from the table sinkage at
        load ``F_guess_N``.  ``K = 0`` is the plain root ``W = target``, ``K = K_c`` the
        load-sinkage loop of the quarter car; ``dW/dz + K > 0`` at the first root, so the steps
        are well posed.  ``None`` when a step does not decrease the residual (a fold, lift-off,
        over capacity) before ``tol_N`` is reached."""
        z = self.sinkage_scalar(max(float(F_guess_N), 1e-3), sr)
        forces, R = self._model.forces_slope_scalar, self.wheel.radius_m
        W, Fx, T, dW = forces(z, sr)
        psi = W + K_N_per_m * z - target_N
        for _ in range(REFINE_STEPS):
            if abs(psi) <= tol_N:
                return z, W, Fx, T
            slope = dW + K_N_per_m
            if not slope > 0.0:
                return None
            z_new = min(max(z - psi / slope, 0.0), R)
            W_new, Fx_new, T_new, dW = forces(z_new, sr)
            psi_new = W_new + K_N_per_m * z_new - target_N
            if z_new == z or not abs(psi_new) < abs(psi):
                return (z_new, W_new, Fx_new, T_new) if abs(psi_new) <= tol_N else None
            z, psi, W, Fx, T = z_new, psi_new, W_new, Fx_new, T_new
        return None

    def _evaluate_scalar(self, F_z_N: float, sr: float, tol_N: float) -> WheelState:
        """The thesis's P-LUT path of :meth:`evaluate_scalar` (Appendix D acceptance, seeded bisection)."""
        F = float(F_z_N)
        s = float(sr)
        if not (math.isfinite(F) and math.isfinite(s)):
            raise ValueError(f"F_z_N and sr must be finite, got F_z_N={F_z_N!r}, sr={sr!r}")
        if F <= 0.0:
            return WheelState(0.0, 0.0, 0.0, 0.0, 0.0, False, LIFT_OFF)
        z = self.sinkage_scalar(F, s)
        W, Fx, T = self._model.forces_scalar(z, s)
        res = W - F
        dF = max(1e-3 * F, 1e-3)
        dzdF = (self.sinkage_scalar(F + dF, s) - z) / dF
        tol = tol_N
        if dzdF > SOFT_DZDF_M_PER_N:
            # W(z) nearly flat (near a fold of the root, e.g. loam braking): a load residual r moves
            # F_x by r |dF_x/dW|, so tighten the tolerance to keep that within tol_N
            h = 1e-6 * self.wheel.radius_m
            Wp, Fxp, _ = self._model.forces_scalar(min(z + h, self.wheel.radius_m), s)
            ratio = abs(Fxp - Fx) / max(abs(Wp - W), 1e-300)
            if ratio > 1.0:
                tol = max(tol_N / ratio, 1e-6)
        if abs(res) <= tol:
            return WheelState(z, W, Fx, T, res, False, CONVERGED)
        self.fallback_count += 1
        # first bracketing step: 1.5x the Newton step with the table's local dz/dF_z
        step = 1.5 * abs(res) * dzdF if dzdF > 0.0 else 0.0
        # the bisection re-evaluates its seed and the final forces are those of its last trial:
        # both come from the memo instead of new force evaluations (same floats)
        memo = _ForcesMemo(self._model, z, s, (W, Fx, T))
        tol_fb = tol
        z, res, _, status = static_sinkage_scalar(
            memo, F, s, tol_N=tol_fb, z_start_m=z, first_step_m=step if step > 1e-12 else None
        )
        if status == CONVERGED and not is_first_root(self._model, F, s, z):
            # the seed led to a deeper root: solve by the rule the table was generated with
            memo = _ForcesMemo(self._model, z, s, memo.forces_scalar(z, s))
            z, res, _, status = static_sinkage_scalar(memo, F, s, tol_N=tol_fb)
        W, Fx, T = memo.forces_scalar(z, s)
        return WheelState(z, W, Fx, T, res, True, status)

    # ------------------------------------------------------------ persistence
    def metadata(self) -> dict[str, Any]:
        """JSON-serialisable description (soil, wheel, tolerance, model settings, grid sizes)."""
        return {
            "soil": self.soil.to_dict(),
            "wheel": self.wheel.to_dict(),
            "tol_N": float(self.tol_N),
            "n_nodes": int(self.n_nodes),
            "pressure_form": self.pressure_form,
            "n_loads": int(self.loads_N.size),
            "n_slips": int(self.slips.size),
            "load_range_N": [float(self.loads_N[0]), float(self.loads_N[-1])],
            "slip_range": [float(self.slips[0]), float(self.slips[-1])],
        }

    def arrays(self) -> dict[str, NDArray[Any]]:
        """The table's arrays (grid, sinkage, status, residual)."""
        return {
            "loads_N": self.loads_N,
            "slips": self.slips,
            "z_m": self.z_m,
            "status": self.status,
            "residual_N": self.residual_N,
        }

    @classmethod
    def from_parts(cls, metadata: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]) -> PLUT:
        """Inverse of :meth:`metadata` + :meth:`arrays`."""
        missing = {"loads_N", "slips", "z_m", "status", "residual_N"} - set(arrays)
        if missing:
            raise ValueError(f"P-LUT arrays missing: {sorted(missing)}")
        for key in ("soil", "wheel", "tol_N", "n_nodes", "pressure_form"):
            if key not in metadata:
                raise ValueError(f"P-LUT metadata missing {key!r}")
        return cls(
            soil=Soil.from_dict(metadata["soil"]),
            wheel=Wheel.from_dict(metadata["wheel"]),
            loads_N=np.asarray(arrays["loads_N"]),
            slips=np.asarray(arrays["slips"]),
            z_m=np.asarray(arrays["z_m"]),
            status=np.asarray(arrays["status"]),
            residual_N=np.asarray(arrays["residual_N"]),
            tol_N=float(metadata["tol_N"]),
            n_nodes=int(metadata["n_nodes"]),
            pressure_form=metadata["pressure_form"],
        )


@dataclass(frozen=True)
class ForceLUT:
    """Plain lookup tables of F_x(F_z, sr) and z(F_z, sr) (LUT method, Section 5.5.2)."""

    loads_N: NDArray[np.float64]
    slips: NDArray[np.float64]
    Fx_N: NDArray[np.float64]
    z_m: NDArray[np.float64]

    def __post_init__(self) -> None:
        object.__setattr__(self, "loads_N", _check_grid("loads_N", self.loads_N))
        object.__setattr__(self, "slips", _check_grid("slips", self.slips))
        shape = (self.loads_N.size, self.slips.size)
        for name in ("Fx_N", "z_m"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != shape:
                raise ValueError(f"ForceLUT.{name} must have shape {shape}, got {a.shape}")
            object.__setattr__(self, name, a)
        object.__setattr__(self, "_loads_list", self.loads_N.tolist())
        object.__setattr__(self, "_slips_list", self.slips.tolist())
        object.__setattr__(self, "_fx_rows", self.Fx_N.tolist())

    @classmethod
    def from_plut(cls, plut: PLUT) -> ForceLUT:
        """Tabulate F_x at the P-LUT's sinkage on the P-LUT's own grid."""
        FF, SS = np.meshgrid(plut.loads_N, plut.slips, indexing="ij")
        Fx = plut.model.forces(plut.z_m, SS).Fx_N
        return cls(plut.loads_N, plut.slips, Fx, plut.z_m)

    def fx(self, F_z_N: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """Interpolated drawbar pull [N] (0 for F_z <= 0)."""
        F = np.asarray(F_z_N, dtype=float)
        return np.where(F > 0.0, bilinear(self.loads_N, self.slips, self.Fx_N, F, sr), 0.0)

    def sinkage(self, F_z_N: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """Interpolated sinkage [m] (0 for F_z <= 0)."""
        F = np.asarray(F_z_N, dtype=float)
        return np.where(F > 0.0, np.maximum(bilinear(self.loads_N, self.slips, self.z_m, F, sr), 0.0), 0.0)

    def fx_scalar(self, F_z_N: float, sr: float) -> float:
        """Single-wheel LUT drawbar pull [N] (plain-Python bisect + bilinear)."""
        F, s = float(F_z_N), float(sr)
        if F <= 0.0:
            return 0.0
        xs, ys, rows = self._loads_list, self._slips_list, self._fx_rows  # type: ignore[attr-defined]
        i = min(max(bisect.bisect_right(xs, F) - 1, 0), len(xs) - 2)
        j = min(max(bisect.bisect_right(ys, s) - 1, 0), len(ys) - 2)
        t = (F - xs[i]) / (xs[i + 1] - xs[i])
        u = (s - ys[j]) / (ys[j + 1] - ys[j])
        r0, r1 = rows[i], rows[i + 1]
        return (1.0 - t) * ((1.0 - u) * r0[j] + u * r0[j + 1]) + t * ((1.0 - u) * r1[j] + u * r1[j + 1])


# ------------------------------------------------------------------ generation
def _solve_rows(
    args: tuple[Soil, Wheel, int, str, NDArray[np.float64], NDArray[np.float64], float],
) -> tuple[NDArray[np.float64], NDArray[np.int8], NDArray[np.float64]]:
    soil, wheel, n_nodes, pressure_form, loads, slips, tol = args
    model = RigidWheelModel(soil, wheel, n_nodes, pressure_form)  # type: ignore[arg-type]
    FF, SS = np.meshgrid(loads, slips, indexing="ij")
    sol = static_sinkage(model, FF, SS, tol_N=tol)
    return sol.z_m, sol.status, sol.residual_N


def generate_plut(
    soil: Soil,
    wheel: Wheel = DEFAULT_WHEEL,
    loads_N: Sequence[float] | NDArray[np.float64] | None = None,
    slips: Sequence[float] | NDArray[np.float64] | None = None,
    tol_N: float = DEFAULT_TABLE_TOL_N,
    n_nodes: int = 16,
    pressure_form: Literal["bekker", "thesis_printed"] = "bekker",
    workers: int | None = None,
    rows_per_chunk: int = 8,
    progress: bool = True,
) -> PLUT:
    """Generate a P-LUT by cold-start bisection at every grid point (Section 5.5.1).

    Args:
        soil, wheel: the soil/wheel pair the table is for.
        loads_N: load grid [N]; default the five thesis zones (:data:`THESIS_LOADS_N`).
        slips: slip grid; default -5 … 0.99 step 0.01 and 1 (:data:`DEFAULT_SLIPS`).
        tol_N: bisection load tolerance [N].
        workers: processes (``concurrent.futures.ProcessPoolExecutor``); default all cores;
            1 solves in this process (vectorised numpy over the whole chunk either way).
        rows_per_chunk: load rows per task.
        progress: show a tqdm progress bar over the chunks.
    """
    loads = _check_grid("loads_N", THESIS_LOADS_N if loads_N is None else loads_N)
    sl = _check_grid("slips", DEFAULT_SLIPS if slips is None else slips)
    if loads[0] <= 0.0:
        raise ValueError("loads_N must be positive")
    if int(rows_per_chunk) < 1:
        raise ValueError(f"rows_per_chunk must be >= 1, got {rows_per_chunk}")
    nw = (os.cpu_count() or 1) if workers is None else int(workers)
    if nw < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    chunks = [loads[k : k + rows_per_chunk] for k in range(0, loads.size, rows_per_chunk)]
    tasks = [(soil, wheel, int(n_nodes), pressure_form, c, sl, float(tol_N)) for c in chunks]
    z = np.empty((loads.size, sl.size))
    st = np.empty((loads.size, sl.size), dtype=np.int8)
    rs = np.empty((loads.size, sl.size))
    offsets = np.cumsum([0] + [c.size for c in chunks])

    from tqdm.auto import tqdm

    bar = tqdm(total=len(tasks), desc=f"P-LUT {soil.name}", unit="chunk", disable=not progress)
    try:
        if nw == 1 or len(tasks) == 1:
            for k, t in enumerate(tasks):
                z[offsets[k] : offsets[k + 1]], st[offsets[k] : offsets[k + 1]], rs[offsets[k] : offsets[k + 1]] = (
                    _solve_rows(t)
                )
                bar.update(1)
        else:
            with ProcessPoolExecutor(max_workers=nw) as pool:
                futs = {pool.submit(_solve_rows, t): k for k, t in enumerate(tasks)}
                for f in as_completed(futs):
                    k = futs[f]
                    z[offsets[k] : offsets[k + 1]], st[offsets[k] : offsets[k + 1]], rs[offsets[k] : offsets[k + 1]] = (
                        f.result()
                    )
                    bar.update(1)
    finally:
        bar.close()
    return PLUT(soil, wheel, loads, sl, z, st, rs, float(tol_N), int(n_nodes), pressure_form)


def generate_force_lut(
    soil: Soil,
    wheel: Wheel = DEFAULT_WHEEL,
    loads_N: Sequence[float] | NDArray[np.float64] | None = None,
    slips: Sequence[float] | NDArray[np.float64] | None = None,
    tol_N: float = DEFAULT_TABLE_TOL_N,
    **kwargs: Any,
) -> ForceLUT:
    """Plain LUT of F_x and z on a grid (Section 5.5.2), via :func:`generate_plut`."""
    return ForceLUT.from_plut(generate_plut(soil, wheel, loads_N, slips, tol_N, **kwargs))


__all__ += ["CONVERGED", "LIFT_OFF", "OVER_CAPACITY", "NOT_CONVERGED"]
