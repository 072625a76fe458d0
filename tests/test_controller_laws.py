"""Unit tests of the control laws (components/control/classical) on hand-made signals."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mr_cosim.components.control.classical import (
    PID,
    AdaptiveCascadePID,
    AdaptiveGains,
    AdaptivePID,
    ForceToCurrent,
    FullCarPID,
    HardCurrentLimitWarning,
    HookController,
    MRPassive,
    PIDLoop,
    hook_force_demand,
)
from mr_cosim.components.vehicle.full_car import CORNERS
from mr_cosim.datafiles import default_damper_table


@pytest.fixture(scope="module")
def mapper() -> ForceToCurrent:
    return ForceToCurrent("modNVEP", default_damper_table("modNVEP"))


# ----------------------------------------------------------------------------- MRPassive
def test_mrpassive_soft_and_hard_currents_and_30s_flag():
    soft, hard = MRPassive.soft(), MRPassive.hard()
    assert soft.step(None, 1e-2) == 0.0 and hard.step(None, 1e-2) == 1.0
    hard = MRPassive.hard()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(59):  # 29.5 s: within the limit
            hard.step(None, 0.5)
        assert not hard.limit_exceeded
        for _ in range(4):  # 31.5 s
            hard.step(None, 0.5)
    assert hard.limit_exceeded and math.isclose(hard.time_at_high_current_s, 31.5)
    assert sum(issubclass(w.category, HardCurrentLimitWarning) for w in caught) == 1  # warned once
    for _ in range(100):
        soft.step(None, 0.5)
    assert not soft.limit_exceeded
    clone = MRPassive.hard()
    clone.set_state(hard.get_state())
    assert clone.limit_exceeded and clone.get_state() == hard.get_state()
    with pytest.raises(ValueError, match="current_A"):
        MRPassive(1.5)


# ----------------------------------------------------------------------------- force -> current
@settings(max_examples=40, deadline=None)
@given(x=st.floats(-0.03, 0.03), v=st.floats(0.02, 1.0), frac=st.floats(0.02, 0.98), sign=st.sampled_from([-1.0, 1.0]))
def test_force_to_current_inverts_the_damper_model(mapper, x, v, frac, sign):
    v = sign * v
    lo, hi = mapper.force_band(x, v)
    demand = lo + frac * (hi - lo)
    i = mapper.current(demand, x, v)
    assert 0.0 <= i <= 1.1
    assert mapper.force(x, v, i) == pytest.approx(demand, rel=1e-4, abs=1e-2)


def test_force_to_current_bounds_and_non_dissipative_demands(mapper):
    lo, hi = mapper.force_band(0.0, 0.3)
    assert mapper.current(hi * 2, 0.0, 0.3) == 1.1
    assert mapper.current(lo * 0.5, 0.0, 0.3) == 0.0
    assert mapper.current(-500.0, 0.0, 0.3) == 0.0  # pushes against the motion: not dissipative
    currents = [mapper.current(f, 0.0, -0.2) for f in np.linspace(-200, -2000, 10)]
    assert np.all(np.diff(currents) >= 0.0)  # larger resisting demand -> more current
    with pytest.raises(ValueError, match="memoryless"):
        ForceToCurrent("BoucWen", default_damper_table("BoucWen"))
    with pytest.raises(ValueError, match="force_N"):
        mapper.current(math.nan, 0.0, 0.1)


# ----------------------------------------------------------------------------- skyhook family
KW = dict(c_sky=2000.0, c_gnd=1500.0, c_min=100.0, mu=0.3)


def test_skyhook_switching_eq_2_2():
    # Zdot_s * v_rel > 0 -> K_sky; <= 0 -> K_min (on/off: F = K v_rel)
    assert hook_force_demand("skyhook", "on_off", 0.2, -0.1, 0.3, **KW) == pytest.approx(2000.0 * 0.3)
    assert hook_force_demand("skyhook", "on_off", -0.2, 0.5, 0.3, **KW) == pytest.approx(100.0 * 0.3)
    assert hook_force_demand("skyhook", "on_off", 0.0, -0.3, 0.3, **KW) == pytest.approx(100.0 * 0.3)
    # continuous: the ideal sky force c_sky Zdot_s while on
    assert hook_force_demand("skyhook", "continuous", 0.2, -0.1, 0.3, **KW) == pytest.approx(2000.0 * 0.2)
    assert hook_force_demand("skyhook", "continuous", -0.2, -0.5, -0.3, **KW) == pytest.approx(2000.0 * -0.2)


def test_groundhook_switching_eq_2_3():
    # -Zdot_us * v_rel > 0 -> K_gnd
    assert hook_force_demand("groundhook", "on_off", 0.0, -0.2, 0.2, **KW) == pytest.approx(1500.0 * 0.2)
    assert hook_force_demand("groundhook", "on_off", 0.0, 0.2, 0.2, **KW) == pytest.approx(100.0 * 0.2)
    assert hook_force_demand("groundhook", "continuous", 0.0, -0.2, 0.1, **KW) == pytest.approx(1500.0 * 0.2)


@settings(max_examples=60, deadline=None)
@given(zs=st.floats(-1, 1), zus=st.floats(-1, 1), variant=st.sampled_from(["on_off", "continuous"]))
def test_hybrid_eq_2_4_limits_and_blend(zs, zus, variant):
    v = zs - zus
    kw = dict(KW)
    sky = hook_force_demand("skyhook", variant, zs, zus, v, **kw)
    gnd = hook_force_demand("groundhook", variant, zs, zus, v, **kw)
    assert hook_force_demand("hybrid", variant, zs, zus, v, **{**kw, "mu": 1.0}) == pytest.approx(sky)
    assert hook_force_demand("hybrid", variant, zs, zus, v, **{**kw, "mu": 0.0}) == pytest.approx(gnd)
    hyb = hook_force_demand("hybrid", variant, zs, zus, v, **kw)
    assert hyb * v >= 0.0  # always dissipative
    if variant == "on_off" and zs * v > 0 and -zus * v > 0:  # both on: K_hyb (Eq. 2.4)
        assert hyb == pytest.approx((0.3 * 2000.0 + 0.7 * 1500.0) * v)


def test_hook_controller_maps_demand_to_current(mapper):
    sky = HookController(mapper, "skyhook", "on_off", c_sky=2500.0)
    on = {"Zdot_s": 0.2, "Zdot_us": -0.1, "x_rel": 0.0, "v_rel": 0.3}
    off = {"Zdot_s": -0.2, "Zdot_us": -0.5, "x_rel": 0.0, "v_rel": 0.3}
    i_on = sky.step(on, 0.01)
    assert mapper.force(0.0, 0.3, i_on) == pytest.approx(2500.0 * 0.3, rel=1e-4)
    assert sky.step(off, 0.01) == 0.0
    assert sky.step({**on, "v_rel": 0.0}, 0.01) == 0.0  # no motion: no demand, lowest current
    huge = HookController(mapper, "skyhook", "on_off", c_sky=1e6)
    assert huge.step(on, 0.01) == 1.1
    with pytest.raises(ValueError, match="Zdot_us"):
        sky.step({"Zdot_s": 0.1, "x_rel": 0.0, "v_rel": 0.1}, 0.01)
    with pytest.raises(ValueError, match="mu"):
        HookController(mapper, "hybrid", mu=1.5)


# ----------------------------------------------------------------------------- PID
def test_pid_sign_and_saturation():
    pid = PID(kp=0.5, ki=0.0, kd=0.0)
    assert pid.step({"Zdd_s": 1.0}, 0.01) == 0.0  # e = -1 -> u = -0.5 -> clipped to 0 A
    assert pid.step({"Zdd_s": -1.0}, 0.01) == pytest.approx(0.5)  # e = +1
    assert pid.step({"Zdd_s": -10.0}, 0.01) == 1.1  # saturated at 1.1 A


def test_pid_integral_anti_windup_by_clamping():
    clamped = PID(kp=0.0, ki=1.0, kd=0.0)
    free = PIDLoop(limits=None)
    for _ in range(300):  # e = +2 for 3 s: the integral would reach 6 A
        u = clamped.step({"Zdd_s": -2.0}, 0.01)
        out = free.evaluate(0.0, -2.0, 0.0, 0.0)
        free.advance(out, -2.0, 1.0, 0.01)
    assert u == 1.1
    # frozen once the command saturates: at most one step (K_I e dt = 0.02 A) beyond 1.1 A
    assert 1.1 - 1e-12 <= clamped.get_state()["integral"] <= 1.12 + 1e-12
    assert free.integral == pytest.approx(6.0)
    # error reverses: the clamped controller leaves saturation within a few samples
    n_leave = next(k for k in range(100) if clamped.step({"Zdd_s": 2.0}, 0.01) < 1.1)
    assert n_leave <= 2


def test_pid_derivative_on_filtered_measurement():
    pid = PID(kp=0.0, ki=0.0, kd=-0.1, tf_s=0.02)  # D = +0.1 * d(pv)/dt: visible while ramping up
    assert pid.step({"Zdd_s": 5.0}, 0.01) == 0.0  # first sample: filter primed, no kick
    rate = 2.0  # m/s^3
    t, u = 0.0, 0.0
    for _ in range(100):
        t += 0.01
        u = pid.step({"Zdd_s": 5.0 + rate * t}, 0.01)
    # ZOH-sampled ramp through s/(Tf s + 1): steady state approaches the slope
    assert u == pytest.approx(0.1 * rate, rel=0.3)
    assert u > 0.0


def test_pid_is_exact_for_any_step_with_held_inputs():
    a, b = PID(kp=0.1, ki=0.4, kd=0.02), PID(kp=0.1, ki=0.4, kd=0.02)
    for _ in range(100):
        a.step({"Zdd_s": -0.7}, 0.001)
    for _ in range(4):
        b.step({"Zdd_s": -0.7}, 0.025)
    for k in ("integral", "pv_filtered"):
        assert a.get_state()[k] == pytest.approx(b.get_state()[k], rel=1e-12)


def test_pid_state_round_trip_is_bit_identical():
    sig = lambda k: -2.0 * math.sin(0.3 * k)  # noqa: E731
    a = PID(kp=0.2, ki=0.5, kd=0.03)
    for k in range(20):
        a.step({"Zdd_s": sig(k)}, 0.01)
    b = PID(kp=0.2, ki=0.5, kd=0.03)
    b.set_state(a.get_state())
    assert [a.step({"Zdd_s": sig(k)}, 0.01) for k in range(20, 60)] == [
        b.step({"Zdd_s": sig(k)}, 0.01) for k in range(20, 60)
    ]
    with pytest.raises(ValueError, match="integral"):
        b.set_state({"pv_filtered": 0.0, "primed": 1.0})


# ----------------------------------------------------------------------------- adaptive PID
def test_adaptive_gains_equal_static_gains_at_zero_motion():
    g = AdaptiveGains(P1=0.3, P2=0.5, P3=0.7, I1=0.2, I2=1.0, I3=2.0, D1=0.01, D2=0.1, D3=0.2)
    assert g.gains(0.0, 0.0) == (0.3, 0.2, 0.01)
    apid, pid = AdaptivePID(g), PID(kp=0.3, ki=0.2, kd=0.01)
    for k in range(50):
        a = -1.5 * math.sin(0.2 * k)
        assert apid.step({"Zdd_s": a, "x_rel": 0.0, "v_rel": 0.0}, 0.01) == pid.step({"Zdd_s": a}, 0.01)


def test_adaptive_gains_follow_normalised_magnitudes():
    g = AdaptiveGains(
        P1=0.3, P2=0.5, P3=0.7, I1=0.2, I2=1.0, I3=2.0, D1=0.01, D2=0.1, D3=0.2, x_norm_m=0.04, v_norm_mps=2.0
    )
    kp, ki, kd = g.gains(-0.02, 1.0)  # |x|' = 0.5, |v|' = 0.5
    assert (kp, ki, kd) == pytest.approx((0.3 + 0.25 + 0.35, 0.2 + 0.5 + 1.0, 0.01 + 0.05 + 0.1))
    assert g.gains(0.02, -1.0) == g.gains(-0.02, 1.0)  # magnitudes: sign-symmetric
    with pytest.raises(ValueError, match="P2"):
        AdaptiveGains(P2=-0.1)
    with pytest.raises(ValueError, match="x_norm_m"):
        AdaptiveGains(x_norm_m=0.0)


def test_adaptive_pid_larger_motion_gives_larger_current():
    g = AdaptiveGains(P1=0.1, P2=0.5, P3=0.5)
    small = AdaptivePID(g).step({"Zdd_s": -1.0, "x_rel": 0.001, "v_rel": 0.01}, 0.01)
    large = AdaptivePID(g).step({"Zdd_s": -1.0, "x_rel": 0.02, "v_rel": 0.5}, 0.01)
    assert 0.0 < small < large <= 1.1


# ----------------------------------------------------------------------------- full car
def _fc(zdd=0.0, phidd=0.0, thetadd=0.0, x=0.0, v=0.0):
    m = {"Zdd_b": zdd, "phidd": phidd, "thetadd": thetadd}
    m.update({f"x_rel_{c}": x for c in CORNERS})
    m.update({f"v_rel_{c}": v for c in CORNERS})
    return m


def test_full_car_pid_broadcasts_one_current():
    fc, q = FullCarPID(0.3, 0.5, 0.01), PID(0.3, 0.5, 0.01)
    for k in range(30):
        a = -1.2 * math.sin(0.25 * k)
        out = fc.step({"Zdd_b": a}, 0.01)
        assert out.shape == (4,) and np.all(out == out[0])
        assert out[0] == q.step({"Zdd_s": a}, 0.01)


P_ONLY = dict(heave=(0.0, 0.0, 0.0), pitch=(1.0, 0.0, 0.0), roll=AdaptiveGains(P1=1.0))


def test_cascade_signs_pure_pitch():
    # nose-up pitch acceleration (phidd < 0) presses the rear down: e_front = 0 - phidd > 0
    ctl = AdaptiveCascadePID(**P_ONLY)
    err = ctl.errors(_fc(phidd=-0.5))
    assert err["pitch_front"] == pytest.approx(0.5) and err["pitch_rear"] == pytest.approx(-0.5)
    out = ctl.step(_fc(phidd=-0.5), 0.01)
    assert out == pytest.approx([0.5, 0.5, 0.0, 0.0])  # FL, FR, RL, RR
    out = AdaptiveCascadePID(**P_ONLY).step(_fc(phidd=0.5), 0.01)
    assert out == pytest.approx([0.0, 0.0, 0.5, 0.5])


def test_cascade_signs_pure_roll():
    # positive roll (left up, right pressed down): e_left = +thetadd, e_right = -thetadd
    ctl = AdaptiveCascadePID(**P_ONLY)
    err = ctl.errors(_fc(thetadd=0.4))
    assert [err[f"roll_{c}"] for c in CORNERS] == pytest.approx([0.4, -0.4, 0.4, -0.4])
    assert ctl.step(_fc(thetadd=0.4), 0.01) == pytest.approx([0.4, 0.0, 0.4, 0.0])
    assert AdaptiveCascadePID(**P_ONLY).step(_fc(thetadd=-0.4), 0.01) == pytest.approx([0.0, 0.4, 0.0, 0.4])


def test_cascade_heave_passes_through_to_every_corner_and_state_round_trip():
    ctl = AdaptiveCascadePID(heave=(0.5, 0.2, 0.0), pitch=(1.0, 0.0, 0.0), roll=AdaptiveGains(P1=1.0, P3=0.5))
    out = ctl.step(_fc(zdd=-1.0), 0.01)  # pure heave, no motion: every corner 0.5 A
    assert out == pytest.approx([0.5] * 4)
    for k in range(20):
        ctl.step(_fc(zdd=math.sin(k), phidd=0.3 * math.cos(k), thetadd=-0.2, v=0.1), 0.01)
    twin = AdaptiveCascadePID(heave=(0.5, 0.2, 0.0), pitch=(1.0, 0.0, 0.0), roll=AdaptiveGains(P1=1.0, P3=0.5))
    twin.set_state(ctl.get_state())
    m = _fc(zdd=-0.4, phidd=0.1, thetadd=0.3, v=-0.2)
    assert np.array_equal(ctl.step(m, 0.01), twin.step(m, 0.01))
    assert all(0.0 <= i <= 1.1 for i in ctl.step(_fc(zdd=-50.0), 0.01))
