"""Wong–Reece rigid-wheel force model on soft soil (thesis Section 5.3, Eqs. 5.5–5.13).

For a sinkage ``z`` [m] and slip ratio ``sr`` [-] (Eq. 5.3, ``sr = (omega R_u - V_x)/(omega R_u)``)
the model returns the vertical soil reaction ``W`` [N] (Eq. 5.12), the drawbar pull ``F_x`` [N]
(Eq. 5.13) and the driving torque ``T`` [N m] about the axle.

Angles are measured from the vertical through the axle, positive towards the front:

* entry angle ``theta_0 = arccos(1 - z / R_u)`` (Eq. 5.8);
* exit angle ``theta_r = 0`` or ``-arccos(1 - lambda z / R_u)`` (``Soil.rebound_ratio``);
* angle of maximum stress ``theta_M = (c1 + c2 s) theta_0`` (Eq. 5.6).

Normal pressure, two zones (Eq. 5.5), with ``K_p = (k_c / b + k_phi) R_u^n``::

    p(theta) = K_p (cos theta - cos theta_0)^n                                 theta_M <= theta <= theta_0
    p(theta) = K_p (cos(theta_0 - (theta - theta_r)/(theta_M - theta_r) (theta_0 - theta_M)) - cos theta_0)^n
                                                                               theta_r <= theta <  theta_M

Shear (Eqs. 5.9, 5.10): ``tau = (c + p tan phi) sign(j) (1 - exp(-|j| / k_x))`` with the shear
displacement ``j(theta) = R_u [(theta_0 - theta) - (1 - sr)(sin theta_0 - sin theta)]``.

Integrals (Eqs. 5.12, 5.13) and torque::

    W   = R_u b int_{theta_r}^{theta_0} [p cos theta + tau sin theta] dtheta
    F_x = R_u b int_{theta_r}^{theta_0} [tau cos theta - p sin theta] dtheta
    T   = R_u^2 b int_{theta_r}^{theta_0} tau dtheta

Corrections and choices (documented deviations from the printed thesis):

1. Eq. 5.5 is printed with ``(k_c + b k_phi)(R_u / b)^n``, which equals the Bekker pressure of
   Eq. 5.4 only for n = 1 (and is not dimensionally consistent otherwise, although Eq. 5.4 states
   the identity). The default ``pressure_form="bekker"`` uses ``(k_c / b + k_phi) R_u^n``, the
   dimensionally consistent Wong–Reece form; ``pressure_form="thesis_printed"`` reproduces the
   printed constant.
2. Eq. 5.11 is garbled; the corrected shear displacement above is used (docs/models.md §8). For braking
   the skid form ``j = R_u[(theta_0 - theta) - (sin theta_0 - sin theta)/(1 + i_s)]`` with Wong's
   skid ``i_s = (omega R_u - V_x)/V_x = sr / (1 - sr)`` is *identical* to the same formula
   (``1/(1 + i_s) = 1 - sr``), so one expression serves both signs of slip.
3. Eq. 5.13 is printed with ``sin``/``cos`` swapped (``tau sin - p cos``, which would make the
   drawbar pull about ``-W``); the horizontal projection ``tau cos - p sin`` of Wong–Reece is used.
4. Shear with negative ``j`` (braking) uses ``sign(j)(1 - exp(-|j|/k_x))``: the printed
   ``1 - exp(-j/k_x)`` grows without bound for ``j < 0``.
5. Eq. 5.6 with the literal ``|sr|`` puts ``theta_M`` beyond ``theta_0`` for ``|sr| > 1.78`` (the
   P-LUT grid reaches -5), where the pressure vanishes. The slip magnitude ``s`` in Eq. 5.6 is
   therefore ``sr`` for driving and Wong's skid magnitude ``|i_s| = -sr / (1 - sr)`` in [0, 1)
   for braking (equal to ``|sr|`` to first order near zero), clipped to [0, 1].
6. Sinkage is clipped to ``[0, R_u]``; ``z <= 0`` (lift-off) gives exactly zero forces.
7. Treaded tyre (Section 5.3.2, void ratio ``v``): the tread blocks carry the normal pressure on a
   fraction ``1 - v`` of the width, while the soil packed in the grooves shears soil-on-soil
   across the full width — the normal terms of W and F_x are scaled by ``1 - v``.

Quadrature: fixed Gauss–Legendre on each zone separately (``n_nodes`` per zone, the pressure has a
kink at ``theta_M``) after the substitution ``distance-to-end = L v^2`` that removes the
``(theta_0 - theta)^n`` / ``(theta - theta_r)^n`` end-point singularity of the pressure;
vectorised over the angle nodes and over any batch of (z, sr).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mr_cosim.components.terrain.soil import DEFAULT_WHEEL, Soil, Wheel

__all__ = ["FLOAT_OPS", "RigidWheelModel", "WheelForces", "PRESSURE_FORMS", "slip_magnitude"]

PRESSURE_FORMS: tuple[str, ...] = ("bekker", "thesis_printed")


class WheelForces(NamedTuple):
    """Forces of the rigid wheel on soft soil (arrays or floats)."""

    W_N: NDArray[np.float64] | float
    """vertical soil reaction W [N] (Eq. 5.12)"""
    Fx_N: NDArray[np.float64] | float
    """drawbar pull F_x [N] (Eq. 5.13, corrected), positive forwards"""
    torque_Nm: NDArray[np.float64] | float
    """driving torque about the axle [N m]"""


def slip_magnitude(sr: ArrayLike) -> NDArray[np.float64]:
    """Slip magnitude used in Eq. 5.6: ``sr`` when driving, ``-sr/(1 - sr)`` when braking, in [0, 1]."""
    s = np.asarray(sr, dtype=float)
    neg = np.minimum(s, 0.0)
    braking = -neg / (1.0 - neg)
    return np.clip(np.where(s >= 0.0, s, braking), 0.0, 1.0)


@dataclass(frozen=True)
class RigidWheelModel:
    """Rigid wheel on a Bekker–Reece soil (Eqs. 5.5–5.13); see the module docstring.

    Args:
        soil: soil parameters (SI).
        wheel: wheel geometry.
        n_nodes: Gauss–Legendre nodes per pressure zone (>= 4).
        pressure_form: ``"bekker"`` (default) or ``"thesis_printed"`` (correction 1).
    """

    soil: Soil
    wheel: Wheel = DEFAULT_WHEEL
    n_nodes: int = 16
    pressure_form: Literal["bekker", "thesis_printed"] = "bekker"

    def __post_init__(self) -> None:
        if not isinstance(self.soil, Soil):
            raise TypeError(f"soil must be a mr_cosim.components.terrain.soil.Soil, got {type(self.soil).__name__}")
        if not isinstance(self.wheel, Wheel):
            raise TypeError(f"wheel must be a mr_cosim.components.terrain.soil.Wheel, got {type(self.wheel).__name__}")
        if int(self.n_nodes) != self.n_nodes or self.n_nodes < 4:
            raise ValueError(f"n_nodes must be an integer >= 4, got {self.n_nodes}")
        if self.pressure_form not in PRESSURE_FORMS:
            raise ValueError(f"pressure_form must be one of {PRESSURE_FORMS}, got {self.pressure_form!r}")
        x, w = np.polynomial.legendre.leggauss(int(self.n_nodes))
        v = 0.5 * (x + 1.0)
        wv = 0.5 * w
        # The pressure behaves like (distance to theta_0)^n at the front end and like
        # (distance to theta_r)^n at the rear end; substituting distance = L v^2 makes the
        # integrands smooth there (exponent 2n + 1), so Gauss-Legendre converges fast.
        object.__setattr__(self, "_uf", 1.0 - v * v)  # front zone: theta = theta_M + L1 u
        object.__setattr__(self, "_ur", v * v)  # rear zone: theta = theta_r + L2 u
        object.__setattr__(self, "_wq", 2.0 * v * wv)  # weights for both zones
        for name in ("_uf", "_ur", "_wq"):  # the scalar path loops over plain floats
            object.__setattr__(self, name + "_list", getattr(self, name).tolist())
        object.__setattr__(self, "_kernel", None)
        object.__setattr__(self, "_slope_kernel", None)
        s, R, b = self.soil, self.wheel.radius_m, self.wheel.width_m
        if self.pressure_form == "bekker":
            kp = (s.k_c_N_per_m_n1 / b + s.k_phi_N_per_m_n2) * R**s.n
        else:
            kp = (s.k_c_N_per_m_n1 + b * s.k_phi_N_per_m_n2) * (R / b) ** s.n
        object.__setattr__(self, "_kp", float(kp))
        object.__setattr__(self, "_tanphi", math.tan(s.phi_rad))

    # ------------------------------------------------------------------ angles
    @property
    def pressure_constant(self) -> float:
        """K_p [Pa] in ``p = K_p (cos theta - cos theta_0)^n``."""
        return self._kp  # type: ignore[attr-defined]

    def angles(
        self, z_m: ArrayLike, sr: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(theta_0, theta_M, theta_r) [rad] for sinkage z [m] and slip sr (Eqs. 5.6, 5.8)."""
        R = self.wheel.radius_m
        z = np.clip(np.asarray(z_m, dtype=float), 0.0, R)
        th0 = np.arccos(1.0 - z / R)
        lam = self.soil.rebound_ratio
        thr = -np.arccos(1.0 - lam * z / R) if lam > 0.0 else np.zeros_like(th0)
        thM = (self.soil.c1 + self.soil.c2 * slip_magnitude(sr)) * th0
        return th0, thM, thr

    # ------------------------------------------------------------ pointwise
    def pressure(self, theta: ArrayLike, z_m: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """Normal pressure p(theta) [Pa] (Eq. 5.5, two zones); 0 outside [theta_r, theta_0]."""
        th = np.asarray(theta, dtype=float)
        th0, thM, thr = self.angles(z_m, sr)
        front = th >= thM
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(thM > thr, (th - thr) / np.where(thM > thr, thM - thr, 1.0), 0.0)
        ang = np.where(front, th, th0 - frac * (th0 - thM))
        arg = np.maximum(np.cos(ang) - np.cos(th0), 0.0)
        inside = (th >= thr) & (th <= th0)
        return np.where(inside, self._kp * arg**self.soil.n, 0.0)  # type: ignore[attr-defined]

    def shear_displacement(self, theta: ArrayLike, z_m: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """Corrected Eq. 5.11: j = R_u[(theta_0 - theta) - (1 - sr)(sin theta_0 - sin theta)] [m]."""
        th = np.asarray(theta, dtype=float)
        th0, _, _ = self.angles(z_m, sr)
        s = np.asarray(sr, dtype=float)
        return self.wheel.radius_m * ((th0 - th) - (1.0 - s) * (np.sin(th0) - np.sin(th)))

    def shear_stress(self, theta: ArrayLike, z_m: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """Shear stress tau(theta) [Pa] (Eqs. 5.9, 5.10, corrections 2 and 4)."""
        p = self.pressure(theta, z_m, sr)
        j = self.shear_displacement(theta, z_m, sr)
        tmax = self.soil.c_Pa + p * self._tanphi  # type: ignore[attr-defined]
        th0, _, thr = self.angles(z_m, sr)
        th = np.asarray(theta, dtype=float)
        inside = (th >= thr) & (th <= th0)
        return np.where(inside, tmax * np.sign(j) * -np.expm1(-np.abs(j) / self.soil.k_x_m), 0.0)

    # ------------------------------------------------------------ integrals
    def forces(self, z_m: ArrayLike, sr: ArrayLike) -> WheelForces:
        """W, F_x, T for any broadcastable batch of sinkage z [m] and slip sr (Eqs. 5.12, 5.13)."""
        z, s = np.broadcast_arrays(np.asarray(z_m, dtype=float), np.asarray(sr, dtype=float))
        W, Fx, T = self._integrate(z, s, want_fx=True)
        return WheelForces(W, Fx, T)

    def vertical_reaction(self, z_m: ArrayLike, sr: ArrayLike) -> NDArray[np.float64]:
        """W [N] only (Eq. 5.12), for the sinkage solvers."""
        z, s = np.broadcast_arrays(np.asarray(z_m, dtype=float), np.asarray(sr, dtype=float))
        return self._integrate(z, s, want_fx=False)[0]

    def _integrate(self, z: NDArray[np.float64], s: NDArray[np.float64], want_fx: bool):
        R, b = self.wheel.radius_m, self.wheel.width_m
        soil = self.soil
        uf = self._uf  # type: ignore[attr-defined]
        ur = self._ur  # type: ignore[attr-defined]
        w = self._wq  # type: ignore[attr-defined]
        th0, thM, thr = self.angles(z, s)
        L1 = (th0 - thM)[..., None]
        L2 = (thM - thr)[..., None]
        th_front = thM[..., None] + L1 * uf
        th_rear = thr[..., None] + L2 * ur
        ph_rear = th0[..., None] - L1 * ur  # Eq. 5.5 zone-2 argument angle
        th = np.concatenate((th_front, th_rear), axis=-1)
        ph = np.concatenate((th_front, ph_rear), axis=-1)
        wl = np.concatenate((L1 * w, L2 * w), axis=-1)
        th0e = th0[..., None]
        arg = np.maximum(np.cos(ph) - np.cos(th0e), 0.0)
        p = self._kp * arg**soil.n  # type: ignore[attr-defined]
        j = R * ((th0e - th) - (1.0 - s[..., None]) * (np.sin(th0e) - np.sin(th)))
        tau = (soil.c_Pa + p * self._tanphi) * np.sign(j) * -np.expm1(-np.abs(j) / soil.k_x_m)  # type: ignore[attr-defined]
        ct, st = np.cos(th), np.sin(th)
        pn = (1.0 - self.wheel.void_ratio) * p
        W = R * b * np.sum(wl * (pn * ct + tau * st), axis=-1)
        if not want_fx:
            return W, None, None
        Fx = R * b * np.sum(wl * (tau * ct - pn * st), axis=-1)
        T = R * R * b * np.sum(wl * tau, axis=-1)
        return W, Fx, T

    def forces_scalar(self, z_m: float, sr: float) -> tuple[float, float, float]:
        """:meth:`forces` for one wheel and Python floats: (W [N], F_x [N], T [N m]).

        Runs the compiled twin installed by :meth:`use_scalar_kernel` when there is one, else
        :meth:`forces_arith` on Python floats (same quadrature, summed node by node).
        """
        kernel = self._kernel  # type: ignore[attr-defined]
        if kernel is not None:
            return kernel(float(z_m), float(sr))
        z = float(z_m)
        if z <= 0.0:  # lift-off (correction 6); forces_arith gives the same zeros, slower
            return 0.0, 0.0, 0.0
        return self.forces_arith(z, float(sr), FLOAT_OPS)

    def forces_slope_scalar(self, z_m: float, sr: float) -> tuple[float, float, float, float]:
        """(W, F_x, T, dW/dz [N/m]) for one wheel: the compiled twin installed as ``slope_kernel``
        (exact derivative of :meth:`forces_arith`), else a forward difference of 1e-8 R."""
        kernel = self._slope_kernel  # type: ignore[attr-defined]
        if kernel is not None:
            return kernel(float(z_m), float(sr))
        W, Fx, T = self.forces_scalar(z_m, sr)
        h = 1e-8 * self.wheel.radius_m
        return W, Fx, T, (self.forces_scalar(float(z_m) + h, sr)[0] - W) / h

    def forces_arith(self, z_m, sr, op):  # noqa: ANN001, ANN201 - floats or casadi SX
        """(W [N], F_x [N], T [N m]) of Eqs. 5.5-5.13 as plain arithmetic on scalars.

        ``op`` supplies ``cos, sin, acos, expm1, copysign, fabs, fmax, fmin`` for the scalar
        type: :data:`FLOAT_OPS` for Python floats, casadi's functions for SX symbols (the
        compiled kernel is generated from this same code).  No branch depends on ``z`` or ``sr``,
        so one expression covers every case: ``z <= 0`` gives zero-length zones and exact zeros.
        """
        R, b = self.wheel.radius_m, self.wheel.width_m
        soil = self.soil
        z = op.fmin(op.fmax(z_m, 0.0), R)
        th0 = op.acos(1.0 - z / R)
        lam = soil.rebound_ratio
        thr = -op.acos(1.0 - lam * z / R) if lam > 0.0 else 0.0
        neg = op.fmin(sr, 0.0)
        sm = op.fmin(op.fmax(sr, 0.0) - neg / (1.0 - neg), 1.0)  # slip_magnitude (correction 5)
        thM = (soil.c1 + soil.c2 * sm) * th0
        L1, L2 = th0 - thM, thM - thr
        c0, s0 = op.cos(th0), op.sin(th0)
        kp, n, tanphi, c = self._kp, soil.n, self._tanphi, soil.c_Pa  # type: ignore[attr-defined]
        keep, a1, ikx = 1.0 - self.wheel.void_ratio, 1.0 - sr, -1.0 / soil.k_x_m
        cos, sin, fmax = op.cos, op.sin, op.fmax
        W = Fx = T = 0.0
        for front, nodes, L in ((True, self._uf_list, L1), (False, self._ur_list, L2)):  # type: ignore[attr-defined]
            for u, w in zip(nodes, self._wq_list):  # type: ignore[attr-defined]
                th = thM + L1 * u if front else thr + L2 * u
                ct, st = cos(th), sin(th)
                p = kp * fmax((ct if front else cos(th0 - L1 * u)) - c0, 0.0) ** n  # Eq. 5.5, two zones
                j = R * ((th0 - th) - a1 * (s0 - st))  # Eq. 5.11 (correction 2)
                tau = (c + p * tanphi) * op.copysign(op.expm1(op.fabs(j) * ikx), j)  # Eq. 5.10 (correction 4)
                wl, pn = w * L, keep * p
                W += wl * (pn * ct + tau * st)
                Fx += wl * (tau * ct - pn * st)
                T += wl * tau
        return R * b * W, R * b * Fx, R * R * b * T

    def use_scalar_kernel(self, kernel, slope_kernel=None) -> None:  # noqa: ANN001
        """Route :meth:`forces_scalar` through ``kernel(z, sr) -> (W, F_x, T)``, a compiled twin
        of :meth:`forces_arith`, and :meth:`forces_slope_scalar` through ``slope_kernel(z, sr) ->
        (W, F_x, T, dW/dz)`` (``None`` restores the interpreted path)."""
        object.__setattr__(self, "_kernel", kernel)
        object.__setattr__(self, "_slope_kernel", slope_kernel)

    @property
    def scalar_kernel(self):  # noqa: ANN201
        """The installed compiled twin of :meth:`forces_arith`, or None."""
        return self._kernel  # type: ignore[attr-defined]

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_kernel"] = state["_slope_kernel"] = None  # a loaded library does not pickle; the copy runs interpreted
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)


class _FloatOps:
    """The scalar functions :meth:`RigidWheelModel.forces_arith` needs, for Python floats."""

    cos, sin, acos, expm1, copysign, fabs = math.cos, math.sin, math.acos, math.expm1, math.copysign, abs

    @staticmethod
    def fmax(a: float, b: float) -> float:
        return a if a > b else b

    @staticmethod
    def fmin(a: float, b: float) -> float:
        return a if a < b else b


#: :class:`_FloatOps`: ``op`` of :meth:`RigidWheelModel.forces_arith` for Python floats.
FLOAT_OPS = _FloatOps()
