"""Off-road NMPC in real time: condensed horizon (mapaccum + own sensitivities), compiled C cached
by hash, RTI, and the interpreted fallback without a compiler."""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim import codegen
from mr_cosim.components.control.nmpc.offroad import OffroadQuarterCarNMPC
from mr_cosim.components.control.nmpc.prediction import discretise_quarter_car, prediction_damper_force
from mr_cosim.components.control.nmpc.quarter_car import NMPCSettings
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.terrain.implicit_corner import OffroadQuarterCarPlant
from mr_cosim.components.terrain.plut import generate_plut
from mr_cosim.components.terrain.soil import get_soil
from mr_cosim.components.vehicle.quarter_car import QuarterCarParams
from mr_cosim.datafiles import default_damper_table

DT = 1e-3
SR = 0.2
PARAMS = QuarterCarParams()
SCALES = np.array([0.05, 0.05, 0.05, 0.5, 0.5, 0.5, 5.0])
N_KNOTS = 16


@pytest.fixture(scope="module")
def parts():
    loads = np.r_[np.arange(100.0, 1000.0, 100.0), np.arange(1000.0, 12001.0, 250.0)]
    plut = generate_plut(
        get_soil("dry_sand"), loads_N=loads, slips=np.array([0.0, 0.1, 0.2, 0.3]), progress=False, workers=1
    )
    table = default_damper_table("modNVEP")
    return plut, table, prediction_damper_force("modNVEP", table), discretise_quarter_car(PARAMS, DT)


def controller(parts, horizon="condensed", compile_functions=None, **settings):
    plut, _, force, model = parts
    s = NMPCSettings(n_p=settings.pop("n_p", 5), hold_samples=10, **settings)
    return OffroadQuarterCarNMPC(
        model,
        plut,
        PARAMS,
        force,
        8896.0,
        SCALES,
        SR,
        s,
        sr_eq_plant=0.0,
        sr_eq_controller=SR,
        n_knots=N_KNOTS,
        horizon=horizon,
        compile_functions=compile_functions,
    )


def ramp(k: int, n: int) -> np.ndarray:
    """Road at samples k+1 ... k+n: flat, then a 10 mm ramp over 50 ms starting at 0.1 s."""
    return 0.01 * np.clip((np.arange(k + 1, k + n + 1) - 100) / 50.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def cases(parts):
    return representative_cases(parts)


def representative_cases(parts, n_cases: int = 6):
    """(u, p) pairs along a closed loop from the slip-0 equilibrium (the body sinks towards the
    slip-0.2 one) over the ramp: rest, sinking, ramp, various current moves."""
    plut, table, _, _ = parts
    c = controller(parts, horizon="unrolled")
    plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table, warn_on_clip=False), plut, PARAMS, SR, DT, sr_eq=0.0)
    rng = np.random.default_rng(7)
    cases = []
    for k in range(0, 240):
        i_cmd = 0.55 + 0.5 * np.sin(k / 17.0)
        if k % 40 == 0 and len(cases) < n_cases:
            p = c.parameters(plant.nmpc_state(), ramp(k, c.settings.n_samples), SR)
            cases.append((rng.uniform(0.0, 1.1, c.settings.n_moves), p))
        plant.step(i_cmd, ramp(k, 1)[0])
    return cases


@pytest.fixture(scope="module")
def compiled(parts, tmp_path_factory):
    """A condensed controller compiled into a fresh cache folder (one compile for the module)."""
    folder = tmp_path_factory.mktemp("codegen")
    c = controller(parts, compile_functions=lambda fs: codegen.compile_functions(fs, cache_dir=folder))
    if not c.solver.compiled:
        pytest.skip("no working C compiler on this machine")
    return c, folder


def test_condensed_horizon_equals_unrolled_autodiff(parts, cases):
    """The condensed stage propagates its own sensitivities with the implicit-function
    derivative of each sample's root; the unrolled SX differentiates through the 5 safeguarded
    Newton iterations.  At converged roots (residuals ~1e-7 N) both give the same cost and
    Gauss-Newton matrices: relative 1e-8 (measured 5e-13)."""
    cond, unr = controller(parts), controller(parts, horizon="unrolled")
    for u, p in cases:
        a = [np.asarray(x) for x in cond.solver.gauss_newton_terms(u, p)]
        b = [np.asarray(x) for x in unr.solver.gauss_newton_terms(u, p)]
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, rtol=1e-8, atol=1e-8 * np.max(np.abs(y)))
        assert cond.solver.cost(u, p) == pytest.approx(unr.solver.cost(u, p), rel=1e-10)


def test_compiled_equals_interpreted_to_rounding(parts, compiled, cases):
    c, _ = compiled
    ref = controller(parts)
    assert not ref.solver.compiled
    for u, p in cases:
        for x, y in zip(c.solver.gauss_newton_terms(u, p), ref.solver.gauss_newton_terms(u, p)):
            x, y = np.asarray(x), np.asarray(y)
            np.testing.assert_allclose(x, y, rtol=1e-11, atol=1e-12 * np.max(np.abs(y)))
        assert c.solver.cost(u, p) == pytest.approx(ref.solver.cost(u, p), rel=1e-12)


def test_cache_is_keyed_by_the_generated_code(parts, compiled, monkeypatch):
    """A second controller with the same data loads the cached library without compiling; other
    weights generate other code, hence another key."""
    c, folder = compiled
    libs = sorted(folder.glob("*.so"))
    assert len(libs) == 1

    def no_compile(*a, **k):  # noqa: ANN002, ANN003
        raise AssertionError("recompiled a cached library")

    monkeypatch.setattr(codegen, "_compile", no_compile)
    again = controller(parts, compile_functions=lambda fs: codegen.compile_functions(fs, cache_dir=folder))
    assert again.solver.compiled
    cc = codegen.find_compiler()
    same, other = controller(parts).solver, controller(parts, r=0.02).solver
    key = codegen.library_key(codegen.generate_source([same._cost, same._gn]), cc)
    assert libs[0].name == f"nmpc_{key}.so"
    assert codegen.library_key(codegen.generate_source([other._cost, other._gn]), cc) != key


def test_no_compiler_falls_back_to_the_interpreted_solver(parts, compiled, cases, monkeypatch, tmp_path):
    c, _ = compiled
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    fallback = controller(parts, compile_functions=lambda fs: codegen.compile_functions(fs, cache_dir=tmp_path))
    assert not fallback.solver.compiled and not list(tmp_path.glob("*.so"))
    monkeypatch.setenv("CC", "false")  # a "compiler" that fails: also the interpreted solver
    failing = controller(parts, compile_functions=lambda fs: codegen.compile_functions(fs, cache_dir=tmp_path))
    assert not failing.solver.compiled
    monkeypatch.delenv("CC")
    monkeypatch.setenv(codegen.CODEGEN_ENV, "0")
    assert codegen.compile_functions([c.solver._cost], cache_dir=tmp_path) is None
    # same control step as the compiled controller
    u, p = cases[1]
    x = p[:7] + np.array([fallback.z_corr_m, 0, fallback.z_corr_m, 0, 0, 0, 0])  # plant coordinates
    road = p[7 : 7 + c.settings.n_samples]
    c.reset()
    a, b = c.step(x, road, SR), fallback.step(x, road, SR)
    assert a.status == b.status == "optimal"
    np.testing.assert_allclose(a.moves_A, b.moves_A, atol=1e-9)


def test_solutions_agree_with_the_fully_converged_solve(parts, compiled):
    """Closed loop over the ramp with the compiled condensed controller (the FMU's default: Gauss-
    Newton, rtol_cost 1e-4, usually one iteration) and, at every control step from the same
    state and warm start, a solve converged to tol 1e-10 A / 200 iterations: the first-move
    solutions' costs agree within 0.1 % (measured 0.03 %; the cost is flat in the late moves, so
    the currents themselves may differ by a few 0.01 A).  RTI (one Gauss-Newton step from its
    own shifted solution, no convergence test) stays within 1 % of the converged cost at every
    step (measured 0.05 %, with currents up to 0.36 A apart on the ramp: a flat optimum)."""
    plut, table, _, _ = parts
    c, folder = compiled
    c.reset()
    same_lib = lambda fs: codegen.compile_functions(fs, cache_dir=folder)  # noqa: E731 (cached)
    conv = controller(parts, tol=1e-10, rtol_cost=0.0, max_iter=200, compile_functions=same_lib)
    rti = controller(parts, method="rti", compile_functions=same_lib)
    plant = OffroadQuarterCarPlant(MRDamper("modNVEP", table, warn_on_clip=False), plut, PARAMS, SR, DT, sr_eq=0.0)
    n = c.settings.n_samples
    excess, rti_excess, cur = [], [], 0.0
    for k in range(400):
        if k % 10 == 0:
            x, pv = plant.nmpc_state(), ramp(k, n)
            conv.memory.set_state(c.memory.get_state())
            a, b, r = c.step(x, pv, SR), conv.step(x, pv, SR), rti.step(x, pv, SR)
            assert a.success and b.success and r.success
            excess.append((a.cost - b.cost) / b.cost)
            rti_excess.append((r.cost - b.cost) / b.cost)
            cur = a.current_A
        plant.step(cur, ramp(k, 1)[0])
    assert max(excess) < 1e-3 and min(excess) > -1e-6
    assert max(rti_excess) < 1e-2


def test_fmu_codegen_parameter_outputs_and_fallback(parts, tmp_path, monkeypatch):
    """The NMPC FMU (in process): ``codegen`` on compiles (``compiled`` = 1 with a compiler), off
    runs interpreted (``compiled`` = 0); both command the same current to rounding; the timing
    outputs are consistent (CPU time of a solve > 0, doStep total >= the last solve)."""
    from fmu_support.harness import damper_data_file

    from mr_cosim.datafiles import save_plut
    from mr_cosim.fmus.nmpc_quarter_car_fmu import QuarterCarNMPCController

    monkeypatch.setenv("MR_COSIM_CACHE", str(tmp_path / "cache"))
    plut_file = str(save_plut(tmp_path / "plut_dry_sand_small.npz", parts[0]))
    data_file = str(damper_data_file(tmp_path / "damper"))
    scales = {f"y_scale[{i}]": v for i, v in enumerate(SCALES, start=1)}
    inputs = {
        "Z_s": 0.002,
        "Zdot_s": 0.05,
        "Z_us": 0.001,
        "Zdot_us": -0.02,
        "I_eff": 0.3,
        "accel_sign": 1.0,
        "Z_r": 0.0,
        "sr_measured": SR,
        **{f"preview[{k}]": 0.002 * k for k in range(1, 31)},
    }
    out = {}
    for codegen_on in (True, False):
        slave = QuarterCarNMPCController(instance_name=f"cg_{codegen_on}", resources=str(tmp_path))
        slave.values.update(
            {
                "prediction": "off_road",
                "plut_file": plut_file,
                "data_file": data_file,
                "N_p": 3,
                "n_knots": N_KNOTS,
                "codegen": codegen_on,
                **scales,
            }
        )
        slave.initialise()
        slave.values.update(inputs)
        slave.step(0.0, 0.01)
        v = slave.values
        assert v["status"] == 0.0 and 0.0 <= v["I_cmd"] <= 1.1
        assert 0.0 < v["solve_cpu_time"] and v["solve_time"] <= v["step_time_total"]
        out[codegen_on] = (float(v["I_cmd"]), float(v["compiled"]))
    assert out[False][1] == 0.0
    assert out[True][1] == (1.0 if codegen.find_compiler() else 0.0)
    assert out[True][0] == pytest.approx(out[False][0], abs=1e-9)
