"""Nonlinear least squares with the robust options of thesis Table A.1 (LAR, bisquare).

The thesis's Model Fitting Application minimises Eq. 3.18,
``J(p) = Σ_k |F_d(t_k) − F̂_d(t_k; p)|²``, with MATLAB's nonlinear least squares and an optional
robust method (Table A.1). This module is a model-agnostic re-implementation on top of
``scipy.optimize.least_squares`` (trust-region reflective, bounds supported):

``robust="off"``
    plain least squares of Eq. 3.18.
``robust="lar"``
    least absolute residuals, ``min Σ |r_k|``. scipy has no exact L1 solver for nonlinear models;
    ``least_squares(loss="soft_l1", f_scale=c)`` minimises ``Σ 2c²(√(1 + (r_k/c)²) − 1)``, the
    pseudo-Huber function, which equals ``2c·Σ|r_k|`` up to ``O(c²)`` per residual: as
    ``c → 0`` its minimiser tends to the L1 minimiser. A tiny ``c`` from a poor start is badly
    conditioned, so ``c`` is decreased by continuation, ``c = 10⁻¹, 10⁻², … , lar_delta`` times
    the RMS of the plain least-squares residuals, each stage warm-started from the previous
    one. Replacing ``|r|`` by the pseudo-Huber term changes the objective by at most ``N·c``.
    (IRLS with weights ``1/max(|r_k|, δ)`` reaches the same point but needs ~50 full solves;
    the continuation needs ~6.) Checked against an exact linear-programme L1 solution in the
    tests. The final weights reported are the soft-L1 IRLS weights ``1/√(1 + (r/c)²)``
    normalised to a maximum of 1, used for the confidence intervals.
``robust="bisquare"``
    Tukey's biweight by IRLS in the form MATLAB's ``fit`` documents (the NIST handbook reference
    of Table A.1): adjusted residuals ``r_adj = r / √(1 − h)`` with leverages ``h`` (diagonal of
    the hat matrix of the Jacobian at the current estimate), robust scale ``s = MAD / 0.6745``
    where MAD is the median of ``|r_adj|`` after dropping the ``p − 1`` smallest (MATLAB's
    ``madsigma``), standardised ``u = r_adj / (K s)`` with ``K = 4.685`` (95 % efficiency at the
    normal distribution), weights ``w = (1 − u²)²`` for ``|u| < 1`` and 0 otherwise.

Confidence intervals (all options) follow the weighted linearisation at the solution:
``cov = s² (J_wᵀ J_w)⁺`` with ``J_w = √W J``, ``s² = Σ w_k r_k² / (N − p)``, and two-sided
Student-t quantiles with ``N − p`` degrees of freedom (``scipy.stats.t``).

Pure numpy/scipy; no file I/O.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy import stats
from scipy.optimize import least_squares

__all__ = [
    "ROBUST_OPTIONS",
    "BISQUARE_TUNING",
    "RobustFitResult",
    "robust_least_squares",
    "bisquare_weights",
    "leverages",
    "mad_sigma",
]

RobustOption = Literal["off", "lar", "bisquare"]
#: Robust options of Table A.1 (plus plain least squares).
ROBUST_OPTIONS: tuple[str, ...] = ("off", "lar", "bisquare")
#: Tukey biweight tuning constant used by MATLAB's ``fit`` (95 % asymptotic efficiency).
BISQUARE_TUNING: float = 4.685


@dataclass(frozen=True)
class RobustFitResult:
    """Outcome of :func:`robust_least_squares`.

    Attributes:
        params: fitted parameter vector (physical units of the caller).
        residuals: model minus data at the solution, unweighted.
        weights: final robust weights (all 1 for ``robust="off"``).
        jacobian: d(residual)/d(params) at the solution, unweighted.
        covariance: ``s² (J_wᵀ J_w)⁺`` [param units²].
        ci_low, ci_high: two-sided confidence bounds at ``confidence``.
        confidence: confidence level of the bounds (e.g. 0.95).
        dof: degrees of freedom ``N − p``.
        rmse: √(mean r²) of the unweighted residuals.
        at_bound: True where a parameter ended on one of its bounds (its interval is then only
            indicative).
        irls_iterations: bisquare reweighting passes or LAR continuation stages (0 for "off").
        converged: the final ``least_squares`` call succeeded and IRLS met its tolerance.
        message: solver message.
    """

    params: np.ndarray
    residuals: np.ndarray
    weights: np.ndarray
    jacobian: np.ndarray
    covariance: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    confidence: float
    dof: int
    rmse: float
    at_bound: np.ndarray
    irls_iterations: int
    converged: bool
    message: str = field(default="")


def leverages(jac: np.ndarray) -> np.ndarray:
    """Diagonal of the hat matrix ``J (JᵀJ)⁺ Jᵀ`` via a thin SVD (rank-revealing)."""
    u, sv, _ = np.linalg.svd(np.asarray(jac, dtype=float), full_matrices=False)
    if sv.size == 0 or sv[0] == 0.0:
        return np.zeros(jac.shape[0])
    rank = int(np.sum(sv > sv[0] * max(jac.shape) * np.finfo(float).eps))
    return np.sum(u[:, :rank] ** 2, axis=1)


def mad_sigma(r: np.ndarray, n_params: int) -> float:
    """Robust scale ``median(|r| without the p−1 smallest) / 0.6745`` (MATLAB ``madsigma``)."""
    rs = np.sort(np.abs(np.asarray(r, dtype=float)))
    return float(np.median(rs[max(0, n_params - 1) :]) / 0.6745)


def bisquare_weights(r: np.ndarray, h: np.ndarray, n_params: int, tuning: float = BISQUARE_TUNING) -> np.ndarray:
    """Tukey biweights of residuals ``r`` with leverages ``h`` (MATLAB ``fit`` convention)."""
    r_adj = np.asarray(r, dtype=float) / np.sqrt(1.0 - np.minimum(h, 0.9999))
    s = mad_sigma(r_adj, n_params)
    if s <= 0.0:  # at least half the residuals are exactly zero: nothing to down-weight
        return np.ones_like(r_adj)
    u = r_adj / (tuning * s)
    return np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)


def _confidence(
    r: np.ndarray, w: np.ndarray, jac: np.ndarray, confidence: float, params: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    n, p = jac.shape
    dof = n - p
    sw = np.sqrt(w)
    jw = jac * sw[:, None]
    s2 = float(np.sum(w * r * r) / dof)
    cov = s2 * np.linalg.pinv(jw.T @ jw, rcond=1e-13, hermitian=True)
    half = stats.t.ppf(0.5 + 0.5 * confidence, dof) * np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return cov, params - half, params + half, dof


def robust_least_squares(
    residual: Callable[[np.ndarray], np.ndarray],
    p0: Sequence[float],
    *,
    lower: Sequence[float] | None = None,
    upper: Sequence[float] | None = None,
    scale: Sequence[float] | None = None,
    robust: RobustOption = "off",
    confidence: float = 0.95,
    max_irls: int = 100,
    irls_rtol: float = 1e-6,
    irls_wtol: float = 1e-3,
    lar_delta: float = 1e-6,
    max_nfev: int | None = None,
    ftol: float = 1e-10,
    xtol: float = 1e-10,
) -> RobustFitResult:
    """Minimise Eq. 3.18 (or its robust variant) for any residual function.

    Args:
        residual: ``residual(p) -> model − data`` (1-D array, length N > len(p)).
        p0: starting parameters (e.g. Table 3.1).
        lower, upper: bounds (``-inf``/``inf`` allowed). ``p0`` is clipped into them.
        scale: typical parameter magnitudes; the solver works in ``p / scale`` (defaults to
            ``|p0|``, or 1 where ``p0`` is 0) so parameters spanning 10⁻⁴ … 10⁵ are equally well conditioned.
        robust: ``"off"`` | ``"lar"`` | ``"bisquare"`` (see module docstring).
        confidence: two-sided confidence level of the returned intervals, in (0, 1).
        max_irls: cap on bisquare reweighting passes.
        irls_rtol: bisquare IRLS stops when ``max |Δp / scale| < irls_rtol`` …
        irls_wtol: … or when the recomputed weights change by less than ``irls_wtol`` (the
            estimate then already solves the reweighted problem to that accuracy).
        lar_delta: final soft-L1 scale ``c`` of LAR relative to the RMS of the plain LS residuals.
        max_nfev, ftol, xtol: passed to ``scipy.optimize.least_squares`` per pass.

    Raises:
        ValueError: naming the argument for an unknown ``robust``, mismatched lengths, too few
            residuals, non-finite residuals at the start, or an empty feasible box.
    """
    if robust not in ROBUST_OPTIONS:
        raise ValueError(f"robust must be one of {ROBUST_OPTIONS}, got {robust!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    prob, p_start, r0 = _Problem.build(residual, p0, lower, upper, scale, ftol, xtol, max_nfev)
    sol = prob.solve(p_start / prob.sc, None)
    theta, weights, iterations, irls_ok = sol.x, np.ones_like(r0), 0, True
    if robust == "lar":
        theta, sol, weights, iterations, irls_ok = _lar(prob, theta, sol, lar_delta)
    elif robust == "bisquare":
        theta, sol, weights, iterations, irls_ok = _bisquare(prob, theta, sol, max_irls, irls_rtol, irls_wtol)
    params = theta * prob.sc
    r = np.asarray(residual(params), dtype=float)
    if not np.all(np.isfinite(r)):
        raise ValueError("residual became non-finite at the fitted parameters")
    jac = prob.jac(theta, r) / prob.sc[None, :]
    cov, ci_lo, ci_hi, dof = _confidence(r, weights, jac, confidence, params)
    lo, hi = prob.lo, prob.hi
    span_tol = 1e-6 * np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    at_bound = (params - lo <= span_tol) | (hi - params <= span_tol)
    return RobustFitResult(
        params=params,
        residuals=r,
        weights=weights,
        jacobian=jac,
        covariance=cov,
        ci_low=ci_lo,
        ci_high=ci_hi,
        confidence=confidence,
        dof=dof,
        rmse=float(np.sqrt(np.mean(r * r))),
        at_bound=at_bound,
        irls_iterations=iterations,
        converged=bool(sol.success and irls_ok),
        message=str(sol.message),
    )


@dataclass(frozen=True)
class _Problem:
    """The bounded problem in the normalised variables ``theta = p / sc``."""

    residual: Callable[[np.ndarray], np.ndarray]
    sc: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    ftol: float
    xtol: float
    max_nfev: int | None

    @classmethod
    def build(
        cls,
        residual: Callable[[np.ndarray], np.ndarray],
        p0: Sequence[float],
        lower: Sequence[float] | None,
        upper: Sequence[float] | None,
        scale: Sequence[float] | None,
        ftol: float,
        xtol: float,
        max_nfev: int | None,
    ) -> tuple[_Problem, np.ndarray, np.ndarray]:
        """Checked problem, the start strictly inside the box, and the residual there."""
        p0 = np.asarray(p0, dtype=float)
        n_p = p0.size
        lo = np.full(n_p, -np.inf) if lower is None else np.asarray(lower, dtype=float)
        hi = np.full(n_p, np.inf) if upper is None else np.asarray(upper, dtype=float)
        if lo.shape != p0.shape or hi.shape != p0.shape:
            raise ValueError(f"lower/upper must have the length of p0 ({n_p})")
        if np.any(lo >= hi):
            k = int(np.argmax(lo >= hi))
            raise ValueError(f"bounds of parameter {k} are empty: lower {lo[k]} >= upper {hi[k]}")
        sc = np.where(np.abs(p0) > 0.0, np.abs(p0), 1.0) if scale is None else np.asarray(scale, dtype=float)
        if sc.shape != p0.shape or np.any(~np.isfinite(sc)) or np.any(sc <= 0.0):
            raise ValueError("scale must be positive finite values, one per parameter")
        # start strictly inside the box (trust-region reflective requires it)
        span = np.where(np.isfinite(hi - lo), hi - lo, np.abs(p0) + sc)
        p_start = np.clip(p0, lo + 1e-9 * span, hi - 1e-9 * span)
        r0 = np.asarray(residual(p_start), dtype=float)
        if r0.ndim != 1 or r0.size <= n_p:
            raise ValueError(f"residual must return a 1-D array longer than the {n_p} parameters, got shape {r0.shape}")
        if not np.all(np.isfinite(r0)):
            raise ValueError("residual is not finite at the starting parameters p0")
        return cls(residual, sc, lo, hi, ftol, xtol, max_nfev), p_start, r0

    @property
    def n_p(self) -> int:
        return self.sc.size

    def r(self, theta: np.ndarray) -> np.ndarray:
        return np.asarray(self.residual(theta * self.sc), dtype=float)

    def solve(self, theta0: np.ndarray, sqrt_w: np.ndarray | None, loss: str = "linear", f_scale: float = 1.0):
        """One ``scipy.optimize.least_squares`` pass (trust-region reflective) of the weighted residual."""

        def fun(theta: np.ndarray) -> np.ndarray:
            r = self.r(theta)
            return r if sqrt_w is None else sqrt_w * r

        return least_squares(
            fun,
            theta0,
            bounds=(self.lo / self.sc, self.hi / self.sc),
            method="trf",
            x_scale=1.0,
            loss=loss,
            f_scale=f_scale,
            ftol=self.ftol,
            xtol=self.xtol,
            gtol=1e-12,
            max_nfev=self.max_nfev,
        )

    def jac(self, theta: np.ndarray, r: np.ndarray) -> np.ndarray:
        return _fd_jacobian(self.r, theta, r, self.lo / self.sc, self.hi / self.sc)


def _lar(prob: _Problem, theta: np.ndarray, sol, lar_delta: float):  # noqa: ANN001, ANN202
    """Least absolute residuals as a soft-L1 continuation from the plain LS solution (module
    docstring); a stage that raises the L1 objective ends it. Returns
    ``(theta, sol, weights, stages, ok)``."""
    r = prob.r(theta)
    rms_ls = max(float(np.sqrt(np.mean(r * r))), np.finfo(float).tiny)
    best_l1 = float(np.sum(np.abs(r)))
    ok = True
    iterations = 0
    c_used = _lar_stages(lar_delta)[0] * rms_ls
    for iterations, rel in enumerate(_lar_stages(lar_delta), start=1):  # noqa: B007 - the count is returned
        c = rel * rms_ls
        trial = prob.solve(theta, None, loss="soft_l1", f_scale=c)
        r_trial = prob.r(trial.x)
        l1 = float(np.sum(np.abs(r_trial))) if np.all(np.isfinite(r_trial)) else np.inf
        if l1 > best_l1:  # a stage must not increase the L1 objective: keep the best
            break
        best_l1, theta, sol, c_used = l1, trial.x, trial, c
        ok = bool(trial.success)
    r = prob.r(theta)
    weights = 1.0 / np.sqrt(1.0 + (r / c_used) ** 2)
    return theta, sol, weights / weights.max(), iterations, ok


def _bisquare(
    prob: _Problem,
    theta: np.ndarray,
    sol,
    max_irls: int,
    irls_rtol: float,  # noqa: ANN001, ANN202
    irls_wtol: float,
):
    """Tukey bisquare by iteratively reweighted least squares (MATLAB ``fit``'s rule, module
    docstring). Returns ``(theta, sol, weights, passes, converged)``."""
    r = prob.r(theta)
    w_prev: np.ndarray | None = None
    weights = np.ones_like(r)
    iterations = 0
    for iterations in range(1, max_irls + 1):  # noqa: B007 - the count is returned
        # leverages from the unweighted Jacobian at the current estimate
        weights = bisquare_weights(r, leverages(prob.jac(theta, r)), prob.n_p)
        if w_prev is not None and float(np.max(np.abs(weights - w_prev))) < irls_wtol:
            return theta, sol, weights, iterations, True  # the estimate already solves this weighted problem
        w_prev = weights
        sol = prob.solve(theta, np.sqrt(weights))
        step = float(np.max(np.abs(sol.x - theta)))
        theta = sol.x
        r = prob.r(theta)
        if step < irls_rtol:
            return theta, sol, weights, iterations, True
    return theta, sol, weights, iterations, False


def _lar_stages(final_rel: float) -> list[float]:
    """Soft-L1 scales 1e-1, 1e-2, ... down to ``final_rel`` (relative to the LS residual RMS)."""
    if not 0.0 < final_rel < 1.0:
        raise ValueError(f"lar_delta must lie in (0, 1), got {final_rel}")
    stages = [10.0**-k for k in range(1, 1 + int(np.ceil(-np.log10(final_rel) - 1e-9)))]
    stages[-1] = final_rel
    return stages


def _fd_jacobian(
    fun: Callable[[np.ndarray], np.ndarray],
    theta: np.ndarray,
    f0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> np.ndarray:
    """Finite-difference Jacobian in the normalised variables ``theta`` (|theta| ~ 1).

    Central differences, one-sided next to a bound so that the model is never evaluated
    outside the box.
    """
    h = 1e-6 * np.maximum(1.0, np.abs(theta))
    jac = np.empty((f0.size, theta.size))
    for j in range(theta.size):
        e = np.zeros_like(theta)
        e[j] = h[j]
        up_ok = theta[j] + h[j] <= hi[j]
        dn_ok = theta[j] - h[j] >= lo[j]
        if up_ok and dn_ok:
            jac[:, j] = (fun(theta + e) - fun(theta - e)) / (2.0 * h[j])
        elif up_ok:
            jac[:, j] = (fun(theta + e) - f0) / h[j]
        else:
            jac[:, j] = (f0 - fun(theta - e)) / h[j]
    return jac
