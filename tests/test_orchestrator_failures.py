"""Failure paths of ``cosim run``: NaN output, doStep discard, FMU exception, Ctrl-C.

Each stops the run cleanly: results up to the failure are written and flagged incomplete,
the message names component, time and (for NaN) variable, the exit code is non-zero.
"""

from __future__ import annotations

import argparse
import json

import pandas as pd
import pytest
from orchestrator_toys.build import build_toys
from orchestrator_toys.scenarios import write

from mr_cosim.commands import run as run_cmd

FAIL_TIME = 0.05
STEP = 0.001


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    paths = build_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")
    return next(iter(paths.values())).parent


def _scenario(mode: int) -> dict:
    return {
        "stop_time": 0.2,
        "step": STEP,
        "components": {
            "f": {"fmu": "ToyFaulty.fmu", "parameters": {"mode": mode, "fail_time": FAIL_TIME, "u": 2.0}},
            "m": {"fmu": "ToyMass.fmu", "feedthrough": False},
        },
        "connections": [{"from": "f.y", "to": "m.F"}],
        "algorithm": {"name": "gauss_seidel"},
    }


def _cli(path, out) -> int:
    args = argparse.Namespace(scenario=path, overrides=[], out=out, no_plots=True, no_progress=True)
    return run_cmd.main(args, resolver=lambda name: (_ for _ in ()).throw(LookupError(name)))


# (mode 2, a discarded step with fmi2Terminated, is a clean end: tests/test_master_edge_cases.py)
@pytest.mark.parametrize("mode, status, variable", [(1, "not finite", "y"), (3, "fmi2DoStep returned", None)])
def test_fmu_failure_stops_cleanly_with_partial_results(toys, tmp_path, capsys, mode, status, variable):
    out = tmp_path / "out"
    code = _cli(write(toys, f"fail{mode}", _scenario(mode)), out)
    err = capsys.readouterr().err
    assert code == 1
    assert "component 'f'" in err and f"t = {FAIL_TIME + (STEP if mode == 1 else 0):.6g} s" in err
    assert status in err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["complete"] is False and meta["exit_code"] == 1
    assert meta["failure"]["component"] == "f" and meta["failure"]["variable"] == variable
    frame = pd.read_csv(out / "results.csv")
    assert frame["time"].iloc[-1] == pytest.approx(FAIL_TIME, abs=0.5 * STEP)  # up to the failure
    assert frame["f.y"].notna().all()
    assert frame["f.y"].iloc[-1] == pytest.approx(2.0 * FAIL_TIME, rel=1e-9)  # the good samples are right
    if mode == 3:
        assert "model blew up" in err  # the FMU's own reason reaches the console


def test_ctrl_c_writes_partial_results_and_exits_130(toys, tmp_path, capsys):
    out = tmp_path / "out"
    code = _cli(write(toys, "fail_int", _scenario(4)), out)
    assert code == 130
    assert "interrupted" in capsys.readouterr().err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["complete"] is False and "Ctrl-C" in meta["error"]
    frame = pd.read_parquet(out / "results.parquet")
    assert 0 < frame["time"].iloc[-1] <= FAIL_TIME + STEP


def test_complete_run_exit_code_zero(toys, tmp_path):
    out = tmp_path / "ok"
    assert _cli(write(toys, "nofail", _scenario(0)), out) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["complete"] is True and meta["samples"] == 201
