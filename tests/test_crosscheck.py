"""``cosim crosscheck DIR`` on a folder in the FMI cross-check layout built from the toy FMUs:
every model with a correct reference passes, a wrong reference and FMUs that cannot be read or
loaded are failed rows, and the exit code says so."""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from signal_toys.build import build_signal_toys

from mr_cosim.commands import crosscheck

OPT = "StartTime, 0.0\nStopTime, 1.0\nStepSize, 0.001\nRelTol, 1e-4\n"
TAU_S = 0.1  # ToyLag's default time constant


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    return build_signal_toys(tmp_path_factory.getbasetemp() / "signal_toys")


def _records(**columns: np.ndarray) -> np.ndarray:
    return np.rec.fromarrays(list(columns.values()), names=",".join(columns))


def _fmpy_reference(fmu: Path, inputs: Path, out: Path, names: list[str]) -> None:
    """The reference of another tool: fmpy.simulate_fmu, in its own process (as a cross-check
    reference comes from another tool; two hosts of pythonfmu FMUs in one process are avoided)."""
    code = (
        "import sys, fmpy; from fmpy.util import read_csv, write_csv; "
        "r = fmpy.simulate_fmu(sys.argv[1], stop_time=1.0, step_size=1e-3, output_interval=1e-3, "
        "input=read_csv(sys.argv[2]), output=sys.argv[4].split(',')); write_csv(sys.argv[3], r)"
    )
    subprocess.run(
        [sys.executable, "-c", code, str(fmu), str(inputs), str(out), ",".join(names)], check=True, timeout=120
    )


def _layout(root: Path, toys: dict[str, Path], lag_gain: float = 1.0) -> Path:
    """Three models in two sub-folders (tool/version layout); references from fmpy or analytic."""
    from fmpy.util import write_csv

    a, b = root / "ToolA" / "1.0", root / "ToolB" / "2.0"
    for d in (a, b):
        d.mkdir(parents=True)
    # Integrator: u (sine, event at 0.5 s) and n from _in.csv; reference = fmpy.simulate_fmu
    shutil.copy(toys["ToyIntegrator"], a / "ToyIntegrator.fmu")
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.02), 10)
    t = np.concatenate([t[:26], [0.5], t[26:]])
    u = np.concatenate([np.sin(2 * np.pi * t[:26]), 1.0 + np.sin(2 * np.pi * t[26:])])
    write_csv(a / "ToyIntegrator_in.csv", _records(time=t, u=u, n=np.floor(5 * t)))
    (a / "ToyIntegrator_ref.opt").write_text(OPT)
    _fmpy_reference(a / "ToyIntegrator.fmu", a / "ToyIntegrator_in.csv", a / "ToyIntegrator_ref.csv", ["y", "n_out"])
    # Oscillator: no inputs, analytic x = cos(2 pi t) on a coarser grid than the run
    shutil.copy(toys["ToyOscillator"], a / "ToyOscillator.fmu")
    tr = np.linspace(0.0, 1.0, 201)
    write_csv(
        a / "ToyOscillator_ref.csv", _records(time=tr, x=np.cos(2 * np.pi * tr), v=-2 * np.pi * np.sin(2 * np.pi * tr))
    )
    (a / "ToyOscillator_ref.opt").write_text(OPT)
    # Lag: unit step at 0.2 s (repeated time = event), analytic first-order response
    shutil.copy(toys["ToyLag"], b / "ToyLag.fmu")
    (b / "ToyLag_in.csv").write_text('"time","u"\n0,0\n0.2,0\n0.2,1\n1,1\n')
    (b / "ToyLag_ref.opt").write_text(OPT)
    tl = np.linspace(0.0, 1.0, 1001)
    x = np.where(tl > 0.2, 1.0 - np.exp(-(tl - 0.2) / TAU_S), 0.0)
    write_csv(b / "ToyLag_ref.csv", _records(time=tl, x=lag_gain * x))
    return root


def _run(folder: Path, capsys, out: Path | None = None) -> tuple[int, str]:
    code = crosscheck.main(argparse.Namespace(folder=folder, out=out))
    return code, capsys.readouterr().out


def test_all_models_pass_and_out_csv_is_written(toys, tmp_path, capsys):
    from fmpy.util import read_csv

    root = _layout(tmp_path / "xc", toys)
    code, out = _run(root, capsys)
    assert code == 0, out
    rows = {line.split()[0]: line for line in out.splitlines() if line.startswith("Tool")}
    assert set(rows) == {"ToolA/1.0/ToyIntegrator", "ToolA/1.0/ToyOscillator", "ToolB/2.0/ToyLag"}
    assert all(" pass " in r for r in rows.values())
    assert rows["ToolA/1.0/ToyIntegrator"].split()[1] == "2"  # u and n driven from the _in.csv
    assert "3 of 3 passed" in out
    res = read_csv(root / "ToolB" / "2.0" / "ToyLag_out.csv")
    assert res.dtype.names == ("time", "x")
    t = res["time"]
    exact = np.where(t > 0.2, 1.0 - np.exp(-(t - 0.2) / TAU_S), 0.0)
    # exact ZOH step and the step on a grid point: the lag is exact to rounding
    assert np.max(np.abs(res["x"] - exact)) < 1e-12


def test_wrong_reference_and_unloadable_fmus_fail(toys, tmp_path, capsys):
    root = _layout(tmp_path / "xc", toys, lag_gain=2.0)  # deliberately wrong reference
    c = root / "ToolC" / "1.0"
    c.mkdir(parents=True)
    (c / "Garbage.fmu").write_bytes(b"this is not a zip archive")
    with zipfile.ZipFile(toys["ToyOscillator"]) as zin, zipfile.ZipFile(c / "NoBinary.fmu", "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    for name in ("Garbage", "NoBinary"):
        (c / f"{name}_ref.opt").write_text(OPT)
        shutil.copy(root / "ToolA" / "1.0" / "ToyOscillator_ref.csv", c / f"{name}_ref.csv")
    out_dir = tmp_path / "results"
    code, out = _run(root, capsys, out=out_dir)
    assert code == 1
    rows = {line.split()[0]: line for line in out.splitlines() if line.startswith("Tool")}
    assert " FAIL " in rows["ToolB/2.0/ToyLag"] and "outside epsilon band" in rows["ToolB/2.0/ToyLag"]
    assert " pass " in rows["ToolA/1.0/ToyIntegrator"] and " pass " in rows["ToolA/1.0/ToyOscillator"]
    assert " FAIL " in rows["ToolC/1.0/Garbage"] and "cannot read the FMU" in rows["ToolC/1.0/Garbage"]
    assert " FAIL " in rows["ToolC/1.0/NoBinary"] and "shared library" in rows["ToolC/1.0/NoBinary"]
    assert "2 of 5 passed, 3 failed" in out
    assert (out_dir / "ToolB" / "2.0" / "ToyLag_out.csv").is_file()  # --out mirrors the layout
    assert not (root / "ToolB" / "2.0" / "ToyLag_out.csv").exists()


def test_empty_folder_exits_2(tmp_path, capsys):
    assert crosscheck.main(argparse.Namespace(folder=tmp_path, out=None)) == 2
    assert "no .fmu files" in capsys.readouterr().err


def test_step_size_that_does_not_divide_the_run(toys, tmp_path, capsys):
    """StepSize 0.003 s over 1 s: the run takes 334 equal steps ending exactly at StopTime (said in
    the row) and still passes against the analytic oscillator."""
    from fmpy.util import read_csv, write_csv

    d = tmp_path / "xc"
    d.mkdir()
    shutil.copy(toys["ToyOscillator"], d / "Osc.fmu")
    (d / "Osc_ref.opt").write_text("StartTime, 0.0\nStopTime, 1.0\nStepSize, 0.003\nRelTol, 1e-4\n")
    tr = np.linspace(0.0, 1.0, 101)
    write_csv(d / "Osc_ref.csv", _records(time=tr, x=np.cos(2 * np.pi * tr)))
    code, out = _run(d, capsys)
    assert code == 0, out
    assert "334" in out and "StepSize does not divide the run" in out
    res = read_csv(d / "Osc_out.csv")
    assert res["time"][-1] == 1.0 and len(res) == 335
    np.testing.assert_allclose(res["x"], np.cos(2 * np.pi * res["time"]), rtol=0, atol=1e-9)
