"""MR-damper model identification from sinusoidal test data (thesis Section 3.4, Appendix A).

The thesis's Model Fitting Application, re-implemented on the project's own force laws
(:mod:`mr_cosim.components.damper.mr_damper`; no second copy of the equations lives here):

1. smooth the measured displacement with a first-order Fourier model and differentiate it
   analytically for velocity and acceleration (Section 3.4.1,
   :mod:`mr_cosim.components.identification.fourier_smoothing`);
2. fit NonlinHBV, modNonlinHBV, NVEP, modNVEP, the modified Bouc–Wen model or the linear
   (equivalent viscous) damper ``F = C_d v`` by least squares of Eq. 3.18, optionally robust (LAR or bisquare, Table A.1,
   :mod:`mr_cosim.components.identification.robust_least_squares`), returning parameters, RMSE and 95 % confidence
   intervals — to one test case, or jointly to several cases of one current (e.g. loops at
   several frequencies: their residual vectors are stacked, so one parameter set minimises
   Eq. 3.18 summed over all their samples);
3. batch over a test matrix (currents × frequencies) into per-parameter current tables
   (:class:`~mr_cosim.components.damper.table.DamperTable`, one per frequency; Section 3.5), with the
   thesis's leave-one-out check of table interpolation (the 0.5 A, 1 Hz case of Fig. 3.6);
   optionally one joint fit per current over all its frequencies.

Starting values (Table 3.1 and what the thesis leaves open)
------------------------------------------------------------
* NonlinHBV / modNonlinHBV: "graphical hand calculation" from the loop itself
  (:func:`hbv_graphical_start`): a linear regression ``F = C_po v ± F_y (+ c_i)`` on the
  post-yield samples (``|v| > 0.6 v_max``) and ``F = C_pr v + b_±`` on each pre-yield branch
  (``|v| < 0.15 v_max``, split by the sign of the acceleration), ``V_0 = (b_− − b_+)/(2 C_pr)``.
* NVEP / modNVEP (Table 3.1, the NHBV results seed the NVEP fit): ``C_vi = C_po``, ``F_c = F_y``,
  ``v_y = V_0``, ``c_i = 0``, ``v_i = 0``. Table 3.1 gives ``ε_y, ε_c`` only as the range
  ``[0 10]`` (used as bounds, m/s); they start at ``V_0 / 4`` (a shaping width of the order of
  the pre-yield band). The rows for ``C_ve`` and ``K_ve`` are lost from the thesis text; they
  start at ``C_ve = C_pr`` (Snyder et al. 2001: the pre-yield viscous slope) and ``K_ve = 0``.
  NVEP is seeded by NonlinHBV, modNVEP by NonlinHBV as well (Table 3.1 starts its shifts at 0).
* Modified Bouc–Wen: Spencer et al. (1997) shape parameters ``A = 301, n = 2, β = γ =
  3.63e6 m⁻²`` (held fixed: ``(α, A, β, γ) → (α/s, sA, β/s, γ/s)`` leaves the force unchanged
  for n = 2, so they are not jointly identifiable; Spencer fixes ``A`` and ``n`` too), and
  from the modNonlinHBV fit ``c0 = C_po`` (post-yield slope), ``α = F_y / z_max`` with the
  envelope ``z_max = √(A / (β + γ))`` (yield force), ``c1 = C_pr`` (pre-yield slope),
  ``f0 = c_i`` (offset), ``k0 = C_pr · ω``-scaled Spencer stiffness and ``k1 = 0``.
  Fitted: ``c0, c1, k0, k1, f0, alpha, gamma, beta``.

* Linear (``F = C_d v``, the thesis's Linear Damping model): Eq. 3.18 is linear in ``C_d``, so
  its start is already the closed-form least-squares slope ``C_d = Σ F v / Σ v²`` (clipped at
  0; :func:`linear_start`); the solver then only adds the robust weights and the confidence
  interval. From an HBV seed (:func:`starting_values`) it starts at the post-yield slope ``C_po``.

Bouc–Wen is simulated by :mod:`mr_cosim.components.identification.bouc_wen_simulation` (fixed-step RK4 of
:func:`mr_cosim.components.damper.mr_damper.bouc_wen_state_derivative`, driven by the analytic Fourier
displacement and velocity, after one warm-up period so the internal states are on the periodic
orbit). NonlinHBV branches use the sign of the analytic acceleration (``≥ 0`` selects Eq. 3.7).

Pure numpy/scipy; no file I/O (the CLI and data-file writers live in ``cosim/``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from mr_cosim.components.damper.mr_damper import bouc_wen_force, model_force
from mr_cosim.components.damper.table import MODEL_NAMES, param_names
from mr_cosim.components.identification.bouc_wen_simulation import (
    choose_substeps,
    integration_error_N,
    simulate_bouc_wen_states,
)
from mr_cosim.components.identification.fit_starts import (
    BOUC_WEN_FIXED,
    _graphical_start,
    bounds_and_scale,
    free_names,
    hbv_graphical_start,
    linear_start,
    starting_values,
)
from mr_cosim.components.identification.fourier_smoothing import (
    FourierFit,
    check_time_displacement,
    fit_first_order_fourier,
)
from mr_cosim.components.identification.robust_least_squares import (
    ROBUST_OPTIONS,
    RobustFitResult,
    robust_least_squares,
)

__all__ = [
    "DamperTestCase",
    "Kinematics",
    "ModelFit",
    "MIN_SAMPLES",
    "BOUC_WEN_FIXED",
    "smooth_test_case",
    "predict_force",
    "hbv_graphical_start",
    "linear_start",
    "starting_values",
    "fit_damper_model",
]

#: Fewest samples accepted per test case (a 1 ms-sampled cycle has hundreds).
MIN_SAMPLES: int = 50
#: Largest accepted Bouc–Wen integration error of a fit, per case [N]: this floor or
#: :data:`BW_INTEGRATION_REL_TOL` of the case's peak force, whichever is larger.
BW_INTEGRATION_TOL_N: float = 1.0
BW_INTEGRATION_REL_TOL: float = 2e-3
#: A fitted parameter is "not moved" when it differs from its start by less than this
#: fraction of its scale (and is not on a bound): the solver never used it.
NOT_MOVED_REL: float = 1e-9
#: A fit that explains less than this fraction of the force variance (1 - RMSE²/var) fails.
MIN_EXPLAINED_VARIANCE: float = 0.1


def explained_variance(rmse_N: float, f_N: np.ndarray) -> float:
    """``1 - RMSE² / var(F)`` of a fit to forces ``f_N`` (1: exact; <= 0: no better than the mean)."""
    var = float(np.var(np.asarray(f_N, float)))
    return 1.0 - rmse_N**2 / var if var > 0.0 else 0.0


@dataclass(frozen=True)
class DamperTestCase:
    """One constant-current sinusoidal test (Section 3.4.1).

    Attributes:
        t_s: sample times [s], strictly increasing.
        x_m: measured piston displacement [m] (extension positive).
        f_N: measured damper force [N] (positive resisting extension).
        current_A: constant coil current of the test [A].
        frequency_Hz: test frequency [Hz]; ``None`` lets the Fourier fit find it.
        label: free text used in reports and plot names.
    """

    t_s: np.ndarray
    x_m: np.ndarray
    f_N: np.ndarray
    current_A: float
    frequency_Hz: float | None = None
    label: str = ""

    def __post_init__(self) -> None:
        t, x = check_time_displacement(self.t_s, self.x_m, min_samples=MIN_SAMPLES)
        f = np.asarray(self.f_N, dtype=float)
        if f.shape != t.shape:
            raise ValueError(f"f_N must have one value per sample ({t.size}), got shape {f.shape}")
        if not np.all(np.isfinite(f)):
            raise ValueError("f_N contains NaN or infinite values")
        if not math.isfinite(self.current_A) or self.current_A < 0.0:
            raise ValueError(f"current_A must be a finite current >= 0 A, got {self.current_A!r}")
        if self.frequency_Hz is not None and not (math.isfinite(self.frequency_Hz) and self.frequency_Hz > 0):
            raise ValueError(f"frequency_Hz must be > 0 Hz or None, got {self.frequency_Hz!r}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "x_m", x)
        object.__setattr__(self, "f_N", f)
        object.__setattr__(self, "current_A", float(self.current_A))


@dataclass(frozen=True)
class Kinematics:
    """Fourier-smoothed kinematics of one test (Section 3.4.1); arrays per sample."""

    t_s: np.ndarray
    x_m: np.ndarray
    v_mps: np.ndarray
    a_mps2: np.ndarray
    fourier: FourierFit

    @property
    def accel_sign(self) -> np.ndarray:
        """+1 where the analytic acceleration is ≥ 0 (Eq. 3.7 branch), else −1 (Eq. 3.8)."""
        return np.where(self.a_mps2 >= 0.0, 1.0, -1.0)


def smooth_test_case(case: DamperTestCase) -> Kinematics:
    """First-order Fourier smoothing and analytic differentiation of a test (Section 3.4.1)."""
    ff = fit_first_order_fourier(case.t_s, case.x_m, case.frequency_Hz)
    if not ff.amplitude_m > 1e-9 * max(1.0, float(np.max(np.abs(case.x_m)))):
        raise ValueError(
            f"x_m: no sinusoidal motion in test case {case.label or case.current_A!r} "
            f"(fitted amplitude {ff.amplitude_m:g} m)"
        )
    t = case.t_s
    return Kinematics(t, ff.displacement(t), ff.velocity(t), ff.acceleration(t), ff)


def _fourier_tuple(kin: Kinematics) -> tuple[float, float, float, float]:
    ff = kin.fourier
    return (ff.a0_m, ff.a1_m, ff.b1_m, ff.omega_rad_s)


def _bouc_wen_states(
    p: Mapping[str, float], kin: Kinematics, substeps: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Internal states (y, z) [m] of the modified Bouc–Wen model along the test, periodic start."""
    return simulate_bouc_wen_states(p, kin.t_s, _fourier_tuple(kin), substeps=substeps)


def bw_integration_tolerance_N(f_N: np.ndarray) -> float:
    """Accepted Bouc–Wen integration error [N] on a case with forces ``f_N``."""
    return max(BW_INTEGRATION_TOL_N, BW_INTEGRATION_REL_TOL * float(np.max(np.abs(f_N))))


def bw_substeps(
    params: Mapping[str, float], kin: Kinematics, tol_N: float, start: int | None = None
) -> tuple[int, float]:
    """Backward-Euler sub-steps per sample meeting ``tol_N`` on this case, and the error [N]
    (:func:`mr_cosim.components.identification.bouc_wen_simulation.choose_substeps`)."""
    return choose_substeps(params, kin.t_s, _fourier_tuple(kin), tol_N, start=start)


def predict_force(
    model: str, params: Mapping[str, float], kin: Kinematics, *, bw_substeps: int | None = None
) -> np.ndarray:
    """Model force [N] along the smoothed test kinematics, using :mod:`mr_cosim.components.damper.mr_damper`.

    NonlinHBV/modNonlinHBV take the branch from the sign of the analytic acceleration;
    NVEP/modNVEP/Linear are algebraic in (x, v); BoucWen integrates its internal states with
    ``bw_substeps`` backward-Euler sub-steps per sample (default: the plant's sub-step).
    """
    if model not in MODEL_NAMES:
        raise ValueError(f"model: expected one of {MODEL_NAMES}, got {model!r}")
    if model == "BoucWen":
        y, z = _bouc_wen_states(params, kin, bw_substeps)
        return np.asarray(bouc_wen_force(kin.x_m, kin.v_mps, y, z, params), dtype=float)
    return np.asarray(model_force(model, kin.x_m, kin.v_mps, params, accel_sign=kin.accel_sign), dtype=float)


# ---------------------------------------------------------------------------- fits
@dataclass(frozen=True)
class ModelFit:
    """Identified parameters of one model on one test case, or on several cases jointly.

    Attributes:
        model: model name.
        params: all model parameters (fitted and fixed) [SI units of ``PARAM_SPECS``].
        ci_low, ci_high: confidence bounds of the fitted parameters (fixed ones omitted).
        confidence: level of the bounds (0.95).
        rmse_N: root-mean-square force error of the fit over all fitted samples [N] (Table 3.2).
        robust: ``"off"``, ``"lar"`` or ``"bisquare"``.
        current_A, frequency_Hz: test conditions (``frequency_Hz`` from the Fourier fit when the
            test did not state it; for a joint fit the lowest of ``case_frequencies_Hz``, the
            frequency the resulting table row is filed under).
        label: the test case's label (joint fit: the labels joined by ``" + "``).
        n_samples: number of samples fitted (all cases).
        converged: the fit is usable: the solver converged, every fitted parameter moved from its
            start (or ended on a bound) and, for Bouc–Wen, the integration error is within
            tolerance (see ``failure``).
        at_bound: fitted parameters that ended on a bound.
        start: starting values used.
        case_rmse_N: RMSE [N] on each fitted case, in input order (one entry for a single case).
        case_frequencies_Hz: frequency [Hz] of each fitted case, in input order.
        failure: why the fit is not usable ("" when ``converged``): the solver failed, fitted
            parameters did not move from their start, the fit explains less than
            :data:`MIN_EXPLAINED_VARIANCE` of the force variance, or the Bouc–Wen integration
            error exceeded its tolerance.
        not_moved: fitted parameters still at their start value (and not on a bound).
        bw_substeps: Bouc–Wen backward-Euler sub-steps per sample used on each case.
        integration_error_N: estimated Bouc–Wen integration error [N] on each case at the
            fitted parameters (``2 RMS(F_m − F_2m)``).
    """

    model: str
    params: dict[str, float]
    ci_low: dict[str, float]
    ci_high: dict[str, float]
    confidence: float
    rmse_N: float
    robust: str
    current_A: float
    frequency_Hz: float
    label: str
    n_samples: int
    converged: bool
    at_bound: tuple[str, ...]
    start: dict[str, float] = field(default_factory=dict)
    case_rmse_N: tuple[float, ...] = ()
    case_frequencies_Hz: tuple[float, ...] = ()
    failure: str = ""
    not_moved: tuple[str, ...] = ()
    bw_substeps: tuple[int, ...] = ()
    integration_error_N: tuple[float, ...] = ()


def _as_cases(case: DamperTestCase | Sequence[DamperTestCase]) -> list[DamperTestCase]:
    """One case or a non-empty sequence of cases at one current (joint fit)."""
    cases = [case] if isinstance(case, DamperTestCase) else list(case)
    if not cases:
        raise ValueError("case: need at least one test case")
    bad = [type(c).__name__ for c in cases if not isinstance(c, DamperTestCase)]
    if bad:
        raise ValueError(f"case: expected DamperTestCase objects, got {bad}")
    currents = sorted({c.current_A for c in cases})
    if len(currents) > 1:
        raise ValueError(
            f"case: a joint fit identifies one parameter set at one current; the cases have currents {currents} A"
        )
    return cases


def fit_damper_model(
    model: str,
    case: DamperTestCase | Sequence[DamperTestCase],
    *,
    robust: str = "off",
    start: Mapping[str, float] | None = None,
    kinematics: Kinematics | Sequence[Kinematics] | None = None,
    confidence: float = 0.95,
    max_nfev: int | None = None,
) -> ModelFit:
    """Fit ``model`` to one test case, or jointly to several, by (robust) least squares of Eq. 3.18.

    A joint fit (``case`` a sequence, e.g. the 1, 6 and 15 Hz loops at one current) identifies
    one parameter set minimising Eq. 3.18 summed over the samples of all cases: the residual
    vectors of the cases are stacked. The cases must share one current.

    Args:
        model: one of :data:`MODEL_NAMES`.
        case: the test data (one :class:`DamperTestCase` or a sequence at one current).
        robust: ``"off"`` (plain Eq. 3.18), ``"lar"`` or ``"bisquare"`` (Table A.1).
        start: starting values (all free parameters of ``model``); default Table 3.1 via a
            NonlinHBV/modNonlinHBV seed fit to the same case(s) (see module docstring).
        kinematics: pre-computed :func:`smooth_test_case` result(s), one per case.
        confidence: level of the returned confidence intervals.
        max_nfev: cap on residual evaluations per solver call (default: scipy's).

    Returns:
        :class:`ModelFit`; ``converged`` is False (and ``failure`` says why) when the solver
        failed, a fitted parameter never moved from its start, or the Bouc–Wen integration
        error at the fitted parameters exceeds :func:`bw_integration_tolerance_N`.
    """
    if model not in MODEL_NAMES:
        raise ValueError(f"model: expected one of {MODEL_NAMES}, got {model!r}")
    if robust not in ROBUST_OPTIONS:
        raise ValueError(f"robust: expected one of {ROBUST_OPTIONS}, got {robust!r}")
    cases = _as_cases(case)
    kins = _kinematics_of(cases, kinematics)
    fs = [c.f_N for c in cases]
    start_d = _start_of(model, start, kins, fs)
    names = free_names(model)
    fixed = {n: float(start_d[n]) for n in param_names(model) if n not in names}
    vmax = max(float(np.max(np.abs(k.v_mps))) for k in kins)
    fscale = max(float(np.max(np.abs(f))) for f in fs) or 1.0
    lo, hi, sc = bounds_and_scale(model, names, start_d, vmax, fscale)
    f_all = np.concatenate(fs)
    subs: list[int | None] = [None] * len(kins)
    tols = [bw_integration_tolerance_N(f) for f in fs]
    if model == "BoucWen":  # error-controlled sub-steps per case, chosen at the start
        subs = [bw_substeps(start_d, k, tol)[0] for k, tol in zip(kins, tols)]

    def residual(p: np.ndarray) -> np.ndarray:
        params = dict(zip(names, p.tolist()), **fixed)
        return np.concatenate([predict_force(model, params, k, bw_substeps=m) for k, m in zip(kins, subs)]) - f_all

    p0 = [start_d[n] for n in names]

    kw = dict(lower=lo, upper=hi, scale=sc, robust=robust, confidence=confidence, max_nfev=max_nfev)

    def solve(p_start: Sequence[float]) -> RobustFitResult:
        return robust_least_squares(residual, p_start, **kw)  # type: ignore[arg-type]

    res = solve(p0)
    errs: list[float] = []
    if model == "BoucWen":
        res, subs, errs = _settle_bouc_wen_substeps(res, solve, names, fixed, kins, tols, subs)
    params = dict(zip(names, res.params.tolist()), **fixed)
    at_bound = tuple(n for n, b in zip(names, res.at_bound) if b)
    not_moved = tuple(
        n
        for n, p_fit, p_start, s_n in zip(names, res.params, p0, sc)
        if abs(p_fit - p_start) <= NOT_MOVED_REL * max(abs(s_n), abs(p_start)) and n not in at_bound
    )
    failure = fit_failures(res, not_moved, f_all, errs, tols, cases)
    case_rmse, freqs = _per_case(res, fs, cases, kins)
    return ModelFit(
        model=model,
        params={n: float(params[n]) for n in param_names(model)},
        ci_low=dict(zip(names, res.ci_low.tolist())),
        ci_high=dict(zip(names, res.ci_high.tolist())),
        confidence=confidence,
        rmse_N=res.rmse,
        robust=robust,
        current_A=cases[0].current_A,
        frequency_Hz=min(freqs),
        label=" + ".join(c.label for c in cases),
        n_samples=int(f_all.size),
        converged=not failure,
        at_bound=at_bound,
        start={n: float(start_d[n]) for n in param_names(model)},
        case_rmse_N=case_rmse,
        case_frequencies_Hz=freqs,
        failure="; ".join(failure),
        not_moved=not_moved,
        bw_substeps=tuple(int(m) for m in subs if m is not None),
        integration_error_N=tuple(float(e) for e in errs),
    )


def _per_case(
    res: RobustFitResult, fs: list[np.ndarray], cases: list[DamperTestCase], kins: list[Kinematics]
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """RMSE [N] and frequency [Hz] of each case of a (joint) fit."""
    parts = np.split(np.asarray(res.residuals, float), np.cumsum([f.size for f in fs])[:-1])
    freqs = tuple(
        float(c.frequency_Hz if c.frequency_Hz is not None else k.fourier.frequency_Hz) for c, k in zip(cases, kins)
    )
    return tuple(float(np.sqrt(np.mean(r**2))) for r in parts), freqs


def _kinematics_of(
    cases: list[DamperTestCase], kinematics: Kinematics | Sequence[Kinematics] | None
) -> list[Kinematics]:
    if kinematics is None:
        return [smooth_test_case(c) for c in cases]
    kins = [kinematics] if isinstance(kinematics, Kinematics) else list(kinematics)
    if len(kins) != len(cases):
        raise ValueError(f"kinematics: expected one per case ({len(cases)}), got {len(kins)}")
    return kins


def _start_of(
    model: str, start: Mapping[str, float] | None, kins: Sequence[Kinematics], fs: Sequence[np.ndarray]
) -> dict[str, float]:
    """The given starting values (every free parameter), or Table 3.1's from a seed fit."""
    if start is None:
        start_d = _default_start(model, kins, fs)
    else:
        start_d = {k: float(v) for k, v in start.items()}
        if model == "BoucWen":
            start_d = {**BOUC_WEN_FIXED, **start_d}
    missing = [n for n in free_names(model) if n not in start_d]
    if missing:
        raise ValueError(f"start: missing starting values for {model} parameters {missing}")
    return start_d


def _settle_bouc_wen_substeps(res: RobustFitResult, solve, names, fixed, kins, tols, subs):  # noqa: ANN001, ANN202
    """Re-check the Bouc–Wen sub-steps at the fitted parameters; refine and refit (at most three
    times) until they agree. Returns ``(fit, sub-steps, integration errors [N])``."""
    for _ in range(3):
        fitted = dict(zip(names, res.params.tolist()), **fixed)
        checks = [bw_substeps(fitted, k, tol, start=m) for k, tol, m in zip(kins, tols, subs)]
        if [m for m, _ in checks] == subs:
            return res, subs, [e for _, e in checks]
        subs = [m for m, _ in checks]
        res = solve(res.params)
    fitted = dict(zip(names, res.params.tolist()), **fixed)
    return res, subs, [integration_error_N(fitted, k.t_s, _fourier_tuple(k), m) for k, m in zip(kins, subs)]


def fit_failures(
    res: RobustFitResult,
    not_moved: tuple[str, ...],
    f_all: np.ndarray,
    errs: list[float],
    tols: list[float],
    cases: list[DamperTestCase],
    what: str = "parameters",
) -> list[str]:
    """Why a fit is not to be trusted (empty: converged): the solver failed, fitted ``what``
    never moved, the model explains too little of the force, or the Bouc–Wen integration error
    exceeds its tolerance."""
    failure = []
    if not res.converged:
        failure.append(f"solver did not converge ({res.message})")
    if not_moved:
        failure.append(f"{what} {list(not_moved)} did not move from their start")
    ev = explained_variance(res.rmse, f_all)
    if ev < MIN_EXPLAINED_VARIANCE:
        failure.append(
            f"the fit explains {100 * ev:.3g} % of the force variance "
            f"(< {100 * MIN_EXPLAINED_VARIANCE:g} %): the model does not describe the data"
        )
    too_big = [
        f"{e:.3g} N > {tol:.3g} N at {c.label or (c.current_A, c.frequency_Hz)}"
        for e, tol, c in zip(errs, tols, cases)
        if not e <= tol
    ]
    if too_big:
        failure.append("Bouc-Wen integration error above tolerance: " + "; ".join(too_big))
    return failure


def _default_start(model: str, kins: Sequence[Kinematics], fs: Sequence[np.ndarray]) -> dict[str, float]:
    """Table 3.1 start from the graphical HBV estimate of the (stacked) loops and an HBV seed fit."""
    omega = kins[0].fourier.omega_rad_s
    v = np.concatenate([k.v_mps for k in kins])
    sgn = np.concatenate([k.accel_sign for k in kins])
    f = np.concatenate(fs)
    if model in ("NonlinHBV", "modNonlinHBV"):
        return _graphical_start(v, sgn, f, shifted=model == "modNonlinHBV")
    if model == "Linear":
        return linear_start(v, f)
    seed_model = "modNonlinHBV" if model == "BoucWen" else "NonlinHBV"
    seed_start = _graphical_start(v, sgn, f, shifted=seed_model == "modNonlinHBV")
    # the seed fit is plain least squares (Table 3.1 seeds from the NHBV result; a robust seed
    # only moves the start, and a poor one can lead NVEP into a degenerate local minimum)
    cases = [DamperTestCase(k.t_s, k.x_m, fk, 0.0, k.fourier.frequency_Hz) for k, fk in zip(kins, fs)]
    seed = fit_damper_model(seed_model, cases, robust="off", start=seed_start, kinematics=kins).params
    return starting_values(model, seed, omega)
