"""Seven-DoF full car (thesis Section 4.3): Method 1 = Method 2, statics, sign conventions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from mr_cosim.components.road.profiles import StepBump
from mr_cosim.components.vehicle import full_car as fc
from mr_cosim.components.vehicle import quarter_car as qc

P = fc.FullCarParams()
M = fc.full_car_matrices(P)
SPEED = 13.4112  # 30 mph [m/s]
FRONT = StepBump(height_m=0.02, start_s=0.05, rise_time_s=0.037)
REAR = StepBump(height_m=0.02, start_s=0.05 + P.wheelbase / SPEED, rise_time_s=0.037)
LEFT_ONLY = np.array([1.0, 0.3, 1.0, 0.3])  # uneven left/right bump heights excite roll
T_END = 0.6


def road(t: float) -> np.ndarray:
    return LEFT_ONLY * np.array([FRONT.height(t), FRONT.height(t), REAR.height(t), REAR.height(t)])


def road_rate(t: float) -> np.ndarray:
    return LEFT_ONLY * np.array([FRONT.rate(t), FRONT.rate(t), REAR.rate(t), REAR.rate(t)])


def damper(v_rel: np.ndarray) -> np.ndarray:
    """Smooth nonlinear dissipative damper law per corner [N]."""
    return P.K_d * v_rel + 400.0 * np.tanh(v_rel / 0.02)


def rel_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ----------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    "field,bad",
    [
        ("M_b", 0.0),
        ("J_pitch", -5.0),
        ("J_roll", np.nan),
        ("l_f", 0.0),
        ("m_w", [35, 35, 0, 32]),
        ("K_c", [1, 2, 3]),
        ("h_c", -0.65),
        ("K_t", np.inf),
    ],
)
def test_params_validation_names_field(field: str, bad: object) -> None:
    with pytest.raises(ValueError, match=f"FullCarParams.{field}"):
        fc.FullCarParams(**{field: bad})


def test_table_8_2_defaults() -> None:
    assert P.M_b == 1880.0 and P.J_pitch == 2100.0 and P.J_roll == 680.0
    np.testing.assert_array_equal(P.m_w, [35, 35, 32, 32])
    np.testing.assert_array_equal(P.K_c, [130e3, 130e3, 123e3, 123e3])
    np.testing.assert_array_equal(P.h_c, 0.65)
    assert P.wheelbase == pytest.approx(2.70)


# ----------------------------------------------------------------------------- Method 1 vs 2
def method1_rhs(t: float, x: np.ndarray, ss: fc.StateSpace) -> np.ndarray:
    v_rel = (M.T_d.T @ x[3:6]) - M.H_d @ x[10:14]
    return ss.derivative(x, np.concatenate([damper(v_rel), road(t)]))


def method2_rhs(t: float, x: np.ndarray, body: fc.StateSpace, wheels: tuple[fc.StateSpace, ...]) -> np.ndarray:
    xb = x[:6]
    xw = x[6:].reshape(4, 2)  # per corner [Z_w, Zdot_w]
    probe = body.output(xb, np.concatenate([np.zeros(4), xw[:, 0], xw[:, 1]]))
    v_rel = probe[[body.output_index(f"v_rel_{c}") for c in fc.CORNERS]]
    z_corner = probe[[body.output_index(f"z_corner_{c}") for c in fc.CORNERS]]
    F = damper(v_rel)
    zr = road(t)
    dxb = body.derivative(xb, np.concatenate([F, xw[:, 0], xw[:, 1]]))
    dxw = [wheels[i].derivative(xw[i], [F[i], z_corner[i], zr[i]]) for i in range(4)]
    return np.concatenate([dxb, np.concatenate(dxw)])


def test_method1_and_method2_trajectories_agree_on_bump() -> None:
    ss = fc.method1_state_space(P)
    body, wheels = fc.body_state_space(P), fc.wheel_state_spaces(P)
    t_eval = np.linspace(0.0, T_END, 301)
    kw = dict(method="DOP853", rtol=1e-12, atol=1e-14, t_eval=t_eval, max_step=2e-3)
    y1 = solve_ivp(method1_rhs, (0.0, T_END), np.zeros(14), args=(ss,), **kw).y
    y2 = solve_ivp(method2_rhs, (0.0, T_END), np.zeros(14), args=(body, wheels), **kw).y
    # Method 2 ordering: body 6, then per corner (Z_w, Zdot_w) -> Method 1 ordering
    order = list(range(6)) + [6, 8, 10, 12] + [7, 9, 11, 13]
    y2 = y2[order]
    assert np.max(np.abs(y1[2])) > 1e-3  # roll was excited
    for k in range(14):
        assert rel_err(y2[k], y1[k]) < 1e-9, ss.state_names[k]


def test_wheel_subsystem_is_the_quarter_car_unsprung_system() -> None:
    """Full-car wheel i = quarter-car unsprung system with K_c -> h_c^2 K_c, ratio h_d."""
    wheels = fc.wheel_state_spaces(P)
    for i, w in enumerate(wheels):
        ref = qc.unsprung_state_space(P.m_w[i], P.h_c[i] ** 2 * P.K_c[i], P.K_t[i], P.h_d[i])
        for name in "ABCD":
            np.testing.assert_array_equal(getattr(w, name), getattr(ref, name))
        assert w.input_names == qc.UNSPRUNG_INPUTS
    # the Method 1 wheel rows equal the wheel subsystem fed with z_corner = T_G^T q
    ss = fc.method1_state_space(P)
    rng = np.random.default_rng(0)
    x = rng.normal(size=14) * 0.01
    u = rng.normal(size=8) * np.r_[np.full(4, 500.0), np.full(4, 0.01)]
    acc_w = ss.derivative(x, u)[10:14]
    z_corner = M.T_G.T @ x[0:3]
    for i in range(4):
        acc = wheels[i].derivative([x[6 + i], x[10 + i]], [u[i], z_corner[i], u[4 + i]])[1]
        assert acc == pytest.approx(acc_w[i], rel=1e-12, abs=1e-9)


def test_full_car_with_unit_ratios_and_one_corner_reduces_to_quarter_car_wheel() -> None:
    """h_c = h_d = 1: the spring/damper act fully at the corner (wheel eq. = Eq. 4.2)."""
    p1 = fc.FullCarParams(h_c=1.0, h_d=1.0)
    ss = fc.method1_state_space(p1)
    q = qc.QuarterCarParams(m_us=35.0, K_c=130e3, K_t=270e3)
    x = np.zeros(14)
    x[0], x[6] = 0.01, 0.002  # body heave, FL wheel
    u = np.zeros(8)
    u[0], u[4] = 250.0, 0.005
    zdd = ss.derivative(x, u)[10]
    zdd_q = qc.method1_state_space(q).derivative([0.01, 0.002, 0, 0], [250.0, 0.005])[3]
    assert zdd == pytest.approx(zdd_q, rel=1e-12)


# ----------------------------------------------------------------------------- statics
def test_static_equilibrium_balances_weight_and_moments() -> None:
    eq = fc.static_equilibrium(P)
    weight = (P.M_b + P.m_w.sum()) * P.g
    assert eq.tyre_load.sum() == pytest.approx(weight, rel=1e-12)
    assert np.all(eq.tyre_load > 0)
    # body free body: suspension forces on the body balance its weight and have no moment
    F_w = M.H_c @ eq.spring_force  # wheel forces of Eq. 4.12 (static: F_d = 0)
    np.testing.assert_allclose(-M.T_G @ F_w, [P.M_b * P.g, 0.0, 0.0], rtol=0, atol=1e-8)
    # symmetric left/right: no roll, equal left/right loads; front carries more (l_f < l_r)
    assert abs(eq.q_abs[2]) < 1e-15
    assert eq.tyre_load[0] == pytest.approx(eq.tyre_load[1], rel=1e-12)
    assert eq.tyre_load[0] > eq.tyre_load[2]


@pytest.mark.parametrize("q_target", [(0.01, 0.0, 0.0), (0.0, 0.004, 0.0), (0.0, 0.0, -0.006), (-0.005, -0.002, 0.003)])
def test_rigid_body_road_moves_body_as_documented(q_target: tuple[float, float, float]) -> None:
    """Road heights T_G^T q (a rigid tilt of the ground) give body pose q, no spring load."""
    q_target = np.asarray(q_target)
    z_r = M.T_G.T @ q_target
    q, zw = fc.static_response(P, Z_r=z_r)
    np.testing.assert_allclose(q, q_target, rtol=1e-10, atol=1e-15)
    np.testing.assert_allclose(zw, z_r, rtol=1e-10, atol=1e-15)


def test_pure_heave_pitch_roll_loads_follow_sign_convention() -> None:
    sym = fc.FullCarParams(l_f=1.35, l_r=1.35, m_w=35.0, K_c=130e3)
    # pure heave: upward force at the centre of mass of a symmetric car lifts it evenly
    q, zw = fc.static_response(sym, body_load=(1000.0, 0.0, 0.0))
    assert q[0] > 0 and abs(q[1]) < 1e-15 and abs(q[2]) < 1e-15
    assert np.all(zw > 0)
    # pure pitch moment > 0: phi > 0, nose down (front corners down, rear corners up)
    q, zw = fc.static_response(sym, body_load=(0.0, 500.0, 0.0))
    corner = fc.full_car_matrices(sym).T_G.T @ q
    assert q[1] > 0 and abs(q[0]) < 1e-15 and abs(q[2]) < 1e-15
    assert corner[0] < 0 and corner[1] < 0 and corner[2] > 0 and corner[3] > 0
    # pure roll moment > 0: theta > 0, left side up
    q, zw = fc.static_response(sym, body_load=(0.0, 0.0, 500.0))
    corner = fc.full_car_matrices(sym).T_G.T @ q
    assert q[2] > 0 and abs(q[0]) < 1e-15 and abs(q[1]) < 1e-15
    assert corner[0] > 0 and corner[2] > 0 and corner[1] < 0 and corner[3] < 0
    # the default car (l_f != l_r): a heave force at the centre of mass also pitches it,
    # but being left/right symmetric it never rolls
    q, _ = fc.static_response(P, body_load=(1000.0, 0.0, 0.0))
    assert q[0] > 0 and abs(q[1]) > 1e-6 and abs(q[2]) < 1e-15


def test_front_left_bump_pitches_nose_up_and_rolls_left_up() -> None:
    ss = fc.method1_state_space(P)
    stepper = fc.make_method1_stepper(P)
    u = np.zeros(8)
    u[4] = 0.01  # FL road raised by 1 cm, dampers inactive
    for _ in range(40):
        y = stepper.step(u, 1e-3)
    assert y[ss.output_index("phi")] < 0  # front up = nose up = negative pitch
    assert y[ss.output_index("theta")] > 0  # left up = positive roll
    assert y[ss.output_index("Z_b")] > 0


# ----------------------------------------------------------------------------- modes
def test_natural_frequencies_match_state_matrix_eigenvalues() -> None:
    ss = fc.method1_state_space(P)
    f_A = np.sort(np.abs(np.linalg.eigvals(ss.A).imag))[::2] / (2 * np.pi)
    np.testing.assert_allclose(fc.natural_frequencies_hz(P), f_A, rtol=1e-9)


def test_mode_free_vibration_from_zoh_stepping() -> None:
    """A mode shape started at rest evolves as shape * cos(w t) (undamped)."""
    from scipy.linalg import eigh

    w2, v = eigh(fc.stiffness_matrix(P), fc.mass_matrix(P))
    stepper = fc.make_method1_stepper(P)
    for k in (0, 1, 2, 6):
        shape = v[:, k] / np.max(np.abs(v[:, k])) * 0.01
        x0 = np.concatenate([shape[:3], np.zeros(3), shape[3:], np.zeros(4)])
        stepper.state = x0
        t = 0.0
        for dt in (0.031, 0.4):
            stepper.step(np.zeros(8), dt)
            t += dt
        pos = stepper.state[np.r_[0:3, 6:10]]
        np.testing.assert_allclose(pos, shape * np.cos(np.sqrt(w2[k]) * t), rtol=0, atol=1e-12)


def test_energy_balance_with_nonlinear_dampers() -> None:
    ss = fc.method1_state_space(P)

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x = y[:14]
        v_rel = (M.T_d.T @ x[3:6]) - M.H_d @ x[10:14]
        F = damper(v_rel)
        zr = road(t)
        dx = ss.derivative(x, np.concatenate([F, zr]))
        return np.concatenate([dx, [F @ v_rel, -(M.K_t @ (x[6:10] - zr)) @ road_rate(t)]])

    t_eval = np.linspace(0.0, T_END, 201)
    sol = solve_ivp(
        rhs, (0.0, T_END), np.zeros(16), method="DOP853", rtol=1e-11, atol=1e-14, t_eval=t_eval, max_step=2e-3
    )
    E = fc.mechanical_energy(P, sol.y[:14], np.array([road(t) for t in sol.t]).T)
    diss, work = sol.y[14], sol.y[15]
    assert work.max() > 1.0 and diss[-1] > 0
    np.testing.assert_allclose(E, work - diss, rtol=0, atol=1e-8 * work.max())


# ----------------------------------------------------------------------------- property tests
#: Relative rounding allowed in a few exact ZOH steps (expm/ZOH accurate to ~1e-14 relative,
#: the equilibrium solve to cond(A) * eps ~ 1e-12 for these matrices).
STEP_RTOL = 1e-9
FORCES = st.lists(st.floats(-1e7, 1e7), min_size=4, max_size=4)
ROADS = st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4)


def _x_rel(x: np.ndarray) -> np.ndarray:
    """Damper deflections of Method 1 states (v_rel = T_d^T qdot - H_d Zdot_w integrated)."""
    return M.T_d.T @ x[0:3] - M.H_d @ x[6:10]


@settings(max_examples=40, deadline=None)
@given(F=FORCES, zr=ROADS, dt=st.floats(1e-6, 0.05), x0=st.lists(st.floats(-10.0, 10.0), min_size=14, max_size=14))
def test_full_car_steps_with_held_damper_forces_balance_energy(F, zr, dt, x0) -> None:
    """Eqs. 4.25-4.26 with F_d and Z_r held over each step: the damper forces do work
    -F_d . (change of x_rel), the springs and tyres are conservative, so the mechanical energy
    about Z_r changes by exactly that in every exact ZOH step."""
    F, zr = np.asarray(F), np.asarray(zr)
    m1 = fc.make_method1_stepper(P)
    m1.state = x0
    for _ in range(3):
        x_a = m1.state
        m1.step(np.concatenate([F, zr]), dt)
        x_b = m1.state
        e_a, e_b = fc.mechanical_energy(P, x_a, zr), fc.mechanical_energy(P, x_b, zr)
        work = -F @ (_x_rel(x_b) - _x_rel(x_a))
        scale = e_a + e_b + abs(work) + np.abs(F) @ (np.abs(_x_rel(x_a)) + np.abs(_x_rel(x_b)))
        assert abs((e_b - e_a) - work) <= STEP_RTOL * scale + 1e-300, (e_a, e_b, work)


@settings(max_examples=40, deadline=None)
@given(F=FORCES, zr=ROADS, dt=st.floats(1e-6, 0.05))
def test_full_car_static_equilibrium_is_a_fixed_point_of_both_methods(F, zr, dt) -> None:
    """With F_d and Z_r held, the rest state of Method 1 (A x + B u = 0) stays put for any dt,
    and so do the body and the four wheel subsystems of Method 2 fed each other's rest values."""
    F, zr = np.asarray(F), np.asarray(zr)
    u = np.concatenate([F, zr])
    m1 = fc.make_method1_stepper(P)
    x_eq = -np.linalg.solve(m1.system.A, m1.system.B @ u)
    scale = float(np.max(np.abs(x_eq[:10]))) + 1e-12
    w_max = float(np.max(fc.natural_frequencies_hz(P))) * 2 * np.pi
    np.testing.assert_allclose(x_eq[np.r_[3:6, 10:14]], 0.0, atol=STEP_RTOL * scale * w_max)
    m1.state = x_eq
    y = m1.step(u, dt)
    z_corner = y[[m1.system.output_index(f"z_corner_{c}") for c in fc.CORNERS]]
    body, wheels = fc.make_body_stepper(P), fc.make_wheel_steppers(P)
    body.state = x_eq[0:6]
    zw = x_eq[6:10]
    for i, w in enumerate(wheels):
        w.state = [zw[i], 0.0]
    for _ in range(3):
        m1.step(u, dt)
        body.step(np.concatenate([F, zw, np.zeros(4)]), dt)
        for i, w in enumerate(wheels):
            w.step([F[i], z_corner[i], zr[i]], dt)
        states = [
            (m1.state[np.r_[0:3, 6:10]], x_eq[np.r_[0:3, 6:10]], m1.state[np.r_[3:6, 10:14]]),
            (body.state[:3], x_eq[0:3], body.state[3:]),
        ]
        states += [(w.state[:1], zw[i : i + 1], w.state[1:]) for i, w in enumerate(wheels)]
        for pos, want, vel in states:
            np.testing.assert_allclose(pos, want, rtol=0, atol=STEP_RTOL * scale)
            np.testing.assert_allclose(vel, 0.0, rtol=0, atol=STEP_RTOL * scale * w_max)
