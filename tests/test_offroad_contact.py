"""Off-road longitudinal contact: travel direction, static hold, dig-in, stuck flag, traction drive.

Thesis Sections 5.2, 5.3, 5.6; :mod:`mr_cosim.components.terrain.longitudinal_contact`, :mod:`mr_cosim.components.control.traction`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_cosim.components.control.traction import TractionController
from mr_cosim.components.terrain.longitudinal_contact import ContactSettings, rut_wall_resistance_N, travel_slip
from mr_cosim.components.terrain.offroad_quarter_car import TyreSoilCorner
from mr_cosim.components.terrain.plut import THESIS_LOADS_N, generate_plut
from mr_cosim.components.terrain.soil import SOILS
from mr_cosim.components.terrain.wheel_longitudinal import (
    OMEGA_30KMH_RAD_S,
    omega_profile_constant,
    simulate_longitudinal,
)
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams

P = QuarterCarParams()
M = P.m_s + P.m_us
F_QC = M * P.g  # 5847 N, the quarter-car load
UP4 = math.radians(4.0)
DT = 1e-3


@pytest.fixture(scope="module")
def plut():
    """Dry sand, loads 3.5-6.5 kN, the whole slip range (the travel frame reaches sr = -5): 0.25 steps
    below -0.5, the thesis's 0.01 above."""
    loads = THESIS_LOADS_N[(THESIS_LOADS_N >= 3500.0) & (THESIS_LOADS_N <= 6500.0)]
    slips = np.unique(np.round(np.concatenate([np.arange(-5.0, -0.5, 0.25), np.arange(-50, 101) * 0.01]), 10))
    return generate_plut(SOILS["dry_sand"], loads_N=loads, slips=slips, tol_N=1e-3, progress=False)


def test_travel_slip_is_eq_5_3_forwards_and_mirror_symmetric() -> None:
    R = 0.4
    for w, v in ((20.0, 5.0), (20.0, 9.0), (3.0, 0.5), (0.0, 2.0), (20.0, 0.0), (0.01, 0.0)):
        sr, d = travel_slip(w, v, R)
        if w * R >= 0.01:
            assert sr == pytest.approx(min(max((w * R - v) / (w * R), -5.0), 1.0), rel=1e-14)
        sr_m, d_m = travel_slip(-w, -v, R)
        assert (sr_m, d_m) == (sr, -d)
    # spinning forwards while sliding back skids hard against the travel: forward force
    assert travel_slip(20.0, -0.5, R) == (-5.0, -1.0)


def test_reverse_travel_on_flat_ground_mirrors_forward(plut) -> None:
    """Driving backwards (omega < 0) on flat ground gives exactly the mirrored run."""
    fwd = simulate_longitudinal(plut, 4000.0, omega_profile_constant, 3.0, DT)
    rev = simulate_longitudinal(plut, 4000.0, lambda t: -omega_profile_constant(t), 3.0, DT)
    assert fwd.V_x_m_s[-1] > 1.0
    np.testing.assert_allclose(rev.V_x_m_s, -fwd.V_x_m_s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rev.Fx_N, -fwd.Fx_N, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rev.z_m, fwd.z_m, rtol=0, atol=1e-15)
    # the same for the quarter-car corner under a fluctuating load
    a, b = TyreSoilCorner(plut, P, V0_m_s=2.0), TyreSoilCorner(plut, P, V0_m_s=-2.0)
    for k in range(500):
        F = F_QC + 300.0 * math.sin(2 * math.pi * 3 * k * DT)
        oa = a.step(DT, 10.0, F_z_N=F)
        ob = b.step(DT, -10.0, F_z_N=F)
        assert ob.V_x_m_s == pytest.approx(-oa.V_x_m_s, abs=1e-12)
        assert ob.Fx_N == pytest.approx(-oa.Fx_N, abs=1e-9)
        assert ob.torque_Nm == pytest.approx(-oa.torque_Nm, abs=1e-9)


def test_motion_resistance_opposes_motion(plut) -> None:
    """A braked (sr = -1) or locked wheel is slowed whichever way it travels."""
    for V0, frac in ((2.0, 0.5), (-2.0, 0.5), (2.0, 0.0), (-2.0, 0.0)):
        c = TyreSoilCorner(plut, P, V0_m_s=V0)
        o = c.step(DT, frac * V0 / plut.wheel.radius_m, F_z_N=F_QC)
        assert o.Fx_N * V0 < 0.0


def test_locked_wheel_holds_on_plus_4_deg_at_4000_N(plut) -> None:
    """omega = 0 on +4 deg dry sand at 4000 N: the soil holds the wheel (|V_x| < 1 mm/s over 5 s)."""
    run = simulate_longitudinal(plut, 4000.0, lambda t: np.zeros_like(t), 5.0, DT, theta_rad=UP4)
    assert np.max(np.abs(run.V_x_m_s)) < 1e-3


def test_stop_on_slope_holds_without_chatter_or_energy_gain(plut) -> None:
    """A locked wheel launched uphill at 1 m/s stops and stays stopped; KE + PE never grows (up to the
    position resolution of the step that captures the body in the stick band, M g sin(theta) v_stick dt)."""
    c = TyreSoilCorner(plut, P, V0_m_s=1.0)
    x, E, held = 0.0, [], []
    for _ in range(3000):
        V0 = c.V_body_m_s
        o = c.step(DT, 0.0, UP4, F_z_N=F_QC)
        a = o.Fx_N / M
        # travel in the step; a step that ends at rest stops inside it after V0 / |a|
        x += 0.5 * (V0 + c.V_body_m_s) * DT if c.V_body_m_s != 0.0 or a == 0.0 else V0 * V0 / (2.0 * abs(a))
        E.append(0.5 * M * c.V_body_m_s**2 + M * P.g * math.sin(UP4) * x)
        held.append(o.held)
    E = np.array(E)
    assert np.all(np.diff(E) <= M * P.g * math.sin(UP4) * c.contact.v_stick_m_s * DT)
    assert E[-1] < 0.5 * M * 1.0**2  # the sliding dissipated energy
    first = held.index(True)
    assert all(held[first:])  # no stick-slip chatter once held
    assert c.V_body_m_s == 0.0


def test_profile_1_quarter_car_load_on_plus_4_deg_is_held_and_digs_in(plut) -> None:
    """5847 N, +4 deg, profile 1: DP(sr = 1) < m g sin 4 deg, so the wheel cannot climb; it must not slide
    back (never faster than 0.1 m/s backwards), it digs in and is flagged stuck after the hold time."""
    c = TyreSoilCorner(plut, P)
    V, zd = [], []
    for _ in range(3000):
        o = c.step(DT, OMEGA_30KMH_RAD_S, UP4, F_z_N=F_QC)
        V.append(o.V_x_m_s)
        zd.append(o.z_dig_m)
    assert min(V) > -0.1
    assert o.held and o.stuck
    assert o.t_stuck_s == pytest.approx(0.0, abs=2 * DT)
    zd = np.array(zd)
    assert np.all(np.diff(zd) >= 0.0)
    # at standstill the hole deepens at kappa omega R
    rate = (zd[-1] - zd[1000]) / ((zd.size - 1 - 1000) * DT)
    assert rate == pytest.approx(c.contact.dig_ratio * OMEGA_30KMH_RAD_S * plut.wheel.radius_m, rel=1e-6)
    # Z_us sits on the hole as it was at the start of the step
    assert o.Z_us_m == pytest.approx(-(zd[-2] + o.z_m) / math.cos(UP4) + c.vertical.equilibrium.z_eq_m, abs=1e-12)


def test_dig_in_off_keeps_the_static_sinkage(plut) -> None:
    c = TyreSoilCorner(plut, P, contact=ContactSettings(dig_ratio=0.0))
    for _ in range(500):
        o = c.step(DT, OMEGA_30KMH_RAD_S, UP4, F_z_N=F_QC)
    assert o.z_dig_m == 0.0 and o.held and not o.stuck


def test_rut_wall_resistance_is_rankine_passive() -> None:
    s = SOILS["dry_sand"]
    kp = math.tan(math.pi / 4 + s.phi_rad / 2) ** 2
    h, b = 0.05, 0.2
    expect = b * (0.5 * s.rho_kg_m3 * 9.81 * h * h * kp + 2 * s.c_Pa * h * math.sqrt(kp))
    assert rut_wall_resistance_N(s, b, h) == pytest.approx(expect, rel=1e-14)
    assert rut_wall_resistance_N(s, b, 0.0) == 0.0


def test_traction_controlled_quarter_car_climbs_plus_4_deg(plut) -> None:
    """The slip-of-peak-pull drive starts the 5847 N corner from rest on +4 deg and it climbs."""
    drive = TractionController(plut, T_max_Nm=1500.0, slope_rad=UP4)
    c = TyreSoilCorner(plut, P)
    o = c.step(DT, 0.0, UP4, F_z_N=F_QC)
    V = []
    for _ in range(4000):
        cmd = drive.command(o.V_slope_m_s, o.F_z_N)
        o = c.step(DT, cmd.omega_rad_s, UP4, F_z_N=F_QC)
        V.append(c.V_body_m_s)
        assert cmd.torque_Nm <= 1500.0 + 1e-9
    V = np.array(V)
    assert np.all(np.diff(V) > -1e-6) and V[-1] > 1.0
    assert 0.1 < o.sr < 0.7 and not o.stuck
    # a torque cap below the peak-pull torque lowers the slip target and is honoured
    low = TractionController(plut, T_max_Nm=900.0, slope_rad=UP4).command(1.0, F_QC)
    assert low.torque_limited and low.torque_Nm <= 900.0 and low.slip_target < drive.command(1.0, F_QC).slip_target


def test_single_wheel_4000_N_slope_ordering(plut) -> None:
    """Figs. 5.8-5.10 as the text describes them: -4 deg reaches the target speed first, flat next,
    +4 deg not within 20 s, with its slip falling and speed rising (2 ms steps to keep the test short;
    docs/studies.md gives the 1 ms times)."""
    target = 0.95 * OMEGA_30KMH_RAD_S * plut.wheel.radius_m
    runs = {
        deg: simulate_longitudinal(plut, 4000.0, omega_profile_constant, 20.0, 2 * DT, theta_rad=math.radians(deg))
        for deg in (-4, 0, 4)
    }
    t = {deg: r.time_to_reach(target) for deg, r in runs.items()}
    assert t[-4] < t[0] < 20.0 and math.isinf(t[4])
    up = runs[4]
    n = len(up.t_s)
    assert up.V_x_m_s[-1] > up.V_x_m_s[n // 2] > 1.0
    assert up.sr[-1] < up.sr[n // 2] < 1.0
