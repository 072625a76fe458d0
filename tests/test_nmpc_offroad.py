"""Off-road quarter-car NMPC (thesis Section 6.6.4): implicit P-LUT prediction = soft-soil plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_cosim.components.control.nmpc.offroad import (
    OffroadPrediction,
    OffroadQuarterCarNMPC,
    column_window,
    sinkage_column,
)
from mr_cosim.components.control.nmpc.prediction import N_STATE, discretise_quarter_car, prediction_damper_force
from mr_cosim.components.control.nmpc.quarter_car import NMPCSettings
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.terrain.implicit_corner import ImplicitCoupling, OffroadQuarterCarPlant
from mr_cosim.components.terrain.offroad_quarter_car import QuasiStaticUnsprung, static_equilibrium
from mr_cosim.components.terrain.plut import generate_plut
from mr_cosim.components.terrain.soil import get_soil
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
from mr_cosim.datafiles import default_damper_table

DT = 1e-3
SR = 0.2
PARAMS = QuarterCarParams()


@pytest.fixture(scope="module")
def parts():
    loads = np.r_[np.arange(100.0, 1000.0, 100.0), np.arange(1000.0, 12001.0, 250.0)]
    plut = generate_plut(
        get_soil("dry_sand"), loads_N=loads, slips=np.array([0.0, 0.1, 0.2, 0.3]), progress=False, workers=1
    )
    table = default_damper_table("modNVEP")  # the shipped RD-8041 table
    return plut, table, prediction_damper_force("modNVEP", table), discretise_quarter_car(PARAMS, DT)


def run_plant(plant, cur, road, sr=None):
    rec, loads = [plant.nmpc_state()], [plant.load_N]
    for k in range(cur.size):
        plant.step(cur[k], road[k], sr)
        rec.append(plant.nmpc_state())
        loads.append(plant.load_N)
    return np.array(rec).T, np.array(loads)


@pytest.mark.parametrize("sr_eq_ctrl, slope_deg", [(0.2, 0.0), (0.0, 4.0)])
def test_offroad_prediction_reproduces_plant_shipped_damper(parts, sr_eq_ctrl, slope_deg):
    """Same implicit sample (damper force, load and sinkage solved together) in the casadi
    prediction (5 safeguarded Newton steps, the default) and in the plant helper (brentq on the table): the
    states agree to 1e-6 over 150 samples with the shipped modNVEP table, random dual-rate
    currents and a 0.03 m road ramp (1 m/s road rate)."""
    plut, table, force, model = parts
    theta = math.radians(slope_deg)
    plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table), plut, PARAMS, SR, DT, sr_eq=SR, slope_rad=theta)
    n = 150
    rng = np.random.default_rng(2)
    cur = np.repeat(rng.uniform(0.0, 1.1, n // 10), 10)
    road = 0.03 * np.clip((np.arange(1, n + 1) - 20) / 30.0, 0.0, 1.0)  # samples k+1 ...
    x0 = plant.nmpc_state()
    rec, loads = run_plant(plant, cur, road)
    # no chatter: the massless wheel follows the 1 m/s road ramp plus the sinkage change of a
    # few hundred N of load change per ms at dz/dF ~ 1e-5 m/N, i.e. well below 2 m/s
    assert np.max(np.abs(rec[3])) < 2.0
    assert np.ptp(rec[2]) > 0.01  # the wheel rode the ramp
    z_c = static_equilibrium(plut, PARAMS, sr_eq_ctrl).z_eq_m
    corr = static_equilibrium(plut, PARAMS, SR).z_eq_m - z_c  # Eqs. 6.21-6.22
    cp = ImplicitCoupling.build(model, PARAMS, z_c, theta)
    pred = OffroadPrediction(cp, force, 8896.0, n_knots=plut.loads_N.size)  # whole column
    x0c = x0.copy()
    x0c[[0, 2]] -= corr
    X, F, L, R = (np.asarray(a) for a in pred.function(n)(x0c, cur, road, pred.window(plut, SR, x0c)))
    np.testing.assert_allclose(X[0] + corr, rec[0], atol=1e-6)
    np.testing.assert_allclose(X[2] + corr, rec[2], atol=1e-6)
    np.testing.assert_allclose(X[1], rec[1], atol=1e-6)
    np.testing.assert_allclose(X[3], rec[3], atol=1e-6)
    np.testing.assert_allclose(X[4], rec[4], atol=1e-12)  # current lag
    np.testing.assert_allclose(L[0], loads, rtol=1e-9)
    assert np.max(np.abs(R)) < 1e-6  # the Newton iterations converged in every sample


def test_window_is_the_table_inside_and_reproduces_the_plant(parts):
    """With 16 knots around the load the prediction equals the whole-column one while the
    predicted loads stay inside the window (a gentle 5 mm ramp)."""
    plut, table, force, model = parts
    plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table), plut, PARAMS, SR, DT, sr_eq=SR)
    n = 100
    cur = np.repeat([0.0, 0.5, 1.1, 0.2, 0.0, 0.8, 0.3, 0.0, 1.0, 0.4], 10)
    road = 0.005 * np.clip((np.arange(1, n + 1) - 20) / 50.0, 0.0, 1.0)
    x0 = plant.nmpc_state()
    rec, loads = run_plant(plant, cur, road)
    cp = ImplicitCoupling.build(model, PARAMS, static_equilibrium(plut, PARAMS, SR).z_eq_m)
    pred = OffroadPrediction(cp, force, 8896.0, n_knots=16)
    win = pred.window(plut, SR, x0)
    assert win[0] < loads.min() and loads.max() < win[15]
    X, _, L, _ = (np.asarray(a) for a in pred.function(n)(x0, cur, road, win))
    np.testing.assert_allclose(X[2], rec[2], atol=1e-6)
    np.testing.assert_allclose(X[3], rec[3], atol=1e-6)
    np.testing.assert_allclose(L[0], loads, rtol=1e-9)


def test_column_window_and_sinkage_column(parts):
    plut = parts[0]
    loads, col = sinkage_column(plut, 0.15)
    np.testing.assert_allclose(col, 0.5 * (plut.z_m[:, 1] + plut.z_m[:, 2]), rtol=1e-12)
    w = column_window(loads, col, 3600.0, 8)
    assert w.size == 16 and w[0] < 3600.0 < w[7]
    assert column_window(loads, col, 1e9, 8)[7] == loads[-1]  # clamped at the table end
    with pytest.raises(ValueError, match="sr"):
        sinkage_column(plut, float("nan"))


def test_rest_gives_zero_current_and_a_still_horizon(parts):
    """At the controller's equilibrium (plant and controller slip 0.2, flat road) the optimum
    is near 0 A (measured 0.022 A: the modNVEP force at rest is not zero, c_i + F_c
    tanh(-v_i / 4 eps_c) = -21 N at 0 A, so the body drifts by micrometres and the optimiser
    answers with a few per cent of the 1.1 A range) and the predicted wheel stays still."""
    plut, table, force, model = parts
    s = NMPCSettings(n_p=10, hold_samples=10)
    c = OffroadQuarterCarNMPC(
        model,
        plut,
        PARAMS,
        force,
        8896.0,
        np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 5.0]),
        SR,
        s,
        sr_eq_plant=SR,
        sr_eq_controller=SR,
    )
    x = np.zeros(N_STATE)
    x[6] = 1.0
    res = c.step(x, np.zeros(s.n_samples))
    assert res.success and 0.0 <= res.current_A < 0.05
    X = np.asarray(
        c.prediction.function(s.n_samples)(
            x, np.zeros(s.n_samples), np.zeros(s.n_samples), c.prediction.window(plut, SR, x)
        )[0]
    )
    assert np.max(np.abs(X[2])) < 1e-4 and np.max(np.abs(X[3])) < 0.01


def test_offroad_nmpc_measured_slip_bounds_and_hold(parts):
    plut, table, force, model = parts
    s = NMPCSettings(n_p=3, hold_samples=10)
    c = OffroadQuarterCarNMPC(
        model, plut, PARAMS, force, 8896.0, np.ones(7), SR, s, sr_eq_plant=0.0, sr_eq_controller=0.2
    )
    assert c.z_corr_m == pytest.approx(
        static_equilibrium(plut, PARAMS, 0.0).z_eq_m - static_equilibrium(plut, PARAMS, 0.2).z_eq_m
    )
    x = np.zeros(N_STATE)
    x[6] = 1.0
    bump = np.full(s.n_samples, 0.01)
    res = c.step(x, bump)
    assert res.success and 0.0 <= res.current_A <= 1.1 and np.all((res.moves_A >= 0) & (res.moves_A <= 1.1))
    # the held slip is a solver parameter: another measured slip changes the sinkage column
    p02, p00 = c.parameters(x, bump, 0.2), c.parameters(x, bump, 0.0)
    assert np.max(np.abs(p02 - p00)) > 1e-4
    c.reset()
    other = c.step(x, bump, 0.0)
    assert other.success and other.cost != res.cost
    bad = c.step(x, np.full(s.n_samples, np.nan))
    assert bad.status == "failed_hold" and bad.current_A == other.current_A
    bad_slip = c.step(x, bump, float("nan"))
    assert bad_slip.status == "failed_hold" and bad_slip.current_A == other.current_A


def test_plant_helper_matches_quasi_static_unsprung_loop(parts):
    """The helper's end-of-step pair (Z_s, F_d) closes the tyre-soil engineer's load-sinkage loop
    (QuasiStaticUnsprung.solve_load) at the same load."""
    plut, table, _, _ = parts
    plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table), plut, PARAMS, SR, DT, sr_eq=0.0)
    qs = QuasiStaticUnsprung(plut, PARAMS, sr_eq=0.0, tol_N=1e12)
    for k in range(30):
        plant.step(0.3 if k < 15 else 0.9, 0.0)
        L = qs.solve_load(float(plant.xs[0]), plant.F_d_N, SR, 0.0)
        assert L == pytest.approx(plant.load_N, rel=1e-9)
        assert abs(plant.residual_N) < 1e-6


@pytest.mark.slow
def test_plant_helper_matches_the_cosimulated_fmu_plant(tmp_path):
    """A short co-simulation of scenarios/offroad_slope.json (TyreSoil + SprungBody + MRDamper
    under its iterative master, off-road NMPC, +4 deg), TyreSoil on the pure table path
    (tol huge, as the helper): replaying 0.2 s from the recorded state at t = 0.2 s with the
    recorded commands and slip, the helper stays within 5e-5 m (Z_s, Z_us) and 5 N (F_d) of the
    co-simulation (it iterates to rtol 1e-6; measured with the full table and fallback: 4.7e-5 m,
    1.7 N)."""
    import json
    from pathlib import Path

    from fmu_support.cases import plut_test_file

    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.datafiles import load_plut
    from mr_cosim.fmus.builder import ensure_built
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    plut_file = plut_test_file(tmp_path)
    sc = json.loads((Path(__file__).resolve().parents[1] / "scenarios" / "offroad_slope.json").read_text())
    sc.pop("$schema", None)
    sc["stop_time"] = 0.4
    # the helper plant has no dig-in (mr_cosim.components.terrain.longitudinal_contact): switch it off in the FMU too
    sc["components"]["tyre"]["parameters"].update({"plut_file": plut_file, "tol": 1e12, "dig_ratio": 0.0})
    for comp in sc["components"].values():
        if comp["fmu"] == "TractionController":
            comp["parameters"]["plut_file"] = plut_file
    sc["components"]["ctl"]["parameters"]["plut_file"] = plut_file
    sc["recording"]["signals"] += [
        n
        for n in ("body.Zdot_s", "tyre.Zdot_us", "tyre.F_z", "damper.accel_sign")
        if n not in sc["recording"]["signals"]
    ]
    sc["kpis"], sc["plots"] = [], []
    path = tmp_path / "offroad_short.json"
    path.write_text(json.dumps(sc))
    prep = prepare(path, None, lambda n: ensure_built([n])[n], kpi_registry())
    result, _ = run_prepared(prep, None, progress=False, plots=False)
    assert result.complete, result.error
    df = result.frame
    assert df["ctl.I_cmd"].max() > 0.05  # the off-road NMPC acts
    plut = load_plut(plut_file)
    table = default_damper_table("modNVEP")
    k0, n = 200, 200
    r = df.iloc[k0]
    damper = MRDamper("modNVEP", table, warn_on_clip=False)
    st = damper.get_state()
    st.update(
        i_eff_A=float(r["damper.I_eff"]),
        v_prev_mps=float(r["body.Zdot_s"] - r["tyre.Zdot_us"]),
        accel_sign=float(r["damper.accel_sign"]),
    )
    damper.set_state(st)
    plant = OffroadQuarterCarPlant(
        damper, plut, PARAMS, 0.0, DT, sr_eq=0.0, slope_rad=sc["components"]["tyre"]["parameters"]["slope"]
    )
    plant.xs = np.array([r["body.Z_s"], r["body.Zdot_s"]])
    plant.Z_us_m, plant.Zdot_us_m_s = float(r["tyre.Z_us"]), float(r["tyre.Zdot_us"])
    plant.F_d_N, plant.load_N = float(r["damper.F_d"]), float(r["tyre.F_z"])
    I_cmd, slip = df["ctl.I_cmd"].to_numpy(), df["tyre.slip"].to_numpy()
    got = []
    for k in range(k0, k0 + n):
        # the recorder samples the command at the end of the macro step that used it
        plant.step(I_cmd[k + 1], 0.0, slip[k + 1])
        got.append([plant.xs[0], plant.Z_us_m, plant.F_d_N])
    got = np.array(got)
    ref = df[["body.Z_s", "tyre.Z_us", "damper.F_d"]].to_numpy()[k0 + 1 : k0 + n + 1]
    err = np.max(np.abs(got - ref), axis=0)
    assert err[0] < 5e-5 and err[1] < 5e-5 and err[2] < 5.0, err
    assert np.ptp(ref[:, 2]) > 50.0  # the damper force moved over the window
