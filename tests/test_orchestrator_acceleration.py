"""Interface fixed-point updates (Aitken, IQN-ILS) on linear maps with known fixed points."""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.orchestrator.algorithms.acceleration import IQNILS, Aitken, Relaxation


def _iterate(accel, H, x0, scale, n_max=50, tol=1e-10):
    accel.start_step(scale)
    x = x0.copy()
    for k in range(1, n_max + 1):
        hx = H(x)
        r = hx - x
        if np.max(np.abs(r)) < tol:
            return hx, k
        x = accel.update(x, hx, r)
    return x, n_max


@pytest.fixture
def linear_map():
    rng = np.random.default_rng(3)
    m = 5
    q, _ = np.linalg.qr(rng.normal(size=(m, m)))
    jac = q @ np.diag([1.8, -1.5, 0.9, 0.3, -0.2]) @ q.T  # spectral radius 1.8: plain iteration diverges
    b = rng.normal(size=m)
    x_star = np.linalg.solve(np.eye(m) - jac, b)
    return (lambda x: jac @ x + b), x_star, m


def test_iqn_ils_solves_a_divergent_linear_fixed_point_in_m_plus_2_evaluations(linear_map):
    H, x_star, m = linear_map
    x, k = _iterate(IQNILS(0.1, reuse_steps=0, size=m), H, np.zeros(m), np.ones(m))
    assert np.allclose(x, x_star, atol=1e-8)
    assert k <= m + 2  # secant information spans the space after m updates (+ first + check)


def test_plain_relaxation_diverges_where_iqn_converges(linear_map):
    H, x_star, m = linear_map
    x, k = _iterate(Relaxation(1.0), H, np.zeros(m), np.ones(m), n_max=30)
    assert np.linalg.norm(x - x_star) > 1e3


def test_iqn_reuse_makes_the_next_step_converge_faster(linear_map):
    H, x_star, m = linear_map
    acc = IQNILS(0.1, reuse_steps=2, size=m)
    _, k1 = _iterate(acc, H, np.zeros(m), np.ones(m))
    acc.end_step()
    _, k2 = _iterate(acc, lambda x: H(x) + 0.01, np.zeros(m), np.ones(m))  # slightly changed map
    assert k2 < k1


def test_aitken_converges_on_a_scalar_divergent_map():
    H = lambda x: -1.7 * x + 2.7  # fixed point 1, |slope| > 1  # noqa: E731
    x, k = _iterate(Aitken(0.5), H, np.array([0.0]), np.array([1.0]))
    assert x[0] == pytest.approx(1.0, abs=1e-9) and k <= 5
