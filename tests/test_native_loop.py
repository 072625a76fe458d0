"""The compiled stepping loop (orchestrator/native_loop.py) against the Python loop.

The kernel repeats the Python algorithms operation by operation in IEEE double, so every case
must give *bit-identical* frames, iteration counts and statistics — on the project's quarter car
(4 FMUs; 5 with the 10 ms controller), on third-party toy FMUs with a settle phase and a
recording interval, through the iterative scheme's hand-back to Python (group steps that need
more than one sweep, non-convergence), and on every failure path (same message, same partial
results).  Systems it does not cover fall back to the Python loop and say why.

Bit identity between the two loops on one machine needs the C compiler to round every
multiply and add as Python does: the kernel is compiled with ``-ffp-contract=off`` (GCC and
Clang honour it; it is GCC's default in ISO C modes) and without ``-march``, so on x86-64 the
baseline SSE2 code has no fused multiply-add to contract to in any case.
``test_the_kernel_compiler_keeps_every_rounding`` checks the compiler found here: a probe
built with the kernel's flags *and* ``-march=native`` (FMA available where the CPU has it)
must still round ``a * b`` before adding ``c``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from orchestrator_toys.build import build_toys
from orchestrator_toys.scenarios import two_mass, write

from mr_cosim.commands.run import builtin_fmu
from mr_cosim.orchestrator import native_loop
from mr_cosim.orchestrator.fmu_instance import FmuInstance
from mr_cosim.orchestrator.master import simulate
from mr_cosim.orchestrator.observers import Observer, StepHook
from mr_cosim.orchestrator.runner import prepare

ROOT = Path(__file__).resolve().parent.parent
QUARTER_CAR = ROOT / "scenarios" / "quarter_car_bump.json"
#: statistics that are measurements of the run, not results
_TIMING = {"stepping_wall_time_s", "stepping_cpu_time_s", "stepping_real_time_factor", "stepping_loop"}


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    paths = build_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")
    return next(iter(paths.values())).parent


def _both(scenario, infos):
    """(python, native) results of the same scenario."""
    py = simulate(scenario, infos, progress=False, native=False)
    nat = simulate(scenario, infos, progress=False, native=True)
    assert py.statistics["stepping_loop"] == "python"
    assert nat.statistics["stepping_loop"] == "native", nat.statistics["stepping_loop"]  # says why not
    return py, nat


def _assert_identical(py, nat) -> None:
    assert nat.complete == py.complete and nat.exit_code == py.exit_code
    assert nat.error == py.error and nat.failure == py.failure
    assert nat.frame.shape == py.frame.shape
    # bit for bit (NaN-aware: padding rows of a partial run are NaN in both)
    assert np.array_equal(nat.frame.to_numpy(), py.frame.to_numpy(), equal_nan=True)
    assert list(nat.frame.columns) == list(py.frame.columns)
    assert np.array_equal(nat.iterations, py.iterations)
    assert nat.simulated_time_s == py.simulated_time_s
    assert {k: v for k, v in nat.statistics.items() if k not in _TIMING} == {
        k: v for k, v in py.statistics.items() if k not in _TIMING
    }


def _quarter_car(algorithm: dict | None, controller: bool, stop_time: float = 1.0):
    data = json.loads(QUARTER_CAR.read_text())
    data["stop_time"] = stop_time
    data["kpis"], data["plots"] = [], []
    if controller:  # a skyhook controller FMU at 10 ms driving the damper current
        data["components"]["ctl"] = {"fmu": "QuarterCarController", "step": 0.01, "parameters": {"mode": "skyhook"}}
        data["components"]["damper"]["parameters"].pop("I_cmd", None)
        data["connections"] += [
            {"from": a, "to": b}
            for a, b in [
                ("body.Zdd_s", "ctl.Zdd_s"),
                ("body.Zdot_s", "ctl.Zdot_s"),
                ("wheel.Zdot_us", "ctl.Zdot_us"),
                ("body.x_rel", "ctl.x_rel"),
                ("body.v_rel", "ctl.v_rel"),
                ("ctl.I_cmd", "damper.I_cmd"),
            ]
        ]
        data["recording"]["signals"].append("ctl.I_cmd")
    if algorithm is not None:
        data["algorithm"] = algorithm
    path = QUARTER_CAR.parent / "_native_test.json"  # resolved relative to scenarios/ (not written)
    from mr_cosim.orchestrator.checks import check_scenario, load_component_infos
    from mr_cosim.orchestrator.scenario import scenario_from_dict

    sc = scenario_from_dict(data, path)
    infos = load_component_infos(sc, path, builtin_fmu)
    check_scenario(sc, infos, path)
    return sc, infos


@pytest.mark.parametrize(
    "algorithm",
    [None, {"name": "jacobi"}, {"name": "gauss_seidel"}],
    ids=["default-iterative", "jacobi", "gauss_seidel"],
)
@pytest.mark.parametrize("controller", [False, True], ids=["4fmus", "5fmus-dual-rate"])
def test_quarter_car_bit_identical(algorithm, controller):
    sc, infos = _quarter_car(algorithm, controller)
    py, nat = _both(sc, infos)
    _assert_identical(py, nat)
    assert py.complete
    if algorithm is None:
        # the step bump makes some group steps take more than one sweep: the hand-back to the
        # Python accelerator is exercised, not only the kernel's first-sweep path
        assert (nat.iterations > 1).sum() >= 5


def test_toys_settle_interval_and_multi_rate_bit_identical(toys):
    data = two_mass({"name": "iterative", "acceleration": "aitken", "predictor": "linear"}, stop_time=0.2)
    data["initialisation"] = {"settle": {"duration": 0.013}}
    data["recording"]["interval"] = 0.003
    sc = prepare(write(toys, "native_settle", data)).scenario
    infos = prepare(write(toys, "native_settle", data)).infos
    py, nat = _both(sc, infos)
    _assert_identical(py, nat)
    assert py.complete and len(py.frame) == 0.2 / 0.003 // 1 + 1
    # a 5 ms controller (Real ports only) over a 1 ms mass, Gauss-Seidel and Jacobi
    for alg in ("gauss_seidel", "jacobi"):
        dual = {
            "stop_time": 0.1,
            "step": 0.001,
            "components": {
                "ctl": {"fmu": "ToyController.fmu", "step": 0.005, "parameters": {"gain": 50.0}},
                "m": {"fmu": "ToyMass.fmu", "parameters": {"m": 1.0, "k0": 100.0, "x0": 0.1}, "feedthrough": False},
            },
            "connections": [{"from": "m.x", "to": "ctl.y"}, {"from": "ctl.u", "to": "m.F"}],
            "algorithm": {"name": alg},
            "recording": {"signals": ["ctl.t_step", "ctl.u", "m.x", "m.F"]},
        }
        prep = prepare(write(toys, f"native_dual_{alg}", dual))
        _assert_identical(*_both(prep.scenario, prep.infos))


@pytest.mark.parametrize(
    "options",
    [
        {"predictor": "constant", "input_blend": 1.0},
        {"predictor": "linear", "unblended": ["spring"], "reuse_steps": 2},
        {"acceleration": "none", "relaxation": 0.7, "predictor": "quadratic"},
        {"acceleration": "aitken", "rtol": 1e-8, "atol": 1e-14},
        {"group": []},
    ],
    ids=["constant-unblended-inputs", "linear-unblended-member", "relaxation", "aitken-tight", "no-group"],
)
def test_iterative_variants_bit_identical(toys, options):
    """Predictors, input blending, unblended members, accelerators, a tight tolerance (many
    hand-backs) and no group at all, on the stiff two-mass toy system."""
    prep = prepare(write(toys, "native_variant", two_mass({"name": "iterative", **options}, stop_time=0.3)))
    py, nat = _both(prep.scenario, prep.infos)
    assert py.complete
    if options.get("rtol") == 1e-8:
        assert (nat.iterations > 1).mean() > 0.5  # most steps go through the Python accelerator
    _assert_identical(py, nat)


def test_nonconvergence_fail_raised_from_the_hand_back(toys):
    data = two_mass(
        {"name": "iterative", "max_iterations": 1, "on_nonconvergence": "fail", "acceleration": "none"}, stop_time=0.05
    )
    prep = prepare(write(toys, "native_nonconv", data))
    py, nat = _both(prep.scenario, prep.infos)
    assert not py.complete and "did not converge" in py.error
    _assert_identical(py, nat)


_FAILURES = [
    (mode, alg, ft)
    for mode in (1, 2, 3, 4, 5)
    for alg in ("gauss_seidel", "iterative")
    for ft in (0.05, 0.3)
    if not (mode == 5 and alg == "iterative")
]


@pytest.mark.parametrize(
    "mode, algorithm, fail_time",
    _FAILURES,
    ids=[f"{['', 'nan', 'discard', 'exception', 'ctrl-c', 'recorder-read'][m]}-{a}-{f}" for m, a, f in _FAILURES],
)
def test_failure_paths_identical(toys, mode, algorithm, fail_time):
    """NaN output, doStep discard, exception, Ctrl-C and a failing read of a recorded output, in
    the first kernel chunk and after it (256 steps); Gauss–Seidel and inside an iterative group
    (where the failure can come from the kernel's first sweep or from the Python hand-back)."""
    if algorithm == "gauss_seidel":
        data = {
            "stop_time": 0.4,
            "step": 0.001,
            "components": {
                "f": {"fmu": "ToyFaulty.fmu", "parameters": {"mode": mode, "fail_time": fail_time, "u": 2.0}},
                "m": {"fmu": "ToyMass.fmu", "feedthrough": False},
            },
            "connections": [{"from": "f.y", "to": "m.F"}],
            "algorithm": {"name": "gauss_seidel"},
        }
    else:
        data = {
            "stop_time": 0.4,
            "step": 0.001,
            "components": {
                "f": {"fmu": "ToyFaulty.fmu", "parameters": {"mode": mode, "fail_time": fail_time}},
                "m": {"fmu": "ToyMass.fmu", "parameters": {"m": 1.0, "k0": 100.0, "x0": 0.1}},
            },
            "connections": [{"from": "f.y", "to": "m.F"}, {"from": "m.x", "to": "f.u"}],
            "algorithm": {"name": "iterative", "group": ["f", "m"]},
            "recording": {"signals": ["f.y", "m.x", "m.v"]},
        }
    prep = prepare(write(toys, f"native_fail{mode}_{algorithm}_{fail_time}", data))
    py, nat = _both(prep.scenario, prep.infos)
    if mode == 2:  # a discarded step with fmi2Terminated (as pythonfmu reports it) ends the run cleanly
        assert py.complete and py.statistics["terminated_by"]["component"] == "f"
    else:
        assert not py.complete
    assert py.simulated_time_s <= fail_time + 0.0015
    _assert_identical(py, nat)


def test_late_nonconvergence_failure_from_the_hand_back_counts_steps_alike():
    """The quarter car with 3 iterations allowed fails past the first kernel chunk, inside the
    Python accelerator: steps, iterations and statistics must match the Python loop's."""
    sc, infos = _quarter_car(
        {
            "name": "iterative",
            "max_iterations": 3,
            "bracket": False,  # the bracketing would rescue these steps
            "on_nonconvergence": "fail",
            "rtol": 1e-3,
            "atol": 1e-9,
            "predictor": "quadratic",
        },
        False,
    )
    py, nat = _both(sc, infos)
    assert not py.complete and "did not converge" in py.error and py.simulated_time_s > 0.256
    _assert_identical(py, nat)


def test_failure_in_the_first_step_reports_the_start_time(toys, monkeypatch):
    """fmi2SetReal failing before any fmi2DoStep, with start_time 2 s: both loops name t = 2 s."""
    import mr_cosim.orchestrator.master as master

    data = {
        "start_time": 2.0,
        "stop_time": 2.1,
        "step": 0.001,
        "components": {
            "f": {"fmu": "ToyFaulty.fmu", "parameters": {"mode": 0, "u": 2.0}},
            "m": {"fmu": "ToyMass.fmu", "feedthrough": False},
        },
        "connections": [{"from": "f.y", "to": "m.F"}],
        "algorithm": {"name": "gauss_seidel"},
    }
    prep = prepare(write(toys, "native_first_step", data))
    armed = {"on": False}
    real_set = {}
    ct = native_loop.ctypes

    @ct.CFUNCTYPE(ct.c_int, ct.c_void_p, ct.c_void_p, ct.c_size_t, ct.c_void_p)
    def failing_set(c, vr, n, v):  # fmi2Error once armed (after initialisation)
        if armed["on"]:
            return 3
        return real_set["fn"](ct.c_void_p(c), ct.c_void_p(vr), ct.c_size_t(n), ct.c_void_p(v))

    init = master.initialise
    c_function = FmuInstance.c_function

    def c_function_failing(self, name):  # m's fmi2SetReal, for both loops alike
        address = c_function(self, name)
        if self.name == "m" and name == "fmi2SetReal":
            real_set["fn"] = ct.CFUNCTYPE(ct.c_int, ct.c_void_p, ct.c_void_p, ct.c_size_t, ct.c_void_p)(address)
            return ct.cast(failing_set, ct.c_void_p).value
        return address

    def init_then_arm(system, t):
        out = init(system, t)
        armed["on"] = True
        return out

    monkeypatch.setattr(FmuInstance, "c_function", c_function_failing)
    monkeypatch.setattr(master, "initialise", init_then_arm)
    results = []
    for native in (False, True):
        armed["on"] = False
        results.append(simulate(prep.scenario, prep.infos, progress=False, native=native))
    py, nat = results
    assert py.failure == {
        "component": "m",
        "time_s": 2.0,
        "variable": None,
        "message": "fmi2SetReal returned Error",
        "phase": "step",
    }
    _assert_identical(py, nat)


@pytest.mark.parametrize("algorithm", ["gauss_seidel", "jacobi", "iterative"])
def test_boolean_and_integer_ports_bit_identical(toys, algorithm):
    """A relay (Boolean output, Integer switch count) driving a heater (Boolean input) in a
    thermostat loop, on the compiled loop with the same switching instants and values as the
    Python loop; the relay switches several times, so the Boolean path is exercised both ways."""
    data = {  # (heating from 10 degC reaches 21 degC after 25 s; a cycle takes 25 s)
        "stop_time": 60.0,
        "step": 0.05,
        "components": {
            "relay": {"fmu": "ToyRelay.fmu", "parameters": {"lo": 19.0, "hi": 21.0}},
            "heater": {"fmu": "ToyHeater.fmu"},
        },
        "connections": [{"from": "heater.T", "to": "relay.x"}, {"from": "relay.on", "to": "heater.on"}],
        "algorithm": {"name": algorithm},
        "recording": {"signals": ["relay.on", "relay.switches", "heater.T", "relay.x"]},
    }
    if algorithm == "gauss_seidel":
        data["algorithm"]["break_connections"] = ["relay.on -> heater.on"]
    if algorithm == "iterative":
        data["algorithm"]["group"] = []  # (ToyRelay cannot save its state: Gauss-Seidel around nothing)
        data["components"]["heater"]["feedthrough"] = False  # (T is a state)
    prep = prepare(write(toys, f"native_bool_{algorithm}", data))
    py, nat = _both(prep.scenario, prep.infos)
    _assert_identical(py, nat)
    assert py.complete
    on, switches = nat.frame["relay.on"].to_numpy(), nat.frame["relay.switches"].to_numpy()
    assert set(np.unique(on)) == {0.0, 1.0} and switches[-1] >= 3
    assert np.array_equal(switches, np.cumsum(np.r_[0, np.abs(np.diff(on))]))  # one count per switch
    # an Integer output recorded but not connected (read by the recorder program)
    dual = {
        "stop_time": 0.05,
        "step": 0.001,
        "components": {
            "ctl": {"fmu": "ToyController.fmu", "step": 0.01, "parameters": {"gain": 50.0}},
            "m": {"fmu": "ToyMass.fmu", "parameters": {"m": 1.0, "k0": 100.0, "x0": 0.1}, "feedthrough": False},
        },
        "connections": [{"from": "m.x", "to": "ctl.y"}, {"from": "ctl.u", "to": "m.F"}],
        "algorithm": {"name": algorithm},
        "recording": {"signals": ["ctl.n", "m.x"]},
    }
    prep = prepare(write(toys, f"native_int_recorded_{algorithm}", dual))
    py, nat = _both(prep.scenario, prep.infos)
    _assert_identical(py, nat)
    assert nat.frame["ctl.n"].iloc[-1] == 5  # one controller step per 10 ms


class _Peak(Observer):
    """A Python observer: the running peak of one signal, every 2nd recorded step."""

    every = 2

    def __init__(self, y, slot, fail_at=None):
        self.y, self.slot, self.fail_at = y, slot, fail_at
        self.seen: list[tuple[int, float, float]] = []

    def observe(self, m, t):
        if m == self.fail_at:
            raise ValueError(f"observer failed at step {m}")
        self.seen.append((m, t, float(self.y[self.slot])))


class _Push(StepHook):
    """A pre-step hook adding a force pulse to the mass's (unconnected) input before each step."""

    def __init__(self, inst):
        self.inst, self.calls = inst, []

    def before_step(self, n, t):
        self.calls.append((n, t))
        self.inst.set_start_value("F", 5.0 if 10 <= n < 20 else 0.0)


def test_python_observers_and_hooks_run_in_both_loops(toys, monkeypatch):
    """Observers without a record program and pre-step hooks are called back from the compiled
    loop at the same steps and times, with the same values, as the Python loop calls them; an
    exception in one ends both runs alike."""
    import mr_cosim.orchestrator.master as master

    data = {
        "stop_time": 0.1,
        "step": 0.001,
        "components": {"m": {"fmu": "ToyMass.fmu", "parameters": {"m": 1.0, "k0": 100.0, "x0": 0.1, "F": 0.0}}},
        "connections": [],
        "algorithm": {"name": "gauss_seidel"},
        "initialisation": {"settle": {"duration": 0.003}},
        "recording": {"signals": ["m.x", "m.v"]},
    }
    prep = prepare(write(toys, "native_observers", data))
    build = master.build_system
    for fail_at in (None, 40):
        made = {}

        def build_spy(*a, **k):
            system = build(*a, **k)
            made["peak"] = _Peak(system.y, system.slot["m.x"], fail_at)
            made["push"] = _Push(system.by_name["m"])
            made["system"] = system
            return system

        monkeypatch.setattr(master, "build_system", build_spy)
        runs = []
        for native in (False, True):
            holder = {}

            class Lazy(Observer):  # the spies exist only once the system is built
                every = 2

                def observe(self, m, t):
                    holder.setdefault("peak", made["peak"]).observe(m, t)

            class LazyHook(StepHook):
                def before_step(self, n, t):
                    holder.setdefault("push", made["push"]).before_step(n, t)

            if fail_at is None:
                r = simulate(
                    prep.scenario, prep.infos, progress=False, native=native, observers=[Lazy()], hooks=[LazyHook()]
                )
            else:  # the observer's own exception reaches the caller, the FMUs freed
                with pytest.raises(ValueError, match="observer failed at step 40"):
                    simulate(
                        prep.scenario, prep.infos, progress=False, native=native, observers=[Lazy()], hooks=[LazyHook()]
                    )
                r = None
            runs.append((r, holder["peak"].seen, holder["push"].calls))
        (py, seen_py, calls_py), (nat, seen_nat, calls_nat) = runs
        assert seen_py == seen_nat and calls_py == calls_nat
        if fail_at is None:
            _assert_identical(py, nat)
            assert py.complete and [m for m, _t, _x in seen_py] == list(range(0, 101, 2))
            assert [t for _m, t, _x in seen_py][:2] == [0.0, pytest.approx(0.002, abs=1e-15)]
            assert len(calls_py) == 103  # settle steps included
            assert not np.allclose(py.frame["m.v"].iloc[12:25], 0.0)  # the pulse moved the mass
        else:
            assert [m for m, _t, _x in seen_py][-1] == 38


def test_falls_back_to_python_and_says_why(toys, monkeypatch):
    # a group member whose FMU does not export the state functions: the Python loop runs
    c_function = FmuInstance.c_function
    monkeypatch.setattr(
        FmuInstance, "c_function", lambda self, name: None if name == "fmi2FreeFMUstate" else c_function(self, name)
    )
    prep = prepare(write(toys, "native_nostate", two_mass({"name": "iterative"}, stop_time=0.02)))
    with pytest.raises(RuntimeError, match="compiled stepping loop unavailable: .*lacks fmi2Get/Set/FreeFMUstate"):
        simulate(prep.scenario, prep.infos, progress=False, native=True)
    monkeypatch.undo()
    # switched off by the environment
    monkeypatch.setenv("COSIM_NATIVE", "0")
    sc, infos = _quarter_car(None, False, stop_time=0.05)
    r = simulate(sc, infos, progress=False)
    assert r.complete and r.statistics["stepping_loop"] == "python (disabled by COSIM_NATIVE)"


def test_the_kernel_compiler_keeps_every_rounding(tmp_path):
    """a * b + c with a = 1 + 2^-27, b = 1 - 2^-27, c = -1: rounded twice it is 0 (Python's
    value); fused (one rounding, FMA) it is -2^-54. The kernel's compiler and flags must give 0."""
    import ctypes
    import subprocess
    from fractions import Fraction

    a, b, c = 1.0 + 2.0**-27, 1.0 - 2.0**-27, -1.0
    assert a * b + c == 0.0 and float(Fraction(a) * Fraction(b) + Fraction(c)) == -(2.0**-54)
    cc = native_loop.find_c_compiler()
    assert cc is not None, "no C compiler: the compiled loop (and these tests) need one (set CC)"
    src = tmp_path / "probe.c"
    src.write_text("double mul_add(double a, double b, double c) { return a * b + c; }\n")
    for extra in (["-march=native"], []):  # -march=native is not accepted by every compiler
        lib = tmp_path / f"probe{len(extra)}.so"
        run = subprocess.run(
            [cc, *native_loop._FLAGS, *extra, "-o", str(lib), str(src)], capture_output=True, text=True, timeout=120
        )
        if run.returncode == 0:
            break
    assert run.returncode == 0, f"{cc} rejects the kernel's flags {native_loop._FLAGS}: {run.stderr[:500]}"
    fn = ctypes.CDLL(str(lib)).mul_add
    fn.argtypes, fn.restype = [ctypes.c_double] * 3, ctypes.c_double
    assert fn(a, b, c) == 0.0, f"{cc} fused a multiply-add despite -ffp-contract=off"


def test_no_compiler_is_a_clear_unavailability(tmp_path, monkeypatch):
    monkeypatch.setenv("MR_COSIM_CACHE", str(tmp_path))  # nothing cached there
    monkeypatch.setattr(native_loop, "find_c_compiler", lambda: None)
    with pytest.raises(native_loop.KernelUnavailable, match="no C compiler"):
        native_loop._build_and_load()
    assert not list(tmp_path.rglob("*.so"))


def test_compile_failure_names_the_source(tmp_path, monkeypatch):
    bad = tmp_path / "step_kernel.c"
    bad.write_text("this is not C\n")
    monkeypatch.setenv("MR_COSIM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(native_loop, "SOURCE", bad)
    with pytest.raises(native_loop.KernelUnavailable, match="compiling step_kernel.c into .* failed"):
        native_loop._build_and_load()
    assert not list((tmp_path / "cache").rglob("*.so"))  # nothing half-written is left as a kernel


def test_kernel_timing_counts_every_fmi_call():
    sc, infos = _quarter_car({"name": "jacobi"}, False, stop_time=0.2)
    r = simulate(sc, infos, progress=False, native=True, time_fmi_calls=True)
    n = 200
    # Jacobi, 4 FMUs: 3 with inputs set, 4 stepped, 4 read per step; the recorder reads the
    # unconnected recorded outputs of body, damper and wheel (3 reads) after setting their inputs
    # to the published values where those changed (at most 3 sets)
    calls = r.statistics["native_fmi_calls"]
    assert 14 * n <= calls <= 17 * n
    assert 0 < r.statistics["native_fmi_wall_time_s"] < r.statistics["stepping_wall_time_s"]
    by = r.statistics["native_fmi_wall_time_by_component_s"]  # every call charged to one component
    assert set(by) == set(sc.components) and all(v > 0 for v in by.values())
    assert sum(by.values()) == pytest.approx(r.statistics["native_fmi_wall_time_s"], rel=1e-9)


def test_unusable_cache_directory_is_a_clear_unavailability(tmp_path, monkeypatch):
    blocker = tmp_path / "not_a_directory"
    blocker.write_text("")
    monkeypatch.setenv("MR_COSIM_CACHE", str(blocker))
    # a source variant never built before, so nothing cached elsewhere is found
    variant = tmp_path / "step_kernel.c"
    variant.write_text(native_loop.SOURCE.read_text() + "\n/* variant */\n")
    monkeypatch.setattr(native_loop, "SOURCE", variant)
    with pytest.raises(native_loop.KernelUnavailable, match="not_a_directory"):
        native_loop._build_and_load()


def test_offroad_plant_bit_identical_with_most_steps_handed_back():
    """The main job's plant (TyreSoil on dry sand, +4 deg, unblended quasi-static tyre, 10 ms controller): a stiff
    interface where most group steps need several sweeps, i.e. the Python accelerator with the
    kernel's re-sweeps (cosim_sweep), must still match the Python loop bit for bit."""
    from mr_cosim.orchestrator.checks import check_scenario, load_component_infos
    from mr_cosim.orchestrator.scenario import scenario_from_dict

    path = ROOT / "scenarios" / "offroad_slope_passive.json"
    data = json.loads(path.read_text())
    data["stop_time"] = 0.3
    data["kpis"], data["plots"] = [], []
    sc = scenario_from_dict(data, path)
    infos = load_component_infos(sc, path, builtin_fmu)
    check_scenario(sc, infos, path)
    py, nat = _both(sc, infos)
    assert py.complete and py.statistics["iterations_mean"] > 2.0
    _assert_identical(py, nat)


def test_full_car_bit_identical():
    """The full car (11 FMUs; the body's 12-input port is swept by the generic member path in
    Python, by the same plan in the kernel), over the step bump: both loops bit for bit, with
    group steps handed back to the Python accelerator."""
    from mr_cosim.orchestrator.checks import check_scenario, load_component_infos
    from mr_cosim.orchestrator.scenario import scenario_from_dict

    path = ROOT / "scenarios" / "studies" / "study1_fc_step90_mrpassive.json"
    data = json.loads(path.read_text())
    data["stop_time"] = 0.45  # (the front wheels hit the bump at 0.4 s)
    data["kpis"], data["plots"] = [], []
    sc = scenario_from_dict(data, path)
    infos = load_component_infos(sc, path, builtin_fmu)
    check_scenario(sc, infos, path)
    py, nat = _both(sc, infos)
    assert py.complete and (nat.iterations > 1).sum() >= 5
    _assert_identical(py, nat)
