"""The shipped on-road quarter-car scenario with the project's FMUs, against the monolithic
reference (mr_cosim.components.vehicle.reference, solve_ivp at rtol 1e-10): the scenario default (iterative,
trapezoidal coupling) is within 1 % RMS on the sprung acceleration at the 1 ms plant step,
while Jacobi's explicit coupling of the stiff 1.1 A damper fails."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from mr_cosim.commands import run as run_cmd
from mr_cosim.components.road.profiles import StepBump
from mr_cosim.components.vehicle import reference as ref
from mr_cosim.datafiles import default_damper_table
from mr_cosim.orchestrator.runner import prepare, run_prepared
from mr_cosim.orchestrator.scenario import JacobiSpec

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "quarter_car_bump.json"
#: the accuracy window of benchmarks/cosim_accuracy.py (bump at 0.4 s, decay by 1.5 s)
T_END = 1.5


@pytest.fixture(scope="module")
def scenario_data():
    return json.loads(SCENARIO.read_text())


def _reference(current: float, data: dict) -> np.ndarray:
    road = data["components"]["road"]["parameters"]
    model = data["components"]["damper"]["parameters"]["model"]
    t = np.round(np.arange(0.0, T_END + 5e-4, 1e-3), 9)
    res = ref.simulate_quarter_car(
        ref.MRDamperLaw(model, default_damper_table(model)),
        current,
        StepBump.for_speed(road["speed"], height_m=road["height"], start_s=road["start"]),
        t_end=T_END,
        t_out=t,
    )
    return np.asarray(res["Zdd_s"])


def _rel_error(a: np.ndarray, a_ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - a_ref) ** 2) / np.mean(a_ref**2)))


@pytest.mark.parametrize("current", [0.0, 1.1])
def test_default_algorithm_within_one_percent_jacobi_fails_at_1_1_A(scenario_data, current):
    a_ref = _reference(current, scenario_data)
    errs = {}
    for alg in ("default", "jacobi") if current == 1.1 else ("default",):
        sets = [f"stop_time={T_END}", f"damper.I_cmd={current}"]
        prep = prepare(SCENARIO, sets, run_cmd.builtin_fmu, run_cmd.kpi_registry())
        if alg == "jacobi":
            prep.scenario.algorithm = JacobiSpec(name="jacobi")
        r, _ = run_prepared(prep, None, progress=False)
        assert r.complete, r.error
        errs[alg] = _rel_error(r.frame["body.Zdd_s"].to_numpy(), a_ref)
        if alg == "default":
            assert r.statistics["nonconverged_steps"] == 0
    assert errs["default"] <= 0.01
    if current == 1.1:
        assert errs["jacobi"] > 0.1  # c*h/m ~ 1.5 at 1 ms: the explicit coupling chatters


def test_cosim_run_quarter_car_writes_results_and_kpis(tmp_path, capsys):
    args = argparse.Namespace(
        scenario=SCENARIO, overrides=["stop_time=0.5"], out=tmp_path / "qc", no_plots=False, no_progress=True
    )
    assert run_cmd.main(args) == 0
    assert "complete" in capsys.readouterr().out
    kpis = json.loads((tmp_path / "qc" / "kpis.json").read_text())["kpis"]
    assert 0.0 <= kpis["KPI1"] <= 10.0 and 0.0 <= kpis["KPI2"] <= 10.0
    assert kpis["Zdd_s_peak"] >= kpis["Zdd_s_rms"] > 0.0
    assert kpis["energy"] == pytest.approx(0.0, abs=1e-12)  # 0 A passive: no electrical energy
    meta = json.loads((tmp_path / "qc" / "metadata.json").read_text())
    assert set(meta["fmus"]) == {"road", "wheel", "body", "damper"}
    assert meta["algorithm"]["group"] == ["wheel", "body", "damper"]
    assert len(list((tmp_path / "qc" / "plots").glob("*.png"))) == 3


def test_fused_member_path_matches_generic_fmu_instance_path(monkeypatch):
    """The iterative sweep's fused Python-float member step (mr_cosim.orchestrator.algorithms.fused) and the
    vectorised FmuInstance methods compute the same IEEE operations: bit-identical frames and
    iteration counts at 1.1 A (1.5 iterations per step, so restores and IQN-ILS updates run)."""
    from mr_cosim.orchestrator.algorithms import fused

    def run():
        prep = prepare(SCENARIO, ["stop_time=0.6", "damper.I_cmd=1.1"], run_cmd.builtin_fmu, run_cmd.kpi_registry())
        r, _ = run_prepared(prep, None, progress=False)
        assert r.complete, r.error
        return r

    fast = run()
    monkeypatch.setattr(fused.FusedMember, "eligible", staticmethod(lambda inst: False))
    generic = run()
    assert fast.iterations.mean() > 1.2  # the re-stepping path is exercised
    assert np.array_equal(fast.iterations, generic.iterations)
    assert fast.frame.equals(generic.frame)
