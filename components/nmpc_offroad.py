"""Off-road quarter-car NMPC (thesis Section 6.6.4): unsprung motion from the P-LUT sinkage.

On soft soil the unsprung subsystem is replaced by the quasi-static sinkage of the rigid wheel
(Section 5.7.1, :class:`components.offroad_quarter_car.QuasiStaticUnsprung`):
``Z_us = Z_r - (z(F_z, sr) - z_eq)`` with the P-LUT sinkage ``z`` (Eq. 6.23) at the wheel-centre
load ``F_z = F_static - K_c (Z_s - Z_us) - F_d`` (Eq. 5.24 in the project's convention) and
``Zdot_us`` its backward difference.  The load depends on ``Z_us`` and ``Z_us`` on the load;
the plant closes this algebraic loop exactly (its loop gain ``K_c dz/dF`` exceeds 1 on the
Table 5.1 soils, so the explicit lag of Eq. 6.23 as printed would diverge).  The prediction
does the same without a root solve: at the slip held constant over the horizon (Section
6.6.4) the table sinkage is piecewise linear in the load, so with
``a = F_static - K_c (Z_s - Z_r - z_eq) - F_d`` the loop ``F + K_c z(F) = a`` has the piecewise
linear solution ``z(a)`` with knots ``g_i = F_i + K_c z_i`` and values ``z_i`` (hinge form in
casadi SX, linear extrapolation as the table lookup; ``a <= 0`` is lift-off, ``z = 0``).

Sample ``k -> k+1`` (plant :class:`OffroadQuarterCarPlant`, same order): damper force at
``(x_rel_k, v_rel_k, i_e|k)``; sprung ZOH step (Eq. 6.9) with ``w_s = [Z_us_k, Zdot_us_k]``;
unsprung from the loop at ``Z_s_k+1``, ``F_k`` and ``Z_r_k+1`` (so the preview is the road at
samples k+1 ... k+N, ``preview_heights(..., first_index=1)``).

Equilibrium corrections (Eqs. 6.21-6.27): the controller linearises about the passive
equilibrium at ``sr_eq_controller`` (thesis 0.2) while the plant's displacements are measured
from its own equilibrium (slip ``sr_eq`` of its QuasiStaticUnsprung).  A rigid wheel sinks the
wheel centre and the body together, so ``Z_s,corr = Z_us,corr = z_eq(plant) - z_eq(controller)``:
Eqs. 6.21-6.22 shift the measured displacements, Eqs. 6.25-6.26 the predicted output rows 1-2,
and the deflection row (Eq. 6.27) is unchanged.  Units SI.

Known limitation (measured, not hidden): the plant helper couples the damper explicitly --
``F_d`` uses ``Zdot_us`` of the previous step, which is the backward difference of a sinkage
that responds algebraically to ``F_d``.  The loop gain is about ``C_damper / dt * dz/dF``
(~1e2 at 1 ms with the RD-8041 pre-yield damping ~1e4 N s/m and dz/dF ~ 1e-5 m/N), so with
the shipped damper tables this quasi-static off-road plant chatters (``Zdot_us`` ~ 90 m/s) even
at rest; only damping below ~1e2 N s/m is stable.  The prediction reproduces the plant either
way (tested with a weak damper), but a usable off-road closed loop needs the damper force,
load and sinkage solved together in the step (an implicit coupling in the plant and the
same in the prediction), which is not built yet.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from components.current_lag import lag_step
from components.damper_models import saturate_force
from components.mr_damper import MRDamper
from components.nmpc_prediction import (
    N_STATE,
    CoupledDiscreteQuarterCar,
    DamperForce,
    accel_sign_next,
)
from components.nmpc_quarter_car import NMPCSettings, NMPCStep
from components.nmpc_solver import JIT_OPTIONS, BoxLeastSquaresSolver
from components.offroad_quarter_car import QuasiStaticUnsprung, static_equilibrium
from components.plut import PLUT
from components.quarter_car import QuarterCarParams, make_sprung_stepper


def sinkage_column(plut: PLUT, sr: float) -> tuple[np.ndarray, np.ndarray]:
    """``(loads_N, z_m)`` of the P-LUT at slip ``sr`` (linear in slip between columns, linear
    extrapolation outside, as :meth:`components.plut.PLUT.sinkage_scalar`)."""
    ys = plut.slips
    j = int(min(max(np.searchsorted(ys, sr, side="right") - 1, 0), ys.size - 2))
    u = (sr - ys[j]) / (ys[j + 1] - ys[j])
    return plut.loads_N.copy(), (1.0 - u) * plut.z_m[:, j] + u * plut.z_m[:, j + 1]


@dataclass(frozen=True, eq=False)
class SinkageLoop:
    """Closed load-sinkage loop at a held slip: ``z(a)`` piecewise linear (module docstring)."""

    K_c: float
    F_static_N: float
    z_eq_m: float
    knots_a_N: np.ndarray
    z_knots_m: np.ndarray

    @classmethod
    def build(cls, plut: PLUT, params: QuarterCarParams, sr: float, z_eq_m: float) -> "SinkageLoop":
        F, z = sinkage_column(plut, sr)
        return cls(params.K_c, (params.m_s + params.m_us) * params.g, z_eq_m, F + params.K_c * z, z)

    def sinkage(self, a: ca.SX) -> ca.SX:
        g, z = self.knots_a_N, self.z_knots_m
        s = np.diff(z) / np.diff(g)
        expr = z[0] + s[0] * (a - g[0])
        for i in range(1, s.size):
            if s[i] != s[i - 1]:
                expr = expr + (s[i] - s[i - 1]) * ca.fmax(a - g[i], 0.0)
        return ca.if_else(a > 0.0, expr, 0.0)

    def unsprung(self, Z_s: ca.SX, F_d: ca.SX, Z_r: ca.SX) -> ca.SX:
        """``Z_us`` [m] from the sprung displacement, damper force and road (same origin)."""
        a = self.F_static_N - self.K_c * (Z_s - Z_r - self.z_eq_m) - F_d
        return Z_r - (self.sinkage(a) - self.z_eq_m)


def predict_offroad(model: CoupledDiscreteQuarterCar, loop: SinkageLoop,
                    damper_force: DamperForce, f_max_N: float, state0: ca.SX,
                    currents_A: ca.SX, road_next_m: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Off-road prediction over ``N`` samples; ``road_next_m[j]`` = road at sample k+1+j.

    Returns ``(Y, X, F)`` like :func:`components.nmpc_prediction.predict_outputs` (outputs of
    Eq. 4.7 at samples k ... k+N, states, forces), in the controller's coordinates.
    """
    n = int(currents_A.numel())
    A_d, B_d, G_d = ca.DM(model.A_d), ca.DM(model.B_d), ca.DM(model.G_d)
    C_d, D_d, G_d1 = ca.DM(model.C_d), ca.DM(model.D_d), ca.DM(model.G_d1)
    xs, xu, xm = state0[0:2], state0[2:4], state0[4]
    v_prev, sign = state0[5], state0[6]
    ys, xh, fs = [], [], []
    for k in range(n + 1):
        v_rel = xs[1] - xu[1]
        sign = accel_sign_next(v_rel, v_prev, sign)
        f_d = saturate_force(damper_force(xs[0] - xu[0], v_rel, xm, sign), f_max_N, xp=ca)
        ys.append(ca.mtimes(C_d, xs) + D_d * f_d + ca.mtimes(G_d1, xu))
        xh.append(ca.vertcat(xs, xu, xm, v_prev, sign))
        fs.append(f_d)
        if k == n:
            break
        xs = ca.mtimes(A_d, xs) + B_d * f_d + ca.mtimes(G_d, xu)  # Eq. 6.9
        z_us = loop.unsprung(xs[0], f_d, road_next_m[k])  # Eq. 6.23, loop closed
        xu = ca.vertcat(z_us, (z_us - xu[0]) / model.dt_s)
        xm = lag_step(xm, currents_A[k], model.dt_s, model.tau_s)
        v_prev = v_rel
    return ca.horzcat(*ys), ca.horzcat(*xh), ca.horzcat(*fs)


class OffroadQuarterCarPlant:
    """Sprung stepper + MRDamper + the tyre-soil engineer's QuasiStaticUnsprung at ``dt_s``."""

    def __init__(self, damper: MRDamper, unsprung: QuasiStaticUnsprung, sr: float,
                 dt_s: float = 1e-3) -> None:
        self.damper, self.unsprung, self.sr, self.dt_s = damper, unsprung, float(sr), float(dt_s)
        self.params = unsprung.params
        self.sprung = make_sprung_stepper(self.params)

    def nmpc_state(self) -> np.ndarray:
        d = self.damper.get_state()
        return np.array([*self.sprung.state, self.unsprung.Z_us_m, self.unsprung.Zdot_us_m_s,
                         d["i_eff_A"], d["v_prev_mps"], d["accel_sign"]])

    def step(self, i_cmd_A: float, z_r_next_m: float) -> tuple[float, float]:
        """One step; ``z_r_next_m`` = road under the wheel at the end of the step.
        Returns ``(F_d, Zddot_s)`` at the start of the step."""
        zs, vs = self.sprung.state
        zus, vus = self.unsprung.Z_us_m, self.unsprung.Zdot_us_m_s
        f_d = self.damper.force(zs - zus, vs - vus)
        u_s = np.array([f_d, zus, vus])
        zdd = float(self.sprung.output(u_s)[6])
        self.damper.step(zs - zus, vs - vus, i_cmd_A, self.dt_s)
        self.sprung.step(u_s, self.dt_s)
        self.unsprung.step_coupled(float(self.sprung.state[0]), f_d, self.sr, self.dt_s, z_r_next_m)
        return f_d, zdd


class OffroadQuarterCarNMPC:
    """Section 6.6.4 NMPC: the quarter-car formulation (:class:`NMPCSettings`) with the P-LUT
    unsprung motion at a held slip and the equilibrium corrections of Eqs. 6.21-6.27."""

    def __init__(self, model: CoupledDiscreteQuarterCar, plut: PLUT, params: QuarterCarParams,
                 damper_force: DamperForce, f_max_N: float, output_scales: np.ndarray,
                 sr: float, settings: NMPCSettings | None = None, sr_eq_plant: float = 0.0,
                 sr_eq_controller: float = 0.2) -> None:
        self.settings = s = settings or NMPCSettings()
        scales = np.asarray(output_scales, dtype=float).ravel()
        if scales.size != 7 or not np.all(np.isfinite(scales) & (scales > 0)):
            raise ValueError("output_scales: expected 7 positive finite values")
        z_plant = static_equilibrium(plut, params, sr_eq_plant).z_eq_m
        z_ctrl = static_equilibrium(plut, params, sr_eq_controller).z_eq_m
        #: Eqs. 6.21-6.22 (equal for a rigid wheel): plant -> controller coordinates.
        self.z_corr_m = z_plant - z_ctrl
        self.loop = SinkageLoop.build(plut, params, float(sr), z_ctrl)
        n_u, n_s = s.n_moves, s.n_samples
        U = ca.SX.sym("U", n_u)
        x0 = ca.SX.sym("state0", N_STATE)
        road = ca.SX.sym("road", n_s)
        cur = []
        for m in range(n_u):
            cur.extend([U[m]] * s.hold_samples)
        cur.extend([s.i_passive_A] * (n_s - n_u * s.hold_samples))
        Y, _, _ = predict_offroad(model, self.loop, damper_force, f_max_N, x0,
                                  ca.vertcat(*cur), road)
        w = np.sqrt(np.asarray(s.q) / scales**2)
        resid = ca.vertcat(ca.vec(ca.mtimes(ca.diag(ca.DM(w)), Y[:, 1:])), np.sqrt(s.r) * U)
        self.solver = BoxLeastSquaresSolver(U, ca.vertcat(x0, road), resid,
                                            np.full(n_u, s.i_min_A), np.full(n_u, s.i_max_A),
                                            s.method, s.max_iter, s.tol, s.rtol_cost,
                                            JIT_OPTIONS if s.jit else {})
        self.reset()

    def reset(self) -> None:
        self._moves = np.full(self.settings.n_moves, self.settings.i_passive_A)
        self._last = self.settings.i_passive_A

    def corrected_state(self, state0: np.ndarray) -> np.ndarray:
        """Eqs. 6.21-6.22: measured displacements in the controller's coordinates."""
        x = np.asarray(state0, dtype=float).ravel().copy()
        x[0] -= self.z_corr_m
        x[2] -= self.z_corr_m
        return x

    def step(self, state0: np.ndarray, preview_next_m: np.ndarray) -> NMPCStep:
        """``state0`` in plant coordinates (:meth:`OffroadQuarterCarPlant.nmpc_state`),
        ``preview_next_m`` = road at samples k+1 ... k+N (plant coordinates)."""
        x = np.asarray(state0, dtype=float).ravel()
        road = np.asarray(preview_next_m, dtype=float).ravel()
        if x.size != N_STATE or road.size != self.settings.n_samples:
            raise ValueError(f"state0/preview_next_m: expected {N_STATE} and "
                             f"{self.settings.n_samples} values, got {x.size}, {road.size}")
        p = np.concatenate([self.corrected_state(x), road])
        t0 = time.perf_counter()
        guess = np.concatenate([self._moves[1:], self._moves[-1:]])
        status, iters, cost, moves = "failed_hold", 0, float("nan"), guess
        if np.all(np.isfinite(p)):
            try:
                moves, cost, iters, conv = self.solver.solve(guess, p)
                if np.all(np.isfinite(moves)) and np.isfinite(cost):
                    status = "optimal" if conv else "max_iter"
            except RuntimeError:
                status = "failed_hold"
        dt = time.perf_counter() - t0
        if status == "failed_hold":
            moves = np.full(self.settings.n_moves, self._last)
        else:
            moves = np.clip(moves, self.solver.lb, self.solver.ub)
        self._moves, self._last = moves, float(moves[0])
        return NMPCStep(self._last, status, iters, dt, float(cost), moves.copy())
