"""The public Python API (mr_cosim.run / validate / build_fmus / sweep) and README's example."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

import mr_cosim
from mr_cosim.orchestrator.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "quarter_car_bump.json"


def test_readme_api_example_runs(capsys):
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    first = capsys.readouterr().out.splitlines()[0].split()
    assert first[0] == "True"
    assert 0.0 < float(first[1]) <= 10.0  # KPI1 is clipped to 0 ... 10 (Eq. 6.1)


def test_run_returns_frame_kpis_and_metadata(tmp_path):
    res = mr_cosim.run(SCENARIO, {"stop_time": 0.6}, out=tmp_path / "r")
    assert res.complete and res.error is None
    t = res.frame["time"].to_numpy()
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.6, abs=1e-12)
    assert np.allclose(np.diff(t), 1e-3, atol=1e-12)
    # before the bump (0.4 s) only the modNVEP damper's small force at rest (~20 N on 561 kg)
    # moves the body; the bump then excites it by well over an order of magnitude more
    before = np.max(np.abs(res.frame.loc[res.frame["time"] < 0.39, "body.Zdd_s"]))
    after = np.max(np.abs(res.frame.loc[res.frame["time"] > 0.4, "body.Zdd_s"]))
    assert before < 0.1 and after > 20 * before
    assert set(res.kpis) >= {"KPI1", "KPI2", "energy"}
    assert res.metadata["complete"] is True and res.metadata["kpis"] == res.kpis
    assert res.real_time_factor > 0
    assert (tmp_path / "r" / "results.parquet").is_file() and res.files["metadata"].is_file()


def test_run_without_out_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setenv("MRCOSIM_FMU_DIR", str(ROOT / "build" / "fmus"))  # FMUs built where they always are
    monkeypatch.chdir(tmp_path)
    res = mr_cosim.run(SCENARIO, ["stop_time=0.05"])
    assert res.out_dir is None and res.files == {}
    assert list(tmp_path.iterdir()) == []


def test_overrides_change_the_physics():
    soft = mr_cosim.run(SCENARIO, {"stop_time": 0.8, "damper.I_cmd": 0.0})
    hard = mr_cosim.run(SCENARIO, {"stop_time": 0.8, "damper.I_cmd": 1.0})
    # more current, more damping: a smaller suspension stroke over the bump
    assert hard.frame["body.x_rel"].abs().max() < soft.frame["body.x_rel"].abs().max()
    assert hard.kpis["energy"] > soft.kpis["energy"] == pytest.approx(0.0, abs=1e-9)


def test_validate_reports_and_raises(tmp_path):
    ok = mr_cosim.validate(SCENARIO)
    assert ok.n_components == 4 and ok.algorithm == "iterative" and ok.n_steps == 3000
    with pytest.raises(ScenarioError, match="did you mean"):
        mr_cosim.validate(SCENARIO, {"damper.I_cmdd": 1.0})
    with pytest.raises(TypeError, match="mapping or a list"):
        mr_cosim.validate(SCENARIO, "damper.I_cmd=1")


def test_build_fmus_returns_paths(tmp_path):
    paths = mr_cosim.build_fmus(["Wheel"], tmp_path)
    assert set(paths) == {"Wheel"} and paths["Wheel"].suffix == ".fmu" and paths["Wheel"].is_file()


def test_api_names_are_listed():
    assert set(mr_cosim.__all__) >= {"run", "validate", "build_fmus", "sweep", "SimulationResult"}
    with pytest.raises(AttributeError):
        mr_cosim.no_such_thing  # noqa: B018
