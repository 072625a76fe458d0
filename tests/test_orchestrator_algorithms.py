"""Master algorithms on toy FMUs built here with pythonfmu (not designed for this project).

Stiff split two-mass system (light mass on a ground spring, heavy mass, stiff damper FMU with
direct feedthrough between them; c*h/m1 = 1.5 at h = 1 ms) against its exact matrix-exponential
solution; dual-rate controller; a Boolean discrete-event relay loop; initialisation.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description
from orchestrator_toys.build import build_toys
from orchestrator_toys.scenarios import K0, M1, X0, C, K, two_mass, two_mass_reference, write
from scipy.linalg import expm

from mr_cosim.orchestrator.errors import ScenarioError
from mr_cosim.orchestrator.runner import prepare, run_prepared


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    paths = build_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")
    return next(iter(paths.values())).parent


def _run(toys, name, data, out=None):
    prep = prepare(write(toys, name, data))
    return run_prepared(prep, out, progress=False, plots=out is not None)


def _rel_rms_error(frame: pd.DataFrame) -> np.ndarray:
    ref = two_mass_reference(frame["time"].to_numpy())
    sim = frame[["m1.x", "m2.x"]].to_numpy()
    return np.sqrt(np.mean((sim - ref) ** 2, axis=0) / np.mean(ref**2, axis=0))


def test_stiff_split_jacobi_diverges_iterative_matches_exact_solution(toys):
    assert C * 1e-3 / M1 == pytest.approx(1.5)
    jac, _ = _run(toys, "jac", two_mass({"name": "jacobi"}))
    gs, _ = _run(toys, "gs", two_mass({"name": "gauss_seidel"}))
    it, _ = _run(toys, "it", two_mass({"name": "iterative"}))
    e_jac, e_gs, e_it = (_rel_rms_error(r.frame) for r in (jac, gs, it))
    # explicit (Jacobi) coupling of the stiff damper is unstable: the error grows without bound
    assert jac.complete and np.all(e_jac > 1e6)
    # Gauss-Seidel is stable here but first order (delayed damper force), about 0.6 %
    assert np.all(e_gs < 0.02) and np.all(e_gs > 1e-3)
    # converged trapezoidal (input_blend 0.5) coupling: second order, 1e-4 measured
    assert np.all(e_it < 1e-3)
    assert it.statistics["nonconverged_steps"] == 0
    assert it.statistics["iterations_mean"] <= 3.0
    assert it.algorithm["interface"] == ["spring.F1", "spring.F2"]


def test_iterative_order_of_accuracy(toys):
    """Halving errors: end-of-step coupling is first order, trapezoidal blend second order."""
    errs = {}
    for blend in (1.0, 0.5):
        for h in (1e-3, 1e-4):
            r, _ = _run(
                toys, f"ord{blend}_{h}", two_mass({"name": "iterative", "input_blend": blend}, stop_time=0.1, step=h)
            )
            errs[blend, h] = _rel_rms_error(r.frame)[0]
    assert 6 < errs[1.0, 1e-3] / errs[1.0, 1e-4] < 15  # ~10x for 10x smaller step
    assert errs[0.5, 1e-3] / errs[0.5, 1e-4] > 50  # ~100x


@pytest.mark.parametrize("acc", ["aitken", "none"])
def test_accelerations_reach_the_same_fixed_point(toys, acc):
    ref, _ = _run(toys, "iqn", two_mass({"name": "iterative", "rtol": 1e-10}))
    r, _ = _run(
        toys, f"acc_{acc}", two_mass({"name": "iterative", "acceleration": acc, "rtol": 1e-10, "max_iterations": 100})
    )
    assert r.statistics["nonconverged_steps"] == 0
    scale = np.abs(ref.frame["m1.x"]).max()
    assert np.max(np.abs(r.frame["m1.x"] - ref.frame["m1.x"])) < 1e-7 * scale
    assert r.statistics["iterations_mean"] >= ref.statistics["iterations_mean"]


def test_nonconvergence_is_counted_or_fails(toys):
    r, _ = _run(
        toys,
        "cap",
        two_mass(
            {"name": "iterative", "acceleration": "none", "max_iterations": 1, "predictor": "constant"}, stop_time=0.05
        ),
    )
    assert r.complete
    assert r.statistics["nonconverged_steps"] > 0
    assert r.statistics["first_nonconverged_times_s"][0] == pytest.approx(0.0)
    r, _ = _run(
        toys,
        "capfail",
        two_mass(
            {
                "name": "iterative",
                "acceleration": "none",
                "max_iterations": 1,
                "predictor": "constant",
                "on_nonconvergence": "fail",
            },
            stop_time=0.05,
        ),
    )
    assert not r.complete and r.exit_code == 1
    assert r.failure["component"] == "spring" and r.failure["variable"] in ("F1", "F2")
    assert "did not converge" in r.error


def test_initial_outputs_reach_inputs_before_first_step(toys):
    """libcosim #609: the preloaded spring force must act during the very first step."""
    r, _ = _run(toys, "init", two_mass({"name": "jacobi"}, stop_time=0.002))
    # mass 1 alone over one ZOH step with the initial spring force F = -K*X0 held
    a = np.array([[0, 1, 0], [-K0 / M1, 0, 1 / M1], [0, 0, 0]])
    x1 = (expm(a * 1e-3) @ np.array([X0, 0.0, -K * X0]))[0]
    assert r.frame["m1.x"].iloc[1] == pytest.approx(x1, rel=1e-12)
    assert r.frame["spring.F1"].iloc[0] == pytest.approx(-K * X0)
    assert r.initialisation["converged"]


def test_gauss_seidel_order_and_algebraic_loops(toys):
    data = two_mass({"name": "gauss_seidel"})
    r, _ = _run(toys, "gsorder", data)
    assert r.algorithm["order"] == ["m1", "m2", "spring"]
    assert set(r.algorithm["delayed_connections"]) == {"spring.F1 -> m1.F", "spring.F2 -> m2.F"}
    # pythonfmu declares every output dependent on every input: without the override it is a loop
    for c in data["components"].values():
        c.pop("feedthrough", None)
    with pytest.raises(ScenarioError, match="algebraic"):
        prepare(write(toys, "gsloop", data))
    data["algorithm"]["break_connections"] = ["spring.F1 -> m1.F", "spring.F2 -> m2.F"]
    r2, _ = _run(toys, "gsbreak", data)
    assert np.allclose(r2.frame["m1.x"], r.frame["m1.x"], rtol=0, atol=1e-15)


def _dual_rate(algorithm: str, controller_step: float = 0.01) -> dict:
    return {
        "stop_time": 0.1,
        "step": 0.001,
        "components": {
            "ctl": {"fmu": "ToyController.fmu", "step": controller_step, "parameters": {"gain": 50.0}},
            "m": {"fmu": "ToyMass.fmu", "parameters": {"m": 1.0, "k0": 100.0, "x0": 0.1}, "feedthrough": False},
        },
        "connections": [{"from": "m.x", "to": "ctl.y"}, {"from": "ctl.u", "to": "m.F"}],
        "algorithm": {"name": algorithm},
        "recording": {"signals": ["ctl.n", "ctl.t_step", "ctl.h_step", "ctl.u", "m.x", "m.F"]},
    }


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss_seidel", "iterative"])
def test_dual_rate_controller_stepped_every_10_ms_and_held(toys, algorithm):
    r, _ = _run(toys, f"dual_{algorithm}", _dual_rate(algorithm))
    f = r.frame
    t = f["time"].to_numpy()
    k = np.round(t / 0.001).astype(int)
    # after the base step ending at t_k the controller has stepped at 0, 10, 20 ... ms
    n_expected = np.where(k == 0, 0, (k - 1) // 10 + 1)
    assert np.array_equal(f["ctl.n"].to_numpy().astype(int), n_expected)
    assert np.allclose(f["ctl.t_step"].to_numpy()[1:], 0.01 * ((k[1:] - 1) // 10), atol=1e-12)
    assert np.all(f["ctl.h_step"].to_numpy()[1:] == pytest.approx(0.01))
    # ZOH: the plant input changes only once per controller period (Jacobi: one base step later,
    # it reads the controller's output at the next base step) ...
    lag = 2 if algorithm == "jacobi" else 1
    changes = np.flatnonzero(np.diff(f["m.F"].to_numpy()) != 0) + 1
    assert set(k[changes]) <= {lag + 10 * j for j in range(10)}
    # ... and equals -gain * x sampled at the controller's step instant, held for 10 ms
    for j in range(9):
        row = 1 + 10 * j
        assert f["ctl.u"].iloc[row] == pytest.approx(-50.0 * f["m.x"].iloc[10 * j], rel=1e-12, abs=1e-15)
        held = f["m.F"].iloc[row + lag - 1 : row + lag + 9].to_numpy()
        assert np.all(held == f["ctl.u"].iloc[row])


def test_relay_heater_discrete_event_loop(toys, tmp_path):
    """Boolean/Integer connections; limit cycle period against the exact first-order solution."""
    data = {
        "stop_time": 130.0,
        "step": 0.01,
        "components": {
            "relay": {"fmu": "ToyRelay.fmu", "parameters": {"lo": 19.0, "hi": 21.0}},
            "heater": {"fmu": "ToyHeater.fmu"},
        },
        "connections": [{"from": "heater.T", "to": "relay.x"}, {"from": "relay.on", "to": "heater.on"}],
        "algorithm": {"name": "gauss_seidel", "break_connections": ["relay.on -> heater.on"]},
        "kpis": [{"name": "T_max", "kind": "max", "signal": "heater.T"}],
        "fmu_debug_logging": True,
    }
    r, paths = _run(toys, "relay", data, tmp_path / "out")
    f = r.frame
    on = f["relay.on"].to_numpy()
    sw = np.flatnonzero(np.diff(on) != 0) + 1
    assert f["relay.switches"].iloc[-1] == len(sw) >= 9
    settled = f["heater.T"].to_numpy()[f["time"].to_numpy() > 20.0]
    assert settled.min() > 19.0 - 0.01 and settled.max() < 21.0 + 0.01  # <= 2 steps at <= 0.41 K/s
    ons = f["time"].to_numpy()[sw][on[sw] == 1]
    period = np.diff(ons)[1:].mean()
    exact = 100.0 * (math.log(41.0 / 39.0) + math.log(11.0 / 9.0))  # C/G ln(...) heat + cool
    # each switch lags <= 2 steps; the overshoot (<= 0.008 K) costs <= 0.08 s to undo at 0.11 K/s
    assert period == pytest.approx(exact, abs=0.15)
    kpis = json.loads(paths["kpis"].read_text())
    assert kpis["kpis"]["T_max"] == pytest.approx(f["heater.T"].max())
    assert "relay off" in paths["log"].read_text()


def test_results_files_and_metadata(toys, tmp_path):
    data = two_mass({"name": "iterative"}, stop_time=0.05)
    data["recording"]["interval"] = 0.005
    data["kpis"] = [{"name": "x1_rms", "kind": "rms", "signal": "m1.x"}]
    r, paths = _run(toys, "files", data, tmp_path / "res")
    csv = pd.read_csv(paths["csv"])
    pq = pd.read_parquet(paths["parquet"])
    assert len(csv) == len(pq) == 11
    assert np.allclose(csv["time"], np.arange(11) * 0.005)
    assert np.allclose(csv["m1.x"], pq["m1.x"], rtol=1e-9)
    meta = json.loads(paths["metadata"].read_text())
    assert meta["complete"] is True
    assert meta["fmus"]["m1"]["sha256"] == meta["fmus"]["m2"]["sha256"]
    for name, fmu in meta["fmus"].items():  # each FMU identified by what its file says
        assert fmu["guid"] == read_model_description(fmu["path"]).guid, name
        assert fmu["sha256"] == hashlib.sha256(Path(fmu["path"]).read_bytes()).hexdigest(), name
    assert meta["fmus"]["spring"]["guid"] != meta["fmus"]["m1"]["guid"]
    assert meta["versions"]["fmpy"] == importlib.metadata.version("fmpy") and meta["statistics"]["macro_steps"] == 50
    assert meta["simulated_time_s"] == pytest.approx(0.05) and meta["samples"] == 11
    assert 0 < meta["wall_time_s"] < 60  # measured around the run of 50 steps
    assert meta["real_time_factor"] == pytest.approx(meta["simulated_time_s"] / meta["wall_time_s"], rel=1e-12)
    assert meta["wall_time_s"] == r.wall_time_s
    it = pd.read_csv(paths["iterations"])
    assert len(it) == 50 and it["iterations"].min() >= 1
    kpis = json.loads(paths["kpis"].read_text())["kpis"]
    assert kpis["x1_rms"] == pytest.approx(float(np.sqrt(np.mean(pq["m1.x"] ** 2))))
    assert list((tmp_path / "res" / "plots").glob("*.png"))


def test_settle_phase_reaches_static_equilibrium_before_t0(toys):
    """A damped mass under a constant force starts the recorded run at x = F / k0."""
    k0, c0, m, force = 400.0, 40.0, 1.0, 2.0  # zeta = 1 (critically damped), tau = 2m/c0 = 0.05 s
    data = {
        "stop_time": 0.05,
        "step": 0.001,
        "components": {"m": {"fmu": "ToyMass.fmu", "parameters": {"m": m, "k0": k0, "c0": c0, "F": force}}},
        "initialisation": {"settle": {"duration": 1.0}},
    }
    r, _ = _run(toys, "settle", data)
    f = r.frame
    assert f["time"].iloc[0] == 0.0 and len(f) == 51
    assert r.statistics["macro_steps"] == 50
    # after 20 time constants the transient (1 + t/tau) e^{-t/tau} is below 1e-7
    assert np.allclose(f["m.x"], force / k0, rtol=1e-6)
    assert np.all(np.abs(f["m.v"]) < 1e-6)
    no_settle, _ = _run(toys, "nosettle", {**data, "initialisation": {}})
    assert no_settle.frame["m.x"].iloc[0] == 0.0


def test_slower_component_steps_first_whatever_the_declaration_order(toys):
    data = _dual_rate("gauss_seidel")
    data["components"] = dict(reversed(list(data["components"].items())))  # plant declared first
    r, _ = _run(toys, "dual_rev", data)
    assert r.algorithm["order"] == ["ctl", "m"]
    f = r.frame
    for j in range(9):  # the controller samples x at its own step instant t_k = 10 j ms
        assert f["ctl.u"].iloc[1 + 10 * j] == pytest.approx(-50.0 * f["m.x"].iloc[10 * j], rel=1e-12, abs=1e-15)


def test_variable_level_algebraic_loops(toys):
    from mr_cosim.orchestrator.checks import load_component_infos
    from mr_cosim.orchestrator.graph import algebraic_loops
    from mr_cosim.orchestrator.scenario import scenario_from_dict

    data = two_mass()
    path = write(toys, "loops", data)
    sc = scenario_from_dict(data, path)
    assert algebraic_loops(sc, load_component_infos(sc, path)) == []  # masses declared state-output
    for c in data["components"].values():
        c.pop("feedthrough", None)
    sc = scenario_from_dict(data, path)
    loops = algebraic_loops(sc, load_component_infos(sc, path))
    assert len(loops) == 1 and {"spring.F1", "m1.F", "m1.x", "spring.x1"} <= set(loops[0])


@pytest.mark.parametrize("algorithm", ["jacobi", "iterative"])
def test_outputs_read_straight_into_the_signal_vector_equal_the_copy_path(toys, monkeypatch, algorithm):
    """Real output ports with contiguous slots are read by fmi2GetReal in place into the signal
    vector; the run is bit-identical to copying through the port buffers (binding disabled)."""
    from mr_cosim.orchestrator.fmu_instance import FmuInstance
    from mr_cosim.orchestrator.system import build_system

    data = two_mass({"name": algorithm}, stop_time=0.05)
    prep = prepare(write(toys, f"direct_{algorithm}", data))
    system = build_system(prep.scenario, prep.infos, needed=set(prep.scenario.recording.signals))
    try:  # the read outputs own consecutive slots: every instance's Real port is bound
        for inst in system.instances:
            for _getter, port in inst._out_fast:
                assert port.direct is not None, (inst.name, port.names)
                assert np.array_equal(np.diff(port.index), np.ones(port.n - 1))
    finally:
        system.close()
    direct, _ = run_prepared(prep, None, progress=False, plots=False)
    monkeypatch.setattr(FmuInstance, "bind_signal_vector", lambda self, y: None)
    copied, _ = run_prepared(prepare(write(toys, f"copy_{algorithm}", data)), None, progress=False, plots=False)
    assert direct.complete and copied.complete
    pd.testing.assert_frame_equal(direct.frame, copied.frame, check_exact=True)
    assert np.ptp(direct.frame["m1.x"]) > 0.0
