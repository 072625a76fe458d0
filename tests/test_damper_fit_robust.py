"""Fourier smoothing (Section 3.4.1) and the robust NLS engine (Eq. 3.18, Table A.1)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats
from scipy.optimize import linprog

from mr_cosim.components.identification.fourier_smoothing import fit_first_order_fourier
from mr_cosim.components.identification.robust_least_squares import (
    bisquare_weights,
    leverages,
    robust_least_squares,
)

# ---------------------------------------------------------------- Fourier smoothing


@pytest.mark.parametrize("known_frequency", [True, False])
def test_fourier_fit_recovers_sinusoid_and_its_derivatives(known_frequency: bool) -> None:
    t = np.arange(0.0, 2.0, 1e-3) + 0.37  # does not start at t = 0: phase must be handled
    f_Hz, amp, phase, mean = 1.3, 0.01, 0.7, 0.002
    w = 2 * np.pi * f_Hz
    x = mean + amp * np.sin(w * t + phase)
    fit = fit_first_order_fourier(t, x, f_Hz if known_frequency else None)
    assert fit.frequency_Hz == pytest.approx(f_Hz, rel=1e-9)
    assert fit.amplitude_m == pytest.approx(amp, rel=1e-9)
    assert fit.a0_m == pytest.approx(mean, abs=1e-12)
    np.testing.assert_allclose(fit.displacement(t), x, atol=1e-11)
    np.testing.assert_allclose(fit.velocity(t), amp * w * np.cos(w * t + phase), atol=1e-9)
    np.testing.assert_allclose(fit.acceleration(t), -amp * w * w * np.sin(w * t + phase), atol=1e-8)


def test_fourier_smoothing_beats_finite_differences_on_noisy_displacement() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 1.0, 1e-3)
    w = 2 * np.pi
    x = 0.01 * np.sin(w * t) + rng.normal(0.0, 2e-5, t.size)  # 0.2 % of amplitude
    v_true = 0.01 * w * np.cos(w * t)
    fit = fit_first_order_fourier(t, x)
    err_fourier = np.max(np.abs(fit.velocity(t) - v_true))
    err_fd = np.max(np.abs(np.gradient(x, t) - v_true))
    # one cycle of 1000 samples: the fitted amplitude error is ~σ√(2/N) ≈ 1e-6 m, i.e. ~1e-4 of v
    assert err_fourier < 2e-3 * 0.01 * w
    assert err_fd > 10 * err_fourier


def test_fourier_rejects_non_monotone_time() -> None:
    t = np.linspace(0.0, 1.0, 50)
    t[10] = t[9]
    with pytest.raises(ValueError, match="t_s must be strictly increasing"):
        fit_first_order_fourier(t, np.sin(2 * np.pi * t), 1.0)


def test_fourier_rejects_nan_displacement() -> None:
    t = np.linspace(0.0, 1.0, 50)
    x = np.sin(2 * np.pi * t)
    x[3] = np.nan
    with pytest.raises(ValueError, match="x_m contains NaN"):
        fit_first_order_fourier(t, x, 1.0)


# ---------------------------------------------------------------- robust least squares


OUTLIERS = [5, 20, 40]


def _line_with_outliers(seed: int = 1, outliers: tuple[float, ...] = (3.0, -4.0, 5.0)):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, 60)
    y = 2.0 + 3.0 * x + rng.normal(0.0, 0.1, x.size)
    y[OUTLIERS] += outliers
    return x, y


def test_lar_matches_exact_l1_linear_programme() -> None:
    """IRLS-LAR vs the exact L1 solution of the same line fit as a linear programme."""
    x, y = _line_with_outliers()
    n = x.size
    a_eq = np.hstack([np.ones((n, 1)), x[:, None], np.eye(n), -np.eye(n)])
    cost = np.r_[0.0, 0.0, np.ones(2 * n)]
    lp = linprog(cost, A_eq=a_eq, b_eq=y, bounds=[(None, None)] * 2 + [(0, None)] * (2 * n))
    assert lp.success
    fit = robust_least_squares(lambda p: p[0] + p[1] * x - y, [1.0, 1.0], robust="lar")
    assert fit.converged
    # the L1 objective is matched to well within N·δ/2 (δ = 1e-6·RMS), parameters to 1e-4
    assert np.sum(np.abs(fit.residuals)) == pytest.approx(lp.fun, rel=1e-6)
    np.testing.assert_allclose(fit.params, lp.x[:2], rtol=1e-4)
    ls = robust_least_squares(lambda p: p[0] + p[1] * x - y, [1.0, 1.0], robust="off")
    assert np.sum(np.abs(ls.residuals)) > lp.fun * 1.05


def test_plain_ls_matches_closed_form_ols_and_its_interval() -> None:
    x, y = _line_with_outliers(seed=4)
    fit = robust_least_squares(lambda p: p[0] + p[1] * x - y, [0.0, 0.0], robust="off")
    a = np.column_stack([np.ones_like(x), x])
    beta, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ beta
    s2 = r @ r / (x.size - 2)
    half = stats.t.ppf(0.975, x.size - 2) * np.sqrt(np.diag(s2 * np.linalg.inv(a.T @ a)))
    np.testing.assert_allclose(fit.params, beta, rtol=1e-8)
    np.testing.assert_allclose(fit.ci_high - fit.params, half, rtol=1e-5)
    np.testing.assert_allclose(fit.params - fit.ci_low, half, rtol=1e-5)
    assert fit.dof == x.size - 2
    assert fit.rmse == pytest.approx(np.sqrt(np.mean(r * r)), rel=1e-10)


def test_bisquare_rejects_gross_outliers_and_beats_ls() -> None:
    x, y = _line_with_outliers(outliers=(3.0, 4.0, 5.0))
    res = lambda p: p[0] + p[1] * x - y  # noqa: E731
    bis = robust_least_squares(res, [1.0, 1.0], robust="bisquare")
    ls = robust_least_squares(res, [1.0, 1.0], robust="off")
    assert bis.converged
    # the three outliers (30-50 σ) are beyond K·s = 4.685·0.1 and get zero weight
    assert np.all(bis.weights[OUTLIERS] == 0.0)
    assert np.median(bis.weights) > 0.9
    # reference: ordinary least squares on the data with the outliers removed
    keep = np.setdiff1d(np.arange(x.size), OUTLIERS)
    clean = np.polynomial.polynomial.polyfit(x[keep], y[keep], 1)
    # near-zero weights on good points near the cut leave bisquare close to, not at, `clean`
    assert np.linalg.norm(bis.params - clean) < 0.1 * np.linalg.norm(ls.params - clean)
    true = np.array([2.0, 3.0])
    # the 95 % interval of the bisquare fit covers the truth
    assert np.all((bis.ci_low < true) & (true < bis.ci_high))


def test_bisquare_weights_follow_tukey_formula() -> None:
    r = np.array([0.0, 1.0, -1.0, 2.0, 100.0, 0.5, -0.5])
    w = bisquare_weights(r, np.zeros_like(r), n_params=1)
    s = np.median(np.abs(r)) / 0.6745
    u = r / (4.685 * s)
    np.testing.assert_allclose(w, np.where(np.abs(u) < 1, (1 - u**2) ** 2, 0.0))
    assert w[4] == 0.0 and w[0] == 1.0


def test_leverages_sum_to_rank_and_match_hat_matrix() -> None:
    rng = np.random.default_rng(0)
    j = rng.normal(size=(30, 4))
    h = leverages(j)
    hat = j @ np.linalg.solve(j.T @ j, j.T)
    np.testing.assert_allclose(h, np.diag(hat), atol=1e-12)
    assert h.sum() == pytest.approx(4.0)


def test_confidence_interval_coverage_of_nonlinear_model() -> None:
    """95 % intervals of an exponential-decay fit cover the truth in ~95 % of repeats."""
    rng = np.random.default_rng(11)
    t = np.linspace(0.0, 3.0, 40)
    true = np.array([2.0, 1.3])
    hits = 0
    n_rep = 200
    for _ in range(n_rep):
        y = true[0] * np.exp(-true[1] * t) + rng.normal(0.0, 0.05, t.size)
        fit = robust_least_squares(lambda p: p[0] * np.exp(-p[1] * t) - y, [1.0, 1.0])
        hits += bool(fit.ci_low[1] < true[1] < fit.ci_high[1])
    # binomial(200, 0.95): mean 190, sd 3.1 -> accept 180..199 (about ±3 sd)
    assert 180 <= hits <= 199


def test_bounds_are_respected_and_flagged() -> None:
    x, y = _line_with_outliers()
    fit = robust_least_squares(lambda p: p[0] + p[1] * x - y, [1.0, 1.0], lower=[-10.0, -10.0], upper=[10.0, 2.5])
    assert fit.params[1] == pytest.approx(2.5, abs=1e-6)
    assert fit.at_bound.tolist() == [False, True]


def test_bad_arguments_are_named() -> None:
    x = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match="robust must be one of"):
        robust_least_squares(lambda p: p[0] - x, [0.0], robust="cauchy")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="residual is not finite at the starting parameters"):
        robust_least_squares(lambda p: np.full(10, np.nan), [0.0])
    with pytest.raises(ValueError, match="bounds of parameter 0 are empty"):
        robust_least_squares(lambda p: p[0] - x, [0.0], lower=[1.0], upper=[0.0])
