"""Preview sampler: what the controller sees ahead of the plant (Section 6.6)."""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.road.preview import (
    PreviewSampler,
    preview_heights,
    preview_heights_at_distance,
    preview_offsets,
    preview_rates,
    preview_times,
)
from mr_cosim.components.road.profiles import ISO8608Profile, RoundBump, StepBump, iso8608_road


def test_default_preview_is_the_next_n_samples() -> None:
    bump = StepBump(0.02, 0.4, 0.02)
    dt = 1e-3
    sampler = PreviewSampler(bump, n_points=10, spacing_s=dt)
    t = 0.395
    expected = np.array([bump.height(t + k * dt) for k in range(1, 11)])
    np.testing.assert_array_equal(sampler(t), expected)
    assert sampler.horizon_s == pytest.approx(10 * dt)
    # first_index=0 starts at the current sample (the NMPC's ZOH inputs w_k .. w_{k+N-1})
    now = PreviewSampler(bump, 10, dt, first_index=0)
    np.testing.assert_array_equal(now(t)[0], bump.height(t))
    np.testing.assert_allclose(now(t)[1:], sampler(t)[:-1], atol=1e-15)


def test_preview_reported_k_steps_earlier_is_what_the_plant_gets_now() -> None:
    """Over a simulated run, the k-th preview value at step j is the road input at step j+k."""
    road = RoundBump.for_speed(13.4112)
    dt, n = 1e-3, 20
    sampler = PreviewSampler(road, n, dt)
    steps = np.arange(380, 500)
    plant_input = road.height(steps * dt)
    for j_index, j in enumerate(steps[:-n]):
        seen = sampler(j * dt)
        np.testing.assert_allclose(seen, plant_input[j_index + 1 : j_index + 1 + n], atol=1e-12)


def test_dual_rate_preview_sees_the_bump_earlier_per_step() -> None:
    # Section 8.4.2: every 0.01 s preview step sees the bump 0.01 s earlier
    bump = StepBump(0.02, 0.4, 0.02)
    sampler = PreviewSampler(bump, 5, 0.01)
    t_half = 0.41  # front wheel at half height
    for k in range(1, 6):
        assert sampler(t_half - 0.01 * k)[k - 1] == pytest.approx(0.01, rel=1e-9)


def test_vectorised_over_time_and_rates() -> None:
    road = iso8608_road("C", 20.0, seed=1)
    t = np.array([0.0, 0.5, 1.0])
    h = preview_heights(road, t, 7, 0.002)
    assert h.shape == (3, 7)
    np.testing.assert_allclose(h, road.height(preview_times(t, 7, 0.002)), atol=0)
    np.testing.assert_allclose(
        preview_rates(road, t, 7, 0.002), road.rate(t[:, None] + 0.002 * np.arange(1, 8)), atol=1e-15
    )


def test_distance_preview() -> None:
    p = ISO8608Profile("B", seed=4)
    h = preview_heights_at_distance(p, 12.0, 5, 0.25)
    np.testing.assert_allclose(h, p.height_at_distance(12.0 + 0.25 * np.arange(1, 6)), atol=1e-15)
    np.testing.assert_allclose(preview_offsets(3, 0.5, first_index=0), [0.0, 0.5, 1.0])


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"n_points": 0}, "n_points"),
        ({"n_points": 2.5}, "n_points"),
        ({"spacing_s": 0.0}, "spacing_s"),
        ({"spacing_s": float("nan")}, "spacing_s"),
        ({"first_index": -1}, "first_index"),
    ],
)
def test_invalid_sampler_parameters(kwargs: dict, field: str) -> None:
    args = {"road": StepBump(), "n_points": 5, "spacing_s": 1e-3} | kwargs
    with pytest.raises(ValueError, match=field):
        PreviewSampler(**args)


def test_sampler_needs_a_road() -> None:
    with pytest.raises(TypeError, match="height"):
        PreviewSampler(object(), 5, 1e-3)
    with pytest.raises(ValueError, match="finite"):
        preview_heights(StepBump(), float("inf"), 3, 1e-3)
