"""Off-road quarter-car NMPC (thesis Section 6.6.4): unsprung motion from the P-LUT sinkage.

On soft soil the unsprung subsystem is replaced by the quasi-static sinkage of the rigid wheel
(Section 5.7.1): ``Z_us = Z_r - (z(F_z, sr) - z_eq)`` with the P-LUT sinkage ``z`` (Eq. 6.23) at
the wheel-centre load ``F_z = F_static - K_c (Z_s - Z_us) - F_d`` (Eq. 5.24 in the project's
convention) and ``Zdot_us`` its backward difference; the slip ``sr`` is held constant over the
horizon (Section 6.6.4: the measured slip, sampled at each controller step).

**Implicit coupling in each sample.**  The load depends on ``Z_us`` and on ``F_d``; ``Z_us``
depends on the load; and ``F_d`` depends on ``Zdot_us``, the backward difference of that
algebraic ``Z_us``.  Closing the damper explicitly (``F_d`` from the previous sample) has a loop
gain of about ``C_damper / dt * dz/dF`` (~1e2 at 1 ms with the RD-8041 pre-yield damping and
the dry-sand ``dz/dF``), so it chatters.  The co-simulated plant (TyreSoil + SprungBody +
MRDamper under the iterative master, ``scenarios/offroad_slope.json``) instead converges, per
1 ms macro step, to the fixed point where the end-of-step damper force, load and sinkage agree:
TyreSoil gets the end-of-step ``Z_s`` and ``F_d`` (``unblended``), MRDamper gives
``F_d(t+h)`` at the end-of-step ``x_rel``/``v_rel`` and effective current, and SprungBody's
exact ZOH sees its inputs ``[F_d, Z_us, Zdot_us]`` blended ``(1 - b) * start + b * end``
(``input_blend`` b = 0.5 by default).  Both the prediction and the component plant
:class:`~mr_cosim.components.terrain.implicit_corner.OffroadQuarterCarPlant` define sample ``k -> k+1`` the same way
(:func:`implicit_sample`, one code for numpy floats and casadi SX): for a trial end-of-sample
load ``L = F_z|k+1`` [N]

* ``z(L) = z_tab(L cos theta, sr) / cos theta`` (normal-load table on a slope ``theta``, as
  :class:`mr_cosim.components.terrain.offroad_quarter_car.TyreSoilCorner`), ``Z_us = Z_r|k+1 - (z - z_eq)``,
  ``Zdot_us = (Z_us - Z_us|k) / dt``;
* the sprung ZOH step (Eq. 6.9) with blended inputs is affine in the end-of-sample force, and
  Eq. 5.24 then gives ``F_d`` in closed form;
* residual ``r = F_d - sat(F_damper(x_rel, v_rel, i_eff|k+1))`` with the plant's damper law
  (:func:`mr_cosim.components.control.nmpc.prediction.prediction_damper_force`, saturated at ``f_max``).

``r`` is strictly decreasing in ``L`` (more load: more sinkage, faster compression, larger
damper force), so the root is unique.  The plant helper finds it with ``scipy.optimize.brentq``
on ``L`` and the table lookup :meth:`mr_cosim.components.terrain.plut.PLUT.sinkage_scalar` (0 for ``L <= 0``,
lift-off).  In ``L`` the root is badly conditioned for Newton: ``dv_rel/dL = (dz/dF)/dt`` is
about 0.03 m/s per N on dry sand at 1 ms, so the RD-8041 pre-yield transition (~0.01 m/s wide)
spans about 1 N of load and ``r(L)`` is nearly a step of ~2 F_c; plain Newton from the previous
load falls into 2-cycles (docs/design-notes.md).  The prediction
therefore iterates on ``v_rel|k+1``: ``v_rel`` is affine in ``(L, z)``, so along the
piecewise-linear table ``L`` and ``z`` are piecewise linear in ``v_rel`` with the table knots
mapped to ``v_rel`` knots (hinge form, :func:`hinge_coefficients` once per solve and
:func:`hinge_eval` per iterate), and the damper law is smooth in ``v_rel``.  :meth:`OffroadPrediction.solve_rate` takes ``n_iter`` Newton steps from
``v_rel|k`` inside a bracket tightened by every iterate (regula falsi when a step leaves it).
Derivatives: the unrolled horizon differentiates through the iterations (casadi AD); the
condensed horizon (default, :meth:`OffroadQuarterCarNMPC._condensed_functions`) uses the
implicit-function derivative of each sample's root, ``dv/dθ = -(∂r/∂θ)/(∂r/∂v)``, and
propagates the sensitivity to the moves sample by sample; at the converged roots both agree to
rounding (tests/test_nmpc_offroad_fast.py).  The default of 5 iterations
(:data:`N_ITER_DEFAULT`) leaves a residual far below the co-simulation's own interface tolerance
(docs/design-notes.md).

The sinkage column at the held slip enters as solver parameters: ``n_knots`` consecutive table
knots centred on the present load (:func:`column_window`; the prediction is the table exactly
inside the window and its linear extrapolation outside, and it does not model lift-off).  The
default 40 knots cover +-1000 N around the load on the thesis grid (50 N spacing between 1 and
7 kN); solve times of the horizon forms: ``benchmarks/nmpc_speed.py --offroad-only``.

The hysteretic NonlinHBV models take the acceleration sign ``+1/-1`` from the end-of-sample
rate against the previous one (as the plant helper); the co-simulated MRDamper compares with
its blended input rate, which has the same sign, so only ties differ.

Equilibrium corrections (Eqs. 6.21-6.27): the controller linearises about the passive
equilibrium at ``sr_eq_controller`` (thesis 0.2) while the plant's displacements are measured
from its own equilibrium (slip ``sr_eq`` of the TyreSoil FMU).  A rigid wheel sinks the
wheel centre and the body together, so ``Z_s,corr = Z_us,corr = z_eq(plant) - z_eq(controller)``:
Eqs. 6.21-6.22 shift the measured displacements, the predicted output rows 1-2 are in the
controller's coordinates (Eqs. 6.25-6.26) and the deflection row (Eq. 6.27) is unchanged.
Units SI.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from mr_cosim.components.control.nmpc.base import NMPCBase
from mr_cosim.components.control.nmpc.prediction import (
    N_STATE,
    OUTPUT_NAMES,
    CoupledDiscreteQuarterCar,
    DamperForce,
    accel_sign_next,
)
from mr_cosim.components.control.nmpc.quarter_car import (
    NMPCSettings,
    NMPCStep,
    move_to_sample_currents,
    weighted_output_factor,
)
from mr_cosim.components.control.nmpc.solver import JIT_OPTIONS, BoxLeastSquaresSolver, FunctionCompiler
from mr_cosim.components.damper.current_lag import lag_step
from mr_cosim.components.damper.models import saturate_force
from mr_cosim.components.terrain.implicit_corner import (
    INPUT_BLEND_DEFAULT,
    ImplicitCoupling,
    implicit_sample,
    wheel_load_N,
)
from mr_cosim.components.terrain.offroad_quarter_car import static_equilibrium
from mr_cosim.components.terrain.plut import PLUT
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams

#: Safeguarded Newton iterations per prediction sample (chosen by measurement, module docstring).
N_ITER_DEFAULT = 5
#: P-LUT knots of the held-slip sinkage column given to the solver (module docstring).
N_KNOTS_DEFAULT = 40
#: Horizon forms of :class:`OffroadQuarterCarNMPC`: one unrolled SX expression with AD through the
#: iterations, or a ``mapaccum`` of one sample propagating its own sensitivities (condensed).
HORIZON_FORMS = ("condensed", "unrolled")


def sinkage_column(plut: PLUT, sr: float) -> tuple[np.ndarray, np.ndarray]:
    """``(loads_N, z_m)`` of the P-LUT at slip ``sr`` (linear in slip between columns, linear
    extrapolation outside, as :meth:`mr_cosim.components.terrain.plut.PLUT.sinkage_scalar`)."""
    if not math.isfinite(float(sr)):
        raise ValueError(f"sr: expected a finite slip ratio, got {sr!r}")
    ys = plut.slips
    j = int(min(max(np.searchsorted(ys, sr, side="right") - 1, 0), ys.size - 2))
    u = (sr - ys[j]) / (ys[j + 1] - ys[j])
    return plut.loads_N.copy(), (1.0 - u) * plut.z_m[:, j] + u * plut.z_m[:, j + 1]


def hinge_coefficients(x_knots: Any, y_knots: Any, y2_knots: Any) -> Any:
    """Coefficients of two piecewise-linear interpolants through ``(x_knots, y_knots)`` and
    ``(x_knots, y2_knots)`` sharing the knots (increasing), in hinge form (:func:`hinge_eval`):
    ``[x_0 ... x_n-2, y_0, y2_0, s_0, s2_0, s_i - s_i-1 (i = 1 ... n-2), s2_i - s2_i-1]``.
    casadi SX (or numpy) arithmetic, so it is evaluated once per solve, not per sample."""
    n = int(x_knots.numel()) if hasattr(x_knots, "numel") else len(x_knots)
    s = [(y_knots[i + 1] - y_knots[i]) / (x_knots[i + 1] - x_knots[i]) for i in range(n - 1)]
    s2 = [(y2_knots[i + 1] - y2_knots[i]) / (x_knots[i + 1] - x_knots[i]) for i in range(n - 1)]
    parts = [x_knots[i] for i in range(n - 1)] + [y_knots[0], y2_knots[0], s[0], s2[0]]
    parts += [s[i] - s[i - 1] for i in range(1, n - 1)] + [s2[i] - s2[i - 1] for i in range(1, n - 1)]
    return ca.vertcat(*parts)


def hinge_eval(hc: Any, x: Any, n_knots: int) -> tuple[Any, Any]:
    """Both interpolants of :func:`hinge_coefficients` at ``x``: ``y_0 + s_0 (x - x_0) +
    sum_i (s_i - s_i-1) max(x - x_i, 0)``, linear extrapolation beyond the end knots (smooth
    casadi AD inside each segment, no table lookup node; the ``max`` terms are shared)."""
    m = n_knots - 1
    y, y2 = hc[m] + hc[m + 2] * (x - hc[0]), hc[m + 1] + hc[m + 3] * (x - hc[0])
    for i in range(1, m):
        h = ca.fmax(x - hc[i], 0.0)
        y = y + hc[m + 3 + i] * h
        y2 = y2 + hc[m + 3 + (m - 1) + i] * h
    return y, y2


def column_window(loads_N: np.ndarray, z_col: np.ndarray, load_N: float, n_knots: int) -> np.ndarray:
    """``[loads, z]`` of ``n_knots`` consecutive table knots centred on ``load_N`` (all knots
    if the table has fewer)."""
    n = loads_N.size
    w = min(int(n_knots), n)
    i0 = int(np.clip(np.searchsorted(loads_N, load_N) - w // 2, 0, n - w))
    return np.concatenate([loads_N[i0 : i0 + w], z_col[i0 : i0 + w]])


class OffroadPrediction:
    """casadi form of the implicit off-road sample (module docstring).

    ``n_knots``: number of consecutive P-LUT knots of the held-slip sinkage column given to the
    solver (parameters ``[loads, z]``, :func:`column_window`, centred on the present load);
    the sinkage is the table exactly between the first and last knot and its linear
    extrapolation outside.  ``n_iter``: iterations per sample of the safeguarded Newton method
    (:meth:`solve_load`).
    """

    def __init__(
        self,
        cp: ImplicitCoupling,
        damper_force: DamperForce,
        f_max_N: float,
        n_knots: int = N_KNOTS_DEFAULT,
        n_iter: int = N_ITER_DEFAULT,
    ) -> None:
        for name, val, low in (("n_knots", n_knots, 2), ("n_iter", n_iter, 1)):
            if not (isinstance(val, (int, np.integer)) and val >= low):
                raise ValueError(f"{name}: expected an integer >= {low}, got {val!r}")
        self.cp, self.n_knots, self.n_iter = cp, int(n_knots), int(n_iter)
        self.damper_force, self.f_max_N = damper_force, float(f_max_N)
        v = ca.SX.sym("v_rel")  # unknown: end-of-sample deflection rate [m/s]
        pre = ca.SX.sym("pre", 7)  # c0, c1, Z_us|k, Z_r|k+1, i_eff|k+1, v_rel|k, sign|k
        c0, c1, zus_k, zr, i_eff, v_k, sign_k = (pre[i] for i in range(7))
        # v_rel is affine in (L, z) (module docstring): v_rel = v_c(pre) + v_L L + v_z z with
        # constant v_L, v_z, so the knots map to v_rel knots v_c + w_i with w_i = v_L L_i + v_z z_i
        # fixed by the window: L and z are piecewise linear in u = v_rel - v_c with knots w_i
        Ls, zs = ca.SX.sym("L"), ca.SX.sym("z")
        out = implicit_sample(cp, Ls, zs, c0, c1, zus_k, zr, lambda x_, v_: 0.0)
        v_of = out[3] - out[5]
        grad = ca.Function("v_grad", [pre], [ca.jacobian(v_of, Ls), ca.jacobian(v_of, zs)])
        v_L, v_z = (float(g) for g in grad(np.zeros(7)))
        v_c = ca.substitute(v_of, ca.vertcat(Ls, zs), ca.DM.zeros(2))
        win = ca.SX.sym("window", 2 * self.n_knots)
        # knots of the window as vertical load / vertical sinkage (normal-load table on a slope)
        L_kn, z_kn = win[: self.n_knots] / cp.cos_theta, win[self.n_knots :] / cp.cos_theta
        #: ``coefficients(window) -> hc``: hinge coefficients of L(u), z(u), computed once per solve
        self.coefficients = ca.Function(
            "offroad_hinge", [win], [hinge_coefficients(v_L * L_kn + v_z * z_kn, L_kn, z_kn)], {"cse": True}
        )
        hc = ca.SX.sym("hc", 3 * self.n_knots - 1)
        L, z_vert = hinge_eval(hc, v - v_c, self.n_knots)
        sign_box: list = []

        def damper_end(x: ca.SX, v_: ca.SX) -> ca.SX:
            sgn = accel_sign_next(v_, v_k, sign_k)
            sign_box.append(sgn)
            return saturate_force(damper_force(x, v_, i_eff, sgn), f_max_N, xp=ca)

        r, F_d, Z_s, Zdot_s, Z_us, Zdot_us = implicit_sample(cp, L, z_vert, c0, c1, zus_k, zr, damper_end)
        #: ``residual(v_rel, pre, hc) -> (r, dr/dv_rel)``
        self.residual = ca.Function("offroad_residual", [v, pre, hc], [r, ca.jacobian(r, v)], {"cse": True})
        #: ``evaluate(v_rel, pre, hc) -> [Z_s, Zdot_s, Z_us, Zdot_us, F_d, sign, r, L]``
        self.evaluate = ca.Function(
            "offroad_sample",
            [v, pre, hc],
            [ca.vertcat(Z_s, Zdot_s, Z_us, Zdot_us, F_d, sign_box[0], r, L)],
            {"cse": True},
        )
        x0 = ca.SX.sym("state0", N_STATE)
        self.start_function = ca.Function("offroad_start", [x0], [ca.vertcat(*self.start(x0))])

    def start(self, state0: Any) -> tuple[Any, Any, Any]:
        """``(F_d, sign, L)`` at the first sample from the measured state (damper law, Eq. 5.24)."""
        xs0, xs1, zus, zdus, xm, v_prev, sign = (state0[i] for i in range(7))
        v = xs1 - zdus
        sign = accel_sign_next(v, v_prev, sign)
        F = saturate_force(self.damper_force(xs0 - zus, v, xm, sign), self.f_max_N, xp=ca)
        return F, sign, wheel_load_N(self.cp, xs0 - zus, F)

    def solve_rate(self, L: ca.SX, pre: ca.SX, hc: ca.SX) -> ca.SX:
        """Root of the decreasing ``r(v_rel)`` by ``n_iter`` safeguarded Newton steps from ``v_rel``.

        Every iterate tightens a bracket ``a < root < b`` (``r(a) > 0 > r(b)``); a Newton step
        that leaves the open bracket is replaced by the regula-falsi point of the bracket, so
        the 2-cycles plain Newton falls into on the steep pre-yield damper law cannot occur.
        """
        big = 1e12
        a, ra, b, rb = -big, 0.0, big, 0.0
        r, d = self.residual(L, pre, hc)
        for _ in range(self.n_iter):
            pos = r > 0.0
            a, ra = ca.if_else(pos, L, a), ca.if_else(pos, r, ra)
            b, rb = ca.if_else(pos, b, L), ca.if_else(pos, rb, r)
            newton = L - r / d
            inside = ca.logic_and(newton > a, newton < b)
            bracketed = ca.logic_and(a > -big, b < big)
            falsi = a - ra * (b - a) / (rb - ra)
            L = ca.if_else(ca.logic_or(inside, ca.logic_not(bracketed)), newton, falsi)
            r, d = self.residual(L, pre, hc)
        return L

    def predict(
        self, state0: ca.SX, currents_A: ca.SX, road_next_m: ca.SX, window: ca.SX
    ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """Unroll ``N = currents_A.numel()`` samples; ``road_next_m[j]`` = road at sample k+1+j,
        ``window`` = :func:`column_window` of the held-slip sinkage column.

        Returns ``(X, F, L, R)``: states ``[Z_s, Zdot_s, Z_us, Zdot_us, i_eff, v_prev, sign]``
        (7 x N+1, samples k ... k+N, controller coordinates), damper forces and loads
        (1 x N+1) and the residuals ``r(L)`` [N] of samples k+1 ... k+N (1 x N).
        """
        n = int(currents_A.numel())
        hc = self.coefficients(window)
        F, sign, L = self.start(state0)
        xs0, xs1, zus, zdus, xm = (state0[i] for i in range(5))
        X = [ca.vertcat(xs0, xs1, zus, zdus, xm, state0[5], sign)]
        Fs, Ls, Rs = [F], [L], []
        for k in range(n):
            v_k = xs1 - zdus
            c0, c1 = self.cp.explicit_part((xs0, xs1), F, zus, zdus)
            xm = lag_step(xm, currents_A[k], self.cp.model.dt_s, self.cp.model.tau_s)
            pre = ca.vertcat(c0, c1, zus, road_next_m[k], xm, v_k, sign)
            v = self.solve_rate(v_k, pre, hc)
            out = self.evaluate(v, pre, hc)
            xs0, xs1, zus, zdus, F, sign, L = (out[i] for i in (0, 1, 2, 3, 4, 5, 7))
            X.append(ca.vertcat(xs0, xs1, zus, zdus, xm, v_k, sign))
            Fs.append(F)
            Ls.append(L)
            Rs.append(out[6])
        return ca.horzcat(*X), ca.horzcat(*Fs), ca.horzcat(*Ls), ca.horzcat(*Rs)

    def carried_sample(
        self, z: ca.SX, i_cmd: ca.SX, z_r_next: ca.SX, hc: ca.SX, rate: ca.SX | None = None
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """One sample of :meth:`predict` on the carried state ``z = [Z_s, Zdot_s, Z_us, Zdot_us,
        i_eff, F_d, sign]`` with the command ``i_cmd`` held: ``(z_next, pre, v_rel)``.  ``rate``:
        end-of-sample deflection rate to use instead of :meth:`solve_rate` (sensitivities)."""
        xs0, xs1, zus, zdus, xm, F, sign = (z[j] for j in range(7))
        v_k = xs1 - zdus
        c0, c1 = self.cp.explicit_part((xs0, xs1), F, zus, zdus)
        xm = lag_step(xm, i_cmd, self.cp.model.dt_s, self.cp.model.tau_s)
        pre = ca.vertcat(c0, c1, zus, z_r_next, xm, v_k, sign)
        v = self.solve_rate(v_k, pre, hc) if rate is None else rate
        out = self.evaluate(v, pre, hc)
        return ca.vertcat(out[0], out[1], out[2], out[3], xm, out[4], out[5]), pre, v

    def stage_functions(self) -> tuple[ca.Function, ca.Function, ca.Function]:
        """``(step, rate, sensitivity)`` of one sample on the carried state (SX, for ``mapaccum``).

        ``step(z, i, z_r, hc) -> z_next``; ``rate(z, i, z_r, hc) -> v_rel`` (the root of the
        sample); ``sensitivity(v_rel, z, i, z_r, hc) -> (z_next, dz_next/d[z; i])`` with the
        implicit-function derivative of the root, ``dv/dθ = -(∂r/∂θ) / (∂r/∂v)`` at ``v_rel``
        (exact at the root; the iterations themselves are not differentiated).
        """
        z, i, zr = ca.SX.sym("z", 7), ca.SX.sym("i_cmd"), ca.SX.sym("z_r")
        hc = ca.SX.sym("hc", 3 * self.n_knots - 1)
        z_next, _, v = self.carried_sample(z, i, zr, hc)
        step = ca.Function("offroad_step", [z, i, zr, hc], [z_next], {"cse": True})
        rate = ca.Function("offroad_rate", [z, i, zr, hc], [v], {"cse": True})
        vs = ca.SX.sym("v_rel")
        z_v, pre_v, _ = self.carried_sample(z, i, zr, hc, rate=vs)
        theta = ca.vertcat(z, i)
        r = self.residual(vs, pre_v, hc)[0]
        dv = -ca.jacobian(r, theta) / ca.jacobian(r, vs)
        jac = ca.jacobian(z_v, theta) + ca.mtimes(ca.jacobian(z_v, vs), dv)
        sens = ca.Function("offroad_sensitivity", [vs, z, i, zr, hc], [z_v, jac], {"cse": True})
        return step, rate, sens

    def function(self, n_samples: int) -> ca.Function:
        """``pred(state0, currents[N], road_next[N], window) -> (X, F, L, R)`` (tests, analysis)."""
        x0, cur = ca.SX.sym("state0", N_STATE), ca.SX.sym("currents_A", n_samples)
        road, win = ca.SX.sym("road_next_m", n_samples), ca.SX.sym("window", 2 * self.n_knots)
        return ca.Function(
            "offroad_prediction",
            [x0, cur, road, win],
            list(self.predict(x0, cur, road, win)),
            ["state0", "currents_A", "road_next_m", "window"],
            ["X", "F", "L", "R"],
        )

    def window(self, plut: PLUT, sr: float, state0: np.ndarray) -> np.ndarray:
        """Solver parameters of the sinkage column at ``sr`` around the load of ``state0``."""
        loads, col = sinkage_column(plut, sr)
        L0 = float(self.start_function(state0)[2])
        return column_window(loads, col, L0 * self.cp.cos_theta, self.n_knots)


class OffroadQuarterCarNMPC(NMPCBase):
    """Section 6.6.4 NMPC: the quarter-car formulation (:class:`NMPCSettings`) with the implicit
    P-LUT unsprung sample (module docstring), the measured slip held over the horizon and the
    equilibrium corrections of Eqs. 6.21-6.27.

    ``sr``: slip used when :meth:`step` gets none; ``slope_rad``: terrain slope of the sinkage
    geometry (TyreSoil's ``slope``); ``blend``: sprung-input blend (the master's input_blend).
    """

    def __init__(
        self,
        model: CoupledDiscreteQuarterCar,
        plut: PLUT,
        params: QuarterCarParams,
        damper_force: DamperForce,
        f_max_N: float,
        output_scales: np.ndarray,
        sr: float,
        settings: NMPCSettings | None = None,
        sr_eq_plant: float = 0.0,
        sr_eq_controller: float = 0.2,
        slope_rad: float = 0.0,
        blend: float = INPUT_BLEND_DEFAULT,
        n_knots: int = N_KNOTS_DEFAULT,
        n_iter: int = N_ITER_DEFAULT,
        horizon: str = "condensed",
        compile_functions: FunctionCompiler | None = None,
    ) -> None:
        self.settings = s = settings or NMPCSettings()
        scales = self._checked_scales(model.dt_s, output_scales, OUTPUT_NAMES, f_max_N)
        self.plut, self.sr = plut, float(sr)
        sinkage_column(plut, self.sr)  # validates sr
        z_plant = static_equilibrium(plut, params, sr_eq_plant).z_eq_m
        z_ctrl = static_equilibrium(plut, params, sr_eq_controller).z_eq_m
        #: Eqs. 6.21-6.22 (equal for a rigid wheel): plant -> controller coordinates.
        self.z_corr_m = z_plant - z_ctrl
        cp = ImplicitCoupling.build(model, params, z_ctrl, slope_rad, blend)
        self.prediction = OffroadPrediction(cp, damper_force, f_max_N, n_knots, n_iter)
        if horizon not in HORIZON_FORMS:
            raise ValueError(f"horizon: expected one of {HORIZON_FORMS}, got {horizon!r}")
        self.horizon = horizon
        factor = weighted_output_factor(model, s.q, scales)
        bounds = (np.full(s.n_moves, s.i_min_A), np.full(s.n_moves, s.i_max_A))
        if horizon == "condensed":
            cost, gn = self._condensed_functions(factor)
            self.solver = BoxLeastSquaresSolver.from_functions(
                cost, gn, *bounds, s.method, s.max_iter, s.tol, s.rtol_cost, compile_functions
            )
        else:
            U = ca.SX.sym("U", s.n_moves)
            x0 = ca.SX.sym("state0", N_STATE)
            road = ca.SX.sym("road", s.n_samples)
            col = ca.SX.sym("window", 2 * self.prediction.n_knots)
            X, F, _, _ = self.prediction.predict(x0, move_to_sample_currents(U, s), road, col)
            Z = ca.vertcat(X[0:4, 1:], F[:, 1:])  # outputs are linear in these (Eq. 6.10)
            resid = ca.vertcat(ca.vec(ca.mtimes(ca.DM(factor), Z)), np.sqrt(s.r) * U)
            self._least_squares_solver(
                U, ca.vertcat(x0, road, col), resid, JIT_OPTIONS if s.jit else {}, compile_functions
            )
        self.reset()

    def _condensed_functions(self, factor: np.ndarray) -> tuple[ca.Function, ca.Function]:
        """``cost(U, P)`` and ``gauss_newton(U, P) -> (J, H, g)`` of the condensed horizon.

        One SX stage per 1 ms sample (:meth:`OffroadPrediction.stage_functions`) carries the
        state, its sensitivity ``S = dz/dU`` (7 x n_u, ``S+ = A S + B e^T`` with ``e = di/dU``
        of the held moves) and the Gauss-Newton sums ``|r|^2``, ``J_r^T J_r``, ``J_r^T r`` of its
        output residual (Eq. 6.20 rows ``L z``, :func:`weighted_output_factor`); the horizon is
        a casadi ``mapaccum`` of it, so the expression (and generated C) is one sample long.
        """
        s, pr = self.settings, self.prediction
        n_u, n_s, n_w = s.n_moves, s.n_samples, 2 * pr.n_knots
        step, rate, sens = pr.stage_functions()
        L = ca.DM(factor)
        sel = [0, 1, 2, 3, 5]  # Z_s, Zdot_s, Z_us, Zdot_us, F_d of the carried state
        z, i, zr = ca.SX.sym("z", 7), ca.SX.sym("i_cmd"), ca.SX.sym("z_r")
        hc = ca.SX.sym("hc", 3 * pr.n_knots - 1)
        S, e = ca.SX.sym("S", 7, n_u), ca.SX.sym("e", n_u)
        H, g, c = ca.SX.sym("H", n_u, n_u), ca.SX.sym("g", n_u), ca.SX.sym("c")
        # cost-only stage (line search)
        z1 = step(z, i, zr, hc)
        r1 = ca.mtimes(L, z1[sel])
        cost_stage = ca.Function(
            "offroad_cost_stage", [ca.vertcat(z, c), i, zr, hc], [ca.vertcat(z1, c + ca.sumsqr(r1))], {"cse": True}
        )
        # Gauss-Newton stage
        z2, jac = sens(rate(z, i, zr, hc), z, i, zr, hc)
        S2 = ca.mtimes(jac[:, :7], S) + ca.mtimes(jac[:, 7], e.T)
        r2, J2 = ca.mtimes(L, z2[sel]), ca.mtimes(L, S2[sel, :])
        acc = ca.vertcat(z, ca.vec(S), c, ca.vec(H), g)
        gn_stage = ca.Function(
            "offroad_gn_stage",
            [acc, i, e, zr, hc],
            [ca.vertcat(z2, ca.vec(S2), c + ca.sumsqr(r2), ca.vec(H + ca.mtimes(J2.T, J2)), g + ca.mtimes(J2.T, r2))],
            {"cse": True},
        )
        # horizon in MX
        U, P = ca.MX.sym("U", n_u), ca.MX.sym("P", N_STATE + n_s + n_w)
        x0, road, win = P[:N_STATE], P[N_STATE : N_STATE + n_s], P[N_STATE + n_s :]
        x0s = ca.SX.sym("state0", N_STATE)
        start = ca.Function("offroad_start_z", [x0s], [ca.vertcat(x0s[:5], *pr.start(x0s)[:2])])
        usx = ca.SX.sym("u", n_u)
        repelem = ca.Function("repelem", [usx], [move_to_sample_currents(usx, s)])
        E = np.zeros((n_u, n_s))  # d i_k / d U of the held moves (MRPassive tail: 0)
        for k in range(min(n_s, n_u * s.hold_samples)):
            E[k // s.hold_samples, k] = 1.0
        z0, h = start(x0), pr.coefficients(win)
        cur = repelem(U).T
        c_end = cost_stage.mapaccum("offroad_cost_horizon", n_s)(ca.vertcat(z0, 0.0), cur, road.T, h)
        J = c_end[7, -1] + s.r * ca.sumsqr(U)
        cost = ca.Function("nmpc_cost", [U, P], [J])
        a0 = ca.vertcat(z0, ca.DM.zeros(7 * n_u + 1 + n_u * n_u + n_u))
        a_end = gn_stage.mapaccum("offroad_gn_horizon", n_s)(a0, cur, ca.DM(E), road.T, h)[:, -1]
        o = 7 + 7 * n_u
        J_gn = a_end[o] + s.r * ca.sumsqr(U)
        H_gn = 2.0 * (ca.reshape(a_end[o + 1 : o + 1 + n_u * n_u], n_u, n_u) + s.r * ca.DM.eye(n_u))
        g_gn = 2.0 * (a_end[o + 1 + n_u * n_u :] + s.r * U)
        gn = ca.Function("nmpc_gn", [U, P], [J_gn, H_gn, g_gn])
        return cost, gn

    def corrected_state(self, state0: np.ndarray) -> np.ndarray:
        """Eqs. 6.21-6.22: measured displacements in the controller's coordinates."""
        x = np.asarray(state0, dtype=float).ravel().copy()
        x[0] -= self.z_corr_m
        x[2] -= self.z_corr_m
        return x

    def parameters(self, state0: np.ndarray, preview_next_m: np.ndarray, sr: float | None = None) -> np.ndarray:
        """Solver parameters: corrected state, road k+1 ... k+N, sinkage-column window at ``sr``."""
        x = np.asarray(state0, dtype=float).ravel()
        road = np.asarray(preview_next_m, dtype=float).ravel()
        if x.size != N_STATE or road.size != self.settings.n_samples:
            raise ValueError(
                f"state0/preview_next_m: expected {N_STATE} and "
                f"{self.settings.n_samples} values, got {x.size}, {road.size}"
            )
        xc = self.corrected_state(x)
        win = self.prediction.window(self.plut, self.sr if sr is None else float(sr), xc)
        return np.concatenate([xc, road, win])

    def step(self, state0: np.ndarray, preview_next_m: np.ndarray, sr: float | None = None) -> NMPCStep:
        """``state0`` in plant coordinates (:meth:`~mr_cosim.components.terrain.implicit_corner.OffroadQuarterCarPlant.nmpc_state`),
        ``preview_next_m`` = road at samples k+1 ... k+N (plant coordinates), ``sr`` the
        measured slip held over the horizon (default: the constructor's)."""
        slip = self.sr if sr is None else float(sr)
        p = self.parameters(state0, preview_next_m, slip) if math.isfinite(slip) else None
        moves, status, iters, dt, cost = self.memory.solve(p)
        return NMPCStep(float(moves[0]), status, iters, dt, cost, moves)
