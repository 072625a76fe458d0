"""Full-car NMPC (thesis Section 7.3): prediction = plant, zero road, preview, failure hold."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from mr_cosim.components.control.nmpc.full_car import (
    FC_N_STATE,
    FC_OUTPUT_NAMES,
    Q_SECTION_7_3_2,
    FullCarNMPC,
    FullCarNMPCSettings,
    discretise_full_car,
    full_car_output_scales,
    predict_full_car,
)
from mr_cosim.components.control.nmpc.prediction import prediction_damper_force
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.road.profiles import SPEED_90KPH_MPS, FlatRoad, FullCarRoad, StepBump
from mr_cosim.components.vehicle.full_car import BODY_OUTPUTS, FullCarParams
from mr_cosim.components.vehicle.full_car_loop import FullCarPlant, simulate_full_car
from mr_cosim.datafiles import default_damper_table

DT = 1e-3
P = FullCarParams()


@pytest.fixture(scope="module")
def parts():
    table = default_damper_table("modNVEP")
    force = prediction_damper_force("modNVEP", table)
    model = discretise_full_car(P, DT)
    road = FullCarRoad(StepBump.for_speed(SPEED_90KPH_MPS), P.wheelbase, SPEED_90KPH_MPS)
    plant = settled(table)
    x_eq = plant.nmpc_state()
    passive = simulate_full_car(plant, road, 2.0)
    scales = full_car_output_scales(passive["Y"][:25], Q_SECTION_7_3_2)
    return table, force, model, road, x_eq, scales


def settled(table) -> FullCarPlant:
    plant = FullCarPlant(tuple(MRDamper("modNVEP", table) for _ in range(4)), P, DT)
    simulate_full_car(plant, FullCarRoad(FlatRoad(), P.wheelbase, SPEED_90KPH_MPS), 2.0)
    return plant


def test_full_car_prediction_reproduces_plant(parts):
    table, force, model, *_ = parts
    n = 60
    rng = np.random.default_rng(5)
    cur = np.repeat(rng.uniform(0.0, 1.1, (4, n // 10)), 10, axis=1)
    base = np.clip((np.arange(n) - 10) / 15.0, 0.0, 1.0)
    road = np.vstack([0.02 * base, 0.01 * base, 0.015 * np.roll(base, 20), 0.0 * base])
    plant = FullCarPlant(tuple(MRDamper("modNVEP", table) for _ in range(4)), P, DT)
    Ys, Fs, Xs = [], [], []
    for k in range(n):
        Xs.append(plant.nmpc_state())
        f, y = plant.step(cur[:, k], road[:, k])
        Fs.append(f)
        Ys.append(y)
    x0, c, r = ca.SX.sym("x", FC_N_STATE), ca.SX.sym("c", 4, n), ca.SX.sym("r", 4, n)
    fn = ca.Function("pred", [x0, c, r], list(predict_full_car(model, force, 8896.0, x0, c, r)))
    s0 = np.zeros(FC_N_STATE)
    s0[22:26] = 1.0
    Y, X, F = (np.asarray(a) for a in fn(s0, cur, road))
    assert np.max(np.abs(X[:22, :n] - np.array(Xs).T[:22])) < 1e-6
    assert np.max(np.abs(F[:, :n] - np.array(Fs).T)) < 1e-6 * 8896.0
    Yp = np.array(Ys).T
    for j, name in enumerate(BODY_OUTPUTS):
        assert np.max(np.abs(Y[j, :n] - Yp[j])) <= 1e-6 * max(1.0, np.max(np.abs(Yp[j]))), name
    assert np.max(np.abs(np.array(Fs))) > 200.0  # the dampers really worked
    # asymmetric road: roll moved too
    assert np.max(np.abs(Yp[BODY_OUTPUTS.index("theta")])) > 1e-5


def test_settings_and_scales_validation():
    with pytest.raises(ValueError, match="q"):
        FullCarNMPCSettings(q=(1.0,) * 7)
    with pytest.raises(ValueError, match="r"):
        FullCarNMPCSettings(r=(1.0, 1.0))
    assert Q_SECTION_7_3_2[FC_OUTPUT_NAMES.index("Zdd_b")] == 1000.0 and sum(Q_SECTION_7_3_2) == 1000.0
    y = np.zeros((25, 10))
    with pytest.raises(ValueError, match="Zdd_b"):
        full_car_output_scales(y, Q_SECTION_7_3_2)
    y[6] = 1.0
    s = full_car_output_scales(y, Q_SECTION_7_3_2)
    assert s[6] == 2.0 and s[0] == 1.0  # unweighted still outputs get a neutral scale


def test_zero_road_zero_currents_and_failure_hold(parts):
    _, force, model, road, x_eq, scales = parts
    s = FullCarNMPCSettings(n_p=3, hold_samples=10)
    c = FullCarNMPC(model, force, 8896.0, scales, s)
    res = c.step(x_eq, np.zeros((4, s.n_samples)))
    # near zero: the body is at rest to within the residual of a 2 s settling run
    assert res.success and np.max(res.moves_A) < 0.01
    bad = np.zeros((4, s.n_samples))
    bad[2, 5] = math.nan
    held = c.step(x_eq, bad)
    assert held.status == "failed_hold"
    np.testing.assert_array_equal(held.currents_A, res.currents_A)
    with pytest.raises(ValueError, match="preview_m"):
        c.step(x_eq, np.zeros(s.n_samples))


def test_full_car_preview_acts_before_the_front_bump(parts):
    table, force, model, road, _, scales = parts
    s = FullCarNMPCSettings(n_p=6, hold_samples=10)
    c = FullCarNMPC(model, force, 8896.0, scales, s)
    res = simulate_full_car(settled(table), road, 0.42, controller=c)
    t, i_max = res["t_s"], res["I"].max(axis=0)
    t_b = road.left.start_s
    assert np.max(i_max[t < t_b - s.n_samples * DT - 0.01]) < 0.01
    assert t_b - s.n_samples * DT - 0.01 <= t[np.argmax(i_max > 0.05)] < t_b
    assert all(st != "failed_hold" for st in res["status"])
    assert np.all((res["I"] >= 0.0) & (res["I"] <= 1.1))
