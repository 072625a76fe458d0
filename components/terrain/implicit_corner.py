"""One implicit 1 ms sample of the quarter car on soft soil, and the component plant that steps
it (thesis Sections 5.7.1 and 6.6.4).

In each sample the damper force, the wheel-centre load (Eq. 5.24) and the quasi-static P-LUT
sinkage are solved together: the fixed point the iterative master reaches for the TyreSoil,
SprungBody and MRDamper FMUs in one macro step (end-of-step damper force and load, sprung inputs
blended ``(1 - b) * start + b * end``).  :func:`implicit_sample` is written in plain arithmetic so
that the off-road NMPC (:mod:`mr_cosim.components.control.nmpc.offroad`) evaluates the same sample
on casadi symbols.  SI units; displacements from the static equilibrium on the soil.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq

from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.terrain.offroad_quarter_car import static_equilibrium
from mr_cosim.components.terrain.plut import PLUT
from mr_cosim.components.terrain.slope import check_slope
from mr_cosim.components.vehicle.coupled_discrete import CoupledDiscreteQuarterCar, discretise_quarter_car
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams

#: Blend of start- and end-of-sample sprung inputs (the iterative master's default input_blend).
INPUT_BLEND_DEFAULT = 0.5


@dataclass(frozen=True)
class ImplicitCoupling:
    """Constants of one implicit sample (module docstring): sprung ZOH, loads, geometry."""

    model: CoupledDiscreteQuarterCar
    K_c: float
    F_static_N: float
    z_eq_m: float
    cos_theta: float = 1.0
    blend: float = INPUT_BLEND_DEFAULT

    @classmethod
    def build(
        cls,
        model: CoupledDiscreteQuarterCar,
        params: QuarterCarParams,
        z_eq_m: float,
        slope_rad: float = 0.0,
        blend: float = INPUT_BLEND_DEFAULT,
    ) -> ImplicitCoupling:
        if not 0.0 <= blend <= 1.0:
            raise ValueError(f"blend: expected 0 <= blend <= 1, got {blend!r}")
        return cls(
            model,
            params.K_c,
            (params.m_s + params.m_us) * params.g,
            float(z_eq_m),
            math.cos(check_slope(slope_rad)),
            float(blend),
        )

    def explicit_part(self, xs: Any, F_d: Any, Z_us: Any, Zdot_us: Any) -> tuple[Any, Any]:
        """Start-of-sample part of the sprung ZOH step: ``A_d x_s + (1-b)(B_d F_d + G_d w_s)``."""
        A, B, G, b = self.model.A_d, self.model.B_d[:, 0], self.model.G_d, 1.0 - self.blend
        c = [
            A[i, 0] * xs[0] + A[i, 1] * xs[1] + b * (B[i] * F_d + G[i, 0] * Z_us + G[i, 1] * Zdot_us) for i in range(2)
        ]
        return c[0], c[1]


def implicit_sample(
    cp: ImplicitCoupling,
    L: Any,
    z_vert: Any,
    c0: Any,
    c1: Any,
    Z_us_prev: Any,
    Z_r_next: Any,
    damper_end: Callable[[Any, Any], Any],
) -> tuple[Any, ...]:
    """End-of-sample ``(r, F_d, Z_s, Zdot_s, Z_us, Zdot_us)`` at the trial load ``L`` [N] with
    vertical wheel-centre sinkage ``z_vert`` [m] (module docstring).  ``c0, c1``:
    :meth:`ImplicitCoupling.explicit_part`; ``damper_end(x_rel, v_rel)``: saturated damper
    force at the end-of-sample current.  Plain arithmetic: numpy floats or casadi SX."""
    B, G, b, dt = cp.model.B_d[:, 0], cp.model.G_d, cp.blend, cp.model.dt_s
    Z_us = Z_r_next - (z_vert - cp.z_eq_m)
    Zdot_us = (Z_us - Z_us_prev) / dt
    p0 = c0 + b * (G[0, 0] * Z_us + G[0, 1] * Zdot_us)
    p1 = c1 + b * (G[1, 0] * Z_us + G[1, 1] * Zdot_us)
    F_d = (cp.F_static_N - cp.K_c * (p0 - Z_us) - L) / (1.0 + cp.K_c * b * B[0])  # Eq. 5.24
    Z_s = p0 + b * B[0] * F_d
    Zdot_s = p1 + b * B[1] * F_d
    r = F_d - damper_end(Z_s - Z_us, Zdot_s - Zdot_us)
    return r, F_d, Z_s, Zdot_s, Z_us, Zdot_us


def wheel_load_N(cp: ImplicitCoupling, x_rel: Any, F_d: Any) -> Any:
    """Eq. 5.24: ``F_z = F_static - K_c x_rel - F_d`` [N]."""
    return cp.F_static_N - cp.K_c * x_rel - F_d


class OffroadQuarterCarPlant:
    """Component-level off-road quarter car with the implicit sample of the module docstring.

    Sprung ZOH (Eq. 6.9, inputs blended like the iterative master), the plant's
    :class:`mr_cosim.components.damper.mr_damper.MRDamper` (lag advanced first, then its force at the
    end-of-step deflection and rate) and the P-LUT sinkage at slip ``sr`` (table lookup,
    :meth:`PLUT.sinkage_scalar`); the load is the root of ``r(L)`` (``brentq``).  Displacements
    from the static equilibrium at ``sr_eq`` (the TyreSoil FMU's ``sr_eq``).
    (How closely it follows the co-simulated FMU plant: docs/design-notes.md.)
    """

    def __init__(
        self,
        damper: MRDamper,
        plut: PLUT,
        params: QuarterCarParams,
        sr: float,
        dt_s: float = 1e-3,
        sr_eq: float = 0.0,
        slope_rad: float = 0.0,
        blend: float = INPUT_BLEND_DEFAULT,
    ) -> None:
        self.damper, self.plut, self.params = damper, plut, params
        self.sr, self.dt_s = float(sr), float(dt_s)
        self.equilibrium = static_equilibrium(plut, params, sr_eq)
        model = discretise_quarter_car(params, dt_s, damper.tau_s)
        self.cp = ImplicitCoupling.build(model, params, self.equilibrium.z_eq_m, slope_rad, blend)
        self.xs = np.zeros(2)
        self.Z_us_m = self.Zdot_us_m_s = 0.0
        self.F_d_N = self.damper.force(0.0, 0.0)
        self.load_N = float(wheel_load_N(self.cp, 0.0, self.F_d_N))
        self.residual_N = 0.0

    def nmpc_state(self) -> np.ndarray:
        d = self.damper.get_state()
        return np.array([*self.xs, self.Z_us_m, self.Zdot_us_m_s, d["i_eff_A"], d["v_prev_mps"], d["accel_sign"]])

    def sinkage_vertical_m(self, L: float, sr: float) -> float:
        c = self.cp.cos_theta
        return self.plut.sinkage_scalar(L * c, sr) / c

    def step(self, i_cmd_A: float, z_r_next_m: float, sr: float | None = None) -> tuple[float, float]:
        """One step; ``z_r_next_m`` = road under the wheel at the end of the step, ``sr`` the
        slip of this step (default: the constructor's).  Returns ``(F_d, Zddot_s)`` at the
        start of the step."""
        sr = self.sr if sr is None else float(sr)
        zs, vs = self.xs
        zus, zdus, F0 = self.Z_us_m, self.Zdot_us_m_s, self.F_d_N
        zdd = float(
            self.cp.model.C_d[6] @ self.xs
            + self.cp.model.D_d[6, 0] * F0
            + self.cp.model.G_d1[6] @ np.array([zus, zdus])
        )
        self.damper.step(zs - zus, vs - zdus, i_cmd_A, self.dt_s)  # lag -> t + dt; v_prev = v_k
        c0, c1 = self.cp.explicit_part(self.xs, F0, zus, zdus)

        def sample(L: float) -> tuple[float, ...]:
            return implicit_sample(
                self.cp, L, self.sinkage_vertical_m(L, sr), c0, c1, zus, float(z_r_next_m), self.damper.force
            )

        lo, hi, width = self.load_N - 200.0, self.load_N + 200.0, 200.0
        while sample(lo)[0] < 0.0 or sample(hi)[0] > 0.0:  # r decreases in L: widen the bracket
            width *= 4.0
            lo, hi = self.load_N - width, self.load_N + width
            if width > 1e8:
                raise RuntimeError("OffroadQuarterCarPlant: no load bracket for the implicit sample")
        L = brentq(lambda x: sample(x)[0], lo, hi, xtol=1e-10, rtol=1e-14)
        r, F, zs1, vs1, zus1, zdus1 = sample(L)
        self.xs = np.array([zs1, vs1])
        self.Z_us_m, self.Zdot_us_m_s, self.F_d_N = zus1, zdus1, F
        self.load_N, self.residual_N = float(L), float(r)
        return F0, zdd


__all__ = ["INPUT_BLEND_DEFAULT", "ImplicitCoupling", "OffroadQuarterCarPlant", "implicit_sample", "wheel_load_N"]
