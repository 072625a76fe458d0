"""Quarter car on soft soil: static equilibrium and quasi-static unsprung motion (Section 5.7).

Coordinates follow docs/ARCHITECTURE.md: displacements positive up, measured from the static
equilibrium *on the soil* unless a name ends in ``_abs``; ``x_rel = Z_s - Z_us`` (extension
positive); the damper force ``F_d`` is positive when it resists extension, so it acts upwards on
the wheel (Eq. 4.2).

* Wheel-centre load (Eq. 5.24). The thesis writes ``F_z = K_c (Z_s - Z_us) + F_d + m_us g`` with the
  spring term meaning the static-preloaded spring force; in the project's sign convention the load
  pressed into the soil is ``F_z = (m_s + m_us) g - K_c x_rel - F_d`` (= ``F_i + (m_s + m_us) g``).
* Static equilibrium (Fig. 5.13): ``W(z_eq, sr) = (m_s + m_us) g``; the spring is compressed by
  ``m_s g / K_c``. :func:`static_equilibrium` solves it by bisection;
  :func:`settle_expanded_quarter_car` finds it the way the thesis did — by simulating the
  expanded two-mass system with the soil reaction W(z) (Eq. 5.23) until it settles — and the
  tests check both agree.
* Quasi-static unsprung motion (Section 5.7.1): the unsprung states are replaced by the sinkage
  from the P-LUT at the current load, ``Z_us = Z_r - (z(F_z, sr) - z_eq)`` and ``Zdot_us`` its
  backward difference. :class:`QuasiStaticUnsprung` does this each plant step.

  Algebraic loop: ``F_z`` depends on ``Z_us`` and ``Z_us`` on ``F_z``. The loop gain is
  ``K_c dz/dF_z`` (about 1.4–1.8 on the Table 5.1 soils at the static load, i.e. the soil is softer than
  the suspension spring), so feeding back ``Z_us`` of the previous step diverges.
  :meth:`QuasiStaticUnsprung.step_coupled` therefore takes ``Z_s`` and ``F_d`` and solves the
  loop exactly inside the step (monotone in ``F_z``: ``1 + K_c dz/dF > 0``, Brent's method);
  :meth:`QuasiStaticUnsprung.step_from_load` takes ``F_z`` directly for callers that already
  solved it.
* Dynamic contact (Eq. 5.23), kept open as an alternative: :func:`dynamic_contact_accel` gives
  ``Zdd_us`` from ``m_us Zdd_us = K_c x_rel + F_d + W(z) - (m_s + m_us) g`` with the sinkage from
  the geometry, ``z = z_eq - (Z_us - Z_r)``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from mr_cosim.components.terrain.longitudinal_contact import (
    DEFAULT_CONTACT,
    ContactSettings,
    LongitudinalContact,
    travel_slip,
)
from mr_cosim.components.terrain.plut import (
    DEFAULT_ONLINE_TOL_N,
    EXACT_SINKAGE_RTOL,
    PLUT,
    WheelState,
    exact_load_tol,
)
from mr_cosim.components.terrain.sinkage import CONVERGED, LIFT_OFF, static_sinkage
from mr_cosim.components.terrain.slope import check_slope
from mr_cosim.components.terrain.tyre_soil import RigidWheelModel
from mr_cosim.components.terrain.wheel_longitudinal import V_EPS_M_S
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams

__all__ = [
    "wheel_centre_load_N",
    "StaticEquilibrium",
    "static_equilibrium",
    "settle_expanded_quarter_car",
    "UnsprungState",
    "QuasiStaticUnsprung",
    "dynamic_contact_accel",
    "CornerOutputs",
    "TyreSoilCorner",
]


def wheel_centre_load_N(x_rel_m: float, F_d_N: float, params: QuarterCarParams = QuarterCarParams()) -> float:
    """F_z = (m_s + m_us) g - K_c x_rel - F_d [N] (Eq. 5.24 in the project's sign convention)."""
    return (params.m_s + params.m_us) * params.g - params.K_c * float(x_rel_m) - float(F_d_N)


class StaticEquilibrium(NamedTuple):
    """Static equilibrium of the quarter car on a soil at a slip (Fig. 5.13)."""

    F_z_static_N: float
    """(m_s + m_us) g [N]"""
    sr: float
    z_eq_m: float
    """static sinkage [m]"""
    Z_us_abs_m: float
    """wheel-centre height relative to touching the undisturbed surface [m] (= -z_eq)"""
    Z_s_abs_m: float
    """sprung-mass height relative to its position with the wheel touching the surface and the
    spring at free length [m] (= -z_eq - m_s g / K_c)"""
    spring_compression_m: float
    """m_s g / K_c [m]"""
    Fx_N: float
    """drawbar pull at equilibrium [N]"""
    residual_N: float
    status: int


def _model_of(source: PLUT | RigidWheelModel) -> RigidWheelModel:
    if isinstance(source, PLUT):
        return source.model
    if isinstance(source, RigidWheelModel):
        return source
    raise TypeError(f"expected a PLUT or RigidWheelModel, got {type(source).__name__}")


def static_equilibrium(
    source: PLUT | RigidWheelModel,
    params: QuarterCarParams = QuarterCarParams(),
    sr: float = 0.0,
    tol_N: float = 1e-3,
) -> StaticEquilibrium:
    """Static equilibrium on the soil at slip ``sr`` by bisection (W(z) = (m_s + m_us) g)."""
    model = _model_of(source)
    F = (params.m_s + params.m_us) * params.g
    sol = static_sinkage(model, F, sr, tol_N=tol_N)
    z = float(sol.z_m)
    W, Fx, _ = model.forces_scalar(z, sr)
    comp = params.m_s * params.g / params.K_c
    return StaticEquilibrium(F, float(sr), z, -z, -z - comp, comp, Fx, float(sol.residual_N), int(sol.status))


def settle_expanded_quarter_car(
    model: RigidWheelModel,
    params: QuarterCarParams = QuarterCarParams(),
    sr: float = 0.0,
    t_end_s: float = 20.0,
) -> dict[str, float]:
    """Simulate the expanded quarter car on soil from rest until it settles (Fig. 5.13).

    Absolute coordinates (``_abs``: zero with the wheel touching the surface and the spring at
    free length), linear damper ``K_d``, soil reaction ``W(z, sr)`` with ``z = max(-Z_us_abs, 0)``::

        m_s  Zdd_s  = -K_c (Z_s - Z_us) - K_d (Zd_s - Zd_us) - m_s g
        m_us Zdd_us =  K_c (Z_s - Z_us) + K_d (Zd_s - Zd_us) - m_us g + W(z, sr)   (Eq. 5.23)

    The in-phase (body + wheel on soil) mode is damped only through the relative velocity
    across ``K_d`` (the soil model has no damping), about exp(-0.6 t) on dry sand, hence the
    20 s default. Returns the final ``Z_s_abs_m``, ``Z_us_abs_m``, velocities and ``W_N``.
    """
    if params.K_d <= 0.0:
        raise ValueError("settle_expanded_quarter_car needs K_d > 0 to settle")
    ms, mus, kc, kd, g = params.m_s, params.m_us, params.K_c, params.K_d, params.g

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        zs, zus, vs, vus = y
        W = model.forces_scalar(max(-zus, 0.0), sr)[0]
        fs = kc * (zs - zus) + kd * (vs - vus)
        return [vs, vus, (-fs - ms * g) / ms, (fs - mus * g + W) / mus]

    sol = solve_ivp(rhs, (0.0, t_end_s), [0.0, 0.0, 0.0, 0.0], method="LSODA", rtol=1e-9, atol=1e-12)
    if not sol.success:
        raise RuntimeError(f"expanded quarter-car settling failed: {sol.message}")
    zs, zus, vs, vus = sol.y[:, -1]
    return {
        "Z_s_abs_m": float(zs),
        "Z_us_abs_m": float(zus),
        "Zdot_s_m_s": float(vs),
        "Zdot_us_m_s": float(vus),
        "W_N": float(model.forces_scalar(max(-zus, 0.0), sr)[0]),
    }


def dynamic_contact_accel(
    x_rel_m: float,
    F_d_N: float,
    Z_us_m: float,
    Z_r_m: float,
    z_eq_m: float,
    sr: float,
    model: RigidWheelModel,
    params: QuarterCarParams = QuarterCarParams(),
) -> float:
    """Zdd_us [m/s^2] of the dynamic-contact variant (Eq. 5.23, equilibrium coordinates).

    ``m_us Zdd_us = K_c x_rel + F_d + W(z, sr) - (m_s + m_us) g`` with ``z = z_eq - (Z_us - Z_r)``
    (clipped at 0: lift-off gives W = 0).
    """
    z = max(z_eq_m - (float(Z_us_m) - float(Z_r_m)), 0.0)
    W = model.forces_scalar(z, sr)[0]
    return (params.K_c * float(x_rel_m) + float(F_d_N) + W - (params.m_s + params.m_us) * params.g) / params.m_us


class UnsprungState(NamedTuple):
    """Outputs of one quasi-static step (what the TyreSoil FMU publishes)."""

    Z_us_m: float
    """unsprung displacement from equilibrium [m]"""
    Zdot_us_m_s: float
    """its rate (backward difference) [m/s]"""
    F_z_N: float
    """wheel-centre load [N]"""
    z_m: float
    """sinkage [m]"""
    W_N: float
    Fx_N: float
    torque_Nm: float
    fallback: bool
    status: int


@dataclass
class QuasiStaticUnsprung:
    """Section 5.7.1: unsprung motion from the P-LUT sinkage at the current load.

    Args:
        plut: P-LUT of the soil/wheel.
        params: quarter-car parameters (mr_cosim.components.vehicle.quarter_car).
        sr_eq: slip at which the static equilibrium (the zero of Z_us) is taken.
        tol_N: online P-LUT tolerance [N].
        exact_rtol: refine the sinkage to ``|W - F_z| <= exact_rtol F_z`` (default
            :data:`~mr_cosim.components.terrain.plut.EXACT_SINKAGE_RTOL`; ``None``: keep the P-LUT
            value within ``tol_N``, thesis Appendix D; :meth:`mr_cosim.components.terrain.plut.PLUT.evaluate_scalar`).
    """

    plut: PLUT
    params: QuarterCarParams = QuarterCarParams()
    sr_eq: float = 0.0
    tol_N: float = DEFAULT_ONLINE_TOL_N
    exact_rtol: float | None = EXACT_SINKAGE_RTOL

    def __post_init__(self) -> None:
        if not isinstance(self.plut, PLUT):
            raise TypeError(f"plut must be a mr_cosim.components.terrain.plut.PLUT, got {type(self.plut).__name__}")
        self.equilibrium = static_equilibrium(self.plut, self.params, self.sr_eq)
        self.reset()

    def reset(self) -> None:
        """Back to the static equilibrium (Z_us = 0, at rest)."""
        self.Z_us_m = 0.0
        self.Zdot_us_m_s = 0.0
        self.started = False

    def get_state(self) -> dict[str, Any]:
        return {"Z_us_m": self.Z_us_m, "Zdot_us_m_s": self.Zdot_us_m_s, "started": self.started}

    def set_state(self, state: dict[str, Any]) -> None:
        self.Z_us_m = float(state["Z_us_m"])
        self.Zdot_us_m_s = float(state["Zdot_us_m_s"])
        self.started = bool(state["started"])

    def _advance(self, Z_us: float, dt_s: float) -> float:
        zdot = (Z_us - self.Z_us_m) / dt_s if self.started else 0.0
        self.Z_us_m, self.Zdot_us_m_s, self.started = Z_us, zdot, True
        return zdot

    def step_from_load(self, F_z_N: float, sr: float, dt_s: float, Z_r_m: float = 0.0) -> UnsprungState:
        """One step given the wheel-centre load F_z [N] (Eq. 5.24 computed by the caller)."""
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
        ws = self.plut.evaluate_scalar(F_z_N, sr, self.tol_N, exact_load_tol(self.exact_rtol, F_z_N))
        Z_us = float(Z_r_m) - (ws.z_m - self.equilibrium.z_eq_m)
        zdot = self._advance(Z_us, dt_s)
        return UnsprungState(
            Z_us, zdot, float(max(F_z_N, 0.0)), ws.z_m, ws.W_N, ws.Fx_N, ws.torque_Nm, ws.fallback, ws.status
        )

    def solve_load(self, Z_s_m: float, F_d_N: float, sr: float, Z_r_m: float = 0.0, theta_rad: float = 0.0) -> float:
        """Load F_z [N] closing the algebraic loop F_z = F_static - K_c (Z_s - Z_us(F_z)) - F_d.

        With ``Z_us = Z_r - (z(F_z) - z_eq)`` this is ``F + K_c z(F, sr) = a`` with
        ``a = F_static - K_c (Z_s - Z_r - z_eq) - F_d``. At fixed slip the table sinkage is
        piecewise linear in F, so the root is found exactly: locate the load segment where
        ``F_i + K_c z_i`` brackets ``a`` (monotone) and solve the linear piece (linear
        extrapolation beyond the grid, as the table lookup does). Returns 0 when even an unloaded
        wheel (z = 0) would be pulled off the soil (``a <= 0``, lift-off).

        On a slope (``theta_rad``, :mod:`mr_cosim.components.terrain.slope`) the sinkage is taken at the normal load
        ``F cos theta`` and the wheel centre drops by ``z / cos theta`` vertically, so the loop is
        ``F_n + K_c z(F_n) = a cos theta`` in the normal load ``F_n = F cos theta``.
        """
        p = self.params
        a = self.loop_load(Z_s_m, F_d_N, Z_r_m, theta_rad)
        if a <= 0.0:
            return 0.0
        c = math.cos(theta_rad)
        P = self.plut
        ys = P._slips_list
        s = float(sr)
        j = min(max(bisect.bisect_right(ys, s) - 1, 0), len(ys) - 2)
        u = (s - ys[j]) / (ys[j + 1] - ys[j])
        w0, K = 1.0 - u, p.K_c
        rows, loads = P._z_rows, P._loads_list

        def zcol(k: int) -> float:  # the sinkage column at slip s, row k (same floats as vectorised)
            r = rows[k]
            return w0 * r[j] + u * r[j + 1]

        # g_k = F_k + K_c z_k increases with k: binary search for the first g_k > a (only the
        # ~log2(n) rows visited are interpolated)
        lo, hi = 0, len(loads)
        while lo < hi:
            mid = (lo + hi) // 2
            if a < loads[mid] + K * zcol(mid):
                hi = mid
            else:
                lo = mid + 1
        i = min(max(lo - 1, 0), len(loads) - 2)
        F0, F1 = loads[i], loads[i + 1]
        z0, z1 = zcol(i), zcol(i + 1)
        slope = (z1 - z0) / (F1 - F0)
        F = F0 + (a - (F0 + K * z0)) / (1.0 + K * slope)
        if F <= 0.0 or P.sinkage_scalar(F, s) <= 0.0:
            # below the first grid load the sinkage may extrapolate to 0: solve F + K_c z(F) = a there
            F = brentq(lambda f: f - a + p.K_c * P.sinkage_scalar(f, s), 0.0, a, xtol=1e-12)
        return float(F) / c

    def loop_load(self, Z_s_m: float, F_d_N: float, Z_r_m: float = 0.0, theta_rad: float = 0.0) -> float:
        """``a cos theta`` [N] of the loop ``F_n + K_c z(F_n) = a cos theta`` (:meth:`solve_load`),
        ``a = F_static - K_c (Z_s - Z_r - z_eq) - F_d``; ``<= 0``: lift-off."""
        a = (
            self.equilibrium.F_z_static_N
            - self.params.K_c * (float(Z_s_m) - float(Z_r_m) - self.equilibrium.z_eq_m)
            - float(F_d_N)
        )
        return a * math.cos(theta_rad) if a > 0.0 else a

    def exact_loop(self, a_n: float, sr: float, F_n_guess: float) -> WheelState | None:
        """The loop of :meth:`solve_load` on the exact sinkage, ``W(z) + K_c z = a_n`` to
        ``exact_rtol`` of the load (:meth:`mr_cosim.components.terrain.plut.PLUT.solve_exact`
        from the table sinkage at ``F_n_guess``); the normal load is then ``W(z)`` (residual 0).
        ``None`` without ``exact_rtol`` or where the steps do not converge (counted in
        ``plut.inexact_count``): the caller keeps the P-LUT path."""
        tol = exact_load_tol(self.exact_rtol, F_n_guess)  # of the load, not of a_n (which holds K_c z_eq)
        if tol is None:
            return None
        root = self.plut.solve_exact(sr, a_n, self.params.K_c, F_n_guess, tol)
        if root is None:
            self.plut.inexact_count += 1
            return None
        z, W, Fx, T = root
        return WheelState(z, W, Fx, T, 0.0, False, CONVERGED)

    def step_coupled(self, Z_s_m: float, F_d_N: float, sr: float, dt_s: float, Z_r_m: float = 0.0) -> UnsprungState:
        """One step given the sprung displacement Z_s [m] and damper force F_d [N].

        Solves the load–sinkage loop inside the step (see module docstring), then evaluates the
        P-LUT forces at that load. Lift-off gives z = 0, zero forces, status LIFT_OFF.
        """
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
        for name, v in (("Z_s_m", Z_s_m), ("F_d_N", F_d_N), ("sr", sr), ("Z_r_m", Z_r_m)):
            if not math.isfinite(float(v)):
                raise ValueError(f"{name} must be finite, got {v!r}")
        F = self.solve_load(Z_s_m, F_d_N, sr, Z_r_m)
        if F <= 0.0:
            Z_us = float(Z_r_m) + self.equilibrium.z_eq_m
            zdot = self._advance(Z_us, dt_s)
            return UnsprungState(Z_us, zdot, 0.0, 0.0, 0.0, 0.0, 0.0, False, LIFT_OFF)
        ws = self.exact_loop(self.loop_load(Z_s_m, F_d_N, Z_r_m), sr, F)
        if ws is None:
            ws = self.plut.evaluate_scalar(F, sr, self.tol_N)
        else:
            F = ws.W_N  # the exact loop: the load is the soil reaction at its sinkage
        Z_us = float(Z_r_m) - (ws.z_m - self.equilibrium.z_eq_m)
        zdot = self._advance(Z_us, dt_s)
        return UnsprungState(Z_us, zdot, F, ws.z_m, ws.W_N, ws.Fx_N, ws.torque_Nm, ws.fallback, ws.status)


class CornerOutputs(NamedTuple):
    """One step of :class:`TyreSoilCorner` (the TyreSoil FMU outputs, docs/using_fmus.md)."""

    Z_us_m: float
    """unsprung (wheel-centre) displacement from the equilibrium on the soil [m]"""
    Zdot_us_m_s: float
    """its rate [m/s]"""
    Fx_N: float
    """net longitudinal force along the terrain (soil tangential force minus the slope's gravity component) [N]"""
    W_N: float
    """vertical soil reaction (rotated back to the vertical on a slope) [N]"""
    V_x_m_s: float
    """wheel speed along the terrain after the step (Eq. 5.1 / 5.21) [m/s]"""
    sr: float
    """slip ratio used in the step (Eq. 5.3 in the travel frame, regularised)"""
    z_m: float
    """static sinkage normal to the terrain [m] (P-LUT)"""
    F_z_N: float
    """wheel-centre vertical load [N] (Eq. 5.24)"""
    torque_Nm: float
    """driving torque [N m]"""
    fallback: bool
    status: int
    z_dig_m: float = 0.0
    """excavation (dig-in) depth below the static rut [m]"""
    held: bool = False
    """the body is held at V = 0 by the soil (static hold)"""
    stuck: bool = False
    """driven wheel not advancing for the stuck hold time"""
    t_stuck_s: float = -1.0
    """time [s] from the corner's start at which it became stuck (-1: never)"""
    V_slope_m_s: float = 0.0
    """along-slope body (travel) speed after the step, the speed the slip is taken from [m/s]"""


@dataclass
class TyreSoilCorner:
    """Per-step off-road corner model for the TyreSoil FMU (Sections 5.2, 5.6, 5.7.1).

    Each :meth:`step` takes the wheel angular velocity, the slope and either the sprung
    displacement and damper force (the loop F_z <-> Z_us is then closed inside the step) or the
    load F_z, and returns Z_us, Zdot_us, F_x, W, V_x, sr and z. Slip is evaluated in the travel frame
    from the wheel speed at the start of the step; the body speed then advances by Eq. 5.1 with the
    net along-slope force, held at zero while the soil can hold it, and the wheel digs in while it
    slips without advancing (:mod:`mr_cosim.components.terrain.longitudinal_contact`); Eq. 5.21 on a slope.

    Along-slope gravity is ``(m_s + m_us) g sin theta``: the suspension forces are internal to the
    corner, so only the weight and the soil reaction act on it along the slope (the dynamic load
    F_z would add the vertical inertia of the two masses, ``-m_s Zdd_s - m_us Zdd_us``, to the
    longitudinal balance). The sinkage is taken at the dynamic normal load ``F_z cos theta``.

    Args:
        plut: P-LUT of the soil/wheel.
        params: quarter-car parameters; ``m_s + m_us`` is the longitudinal mass of Eq. 5.1.
        V0_m_s: initial wheel speed [m/s].
        sr_eq: slip of the static equilibrium that defines Z_us = 0.
        tol_N: online P-LUT tolerance [N].
        exact_rtol: relative load residual the sinkage is refined to (``None``: the P-LUT value
            within ``tol_N``), as in :class:`QuasiStaticUnsprung`.
        contact: :class:`mr_cosim.components.terrain.longitudinal_contact.ContactSettings`.
        weight_N: weight pulled down the slope [N]; default ``(m_s + m_us) g``. A single wheel under
            a constant load (Figs. 5.8-5.10) passes that load: its weight is what it carries.
    """

    plut: PLUT
    params: QuarterCarParams = QuarterCarParams()
    V0_m_s: float = 0.0
    sr_eq: float = 0.0
    tol_N: float = DEFAULT_ONLINE_TOL_N
    contact: ContactSettings = DEFAULT_CONTACT
    weight_N: float | None = None
    exact_rtol: float | None = EXACT_SINKAGE_RTOL

    def __post_init__(self) -> None:
        self.vertical = QuasiStaticUnsprung(self.plut, self.params, self.sr_eq, self.tol_N, self.exact_rtol)
        self.longitudinal = LongitudinalContact(self.plut, self.contact, self.V0_m_s, self.tol_N, self.params.g)
        self.reset()

    def reset(self) -> None:
        self.V_x_m_s = float(self.V0_m_s)
        self.z_prev_m: float | None = None
        self.vertical.reset()
        self.longitudinal.reset()

    @property
    def V_body_m_s(self) -> float:
        return self.longitudinal.V_body_m_s

    def get_state(self) -> dict[str, Any]:
        return {
            "V_x_m_s": self.V_x_m_s,
            "z_prev_m": self.z_prev_m,
            "vertical": self.vertical.get_state(),
            "longitudinal": self.longitudinal.get_state(),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.V_x_m_s = float(state["V_x_m_s"])
        self.z_prev_m = None if state["z_prev_m"] is None else float(state["z_prev_m"])
        self.vertical.set_state(state["vertical"])
        self.longitudinal.set_state(state["longitudinal"])

    def step(
        self,
        dt_s: float,
        omega_rad_s: float,
        theta_rad: float = 0.0,
        Z_s_m: float | None = None,
        F_d_N: float | None = None,
        F_z_N: float | None = None,
        Z_r_m: float = 0.0,
    ) -> CornerOutputs:
        """Advance one step of ``dt_s`` [s]; give ``(Z_s_m, F_d_N)`` or ``F_z_N`` (module docstring)."""
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
        th = check_slope(theta_rad)
        c, sn = math.cos(th), math.sin(th)
        R = self.plut.wheel.radius_m
        lon = self.longitudinal
        # slip from the along-slope body speed (the sinkage rate of Eq. 5.21 is normal to the slope,
        # and feeding its backward difference into the slip would close a destabilising loop);
        # a body held at rest has no travel speed yet
        V_slip = lon.V_body_m_s if abs(lon.V_body_m_s) >= lon.settings.v_stick_m_s else 0.0
        sr, _ = travel_slip(omega_rad_s, V_slip, R, V_EPS_M_S)
        Z_r_eff = float(Z_r_m) - lon.z_dig_m / c  # the dug hole lowers the surface under the wheel
        if F_z_N is None:
            if Z_s_m is None or F_d_N is None:
                raise ValueError("give either F_z_N or both Z_s_m and F_d_N")
            F = self.vertical.solve_load(Z_s_m, F_d_N, sr, Z_r_eff, th)
        else:
            F = float(F_z_N)
            if not math.isfinite(F):
                raise ValueError(f"F_z_N must be finite, got {F_z_N!r}")
        zeq = self.vertical.equilibrium.z_eq_m
        M = self.params.m_s + self.params.m_us
        F_par = (M * self.params.g if self.weight_N is None else self.weight_N) * sn
        if F <= 0.0:  # lift-off: no soil force, wheel at the surface
            ws = WheelState(0.0, 0.0, 0.0, 0.0, 0.0, False, LIFT_OFF)
            Fn = 0.0
        elif F_z_N is None:  # the load-sinkage loop, on the exact sinkage where it converges
            Fn = F * c
            ws = self.vertical.exact_loop(self.vertical.loop_load(Z_s_m, F_d_N, Z_r_eff, th), sr, Fn)
            if ws is None:
                ws = self.plut.evaluate_scalar(Fn, sr, self.tol_N)
            else:
                Fn = ws.W_N
                F = Fn / c
        else:
            Fn = F * c
            ws = self.plut.evaluate_scalar(Fn, sr, self.tol_N, exact_load_tol(self.exact_rtol, Fn))
        out = lon.advance(dt_s, omega_rad_s, Fn, F_par, M, ws, sr, V_slip)
        z = ws.z_m
        d = travel_slip(omega_rad_s, V_slip, R, V_EPS_M_S)[1]
        W = (ws.W_N * c + out.Fx_soil_N * sn) if F > 0.0 else 0.0
        Z_us = Z_r_eff - (z / c - zeq)
        Zdot_us = self.vertical._advance(Z_us, dt_s)
        zdot = 0.0 if self.z_prev_m is None else (z - self.z_prev_m) / dt_s
        self.z_prev_m = z
        self.V_x_m_s = out.V_body_m_s + zdot * sn  # Eq. 5.21 (non-accumulating form)
        return CornerOutputs(
            Z_us,
            Zdot_us,
            out.Fx_net_N,
            W,
            self.V_x_m_s,
            sr,
            z,
            max(F, 0.0),
            d * ws.torque_Nm,
            ws.fallback,
            ws.status,
            out.z_dig_m,
            out.held,
            out.stuck,
            out.t_stuck_s,
            out.V_body_m_s,
        )


__all__ += ["CONVERGED", "LIFT_OFF"]
