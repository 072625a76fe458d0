"""ISO 8608 random road: class levels, PSD, variance, reproducibility, derivatives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from mr_cosim.components.road.profiles import (
    ISO8608_CLASSES,
    ISO8608Profile,
    ProfileAtSpeed,
    iso8608_gd_n0,
    iso8608_psd,
    iso8608_road,
)


def test_class_levels_are_geometric_means() -> None:
    assert iso8608_gd_n0("C") == pytest.approx(256e-6, rel=1e-15)
    assert iso8608_gd_n0("a") == pytest.approx(16e-6, rel=1e-15)
    assert iso8608_gd_n0("H") == pytest.approx(262144e-6, rel=1e-15)
    levels = np.array([iso8608_gd_n0(c) for c in ISO8608_CLASSES])
    # successive classes differ by x4, and each mean is the geometric mean of its class
    # limits (lower = upper of the class below = mean/2, upper = 2 mean)
    np.testing.assert_allclose(levels[1:] / levels[:-1], 4.0, rtol=1e-15)
    lower, upper = levels / 2.0, levels * 2.0
    np.testing.assert_allclose(np.sqrt(lower * upper), levels, rtol=1e-15)
    np.testing.assert_allclose(upper[:-1], lower[1:], rtol=1e-15)
    # PSD formula: slope -2 on log-log, value G_d(n0) at n0 = 0.1
    assert iso8608_psd(0.1, "C") == pytest.approx(256e-6)
    assert iso8608_psd(1.0, "C") == pytest.approx(256e-6 / 100)
    with pytest.raises(ValueError, match="road_class"):
        iso8608_gd_n0("I")
    with pytest.raises(ValueError, match="n_cpm"):
        iso8608_psd(0.0)


def test_profile_psd_within_10_percent_of_class_formula() -> None:
    """Welch PSD averaged over 20 seeds, in 1/3-octave bands over 0.05 ... 5 cycles/m."""
    ds = 0.05  # m; Nyquist 10 cycles/m = n_max, so nothing aliases into the tested band
    s = np.arange(0.0, 2000.0, ds)
    seg = int(100.0 / ds)  # 100 m segments -> 0.01 cycles/m resolution
    psds = []
    for seed in range(20):
        z = ISO8608Profile("C", seed=seed).height_at_distance(s)
        f, pz = signal.welch(z, fs=1.0 / ds, nperseg=seg)
        psds.append(pz)
    p_mean = np.mean(psds, axis=0)
    edges = 0.05 * 2.0 ** (np.arange(0, 21) / 3.0)  # 0.05 ... 5.08 cycles/m
    edges[-1] = 5.0 + 1e-9
    ratios = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (f >= lo) & (f < hi)
        assert m.any()
        ratios.append(p_mean[m].mean() / iso8608_psd(f[m], "C").mean())
    ratios = np.array(ratios)
    assert np.all(np.abs(ratios - 1.0) < 0.10), ratios


def test_variance_equals_psd_integral() -> None:
    p = ISO8608Profile("D", seed=7)
    # analytic integral of G_d(n0) (n/n0)^-2 over 0.01 ... 10 cycles/m
    expected = iso8608_gd_n0("D") * 0.1**2 * (1 / 0.01 - 1 / 10.0)
    assert p.variance_m2 == pytest.approx(expected, rel=1e-12)
    # the sample variance of a long profile (ensemble over seeds) approaches it
    s = np.arange(0.0, 5000.0, 0.05)
    var = np.mean([np.var(ISO8608Profile("D", seed=k).height_at_distance(s)) for k in range(6)])
    assert var == pytest.approx(expected, rel=0.10)


def test_reproducible_with_seed_and_different_with_another() -> None:
    s = np.linspace(0.0, 3000.0, 60001)
    a = ISO8608Profile("C", seed=42).height_at_distance(s)
    b = ISO8608Profile("C", seed=42).height_at_distance(s)
    c = ISO8608Profile("C", seed=43).height_at_distance(s)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0.01
    # independent realisations: the slopes (a flat spectrum, many degrees of freedom) are
    # uncorrelated to within a few 1/sqrt(N) (N ~ 3000 m x 10 cycles/m)
    ga = ISO8608Profile("C", seed=42).slope_at_distance(s)
    gc = ISO8608Profile("C", seed=43).slope_at_distance(s)
    assert abs(np.corrcoef(ga, gc)[0, 1]) < 0.05
    # class scales the same realisation by sqrt of the level ratio (x2 per class)
    d = ISO8608Profile("D", seed=42).height_at_distance(s)
    np.testing.assert_allclose(d, 2.0 * a, rtol=1e-12, atol=1e-15)


def test_uniform_grid_fast_path_equals_direct_sum() -> None:
    p = ISO8608Profile("E", seed=5)
    s = np.arange(1000.0, 1020.0, 0.01)  # uniform: fast path
    direct = p.height_at_distance(s[:, None])[:, 0]  # 2-D input: direct cosine sum
    np.testing.assert_allclose(p.height_at_distance(s), direct, rtol=0, atol=1e-13)
    np.testing.assert_allclose(p.slope_at_distance(s), p.slope_at_distance(s[:, None])[:, 0], rtol=0, atol=1e-11)
    # non-uniform arrays take the direct path and agree pointwise
    s_irregular = np.sort(np.random.default_rng(0).uniform(0.0, 50.0, 100))
    pointwise = np.array([p.height_at_distance(x) for x in s_irregular])
    np.testing.assert_allclose(p.height_at_distance(s_irregular), pointwise, atol=1e-14)


def test_slope_is_derivative_and_time_rate_scales_with_speed() -> None:
    p = ISO8608Profile("C", seed=3)
    s = np.linspace(10.0, 20.0, 201)
    h = 1e-6
    fd = (p.height_at_distance(s + h) - p.height_at_distance(s - h)) / (2 * h)
    np.testing.assert_allclose(p.slope_at_distance(s), fd, rtol=1e-5, atol=1e-7)
    road = iso8608_road("C", speed_mps=12.5, seed=3, start_distance_m=10.0)
    t = np.linspace(0.0, 0.8, 81)
    np.testing.assert_allclose(road.height(t), p.height_at_distance(10.0 + 12.5 * t), atol=1e-15)
    np.testing.assert_allclose(road.rate(t), 12.5 * p.slope_at_distance(10.0 + 12.5 * t), atol=1e-13)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"road_class": "Z"}, "road_class"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"n_min_cpm": 0.0}, "n_min_cpm"),
        ({"n_min_cpm": 5.0, "n_max_cpm": 1.0}, "n_max_cpm"),
        ({"delta_n_cpm": 100.0}, "delta_n_cpm"),
        ({"waviness": float("nan")}, "waviness"),
    ],
)
def test_invalid_profile_parameters_raise(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        ISO8608Profile(**kwargs)


def test_profile_at_speed_validation() -> None:
    with pytest.raises(ValueError, match="speed_mps"):
        ProfileAtSpeed(ISO8608Profile(), 0.0)
    with pytest.raises(TypeError, match="height_at_distance"):
        ProfileAtSpeed(object(), 10.0)


@settings(max_examples=40, deadline=None)
@given(
    road_class=st.sampled_from(ISO8608_CLASSES),
    seed=st.integers(0, 2**32),
    s=st.lists(st.floats(-1e5, 1e5), min_size=1, max_size=30),
)
def test_profile_finite_and_bounded(road_class: str, seed: int, s: list) -> None:
    p = ISO8608Profile(road_class, seed=seed, delta_n_cpm=0.05)
    z = p.height_at_distance(np.array(s))
    assert np.all(np.isfinite(z)) and np.all(np.isfinite(p.slope_at_distance(np.array(s))))
    # |sum a_k cos(.)| <= sum a_k, and the bound is a few standard deviations, not more
    assert np.all(np.abs(z) <= p.height_bound_m * (1 + 1e-12))
    assert p.height_bound_m < 50 * np.sqrt(p.variance_m2)
