"""IQN-ILS secant reuse across macro steps, with the restart of a step that the kept pairs mislead.

On the main job's start from standstill (static hold, stick-slip of the wheel on the soil) with
the thesis's P-LUT acceptance (TyreSoil ``sinkage_rtol = 0``, whose sinkage jumps where the table
value and the bisection fallback switch) the pairs kept from earlier steps describe another
contact regime: without the restart some steps end unconverged at the 30-iteration cap; with it
every step converges at the same tolerance.  (With the default exact sinkage these steps
converge either way.)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mr_cosim.commands.run import builtin_fmu
from mr_cosim.orchestrator.algorithms import iterative
from mr_cosim.orchestrator.algorithms.acceleration import IQNILS
from mr_cosim.orchestrator.checks import check_scenario, load_component_infos
from mr_cosim.orchestrator.master import simulate
from mr_cosim.orchestrator.scenario import scenario_from_dict

MAIN_JOB = Path(__file__).resolve().parent.parent / "scenarios" / "offroad_slope.json"


def _start_of_main_job(duration: float = 0.6):
    data = json.loads(MAIN_JOB.read_text())
    data["stop_time"] = duration
    data["kpis"], data["plots"] = [], []
    data["components"]["tyre"]["parameters"]["sinkage_rtol"] = 0.0  # the thesis's P-LUT acceptance
    sc = scenario_from_dict(data, MAIN_JOB)
    infos = load_component_infos(sc, MAIN_JOB, builtin_fmu)
    check_scenario(sc, infos, MAIN_JOB)
    return sc, infos


@pytest.mark.xdist_group("offroad")
def test_steps_misled_by_kept_pairs_restart_and_converge(monkeypatch):
    sc, infos = _start_of_main_job()
    assert sc.algorithm.reuse_steps == 2
    with_restart = simulate(sc, infos, progress=False).statistics
    monkeypatch.setattr(iterative, "RETRY_AFTER", 10**9)
    # and without the bracketing fallback, which would rescue some of those steps itself
    monkeypatch.setattr(iterative.Iterative, "_bracket", lambda self, history, t, scale: (0, [], float("inf"), []))
    without = simulate(sc, infos, progress=False).statistics
    assert without["nonconverged_steps"] > 0  # the failure the restart exists for
    assert with_restart["nonconverged_steps"] == 0
    assert with_restart["reuse_restarts"] > 0 and "reuse_restarts" not in without
    # a restarted step gets a full budget after its RETRY_AFTER sweeps (and the bracketing its own)
    budget = iterative.RETRY_AFTER + 2 * sc.algorithm.max_iterations + iterative.BRACKET_SEARCH + 1
    assert with_restart["iterations_max"] <= budget


def test_drop_kept_forgets_earlier_steps_only():
    acc = IQNILS(0.5, reuse_steps=2, size=2)
    scale = np.ones(2)
    acc.start_step(scale)
    x = np.zeros(2)
    for _ in range(3):
        hx = 0.5 * x + 1.0
        x = acc.update(x, hx, hx - x)
    acc.end_step()
    assert acc.old and acc.drop_kept() and not acc.old
    assert not acc.drop_kept()  # nothing left to forget
