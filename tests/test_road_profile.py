"""Measured road profiles: mr_cosim.components.road.profiles.MeasuredProfile, the profile file reader
(fmus/road_profile_file.py), RoadSource ``road_type = profile`` (rear axle, preview, too-short
profile) and the shipped measured-road quarter car against the monolithic reference."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mr_cosim.commands import run as run_cmd
from mr_cosim.components.road.profiles import MeasuredProfile, ProfileAtSpeed
from mr_cosim.components.vehicle import reference as ref
from mr_cosim.datafiles import default_damper_table
from mr_cosim.fmus.road_profile_file import EXAMPLE, ProfileFileError, read_road_profile, write_example_profile
from mr_cosim.orchestrator.runner import prepare, run_prepared

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "scenarios" / "quarter_car_measured_road.json"
PROFILE = ROOT / "mr_cosim" / "data" / "road_profile_iso8608_C.csv"
SPEED = 13.4112


def test_measured_profile_is_linear_between_samples_and_refuses_past_the_end():
    p = MeasuredProfile([0.0, 1.0, 3.0], [0.0, 0.1, -0.1])
    s = np.array([-2.0, 0.0, 0.5, 1.0, 2.0, 3.0])
    np.testing.assert_allclose(p.height_at_distance(s), [0.0, 0.0, 0.05, 0.1, 0.0, -0.1], atol=1e-15)
    np.testing.assert_allclose(p.slope_at_distance(s), [0.0, 0.1, 0.1, -0.1, -0.1, -0.1], atol=1e-15)
    # the per-step scalar path is the array path's arithmetic
    for x in np.linspace(-1.0, 3.0, 97):
        assert p.height_at_distance(float(x)) == p.height_at_distance(np.array([x]))[0]
        assert p.slope_at_distance(float(x)) == p.slope_at_distance(np.array([x]))[0]
    road = ProfileAtSpeed(p, 2.0)
    assert road.height(0.25) == pytest.approx(0.05) and road.rate(0.25) == pytest.approx(0.2)
    with pytest.raises(ValueError, match="past the end of the measured profile"):
        road.height(1.6)
    with pytest.raises(ValueError, match=r"strictly increasing: distance_m\[2\]"):
        MeasuredProfile([0.0, 1.0, 1.0], [0.0, 0.0, 0.0])


def test_shipped_example_profile_is_what_its_generator_writes(tmp_path):
    """The shipped file is reproducible from its documented command: the same distances, and heights
    to 1e-12 m (a sum of sinusoids whose last bits follow the machine's libm and numpy kernels; a
    picometre is nine orders below the profile's millimetre features)."""
    made = write_example_profile(tmp_path / "p.csv")
    shipped = read_road_profile(PROFILE)
    np.testing.assert_array_equal(shipped.distance_m, made.distance_m)
    np.testing.assert_allclose(shipped.height_m, made.height_m, rtol=0.0, atol=1e-12)
    assert shipped.end_m == EXAMPLE["length_m"]
    assert "NOT a measurement" in PROFILE.read_text().splitlines()[0]


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("distance_m,height_m\n0,0\n1,0.1\n1,0.2\n", "p.csv, line 4, column 'distance_m'"),
        ("distance_m,height_m\n0,0\n1,abc\n2,0\n", "p.csv, line 3, column 'height_m': 'abc' is not a number"),
        ("distance_m,height_m\n0,0\n1,nan\n2,0\n", "p.csv, line 3, column 'height_m': value is nan"),
        ("# provenance\ndistance,height_m\n0,0\n1,0\n", "p.csv, line 2: no column 'distance_m'"),
        ("distance_m,height_m\n0,0\n", "expected a header row and at least two data rows"),
    ],
)
def test_bad_profile_file_names_file_line_and_column(tmp_path, text, fragment):
    (tmp_path / "p.csv").write_text(text)
    with pytest.raises(ProfileFileError) as err:
        read_road_profile(tmp_path / "p.csv")
    assert fragment in str(err.value)


def test_profile_parquet_mm_and_bad_parquet(tmp_path):
    pd.DataFrame({"s": [0.0, 10.0, 20.0], "z_mm": [0.0, 5.0, -5.0]}).to_parquet(tmp_path / "p.parquet")
    p = read_road_profile(tmp_path / "p.parquet", "s", "z_mm", height_scale=1e-3)
    assert p.height_at_distance(5.0) == pytest.approx(0.0025)
    pd.DataFrame({"distance_m": [0.0, 1.0, np.inf], "height_m": [0.0, 0.0, 0.0]}).to_parquet(tmp_path / "b.parquet")
    with pytest.raises(ProfileFileError, match=r"b\.parquet, row 3, column 'distance_m'"):
        read_road_profile(tmp_path / "b.parquet")
    (tmp_path / "p.txt").write_text("distance_m,height_m\n0,0\n1,0\n")
    with pytest.raises(ProfileFileError, match="unsupported file type '.txt'"):
        read_road_profile(tmp_path / "p.txt")
    with pytest.raises(ProfileFileError, match="road profile file not found"):
        read_road_profile(tmp_path / "missing.csv")


def _road_only(tmp_path: Path, stop_time: float, extra: dict | None = None):
    import json

    data = {
        "stop_time": stop_time,
        "step": 0.001,
        "components": {
            "road": {
                "fmu": "RoadSource",
                "parameters": {
                    "road_type": "profile",
                    "profile_file": str(PROFILE),
                    "speed": SPEED,
                    "wheelbase": 2.7,
                    "preview_spacing": 0.01,
                    **(extra or {}),
                },
            }
        },
        "recording": {"signals": ["road.Z_r", "road.Zdot_r", "road.Z_r_rear", "road.preview[1]", "road.preview[30]"]},
    }
    (tmp_path / "road.json").write_text(json.dumps(data))
    prep = prepare(tmp_path / "road.json", None, run_cmd.builtin_fmu)
    return run_prepared(prep, None, progress=False)[0]


def test_road_source_rear_axle_and_preview_sample_the_same_profile(tmp_path):
    r = _road_only(tmp_path, 1.0, {"start_distance": 1.5})
    assert r.complete, r.error
    prof = read_road_profile(PROFILE)
    t = r.frame["time"].to_numpy()
    s = 1.5 + SPEED * t
    z = lambda x: np.interp(x, prof.distance_m, prof.height_m)  # noqa: E731
    np.testing.assert_allclose(r.frame["road.Z_r"], z(s), rtol=0, atol=1e-12)
    # rear axle 2.7 m behind: the first height is held before the profile starts
    np.testing.assert_allclose(r.frame["road.Z_r_rear"], z(np.maximum(s - 2.7, 0.0)), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.frame["road.preview[1]"], z(s + SPEED * 0.01), rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.frame["road.preview[30]"], z(s + SPEED * 0.30), rtol=0, atol=1e-12)
    # rate = speed x slope of the segment ahead
    i = np.clip(np.searchsorted(prof.distance_m, s, side="right") - 1, 0, len(prof.distance_m) - 2)
    slope = np.diff(prof.height_m)[i] / np.diff(prof.distance_m)[i]
    np.testing.assert_allclose(r.frame["road.Zdot_r"], SPEED * slope, rtol=1e-12, atol=1e-12)


def test_road_source_refuses_a_profile_shorter_than_the_run(tmp_path):
    """120 m at 13.4 m/s last 8.95 s; 9 s + the 0.3 s preview horizon need 124.7 m."""
    r = _road_only(tmp_path, 9.0)
    assert not r.complete
    assert "profile_file" in r.error and "ends at 120 m" in r.error


def test_measured_road_quarter_car_matches_the_monolithic_reference():
    """The shipped scenario vs mr_cosim.components.vehicle.reference.simulate_quarter_car on the same profile
    (solve_ivp, LSODA; rtol 1e-7 is far below the co-simulation's own error). The 1 ms iterative
    trapezoidal coupling is second order: measured 0.13 % RMS on Zdd_s and 0.012 % on Z_s over
    this 1 s (the bump scenario's bound is 1 %); the road height is the same arithmetic."""
    t_end = 1.0
    t = np.round(np.arange(0.0, t_end + 5e-4, 1e-3), 9)
    road = ProfileAtSpeed(read_road_profile(PROFILE), SPEED)
    model = "modNVEP"
    res = ref.simulate_quarter_car(
        ref.MRDamperLaw(model, default_damper_table(model)), 0.0, road, t_end=t_end, t_out=t, rtol=1e-7, atol=1e-10
    )
    prep = prepare(SCENARIO, [f"stop_time={t_end}"], run_cmd.builtin_fmu, run_cmd.kpi_registry())
    r, _ = run_prepared(prep, None, progress=False)
    assert r.complete, r.error
    assert r.statistics["nonconverged_steps"] == 0
    f = r.frame

    def rel(a, b):
        return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2) / np.mean(np.asarray(b) ** 2)))

    np.testing.assert_allclose(f["road.Z_r"], res["Z_r"], rtol=0, atol=1e-12)
    assert rel(f["body.Zdd_s"], res["Zdd_s"]) <= 0.01
    assert rel(f["body.Z_s"], res["Z_s"]) <= 1e-3
    assert rel(f["wheel.Z_us"], res["Z_us"]) <= 1e-3
