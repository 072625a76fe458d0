"""Controller FMUs (QuarterCarController, FullCarController) through fmpy's FMI 2.0 API.

Reuses the FMU engineer's harness (tests/fmu_support): the FMUs are built once per session with
``mr_cosim.fmus.builder.ensure_built`` and driven as compiled binaries, then compared with the
components/control/classical laws stepped with the same held inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from fmu_support.harness import FMI_ERROR, FMI_OK, FMI_WARNING, Instance, close, damper_data_file

from mr_cosim.components.control.classical import (
    PID,
    AdaptiveCascadePID,
    AdaptiveGains,
    AdaptivePID,
    ForceToCurrent,
    FullCarPID,
    HookController,
)
from mr_cosim.components.vehicle.full_car import CORNERS

NAMES = ("QuarterCarController", "FullCarController")
STEPS = [0.01] * 20 + [0.004] * 10 + [0.013] * 10
ADAPTIVE = dict(P1=0.2, P2=0.3, P3=0.6, I1=0.5, I2=0.1, I3=0.4, D1=0.002, D2=0.001, D3=0.003)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    from mr_cosim.fmus.builder import ensure_built

    return ensure_built(NAMES, tmp_path_factory.mktemp("controller_fmus"))


@pytest.fixture(scope="module")
def data_file(tmp_path_factory) -> str:
    return str(damper_data_file(tmp_path_factory.mktemp("damper")))


def qc_inputs(t: float) -> dict[str, float]:
    w = 2 * math.pi * 1.7
    zs, zus = 0.3 * math.cos(w * t), -0.4 * math.sin(2.3 * w * t)
    return {
        "Zdd_s": -3.0 * math.sin(w * t + 0.4),
        "Zdot_s": zs,
        "Zdot_us": zus,
        "x_rel": 0.01 * math.sin(w * t),
        "v_rel": zs - zus,
    }


def fc_inputs(t: float) -> dict[str, float]:
    out = {"Zdd_b": -2.5 * math.sin(9.0 * t), "phidd": 1.5 * math.cos(7.0 * t), "thetadd": -2.0 * math.sin(5.0 * t + 1)}
    for i, c in enumerate(CORNERS):
        out[f"x_rel_{c}"] = 0.01 * math.sin(6.0 * t + i)
        out[f"v_rel_{c}"] = 0.3 * math.cos(6.0 * t + i)
    return out


def run_fmu(path, params, inputs, steps, record):
    inst = Instance(path, "ctl")
    try:
        assert inst.initialise(params) == FMI_OK, inst.messages
        return inst.run(inputs, steps, record)
    finally:
        inst.slave.terminate()
        inst.free()


def run_component(ctl, inputs, steps) -> np.ndarray:
    t, rows = 0.0, []
    for dt in steps:
        rows.append(np.atleast_1d(ctl.step(inputs(t), dt)))
        t += dt
    return np.array(rows)


@pytest.mark.parametrize("name", NAMES)
def test_model_description_is_valid_with_feedthrough(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    md = read_model_description(str(fmus[name]))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canHandleVariableCommunicationStepSize
    cmd = [u for u in md.outputs if u.variable.name.startswith("I_cmd")]
    assert cmd and all(u.dependencies for u in cmd)  # the command responds to the inputs at t


def _quarter_cases(data_file):
    from mr_cosim.fmus.mr_damper_fmu import load_damper_table

    mapper = ForceToCurrent("modNVEP", load_damper_table(data_file, "modNVEP"))
    return {
        "pid": (
            {"mode": "pid", "K_P": 0.4, "K_I": 1.5, "K_D": 0.01, "T_f": 0.015},
            lambda: PID(0.4, 1.5, 0.01, tf_s=0.015),
        ),
        "adaptive_pid": (
            {"mode": "adaptive_pid", **ADAPTIVE, "x_norm": 0.03, "v_norm": 1.0},
            lambda: AdaptivePID(AdaptiveGains(**ADAPTIVE, x_norm_m=0.03, v_norm_mps=1.0)),
        ),
        "skyhook": (
            {"mode": "skyhook", "c_sky": 2500.0, "data_file": data_file},
            lambda: HookController(mapper, "skyhook", "on_off", c_sky=2500.0),
        ),
        "hybrid": (
            {
                "mode": "hybrid",
                "variant": "continuous",
                "c_sky": 2000.0,
                "c_gnd": 1200.0,
                "mu": 0.4,
                "c_min": 50.0,
                "data_file": data_file,
            },
            lambda: HookController(mapper, "hybrid", "continuous", c_sky=2000.0, c_gnd=1200.0, mu=0.4, c_min=50.0),
        ),
    }


@pytest.mark.parametrize("mode", ["pid", "adaptive_pid", "skyhook", "hybrid"])
def test_quarter_car_fmu_matches_component_law(fmus, data_file, mode):
    params, factory = _quarter_cases(data_file)[mode]
    got = run_fmu(fmus["QuarterCarController"], params, qc_inputs, STEPS, ["I_cmd"])
    ref = run_component(factory(), qc_inputs, STEPS)
    assert close(got, ref, rel=1e-12)
    assert np.ptp(ref) > 0.1  # the law is active on these signals
    assert np.all((got >= 0.0) & (got <= 1.1))


def test_full_car_fmu_matches_component_laws(fmus):
    roll = {**ADAPTIVE}
    params = {
        "mode": "cascade",
        "K_P": 0.3,
        "K_I": 0.2,
        "K_D": 0.0,
        "K_P_pitch": 0.8,
        "K_I_pitch": 0.1,
        "K_D_pitch": 0.001,
        **roll,
    }
    record = [f"I_cmd_{c}" for c in CORNERS]
    got = run_fmu(fmus["FullCarController"], params, fc_inputs, STEPS, record)
    ref = run_component(AdaptiveCascadePID((0.3, 0.2, 0.0), (0.8, 0.1, 0.001), AdaptiveGains(**roll)), fc_inputs, STEPS)
    assert close(got, ref, rel=1e-12) and np.ptp(ref) > 0.1
    got = run_fmu(
        fmus["FullCarController"], {"mode": "pid", "K_P": 0.3, "K_I": 0.9, "K_D": 0.01}, fc_inputs, STEPS, record
    )
    assert close(got, run_component(FullCarPID(0.3, 0.9, 0.01), fc_inputs, STEPS), rel=1e-12)
    assert np.all(got == got[:, :1])  # one current to all corners


def test_command_is_feedthrough_and_held_over_the_step(fmus):
    inst = Instance(fmus["QuarterCarController"], "ft")
    try:
        assert inst.initialise({"mode": "pid", "K_P": 0.5}) == FMI_OK
        inst.set(Zdd_s=-1.0)
        assert inst.get(["I_cmd"])[0] == pytest.approx(0.5)  # read before doStep: u(t) from the inputs at t
        assert inst.step(0.01) == FMI_OK
        assert inst.get(["I_cmd"])[0] == pytest.approx(0.5)  # the value held over [t, t + h]
        inst.set(Zdd_s=-5.0)
        assert inst.get(["I_cmd"])[0] == 1.1  # clipped to I_max
    finally:
        inst.free()


def test_state_save_restore_and_serialise_is_bit_identical(fmus):
    params = {"mode": "adaptive_pid", **ADAPTIVE}
    inst, fresh = Instance(fmus["QuarterCarController"], "s1"), Instance(fmus["QuarterCarController"], "s2")
    try:
        assert inst.initialise(params) == FMI_OK
        inst.run(qc_inputs, STEPS[:15], ["I_cmd"])
        t0, state = inst.time, inst.slave.getFMUstate()
        blob = inst.slave.serializeFMUstate(state)
        ref = inst.run(qc_inputs, STEPS[15:], ["I_cmd", "K_P_eff"])
        assert fresh.initialise(params) == FMI_OK
        fresh.slave.setFMUstate(fresh.slave.deSerializeFMUstate(blob))
        fresh.time = t0
        assert np.array_equal(fresh.run(qc_inputs, STEPS[15:], ["I_cmd", "K_P_eff"]), ref)
    finally:
        inst.free()
        fresh.free()


def test_hard_mode_flags_the_30_s_limit(fmus):
    inst = Instance(fmus["QuarterCarController"], "hard")
    try:
        inst.slave.setDebugLogging(True, [])
        assert inst.initialise({"mode": "passive_hard"}) == FMI_OK
        rows = inst.run(lambda t: {}, [1.0] * 29, ["I_cmd", "hard_limit_exceeded"])
        assert np.all(rows[:, 0] == 1.0) and np.all(rows[:, 1] == 0.0)
        rows = inst.run(lambda t: {}, [1.0] * 3, ["hard_limit_exceeded", "time_at_hard"])
        assert rows[-1, 0] == 1.0 and rows[-1, 1] == pytest.approx(32.0)
        assert any(s == FMI_WARNING and "30 s" in m for s, _, m in inst.messages)
    finally:
        inst.free()
    soft = run_fmu(
        fmus["QuarterCarController"],
        {"mode": "passive_soft"},
        lambda t: {},
        [1.0] * 40,
        ["I_cmd", "hard_limit_exceeded"],
    )
    assert np.all(soft == 0.0)


@pytest.mark.parametrize(
    "name, bad",
    [
        ("QuarterCarController", ("mode", "lqr")),
        ("QuarterCarController", ("K_P", math.nan)),
        ("QuarterCarController", ("P2", -0.1)),
        ("QuarterCarController", ("I_max", 0.0)),
        ("QuarterCarController", ("mu", 1.5)),
        ("QuarterCarController", ("model", "BoucWen")),
        ("QuarterCarController", ("data_file", "no_such_damper.json")),
        ("FullCarController", ("mode", "nmpc")),
        ("FullCarController", ("D3", -1.0)),
        ("FullCarController", ("T_f", 0.0)),
    ],
)
def test_invalid_parameter_is_fmi2error_naming_it(fmus, name, bad):
    pname, value = bad
    needs_hook = pname in ("mu", "model", "data_file")
    needs_adaptive = pname in ("P2", "D3")
    mode = (
        "hybrid"
        if needs_hook
        else ("adaptive_pid" if name == "QuarterCarController" else "cascade")
        if needs_adaptive
        else ("pid" if pname != "mode" else value)
    )
    inst = Instance(fmus[name], "bad")
    try:
        params = {"mode": mode, pname: value} if pname != "mode" else {"mode": value}
        assert inst.initialise(params) == FMI_ERROR
        assert any(f"parameter '{pname}'" in m for m in inst.errors()), inst.messages
    finally:
        inst.free()


def test_non_finite_input_is_an_error_naming_it(fmus):
    inst = Instance(fmus["QuarterCarController"], "nan")
    try:
        assert inst.initialise({"mode": "pid", "K_P": 0.5}) == FMI_OK
        inst.set(Zdd_s=math.nan)
        assert inst.step(0.01) == FMI_ERROR
        assert any("input 'Zdd_s'" in m for m in inst.errors())
    finally:
        inst.free()
