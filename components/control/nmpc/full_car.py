"""Full-car NMPC of the four damper currents with road preview (thesis Section 7.3).

Prediction (thesis Fig. 7.3, Eqs. 7.2-7.3): the vehicle engineer's Method-2 full car
(:func:`mr_cosim.components.vehicle.full_car.body_state_space`, :func:`mr_cosim.components.vehicle.full_car.wheel_state_spaces`,
Eqs. 4.26-4.31) discretised with the exact ZOH, the plant's current lag per corner
(Eq. 7.1 + Section 3.5) and the plant's damper force law per corner
(:func:`mr_cosim.components.control.nmpc.prediction.prediction_damper_force`, saturated at 8896 N).  One sample
``k -> k+1``, in the order of Fig. 7.3 (the quarter-car algorithm repeated four times):

1. deflections and rates at the corners ``x_rel = T_d^T q - H_d Z_w``,
   ``v_rel = T_d^T qdot - H_d Zdot_w`` (body outputs with ``F = 0``; they do not depend on F),
2. damper forces ``F_c = sat(f(x_rel_c, v_rel_c, i_e,c))`` with the effective currents,
3. body outputs ``y_b|k = C_d x_b + D_d F + Gamma_d1 w_b`` (Eq. 7.3), ``w_b = [Z_w, Zdot_w]``,
   among them the body corner heights ``z_corner = T_G^T q`` that drive the wheels,
4. ``x_b|k+1 = A_d x_b + B_d F + Gamma_d w_b`` (Eq. 7.2) and each wheel
   ``x_w,c|k+1 = A_d1,c x_w,c + B_d1,c F_c + Gamma_k,c [z_corner_c, Z_r,c]``,
5. current lags and (for the NonlinHBV models) acceleration signs per corner.

Cost (Eq. 6.20 for the full car): the 25 body outputs of Eq. 4.29
``[Z_b, phi, theta, Zdot_b, phidot, thetadot, Zdd_b, phidd, thetadd, Z_w(4), Zdot_w(4),
x_rel(4), v_rel(4)]`` normalised by twice the passive maxima and weighted by Q (default the
thesis's Section 7.3.2 choice ``Q = zeros(25); Q(7) = 1000``, heave acceleration; pitch and
roll accelerations are entries 8 and 9), ``R = diag(1, 1, 1, 1)`` on the moves of each corner.
Moves: ``min(N_p, 10)`` per corner held ``hold_samples`` samples, MRPassive afterwards;
bounds 0 ... 1.1 A; solved by :class:`mr_cosim.components.control.nmpc.solver.BoxLeastSquaresSolver`.

State order (:data:`FC_STATE_NAMES`): body ``[Z_b, phi, theta, Zdot_b, phidot, thetadot]``,
``Z_w`` (FL, FR, RL, RR), ``Zdot_w``, effective currents, previous deflection rates,
acceleration signs (4 each): 26 values.  Units SI (m, rad, m/s, rad/s, N, A).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from mr_cosim.components.control.nmpc.base import HorizonSettings, NMPCBase
from mr_cosim.components.control.nmpc.prediction import DamperForce, accel_sign_next
from mr_cosim.components.control.nmpc.solver import JIT_OPTIONS
from mr_cosim.components.damper.current_lag import TAU_S, lag_step
from mr_cosim.components.damper.models import saturate_force
from mr_cosim.components.vehicle.discretise import zoh
from mr_cosim.components.vehicle.full_car import (
    BODY_OUTPUTS,
    CORNERS,
    FullCarParams,
    body_state_space,
    wheel_state_spaces,
)

#: The 25 weighted body outputs (Eq. 4.29, the thesis's Q has 25 entries).
FC_OUTPUT_NAMES: tuple[str, ...] = BODY_OUTPUTS[:25]
FC_STATE_NAMES: tuple[str, ...] = (
    "Z_b",
    "phi",
    "theta",
    "Zdot_b",
    "phidot",
    "thetadot",
    *(f"Z_w_{c}" for c in CORNERS),
    *(f"Zdot_w_{c}" for c in CORNERS),
    *(f"i_eff_{c}" for c in CORNERS),
    *(f"v_prev_{c}" for c in CORNERS),
    *(f"accel_sign_{c}" for c in CORNERS),
)
FC_N_STATE: int = len(FC_STATE_NAMES)
#: Section 7.3.2: Q = zeros(25,1); Q(7) = 1000 (heave acceleration Zdd_b).
Q_SECTION_7_3_2: tuple[float, ...] = tuple(1000.0 if n == "Zdd_b" else 0.0 for n in FC_OUTPUT_NAMES)
R_SECTION_7_3_2: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)

_IDX = {n: i for i, n in enumerate(BODY_OUTPUTS)}
_I_XREL = [_IDX[f"x_rel_{c}"] for c in CORNERS]
_I_VREL = [_IDX[f"v_rel_{c}"] for c in CORNERS]
_I_ZC = [_IDX[f"z_corner_{c}"] for c in CORNERS]


@dataclass(frozen=True, eq=False)
class CoupledDiscreteFullCar:
    """ZOH matrices of the Method-2 full car (Eqs. 7.2-7.3 and the four wheel systems)."""

    dt_s: float
    A_d: np.ndarray  # 6x6
    B_d: np.ndarray  # 6x4 (damper forces)
    G_d: np.ndarray  # 6x8 (Z_w, Zdot_w)
    C_d: np.ndarray  # n_y x 6 (BODY_OUTPUTS)
    D_d: np.ndarray  # n_y x 4
    G_d1: np.ndarray  # n_y x 8
    wheels: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], ...]  # (A_d1, B_d1, G_k) x 4
    tau_s: float = TAU_S


def discretise_full_car(
    params: FullCarParams | None = None, dt_s: float = 1e-3, tau_s: float = TAU_S
) -> CoupledDiscreteFullCar:
    """Exact ZOH of the vehicle engineer's Method-2 body and wheel subsystems."""
    p = params or FullCarParams()
    body = body_state_space(p)
    Ad, Bd = zoh(body.A, body.B, dt_s)
    wheels = []
    for ss in wheel_state_spaces(p):
        Aw, Bw = zoh(ss.A, ss.B, dt_s)
        wheels.append((Aw, Bw[:, :1], Bw[:, 1:]))
    return CoupledDiscreteFullCar(
        dt_s, Ad, Bd[:, :4], Bd[:, 4:], body.C, body.D[:, :4], body.D[:, 4:], tuple(wheels), tau_s
    )


def predict_full_car(
    model: CoupledDiscreteFullCar,
    damper_force: DamperForce,
    f_max_N: float,
    state0: ca.SX,
    currents_A: ca.SX,
    road_m: ca.SX,
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Unroll Fig. 7.3 over ``N`` samples: ``currents_A`` and ``road_m`` are 4 x N.

    Returns ``(Y, X, F)``: all body outputs (len(BODY_OUTPUTS) x N+1), states (26 x N+1),
    damper forces (4 x N+1), columns = samples k ... k+N.
    """
    n = int(currents_A.shape[1])
    A, B, G = ca.DM(model.A_d), ca.DM(model.B_d), ca.DM(model.G_d)
    C, D, G1 = ca.DM(model.C_d), ca.DM(model.D_d), ca.DM(model.G_d1)
    xb = state0[0:6]
    zw = [state0[6 + c] for c in range(4)]
    vw = [state0[10 + c] for c in range(4)]
    ie = [state0[14 + c] for c in range(4)]
    vp = [state0[18 + c] for c in range(4)]
    sg = [state0[22 + c] for c in range(4)]
    ys, xs, fs = [], [], []
    for k in range(n + 1):
        wb = ca.vertcat(*zw, *vw)
        y0 = ca.mtimes(C, xb) + ca.mtimes(G1, wb)
        forces = []
        for c in range(4):
            v_rel = y0[_I_VREL[c]]
            sg[c] = accel_sign_next(v_rel, vp[c], sg[c])
            forces.append(saturate_force(damper_force(y0[_I_XREL[c]], v_rel, ie[c], sg[c]), f_max_N, xp=ca))
        F = ca.vertcat(*forces)
        y = y0 + ca.mtimes(D, F)
        ys.append(y)
        xs.append(ca.vertcat(xb, *zw, *vw, *ie, *vp, *sg))
        fs.append(F)
        if k == n:
            break
        xb_next = ca.mtimes(A, xb) + ca.mtimes(B, F) + ca.mtimes(G, wb)
        for c, (Aw, Bw, Gk) in enumerate(model.wheels):
            xw = (
                ca.mtimes(ca.DM(Aw), ca.vertcat(zw[c], vw[c]))
                + ca.DM(Bw) * forces[c]
                + ca.mtimes(ca.DM(Gk), ca.vertcat(y[_I_ZC[c]], road_m[c, k]))
            )
            zw[c], vw[c] = xw[0], xw[1]
            vp[c] = y0[_I_VREL[c]]
            ie[c] = lag_step(ie[c], currents_A[c, k], model.dt_s, model.tau_s)
        xb = xb_next
    return ca.horzcat(*ys), ca.horzcat(*xs), ca.horzcat(*fs)


@dataclass(frozen=True)
class FullCarNMPCSettings(HorizonSettings):
    """Horizons, weights and solver options of the full-car NMPC (see module docstring)."""

    n_p: int = 3
    hold_samples: int = 10
    dt_s: float = 1e-3
    n_moves_max: int = 10
    q: tuple[float, ...] = Q_SECTION_7_3_2
    r: tuple[float, ...] = R_SECTION_7_3_2
    i_min_A: float = 0.0
    i_max_A: float = 1.1
    i_passive_A: float = 0.0
    max_iter: int = 35
    method: str = "gauss-newton"
    tol: float = 1e-4
    rtol_cost: float = 1e-4
    jit: bool = False

    def __post_init__(self) -> None:
        self.check_horizon()
        if len(self.q) != len(FC_OUTPUT_NAMES) or any(not (np.isfinite(w) and w >= 0) for w in self.q):
            raise ValueError(f"q: expected {len(FC_OUTPUT_NAMES)} finite weights >= 0 for {FC_OUTPUT_NAMES}")
        if not any(w > 0 for w in self.q):
            raise ValueError("q: at least one output weight must be > 0")
        if len(self.r) != 4 or any(not (np.isfinite(w) and w >= 0) for w in self.r):
            raise ValueError(f"r: expected 4 finite weights >= 0 (FL, FR, RL, RR), got {self.r}")


@dataclass
class FullCarNMPCStep:
    """Result of one full-car control step (currents FL, FR, RL, RR)."""

    currents_A: np.ndarray
    status: str
    iterations: int
    solve_time_s: float
    cost: float
    moves_A: np.ndarray = field(repr=False)

    @property
    def success(self) -> bool:
        return self.status != "failed_hold"


def full_car_output_scales(outputs: np.ndarray, q: tuple[float, ...]) -> np.ndarray:
    """Twice the absolute passive maxima of the 25 outputs; outputs with ``q = 0`` that never
    move (e.g. roll on a symmetric road) get scale 1 (they do not enter the cost)."""
    Y = np.asarray(outputs, dtype=float)
    if Y.shape[0] != len(FC_OUTPUT_NAMES) or not np.all(np.isfinite(Y)):
        raise ValueError(f"outputs: expected finite ({len(FC_OUTPUT_NAMES)}, N) passive outputs")
    s = 2.0 * np.max(np.abs(Y), axis=1)
    weighted = np.asarray(q) > 0
    bad = [FC_OUTPUT_NAMES[j] for j in np.flatnonzero(weighted & ~(s > 1e-12))]
    if bad:
        raise ValueError(f"passive response: weighted outputs {bad} never leave zero")
    return np.where(s > 1e-12, s, 1.0)


class FullCarNMPC(NMPCBase):
    """Full-car NMPC (thesis Section 7.3); build once, call :meth:`step` every control period."""

    currents_per_move = 4

    def __init__(
        self,
        model: CoupledDiscreteFullCar,
        damper_force: DamperForce,
        f_max_N: float,
        output_scales: np.ndarray,
        settings: FullCarNMPCSettings | None = None,
    ) -> None:
        self.settings = s = settings or FullCarNMPCSettings()
        scales = self._checked_scales(model.dt_s, output_scales, FC_OUTPUT_NAMES, f_max_N)
        nm, ns = s.n_moves, s.n_samples
        self._n_u = 4 * nm
        U = ca.SX.sym("U", self._n_u)  # move-major: [FL, FR, RL, RR] of move 0, move 1, ...
        x0 = ca.SX.sym("state0", FC_N_STATE)
        road = ca.SX.sym("road", 4 * ns)  # corner-major rows of the 4 x N preview
        P = ca.vertcat(x0, road)
        cols = []
        for m in range(nm):
            cols.extend([U[4 * m : 4 * m + 4]] * s.hold_samples)
        cols.extend([ca.DM.ones(4) * s.i_passive_A] * (ns - nm * s.hold_samples))
        cur = ca.horzcat(*cols)
        road_m = ca.reshape(road, ns, 4).T
        Y, _, _ = predict_full_car(model, damper_force, f_max_N, x0, cur, road_m)
        w = np.sqrt(np.asarray(s.q) / scales**2)
        rows = np.flatnonzero(w > 0)
        resid = ca.vertcat(
            ca.vec(ca.mtimes(ca.DM(np.diag(w)[rows]), Y[:25, 1:])),
            np.sqrt(np.tile(np.asarray(s.r, dtype=float), nm)) * U,
        )
        self._least_squares_solver(U, P, resid, JIT_OPTIONS if s.jit else {})
        self.reset()

    def _params(self, state0: np.ndarray, preview_m: np.ndarray) -> np.ndarray:
        x0 = np.asarray(state0, dtype=float).ravel()
        road = np.asarray(preview_m, dtype=float)
        if x0.size != FC_N_STATE:
            raise ValueError(f"state0: expected {FC_N_STATE} values {FC_STATE_NAMES}")
        if road.shape != (4, self.settings.n_samples):
            raise ValueError(
                f"preview_m: expected shape (4, {self.settings.n_samples}) "
                f"(corners FL, FR, RL, RR x samples), got {road.shape}"
            )
        return np.concatenate([x0, road.ravel()])

    def step(self, state0: np.ndarray, preview_m: np.ndarray) -> FullCarNMPCStep:
        """Optimise the four currents; on failure hold the last feasible ones (or MRPassive)."""
        moves, status, iters, dt, cost = self.memory.solve(self._params(state0, preview_m))
        return FullCarNMPCStep(moves[:4].copy(), status, iters, dt, cost, moves)
