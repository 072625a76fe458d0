"""Quarter-car NMPC prediction model: the coupled algorithm of thesis Fig. 6.5 in casadi.

The prediction marches the two discrete Method-2 subsystems of the quarter car
(thesis Eqs. 6.9-6.12, zero-order-hold discretisation of Eqs. 4.6-4.9) together with the
discrete current-lag model (Eqs. 6.13-6.14) and the nonlinear MR-damper force, sample by
sample over the prediction horizon.  One sample ``k -> k+1`` (step ``dt_s``, 1 ms in the
thesis) is, in the order of Fig. 6.5:

1. effective current ``i_e|k = C_m x_m|k + D_m I_k`` (Eq. 6.14),
2. damper force ``F_k = sat(f_damper(Z_s - Z_us, Zdot_s - Zdot_us, i_e|k))`` saturated at
   +-``f_max_N`` (Section 6.6.1) -- the plant's own force code and saturation
   (:func:`prediction_damper_force`, :func:`mr_cosim.components.damper.models.saturate_force`),
3. sprung-mass outputs ``y_s|k = C_d x_s|k + D_d F_k + Gamma_d1 w_s|k`` (Eq. 6.10) with
   ``w_s = [Z_us, Zdot_us]`` -- the seven outputs
   ``[Z_s, Z_us, Z_s - Z_us, Zdot_s, Zdot_us, Zdot_s - Zdot_us, Zddot_s]`` of Eq. 4.7,
4. ``x_s|k+1 = A_d x_s|k + B_d F_k + Gamma_d w_s|k`` (Eq. 6.9) and
   ``x_u|k+1 = A_d1 x_u|k + B_d1 F_k + Gamma_k w_u|k`` with ``w_u = [Z_s, Z_r]`` (Eq. 6.11),
5. ``x_m|k+1 = A_m x_m|k + B_m I_k`` (Eq. 6.13) -- the exact ZOH of the first-order lag
   ``1/(tau s + 1)``, evaluated by the plant's own :func:`mr_cosim.components.damper.current_lag.lag_step`
   (``A_m = exp(-dt/tau)``, ``B_m = 1 - A_m``, ``C_m = 1``, ``D_m = 0``).

This is exactly one step of the Method-2 plant with the damper force held over the sample,
so that the prediction of the controller and a plant simulation of the same inputs agree to
round-off (tested against :func:`mr_cosim.components.vehicle.closed_loop.simulate_open_loop`).  The
damper force is **not** re-implemented here: :func:`prediction_damper_force` hands the
plant's own force laws (:mod:`mr_cosim.components.damper.mr_damper`) casadi symbols.

Units: m, m/s, m/s^2, N, A, s.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from mr_cosim.components.damper.current_lag import lag_step
from mr_cosim.components.damper.models import saturate_force
from mr_cosim.components.damper.mr_damper import (
    HYSTERETIC_SIGN_MODELS,
    SMOOTH_MODELS,
    model_force,
)
from mr_cosim.components.damper.table import DamperTable
from mr_cosim.components.vehicle.coupled_discrete import (  # noqa: F401 - discretise_quarter_car: the prediction's model, re-exported
    CoupledDiscreteQuarterCar,
    discretise_quarter_car,
)

#: Names of the seven sprung-system outputs of Eq. 4.7 (the outputs weighted by Q, Table 8.1).
OUTPUT_NAMES: tuple[str, ...] = (
    "Z_s_m",
    "Z_us_m",
    "defl_m",
    "Zdot_s_mps",
    "Zdot_us_mps",
    "defl_rate_mps",
    "Zddot_s_mps2",
)

#: Prediction state order: ``[Z_s, Zdot_s, Z_us, Zdot_us, x_m, v_prev, accel_sign]``
#: (x_m = current-lag state = effective current [A]; ``v_prev`` [m/s] and ``accel_sign``
#: (+1/-1) are the damper's hysteresis memory, used by the NonlinHBV models only).
STATE_NAMES: tuple[str, ...] = ("Z_s_m", "Zdot_s_mps", "Z_us_m", "Zdot_us_mps", "i_eff_A", "v_prev_mps", "accel_sign")
N_STATE: int = len(STATE_NAMES)

DamperForce = Callable[[object, object, object, object], object]
"""``f(x_rel_m, v_rel_mps, i_eff_A, accel_sign) -> F_d_N`` (unsaturated), evaluable on casadi SX."""


def table_at_sx(table: DamperTable, i_eff_A: object) -> dict[str, object]:
    """Parameters of ``table`` at ``i_eff_A`` as plain casadi SX arithmetic (Section 3.5).

    The same linear interpolation in current with clipping at the table ends as
    :meth:`mr_cosim.components.damper.table.DamperTable.at` (``numpy.interp``), written as
    ``p(i) = p_0 + sum_k s_k w_k(i)`` with the segment weights
    ``w_k = min(max(i, c_k), c_k+1) - c_k`` shared by all parameters, so that it expands
    inline in SX.  casadi's ``interpolant`` node (what ``DamperTable.at`` builds) is exact
    too, but its forward derivatives inside the horizon Jacobian cost about 15-30x more.
    """
    cur = [float(c) for c in table.current_A]
    weights = [ca.fmin(ca.fmax(i_eff_A, cur[k]), cur[k + 1]) - cur[k] for k in range(len(cur) - 1)]
    out: dict[str, object] = {}
    for name in table.names:
        vals = [float(v) for v in table.params[name]]
        expr: object = vals[0] + 0.0 * i_eff_A
        for k, w in enumerate(weights):
            slope = (vals[k + 1] - vals[k]) / (cur[k + 1] - cur[k])
            if slope != 0.0:
                expr = expr + slope * w
        out[name] = expr
    return out


def prediction_damper_force(model: str, table: DamperTable) -> DamperForce:
    """The plant's damper force law for the prediction model (no second copy of the equations).

    The force laws are the plant's :func:`mr_cosim.components.damper.mr_damper.model_force` (dispatching to
    :mod:`mr_cosim.components.damper.models`), fed casadi symbols and the table parameters of
    :func:`table_at_sx` (unsaturated; the prediction saturates with the plant's
    :func:`mr_cosim.components.damper.models.saturate_force`).

    * NVEP / modNVEP (smooth, default modNVEP as in the thesis): ``accel_sign`` is ignored.
    * NonlinHBV / modNonlinHBV (hysteretic, Eqs. 3.1-3.8): the acceleration sign is carried
      through the horizon as a prediction state and updated with the plant's rule (``+1`` if
      the predicted deflection rate rises, ``-1`` if it falls, else kept;
      :func:`accel_sign_next`), so the prediction reproduces the plant exactly.  The force is
      piecewise linear with jumps where the branch changes; the optimiser sees exact
      derivatives inside each branch and none across a switch (casadi ``if_else``), so with
      these models the NMPC converges to a branch-consistent local optimum.
    * BoucWen is rejected: its internal states are integrated implicitly (backward Euler with
      a root solve) in the plant, which has no casadi form.
    """
    if table.model != model:
        raise ValueError(f"table: holds {table.model!r} parameters, model is {model!r}")
    if model not in SMOOTH_MODELS + HYSTERETIC_SIGN_MODELS:
        raise ValueError(
            f"model: the NMPC prediction supports "
            f"{SMOOTH_MODELS + HYSTERETIC_SIGN_MODELS} (BoucWen's implicit internal "
            f"states have no casadi form), got {model!r}"
        )

    def force(x: object, v: object, i_eff: object, accel_sign: object) -> object:
        return model_force(model, x, v, table_at_sx(table, i_eff), accel_sign=accel_sign, xp=ca)

    return force


def accel_sign_next(v: object, v_prev: object, sign_prev: object) -> object:
    """casadi form of :func:`mr_cosim.components.damper.models.accel_sign_update` (same rule)."""
    return ca.if_else(v > v_prev, 1.0, ca.if_else(v < v_prev, -1.0, ca.if_else(sign_prev >= 0, 1.0, -1.0)))


def predict_outputs(
    model: CoupledDiscreteQuarterCar,
    damper_force: DamperForce,
    f_max_N: float,
    state0: ca.SX | ca.MX,
    currents_A: ca.SX | ca.MX,
    road_m: ca.SX | ca.MX,
) -> tuple[ca.SX | ca.MX, ca.SX | ca.MX, ca.SX | ca.MX]:
    """Unroll the Fig. 6.5 prediction over ``N = currents_A.numel()`` samples.

    ``state0`` = :data:`STATE_NAMES` at sample k (measured / estimated; ``v_prev`` and
    ``accel_sign`` are the damper's memory from the previous sample),
    ``currents_A[j]`` the commanded current held over sample ``k+j`` (Eq. 6.8),
    ``road_m[j]`` the previewed road height under the wheel at sample ``k+j``.

    Returns ``(Y, X, F)``: outputs ``Y`` (7 x N+1, columns are samples k ... k+N, Eq. 6.16),
    states ``X`` (7 x N+1, the
    sign column is the one used at that sample) and damper forces ``F`` (1 x N+1) [N].  The last column uses the
    effective current of the last state.
    """
    n = int(currents_A.numel())
    if int(road_m.numel()) != n:
        raise ValueError(f"road_m: expected {n} preview samples, got {int(road_m.numel())}")
    A_d, B_d, G_d = ca.DM(model.A_d), ca.DM(model.B_d), ca.DM(model.G_d)
    C_d, D_d, G_d1 = ca.DM(model.C_d), ca.DM(model.D_d), ca.DM(model.G_d1)
    A_d1, B_d1, G_k = ca.DM(model.A_d1), ca.DM(model.B_d1), ca.DM(model.G_k)
    xs = state0[0:2]
    xu = state0[2:4]
    xm = state0[4]
    v_prev, sign = state0[5], state0[6]
    ys, xs_hist, fs = [], [], []
    for k in range(n + 1):
        i_eff = xm  # Eq. 6.14 with C_m = 1, D_m = 0
        v_rel = xs[1] - xu[1]
        sign = accel_sign_next(v_rel, v_prev, sign)
        f_raw = damper_force(xs[0] - xu[0], v_rel, i_eff, sign)
        f_d = saturate_force(f_raw, f_max_N, xp=ca)  # Section 6.6.1
        ys.append(ca.mtimes(C_d, xs) + D_d * f_d + ca.mtimes(G_d1, xu))  # Eq. 6.10
        xs_hist.append(ca.vertcat(xs, xu, xm, v_prev, sign))
        fs.append(f_d)
        if k == n:
            break
        i_cmd = currents_A[k]
        w_u = ca.vertcat(xs[0], road_m[k])
        xs_next = ca.mtimes(A_d, xs) + B_d * f_d + ca.mtimes(G_d, xu)  # Eq. 6.9
        xu_next = ca.mtimes(A_d1, xu) + B_d1 * f_d + ca.mtimes(G_k, w_u)  # Eq. 6.11
        xm = lag_step(xm, i_cmd, model.dt_s, model.tau_s)  # Eq. 6.13 (exact ZOH)
        v_prev = v_rel
        xs, xu = xs_next, xu_next
    return ca.horzcat(*ys), ca.horzcat(*xs_hist), ca.horzcat(*fs)


def prediction_function(
    model: CoupledDiscreteQuarterCar,
    damper_force: DamperForce,
    f_max_N: float,
    n_samples: int,
) -> ca.Function:
    """casadi Function ``pred(state0[7], currents[N], road[N]) -> (Y[7xN+1], X[7xN+1], F[1xN+1])``.

    Numeric evaluation of the symbolic Fig. 6.5 prediction (used by tests and by the
    passive-response normalisation).
    """
    if n_samples < 1:
        raise ValueError(f"n_samples: expected >= 1, got {n_samples}")
    x0 = ca.SX.sym("state0", N_STATE)
    cur = ca.SX.sym("currents_A", n_samples)
    road = ca.SX.sym("road_m", n_samples)
    Y, X, F = predict_outputs(model, damper_force, f_max_N, x0, cur, road)
    return ca.Function("qc_prediction", [x0, cur, road], [Y, X, F], ["state0", "currents_A", "road_m"], ["Y", "X", "F"])


def step_function(model: CoupledDiscreteQuarterCar, damper_force: DamperForce, f_max_N: float) -> ca.Function:
    """One Fig. 6.5 sample as a casadi Function (for ``mapaccum`` / JIT code generation).

    ``qc_step(z[7], i_cmd, z_r) -> (z_next[7], zf[5])`` with ``zf = [Z_s, Zdot_s, Z_us,
    Zdot_us, F_d]`` at the start of the sample.  Built from :func:`predict_outputs` with one
    sample, so chaining it reproduces the unrolled prediction exactly (the carried
    ``accel_sign`` entry is the one used at the next sample, which the sign rule keeps).
    """
    z = ca.SX.sym("z", N_STATE)
    i_cmd = ca.SX.sym("i_cmd")
    z_r = ca.SX.sym("z_r")
    _, X, F = predict_outputs(model, damper_force, f_max_N, z, i_cmd, z_r)
    return ca.Function(
        "qc_step", [z, i_cmd, z_r], [X[:, 1], ca.vertcat(X[0:4, 0], F[0, 0])], ["z", "i_cmd", "z_r"], ["z_next", "zf"]
    )
