"""Quarter-car NMPC (thesis Section 6.6): prediction = plant, cost, bounds, preview, failure.

The plant is the vehicle engineer's Method-2 steppers + the damper engineer's MRDamper
(mr_cosim.components.vehicle.closed_loop); the damper tables are the shipped RD-8041 defaults.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from mr_cosim.components.control.nmpc.prediction import (
    N_STATE,
    discretise_quarter_car,
    prediction_damper_force,
    prediction_function,
    table_at_sx,
)
from mr_cosim.components.control.nmpc.quarter_car import (
    Q_TABLE_8_1,
    NMPCSettings,
    QuarterCarNMPC,
    output_cost_terms,
    output_scales,
)
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.metrics import ride as rm
from mr_cosim.components.road.profiles import SPEED_30MPH_MPS, FlatRoad, StepBump
from mr_cosim.components.vehicle.closed_loop import (
    QuarterCarPlant,
    passive_output_scales,
    record_outputs,
    simulate_closed_loop,
    simulate_open_loop,
)
from mr_cosim.datafiles import default_damper_table

DT = 1e-3
F_MAX = 8896.0
BUMP = StepBump.for_speed(SPEED_30MPH_MPS)  # 0.02 m, t_b = 0.4 s, 30 mph (Section 8.3)


@pytest.fixture(scope="module")
def tables():
    return {m: default_damper_table(m) for m in ("modNVEP", "modNonlinHBV")}


@pytest.fixture(scope="module")
def model():
    return discretise_quarter_car(dt_s=DT)


def settled_plant(table, seconds: float = 1.0) -> QuarterCarPlant:
    """Plant at the passive (0 A) static equilibrium of the offset damper force c_i."""
    plant = QuarterCarPlant(MRDamper(table.model, table), dt_s=DT)
    simulate_closed_loop(plant, FlatRoad(), seconds, constant_current_A=0.0)
    return plant


@pytest.fixture(scope="module")
def setup(tables, model):
    table = tables["modNVEP"]
    force = prediction_damper_force("modNVEP", table)
    plant = settled_plant(table)
    x_eq = plant.nmpc_state()
    scales = passive_output_scales(plant, BUMP, 3.0)
    return table, force, x_eq, scales


# ----------------------------------------------------------------- prediction vs plant
@pytest.mark.parametrize("damper_model", ["modNVEP", "modNonlinHBV"])
def test_prediction_reproduces_plant(tables, model, damper_model):
    """Fig. 6.5 prediction in casadi == plant co-simulation of the same inputs (1e-6)."""
    table = tables[damper_model]
    n = 200
    rng = np.random.default_rng(7)
    currents = np.repeat(rng.uniform(0.0, 1.1, n // 10), 10)  # dual-rate moves (repelem)
    road = 0.02 * np.clip((np.arange(n) - 20) / 37.0, 0.0, 1.0)  # ramp bump under the wheel
    plant = QuarterCarPlant(MRDamper(damper_model, table), dt_s=DT)
    rec = simulate_open_loop(plant, currents, road)
    pred = prediction_function(model, prediction_damper_force(damper_model, table), F_MAX, n)
    x0 = np.zeros(N_STATE)
    x0[6] = 1.0
    Y, X, F = (np.asarray(a) for a in pred(x0, currents, road))
    for row, name in enumerate(("Z_s_m", "Zdot_s_mps", "Z_us_m", "Zdot_us_mps", "i_eff_A")):
        assert np.max(np.abs(X[row, :n] - rec[name])) < 1e-6, name
    assert np.max(np.abs(F[0, :n] - rec["F_d_N"])) < 1e-6 * F_MAX
    assert np.max(np.abs(Y[6, :n] - rec["Zddot_s_mps2"])) < 1e-6 * np.max(np.abs(rec["Zddot_s_mps2"]))
    # the run really exercised the damper: large forces, deflection and current changes
    assert np.max(np.abs(rec["F_d_N"])) > 500.0
    assert np.ptp(rec["i_eff_A"]) > 0.5


def test_table_interpolation_matches_plant_table(tables):
    for table in tables.values():
        i = ca.SX.sym("i")
        f = ca.Function("p", [i], list(table_at_sx(table, i).values()))
        for cur in np.linspace(-0.2, 1.3, 23):  # includes clipping outside the table
            ref = table.at_scalar(float(np.clip(cur, *table.current_range_A)))
            got = [float(v) for v in f(cur)]
            np.testing.assert_allclose(got, [ref[n] for n in table.names], rtol=1e-12, atol=1e-12)


def test_bouc_wen_rejected_with_clear_error():
    with pytest.raises(ValueError, match="BoucWen"):
        prediction_damper_force("BoucWen", default_damper_table("BoucWen"))


# ----------------------------------------------------------------- normalisation and cost
def test_passive_scales_are_twice_passive_maxima(setup):
    table, _, _, scales = setup
    rec = simulate_closed_loop(settled_plant(table), BUMP, 3.0, constant_current_A=0.0)
    y = record_outputs(rec)
    np.testing.assert_allclose(scales, 2.0 * np.max(np.abs(y), axis=1), rtol=1e-12)
    # deflection = Z_s - Z_us and its rate are consistent outputs; the bump dominates
    assert scales[0] > BUMP.height_m  # twice a body overshoot of > A/2
    assert np.all(scales > 0)
    with pytest.raises(ValueError, match="never leave zero"):
        output_scales(np.vstack([np.ones((6, 5)), np.zeros((1, 5))]))


def test_cost_is_eq_6_20(setup, model):
    """Reduced-row cost == direct sum of Q-weighted normalised outputs + R U^2."""
    _, force, x_eq, scales = setup
    s = NMPCSettings(n_p=10, hold_samples=10)
    c = QuarterCarNMPC(model, force, F_MAX, scales, s)
    preview = BUMP.height(0.35 + DT * np.arange(s.n_samples))
    rng = np.random.default_rng(3)
    pred = prediction_function(model, force, F_MAX, s.n_samples)
    for _ in range(3):
        u = rng.uniform(0.0, 1.1, s.n_moves)
        Y = np.asarray(pred(x_eq, np.repeat(u, s.hold_samples), preview)[0])
        direct = output_cost_terms(model, s.q, scales, Y[:, 1:]) + s.r * float(u @ u)
        assert c.cost(u, x_eq, preview) == pytest.approx(direct, rel=1e-8)


def test_settings_validation():
    with pytest.raises(ValueError, match="q"):
        NMPCSettings(q=(1.0, 2.0))
    with pytest.raises(ValueError, match="method"):
        NMPCSettings(method="fmincon")
    with pytest.raises(ValueError, match="n_p"):
        NMPCSettings(n_p=0)
    s = NMPCSettings(n_p=30, hold_samples=10)
    assert (s.n_moves, s.n_samples, s.control_period_s) == (10, 300, pytest.approx(0.01))
    assert NMPCSettings(n_p=100, hold_samples=1).n_moves == 10  # control horizon <= 10 moves
    assert Q_TABLE_8_1 == (5.0, 1e-4, 1.0, 5.0, 1e-4, 1e-4, 10.0)


def test_wrong_preview_length_is_a_clear_error(setup, model):
    _, force, x_eq, scales = setup
    c = QuarterCarNMPC(model, force, F_MAX, scales, NMPCSettings(n_p=5, hold_samples=10))
    with pytest.raises(ValueError, match="preview_m"):
        c.step(x_eq, np.zeros(10))


# ----------------------------------------------------------------- optimisation
def test_optimum_beats_alternatives_and_respects_bounds(setup, model):
    """Mid-bump problem: GN optimum within bounds, not worse than passive/hard/random moves,
    and the same optimum as ipopt (independent NLP solver) to 1e-4 in cost."""
    table, force, _, scales = setup
    plant = settled_plant(table)
    simulate_closed_loop(plant, BUMP, 0.42, constant_current_A=0.3)
    x0 = plant.nmpc_state()
    s = NMPCSettings(n_p=10, hold_samples=10, max_iter=100, tol=1e-8, rtol_cost=1e-10)
    preview = BUMP.height(0.42 + DT * np.arange(s.n_samples))
    gn = QuarterCarNMPC(model, force, F_MAX, scales, s)
    res = gn.step(x0, preview)
    assert res.success
    assert np.all(res.moves_A >= 0.0) and np.all(res.moves_A <= 1.1)
    assert 0.0 <= res.current_A <= 1.1
    rng = np.random.default_rng(11)
    for u in [np.zeros(10), np.full(10, 1.1), *rng.uniform(0, 1.1, (5, 10))]:
        assert res.cost <= gn.cost(u, x0, preview) + 1e-9
    ip = QuarterCarNMPC(
        model, force, F_MAX, scales, NMPCSettings(n_p=10, hold_samples=10, method="ipopt", max_iter=200)
    )
    r_ip = ip.step(x0, preview)
    assert r_ip.success
    assert res.cost <= r_ip.cost * (1.0 + 1e-4)  # GN at least as good as ipopt
    assert res.cost == pytest.approx(r_ip.cost, rel=1e-3)
    assert res.current_A == pytest.approx(r_ip.current_A, abs=0.02)


def test_zero_road_gives_zero_current(setup, model):
    """At the passive equilibrium on a flat road nothing is to be gained: optimum ~ 0 A."""
    _, force, x_eq, scales = setup
    for n_p, hold in ((10, 10), (30, 1)):
        c = QuarterCarNMPC(model, force, F_MAX, scales, NMPCSettings(n_p=n_p, hold_samples=hold))
        res = c.step(x_eq, np.zeros(c.settings.n_samples))
        assert res.success
        assert np.max(res.moves_A) < 1e-3


def test_warm_start_is_shifted_solution(setup, model):
    _, force, x_eq, scales = setup
    c = QuarterCarNMPC(model, force, F_MAX, scales, NMPCSettings(n_p=10))
    c.memory.set_state({"moves": np.arange(10.0) / 10.0, "last": [0.0]})
    np.testing.assert_allclose(c.shifted_guess(), [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.9])
    with pytest.raises(ValueError, match="moves"):
        c.memory.set_state({"moves": np.zeros(9), "last": [0.0]})
    with pytest.raises(ValueError, match="bounds"):
        c.memory.set_state({"moves": np.zeros(10), "last": [2.0]})
    copy_ = __import__("copy").copy(c)
    copy_.reset()  # a shallow copy (as the FMU hands out) gets its own memory
    assert copy_.memory is not c.memory and c.shifted_guess()[0] == pytest.approx(0.1)


@pytest.mark.parametrize("method", ["gauss-newton", "ipopt"])
def test_failure_holds_last_feasible_current(setup, model, method):
    table, force, _, scales = setup
    s = NMPCSettings(n_p=10, hold_samples=10, method=method)
    c = QuarterCarNMPC(model, force, F_MAX, scales, s)
    plant = settled_plant(table)
    simulate_closed_loop(plant, BUMP, 0.30, constant_current_A=0.0)
    t = 0.30
    preview = BUMP.height(t + DT * np.arange(s.n_samples))
    # before any success: MRPassive
    bad = preview.copy()
    bad[17] = math.nan  # a lost preview sample
    first = c.step(plant.nmpc_state(), bad)
    assert first.status == "failed_hold" and first.current_A == s.i_passive_A
    assert np.all(first.moves_A == s.i_passive_A)
    # advance along the passive response until the optimum asks for damping
    for _ in range(40):
        good = c.step(plant.nmpc_state(), BUMP.height(t + DT * np.arange(s.n_samples)))
        assert good.success
        if good.current_A > 0.05:
            break
        simulate_closed_loop(plant, BUMP, 0.01, constant_current_A=0.0)
        t += 0.01
    assert good.current_A > 0.05
    x_bad = plant.nmpc_state()
    x_bad[1] = math.inf  # a broken sensor
    held = c.step(x_bad, BUMP.height(t + DT * np.arange(s.n_samples)))
    assert held.status == "failed_hold" and not held.success
    assert held.current_A == good.current_A
    assert np.isfinite(held.current_A) and 0.0 <= held.current_A <= 1.1


def test_iteration_cap(setup, model):
    table, force, _, scales = setup
    plant = settled_plant(table)
    simulate_closed_loop(plant, BUMP, 0.42, constant_current_A=0.0)
    x0 = plant.nmpc_state()
    s = NMPCSettings(n_p=10, hold_samples=10, max_iter=1)
    c = QuarterCarNMPC(model, force, F_MAX, scales, s)
    res = c.step(x0, BUMP.height(0.42 + DT * np.arange(s.n_samples)))
    assert res.iterations == 1 and res.status in ("max_iter", "optimal")
    assert 0.0 <= res.current_A <= 1.1


# ----------------------------------------------------------------- closed loop
@pytest.fixture(scope="module")
def closed_loop_runs(setup, model):
    table, force, _, scales = setup
    runs = {}
    for name, current in (("soft", 0.0), ("hard", 1.0)):
        runs[name] = simulate_closed_loop(settled_plant(table), BUMP, 1.5, constant_current_A=current)
    c = QuarterCarNMPC(model, force, F_MAX, scales, NMPCSettings(n_p=10, hold_samples=10))
    runs["nmpc"] = simulate_closed_loop(settled_plant(table), BUMP, 1.5, controller=c)
    return runs


def test_preview_raises_current_before_the_bump(closed_loop_runs):
    rec = closed_loop_runs["nmpc"]
    t, i = rec["t_s"], rec["i_cmd_A"]
    t_first = t[np.argmax(i > 0.05)]
    preview_s = 10 * 10 * DT
    # flat road and equilibrium before: nothing until the bump enters the preview window,
    # then the current rises before the bump reaches the wheel at t_b = 0.4 s
    assert np.max(i[t < BUMP.start_s - preview_s - 0.01]) < 1e-3
    assert BUMP.start_s - preview_s - 0.01 <= t_first < BUMP.start_s


def test_closed_loop_nmpc_beats_mr_passive(closed_loop_runs):
    def rms_kpi1(rec):
        a = rm.kpi_filtered_acceleration(rec["Zddot_s_mps2"], 1.0 / DT, "low")
        return float(np.sqrt(np.mean(a**2)))

    soft, hard, nmpc = (closed_loop_runs[k] for k in ("soft", "hard", "nmpc"))
    assert rms_kpi1(nmpc) < rms_kpi1(soft)
    assert rms_kpi1(nmpc) < rms_kpi1(hard)
    assert all(st in ("optimal", "max_iter") for st in nmpc.status)
    i = nmpc["i_cmd_A"]
    assert np.all(np.isfinite(i)) and i.min() >= 0.0 and i.max() <= 1.1
    # energy (Eq. 8.2) between soft (0 J) and always-hard
    assert 0.0 < nmpc.energy_J < hard.energy_J


def test_mapaccum_horizon_equals_unrolled(setup, model):
    """The JIT-able mapaccum form of the horizon gives the same cost and GN matrices."""
    _, force, x_eq, scales = setup
    a = QuarterCarNMPC(model, force, F_MAX, scales, NMPCSettings(n_p=5, hold_samples=10))
    b = QuarterCarNMPC(model, force, F_MAX, scales, NMPCSettings(n_p=5, hold_samples=10, horizon_form="mapaccum"))
    p = np.concatenate([x_eq, BUMP.height(0.37 + DT * np.arange(50))])
    u = np.linspace(0.0, 1.1, 5)
    for xa, xb in zip(a.solver.gauss_newton_terms(u, p), b.solver.gauss_newton_terms(u, p)):
        np.testing.assert_allclose(np.asarray(xa), np.asarray(xb), rtol=1e-9, atol=1e-9)
