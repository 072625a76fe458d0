"""Quarter car (thesis Section 4.2) and exact ZOH discretisation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from mr_cosim.components.road.profiles import StepBump
from mr_cosim.components.vehicle import quarter_car as qc
from mr_cosim.components.vehicle.discretise import DiscreteLTI, StateSpace, ZohCache, zoh

P = qc.QuarterCarParams()
BUMP = StepBump(height_m=0.02, start_s=0.05, rise_time_s=0.037)
T_END = 0.6


def nonlinear_damper(v_rel: float) -> float:
    """A smooth nonlinear, dissipative damper law [N] to make the coupling non-trivial."""
    return P.K_d * v_rel + 400.0 * np.tanh(v_rel / 0.02)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ----------------------------------------------------------------------------- discretise
def test_zoh_matches_closed_form_integral() -> None:
    """Bd = A^-1 (Ad - I) B for invertible A; Ad = expm(A dt)."""
    A = qc.method1_state_space(P).A
    B = qc.method1_state_space(P).B
    dt = 1e-3
    Ad, Bd = zoh(A, B, dt)
    np.testing.assert_allclose(Ad, expm(A * dt), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Bd, np.linalg.solve(A, (Ad - np.eye(4)) @ B), rtol=1e-9, atol=1e-14)


def test_zoh_stepping_matches_solve_ivp_for_piecewise_constant_input() -> None:
    ss = qc.method1_state_space(P)
    rng = np.random.default_rng(3)
    dt = 2e-3
    n = 100
    u_seq = np.column_stack([rng.uniform(-2000, 2000, n), rng.uniform(-0.03, 0.03, n)])
    stepper = DiscreteLTI(ss)
    x_ref = np.zeros(4)
    for k in range(n):
        stepper.step(u_seq[k], dt)
        sol = solve_ivp(
            lambda t, x: ss.derivative(x, u_seq[k]), (0.0, dt), x_ref, method="DOP853", rtol=1e-12, atol=1e-15
        )
        x_ref = sol.y[:, -1]
    np.testing.assert_allclose(stepper.state, x_ref, rtol=1e-8, atol=1e-12)


def test_variable_step_equals_equal_step() -> None:
    """ZOH with constant input is a semigroup: 10 x 1 ms == steps of uneven length."""
    ss = qc.method1_state_space(P)
    x0 = np.array([0.01, -0.002, 0.1, -0.5])
    u = np.array([350.0, 0.015])
    equal = DiscreteLTI(ss, x0)
    for _ in range(10):
        equal.step(u, 1e-3)
    uneven = DiscreteLTI(ss, x0)
    for dt in (0.25e-3, 1.75e-3, 3e-3, 0.5e-3, 4.5e-3):
        uneven.step(u, dt)
    np.testing.assert_allclose(uneven.state, equal.state, rtol=1e-11, atol=1e-15)


def test_zoh_cache_reuses_and_evicts() -> None:
    ss = qc.method1_state_space(P)
    cache = ZohCache(ss.A, ss.B, maxsize=2)
    first = cache.get(1e-3)
    assert cache.get(1e-3) is first
    cache.get(2e-3)
    cache.get(3e-3)
    assert len(cache) == 2
    assert cache.get(1e-3) is not first  # evicted and recomputed
    np.testing.assert_array_equal(cache.get(1e-3)[0], first[0])


@pytest.mark.parametrize("dt", [0.0, -1e-3, np.inf, np.nan])
def test_zoh_rejects_bad_dt(dt: float) -> None:
    ss = qc.method1_state_space(P)
    with pytest.raises(ValueError, match="dt"):
        zoh(ss.A, ss.B, dt)


def test_state_space_rejects_inconsistent_shapes() -> None:
    with pytest.raises(ValueError, match="B must have shape"):
        StateSpace(np.eye(2), np.zeros((3, 1)), np.eye(2), np.zeros((2, 1)), ("a", "b"), ("u",), ("a", "b"))


def test_stepper_rejects_wrong_input_length() -> None:
    stepper = qc.make_method1_stepper(P)
    with pytest.raises(ValueError, match="input must have 2 entries"):
        stepper.step([1.0, 2.0, 3.0], 1e-3)


# ----------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("field", ["m_s", "m_us", "K_c", "K_t"])
@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan])
def test_params_validation_names_field(field: str, bad: float) -> None:
    with pytest.raises(ValueError, match=f"QuarterCarParams.{field}"):
        qc.QuarterCarParams(**{field: bad})


def test_negative_damping_rejected() -> None:
    with pytest.raises(ValueError, match="K_d"):
        qc.QuarterCarParams(K_d=-1.0)


# ----------------------------------------------------------------------------- Method 1 vs 2
def test_method2_assembles_to_method1() -> None:
    """Closing the Fig. 4.3 loop algebraically reproduces Method 1's A and B exactly."""
    m1 = qc.method1_state_space(P)
    s, u = qc.method2_state_spaces(P)
    # Method 1 ordering [Z_s, Z_us, Zdot_s, Zdot_us]; sprung [Z_s, Zdot_s]; unsprung [Z_us, Zdot_us]
    A = np.zeros((4, 4))
    B = np.zeros((4, 2))
    i_s, i_u = [0, 2], [1, 3]
    A[np.ix_(i_s, i_s)] = s.A
    A[np.ix_(i_s, i_u)] = s.B[:, 1:3]
    A[np.ix_(i_u, i_u)] = u.A
    A[np.ix_(i_u, [0])] = u.B[:, [1]]
    B[i_s, 0] = s.B[:, 0]
    B[i_u, 0] = u.B[:, 0]
    B[i_u, 1] = u.B[:, 2]
    np.testing.assert_allclose(A, m1.A, rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, m1.B, rtol=0, atol=1e-15)


def test_method1_and_method2_trajectories_agree_on_bump() -> None:
    """Method 2's two systems integrated together in continuous time equal Method 1 (1e-9)."""
    m1 = qc.method1_state_space(P)
    s, u = qc.method2_state_spaces(P)
    i_v = m1.output_index("v_rel")

    def rhs1(t: float, x: np.ndarray) -> np.ndarray:
        F = nonlinear_damper(x[2] - x[3])
        return m1.derivative(x, [F, BUMP.height(t)])

    def rhs2(t: float, x: np.ndarray) -> np.ndarray:
        xs, xu = x[:2], x[2:]
        F = nonlinear_damper(s.output(xs, [0.0, xu[0], xu[1]])[s.output_index("v_rel")])
        return np.concatenate([s.derivative(xs, [F, xu[0], xu[1]]), u.derivative(xu, [F, xs[0], BUMP.height(t)])])

    t_eval = np.linspace(0.0, T_END, 601)
    kw = dict(method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_eval, max_step=2e-3)
    y1 = solve_ivp(rhs1, (0.0, T_END), np.zeros(4), **kw).y
    y2 = solve_ivp(rhs2, (0.0, T_END), np.zeros(4), **kw).y
    y2 = y2[[0, 2, 1, 3]]  # -> Method 1 ordering
    assert np.max(np.abs(y1[0])) > 0.015  # the bump really moved the body
    for k in range(4):
        assert rel_err(y2[k], y1[k]) < 1e-9, m1.state_names[k]
    # outputs too: v_rel from both formulations
    v1 = (m1.C @ y1)[i_v]
    assert rel_err(y2[2] - y2[3], v1) < 1e-9


def test_sprung_subsystem_alone_is_harmonic_about_wheel_position() -> None:
    """With Z_us held at c and F_d = 0: Z_s = c + (Z_s0 - c) cos(w t), w^2 = K_c/m_s."""
    sprung = qc.make_sprung_stepper(P)
    sprung.state = [0.01, 0.0]
    c = -0.004
    w = np.sqrt(P.K_c / P.m_s)
    t = 0.0
    for _ in range(250):
        y = sprung.step([0.0, c, 0.0], 1e-3)
        t += 1e-3
    assert y[0] == pytest.approx(c + (0.01 - c) * np.cos(w * t), abs=1e-12)
    assert y[sprung.system.output_index("x_rel")] == pytest.approx(y[0] - c, abs=1e-15)
    assert y[sprung.system.output_index("Zdd_s")] == pytest.approx(-(w**2) * (y[0] - c), rel=1e-9)


def test_unsprung_subsystem_alone_settles_to_force_balance() -> None:
    """Constant F_d, Z_s, Z_r: oscillation about (K_c Z_s + F_d + K_t Z_r)/(K_c + K_t)."""
    wheel = qc.make_unsprung_stepper(P)
    F, zs, zr = 120.0, 0.01, 0.02
    z_eq = (P.K_c * zs + F + P.K_t * zr) / (P.K_c + P.K_t)
    w = np.sqrt((P.K_c + P.K_t) / P.m_us)
    t_end = 0.123
    y = wheel.step([F, zs, zr], t_end)
    assert y[0] == pytest.approx(z_eq * (1.0 - np.cos(w * t_end)), abs=1e-13)
    assert y[2] == pytest.approx(-(w**2) * (y[0] - z_eq), rel=1e-9)


# ----------------------------------------------------------------------------- statics, modes
def test_static_equilibrium_matches_hand_calculation() -> None:
    eq = qc.static_equilibrium(P)
    assert eq.spring_compression == pytest.approx(P.m_s * P.g / P.K_c, rel=1e-12)
    assert eq.tyre_compression == pytest.approx((P.m_s + P.m_us) * P.g / P.K_t, rel=1e-12)
    assert eq.spring_force == pytest.approx(P.m_s * P.g, rel=1e-12)
    assert eq.tyre_load == pytest.approx((P.m_s + P.m_us) * P.g, rel=1e-12)
    assert eq.Z_s_abs < eq.Z_us_abs < 0.0


def test_natural_frequencies_match_characteristic_polynomial() -> None:
    """det(K - w^2 M) = 0: m_s m_us w^4 - (K_c m_us + (K_c + K_t) m_s) w^2 + K_c K_t = 0."""
    coeffs = [P.m_s * P.m_us, -(P.K_c * P.m_us + (P.K_c + P.K_t) * P.m_s), P.K_c * P.K_t]
    w = np.sqrt(np.sort(np.roots(coeffs).real))
    np.testing.assert_allclose(qc.natural_frequencies_hz(P), w / (2 * np.pi), rtol=1e-12)
    # plausible body and wheel-hop frequencies for a saloon corner
    f = qc.natural_frequencies_hz(P)
    assert 1.0 < f[0] < 2.5 and 12.0 < f[1] < 20.0


def test_free_vibration_in_a_mode_oscillates_at_its_frequency() -> None:
    """Undamped Method 1 started in a mode shape stays in it: x(t) = shape cos(w t)."""
    omega, shapes = qc.mode_shapes(P)
    stepper = qc.make_method1_stepper(P)
    for k in range(2):
        x0 = np.concatenate([shapes[:, k] * 0.01 / np.max(np.abs(shapes[:, k])), [0.0, 0.0]])
        stepper.state = x0
        t = 0.0
        for dt in (0.0137, 0.2, 0.0551):
            stepper.step([0.0, 0.0], dt)
            t += dt
            np.testing.assert_allclose(stepper.state[:2], x0[:2] * np.cos(omega[k] * t), rtol=0, atol=1e-12)


def test_energy_balance_with_nonlinear_damper() -> None:
    """E(t) - E(0) = road work - damper dissipation (dE/dt = -F_d v_rel - K_t (Z_us - Z_r) Zr')."""
    m1 = qc.method1_state_space(P)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = y[:4]
        zr = BUMP.height(t)
        F = nonlinear_damper(x[2] - x[3])
        return np.concatenate([m1.derivative(x, [F, zr]), [F * (x[2] - x[3]), -P.K_t * (x[1] - zr) * BUMP.rate(t)]])

    t_eval = np.linspace(0.0, T_END, 301)
    sol = solve_ivp(
        rhs, (0.0, T_END), np.zeros(6), method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t_eval, max_step=2e-3
    )
    E = qc.mechanical_energy(P, sol.y[:4], BUMP.height(sol.t))
    diss, road = sol.y[4], sol.y[5]
    assert road[-1] > 1.0 and diss[-1] > 0.5 * road[-1]
    np.testing.assert_allclose(E, road - diss, rtol=0, atol=1e-8 * road.max())


# ----------------------------------------------------------------------------- property tests
finite = st.floats(min_value=-1e7, max_value=1e7, allow_nan=False, allow_infinity=False)


#: Relative rounding allowed in a few exact ZOH steps: expm/ZOH of ||A dt|| <= ~4 is accurate to
#: ~1e-14 relative (Pade with scaling and squaring), times the sums of a matrix-vector product.
STEP_RTOL = 1e-9


@settings(max_examples=60, deadline=None)
@given(
    F=finite,
    zr=st.floats(-1.0, 1.0),
    dt=st.floats(1e-6, 0.05),
    x0=st.lists(st.floats(-1e3, 1e3), min_size=4, max_size=4),
)
def test_steps_with_a_held_damper_force_balance_energy(F: float, zr: float, dt: float, x0: list[float]) -> None:
    """Eqs. 4.1-4.2 with F_d and Z_r held over each step: the tyre and spring are conservative and
    the damper force does work -F_d * (change of x_rel) (its power is -F_d v_rel), so the
    mechanical energy about Z_r changes by exactly that in every exact ZOH step, any dt."""
    m1 = qc.make_method1_stepper(P)
    m1.state = x0
    for _ in range(3):
        x_a = m1.state
        m1.step([F, zr], dt)
        x_b = m1.state
        e_a, e_b = qc.mechanical_energy(P, x_a, zr), qc.mechanical_energy(P, x_b, zr)
        work = -F * ((x_b[0] - x_b[1]) - (x_a[0] - x_a[1]))
        scale = e_a + e_b + abs(work) + abs(F) * (abs(x_a[0] - x_a[1]) + abs(x_b[0] - x_b[1]))
        assert abs((e_b - e_a) - work) <= STEP_RTOL * scale + 1e-300, (e_a, e_b, work)


@settings(max_examples=60, deadline=None)
@given(F=finite, zr=st.floats(-1.0, 1.0), dt=st.floats(1e-6, 0.05))
def test_static_equilibrium_is_a_fixed_point_of_both_methods(F: float, zr: float, dt: float) -> None:
    """With F_d and Z_r held, Eqs. 4.1-4.2 rest at Z_us = Z_r, Z_s = Z_r - F_d / K_c: Method 1
    and both Method 2 subsystems (fed each other's equilibrium values) stay there for any dt."""
    zs, zus = zr - F / P.K_c, zr
    scale = abs(zs) + abs(zus) + 1e-12
    w_max = float(np.max(qc.natural_frequencies_hz(P))) * 2 * np.pi
    m1 = qc.make_method1_stepper(P)
    m1.state = [zs, zus, 0.0, 0.0]
    sprung, wheel = qc.make_sprung_stepper(P), qc.make_unsprung_stepper(P)
    sprung.state, wheel.state = [zs, 0.0], [zus, 0.0]
    for _ in range(3):
        m1.step([F, zr], dt)
        sprung.step([F, zus, 0.0], dt)
        wheel.step([F, zs, zr], dt)
        for got, want in ((m1.state, [zs, zus, 0.0, 0.0]), (sprung.state, [zs, 0.0]), (wheel.state, [zus, 0.0])):
            n = len(want) // 2
            np.testing.assert_allclose(got[:n], want[:n], rtol=0, atol=STEP_RTOL * scale)
            np.testing.assert_allclose(got[n:], want[n:], rtol=0, atol=STEP_RTOL * scale * w_max)


def test_nonfinite_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="finite"):
        qc.make_method1_stepper(P).step([np.nan, 0.0], 1e-3)
