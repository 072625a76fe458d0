"""The master with FMUs written to the Reference-FMUs' contracts, and its edge cases.

One test (or more) per row of the edge-case table of the "master FMI users can trust" issue:
String outputs, self-termination (Stair), stop times off the step grid, exact-initial outputs
(BouncingBall/VanDerPol), range checks, a validate that initialises, per-instance log routing,
output-directory checks and lock, Ctrl-C during start-up, divergence of explicit coupling, and
``--set algorithm.name=...`` on every shipped scenario.  The toy FMUs are run through
``cosim run`` and compared with ``fmpy.simulate_fmu`` on the same FMU.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from orchestrator_toys.build import build_edge_toys
from orchestrator_toys.scenarios import write

from mr_cosim.commands import run as run_cmd
from mr_cosim.commands import validate as validate_cmd
from mr_cosim.orchestrator.errors import ScenarioError
from mr_cosim.orchestrator.output_dir import OutputDirError, claim_output_dir
from mr_cosim.orchestrator.scenario import load_scenario, scenario_from_dict

REPO = Path(__file__).resolve().parents[1]
NO_BUILTIN = staticmethod(lambda name: (_ for _ in ()).throw(LookupError(name)))


@pytest.fixture(scope="module")
def toys(tmp_path_factory):
    paths = build_edge_toys(tmp_path_factory.getbasetemp() / "orchestrator_toys")
    return paths["ToyText"].parent


def _run(path, out, overrides=()) -> int:
    args = argparse.Namespace(scenario=Path(path), overrides=list(overrides), out=out, no_plots=True, no_progress=True)
    return run_cmd.main(args, resolver=lambda name: (_ for _ in ()).throw(LookupError(name)))


def _validate(path, overrides=(), no_init=False, resolver=None) -> int:
    args = argparse.Namespace(scenario=Path(path), overrides=list(overrides), no_init=no_init)
    if resolver is None:
        return validate_cmd.main(args, resolver=lambda name: (_ for _ in ()).throw(LookupError(name)))
    return validate_cmd.main(args, resolver=resolver)


def _fmpy(fmu: Path, stop: float, step: float, start_values: dict, outputs: list[str]):
    from fmpy import simulate_fmu

    return simulate_fmu(
        str(fmu),
        stop_time=stop,
        step_size=step,
        output_interval=step,
        fmi_type="CoSimulation",
        start_values=start_values,
        output=outputs,
    )


# -- row 1: String outputs (Feedthrough contract) ------------------------------------------


def test_string_output_is_recorded_as_a_string_column_like_fmpy(toys, tmp_path):
    start = {"u": 1.5, "n_in": 3, "b_in": True, "label": "count"}
    sc = {"stop_time": 1.0, "step": 0.1, "components": {"ft": {"fmu": "ToyText.fmu", "parameters": start}}}
    out = tmp_path / "out"
    assert _run(write(toys, "text", sc), out) == 0
    frame = pd.read_parquet(out / "results.parquet")
    assert list(frame["ft.s_out"].unique()) == ["count 3"] and len(frame) == 11
    ref = _fmpy(toys / "ToyText.fmu", 1.0, 0.1, start, ["y", "n_out", "b_out"])
    np.testing.assert_array_equal(frame["time"].to_numpy(), ref["time"])
    np.testing.assert_array_equal(frame["ft.y"].to_numpy(), ref["y"])
    np.testing.assert_array_equal(frame["ft.n_out"].to_numpy(), ref["n_out"])
    np.testing.assert_array_equal(frame["ft.b_out"].to_numpy().astype(bool), ref["b_out"])
    assert pd.read_csv(out / "results.csv")["ft.s_out"].iloc[-1] == "count 3"


def test_string_signal_in_a_kpi_is_refused_by_validate(toys, capsys):
    sc = {
        "stop_time": 1.0,
        "step": 0.1,
        "components": {"ft": {"fmu": "ToyText.fmu", "parameters": {"u": 1.0, "n_in": 1, "b_in": False}}},
        "kpis": [{"name": "s", "kind": "rms", "signal": "ft.s_out"}],
    }
    assert _validate(write(toys, "text_kpi", sc), no_init=True) == 2
    assert "$.kpis[0].signal: 'ft.s_out' is String; a KPI needs a numeric signal" in capsys.readouterr().err


# -- row 2: self-termination (Stair contract) ------------------------------------------------


def test_fmu_that_ends_the_simulation_stops_cleanly_like_fmpy(toys, tmp_path, capsys):
    sc = {"stop_time": 12.0, "step": 0.5, "components": {"stair": {"fmu": "ToyStair.fmu"}}}
    out = tmp_path / "out"
    assert _run(write(toys, "stair", sc), out) == 0
    assert "ended the simulation at t = 9 s" in capsys.readouterr().out
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["complete"] is True and meta["terminated_by"]["component"] == "stair"
    assert meta["terminated_by"]["time_s"] == 9.0 and meta["simulated_time_s"] == 9.0
    frame = pd.read_csv(out / "results.csv")
    ref = _fmpy(toys / "ToyStair.fmu", 12.0, 0.5, {}, ["counter"])
    t_ref, first = np.unique(ref["time"], return_index=True)  # FMPy forces a last sample at 9.0 s
    np.testing.assert_array_equal(frame["time"].to_numpy(), t_ref)
    np.testing.assert_array_equal(frame["stair.counter"].to_numpy(), ref["counter"][first])
    assert frame["time"].iloc[-1] == 9.0 and frame["stair.counter"].iloc[-1] == 10
    assert "[stair] Discard logStatusDiscard: end of the stair at t = 9 s" in (out / "fmu.log").read_text()


# -- row 3: stop_time not a multiple of the step ---------------------------------------------


@pytest.mark.parametrize(
    "stop, step, hint", [(0.5, 0.3, "0.3 s or 0.6 s"), (1.05, 0.3, "0.9 s or 1.2 s"), (0.5, 1.0, "1 s")]
)
def test_stop_time_off_the_step_grid_is_refused(stop, step, hint):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({"stop_time": stop, "step": step, "components": {"a": {"fmu": "A.fmu"}}}, "s.json")
    text = str(err.value)
    assert "not a whole number" in text and hint in text and text.startswith("s.json: $:")


def test_communication_points_are_start_plus_n_steps(toys, tmp_path):
    sc = {"start_time": 0.1, "stop_time": 0.8, "step": 0.1, "components": {"ball": {"fmu": "ToyBall.fmu"}}}
    out = tmp_path / "out"
    assert _run(write(toys, "grid", sc), out) == 0
    t = pd.read_parquet(out / "results.parquet")["time"].to_numpy()
    np.testing.assert_array_equal(t, 0.1 + np.arange(8) * 0.1)  # t_n = t_start + n h, no accumulated sum


# -- row 4: start values of exact-initial outputs (BouncingBall / VanDerPol contract) -------


def test_exact_initial_output_start_value_is_accepted_and_matches_fmpy(toys, tmp_path):
    start = {"h": 2.0, "v": 1.0, "e": 0.8}
    sc = {"stop_time": 3.0, "step": 0.01, "components": {"ball": {"fmu": "ToyBall.fmu", "parameters": start}}}
    out = tmp_path / "out"
    assert _run(write(toys, "ball", sc), out) == 0
    frame = pd.read_parquet(out / "results.parquet")
    assert frame["ball.h"].iloc[0] == 2.0
    ref = _fmpy(toys / "ToyBall.fmu", 3.0, 0.01, start, ["h", "v"])
    np.testing.assert_array_equal(frame["time"].to_numpy(), ref["time"])
    # FMPy passes communicationStepSize = t_(n+1) - t_n (rounded differences of 0.01), we pass h
    # itself: the same model, stepped with step sizes a few ulp apart
    np.testing.assert_allclose(frame["ball.h"].to_numpy(), ref["h"], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(frame["ball.v"].to_numpy(), ref["v"], rtol=1e-12, atol=1e-12)
    assert frame["ball.h"].min() >= 0.0 and (frame["ball.v"].diff() > 0).any()  # it bounced


# -- row 5: declared ranges and enumeration items --------------------------------------------


def test_start_values_outside_declared_range_or_enumeration_are_refused(toys):
    from fmpy.model_description import Item, SimpleType

    from mr_cosim.orchestrator.checks import check_scenario, load_component_infos

    sc = scenario_from_dict(
        {
            "stop_time": 1.0,
            "step": 0.1,
            "components": {
                "m": {"fmu": str(toys / "ToyMass.fmu"), "parameters": {"m": -1.0, "F": 0.0}},
                "f": {"fmu": str(toys / "ToyFaulty.fmu"), "parameters": {"mode": 7, "u": 0.0}},
            },
        }
    )
    infos = load_component_infos(sc, None)
    infos["m"].variables["m"].min = "0"  # declared ranges, as a third-party FMU would have them
    infos["m"].variables["m"].unit = "kg"
    mode = infos["f"].variables["mode"]
    mode.type = "Enumeration"
    mode.declaredType = SimpleType(
        name="Mode", type="Enumeration", items=[Item(name="off", value="0"), Item(name="nan", value="1")]
    )
    with pytest.raises(ScenarioError) as err:
        check_scenario(sc, infos)
    text = str(err.value)
    assert "$.components.m.parameters.m: -1.0 is outside the declared range [0, inf] kg of 'm'" in text
    assert (
        "$.components.f.parameters.mode: 7 is not an item of the enumeration Mode; expected one of 0 (off), 1 (nan)"
        in text
    )


# -- row 6: validate initialises; NaN literals -----------------------------------------------


def test_nan_literal_is_refused_with_its_json_path(tmp_path):
    p = tmp_path / "nan.json"
    p.write_text('{"stop_time": 1.0, "step": 0.1, "components": {"a": {"fmu": "A.fmu", "parameters": {"k": NaN}}}}')
    with pytest.raises(ScenarioError) as err:
        load_scenario(p)
    assert "$.components.a.parameters.k: expected a finite number" in str(err.value)


def test_validate_initialises_and_reports_the_fmus_own_reason(capsys):
    code = _validate(REPO / "scenarios" / "quarter_car_bump.json", ["body.m_s=-561"], resolver=run_cmd.builtin_fmu)
    err = capsys.readouterr().err
    assert code == 2 and "$.components.body" in err
    assert "m_s" in err  # the FMU's own message names the parameter
    # --no-init: the wiring is fine, so the static checks pass unless the FMU declares a range
    code = _validate(
        REPO / "scenarios" / "quarter_car_bump.json", ["body.m_s=561"], no_init=True, resolver=run_cmd.builtin_fmu
    )
    assert code == 0 and "not initialised (--no-init)" in capsys.readouterr().out


def test_validate_reports_every_failing_fmu_with_its_reason(capsys):
    """A slope of 15 deg (the model's range is 10 deg) and a missing damper data file: two FMUs fail
    fmi2ExitInitializationMode, both are reported (one failure does not hide the other)."""
    code = _validate(
        REPO / "scenarios" / "offroad_slope_passive.json",
        ["tyre.slope=0.2618", "damper.data_file=/nonexistent/damper.json"],
        resolver=run_cmd.builtin_fmu,
    )
    err = capsys.readouterr().err
    assert code == 2 and "2 problem(s)" in err
    assert "$.components.tyre: fmi2ExitInitializationMode failed" in err and "10 deg" in err
    assert "$.components.damper: fmi2ExitInitializationMode failed" in err and "data_file" in err


# -- row 7 and load failures: the FMU's reason, the right instance ---------------------------


def test_fmu_log_names_the_instance_that_logged(toys, tmp_path, capsys):
    sc = {
        "stop_time": 0.2,
        "step": 0.01,
        "algorithm": {"name": "jacobi"},
        "components": {
            "bad": {"fmu": "ToyFaulty.fmu", "parameters": {"mode": 3, "fail_time": 0.1, "u": 1.0}},
            "good": {"fmu": "ToyFaulty.fmu", "parameters": {"mode": 0, "u": 1.0}},
        },
    }
    out = tmp_path / "out"
    assert _run(write(toys, "two_faulty", sc), out) == 1
    err = capsys.readouterr().err
    assert "component 'bad'" in err and "model blew up" in err
    log = (out / "fmu.log").read_text()
    assert "[bad]" in log and "model blew up" in log and "[good]" not in log


def test_unloadable_shared_library_is_one_line_in_console_and_metadata(toys, tmp_path, capsys):
    broken = tmp_path / "Broken.fmu"
    with zipfile.ZipFile(toys / "ToyMass.fmu") as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename.endswith(".so"):
                data = b"not a shared library"
            dst.writestr(item, data)
    sc = {"stop_time": 0.1, "step": 0.01, "components": {"m": {"fmu": str(broken), "parameters": {"F": 0.0}}}}
    path = write(toys, "broken", sc)
    out = tmp_path / "out"
    assert _run(path, out) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "component 'm'" in err[0] and "cannot load the FMU's shared library" in err[0]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["failure"]["phase"] == "load" and meta["failure"]["component"] == "m"
    assert _validate(path) == 2
    assert "$.components.m: loading failed: cannot load the FMU's shared library" in capsys.readouterr().err


# -- rows 8-10: output directory, Ctrl-C at start-up, lock ----------------------------------


def test_out_that_is_a_file_is_refused_before_anything_loads(toys, tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    sc = {"stop_time": 0.1, "step": 0.1, "components": {"ball": {"fmu": "ToyBall.fmu"}}}
    assert _run(write(toys, "out_file", sc), target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists and is not a directory" in err[0]


def test_scenario_error_leaves_no_empty_output_directory(toys, tmp_path, capsys):
    sc = {"stop_time": 0.5, "step": 0.3, "components": {"ball": {"fmu": "ToyBall.fmu"}}}
    out = tmp_path / "never"
    assert _run(write(toys, "off_grid", sc), out) == 2
    assert "not a whole number" in capsys.readouterr().err and not out.exists()


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_out_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputDirError, match="not writable"):
            claim_output_dir(ro)
    finally:
        ro.chmod(0o700)


def test_second_run_into_a_locked_out_refuses_and_files_are_renamed_into_place(toys, tmp_path, capsys):
    sc = {"stop_time": 0.5, "step": 0.1, "components": {"ball": {"fmu": "ToyBall.fmu"}}}
    path = write(toys, "lock", sc)
    out = tmp_path / "out"
    with claim_output_dir(out):
        assert _run(path, out) == 2
        assert "another run is writing there (pid" in capsys.readouterr().err
        with pytest.raises(OutputDirError):
            claim_output_dir(out)
    assert _run(path, out) == 0
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []  # no temp files, no lock
    assert {"results.csv", "results.parquet", "metadata.json", "fmu.log"} <= {p.name for p in out.iterdir()}


def test_ctrl_c_during_start_up_exits_130_without_traceback(monkeypatch, capsys):
    import mr_cosim.orchestrator.runner
    from mr_cosim import cli

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(mr_cosim.orchestrator.runner, "prepare", interrupted)
    assert cli.main(["validate", "nothing.json"]) == 130
    assert capsys.readouterr().err.strip() == "cosim: interrupted"


# -- row 11: divergence of explicit coupling (the OSP quarter truck) ------------------------


def _truck(algorithm: str, step: float) -> dict:
    """OSP quarter truck: 400/40 kg, suspension 15 kN/m + 1000 N s/m, tyre 150 kN/m, each a FMU."""
    return {
        "stop_time": 10.0,
        "step": step,
        "algorithm": {"name": algorithm},
        "components": {
            "chassis": {"fmu": "ToyMass2.fmu", "parameters": {"m": 400.0, "x0": 0.1, "F2": 0.0}, "feedthrough": False},
            "wheel": {"fmu": "ToyMass2.fmu", "parameters": {"m": 40.0}, "feedthrough": False},
            "susp": {"fmu": "ToySpring.fmu", "parameters": {"k": 15e3, "c": 1000.0}},
            "tyre": {"fmu": "ToySpring.fmu", "parameters": {"k": 150e3, "x1": 0.0, "v1": 0.0}},
        },
        "connections": [
            {"from": "wheel.x", "to": "susp.x1"},
            {"from": "wheel.v", "to": "susp.v1"},
            {"from": "chassis.x", "to": "susp.x2"},
            {"from": "chassis.v", "to": "susp.v2"},
            {"from": "susp.F2", "to": "chassis.F1"},
            {"from": "susp.F1", "to": "wheel.F1"},
            {"from": "wheel.x", "to": "tyre.x2"},
            {"from": "wheel.v", "to": "tyre.v2"},
            {"from": "tyre.F2", "to": "wheel.F2"},
        ],
    }


def test_jacobi_quarter_truck_at_10ms_is_flagged_diverging(toys, tmp_path, capsys):
    out = tmp_path / "out"
    assert _run(write(toys, "truck10", _truck("jacobi", 0.01)), out) == 3
    captured = capsys.readouterr()
    assert "DIVERGED" in captured.out and "DIVERGING: coupled signal" in captured.err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["exit_code"] == 3 and "wheel.x" in meta["divergence"]["signals"]
    assert meta["divergence"]["growth_factor"] > 8.0


@pytest.mark.parametrize("algorithm, step", [("jacobi", 0.001), ("gauss_seidel", 0.01)])
def test_stable_coupling_is_not_flagged(toys, tmp_path, algorithm, step):
    out = tmp_path / "out"
    assert _run(write(toys, f"truck_{algorithm}", _truck(algorithm, step)), out) == 0
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["divergence"] is None
    # the static deflection of a 400 kg body cannot exceed its initial 0.1 m offset: bounded
    assert pd.read_parquet(out / "results.parquet")["chassis.x"].abs().max() <= 0.1 + 1e-9


def test_divergence_rule_ignores_decay_ramps_and_late_bumps():
    from mr_cosim.orchestrator.divergence import diverging

    t = np.linspace(0.0, 10.0, 10001)
    assert diverging(np.exp(0.8 * t) * np.sin(40 * t))[0]
    assert not diverging(np.exp(-0.8 * t) * np.sin(40 * t))[0]
    assert not diverging(3.0 * t)[0]  # a ramp: constant peak-to-peak per window
    assert not diverging(np.where(t > 9.0, np.sin(40 * t) * np.exp(-(t - 9.0)), 0.0))[0]
    assert not diverging(t * np.sin(40 * t))[0]  # linear growth is bounded over any finite run


# -- row 12: --set algorithm.name on every shipped scenario ---------------------------------


@pytest.mark.parametrize("name", ["jacobi", "gauss_seidel", "iterative"])
def test_set_algorithm_name_works_on_every_shipped_scenario(name):
    files = sorted(p for p in (REPO / "scenarios").rglob("*.json") if p.name != "scenario.schema.json")
    assert files
    for f in files:
        sc, raw = load_scenario(f, [f"algorithm.name={name}"])
        assert sc.algorithm.name == name, f


# -- row 14: lazy imports --------------------------------------------------------------------


def test_cli_help_and_validate_import_no_heavy_modules():
    code = (
        "import sys\nfrom mr_cosim import cli\n"
        "try:\n    cli.main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('pandas', 'matplotlib', 'scipy', 'scipy.stats') if m in sys.modules))"
    )
    for argv in (["--help"], ["validate", "--help"]):
        out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=120, cwd=REPO)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip().splitlines()[-1] == "[]", (argv, out.stdout[-300:])


# -- row 15: export ---------------------------------------------------------------------------


def test_exported_ssd_is_world_readable_and_notes_say_what_libcosim_changes(toys, tmp_path, capsys):
    from mr_cosim.commands import export as export_cmd

    sc = _truck("gauss_seidel", 0.001)
    sc["stop_time"] = 0.1
    out = tmp_path / "t.ssp"
    args = argparse.Namespace(scenario=write(toys, "truck_export", sc), overrides=[], ssp=out)
    assert export_cmd.main(args, resolver=NO_BUILTIN) == 0
    err = capsys.readouterr().err
    assert "Jacobi-like" in err and "refresh_outputs" in err
    with zipfile.ZipFile(out) as z:
        mode = (z.getinfo("SystemStructure.ssd").external_attr >> 16) & 0o777
    assert mode == 0o644
