"""Longitudinal motion, slip (Eqs. 5.1-5.3) and gentle slopes (Section 5.6, Figs. 5.8-5.10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_cosim.components.terrain.plut import THESIS_LOADS_N, THESIS_SLIPS, generate_plut
from mr_cosim.components.terrain.slope import (
    MAX_SLOPE_DEG,
    check_slope,
    sinkage_rate_along_travel,
    slope_load_components,
    slope_wheel_forces,
)
from mr_cosim.components.terrain.soil import SOILS
from mr_cosim.components.terrain.wheel_longitudinal import (
    OMEGA_30KMH_RAD_S,
    SR_MIN,
    omega_profile_constant,
    omega_profile_ramp_down,
    omega_profile_ramp_up,
    simulate_longitudinal,
    slip_ratio,
    velocity_update,
)

V_30 = 30.0 / 3.6  # m/s
DT = 0.01  # s; the wheel-speed dynamics (time constant ~ m V / (F' ) > 1 s) are resolved


@pytest.fixture(scope="module")
def plut_4kN():
    loads = THESIS_LOADS_N[(THESIS_LOADS_N >= 3850.0) & (THESIS_LOADS_N <= 4100.0)]
    slips = THESIS_SLIPS[THESIS_SLIPS >= -1.0]
    return generate_plut(SOILS["dry_sand"], loads_N=loads, slips=slips, tol_N=1e-3, workers=1, progress=False)


@pytest.fixture(scope="module")
def runs(plut_4kN):
    out = {}
    for name, th in (("flat", None), ("zero", 0.0), ("up", math.radians(4.0)), ("down", math.radians(-4.0))):
        out[name] = simulate_longitudinal(plut_4kN, 4000.0, omega_profile_constant, t_end_s=20.0, dt_s=DT, theta_rad=th)
    return out


def test_slip_ratio_regularisation() -> None:
    R = 0.4
    assert float(slip_ratio(0.0, 0.0, R)) == 0.0  # stationary
    assert float(slip_ratio(0.0, 3.0, R)) == SR_MIN  # locked wheel sliding
    assert float(slip_ratio(10.0, 0.0, R)) == 1.0  # spinning in place
    w, v = 20.0, 6.0
    assert float(slip_ratio(w, v, R)) == pytest.approx((w * R - v) / (w * R), rel=1e-15)  # Eq. 5.3
    om = np.linspace(0.0, 1e-3, 50)
    vals = slip_ratio(om, np.linspace(0.0, 1.0, 50)[:, None], R)
    assert np.all(np.isfinite(vals)) and np.all((vals >= SR_MIN) & (vals <= 1.0))
    with pytest.raises(ValueError, match="V_x_m_s"):
        slip_ratio(1.0, float("nan"), R)


def test_velocity_update_and_profiles() -> None:
    assert velocity_update(2.0, 596.0, 596.0, 0.5) == pytest.approx(2.5)  # Eq. 5.1
    t = np.array([0.0, 10.0, 20.0, 30.0])
    np.testing.assert_allclose(omega_profile_constant(t), OMEGA_30KMH_RAD_S)
    assert OMEGA_30KMH_RAD_S * 0.4 == pytest.approx(V_30, rel=1e-4)
    np.testing.assert_allclose(omega_profile_ramp_up(t), [0.0, 10.0, 20.0, 20.0])
    np.testing.assert_allclose(omega_profile_ramp_down(t), [OMEGA_30KMH_RAD_S, OMEGA_30KMH_RAD_S / 2, 0.0, 0.0])
    with pytest.raises(ValueError, match="ramp_s"):
        omega_profile_ramp_up(t, ramp_s=0.0)


def test_slope_range_is_enforced() -> None:
    assert check_slope(math.radians(MAX_SLOPE_DEG)) == pytest.approx(math.radians(10.0))
    for bad in (math.radians(10.5), math.radians(-12.0)):
        with pytest.raises(ValueError, match="10 deg"):
            check_slope(bad)
    with pytest.raises(ValueError, match="finite"):
        check_slope(float("nan"))
    with pytest.raises(ValueError, match="10 deg"):
        slope_load_components(4000.0, 0.2)


def test_zero_slope_is_exactly_the_flat_model(plut_4kN, runs) -> None:
    for F, s in ((4000.0, 0.3), (3950.0, -0.4), (4075.0, 0.99)):
        flat = plut_4kN.evaluate_scalar(F, s)
        sl = slope_wheel_forces(plut_4kN, F, s, 0.0)
        assert (sl.z_m, sl.Fx_net_N, sl.W_vertical_N, sl.torque_Nm) == (flat.z_m, flat.Fx_N, flat.W_N, flat.torque_Nm)
        assert sl.F_normal_N == F and sl.F_parallel_N == 0.0
    for field in ("V_x_m_s", "sr", "Fx_N", "z_m", "W_N"):
        np.testing.assert_array_equal(getattr(runs["flat"], field), getattr(runs["zero"], field))


def test_slope_rotations(plut_4kN) -> None:
    th = math.radians(6.0)
    Fn, Fp = slope_load_components(4000.0, th)
    assert math.hypot(Fn, Fp) == pytest.approx(4000.0, rel=1e-14)
    up = slope_wheel_forces(plut_4kN, 4000.0, 0.2, th)
    down = slope_wheel_forces(plut_4kN, 4000.0, 0.2, -th)
    flat = plut_4kN.evaluate_scalar(4000.0, 0.2)
    # sinkage from the (smaller) normal load; same normal load either way
    assert up.z_m < flat.z_m and up.z_m == down.z_m
    assert up.Fx_net_N == pytest.approx(up.Fx_slope_N - 4000.0 * math.sin(th), rel=1e-14)
    assert up.Fx_net_N < flat.Fx_N < down.Fx_net_N
    # rotating back preserves the magnitude of the soil reaction
    ws = plut_4kN.evaluate_scalar(Fn, 0.2)
    assert math.hypot(up.W_vertical_N, up.Fx_horizontal_N) == pytest.approx(math.hypot(ws.W_N, ws.Fx_N), rel=1e-12)
    assert sinkage_rate_along_travel(0.01, th) == pytest.approx(0.01 * math.sin(th))
    assert sinkage_rate_along_travel(0.01, 0.0) == 0.0


def test_uphill_is_slower_to_30_kmh_and_downhill_faster(runs) -> None:
    """Figs. 5.8-5.10: dry sand, 4000 N, profile 1 (20.8325 rad/s) from rest, 20 s."""
    t_up, t_flat, t_down = (runs[k].time_to_reach(V_30 * 0.999) for k in ("up", "flat", "down"))
    assert t_down < t_flat < t_up
    assert t_flat < 20.0 and math.isinf(t_up)  # 4 deg uphill does not reach 30 km/h in 20 s
    late = runs["flat"].t_s > 1.0
    assert np.all(runs["up"].V_x_m_s[late] < runs["flat"].V_x_m_s[late])
    assert np.all(runs["flat"].V_x_m_s[late] < runs["down"].V_x_m_s[late])
    # Fig. 5.10: the uphill slip plateaus above the flat one and is still decreasing
    assert runs["up"].sr[-1] > runs["flat"].sr[-1] > runs["down"].sr[-1]
    assert runs["up"].sr[-1] < runs["up"].sr[int(15.0 / DT)]
    for r in runs.values():
        assert np.all(np.isfinite(r.V_x_m_s)) and np.all(np.isfinite(r.Fx_N))


def test_ramp_profiles_give_lower_slip_and_braking_on_the_way_down(plut_4kN, runs) -> None:
    ramp = simulate_longitudinal(plut_4kN, 4000.0, omega_profile_ramp_up, t_end_s=20.0, dt_s=DT)
    assert ramp.sr[10:].max() < runs["flat"].sr[10:].max()  # profile 2: gentler slip
    assert np.all(np.diff(ramp.V_x_m_s[50:]) > -1e-9)  # keeps accelerating
    down = simulate_longitudinal(plut_4kN, 4000.0, omega_profile_ramp_down, t_end_s=20.0, dt_s=DT, V0_m_s=V_30)
    mid = (down.t_s > 2.0) & (down.t_s < 18.0)
    assert np.all(down.sr[mid] < 0.0) and np.all(down.Fx_N[mid] < 0.0)  # braking slip and force
    assert down.V_x_m_s[-1] < 0.5 * V_30
