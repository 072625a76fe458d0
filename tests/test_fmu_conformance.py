"""FMU conformance suite: one parametrised set of checks over every subsystem FMU.

The FMUs are built once per test session (per xdist worker) into a temporary folder with
``mr_cosim.fmus.builder.ensure_built``.  Each check drives the *built* FMU through fmpy's FMI 2.0 API
(the compiled pythonfmu binary behind our status shim), never the Python class directly.
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from fmu_support.cases import DEDICATED_CASES, Case, all_cases, plut_test_file
from fmu_support.harness import (
    FMI_ERROR,
    FMI_OK,
    Instance,
    built_fmus,
    close,
    damper_data_file,
    expected_error_status,
    has_status_shim,
)

from mr_cosim.components.damper.mr_damper import MODEL_NAMES
from mr_cosim.fmus.builder import slave_class
from mr_cosim.fmus.registry import fmu_names
from mr_cosim.toolchain import find_c_compiler

NAMES = [n for n in fmu_names()]
#: FMUs with a dedicated case (components reference, invalid-parameter list); any other FMU in
#: the registry gets the generic checks with default parameters and held inputs.
NAMES_DEDICATED = [n for n in NAMES if n in DEDICATED_CASES]
#: FMUs with Real inputs (RoadSource is a pure source).
NAMES_WITH_INPUTS = [
    n for n in NAMES if any(v.causality == "input" and v.type == "Real" for v in slave_class(n).VARIABLES)
]
#: FMUs whose states are exact for ZOH inputs over any step (TyreSoil is a per-step discrete
#: model: Eq. 5.1 Euler speed update, backward-difference Zdot_us).
NAMES_EXACT_ZOH = [n for n in NAMES_DEDICATED if n != "TyreSoil"]
STEPS = [1e-3] * 120


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return built_fmus(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def cases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Case]:
    plut = plut_test_file(tmp_path_factory.mktemp("plut")) if "TyreSoil" in NAMES else None
    return all_cases(str(damper_data_file(tmp_path_factory.mktemp("damper"))), plut, tuple(NAMES))


def _run(path: Path, case: Case, steps: list[float], name: str = "inst", inputs=None) -> np.ndarray:
    inst = Instance(path, name)
    try:
        assert inst.initialise(case.parameters) == FMI_OK, inst.messages
        return inst.run(inputs or case.inputs, steps, case.record)
    finally:
        inst.slave.terminate()
        inst.free()


# ----------------------------------------------------------------------------- model description
@pytest.mark.parametrize("name", NAMES)
def test_validate_fmu_reports_no_problems(fmus, name):
    assert validate_fmu(str(fmus[name])) == []
    md = read_model_description(str(fmus[name]))
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    outputs = {v.name for v in md.modelVariables if v.causality == "output"}
    assert {u.variable.name for u in md.outputs} == outputs
    assert {u.variable.name for u in md.initialUnknowns} == outputs  # #131/#193: not empty
    for u in md.outputs:
        assert u.dependencies is not None and all(d.causality == "input" for d in u.dependencies)
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit, v.name


@pytest.mark.parametrize("name", NAMES)
def test_fmu_contents_documentation_and_requirements(fmus, name):
    with zipfile.ZipFile(fmus[name]) as z:
        names = z.namelist()
        doc = z.read("documentation/variables.md").decode()
        html = z.read("documentation/index.html").decode()
        reqs = z.read("resources/requirements.txt").decode().split()
        slave_module = z.read("resources/slavemodule.txt").decode().strip()
    md = read_model_description(str(fmus[name]))
    for v in md.modelVariables:
        assert f"| {v.name} |" in doc and v.name in html
    assert any(r.startswith("numpy") for r in reqs)
    # unique module names (pythonfmu #228): a per-FMU vendored package, no bare 'components'
    assert slave_module.startswith(f"mrcosim_{name.lower()}_")
    assert not any(n.startswith(("resources/components/", "resources/fmus/", "resources/pythonfmu/")) for n in names)
    if find_c_compiler() is not None:
        assert "binaries/linux64/pythonfmu-export.so" in names  # status shim in front of pythonfmu


# ----------------------------------------------------------------------------- lifecycle
@pytest.mark.parametrize("name", NAMES)
def test_lifecycle_reset_and_repeat(fmus, cases, name):
    case = cases[name]
    inst = Instance(fmus[name], "life")
    try:
        runs = []
        for _ in range(2):
            assert inst.initialise(case.parameters) == FMI_OK, inst.messages
            runs.append(inst.run(case.inputs, STEPS[:60], case.record))
            inst.slave.terminate()
            inst.slave.reset()
        assert np.array_equal(runs[0], runs[1])
        assert np.all(np.isfinite(runs[0]))
    finally:
        inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_repeated_instantiation_in_one_process(fmus, cases, name):
    """pythonfmu 0.7.0 over-releases the slave module dict per instantiation (#228)."""
    for k in range(12):
        inst = Instance(fmus[name], f"again{k}")
        assert inst.initialise(cases[name].parameters) == FMI_OK
        assert inst.step(1e-3) == FMI_OK
        inst.slave.terminate()
        inst.free()


@pytest.mark.parametrize("name", NAMES)
def test_two_instances_are_independent(fmus, cases, name):
    case = cases[name]
    solo = _run(fmus[name], case, STEPS[:40])
    other_inputs = lambda t: {k: 0.5 * v for k, v in case.inputs(t + 0.3).items()}  # noqa: E731
    a, b = Instance(fmus[name], "a"), Instance(fmus[name], "b")
    try:
        assert a.initialise(case.parameters) == FMI_OK and b.initialise(case.parameters) == FMI_OK
        rows = []
        for dt in STEPS[:40]:
            b.set(**other_inputs(b.time))
            assert b.step(dt) == FMI_OK
            a.set(**case.inputs(a.time))
            assert a.step(dt) == FMI_OK
            rows.append(a.get(case.record))
        assert np.array_equal(np.array(rows), solo)
    finally:
        a.free()
        b.free()


def test_all_fmu_types_together_in_one_process(fmus, cases):
    solo = {n: _run(fmus[n], cases[n], STEPS[:30]) for n in NAMES}
    insts = {n: Instance(fmus[n], f"together_{n}") for n in NAMES}
    try:
        for n, inst in insts.items():
            assert inst.initialise(cases[n].parameters) == FMI_OK
        rows = {n: [] for n in NAMES}
        for dt in STEPS[:30]:
            for n, inst in insts.items():
                inst.set(**cases[n].inputs(inst.time))
                assert inst.step(dt) == FMI_OK
                rows[n].append(inst.get(cases[n].record))
        for n in NAMES:
            assert np.array_equal(np.array(rows[n]), solo[n]), n
    finally:
        for inst in insts.values():
            inst.free()


@pytest.mark.parametrize("name", NAMES_EXACT_ZOH)
def test_variable_steps_equal_uniform_steps(fmus, cases, name):
    """Inputs held on a 4 ms grid: 1 ms steps and mixed 1-4 ms steps agree at the grid points
    (exact ZOH; only rounding differs)."""
    case = cases[name]
    from fmu_support.cases import _held

    held = _held(case.inputs, 4e-3)
    uniform = _run(fmus[name], case, [1e-3] * 80, inputs=held)[3::4]
    pattern = [4e-3, 2e-3, 2e-3, 1e-3, 3e-3, 3e-3, 1e-3]  # each group sums to 4 ms
    steps, grid_rows = [], []
    while sum(steps) < 80e-3 - 1e-12:
        for dt in pattern:
            steps.append(dt)
    steps = steps[: len(steps)]
    inst = Instance(fmus[name], "var")
    try:
        assert inst.initialise(case.parameters) == FMI_OK
        for dt in steps:
            inst.set(**held(inst.time))
            assert inst.step(dt) == FMI_OK
            if abs(inst.time / 4e-3 - round(inst.time / 4e-3)) < 1e-6 and len(grid_rows) < len(uniform):
                grid_rows.append(inst.get(case.record))
    finally:
        inst.free()
    assert close(np.array(grid_rows), uniform, rel=1e-10)


# ----------------------------------------------------------------------------- FMU state
@pytest.mark.parametrize("name", NAMES)
def test_state_get_set_serialise_is_bit_identical(fmus, cases, name):
    case = cases[name]
    inst = Instance(fmus[name], "state")
    fresh = Instance(fmus[name], "fresh")
    try:
        assert inst.initialise(case.parameters) == FMI_OK
        inst.run(case.inputs, STEPS[:25], case.record)
        t_saved = inst.time
        state = inst.slave.getFMUstate()
        blob = inst.slave.serializeFMUstate(state)
        reference = inst.run(case.inputs, STEPS[:40], case.record)

        inst.slave.setFMUstate(state)  # rewind the same instance
        inst.time = t_saved
        assert np.array_equal(inst.run(case.inputs, STEPS[:40], case.record), reference)

        assert fresh.initialise(case.parameters) == FMI_OK  # restore into another instance
        restored = fresh.slave.deSerializeFMUstate(blob)
        fresh.slave.setFMUstate(restored)
        fresh.time = t_saved
        assert np.array_equal(fresh.run(case.inputs, STEPS[:40], case.record), reference)
        inst.slave.freeFMUstate(state)
        fresh.slave.freeFMUstate(restored)
    finally:
        inst.free()
        fresh.free()


def test_a_state_saved_with_other_parameters_rebuilds_the_model(fmus, cases):
    """A state serialised by an instance built with other parameters (here another damper model)
    restores those parameters and the model built from them: the receiver then continues exactly
    as the sender does."""
    from fmu_support.cases import mr_damper_case

    data_file = cases["MRDamper"].parameters["data_file"]
    sender_case, receiver_case = mr_damper_case(data_file, "NVEP"), mr_damper_case(data_file, "modNVEP")
    sender, receiver = Instance(fmus["MRDamper"], "sender"), Instance(fmus["MRDamper"], "receiver")
    try:
        assert sender.initialise(sender_case.parameters) == FMI_OK
        assert receiver.initialise(receiver_case.parameters) == FMI_OK
        sender.run(sender_case.inputs, STEPS[:20], sender_case.record)
        t_saved = sender.time
        blob = sender.slave.serializeFMUstate(sender.slave.getFMUstate())
        reference = sender.run(sender_case.inputs, STEPS[:30], sender_case.record)
        restored = receiver.slave.deSerializeFMUstate(blob)
        receiver.slave.setFMUstate(restored)
        receiver.time = t_saved
        assert np.array_equal(receiver.run(sender_case.inputs, STEPS[:30], sender_case.record), reference)
        receiver.slave.freeFMUstate(restored)
    finally:
        sender.free()
        receiver.free()


@pytest.mark.parametrize("name", NAMES)
def test_rollback_after_a_step(fmus, cases, name):
    case = cases[name]
    inst = Instance(fmus[name], "rollback")
    try:
        assert inst.initialise(case.parameters) == FMI_OK
        inst.run(case.inputs, STEPS[:10], case.record)
        t0, state = inst.time, inst.slave.getFMUstate()
        inst.set(**case.inputs(t0))
        assert inst.step(5e-3) == FMI_OK  # a trial step ...
        trial = inst.get(case.record)
        inst.slave.setFMUstate(state)  # ... rejected: redo it as two half steps
        inst.time = t0
        inst.set(**case.inputs(t0))
        assert inst.step(2.5e-3) == FMI_OK and inst.step(2.5e-3) == FMI_OK
        if case.exact_zoh:
            assert close(inst.get(case.record), trial, rel=1e-10)
        inst.slave.setFMUstate(state)
        inst.time = t0
        inst.set(**case.inputs(t0))
        assert inst.step(5e-3) == FMI_OK
        assert np.array_equal(inst.get(case.record), trial)
    finally:
        inst.free()


# ----------------------------------------------------------------------------- physics
@pytest.mark.parametrize("name", NAMES_DEDICATED)
def test_matches_components_model(fmus, cases, name):
    case = cases[name]
    steps = [1e-3] * 60 + [2.5e-3] * 20 + [0.7e-3] * 10
    fmu = _run(fmus[name], case, steps)
    ref = case.reference(case, steps)
    assert fmu.shape == ref.shape
    assert close(fmu, ref, rel=1e-12)
    assert np.ptp(ref, axis=0).max() > 0.0  # the run is not trivially constant


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_damper_fmu_every_model_matches_component(fmus, cases, model):
    from fmu_support.cases import mr_damper_case

    case = mr_damper_case(cases["MRDamper"].parameters["data_file"], model)
    steps = [1e-3] * 80
    assert close(_run(fmus["MRDamper"], case, steps), case.reference(case, steps), rel=1e-12)


@pytest.mark.parametrize("name", NAMES_DEDICATED)
def test_simulate_fmu_with_structured_input(fmus, cases, name):
    case = cases[name]
    md = read_model_description(str(fmus[name]))
    in_names = [v.name for v in md.modelVariables if v.causality == "input"]
    dt, n = 1e-3, 50
    kwargs = {}
    if in_names:
        times = np.arange(n + 1) * dt
        signal = np.zeros(len(times), dtype=[("time", float)] + [(k, float) for k in in_names])
        signal["time"] = times
        for i, t in enumerate(times):
            for k, v in case.inputs(float(t)).items():
                signal[k][i] = v
        kwargs["input"] = signal
    result = simulate_fmu(
        str(fmus[name]),
        start_time=0.0,
        stop_time=n * dt,
        step_size=dt,
        output_interval=dt,
        start_values=case.parameters,
        output=case.record,
        **kwargs,
    )
    got = np.column_stack([result[k] for k in case.record])
    assert np.all(np.isfinite(got))
    ref = case.reference(case, [dt] * n)  # fmpy applies u(t_k) before doStep(t_k): same ZOH inputs
    assert close(got[1 : n + 1], ref, rel=1e-9)


# ----------------------------------------------------------------------------- failures
@pytest.mark.parametrize("name", NAMES_WITH_INPUTS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_non_finite_input_is_fmi2error_naming_the_input(fmus, cases, name, bad):
    """Every input: a non-finite value makes doStep return fmi2Error naming that input.

    The first input is followed by terminate + reset + a fresh initialisation (the instance is
    usable again after reset); the others recover by restoring the state saved before the bad
    step (FMI 2.0 allows fmi2SetFMUstate after fmi2Error), which keeps FMUs with many inputs and
    an expensive initialisation (the NMPC controllers build their solver there) fast.
    """
    case = cases[name]
    inst = Instance(fmus[name], "bad")
    try:
        names = inst.inputs()
        assert names
        for k, target in enumerate(names):
            if k <= 1:
                assert inst.initialise(case.parameters) == FMI_OK
                inst.run(case.inputs, STEPS[:3], case.record)
                t0, saved = inst.time, inst.slave.getFMUstate()
            inst.set(**{**case.inputs(inst.time), target: bad})
            assert inst.step(1e-3) == expected_error_status(fmus[name])
            assert any(f"input '{target}'" in m for m in inst.errors()), inst.messages
            inst.messages.clear()
            if k == 0:
                inst.slave.freeFMUstate(saved)
                inst.slave.terminate()
                inst.slave.reset()  # the instance is usable again after reset
            else:
                inst.slave.setFMUstate(saved)
                inst.time = t0
        if len(names) == 1:  # the only recovery was the reset
            assert inst.initialise(case.parameters) == FMI_OK
        else:
            inst.slave.freeFMUstate(saved)
        inst.set(**case.inputs(inst.time))
        assert inst.step(1e-3) == FMI_OK  # and it steps normally after the last recovery
    finally:
        inst.free()


@pytest.mark.parametrize("name", NAMES_DEDICATED)
def test_invalid_parameter_is_fmi2error_from_initialisation(fmus, cases, name):
    case = cases[name]
    assert case.bad_parameters
    inst = Instance(fmus[name], "badparam")
    try:
        for pname, value in case.bad_parameters:
            status = inst.initialise({**case.parameters, pname: value})
            init_expected = FMI_ERROR if has_status_shim(fmus[name]) else FMI_OK  # no shim: next doStep fails
            assert status == init_expected, (pname, value)
            assert any(f"parameter '{pname}'" in m for m in inst.errors()), inst.messages
            assert inst.step(1e-3) == expected_error_status(fmus[name])  # stays in error, no crash
            inst.slave.terminate()
            inst.slave.reset()
            inst.messages.clear()
        assert inst.initialise(case.parameters) == FMI_OK  # fixed parameters work after reset
        assert inst.step(1e-3) == FMI_OK
    finally:
        inst.free()


def test_error_recovery_by_restoring_a_saved_state(fmus, cases):
    case = cases["SprungBody"]
    inst = Instance(fmus["SprungBody"], "recover")
    try:
        assert inst.initialise(case.parameters) == FMI_OK
        inst.run(case.inputs, STEPS[:5], case.record)
        t0, state = inst.time, inst.slave.getFMUstate()
        inst.set(F_d=math.nan)
        assert inst.step(1e-3) == expected_error_status(fmus["SprungBody"])
        inst.slave.setFMUstate(state)  # FMI 2.0: after fmi2Error a saved state may be restored
        inst.time = t0
        inst.set(**case.inputs(t0))
        assert inst.step(1e-3) == FMI_OK
    finally:
        inst.free()


def test_wrong_time_and_bad_step_size_are_errors(fmus, cases):
    case = cases["Wheel"]
    inst = Instance(fmus["Wheel"], "time")
    try:
        assert inst.initialise(case.parameters) == FMI_OK
        inst.time = 0.5  # master claims a communication point the FMU is not at
        assert inst.step(1e-3) == expected_error_status(fmus["Wheel"])
        assert any("does not match the FMU time" in m for m in inst.errors())
        inst.slave.reset()
        assert inst.initialise(case.parameters) == FMI_OK
        assert inst.step(-1e-3) == expected_error_status(fmus["Wheel"])
        assert any("step size" in m for m in inst.errors())
    finally:
        inst.free()


@pytest.mark.parametrize("model", ["modNonlinHBV", "BoucWen"])
def test_damper_state_holds_hysteresis_memory(fmus, cases, model):
    """The saved state carries the non-FMI memory (previous velocity / acceleration sign,
    Bouc-Wen y and z, current lag): restoring it into a fresh instance continues
    bit-identically, while a fresh instance started at the same time does not."""
    from fmu_support.cases import mr_damper_case

    case = mr_damper_case(cases["MRDamper"].parameters["data_file"], model)
    a, b, c = (Instance(fmus["MRDamper"], n) for n in ("a", "b", "c"))
    try:
        for inst in (a, b, c):
            assert inst.initialise(case.parameters) == FMI_OK
        a.run(case.inputs, STEPS[:97], case.record)
        t0, blob = a.time, a.slave.serializeFMUstate(a.slave.getFMUstate())
        ref = a.run(case.inputs, STEPS[:30], case.record)
        b.slave.setFMUstate(b.slave.deSerializeFMUstate(blob))
        b.time = t0
        assert np.array_equal(b.run(case.inputs, STEPS[:30], case.record), ref)
        # c: a fresh instance started at the same time (fresh memory) gives another trajectory
        c.slave.setupExperiment(startTime=t0)
        c.slave.reset()
        assert c.initialise(case.parameters, start_time=t0) == FMI_OK
        assert not np.array_equal(c.run(case.inputs, STEPS[:30], case.record), ref)
    finally:
        for inst in (a, b, c):
            inst.free()


def test_tyre_soil_fmu_slope_physics(fmus, cases):
    """Through the FMU: the wheel gains speed more slowly uphill than on the flat, and more
    slowly on the flat than downhill (Section 5.6, Figs. 5.8-5.10)."""
    if "TyreSoil" not in fmus:
        pytest.skip("TyreSoil FMU not available")
    case = cases["TyreSoil"]
    speeds = {}
    for slope in (-0.1, 0.0, 0.1):
        params = {**case.parameters, "slope": slope, "V_x0": 0.0}
        inst = Instance(fmus["TyreSoil"], "slope")
        try:
            assert inst.initialise(params) == FMI_OK
            rows = inst.run(
                lambda t: {"Z_s": 0.0, "F_d": 0.0, "omega": 20.8325, "Z_r": 0.0}, [1e-3] * 300, ["V_x", "F_x"]
            )
        finally:
            inst.free()
        speeds[slope] = rows[-1, 0]
    assert speeds[0.1] < speeds[0.0] < speeds[-0.1]


def test_road_source_outputs_read_late_equal_the_road_at_the_fmu_time(fmus, cases):
    """RoadSource evaluates an output group only once it is read: a master reading only Z_r for
    a while, then everything (also after restoring a state saved before the first read of the
    preview), gets exactly the components road's values at the FMU time (Eq. 8.1 round bump)."""
    case = cases["RoadSource"]
    names = case.record  # Z_r, Zdot_r, Z_r_rear, Zdot_r_rear and three preview points
    steps = [1e-3] * 60
    eager = case.reference(case, steps)  # every output after every step
    inst = Instance(fmus["RoadSource"], "lazy")
    try:
        assert inst.initialise(case.parameters) == FMI_OK
        z_r = []
        for k, dt in enumerate(steps[:30]):
            assert inst.step(dt) == FMI_OK
            z_r.append(inst.get(["Z_r"])[0])
            if k == 14:
                state = inst.slave.getFMUstate()  # the preview has not been read yet
                t_saved = inst.time
        assert np.array_equal(z_r, eager[:30, 0])
        assert np.array_equal(inst.get(names), eager[29])  # read late: evaluated at t = 30 ms
        for k in range(30, 40):  # now evaluated at every step
            assert inst.step(steps[k]) == FMI_OK
            assert np.array_equal(inst.get(names), eager[k])
        inst.slave.setFMUstate(state)  # back to t = 15 ms
        inst.time = t_saved
        assert np.array_equal(inst.get(names), eager[14])
        assert inst.step(1e-3) == FMI_OK
        assert np.array_equal(inst.get(names[4:]), eager[15, 4:])
        assert np.ptp(eager[:40, 4]) > 0.0  # the preview moves over the bump in this window
        inst.slave.freeFMUstate(state)
    finally:
        inst.free()
