"""NMPC controller FMU (fmus/nmpc_quarter_car_fmu.py) driven through its built binary (fmpy).

The generic FMI conformance (validate_fmu, lifecycle, state round trip, on-road FMU = components
to 1e-12, bad parameters/inputs -> fmi2Error) is in tests/test_fmu_conformance.py (case in
tests/fmu_support/cases.py).  Here: the off-road prediction against the component, the dual-rate
controller grid, the automatic Eq. 6.20 normalisation, the failure path (hold, status 2, in
bounds) and preview behaviour.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_support.harness import FMI_ERROR, FMI_OK, Instance, close, damper_data_file

from mr_cosim.components.control.nmpc.offroad import OffroadQuarterCarNMPC
from mr_cosim.components.control.nmpc.prediction import discretise_quarter_car, prediction_damper_force
from mr_cosim.components.control.nmpc.quarter_car import NMPCSettings
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.road.profiles import SPEED_30MPH_MPS, FlatRoad, StepBump
from mr_cosim.components.terrain.plut import generate_plut
from mr_cosim.components.terrain.soil import get_soil
from mr_cosim.components.vehicle.closed_loop import QuarterCarPlant, passive_output_scales, simulate_closed_loop
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
from mr_cosim.datafiles import save_plut
from mr_cosim.fmus.mr_damper_fmu import load_damper_table

NAME = "QuarterCarNMPCController"
SCALES = (0.02, 0.01, 0.02, 0.2, 0.4, 0.5, 5.0)
SCALE_PARAMS = {f"y_scale[{i}]": v for i, v in enumerate(SCALES, start=1)}
RECORD = ["I_cmd", "status", "iterations", "cost", "n_solves", "n_failed"]


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    from mr_cosim.fmus.builder import ensure_built

    return ensure_built([NAME], tmp_path_factory.mktemp("nmpc_fmu"))[NAME]


@pytest.fixture(scope="module")
def data_file(tmp_path_factory) -> str:
    return str(damper_data_file(tmp_path_factory.mktemp("damper")))


@pytest.fixture(scope="module")
def plut_file(tmp_path_factory) -> str:
    loads = np.r_[np.arange(100.0, 1000.0, 100.0), np.arange(1000.0, 12001.0, 250.0)]
    table = generate_plut(
        get_soil("dry_sand"), loads_N=loads, slips=np.array([0.0, 0.1, 0.2, 0.3]), progress=False, workers=1
    )
    return str(save_plut(tmp_path_factory.mktemp("plut") / "plut_dry_sand_small.npz", table))


def quiet_inputs(**extra: float) -> dict[str, float]:
    out = {"Z_s": 0.0, "Zdot_s": 0.0, "Z_us": 0.0, "Zdot_us": 0.0, "I_eff": 0.0, "accel_sign": 1.0, "Z_r": 0.0}
    out.update({f"preview[{k}]": 0.0 for k in range(1, 31)})
    out.update(extra)
    return out


def offroad_inputs(t: float) -> dict[str, float]:
    w = 2 * math.pi * 2.0
    road = lambda tau: 0.015 * (1 - math.cos(2 * math.pi * 3.0 * tau)) / 2  # noqa: E731
    u = quiet_inputs(
        Z_s=0.005 * math.sin(w * t),
        Zdot_s=0.005 * w * math.cos(w * t),
        Z_us=0.003 * math.sin(w * t + 0.5),
        Zdot_us=0.003 * w * math.cos(w * t + 0.5),
        I_eff=0.2 + 0.1 * math.sin(w * t),
        Z_r=road(t),
    )
    u.update({f"preview[{k}]": road(t + 0.01 * k) for k in range(1, 31)})
    return u


def run(fmu, params, inputs, steps, name="nmpc"):
    inst = Instance(fmu, name)
    try:
        assert inst.initialise(params) == FMI_OK, inst.messages
        return inst.run(inputs, steps, RECORD)
    finally:
        inst.free()


def test_offroad_fmu_matches_component(fmu, data_file, plut_file):
    """Off-road prediction (Section 6.6.4): FMU = OffroadQuarterCarNMPC with the same settings and
    the road linearly interpolated to samples k+1 ... k+N, to 1e-12, over 6 dual-rate steps."""
    params = {
        "prediction": "off_road",
        "plut_file": plut_file,
        "data_file": data_file,
        "N_p": 4,
        "slip": 0.2,
        "sr_eq_plant": 0.1,
        **SCALE_PARAMS,
    }
    steps = [0.01] * 6
    got = run(fmu, params, offroad_inputs, steps)
    from mr_cosim.datafiles import load_plut

    table = load_damper_table(data_file, "modNVEP")
    params_qc = QuarterCarParams()
    nmpc = OffroadQuarterCarNMPC(
        discretise_quarter_car(params_qc, 1e-3),
        load_plut(plut_file),
        params_qc,
        prediction_damper_force("modNVEP", table),
        8896.0,
        np.array(SCALES),
        0.2,
        NMPCSettings(n_p=4),
        sr_eq_plant=0.1,
    )
    rows, t = [], 0.0
    for k, dt in enumerate(steps):
        u = offroad_inputs(t)
        x = np.array([u["Z_s"], u["Zdot_s"], u["Z_us"], u["Zdot_us"], u["I_eff"], u["Zdot_s"] - u["Zdot_us"], 1.0])
        road = np.interp(
            1e-3 * np.arange(1, 41), 0.01 * np.arange(31), [u["Z_r"]] + [u[f"preview[{j}]"] for j in range(1, 31)]
        )
        res = nmpc.step(x, road)
        rows.append([res.current_A, {"optimal": 0, "max_iter": 1}[res.status], res.iterations, res.cost, k + 1, 0])
        t += dt
    ref = np.array(rows)
    assert close(got, ref, rel=1e-12)
    assert np.ptp(ref[:, 3]) > 0.0  # the cost follows the changing measurements
    assert np.all((got[:, 0] >= 0.0) & (got[:, 0] <= 1.1))


def test_dual_rate_grid_solves_every_hold_samples_steps(fmu, data_file):
    """At 1 ms communication steps the 10 ms controller solves at t = 0, 10, 20 ms ... and holds."""
    params = {"data_file": data_file, "N_p": 3, **SCALE_PARAMS}
    got = run(fmu, params, offroad_inputs, [1e-3] * 35)
    n_solves = got[:, RECORD.index("n_solves")]
    assert list(n_solves) == [1] * 10 + [2] * 10 + [3] * 10 + [4] * 5
    i_cmd = got[:, 0]
    for block in (i_cmd[0:10], i_cmd[10:20], i_cmd[20:30]):
        assert np.all(block == block[0])  # held between solves (Eq. 6.8 ZOH)


def test_automatic_scales_are_the_passive_bump_response(fmu, data_file):
    """y_scale all 0: Eq. 6.20 normalisation = 2 max|y| of the MRPassive response to the 0.02 m step at
    30 mph from equilibrium; equal to passing those scales explicitly."""
    table = load_damper_table(data_file, "modNVEP")
    plant = QuarterCarPlant(MRDamper("modNVEP", table, warn_on_clip=False), dt_s=1e-3)
    simulate_closed_loop(plant, FlatRoad(), 1.0)
    scales = passive_output_scales(plant, StepBump.for_speed(SPEED_30MPH_MPS), 3.0)
    explicit = {f"y_scale[{i}]": float(v) for i, v in enumerate(scales, start=1)}
    auto = run(fmu, {"data_file": data_file, "N_p": 3}, offroad_inputs, [0.01] * 4, "auto")
    given = run(fmu, {"data_file": data_file, "N_p": 3, **explicit}, offroad_inputs, [0.01] * 4, "given")
    assert np.array_equal(auto, given)


def test_zero_disturbance_gives_near_zero_current_and_preview_acts(fmu, data_file):
    """At the passive static equilibrium (the damper's offset force c_i deflects it slightly) with a
    flat preview the optimum is (near) 0 A; a 2 cm step in the preview (not yet under the wheel:
    Z_r = 0) enters the optimised (Eq. 6.20) cost."""
    plant = QuarterCarPlant(MRDamper("modNVEP", load_damper_table(data_file, "modNVEP"), warn_on_clip=False), dt_s=1e-3)
    simulate_closed_loop(plant, FlatRoad(), 2.0)
    x = plant.nmpc_state()
    eq = dict(zip(("Z_s", "Zdot_s", "Z_us", "Zdot_us", "I_eff"), map(float, x[:5])))
    params = {"data_file": data_file, **SCALE_PARAMS}
    flat = run(fmu, params, lambda t: quiet_inputs(**eq), [0.01], "flat")
    ahead = {f"preview[{k}]": 0.02 for k in range(3, 31)}
    bump = run(fmu, params, lambda t: quiet_inputs(**eq, **ahead), [0.01], "bump")
    assert flat[0, 0] < 1e-3
    cost = RECORD.index("cost")
    assert bump[0, cost] > 10.0 * flat[0, cost] + 1e-6  # the previewed bump enters the predicted cost
    assert bump[0, 1] in (0.0, 1.0) and 0.0 <= bump[0, 0] <= 1.1


def test_solver_failure_holds_last_current_and_reports_status(fmu, data_file):
    """A state that overflows the prediction (finite inputs, non-finite prediction) -> status 2,
    I_cmd = the last applied current, finite and in bounds; the controller recovers afterwards."""
    params = {"data_file": data_file, "N_p": 3, **SCALE_PARAMS}

    def inputs(t: float) -> dict[str, float]:
        if 0.015 < t < 0.035:
            return quiet_inputs(Z_s=1e300, Zdot_s=-1e300)
        return offroad_inputs(t)

    got = run(fmu, params, inputs, [0.01] * 5, "fail")
    status, i_cmd, failed = got[:, 1], got[:, 0], got[:, RECORD.index("n_failed")]
    assert list(status[2:4]) == [2.0, 2.0] and status[0] != 2.0 and status[4] != 2.0
    assert i_cmd[2] == i_cmd[1] and i_cmd[3] == i_cmd[1]
    assert list(failed) == [0, 0, 1, 2, 2]
    assert np.all(np.isfinite(got)) and np.all((i_cmd >= 0.0) & (i_cmd <= 1.1))


@pytest.mark.parametrize("bad", [("soil", "moon_dust"), ("plut_file", "no_such_plut.npz"), ("slip", 3.0)])
def test_offroad_bad_parameter_is_an_error_naming_it(fmu, data_file, plut_file, bad):
    params = {"prediction": "off_road", "plut_file": plut_file, "data_file": data_file, "N_p": 3, **SCALE_PARAMS}
    params[bad[0]] = bad[1]
    inst = Instance(fmu, "bad")
    try:
        assert inst.initialise(params) == FMI_ERROR
        assert any(bad[0] in m for m in inst.errors()), inst.messages
    finally:
        inst.free()


def test_full_car_automatic_scales_and_rear_preview(tmp_path_factory, data_file):
    """Full-car FMU: y_scale all 0 = full_car_output_scales of the passive plant over the 0.02 m step at
    90 km/h (equal to passing them explicitly); a bump previewed under the rear wheels only enters the cost."""
    from mr_cosim.components.control.nmpc.full_car import Q_SECTION_7_3_2, full_car_output_scales
    from mr_cosim.components.road.profiles import FullCarRoad
    from mr_cosim.components.vehicle.full_car import CORNERS
    from mr_cosim.components.vehicle.full_car_loop import FullCarPlant, simulate_full_car
    from mr_cosim.fmus.builder import ensure_built

    path = ensure_built(["FullCarNMPCController"], tmp_path_factory.mktemp("fc_fmu"))["FullCarNMPCController"]
    table = load_damper_table(data_file, "modNVEP")
    plant = FullCarPlant(tuple(MRDamper("modNVEP", table, warn_on_clip=False) for _ in CORNERS))
    simulate_full_car(plant, FullCarRoad(FlatRoad(), 2.7, 25.0), 1.0)
    run_ = simulate_full_car(plant, FullCarRoad(StepBump.for_speed(25.0), 2.7, 25.0), 3.0)
    scales = full_car_output_scales(run_["Y"][:25], Q_SECTION_7_3_2)
    explicit = {f"y_scale[{i}]": float(v) for i, v in enumerate(scales, start=1)}
    record = ["I_cmd_FL", "I_cmd_RR", "status", "cost"]

    def go(params, inputs, name):
        inst = Instance(path, name)
        try:
            assert inst.initialise(params) == FMI_OK, inst.messages
            return inst.run(inputs, [0.01] * 2, record)
        finally:
            inst.free()

    rear_bump = {f"preview_{c}[{k}]": 0.02 for c in ("RL", "RR") for k in range(2, 31)}
    auto = go({"data_file": data_file}, lambda t: rear_bump, "auto")
    given = go({"data_file": data_file, **explicit}, lambda t: rear_bump, "given")
    flat = go({"data_file": data_file, **explicit}, lambda t: {}, "flat")
    assert np.array_equal(auto, given)
    assert given[0, 3] > 10.0 * flat[0, 3] + 1e-6
    assert np.all((given[:, :2] >= 0.0) & (given[:, :2] <= 1.1))


def test_offroad_takes_the_measured_slip_or_the_parameter(data_file, plut_file, tmp_path):
    """Off-road prediction (in process): the held slip of each solve is the input sr_measured with
    slip_source = measured (default) and the parameter slip with slip_source = parameter."""
    from mr_cosim.fmus.nmpc_quarter_car_fmu import QuarterCarNMPCController

    seen: list = []

    def solve_with(source: str, sr_in: float) -> float:
        slave = QuarterCarNMPCController(instance_name=f"off_{source}", resources=str(tmp_path))
        slave.values.update(
            {
                "prediction": "off_road",
                "plut_file": plut_file,
                "data_file": data_file,
                "N_p": 3,
                "slip": 0.2,
                "slip_source": source,
                **SCALE_PARAMS,
            }
        )
        slave.initialise()
        step = slave.nmpc.step
        slave.nmpc.step = lambda *a: seen.append(a[2:]) or step(*a)  # record the held-slip argument
        slave.values.update(quiet_inputs(sr_measured=sr_in, **{f"preview[{k}]": 0.01 for k in range(1, 31)}))
        slave.step(0.0, 0.01)
        assert 0.0 <= slave.values["I_cmd"] <= 1.1 and slave.values["status"] == 0.0
        return float(slave.values["cost"])

    c_meas = solve_with("measured", 0.0)
    assert seen[-1] == (0.0,)
    c_par = solve_with("parameter", 0.0)
    assert seen[-1] == ()
    assert c_meas != c_par  # slip 0.0 vs 0.2 changes the predicted sinkage
