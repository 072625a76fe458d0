"""Thesis bumps (Eq. 8.1), speed-dependent rise time, round bump, rear-axle delay, road specs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate

from mr_cosim.components.road.profiles import (
    CORNER_ORDER,
    ROUND_BUMP_FALL_DELAY_S,
    SPEED_30MPH_MPS,
    SPEED_90KPH_MPS,
    FlatRoad,
    FullCarRoad,
    ISO8608Profile,
    ProfileAtSpeed,
    Road,
    RoundBump,
    StepBump,
    rear_axle_delay_s,
    rise_time_for_speed,
    road_from_dict,
)

A = 0.02
TB = 0.4


def eq81(t: float, A: float, tb: float, te: float) -> float:
    """Independent scalar transcription of Eq. 8.1 (intended case conditions)."""
    if t < tb:
        return 0.0
    if t < tb + te:
        return A / 2.0 * (1.0 - math.cos(math.pi * (t - tb) / te))
    return A


@pytest.mark.parametrize("te", [0.02, 0.037])
def test_step_bump_matches_eq_8_1_at_chosen_points(te: float) -> None:
    bump = StepBump(A, TB, te)
    # before, start, quarter, mid-rise, three quarters, end, after
    assert bump.height(0.0) == 0.0
    assert bump.height(TB - 1e-9) == 0.0
    assert bump.height(TB) == 0.0
    assert bump.height(TB + te / 4) == pytest.approx(A / 2 * (1 - math.cos(math.pi / 4)), rel=1e-12)
    assert bump.height(TB + te / 2) == pytest.approx(A / 2, rel=1e-12)
    assert bump.height(TB + 3 * te / 4) == pytest.approx(A / 2 * (1 + math.cos(math.pi / 4)), rel=1e-12)
    assert bump.height(TB + te) == pytest.approx(A, rel=1e-15)
    assert bump.height(5.0) == A
    # a whole millisecond-sampled record against the scalar transcription
    t = np.arange(0.0, 1.0, 1e-3)
    ref = np.array([eq81(x, A, TB, te) for x in t])
    np.testing.assert_allclose(bump.height(t), ref, rtol=0, atol=1e-15)


def test_rise_time_rule_reproduces_thesis_values() -> None:
    # 0.02 s at 90 km/h and 0.037 s (at 1 ms sampling) at 30 mph (Section 8.2)
    assert rise_time_for_speed(SPEED_90KPH_MPS) == pytest.approx(0.02, rel=1e-12)
    assert round(rise_time_for_speed(SPEED_30MPH_MPS), 3) == 0.037
    assert StepBump.for_speed(SPEED_90KPH_MPS).rise_time_s == pytest.approx(0.02, rel=1e-12)
    # halving the speed doubles the rise time (fixed rise length)
    assert rise_time_for_speed(12.5) == pytest.approx(2 * rise_time_for_speed(25.0), rel=1e-12)
    with pytest.raises(ValueError, match="speed_mps"):
        rise_time_for_speed(0.0)
    with pytest.raises(ValueError, match="speed_mps"):
        StepBump.for_speed(-3.0)


def test_step_bump_rate_is_the_derivative_and_integrates_to_height() -> None:
    bump = StepBump(A, TB, 0.02)
    t = np.linspace(TB + 1e-4, TB + 0.02 - 1e-4, 51)
    h = 1e-7
    fd = (bump.height(t + h) - bump.height(t - h)) / (2 * h)
    np.testing.assert_allclose(bump.rate(t), fd, rtol=1e-6, atol=1e-9)
    assert bump.rate(TB - 0.1) == 0.0 and bump.rate(TB + 0.5) == 0.0
    # peak rate A pi / (2 t_e) at mid-rise
    assert bump.rate(TB + 0.01) == pytest.approx(A * math.pi / (2 * 0.02), rel=1e-12)
    area, _ = integrate.quad(lambda x: float(bump.rate(x)), 0.0, 1.0, points=[TB, TB + 0.02])
    assert area == pytest.approx(A, rel=1e-9)


def test_step_bump_is_continuous_at_both_ends() -> None:
    bump = StepBump(A, TB, 0.037)
    eps = 1e-9
    assert abs(bump.height(TB + eps)) < 1e-12
    assert abs(bump.height(TB + 0.037 - eps) - A) < 1e-12


def test_round_bump_thesis_profile_30mph() -> None:
    bump = RoundBump.for_speed(SPEED_30MPH_MPS)
    assert bump.fall_delay_s == pytest.approx(ROUND_BUMP_FALL_DELAY_S, rel=1e-12)
    te = bump.rise_time_s
    assert bump.height(TB - 0.01) == 0.0
    assert bump.height(TB + te / 2) == pytest.approx(A / 2, rel=1e-12)
    # second profile starts at 0.438 s; the first has reached A by then
    assert bump.height(0.438) == pytest.approx(A, rel=1e-12)
    assert bump.height(0.438 + te / 2) == pytest.approx(A / 2, rel=1e-12)
    assert bump.height(bump.end_s + 1e-6) == pytest.approx(0.0, abs=1e-15)
    assert bump.height(3.0) == pytest.approx(0.0, abs=1e-15)
    # mirror symmetry about its middle
    mid = TB + (bump.fall_delay_s + te) / 2
    tau = np.linspace(0.0, 0.05, 41)
    np.testing.assert_allclose(bump.height(mid + tau), bump.height(mid - tau), atol=1e-15)
    # area = A * delay (difference of two equal steps shifted by the delay)
    area, _ = integrate.quad(
        lambda x: float(bump.height(x)), 0.0, 1.0, points=[TB, TB + te, 0.438, 0.438 + te], limit=200
    )
    assert area == pytest.approx(A * bump.fall_delay_s, rel=1e-9)
    # rate integrates to zero and matches finite differences
    t = np.linspace(TB + 1e-4, bump.end_s - 1e-4, 37)
    fd = (bump.height(t + 1e-7) - bump.height(t - 1e-7)) / 2e-7
    np.testing.assert_allclose(bump.rate(t), fd, rtol=1e-5, atol=1e-8)


def test_round_bump_rejects_delay_shorter_than_rise() -> None:
    with pytest.raises(ValueError, match="fall_delay_s"):
        RoundBump(A, TB, rise_time_s=0.05, fall_delay_s=0.03)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"rise_time_s": 0.0}, "rise_time_s"),
        ({"rise_time_s": -0.01}, "rise_time_s"),
        ({"height_m": float("nan")}, "height_m"),
        ({"start_s": float("inf")}, "start_s"),
    ],
)
def test_invalid_bump_parameters_raise_naming_the_field(kwargs: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        StepBump(**kwargs)


def test_non_finite_time_raises() -> None:
    with pytest.raises(ValueError, match="finite"):
        StepBump().height(np.array([0.1, np.nan]))
    with pytest.raises(TypeError, match="height_m"):
        StepBump(height_m="0.02")  # type: ignore[arg-type]


def test_vectorised_shapes_and_scalar_output() -> None:
    bump = StepBump()
    assert np.ndim(bump.height(0.41)) == 0
    t = np.linspace(0, 1, 12).reshape(3, 4)
    assert bump.height(t).shape == (3, 4)
    assert bump.rate(t).shape == (3, 4)
    assert isinstance(bump, Road) and isinstance(FlatRoad(), Road)


def test_rear_axle_delay_full_car() -> None:
    wheelbase, speed = 2.7, 25.0
    assert rear_axle_delay_s(wheelbase, speed) == pytest.approx(0.108, rel=1e-12)
    bump = StepBump.for_speed(speed)
    car = FullCarRoad(bump, wheelbase, speed)
    t = np.arange(0.0, 1.0, 1e-3)
    z = car.corner_heights(t)
    assert z.shape == (t.size, 4) and CORNER_ORDER == ("FL", "FR", "RL", "RR")
    np.testing.assert_array_equal(z[:, 0], bump.height(t))
    np.testing.assert_array_equal(z[:, 0], z[:, 1])  # same profile left and right
    np.testing.assert_allclose(z[:, 2], bump.height(t - 0.108), atol=0)
    # the rear reaches half height exactly one delay after the front
    assert car.corner_heights(TB + 0.01)[0] == pytest.approx(A / 2)
    assert car.corner_heights(TB + 0.01 + 0.108)[2] == pytest.approx(A / 2)
    assert car.corner_heights(TB + 0.01 + 0.108)[3] == pytest.approx(A / 2)
    # rates follow the same delay
    np.testing.assert_allclose(car.corner_rates(t)[:, 3], bump.rate(t - 0.108), atol=0)


def test_full_car_separate_tracks_and_iso_rear_is_same_road_point() -> None:
    left = ProfileAtSpeed(ISO8608Profile("C", seed=1), 20.0)
    right = ProfileAtSpeed(ISO8608Profile("C", seed=2), 20.0)
    car = FullCarRoad(left, 2.7, 20.0, right=right)
    t = np.linspace(1.0, 2.0, 101)
    z = car.corner_heights(t)
    # rear-left at time t is on the road point the front-left passed wheelbase metres earlier
    np.testing.assert_allclose(z[:, 2], left.height_at_distance(20.0 * t - 2.7), atol=1e-13)
    np.testing.assert_allclose(z[:, 3], right.height_at_distance(20.0 * t - 2.7), atol=1e-13)
    assert not np.allclose(z[:, 0], z[:, 1])
    with pytest.raises(ValueError, match="wheelbase_m"):
        FullCarRoad(StepBump(), 0.0, 20.0)
    with pytest.raises(TypeError, match="left"):
        FullCarRoad(object(), 2.7, 20.0)


def test_road_from_dict_builds_each_kind_and_rejects_bad_specs() -> None:
    assert isinstance(road_from_dict({"type": "flat"}), FlatRoad)
    b = road_from_dict({"type": "step_bump", "speed_mps": 25.0})
    assert isinstance(b, StepBump) and b.rise_time_s == pytest.approx(0.02)
    b = road_from_dict({"type": "step_bump", "height_m": 0.05, "rise_time_s": 0.03})
    assert b == StepBump(0.05, 0.4, 0.03)
    r = road_from_dict({"type": "round_bump", "speed_mps": SPEED_30MPH_MPS})
    assert isinstance(r, RoundBump) and r.fall_delay_s == pytest.approx(0.038)
    iso = road_from_dict({"type": "iso8608", "road_class": "d", "seed": 3, "speed_mps": 10.0})
    assert isinstance(iso, ProfileAtSpeed) and iso.profile.road_class == "D"
    with pytest.raises(ValueError, match="type"):
        road_from_dict({"type": "pothole"})
    with pytest.raises(ValueError, match="heigth_m"):
        road_from_dict({"type": "step_bump", "heigth_m": 0.02})
    with pytest.raises(ValueError, match="not both"):
        road_from_dict({"type": "step_bump", "speed_mps": 25.0, "rise_time_s": 0.02})
    with pytest.raises(ValueError, match="speed_mps"):
        road_from_dict({"type": "iso8608", "road_class": "C"})


@settings(max_examples=60, deadline=None)
@given(
    height=st.floats(-1.0, 1.0),
    start=st.floats(-100.0, 100.0),
    rise=st.floats(1e-6, 10.0),
    extra=st.floats(0.0, 5.0),
    t=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=20),
)
def test_bumps_finite_and_bounded(height: float, start: float, rise: float, extra: float, t: list) -> None:
    tt = np.array(t)
    for road in (StepBump(height, start, rise), RoundBump(height, start, rise, rise + extra)):
        z = road.height(tt)
        r = road.rate(tt)
        assert np.all(np.isfinite(z)) and np.all(np.isfinite(r))
        assert np.all(z >= min(0.0, height) - 1e-15) and np.all(z <= max(0.0, height) + 1e-15)
        assert np.all(np.abs(r) <= abs(height) * math.pi / (2 * rise) * (1 + 1e-12))
