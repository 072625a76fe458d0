"""Quarter-car nonlinear MPC of the MR-damper current with road preview (thesis Section 6.6).

Formulation (thesis Sections 6.6.1-6.6.3, Table 8.1):

* decision variables: the ``n_moves = min(N_p, 10)`` current moves ``U`` [A] of the control
  horizon, bounded ``0 <= U <= 1.1 A`` (Eq. 6.20);
* each move is held for ``hold_samples`` prediction samples of ``dt_s`` (``repelem``,
  Section 6.6.2): ``hold_samples = 10`` is the dual-rate controller (10 ms moves, 1 ms
  prediction), ``hold_samples = 1`` the single-rate 1 ms controller;
* beyond the control horizon the damper is MRPassive (``i_passive_A``, 0 A) up to the end
  of the prediction / preview horizon of ``N_p * hold_samples`` samples (Section 6.6.3);
* prediction: the coupled Method-2 algorithm of Fig. 6.5 (:mod:`mr_cosim.components.control.nmpc.prediction`)
  with the plant's damper force code and current lag;
* cost Eq. 6.20 with the seven outputs of Eq. 4.7 normalised by twice the absolute maxima of
  the passive response (:func:`output_scales`) and weighted by
  ``Q = [5, 1e-4, 1, 5, 1e-4, 1e-4, 10]`` for
  ``[Z_s, Z_us, Z_s - Z_us, Zdot_s, Zdot_us, Zdot_s - Zdot_us, Zddot_s]`` and ``R = 0.01``
  on the moves:  ``J = sum_k sum_j Q_j (y_jk / s_j)^2 + R sum_m U_m^2`` over samples
  ``k+1 ... k+N`` (the outputs at sample k do not depend on U).

The cost is a sum of squares of smooth residuals, so the default NLP method is a
Gauss-Newton SQP on the residual Jacobian (exact casadi forward derivatives) with a dense
box-constrained QP (qrqp) and an Armijo line search, warm-started from the shifted previous
solution and capped at ``max_iter`` iterations (thesis: 35).  ``method="rti"`` takes one
such iteration per control step (real-time iteration); ``"ipopt"`` and ``"sqpmethod"``
(exact Hessian, qrqp) are available for comparison -- ``benchmarks/nmpc_speed.py`` measures
them.  The solver is built once per controller; the state, preview and initial guess are
parameters.

On failure (non-finite data, a solver exception, or a non-finite result) the controller holds
the last applied current (MRPassive before the first success) and reports
``status = "failed_hold"``; the output is always finite and inside the current bounds
(:class:`mr_cosim.components.control.nmpc.solver.SolveOrHold`, shared with the off-road and full-car NMPCs;
its ``get_state``/``set_state`` are the memory the FMUs save).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from mr_cosim.components.control.nmpc.base import HorizonSettings, NMPCBase
from mr_cosim.components.control.nmpc.prediction import (
    N_STATE,
    OUTPUT_NAMES,
    STATE_NAMES,
    CoupledDiscreteQuarterCar,
    DamperForce,
    predict_outputs,
    step_function,
)
from mr_cosim.components.control.nmpc.solver import JIT_OPTIONS

#: Table 8.1 output weights for OUTPUT_NAMES.
Q_TABLE_8_1: tuple[float, ...] = (5.0, 1e-4, 1.0, 5.0, 1e-4, 1e-4, 10.0)
#: Table 8.1 move weight.
R_TABLE_8_1: float = 0.01

Method = Literal["gauss-newton", "rti", "ipopt", "sqpmethod"]


@dataclass(frozen=True)
class NMPCSettings(HorizonSettings):
    """Horizons, weights, bounds and solver options of the quarter-car NMPC.

    ``n_p``: prediction steps at the controller rate (thesis N_p); the prediction / preview
    horizon is ``n_p * hold_samples`` samples of ``dt_s``.  ``hold_samples``: samples each
    move is held (10 = dual-rate, 1 = single-rate).  ``n_moves_max``: control-horizon cap
    (thesis: 10).  ``max_iter``: NLP iteration cap (thesis: 35 fmincon iterations).
    ``tol``: convergence tolerance on the Gauss-Newton current step [A] (0.1 mA by default,
    far below any physical effect of the current); ``rtol_cost``: stop when an iteration lowers
    the cost by less than this fraction (the late moves of the horizon are weakly determined
    and would otherwise drift for many iterations at no benefit).  (The default's cost
    and benefit: docs/design-notes.md.)
    ipopt/sqpmethod use their own tolerances.  ``jit``: build the horizon as a casadi ``mapaccum`` of one sample and
    compile it with the system C compiler (a few seconds per controller; faster solves,
    ``benchmarks/nmpc_speed.py``); off by default.  ``horizon_form``:
    ``"unrolled"`` (one SX expression, fastest without JIT) or ``"mapaccum"`` (implied by
    ``jit``).
    """

    n_p: int = 10
    hold_samples: int = 10
    dt_s: float = 1e-3
    n_moves_max: int = 10
    q: tuple[float, ...] = Q_TABLE_8_1
    r: float = R_TABLE_8_1
    i_min_A: float = 0.0
    i_max_A: float = 1.1
    i_passive_A: float = 0.0
    max_iter: int = 35
    method: str = "gauss-newton"
    tol: float = 1e-4
    rtol_cost: float = 1e-4
    jit: bool = False
    horizon_form: str = "unrolled"

    def __post_init__(self) -> None:
        self.check_horizon()
        if len(self.q) != len(OUTPUT_NAMES) or any(not (np.isfinite(w) and w >= 0) for w in self.q):
            raise ValueError(f"q: expected {len(OUTPUT_NAMES)} finite weights >= 0 for {OUTPUT_NAMES}, got {self.q}")
        if not (np.isfinite(self.r) and self.r >= 0):
            raise ValueError(f"r: expected a finite weight >= 0, got {self.r}")
        if self.horizon_form not in ("unrolled", "mapaccum"):
            raise ValueError(f"horizon_form: expected 'unrolled' or 'mapaccum', got {self.horizon_form!r}")


@dataclass
class NMPCStep:
    """Result of one control step."""

    current_A: float
    status: str  # "optimal" | "max_iter" | "failed_hold"
    iterations: int
    solve_time_s: float
    cost: float
    moves_A: np.ndarray = field(repr=False)

    @property
    def success(self) -> bool:
        return self.status != "failed_hold"


def move_to_sample_currents(moves_A: ca.SX | np.ndarray, settings: NMPCSettings) -> ca.SX:
    """``repelem`` of the moves over ``hold_samples`` samples, MRPassive afterwards (Sec. 6.6.2-3)."""
    parts = []
    for m in range(settings.n_moves):
        parts.extend([moves_A[m]] * settings.hold_samples)
    rest = settings.n_samples - settings.n_moves * settings.hold_samples
    parts.extend([settings.i_passive_A] * rest)
    return ca.vertcat(*parts)


def output_scales(outputs: np.ndarray, floor: float = 1e-9) -> np.ndarray:
    """Normalisation of Eq. 6.20: twice the absolute maxima of each output of a response.

    ``outputs``: 7 x N samples of :data:`mr_cosim.components.control.nmpc.prediction.OUTPUT_NAMES` of the
    passive (MRPassive) response (see
    :func:`mr_cosim.components.vehicle.closed_loop.passive_output_scales`).  Raises if an output never
    leaves zero (``< floor``): it could not be normalised.
    """
    Y = np.asarray(outputs, dtype=float)
    if Y.ndim != 2 or Y.shape[0] != len(OUTPUT_NAMES) or Y.shape[1] < 1:
        raise ValueError(f"outputs: expected shape ({len(OUTPUT_NAMES)}, N), got {Y.shape}")
    if not np.all(np.isfinite(Y)):
        raise ValueError("outputs: the passive response contains non-finite values")
    scales = 2.0 * np.max(np.abs(Y), axis=1)
    bad = [OUTPUT_NAMES[j] for j in range(len(scales)) if not (scales[j] >= floor)]
    if bad:
        raise ValueError(
            f"passive response: outputs {bad} never leave zero on this road; "
            "pass a road with a disturbance to normalise Eq. 6.20"
        )
    return scales


def output_map(model: CoupledDiscreteQuarterCar) -> np.ndarray:
    """``M`` (7 x 5) with ``y_s|k = M [Z_s, Zdot_s, Z_us, Zdot_us, F_d]`` (Eq. 6.10)."""
    return np.hstack([model.C_d, model.G_d1, model.D_d])


def weighted_output_factor(
    model: CoupledDiscreteQuarterCar, q: tuple[float, ...], scales: np.ndarray, rel_eig_tol: float = 1e-12
) -> np.ndarray:
    """Rows ``L`` with ``L^T L = M^T diag(q / scales^2) M`` (cost of one sample, Eq. 6.20).

    From the symmetric eigen-decomposition, keeping eigenvalues above ``rel_eig_tol`` times
    the largest (so weights of zero, e.g. the Q of Fig. 6.7, drop rows instead of failing).
    """
    M = output_map(model)
    G = M.T @ np.diag(np.asarray(q, dtype=float) / np.asarray(scales, dtype=float) ** 2) @ M
    lam, V = np.linalg.eigh(0.5 * (G + G.T))
    keep = lam > rel_eig_tol * max(float(lam.max()), 0.0)
    if not np.any(keep):
        raise ValueError("q: all output weights are zero; the cost of Eq. 6.20 needs at least one")
    return np.sqrt(lam[keep])[:, None] * V[:, keep].T


def output_cost_terms(
    model: CoupledDiscreteQuarterCar, q: tuple[float, ...], scales: np.ndarray, Y: np.ndarray
) -> float:
    """Direct form of the output part of Eq. 6.20, ``sum_k sum_j q_j (Y_jk / s_j)^2`` (tests)."""
    w = np.asarray(q, dtype=float)[:, None] / np.asarray(scales, dtype=float)[:, None] ** 2
    return float(np.sum(w * np.asarray(Y, dtype=float) ** 2))


class QuarterCarNMPC(NMPCBase):
    """Quarter-car NMPC (thesis Section 6.6); build once, call :meth:`step` every control period.

    ``model``: discrete Method-2 matrices; ``damper_force``: the plant's force function (casadi
    capable); ``f_max_N``: force saturation; ``output_scales``: the 7 normalisation constants of
    Eq. 6.20 (see :func:`output_scales`,
    :func:`mr_cosim.components.vehicle.closed_loop.passive_output_scales`).
    """

    def __init__(
        self,
        model: CoupledDiscreteQuarterCar,
        damper_force: DamperForce,
        f_max_N: float,
        output_scales: np.ndarray,
        settings: NMPCSettings | None = None,
    ) -> None:
        self.settings = s = settings or NMPCSettings()
        scales = self._checked_scales(model.dt_s, output_scales, OUTPUT_NAMES, f_max_N)
        self.model = model
        self.output_scales = scales
        n_u = s.n_moves

        self._output_map = output_map(model)
        self._output_factor = weighted_output_factor(model, s.q, scales)
        self._n_u = n_u
        if s.jit or s.horizon_form == "mapaccum":
            self._build_mapaccum(model, damper_force, f_max_N)
        else:
            self._build_sx(model, damper_force, f_max_N)
        self.reset()

    def _build_sx(self, model: CoupledDiscreteQuarterCar, damper_force: DamperForce, f_max_N: float) -> None:
        """Unrolled SX prediction (fastest in casadi's virtual machine)."""
        s = self.settings
        U = ca.SX.sym("U", self._n_u)
        x0 = ca.SX.sym("state0", N_STATE)
        road = ca.SX.sym("road", s.n_samples)
        P = ca.vertcat(x0, road)
        _, X, F = predict_outputs(model, damper_force, f_max_N, x0, move_to_sample_currents(U, s), road)
        # The outputs are linear in z = [Z_s, Zdot_s, Z_us, Zdot_us, F_d] (Eq. 6.10):
        # y = M z, so sum_j Q_j (y_j/s_j)^2 = |L z|^2 with L^T L = M^T diag(Q/s^2) M.
        # Using L (rank <= 5 rows) instead of the 7 weighted outputs gives the same cost
        # and Gauss-Newton matrices with fewer residual rows.
        Z = ca.vertcat(X[0:4, 1:], F[:, 1:])
        self._finish(U, P, Z, {})

    def _build_mapaccum(self, model: CoupledDiscreteQuarterCar, damper_force: DamperForce, f_max_N: float) -> None:
        """MX ``mapaccum`` of one SX sample, JIT-compiled (small code, compiles in seconds)."""
        s = self.settings
        n_s = s.n_samples
        step = step_function(model, damper_force, f_max_N)
        u_sx = ca.SX.sym("u", self._n_u)
        currents = ca.Function("repelem", [u_sx], [move_to_sample_currents(u_sx, s)])
        U = ca.MX.sym("U", self._n_u)
        P = ca.MX.sym("P", N_STATE + n_s)
        z_all, zf = step.mapaccum("qc_horizon", n_s)(P[:N_STATE], currents(U).T, P[N_STATE:].T)
        _, zf_last = step(z_all[:, -1], 0.0, 0.0)  # force and states at sample k+N
        Z = ca.horzcat(zf[:, 1:], zf_last)
        self._finish(U, P, Z, JIT_OPTIONS if s.jit else {})

    def _finish(self, U: ca.SX | ca.MX, P: ca.SX | ca.MX, Z: ca.SX | ca.MX, opts: dict) -> None:
        s = self.settings
        resid = ca.vertcat(ca.vec(ca.mtimes(ca.DM(self._output_factor), Z)), np.sqrt(s.r) * U)
        self._least_squares_solver(U, P, resid, opts)
        self._lb, self._ub = self.solver.lb, self.solver.ub

    # ------------------------------------------------------------------ evaluation
    def _params(self, state0: np.ndarray, preview_m: np.ndarray) -> np.ndarray:
        x0 = np.asarray(state0, dtype=float).ravel()
        road = np.asarray(preview_m, dtype=float).ravel()
        if x0.size != N_STATE:
            raise ValueError(f"state0: expected {N_STATE} values {STATE_NAMES}, got {x0.size}")
        if road.size != self.settings.n_samples:
            raise ValueError(
                f"preview_m: expected {self.settings.n_samples} road samples (N_p * hold_samples), got {road.size}"
            )
        return np.concatenate([x0, road])

    # ------------------------------------------------------------------ solve
    def step(self, state0: np.ndarray, preview_m: np.ndarray) -> NMPCStep:
        """One control step: optimise the moves, apply the first one (Eq. 6.8 ZOH).

        ``state0`` = :data:`mr_cosim.components.control.nmpc.prediction.STATE_NAMES` (measured states, the
        current-lag state and the damper's hysteresis memory),
        ``preview_m`` = road heights at the next ``n_samples`` samples (k ... k+N-1).
        """
        moves, status, iters, dt, cost = self.memory.solve(self._params(state0, preview_m))
        return NMPCStep(float(moves[0]), status, iters, dt, cost, moves)
