"""Offline tuning (mr_cosim.tuning): objective of Eqs. 6.3 / 6.7 and reproducibility with a seed."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mr_cosim.tuning import CONTROLLERS, TuningProblem, merge_fragment, objective_from_frame, tune, write_outputs

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "controllers" / "quarter_car_pid.json"


def _frame(acc: np.ndarray, current: np.ndarray) -> pd.DataFrame:
    return pd.DataFrame({"time": np.arange(len(acc)) * 1e-3, "body.Zdd_s": acc, "ctl.I_cmd": current})


def test_objective_eq_6_3_and_6_7():
    pid = TuningProblem(str(SCENARIO), CONTROLLERS["pid"])
    apid = TuningProblem(str(SCENARIO), CONTROLLERS["adaptive_pid"], current_weight=2.0)
    still = _frame(np.zeros(3000), np.full(3000, 0.55))
    assert objective_from_frame(still, pid)["objective"] == 0.0  # KPI1 = KPI2 = 10
    assert objective_from_frame(still, apid)["objective"] == pytest.approx(2.0 * 0.5)  # w_i * 0.55 / 1.1
    t = np.arange(3000) * 1e-3
    slow = 2.0 * math.sqrt(2.0) * np.sin(2 * math.pi * 1.0 * t)  # RMS 2 m/s^2 in the KPI1 band
    rec = objective_from_frame(_frame(slow, np.zeros(3000)), pid)
    assert rec["kpi1"] == pytest.approx(2 * (5 - 2.0), abs=0.05)  # Eq. 6.1
    assert 9.8 < rec["kpi2"] < 10.0  # above 3 Hz only the filtfilt end transients of a sine not at rest
    assert rec["objective"] == pytest.approx(20.0 - rec["kpi1"] - rec["kpi2"])


def test_bad_bounds_are_named():
    with pytest.raises(ValueError, match="bounds"):
        TuningProblem(str(SCENARIO), CONTROLLERS["pid"], bounds=((0.0, 1.0),))
    with pytest.raises(ValueError, match=r"bounds\[K_I\]"):
        TuningProblem(str(SCENARIO), CONTROLLERS["pid"], bounds=((0.0, 1.0), (2.0, 1.0), (0.0, 1.0)))


def test_same_seed_gives_the_same_gains(tmp_path, monkeypatch):
    monkeypatch.setenv("MRCOSIM_FMU_DIR", str(tmp_path / "fmus"))
    problem = TuningProblem(
        str(SCENARIO), CONTROLLERS["pid"], overrides=("stop_time=0.6", 'algorithm={"name": "jacobi"}')
    )
    kw = dict(seed=7, maxiter=0, popsize=2, local_maxfev=3, workers=2, progress=False)
    a, b = tune(problem, **kw), tune(problem, **kw)
    assert np.array_equal(a.x, b.x) and a.objective == b.objective
    assert [r["objective"] for r in a.history] == [r["objective"] for r in b.history]
    assert len(a.history) >= 6  # a real search: population of 6, then the local stage
    assert a.objective == min(r["objective"] for r in a.history)
    for (lo, hi), v in zip(CONTROLLERS["pid"].bounds, a.x):
        assert lo <= v <= hi
    paths = write_outputs(a, tmp_path / "out")
    fragment = json.loads(paths["fragment"].read_text())
    report = json.loads(paths["report"].read_text())
    assert fragment == {"components": {"ctl": {"parameters": a.gains}}}
    assert report["settings"]["seed"] == 7 and report["evaluations"] == len(a.history)
    merged = merge_fragment(json.loads(SCENARIO.read_text()), fragment)
    assert merged["components"]["ctl"]["parameters"]["K_P"] == a.gains["K_P"]
