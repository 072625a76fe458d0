"""Closed-loop co-simulations of the shipped controller scenarios (quarter car, Test 1 of Section 8.3.1).

Each scenario of scenarios/controllers/ runs through the orchestrator (prepare + run_prepared) with
FMUs built for this session.  Checks:

* the tuned PID and adaptive PID lower the RMS of the KPI1-filtered (3 Hz low-pass, Eq. 6.1)
  sprung-mass acceleration against MRPassive - Soft; skyhook lowers it against MRPassive - Hard;
* energy (Eq. 8.2) is reported for each: 0 J for MRPassive - Soft, and for MRPassive - Hard the
  analytic value of a 1 A step through the 3 ms current lag, ``V (T - tau (1 - exp(-T / tau)))``;
* every commanded and effective current stays within 0 ... 1.1 A.
"""

from __future__ import annotations

import concurrent.futures
import math
from pathlib import Path

import numpy as np
import pytest

from mr_cosim.components.metrics.ride import kpi_filtered_acceleration, rms

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios" / "controllers"
CASES = ("passive_soft", "passive_hard", "skyhook", "pid", "adaptive_pid")


def _run(args: tuple[str, str]) -> dict:
    name, build_dir = args
    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.fmus.builder import ensure_built
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    prep = prepare(
        SCENARIOS / f"quarter_car_{name}.json", None, lambda n: ensure_built([n], build_dir)[n], kpi_registry()
    )
    result, _ = run_prepared(prep, None, progress=False, plots=False)
    from mr_cosim.orchestrator.kpi import compute_kpis

    assert result.complete, result.error
    f = result.frame
    return {
        "kpis": compute_kpis(f, prep.scenario, kpi_registry()),
        "t": f["time"].to_numpy(),
        "acc": f["body.Zdd_s"].to_numpy(),
        "I_cmd": f["ctl.I_cmd"].to_numpy(),
        "I_eff": f["damper.I_eff"].to_numpy(),
    }


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, dict]:
    from mr_cosim.fmus.builder import ensure_built

    build_dir = str(tmp_path_factory.mktemp("controller_cosim_fmus"))
    ensure_built(["RoadSource", "Wheel", "SprungBody", "MRDamper", "QuarterCarController"], build_dir)
    with concurrent.futures.ProcessPoolExecutor(2) as pool:
        return dict(zip(CASES, pool.map(_run, [(c, build_dir) for c in CASES])))


def kpi1_rms(run: dict) -> float:
    return rms(kpi_filtered_acceleration(run["acc"], 1000.0, "low"))


def test_tuned_pid_and_adaptive_pid_beat_mrpassive_soft(runs):
    soft = kpi1_rms(runs["passive_soft"])
    for name in ("pid", "adaptive_pid"):
        assert kpi1_rms(runs[name]) < 0.95 * soft, (name, kpi1_rms(runs[name]), soft)
        assert runs[name]["kpis"]["KPI1"] > runs["passive_soft"]["kpis"]["KPI1"]


def test_skyhook_beats_mrpassive_hard(runs):
    assert kpi1_rms(runs["skyhook"]) < 0.95 * kpi1_rms(runs["passive_hard"])


def test_energy_is_reported_and_matches_the_lag_analytics(runs):
    for name, run in runs.items():
        e = run["kpis"]["energy"]
        assert isinstance(e, float) and e >= 0.0, name
    assert runs["passive_soft"]["kpis"]["energy"] == 0.0
    T, tau, V = 3.0, 0.003, 12.0
    exact = V * (T - tau * (1.0 - math.exp(-T / tau)))
    # recorded I_eff at 1 kHz integrated by the ZOH rule: within one sample of the exact lag integral
    assert runs["passive_hard"]["kpis"]["energy"] == pytest.approx(exact, abs=V * 1e-3)
    assert 0.0 < runs["pid"]["kpis"]["energy"] < exact


def test_currents_stay_within_bounds(runs):
    for name, run in runs.items():
        for key in ("I_cmd", "I_eff"):
            x = run[key]
            assert np.all(np.isfinite(x)) and x.min() >= 0.0 and x.max() <= 1.1 + 1e-12, (name, key)
    assert runs["passive_hard"]["kpis"]["hard_limit_exceeded"] == 0.0  # 3 s is within the 30 s limit
    assert np.ptp(runs["skyhook"]["I_cmd"]) > 0.5  # the skyhook actually switches
