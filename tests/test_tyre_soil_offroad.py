"""Quarter car on soft soil: static equilibrium (Fig. 5.13) and quasi-static unsprung motion (5.7.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_cosim.components.terrain.offroad_quarter_car import (
    QuasiStaticUnsprung,
    dynamic_contact_accel,
    settle_expanded_quarter_car,
    static_equilibrium,
    wheel_centre_load_N,
)
from mr_cosim.components.terrain.plut import EXACT_SINKAGE_RTOL, THESIS_LOADS_N, THESIS_SLIPS, generate_plut
from mr_cosim.components.terrain.sinkage import CONVERGED, LIFT_OFF, static_sinkage
from mr_cosim.components.terrain.soil import SOILS, TABLE_5_1_SOILS
from mr_cosim.components.terrain.tyre_soil import RigidWheelModel
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams

P = QuarterCarParams()
F_STATIC = (P.m_s + P.m_us) * P.g
DT = 1e-3


@pytest.fixture(scope="module")
def plut():
    loads = THESIS_LOADS_N[(THESIS_LOADS_N >= 3000.0) & (THESIS_LOADS_N <= 9000.0)]
    slips = THESIS_SLIPS[(THESIS_SLIPS >= -0.1) & (THESIS_SLIPS <= 0.3)]
    return generate_plut(SOILS["dry_sand"], loads_N=loads, slips=slips, tol_N=1e-3, workers=1, progress=False)


def test_wheel_centre_load_sign_convention() -> None:
    """Eq. 5.24: static load (m_s + m_us) g; compression (x_rel < 0) and a compressing damper add load."""
    assert wheel_centre_load_N(0.0, 0.0, P) == pytest.approx(F_STATIC)
    assert wheel_centre_load_N(-0.01, 0.0, P) == pytest.approx(F_STATIC + P.K_c * 0.01)
    assert wheel_centre_load_N(0.0, -200.0, P) == pytest.approx(F_STATIC + 200.0)


@pytest.mark.parametrize("name", TABLE_5_1_SOILS)
def test_static_equilibrium_balances_the_weight(name: str) -> None:
    m = RigidWheelModel(SOILS[name])
    eq = static_equilibrium(m, P, sr=0.1, tol_N=1e-3)
    assert eq.status == CONVERGED
    assert m.forces_scalar(eq.z_eq_m, 0.1)[0] == pytest.approx(F_STATIC, abs=1e-3)
    assert eq.Z_us_abs_m == -eq.z_eq_m
    assert eq.Z_s_abs_m == pytest.approx(-eq.z_eq_m - P.m_s * P.g / P.K_c, rel=1e-14)


def test_settled_expanded_system_reaches_the_bisection_equilibrium() -> None:
    """Fig. 5.13: drop the quarter car onto dry sand from rest and let it settle."""
    m = RigidWheelModel(SOILS["dry_sand"])
    eq = static_equilibrium(m, P, sr=0.1, tol_N=1e-4)
    st = settle_expanded_quarter_car(m, P, sr=0.1, t_end_s=40.0)
    # residual oscillation of the lightly damped in-phase mode after 40 s is < 1e-5 m
    assert st["Z_us_abs_m"] == pytest.approx(eq.Z_us_abs_m, abs=2e-5)
    assert st["Z_s_abs_m"] == pytest.approx(eq.Z_s_abs_m, abs=2e-5)
    assert abs(st["Zdot_us_m_s"]) < 1e-3


def test_quasi_static_unsprung_sits_at_equilibrium_and_closes_the_loop(plut) -> None:
    q = QuasiStaticUnsprung(plut, P, sr_eq=0.1)
    s0 = q.step_coupled(0.0, 0.0, 0.1, DT)
    assert s0.F_z_N == pytest.approx(F_STATIC, abs=0.05)  # table interpolation at the static load
    assert abs(s0.Z_us_m) < 1e-6 and s0.Zdot_us_m_s == 0.0
    for Z_s, F_d, sr in ((-0.01, 0.0, 0.1), (0.008, 150.0, 0.2), (-0.02, -300.0, 0.0)):
        s = q.step_coupled(Z_s, F_d, sr, DT)
        # Eq. 5.24 with the unsprung displacement the step returns, to the loop's exact-sinkage
        # tolerance (EXACT_SINKAGE_RTOL of the load); the soil reaction is that load
        loop_tol = EXACT_SINKAGE_RTOL * F_STATIC * 1.5
        assert s.F_z_N == pytest.approx(F_STATIC - P.K_c * (Z_s - s.Z_us_m) - F_d, abs=loop_tol)
        assert s.W_N == s.F_z_N and s.status == CONVERGED
        assert np.isfinite(s.Zdot_us_m_s)


def test_series_spring_ratio_of_the_quasi_static_wheel(plut) -> None:
    """Pressing the body down by dZ_s sinks the wheel by K_c z' / (1 + K_c z') dZ_s (springs in series)."""
    q = QuasiStaticUnsprung(plut, P, sr_eq=0.0)
    dz = static_sinkage(plut.model, [F_STATIC - 20.0, F_STATIC + 20.0], 0.0, tol_N=1e-5).z_m
    zp = (dz[1] - dz[0]) / 40.0
    gain = P.K_c * zp
    assert gain > 1.0  # the soil is softer than the suspension spring (module docstring)
    q.step_coupled(0.0, 0.0, 0.0, DT)
    s = q.step_coupled(-1e-3, 0.0, 0.0, DT)
    assert s.Z_us_m / -1e-3 == pytest.approx(gain / (1.0 + gain), rel=0.02)
    assert s.Zdot_us_m_s == pytest.approx((s.Z_us_m - 0.0) / DT, rel=1e-3, abs=1e-9)


def test_lift_off_and_state_round_trip(plut) -> None:
    q = QuasiStaticUnsprung(plut, P)
    s = q.step_coupled(0.3, 0.0, 0.1, DT)  # body pulled up far enough to unload the wheel
    assert s.status == LIFT_OFF and s.F_z_N == 0.0 and s.W_N == 0.0 and s.Fx_N == 0.0
    assert all(math.isfinite(v) for v in s[:7])
    state = q.get_state()
    q.step_coupled(0.0, 0.0, 0.1, DT)
    q.set_state(state)
    assert q.get_state() == state
    s2 = q.step_from_load(-50.0, 0.1, DT)
    assert s2.status == LIFT_OFF and s2.z_m == 0.0
    with pytest.raises(ValueError, match="dt_s"):
        q.step_coupled(0.0, 0.0, 0.1, 0.0)
    with pytest.raises(ValueError, match="Z_s_m"):
        q.step_coupled(float("nan"), 0.0, 0.1, DT)


def test_dynamic_contact_variant_is_at_rest_at_equilibrium(plut) -> None:
    m = plut.model
    eq = static_equilibrium(m, P, sr=0.1, tol_N=1e-5)
    assert dynamic_contact_accel(0.0, 0.0, 0.0, 0.0, eq.z_eq_m, 0.1, m, P) == pytest.approx(0.0, abs=1e-5 / P.m_us)
    # wheel pushed into the soil: the soil pushes back up
    assert dynamic_contact_accel(0.0, 0.0, -0.005, 0.0, eq.z_eq_m, 0.1, m, P) > 0.0
    # wheel lifted above the surface: free fall of the unsprung mass with its share of the preload
    a = dynamic_contact_accel(0.0, 0.0, eq.z_eq_m + 0.01, 0.0, eq.z_eq_m, 0.1, m, P)
    assert a == pytest.approx(-F_STATIC / P.m_us, rel=1e-12)


def test_corner_at_zero_slope_reproduces_the_flat_longitudinal_run(plut) -> None:
    from mr_cosim.components.terrain.offroad_quarter_car import TyreSoilCorner
    from mr_cosim.components.terrain.wheel_longitudinal import simulate_longitudinal

    omega = lambda t: np.full_like(t, 19.0)  # noqa: E731  (slip within this table's grid)
    run = simulate_longitudinal(plut, 5000.0, omega, t_end_s=0.5, dt_s=0.01, V0_m_s=6.5)
    corner = TyreSoilCorner(plut, P, V0_m_s=6.5)
    for k in range(run.t_s.size):
        out = corner.step(0.01, 19.0, 0.0, F_z_N=5000.0)
        assert out.sr == run.sr[k] and out.Fx_N == run.Fx_N[k] and out.z_m == run.z_m[k] and out.W_N == run.W_N[k]
        if k + 1 < run.t_s.size:
            assert out.V_x_m_s == run.V_x_m_s[k + 1]


def test_corner_closes_the_loop_on_a_slope_and_climbs_slower(plut) -> None:
    from mr_cosim.components.terrain.offroad_quarter_car import TyreSoilCorner

    th = math.radians(5.0)
    flat = TyreSoilCorner(plut, P, V0_m_s=7.0)
    up = TyreSoilCorner(plut, P, V0_m_s=7.0)
    for _ in range(50):
        a = flat.step(DT, 19.5, 0.0, Z_s_m=-0.004, F_d_N=30.0)
        b = up.step(DT, 19.5, th, Z_s_m=-0.004, F_d_N=30.0)
    for out in (a, b):
        assert out.F_z_N == pytest.approx(
            F_STATIC - P.K_c * (-0.004 - out.Z_us_m) - 30.0, abs=1.5 * EXACT_SINKAGE_RTOL * F_STATIC
        )
        assert all(math.isfinite(float(v)) for v in out)
    assert b.z_m < a.z_m  # smaller normal load on the slope
    assert b.Fx_N < a.Fx_N and b.V_x_m_s < a.V_x_m_s
    with pytest.raises(ValueError, match="10 deg"):
        up.step(DT, 19.5, math.radians(12.0), F_z_N=5000.0)
    with pytest.raises(ValueError, match="F_z_N or both"):
        up.step(DT, 19.5, 0.0)
    state = up.get_state()
    up.step(DT, 19.5, th, F_z_N=5000.0)
    up.set_state(state)
    assert up.get_state() == state
