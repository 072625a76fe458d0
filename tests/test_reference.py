"""Monolithic reference simulator (components/vehicle/reference.py)."""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.damper.defaults import hbv_table
from mr_cosim.components.damper.mr_damper import DamperTable, MRDamper
from mr_cosim.components.road.profiles import FullCarRoad, StepBump
from mr_cosim.components.vehicle import full_car as fc
from mr_cosim.components.vehicle import quarter_car as qc
from mr_cosim.components.vehicle import reference as ref
from mr_cosim.components.vehicle.discretise import zoh

P = qc.QuarterCarParams()
PF = fc.FullCarParams()


class HeldStep:
    """Road that jumps from 0 to ``height`` at ``t_step`` (piecewise constant: ZOH-exact)."""

    def __init__(self, height: float, t_step: float) -> None:
        self.h, self.t0 = height, t_step

    def height(self, t: float) -> float:
        return self.h if t >= self.t0 else 0.0

    def rate(self, t: float) -> float:
        return 0.0


def closed_loop_zoh_samples(
    ss: fc.StateSpace, K_d: np.ndarray, Cv: np.ndarray, n: int, zr_after: np.ndarray, t_step: float, t: np.ndarray
) -> np.ndarray:
    """Exact linear solution: x' = (A + B_F K_d C_v) x + B_r Z_r with Z_r a held step."""
    A_cl = ss.A + ss.B[:, :n] @ np.diag(K_d) @ Cv
    B_r = ss.B[:, n:]
    out = np.zeros((ss.n_states, t.size))
    for j, tj in enumerate(t):
        if tj > t_step:
            Ad, Bd = zoh(A_cl, B_r, tj - t_step)
            out[:, j] = Bd @ zr_after
    return out


def test_linear_quarter_car_reference_matches_exact_zoh_solution() -> None:
    t_out = np.linspace(0.0, 1.0, 201)
    road = HeldStep(0.02, 0.1)
    r = ref.simulate_quarter_car(ref.LinearDamper(P.K_d), 0.0, road, t_end=1.0, t_out=t_out, breakpoints=(0.1,))
    ss = qc.method1_state_space(P)
    Cv = ss.C[[ss.output_index("v_rel")]]
    exact = closed_loop_zoh_samples(ss, np.array([P.K_d]), Cv, 1, np.array([0.02]), 0.1, t_out)
    for k, name in enumerate(ss.state_names):
        scale = np.max(np.abs(exact[k]))
        assert np.max(np.abs(r[name] - exact[k])) < 1e-8 * scale, name
    np.testing.assert_allclose(r["F_d"], P.K_d * r["v_rel"], rtol=1e-12, atol=1e-12)


def test_linear_full_car_reference_matches_exact_zoh_solution() -> None:
    t_out = np.linspace(0.0, 0.6, 121)
    zr = np.array([0.02, 0.0, 0.01, 0.0])

    def road(t: float) -> np.ndarray:
        return zr if t >= 0.05 else np.zeros(4)

    r = ref.simulate_full_car(ref.LinearDamper(3035.0), 0.0, road, t_end=0.6, t_out=t_out, breakpoints=(0.05,))
    ss = fc.method1_state_space(PF)
    Cv = ss.C[[ss.output_index(f"v_rel_{c}") for c in fc.CORNERS]]
    exact = closed_loop_zoh_samples(ss, PF.K_d, Cv, 4, zr, 0.05, t_out)
    for k, name in enumerate(ss.state_names):
        scale = np.max(np.abs(exact[k]))
        assert np.max(np.abs(r[name] - exact[k])) < 1e-7 * scale, name
    assert r["F_d"].shape == (t_out.size, 4)


def test_current_lag_state_follows_first_order_response() -> None:
    """i_eff of a 1.1 A step at 0.2 s: 1.1 (1 - exp(-(t - 0.2)/tau)); 99 % within 5 tau."""
    law = ref.CallableDamper(lambda x, v, i: (1000.0 + 2000.0 * i) * v)
    t_out = np.linspace(0.0, 0.3, 301)
    r = ref.simulate_quarter_car(
        law,
        lambda t: 1.1 if t >= 0.2 else 0.0,
        StepBump(0.01, 0.05, 0.02),
        t_end=0.3,
        t_out=t_out,
        breakpoints=(0.05, 0.07, 0.2),
    )
    expected = np.where(t_out >= 0.2, 1.1 * (1.0 - np.exp(-(t_out - 0.2) / 0.003)), 0.0)
    np.testing.assert_allclose(r["i_eff"], expected, rtol=0, atol=1e-8)
    assert r["i_eff"][np.searchsorted(t_out, 0.2 + 5 * 0.003)] >= 0.99 * 1.1
    # Eq. 8.2 energy: E = V int i_eff dt = 12 * 1.1 * (T - tau (1 - e^{-T/tau}))
    T = 0.1
    assert r["energy_J"][-1] == pytest.approx(12 * 1.1 * (T - 0.003 * (1 - np.exp(-T / 0.003))), rel=1e-7)


def test_commanded_current_outside_bounds_is_clipped() -> None:
    r = ref.simulate_quarter_car(
        ref.CallableDamper(lambda x, v, i: 3000.0 * v),
        5.0,
        StepBump(0.01, 0.05, 0.02),
        t_end=0.1,
        breakpoints=(0.05, 0.07),
    )
    assert np.all(r["i_cmd"] == 1.1)
    np.testing.assert_allclose(r["i_eff"], 1.1 * (1.0 - np.exp(-r["t"] / 0.003)), atol=1e-8)


@pytest.mark.parametrize("model", ["NonlinHBV", "modNonlinHBV"])
def test_hysteretic_quarter_car_energy_balance_and_consistent_signs(model: str) -> None:
    """Algebraic-loop resolution: every sample's branch agrees with the resulting acceleration.

    Energy: kinetic + potential = road work - damper dissipation, to 1e-8 of the road work.
    """
    bump = StepBump(0.02, 0.05, 0.037)
    r = ref.simulate_quarter_car(
        ref.MRDamperLaw(model, hbv_table(model)),
        lambda t: 1.1 if t >= 0.3 else 0.0,
        bump,
        t_end=0.8,
        breakpoints=(0.05, 0.087, 0.3),
    )
    s, a = r["accel_sign"], r["a_rel"]
    assert set(np.unique(s)) == {-1.0, 1.0} and int(r["n_sign_switches"]) > 5
    assert np.all(s * a >= -2 * ref.ACCEL_SIGN_EPS_MPS2)
    E = qc.mechanical_energy(P, np.vstack([r["Z_s"], r["Z_us"], r["Zdot_s"], r["Zdot_us"]]), r["Z_r"])
    W_road, W_d = r["road_work_J"], r["damper_work_J"]
    assert W_d[-1] > 0.0
    np.testing.assert_allclose(E, W_road - W_d, rtol=0, atol=1e-8 * W_road.max())
    assert np.max(np.abs(r["F_d"])) <= 8896.0


def test_hysteresis_band_keeps_previous_branch() -> None:
    """Inside the band both branches are consistent: the sign only changes at events."""
    model = "NonlinHBV"
    tab = hbv_table(model)
    r = ref.simulate_quarter_car(
        ref.MRDamperLaw(model, tab), 1.1, StepBump(0.02, 0.05, 0.037), t_end=0.3, breakpoints=(0.05, 0.087)
    )
    plant_G = 1.0 / P.m_s + 1.0 / P.m_us
    law = ref.MRDamperLaw(model, tab)
    in_band = 0
    for j in range(r["t"].size):
        v = r["v_rel"][j]
        Fp = law.force(0.0, v, r["i_eff"][j], 1.0, np.empty(0))
        Fm = law.force(0.0, v, r["i_eff"][j], -1.0, np.empty(0))
        a0 = r["a_rel"][j] + plant_G * r["F_d"][j]  # acceleration without damper force
        ap, am = a0 - plant_G * Fp, a0 - plant_G * Fm
        assert ap >= am - 1e-9  # F(+1) <= F(-1): at least one branch is consistent
        if am < -1e-6 and ap > 1e-6:
            in_band += 1
    assert in_band > 10  # the hysteresis memory was actually exercised


NVEP_TABLE = DamperTable.constant(
    "modNVEP",
    dict(K_ve=2.0e4, C_ve=2.0e4, v_y=0.02, eps_y=0.005, F_c=300.0, eps_c=0.004, C_vi=2500.0, v_i=0.0, c_i=0.0),
)


@pytest.mark.parametrize("model,current", [("modNVEP", 0.0), ("NonlinHBV", 1.1)])
def test_reference_converges_to_sampled_cosimulation_limit(model: str, current: float) -> None:
    """Method 1 stepper + stateful MRDamper (sampled coupling) approaches the reference as dt -> 0.

    For NonlinHBV the MRDamper takes the acceleration sign from its velocity history, the
    reference from the hybrid algebraic-loop resolution: convergence cross-checks the two.
    """
    table = NVEP_TABLE if model == "modNVEP" else hbv_table(model)
    bump = StepBump(0.02, 0.05, 0.037)
    t_end = 0.4
    t_out = np.arange(0.0, t_end + 1e-9, 0.01)
    r = ref.simulate_quarter_car(
        ref.MRDamperLaw(model, table),
        current,
        bump,
        t_end=t_end,
        t_out=t_out,
        breakpoints=(0.05, 0.087),
        i_eff0=current,
    )
    errs = []
    for dt in (1e-3, 1e-4):
        car = qc.make_method1_stepper(P)
        damper = MRDamper(model, table, i_eff0_A=current)
        F = 0.0
        zs = [0.0]
        n_steps = int(round(t_end / dt))
        every = int(round(0.01 / dt))
        for k in range(n_steps):
            y = car.step([F, float(bump.height((k + 1) * dt))], dt)
            F = damper.step(y[2], y[5], current, dt)
            if (k + 1) % every == 0:
                zs.append(y[0])
        errs.append(np.max(np.abs(np.array(zs) - r["Z_s"])))
    assert errs[1] < errs[0] / 5.0
    assert errs[1] < 1e-3 * np.max(np.abs(r["Z_s"]))


def test_bouc_wen_quarter_car_runs_and_balances_energy() -> None:
    p = dict(c0=2.0e4, c1=3.0e5, k0=3.0e3, k1=500.0, f0=0.0, alpha=4.0e4, gamma=3.0e5, beta=3.0e5, A=120.0, n=2.0)
    table = DamperTable.constant("BoucWen", p)
    bump = StepBump(0.02, 0.05, 0.037)
    r = ref.simulate_quarter_car(ref.MRDamperLaw("BoucWen", table), 0.0, bump, t_end=0.4, breakpoints=(0.05, 0.087))
    assert np.all(np.isfinite(r["F_d"])) and np.max(np.abs(r["bw_z"])) > 0
    E = qc.mechanical_energy(P, np.vstack([r["Z_s"], r["Z_us"], r["Zdot_s"], r["Zdot_us"]]), r["Z_r"])
    np.testing.assert_allclose(E, r["road_work_J"] - r["damper_work_J"], rtol=0, atol=1e-7 * r["road_work_J"].max())


def test_full_car_hysteretic_reference_on_delayed_bump() -> None:
    model = "modNonlinHBV"
    road = FullCarRoad(
        StepBump(0.02, 0.05, 0.037), wheelbase_m=PF.wheelbase, speed_mps=13.4112, right=StepBump(0.01, 0.05, 0.037)
    )
    delay = road.rear_delay_s
    r = ref.simulate_full_car(
        ref.MRDamperLaw(model, hbv_table(model)),
        0.5,
        road,
        t_end=0.32,
        breakpoints=(0.05, 0.087, 0.05 + delay, 0.087 + delay),
    )
    assert r["accel_sign"].shape == (r["t"].size, 4)
    assert np.all(r["accel_sign"] * r["a_rel"] >= -2 * ref.ACCEL_SIGN_EPS_MPS2)
    x = np.vstack([r[name] for name in fc.METHOD1_STATES])
    E = fc.mechanical_energy(PF, x, r["Z_r"].T)
    np.testing.assert_allclose(
        E, r["road_work_J"] - r["damper_work_J"].sum(axis=1), rtol=0, atol=1e-7 * r["road_work_J"].max()
    )
    # rear wheels meet the bump later: front-up first (phi < 0), left bump higher (theta > 0)
    j = np.searchsorted(r["t"], 0.1)
    assert r["phi"][j] < 0 and r["theta"][j] > 0


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(t_end=-1.0), "t_end"),
        (dict(rtol=0.0), "rtol"),
        (dict(x0=[0.0, 0.0]), "x0"),
        (dict(t_out=[0.2, 0.1]), "t_out"),
        (dict(road=None), "road"),
    ],
)
def test_reference_rejects_bad_arguments(kwargs: dict, match: str) -> None:
    args = dict(road=StepBump(), t_end=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        ref.simulate_quarter_car(ref.LinearDamper(), 0.0, **args)


def test_mr_damper_law_rejects_mismatched_table() -> None:
    with pytest.raises(ValueError, match="table"):
        ref.MRDamperLaw("NVEP", hbv_table("NonlinHBV"))


def test_road_breakpoints_of_thesis_profiles() -> None:
    from mr_cosim.components.road.profiles import RoundBump

    assert ref.road_breakpoints(StepBump(0.02, 0.4, 0.037)) == pytest.approx((0.4, 0.437))
    assert ref.road_breakpoints(RoundBump(0.02, 0.4, 0.037, 0.038)) == pytest.approx((0.4, 0.437, 0.438, 0.475))
    fcr = FullCarRoad(StepBump(0.02, 0.4, 0.02), wheelbase_m=2.7, speed_mps=27.0)
    assert ref.road_breakpoints(fcr) == pytest.approx((0.4, 0.42, 0.5, 0.52))
    assert ref.road_breakpoints(lambda t: 0.0) == ()


def test_full_car_shared_law_vectorised_path_equals_per_corner_laws() -> None:
    """One MRDamperLaw at every corner (vectorised call) == four separate laws (scalar calls)."""
    road = FullCarRoad(
        StepBump(0.02, 0.05, 0.02), wheelbase_m=PF.wheelbase, speed_mps=25.0, right=StepBump(0.01, 0.05, 0.02)
    )
    t_out = np.linspace(0.0, 0.25, 26)
    shared = ref.MRDamperLaw("modNVEP", NVEP_TABLE)
    per_corner = [ref.MRDamperLaw("modNVEP", NVEP_TABLE) for _ in range(4)]
    currents = lambda t: np.array([0.0, 0.3, 0.6, 1.1])  # noqa: E731
    a = ref.simulate_full_car(shared, currents, road, t_end=0.25, t_out=t_out)
    b = ref.simulate_full_car(per_corner, currents, road, t_end=0.25, t_out=t_out)
    # the two paths round differently (numpy vs scalar maths), so the adaptive solver takes
    # different steps: agreement is at the integration tolerance (rtol 1e-10), not bitwise
    np.testing.assert_allclose(a["F_d"], b["F_d"], rtol=0, atol=1e-7 * np.abs(b["F_d"]).max())
    np.testing.assert_allclose(a["theta"], b["theta"], rtol=0, atol=1e-7 * np.abs(b["theta"]).max())
    assert np.max(np.abs(a["theta"])) > 1e-4
