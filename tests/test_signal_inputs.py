"""Signal inputs from CSV/Parquet files (orchestrator/signals.py), start values of unconnected
inputs and results.csv precision, on toy pythonfmu FMUs (tests/signal_toys)."""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from signal_toys.build import build_signal_toys

from mr_cosim.orchestrator.errors import ScenarioError
from mr_cosim.orchestrator.runner import prepare, run_prepared
from mr_cosim.toolchain import find_c_compiler

H = 1e-3


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    return build_signal_toys(tmp_path_factory.getbasetemp() / "signal_toys")


def _signal_rows() -> pd.DataFrame:
    """u: a sine sampled every 10 ms with an event (repeated time) at 0.5 s, n: a staircase."""
    t = np.round(np.arange(0.0, 1.0 + 1e-9, 0.01), 10)
    u = np.sin(2.0 * np.pi * t)
    k = 51  # t[50] = 0.5
    t = np.concatenate([t[:k], [0.5], t[k:]])
    u = np.concatenate([u[:k], [u[k - 1] + 2.0], u[k:] + 2.0])
    return pd.DataFrame({"time": t, "u": u, "n": np.floor(t * 10.0).astype(int)})


def _scenario(folder: Path, fmu: Path, inputs: list[dict], **extra) -> Path:
    data = {
        "stop_time": 1.0,
        "step": H,
        "components": {"toy": {"fmu": str(fmu)}},
        "inputs": inputs,
        "algorithm": {"name": "jacobi"},
        "recording": {"signals": ["toy.y", "toy.u_out", "toy.n_out"]},
    }
    data.update(extra)
    path = folder / "scenario.json"
    path.write_text(json.dumps(data))
    return path


def test_csv_input_reproduces_fmpy_simulate_fmu(toys, tmp_path):
    """The master applies u(t_n) at each communication point and holds it, as fmpy's CS loop does
    (Input.apply(t, after_event=True), then doStep): the integral y = sum u(t_n) h and the
    feedthrough u_out must agree to rounding (1e-12 of their range; both run the same held-input
    sequence, the only difference is where the sums round)."""
    from fmpy.util import read_csv

    rows = _signal_rows()
    rows.to_csv(tmp_path / "signals.csv", index=False)
    path = _scenario(
        tmp_path,
        toys["ToyIntegrator"],
        [{"to": "toy.u", "file": "signals.csv"}, {"to": "toy.n", "file": "signals.csv"}],
        recording={"signals": ["toy.y", "toy.u_out", "toy.n_out"], "refresh_outputs": False},
    )
    prep = prepare(path)
    result, _ = run_prepared(prep, None, progress=False)
    assert result.complete, result.error
    assert result.statistics["stepping_loop"] == "native" or find_c_compiler() is None
    # fmpy in its own process (one host of pythonfmu FMUs per process); its CSV is round-trip exact
    code = (
        "import sys, fmpy; from fmpy.util import read_csv, write_csv; "
        "r = fmpy.simulate_fmu(sys.argv[1], start_time=0.0, stop_time=1.0, step_size=1e-3, "
        "output_interval=1e-3, input=read_csv(sys.argv[2]), output=['y', 'u_out', 'n_out']); "
        "write_csv(sys.argv[3], r)"
    )
    subprocess.run(
        [
            sys.executable,
            "-c",
            code,
            str(toys["ToyIntegrator"]),
            str(tmp_path / "signals.csv"),
            str(tmp_path / "fmpy.csv"),
        ],
        check=True,
        timeout=120,
    )
    ref = read_csv(tmp_path / "fmpy.csv")
    frame = result.frame
    assert len(frame) == len(ref) == 1001
    np.testing.assert_allclose(frame["time"], ref["time"], rtol=0, atol=1e-12)
    for name in ("y", "u_out", "n_out"):
        ours, theirs = frame[f"toy.{name}"].to_numpy(), np.asarray(ref[name], dtype=float)
        span = max(np.ptp(theirs), 1.0)
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * span, name
    # and the physics: u jumps by 2 at the event, so y's slope does (held input, exact integral)
    y = frame["toy.y"].to_numpy()
    slope = np.diff(y) / H
    # t = 0.499 s: 90 % of the way from the 0.49 s row to the left limit sin(pi) of the event
    assert slope[499] == pytest.approx(0.1 * math.sin(2 * math.pi * 0.49), abs=1e-9)
    assert slope[500] == pytest.approx(2.0 + math.sin(2 * math.pi * 0.5), abs=1e-9)


def test_parquet_hold_time_shift_scale_and_unit(toys, tmp_path):
    """Parquet file in ms, time_scale 1e-3, shift 0.2 s, value scale/offset, hold: y is the exact
    integral of the piecewise-constant input."""
    pd.DataFrame({"t_ms": [-200.0, 300.0, 1000.0], "v": [1.0, 3.0, 3.0]}).to_parquet(tmp_path / "u.parquet")
    path = _scenario(
        tmp_path,
        toys["ToyIntegrator"],
        [
            {
                "to": "toy.u",
                "file": "u.parquet",
                "column": "v",
                "time_column": "t_ms",
                "time_scale": 1e-3,
                "time_shift": 0.2,
                "scale": 0.5,
                "offset": 1.0,
                "interpolation": "hold",
            }
        ],
    )
    prep = prepare(path)
    assert any("u.parquet" in n and "hold" in n for n in prep.notes)
    result, paths = run_prepared(prep, tmp_path / "out", progress=False, plots=False)
    assert result.complete, result.error
    y = result.frame["toy.y"].to_numpy()
    t = result.frame["time"].to_numpy()
    # u = 1.5 for t < 0.5 s, 2.5 from 0.5 s (the row at 300 ms + 200 ms)
    expected = np.where(t <= 0.5, 1.5 * t, 0.75 + 2.5 * (t - 0.5))
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-12)
    meta = json.loads(paths["metadata"].read_text())
    assert meta["signal_inputs"][0]["column"] == "v" and meta["signal_inputs"][0]["rows"] == 3


def test_results_csv_round_trips_the_parquet_values(toys, tmp_path):
    _signal_rows().to_csv(tmp_path / "signals.csv", index=False)
    path = _scenario(tmp_path, toys["ToyIntegrator"], [{"to": "toy.u", "file": "signals.csv"}], stop_time=0.2)
    result, paths = run_prepared(prepare(path), tmp_path / "out", progress=False, plots=False)
    assert result.complete
    csv = pd.read_csv(paths["csv"])
    parquet = pd.read_parquet(paths["parquet"])
    assert (csv.to_numpy() == parquet.to_numpy()).all()  # bit for bit: shortest round-trip repr


def test_unconnected_input_keeps_the_fmu_start_value(toys, tmp_path, capsys):
    """ToyIntegrator declares u start 0.25, n start 0: with nothing driving them y = 0.25 t, and
    cosim validate says so."""
    from mr_cosim.commands import validate

    path = _scenario(tmp_path, toys["ToyIntegrator"], [], stop_time=0.5)
    args = argparse.Namespace(scenario=path, overrides=[])
    assert validate.main(args, resolver=None) == 0
    out = capsys.readouterr().out
    assert "input 'toy.u' is not connected: it keeps the FMU's start value 0.25" in out
    result, _ = run_prepared(prepare(path), None, progress=False)
    t = result.frame["time"].to_numpy()
    np.testing.assert_allclose(result.frame["toy.y"], 0.25 * t, rtol=0, atol=1e-14)


def test_unconnected_input_without_start_value_is_an_error(toys, tmp_path):
    """An FMU whose input declares no start value (modelDescription edited) still needs one."""
    src = toys["ToyLag"]
    dst = tmp_path / "NoStart.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                head, rest = text.split('name="u"', 1)
                block, tail = rest.split("</ScalarVariable>", 1)
                block = block.replace('start="0.0"', "").replace('start="0"', "")
                data = (head + 'name="u"' + block + "</ScalarVariable>" + tail).encode()
            zout.writestr(item, data)
    data = {"stop_time": 0.1, "step": H, "components": {"lag": {"fmu": str(dst)}}}
    (tmp_path / "s.json").write_text(json.dumps(data))
    with pytest.warns(UserWarning), pytest.raises(ScenarioError) as err:
        prepare(tmp_path / "s.json")
    assert "input 'lag.u' is not connected and the FMU declares no start value" in str(err.value)


# -- every bad-file case: one issue naming the file, the row/line and the column ---------------


def _write(folder: Path, name: str, text: str) -> None:
    (folder / name).write_text(text)


BAD_CSV = [
    # (file text, input spec extras, expected fragments)
    ("time,u\n0,1\n0.5,2\n0.4,3\n1,4\n", {}, ["bad.csv, line 4, column 'time'", "before the previous row"]),
    ("time,u\n0,1\n0.5,2\n0.5,3\n0.5,4\n1,4\n", {}, ["bad.csv, line 5, column 'time'", "more than twice"]),
    ("time,u\n0,1\n0.5,nan\n1,4\n", {}, ["bad.csv, line 3, column 'u'", "NaN"]),
    ("time,u\n0,1\n0.5,inf\n1,4\n", {}, ["bad.csv, line 3, column 'u'", "infinite"]),
    ("time,u\n0,1\n0.5,\n1,4\n", {}, ["bad.csv, line 3, column 'u'", "empty cell"]),
    ("time,u\n0,1\n0.5,abc\n1,4\n", {}, ["bad.csv, line 3, column 'u'", "'abc' is not a number"]),
    ("time,u\n0,1\nx,2\n1,4\n", {}, ["bad.csv, line 3, column 'time'", "'x' is not a number"]),
    ("time,u\n0,1\n0.5,2\n", {}, ["bad.csv, line 3, column 'time'", "longer than the data"]),
    ("time,u\n0.1,1\n1,2\n", {}, ["bad.csv, line 2, column 'time'", "after start_time"]),
    ("time,v\n0,1\n1,2\n", {}, ["bad.csv: no column 'u'", "(columns: time, v)"]),
    ("time,u_ms\n0,1\n1,2\n", {"column": "u_m"}, ["no column 'u_m'; did you mean 'u_ms'"]),
    ("t,u\n0,1\n1,2\n", {}, ["bad.csv: no column 'time'"]),
    ("time,n\n0,1\n0.5,1.5\n1,2\n", {"to": "toy.n"}, ["bad.csv, line 3, column 'n'", "expected an integer"]),
    ("time,u\n", {}, ["bad.csv: the file has no data rows"]),
]


@pytest.mark.parametrize("text, extra, fragments", BAD_CSV)
def test_bad_signal_file_is_one_clear_issue(toys, tmp_path, text, extra, fragments):
    _write(tmp_path, "bad.csv", text)
    spec = {"to": "toy.u", "file": "bad.csv", **extra}
    path = _scenario(tmp_path, toys["ToyIntegrator"], [spec])
    with pytest.raises(ScenarioError) as err:
        prepare(path)
    assert len(err.value.issues) == 1
    issue = err.value.issues[0]
    assert issue.json_path == "$.inputs[0]"
    for f in fragments:
        assert f in issue.message, issue.message
    assert "\n" not in issue.message


def test_bad_parquet_names_the_row(toys, tmp_path):
    pd.DataFrame({"time": [0.0, 0.5, 1.0], "u": [1.0, np.nan, 2.0]}).to_parquet(tmp_path / "bad.parquet")
    path = _scenario(tmp_path, toys["ToyIntegrator"], [{"to": "toy.u", "file": "bad.parquet"}])
    with pytest.raises(ScenarioError, match=r"bad\.parquet, row 2, column 'u': value is NaN"):
        prepare(path)


@pytest.mark.parametrize(
    "spec, where, fragment",
    [
        ({"to": "toy.u", "file": "missing.csv"}, "$.inputs[0]", "signal file not found"),
        ({"to": "toy.u", "file": "data.txt"}, "$.inputs[0]", "unsupported file type '.txt'"),
        ({"to": "toy.y", "file": "ok.csv"}, "$.inputs[0].to", "causality 'output'; expected an input"),
        ({"to": "toy.uu", "file": "ok.csv"}, "$.inputs[0].to", "did you mean 'u'"),
        (
            {"to": "toy.n", "file": "ok.csv", "column": "u", "interpolation": "linear"},
            "$.inputs[0].interpolation",
            "expected 'hold'",
        ),
    ],
)
def test_bad_signal_target_or_file(toys, tmp_path, spec, where, fragment):
    _write(tmp_path, "ok.csv", "time,u\n0,1\n1,2\n")
    _write(tmp_path, "data.txt", "time,u\n0,1\n1,2\n")
    path = _scenario(tmp_path, toys["ToyIntegrator"], [spec])
    with pytest.raises(ScenarioError) as err:
        prepare(path)
    assert [i.json_path for i in err.value.issues] == [where]
    assert fragment in err.value.issues[0].message


def test_input_driven_twice_is_an_error(toys, tmp_path):
    _write(tmp_path, "ok.csv", "time,u\n0,1\n1,2\n")
    path = _scenario(
        tmp_path,
        toys["ToyIntegrator"],
        [{"to": "toy.u", "file": "ok.csv"}, {"to": "toy.u", "file": "ok.csv"}],
        components={"toy": {"fmu": str(toys["ToyIntegrator"]), "parameters": {"n": 1}}},
    )
    data = json.loads(path.read_text())
    data["inputs"].append({"to": "toy.n", "file": "ok.csv", "column": "u"})
    path.write_text(json.dumps(data))
    with pytest.raises(ScenarioError) as err:
        prepare(path)
    text = str(err.value)
    assert "already driven by inputs[0]" in text and "also given a constant" in text


def test_unit_must_match_the_fmu_unit(tmp_path):
    """The RoadSource FMU declares units: a signal in mm for an input in m is refused."""
    from mr_cosim.commands import run as run_cmd

    _write(tmp_path, "z.csv", "time,Z_r\n0,0\n1,0.01\n")
    data = json.loads((Path(__file__).resolve().parent.parent / "scenarios" / "quarter_car_bump.json").read_text())
    data["stop_time"] = 0.5
    data["connections"] = [c for c in data["connections"] if c["to"] != "wheel.Z_r"]
    data["inputs"] = [{"to": "wheel.Z_r", "file": "z.csv", "unit": "mm"}]
    data["recording"] = {"signals": ["body.Z_s", "wheel.Z_us"]}
    data["kpis"], data["plots"] = [], []
    (tmp_path / "s.json").write_text(json.dumps(data))
    with pytest.raises(ScenarioError) as err:
        prepare(tmp_path / "s.json", None, run_cmd.builtin_fmu)
    assert "'mm' differs from the unit 'm' that wheel declares for 'Z_r'" in str(err.value)
    data["inputs"][0]["unit"] = "m"
    (tmp_path / "s.json").write_text(json.dumps(data))
    prep = prepare(tmp_path / "s.json", None, run_cmd.builtin_fmu)
    result, _ = run_prepared(prep, None, progress=False)
    assert result.complete, result.error
    # a slow ramp of the road (1 cm/s): the wheel and body follow it quasi-statically
    assert result.frame["wheel.Z_us"].iloc[-1] == pytest.approx(0.005, rel=0.05)


def test_cli_run_with_a_bad_file_exits_2_in_one_line(toys, tmp_path, capsys):
    from mr_cosim.commands import run as run_cmd

    _write(tmp_path, "bad.csv", "time,u\n0,1\n0.5,nan\n1,4\n")
    path = _scenario(tmp_path, toys["ToyIntegrator"], [{"to": "toy.u", "file": "bad.csv"}])
    args = argparse.Namespace(scenario=path, overrides=[], out=tmp_path / "out", no_plots=True, no_progress=True)
    assert run_cmd.main(args) == 2
    err = capsys.readouterr().err
    assert "bad.csv, line 3, column 'u': value is NaN" in err
    assert "Traceback" not in err


def test_settle_holds_the_first_value_and_a_slower_component_samples_at_its_steps(toys, tmp_path):
    """ToyLag (T = 0.1 s, exact ZOH) with u = 1 from t = 0: the 0.5 s settle phase holds the first
    value, so x(0) = 1 - exp(-5); ToyIntegrator at a 5 ms step (ratio 5, Gauss-Seidel) samples the
    10 ms staircase only at its own steps: y = sum of u(t_k) * 5 ms over k = 0, 5, 10, ... ms."""
    rows = pd.DataFrame({"time": np.round(np.arange(0.0, 0.3 + 1e-9, 0.01), 10)})
    rows["u"] = np.floor(rows["time"] * 100.0 + 1e-9)  # 0, 1, 2, ... per 10 ms row
    rows.to_csv(tmp_path / "s.csv", index=False)
    data = {
        "stop_time": 0.3,
        "step": H,
        "components": {"lag": {"fmu": str(toys["ToyLag"])}, "toy": {"fmu": str(toys["ToyIntegrator"]), "step": 0.005}},
        "inputs": [
            {"to": "lag.u", "file": "s.csv", "offset": 1.0, "scale": 0.0},
            {"to": "toy.u", "file": "s.csv", "interpolation": "hold"},
        ],
        "algorithm": {"name": "gauss_seidel"},
        "initialisation": {"settle": {"duration": 0.5}},
        "recording": {"signals": ["lag.x", "toy.y"]},
    }
    (tmp_path / "s.json").write_text(json.dumps(data))
    result, _ = run_prepared(prepare(tmp_path / "s.json"), None, progress=False)
    assert result.complete, result.error
    f = result.frame
    t = f["time"].to_numpy()
    np.testing.assert_allclose(f["lag.x"], 1.0 - np.exp(-(t + 0.5) / 0.1), rtol=0, atol=1e-12)
    k = np.arange(0, 300, 5)  # the integrator's step instants [ms]
    y_at_steps = np.concatenate([[0.0], np.cumsum(np.floor(k / 10.0) * 0.005)])
    np.testing.assert_allclose(f["toy.y"].to_numpy()[::5], y_at_steps, rtol=0, atol=1e-12)


def test_ssp_export_refuses_signal_inputs(toys, tmp_path, capsys):
    from mr_cosim.commands import export

    _signal_rows().to_csv(tmp_path / "signals.csv", index=False)
    path = _scenario(tmp_path, toys["ToyIntegrator"], [{"to": "toy.u", "file": "signals.csv"}])
    args = argparse.Namespace(scenario=path, overrides=[], ssp=tmp_path / "x.ssp")
    assert export.main(args, resolver=None) == 2
    assert "signal inputs from files are not part of an SSP" in capsys.readouterr().err
    assert not (tmp_path / "x.ssp").exists()


def test_signal_feed_blocks_give_the_same_values_as_one_table():
    """The master samples signals in blocks of communication points; any block size gives the
    values of one table over the whole run (same times t_init + n h, same interpolation)."""
    from mr_cosim.orchestrator.signals import Signal, SignalInputs

    t = np.array([0.0, 0.5, 0.5, 2.0])  # with an event at 0.5 s
    sig = Signal("a.u", "Real", Path("x.csv"), "u", t, np.array([0.0, 1.0, 3.0, 0.0]), "linear", None, "")
    inputs = SignalInputs([sig])
    ref = inputs.table(-0.5 + np.arange(2501) * 1e-3)[:, 0]
    for block in (1, 7, 4096):
        feed = inputs.feed(-0.5, 1e-3, block=block)
        assert np.array_equal([feed.row(n)[0] for n in range(2501)], ref)
    assert ref[1000] == 3.0 and ref[999] == pytest.approx(0.998, abs=1e-12)  # right limit at the event


def test_signal_inputs_compiled_and_python_loops_agree_bit_for_bit(toys, tmp_path):
    """The signal hook runs in both stepping loops; the frames are identical."""
    from mr_cosim.orchestrator.master import simulate
    from mr_cosim.orchestrator.signals import load_signal_inputs

    if find_c_compiler() is None:
        pytest.skip("no C compiler: only the Python loop exists here")
    _signal_rows().to_csv(tmp_path / "signals.csv", index=False)
    path = _scenario(
        tmp_path,
        toys["ToyIntegrator"],
        [{"to": "toy.u", "file": "signals.csv"}, {"to": "toy.n", "file": "signals.csv"}],
    )
    prep = prepare(path)
    frames = {}
    for native in (True, False):
        sig = load_signal_inputs(prep.scenario, prep.file, prep.infos)
        res = simulate(prep.scenario, prep.infos, progress=False, native=native, signal_inputs=sig)
        assert res.complete, res.error
        frames[native] = res.frame
    pd.testing.assert_frame_equal(frames[True], frames[False], check_exact=True)
