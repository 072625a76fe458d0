"""``cosim fit-damper``: outputs on good data; named errors and nothing written on bad data."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mr_cosim.cli import main
from mr_cosim.datafiles import damper_tables_from_doc, load_damper_tables


def _matrix(currents=(0.0, 0.5, 1.0), seed: int = 0) -> pd.DataFrame:
    """Three 1 Hz cycles of a modNonlinHBV-like damper (default reference loops) with noise."""
    from mr_cosim.components.damper.defaults import reference_loop

    rng = np.random.default_rng(seed)
    parts = []
    for i in currents:
        loop = reference_loop(i)
        n = loop["t_s"].size
        parts.append(
            pd.DataFrame(
                {
                    "time_s": loop["t_s"][::2],
                    "displacement_m": loop["x_m"][::2],
                    "force_N": loop["F_N"][::2] + rng.normal(0.0, 2.0, (n + 1) // 2),
                    "current_A": i,
                    "frequency_Hz": 1.0,
                }
            )
        )
    return pd.concat(parts, ignore_index=True)


@pytest.fixture(scope="module")
def good_csv(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("fitcsv") / "rig.csv"
    _matrix().to_csv(path, index=False)
    return path


def test_fit_damper_writes_tables_data_file_and_plots(good_csv: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "fit"
    rc = main(
        [
            "fit-damper",
            str(good_csv),
            "--model",
            "NonlinHBV",
            "--model",
            "modNVEP",
            "--robust",
            "bisquare",
            "--leave-one-out",
            "0.5",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "damper_tables_1Hz.json",
        "parameters.csv",
        "parameters.md",
        "plots",
        "report.json",
        "rmse.csv",
        "rmse.md",
    ]
    assert sorted(p.name for p in (out / "plots").iterdir()) == ["0.5A_1Hz.png", "0A_1Hz.png", "1A_1Hz.png"]
    # RMSE table in the layout of Table 3.2: models as rows, currents as columns
    rmse = pd.read_csv(out / "rmse.csv")
    assert list(rmse["model"]) == ["NonlinHBV", "modNVEP"]
    assert [c for c in rmse.columns if c.startswith("rmse_N_at_")] == ["rmse_N_at_0A", "rmse_N_at_0.5A", "rmse_N_at_1A"]
    assert "| Model Type | 0 A | 0.5 A | 1 A |" in (out / "rmse.md").read_text()
    # the data file loads through the project's loader into valid current tables
    doc = load_damper_tables(out / "damper_tables_1Hz.json")
    tables = damper_tables_from_doc(doc)
    assert set(tables) == {"NonlinHBV", "modNVEP"}
    np.testing.assert_allclose(tables["modNVEP"].current_A, [0.0, 0.5, 1.0])
    assert doc["models"]["modNVEP"]["status"] == "fitted"
    assert "bisquare" in doc["models"]["modNVEP"]["provenance"]
    params = pd.read_csv(out / "parameters.csv")
    row = params[(params.model == "modNVEP") & (params.parameter == "C_vi") & (params.current_A == 0.5)]
    assert len(row) == 1 and float(row.ci95_low.iloc[0]) <= float(row.value.iloc[0]) <= float(row.ci95_high.iloc[0])
    report = json.loads((out / "report.json").read_text())
    assert report["leave_one_out"]["NonlinHBV"]["current_A"] == 0.5
    # reference loops come from linear-in-current tables: interpolation nearly matches the best fit
    loo = report["leave_one_out"]["NonlinHBV"]
    assert loo["rmse_interpolated_N"] < 1.5 * loo["rmse_best_fit_N"]
    # the 2 N noise is what the modNVEP fit leaves at 0 A (thesis Table 3.2 magnitude: a few N)
    assert 1.5 < report["fits"]["modNVEP"][0]["rmse_N"] < 4.0


def _bad(tmp_path: Path, mutate) -> Path:
    frame = _matrix(currents=(0.0,))
    frame = mutate(frame)
    path = tmp_path / "bad.csv"
    if isinstance(frame, str):
        path.write_text(frame)
    else:
        frame.to_csv(path, index=False)
    return path


def _set(frame: pd.DataFrame, row: int, col: str, value) -> pd.DataFrame:
    frame = frame.astype({col: object})
    frame.loc[row, col] = value
    return frame


BAD_CASES = {
    "missing column": (lambda f: f.drop(columns=["force_N"]), r"missing column\(s\) \['force_N'\]"),
    "non-monotone time": (lambda f: _set(f, 10, "time_s", f.time_s[9]), r"time_s must be strictly increasing.*line 12"),
    "NaN row": (lambda f: _set(f, 7, "force_N", "NaN"), r"column force_N, line 9: 'NaN' is not a finite number"),
    "empty cell": (lambda f: _set(f, 3, "displacement_m", ""), r"column displacement_m, line 5: empty"),
    "text cell": (lambda f: _set(f, 4, "current_A", "high"), r"column current_A, line 6: 'high'"),
    "too few samples": (lambda f: f.iloc[:30], r"too few samples \(30\); need at least 50"),
    "negative current": (lambda f: f.assign(current_A=-0.2), r"current must be >= 0 A"),
    "zero frequency": (lambda f: f.assign(frequency_Hz=0.0), r"frequency must be > 0 Hz"),
    "no motion": (lambda f: f.assign(displacement_m=0.001), r"displacement_m is constant"),
    "header only": (lambda f: "time_s,displacement_m,force_N,current_A\n", r"no data rows"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_malformed_csv_exits_nonzero_names_the_problem_and_writes_nothing(case: str, tmp_path: Path, capsys) -> None:
    mutate, pattern = BAD_CASES[case]
    path = _bad(tmp_path, mutate)
    before = sorted(p.name for p in tmp_path.iterdir())
    out = tmp_path / "out"
    rc = main(["fit-damper", str(path), "--model", "NonlinHBV", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert re.search(pattern, err), err
    assert "nothing written" in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no temporary folder left


def test_missing_file_and_bad_options(tmp_path: Path, good_csv: Path, capsys) -> None:
    assert main(["fit-damper", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "file not found" in capsys.readouterr().err
    assert main(["fit-damper", str(good_csv), "--leave-one-out", "1.0", "--out", str(tmp_path / "o")]) == 2
    assert "must lie strictly between" in capsys.readouterr().err
    assert main(["fit-damper", "--defaults"]) == 2
    assert "--defaults needs --out FILE" in capsys.readouterr().err
    assert main(["fit-damper", "--defaults", "--out", str(tmp_path / "d.json"), "--currents", "0.05"]) == 2
    assert "--currents" in capsys.readouterr().err
    assert not (tmp_path / "o").exists() and not (tmp_path / "d.json").exists()
    # an existing folder that is not an earlier fit-damper output is never replaced
    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "thesis.txt").write_text("precious")
    assert main(["fit-damper", str(good_csv), "--model", "NonlinHBV", "--out", str(keep)]) == 2
    assert "is not an earlier cosim fit-damper output" in capsys.readouterr().err
    assert (keep / "thesis.txt").read_text() == "precious"
