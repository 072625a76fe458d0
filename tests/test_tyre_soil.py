"""Rigid-wheel force model (Eqs. 5.5-5.13) and bisection sinkage (Section 5.3.2, Appendix D)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from mr_cosim.components.terrain.sinkage import (
    CONVERGED,
    LIFT_OFF,
    OVER_CAPACITY,
    static_sinkage,
)
from mr_cosim.components.terrain.soil import SOILS, TABLE_5_1_SOILS, Wheel, user_soil
from mr_cosim.components.terrain.tyre_soil import RigidWheelModel, slip_magnitude

R, B = 0.4, 0.2


def _quad_forces(m: RigidWheelModel, z: float, sr: float) -> tuple[float, float, float]:
    """Independent adaptive quadrature of Eqs. 5.12/5.13 and the torque on each pressure zone."""
    th0, thM, thr = (float(a) for a in m.angles(z, sr))
    v = m.wheel.void_ratio

    def p(t: float) -> float:
        return float(m.pressure(t, z, sr))

    def tau(t: float) -> float:
        return float(m.shear_stress(t, z, sr))

    out = []
    for f in (
        lambda t: (1 - v) * p(t) * math.cos(t) + tau(t) * math.sin(t),
        lambda t: tau(t) * math.cos(t) - (1 - v) * p(t) * math.sin(t),
        tau,
    ):
        val = sum(quad(f, a, b, epsabs=1e-12, epsrel=1e-12, limit=400)[0] for a, b in ((thr, thM), (thM, th0)))
        out.append(val)
    Rr, b = m.wheel.radius_m, m.wheel.width_m
    return Rr * b * out[0], Rr * b * out[1], Rr * Rr * b * out[2]


@pytest.mark.parametrize(
    "soil, wheel, z, sr",
    [
        (SOILS["dry_sand"], Wheel(), 0.1, 0.2),
        (SOILS["dry_sand"], Wheel(), 0.05, -0.6),
        (SOILS["rubicon_sandy_loam"], Wheel(void_ratio=0.3), 0.08, 0.5),
        (user_soil("rebound", 0.9, 5.0, 900.0, 2.0, 30.0, rebound_ratio=0.4), Wheel(), 0.12, -2.0),
    ],
)
def test_gauss_legendre_matches_scipy_quad(soil, wheel, z, sr) -> None:
    m = RigidWheelModel(soil, wheel)
    W, Fx, T = m.forces(z, sr)
    Wq, Fxq, Tq = _quad_forces(m, z, sr)
    # 16 Gauss nodes per zone (after the end-point substitution) against adaptive quadrature:
    # ~1e-8 relative, i.e. < 1e-4 N at wheel loads, far below the 1e-3 N table tolerance.
    assert W == pytest.approx(Wq, rel=1e-7)
    assert Fx == pytest.approx(Fxq, rel=1e-7, abs=1e-4)
    assert T == pytest.approx(Tq, rel=1e-7)


def test_batch_and_scalar_paths_agree() -> None:
    m = RigidWheelModel(SOILS["upland_sandy_loam"], Wheel(void_ratio=0.2))
    rng = np.random.default_rng(1)
    z = rng.uniform(0.0, 0.45, 50)
    s = rng.uniform(-6.0, 1.0, 50)
    batch = m.forces(z[:, None], s[None, :])
    assert batch.W_N.shape == (50, 50)
    for i in range(0, 50, 7):
        for j in range(0, 50, 5):
            sc = m.forces_scalar(z[i], s[j])
            np.testing.assert_allclose(
                sc, [batch.W_N[i, j], batch.Fx_N[i, j], batch.torque_Nm[i, j]], rtol=1e-11, atol=1e-9
            )


def test_lift_off_gives_exact_zero_and_sinkage_is_clipped_to_radius() -> None:
    m = RigidWheelModel(SOILS["dry_sand"])
    f = m.forces([0.0, -0.01], [0.3, -5.0])
    assert np.all(f.W_N == 0.0) and np.all(f.Fx_N == 0.0) and np.all(f.torque_Nm == 0.0)
    assert m.forces_scalar(-1.0, 0.2) == (0.0, 0.0, 0.0)
    np.testing.assert_array_equal(m.forces(0.7, 0.1), m.forces(R, 0.1))


def test_pressure_is_continuous_peaks_at_theta_m_and_vanishes_at_the_ends() -> None:
    m = RigidWheelModel(SOILS["upland_sandy_loam"])
    z, sr = 0.1, 0.4
    th0, thM, thr = (float(a) for a in m.angles(z, sr))
    eps = 1e-9
    assert float(m.pressure(thM - eps, z, sr)) == pytest.approx(float(m.pressure(thM + eps, z, sr)), rel=1e-6)
    assert float(m.pressure(th0, z, sr)) == 0.0 and float(m.pressure(thr, z, sr)) == 0.0
    th = np.linspace(thr, th0, 2001)
    assert abs(th[np.argmax(m.pressure(th, z, sr))] - thM) < 2 * (th0 - thr) / 2000
    # Eq. 5.6 with the bounded slip magnitude
    assert thM == pytest.approx((0.43 + 0.32 * 0.4) * th0, rel=1e-14)
    assert float(slip_magnitude(-5.0)) == pytest.approx(5.0 / 6.0)
    assert float(slip_magnitude(-1e9)) <= 1.0


def test_braking_shear_displacement_is_the_skid_form() -> None:
    """docs/models.md §7.3's skid form with Wong's skid i_s = sr / (1 - sr) equals the corrected Eq. 5.11."""
    m = RigidWheelModel(SOILS["dry_sand"])
    z = 0.09
    th0 = float(m.angles(z, 0.0)[0])
    th = np.linspace(0.0, th0, 17)
    for sr in (-0.1, -0.8, -5.0):
        i_s = sr / (1.0 - sr)
        skid = R * ((th0 - th) - (np.sin(th0) - np.sin(th)) / (1.0 + i_s))
        np.testing.assert_allclose(m.shear_displacement(th, z, sr), skid, rtol=1e-12, atol=1e-15)


def test_printed_pressure_constant_equals_bekker_form_for_n_equal_1() -> None:
    s = user_soil("n1", 1.0, 20.0, 1500.0, 2.0, 30.0)
    a = RigidWheelModel(s, pressure_form="bekker")
    b = RigidWheelModel(s, pressure_form="thesis_printed")
    assert a.pressure_constant == pytest.approx(b.pressure_constant, rel=1e-14)
    # Eq. 5.4 at the peak: (k_c / b + k_phi) z_loc^n with the local depth z_loc = R (cos theta_M - cos theta_0)
    z = 0.1
    th0, thM, _ = (float(x) for x in a.angles(z, 0.0))
    z_loc = R * (math.cos(thM) - math.cos(th0))
    assert float(a.pressure(thM, z, 0.0)) == pytest.approx((20e3 / B + 1.5e6) * z_loc, rel=1e-12)


def test_bad_model_arguments_raise() -> None:
    with pytest.raises(ValueError, match="pressure_form"):
        RigidWheelModel(SOILS["dry_sand"], pressure_form="bogus")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n_nodes"):
        RigidWheelModel(SOILS["dry_sand"], n_nodes=2)
    with pytest.raises(TypeError, match="soil"):
        RigidWheelModel("dry_sand")  # type: ignore[arg-type]


# ------------------------------------------------------------------ sinkage
@pytest.mark.parametrize("name", TABLE_5_1_SOILS)
def test_bisection_balances_the_load_on_a_grid(name: str) -> None:
    m = RigidWheelModel(SOILS[name])
    F = np.array([0.1, 1.0, 10.0, 200.0, 1000.0, 4000.0, 5000.0, 6000.0, 9000.0])
    sr = np.array([-0.8, -0.3, 0.0, 0.2, 0.5, 0.9])
    for tol in (1.0, 0.1, 0.001):
        sol = static_sinkage(m, F[:, None], sr[None, :], tol_N=tol)
        assert np.all(sol.status == CONVERGED)
        W = m.vertical_reaction(sol.z_m, sr[None, :])
        assert np.all(np.abs(W - F[:, None]) <= tol)  # W = F_z at equilibrium
        np.testing.assert_allclose(W - F[:, None], sol.residual_N, atol=1e-9)


@pytest.mark.parametrize("name", ["dry_sand", "upland_sandy_loam"])
def test_zero_slip_sinkage_is_of_the_order_of_bekkers_closed_form(name: str) -> None:
    """docs/models.md §7.3: z0 = [3W / ((3 - n)(k_c + b k_phi) sqrt(D))]^(2/(2n+1)), within a factor 1.5."""
    s = SOILS[name]
    F = np.array([4000.0, 5000.0, 6000.0])
    bekker = (3 * F / ((3 - s.n) * (s.k_c_N_per_m_n1 + B * s.k_phi_N_per_m_n2) * math.sqrt(2 * R))) ** (
        2 / (2 * s.n + 1)
    )
    expected = {"dry_sand": [0.095, 0.109, 0.122], "upland_sandy_loam": [0.071, 0.081, 0.091]}[name]
    np.testing.assert_allclose(bekker, expected, atol=1e-3)  # our reading of the check itself
    z = static_sinkage(RigidWheelModel(s), F, 0.0, tol_N=0.1).z_m
    ratio = z / bekker
    assert np.all((ratio > 1 / 1.5) & (ratio < 1.5)), ratio


@pytest.mark.parametrize("name", TABLE_5_1_SOILS)
def test_sinkage_increases_with_load_and_slip_magnitude(name: str) -> None:
    m = RigidWheelModel(SOILS[name])
    F = np.array([500.0, 2000.0, 4000.0, 5000.0, 6000.0, 8000.0])
    z = static_sinkage(m, F, 0.1, tol_N=0.01).z_m
    assert np.all(np.diff(z) > 0)
    mags = np.array([0.1, 0.3, 0.5, 0.8])
    zd = static_sinkage(m, 5000.0, mags, tol_N=0.01).z_m
    zb = static_sinkage(m, 5000.0, -mags, tol_N=0.01).z_m
    assert np.all(np.diff(zd) > 0) and np.all(np.diff(zb) > 0)
    z0 = float(static_sinkage(m, 5000.0, 0.0, tol_N=0.01).z_m)
    assert zd[-1] > z0 and zb[-1] > z0


@pytest.mark.parametrize("name", TABLE_5_1_SOILS)
def test_drawbar_pull_has_the_braking_driving_asymmetry_of_fig_5_5(name: str) -> None:
    m = RigidWheelModel(SOILS[name])
    s = np.array([0.2, 0.4, 0.6, 0.8])
    zd = static_sinkage(m, 5000.0, s, tol_N=0.01).z_m
    zb = static_sinkage(m, 5000.0, -s, tol_N=0.01).z_m
    Fd = m.forces(zd, s).Fx_N
    Fb = m.forces(zb, -s).Fx_N
    assert np.all(Fb < 0.0)  # braking slip gives a braking force
    assert np.all(np.abs(Fb) > np.abs(Fd))


def test_lift_off_and_over_capacity_are_flagged_without_nan() -> None:
    m = RigidWheelModel(SOILS["dry_sand"])
    sol = static_sinkage(m, [-1000.0, 0.0, 1e6], 0.2, tol_N=0.1)
    assert list(sol.status) == [LIFT_OFF, LIFT_OFF, OVER_CAPACITY]
    assert sol.z_m[0] == 0.0 and sol.z_m[1] == 0.0 and sol.z_m[2] == R
    assert sol.residual_N[2] < 0.0
    assert np.all(np.isfinite(sol.z_m)) and np.all(np.isfinite(sol.residual_N))
    assert list(sol.status_name()) == ["lift_off", "lift_off", "over_capacity"]
    with pytest.raises(ValueError, match="tol_N"):
        static_sinkage(m, 100.0, 0.0, tol_N=0.0)
    with pytest.raises(ValueError, match="F_z_N"):
        static_sinkage(m, float("nan"), 0.0)


def test_seeded_bisection_finds_the_same_root_faster_than_cold_start() -> None:
    m = RigidWheelModel(SOILS["rubicon_sandy_loam"])
    F = np.linspace(3000.0, 7000.0, 9)
    cold = static_sinkage(m, F, 0.3, tol_N=0.001)
    seeded = static_sinkage(m, F, 0.3, tol_N=0.001, z_start_m=cold.z_m * (1 + 3e-4))
    assert np.all(seeded.status == CONVERGED)
    np.testing.assert_allclose(seeded.z_m, cold.z_m, rtol=1e-6)
    assert seeded.iterations.mean() < cold.iterations.mean()


_ALL = sorted(SOILS)


@settings(max_examples=60, deadline=None)
@given(
    name=st.sampled_from(_ALL),
    F=st.floats(-1000.0, 12000.0, allow_nan=False),
    sr=st.floats(-6.0, 1.0, allow_nan=False),
)
@example(name="dry_sand", F=-1000.0, sr=-6.0)
@example(name="dry_sand", F=12000.0, sr=1.0)
@example(name="soft_soil", F=0.0, sr=1.0)
@example(name="lete_sand", F=1e-9, sr=-6.0)
@example(name="grenville_loam", F=12000.0, sr=-6.0)
def test_no_nan_or_inf_for_any_load_and_slip(name: str, F: float, sr: float) -> None:
    m = RigidWheelModel(SOILS[name])
    sol = static_sinkage(m, F, sr, tol_N=0.1)
    assert np.isfinite(sol.z_m) and 0.0 <= float(sol.z_m) <= R
    assert np.isfinite(sol.residual_N)
    assert all(math.isfinite(v) for v in m.forces_scalar(float(sol.z_m), sr))
    if F <= 0.0:
        assert sol.status == LIFT_OFF and m.forces_scalar(float(sol.z_m), sr) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("seed", [None, 0.05, 0.3])
def test_scalar_bisection_is_the_same_algorithm_as_the_vectorised_one(seed) -> None:
    from mr_cosim.components.terrain.sinkage import static_sinkage_scalar

    m = RigidWheelModel(SOILS["upland_sandy_loam"])
    for F, sr in ((50.0, 0.0), (4000.0, 0.3), (9000.0, -0.7), (-3.0, 0.1), (1e6, 0.0)):
        v = static_sinkage(m, F, sr, tol_N=0.1, z_start_m=seed)
        z, r, n, status = static_sinkage_scalar(m, F, sr, tol_N=0.1, z_start_m=seed)
        assert status == int(v.status) and n == int(v.iterations)
        assert z == pytest.approx(float(v.z_m), rel=1e-12, abs=1e-15)
        assert r == pytest.approx(float(v.residual_N), rel=1e-9, abs=1e-9)
