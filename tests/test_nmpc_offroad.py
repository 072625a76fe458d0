"""Off-road quarter-car NMPC (thesis Section 6.6.4): P-LUT prediction = soft-soil plant."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from components.damper_table import DamperTable
from components.mr_damper import MRDamper
from components.nmpc_offroad import (
    OffroadQuarterCarNMPC,
    OffroadQuarterCarPlant,
    SinkageLoop,
    predict_offroad,
)
from components.nmpc_prediction import N_STATE, discretise_quarter_car, prediction_damper_force
from components.nmpc_quarter_car import NMPCSettings
from components.offroad_quarter_car import QuasiStaticUnsprung, static_equilibrium
from components.plut import generate_plut
from components.quarter_car import QuarterCarParams
from components.soil import get_soil
from cosim.datafiles import default_damper_table

DT = 1e-3
SR = 0.2
PARAMS = QuarterCarParams()


@pytest.fixture(scope="module")
def parts():
    loads = np.r_[np.arange(100.0, 1000.0, 100.0), np.arange(1000.0, 12001.0, 250.0)]
    plut = generate_plut(get_soil("dry_sand"), loads_N=loads, slips=np.array([0.0, 0.1, 0.2, 0.3]),
                         progress=False, workers=1)
    table = default_damper_table("modNVEP")
    return plut, table, prediction_damper_force("modNVEP", table), discretise_quarter_car(PARAMS, DT)


def weak_damper_table():
    """A weak modNVEP damper (~50 N s/m): the explicit damper-sinkage coupling of the plant
    helper is only stable at 1 ms for damping below dt / (dz/dF) ~ 1e2 N s/m (see the module
    docstring of components.nmpc_offroad); the prediction algebra is the same for any table."""
    p = {"K_ve": [0.0, 0.0], "C_ve": [40.0, 60.0], "v_y": [0.02, 0.02], "eps_y": [0.002, 0.002],
         "F_c": [5.0, 10.0], "eps_c": [0.01, 0.01], "C_vi": [30.0, 50.0], "v_i": [0.0, 0.0],
         "c_i": [0.0, 0.0]}
    return DamperTable("modNVEP", np.array([0.0, 1.1]), {k: np.array(v) for k, v in p.items()})


def make_plant(plut, table, sr_eq):
    # tol_N huge: the plant uses the pure P-LUT path (no bisection fallback), i.e. Eq. 6.23
    unsprung = QuasiStaticUnsprung(plut, PARAMS, sr_eq=sr_eq, tol_N=1e12)
    plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table), unsprung, SR, DT)
    plant.step(0.0, 0.0)  # start the backward difference of Zdot_us
    return plant


@pytest.mark.parametrize("sr_eq_ctrl", [0.2, 0.0])
def test_offroad_prediction_reproduces_plant(parts, sr_eq_ctrl):
    plut, _, _, model = parts
    table = weak_damper_table()
    force = prediction_damper_force("modNVEP", table)
    plant = make_plant(plut, table, sr_eq=SR)
    n = 150
    rng = np.random.default_rng(2)
    cur = np.repeat(rng.uniform(0.0, 1.1, n // 10), 10)
    road = 0.03 * np.clip((np.arange(1, n + 1) - 20) / 30.0, 0.0, 1.0)  # samples k+1 ...
    x0 = plant.nmpc_state()
    rec = []
    for k in range(n):
        rec.append(plant.nmpc_state())
        plant.step(cur[k], road[k])
    rec = np.array(rec).T
    assert np.max(np.abs(rec[3])) < 2.0  # a smooth, physical wheel motion (no chatter)
    z_c = static_equilibrium(plut, PARAMS, sr_eq_ctrl).z_eq_m
    corr = static_equilibrium(plut, PARAMS, SR).z_eq_m - z_c  # Eqs. 6.21-6.22
    loop = SinkageLoop.build(plut, PARAMS, SR, z_c)
    xs, cs, rs = ca.SX.sym("x", N_STATE), ca.SX.sym("c", n), ca.SX.sym("r", n)
    fn = ca.Function("p", [xs, cs, rs], list(predict_offroad(model, loop, force, 8896.0, xs, cs, rs)))
    x0c = x0.copy()
    x0c[[0, 2]] -= corr
    Y, X, F = (np.asarray(a) for a in fn(x0c, cur, road))
    np.testing.assert_allclose(X[0, :n] + corr, rec[0], atol=1e-6)
    np.testing.assert_allclose(X[2, :n] + corr, rec[2], atol=1e-6)
    np.testing.assert_allclose(X[1, :n], rec[1], atol=1e-6)
    np.testing.assert_allclose(X[3, :n], rec[3], atol=1e-5)  # backward difference / dt
    np.testing.assert_allclose(Y[2, :n], rec[0] - rec[2], atol=1e-6)  # Eq. 6.27 unchanged
    assert np.ptp(rec[2]) > 0.02  # the wheel rode the 0.03 m ramp


def test_offroad_nmpc_builds_solves_and_holds(parts):
    plut, table, force, model = parts
    s = NMPCSettings(n_p=3, hold_samples=10)
    c = OffroadQuarterCarNMPC(model, plut, PARAMS, force, 8896.0, np.ones(7), SR, s,
                              sr_eq_plant=0.0, sr_eq_controller=0.2)
    assert c.z_corr_m == pytest.approx(static_equilibrium(plut, PARAMS, 0.0).z_eq_m
                                       - static_equilibrium(plut, PARAMS, 0.2).z_eq_m)
    x = np.zeros(N_STATE)
    x[6] = 1.0
    res = c.step(x, np.full(s.n_samples, 0.01))
    assert res.success and 0.0 <= res.current_A <= 1.1
    bad = c.step(x, np.full(s.n_samples, np.nan))
    assert bad.status == "failed_hold" and bad.current_A == res.current_A
