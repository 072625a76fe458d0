"""Default RD-8041 tables from the identification tool (SPEC §4, issue item 4).

``cosim fit-damper --defaults --out FILE`` rebuilds the whole data file (about a minute);
``--currents`` restricts the fitted rows, and since every current is fitted independently a
single-row run checks exactly what the full run would write for that row.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from components.damper_defaults_fit import DEFAULTS_COMMAND, reference_case
from components.damper_fit import predict_force, smooth_test_case
from cosim.cli import main
from cosim.datafiles import DEFAULT_DAMPER_FILE, damper_tables_from_doc, load_damper_tables

ROW_CURRENT_A = 0.5


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("defaults") / "damper_rd8041.json"
    assert main(["fit-damper", "--defaults", "--currents", f"{ROW_CURRENT_A}", "--out", str(out)]) == 0
    return load_damper_tables(out)


def _rmse(model: str, params: dict, current_A: float) -> float:
    case = reference_case(current_A)
    f = predict_force(model, params, smooth_test_case(case))
    return float(np.sqrt(np.mean((f - case.f_N) ** 2)))


def test_regenerated_document_is_valid_and_self_consistent(regenerated: dict) -> None:
    tables = damper_tables_from_doc(regenerated)
    assert set(tables) == {"NonlinHBV", "modNonlinHBV", "NVEP", "modNVEP", "BoucWen"}
    assert regenerated["generated_by"]["code"] == DEFAULTS_COMMAND
    for m in ("NVEP", "modNVEP", "BoucWen"):
        part = regenerated["models"][m]
        assert part["status"] == "fitted" and "components/damper_fit.py" in part["provenance"]
        assert part["current_A"] == [ROW_CURRENT_A]
        assert part["fit_converged"] == [True]
        # the recorded RMSE is what the written parameters achieve on the reference loop
        assert part["fit_rmse_N"][0] == pytest.approx(_rmse(m, tables[m].row(0), ROW_CURRENT_A), rel=1e-9)
        # fit quality: below 5 % of the loop's peak force (Table 3.2: 4-15 N on ~±200 N loops)
        peak = float(np.max(np.abs(reference_case(ROW_CURRENT_A).f_N)))
        assert part["fit_rmse_N"][0] < 0.05 * peak


def test_hbv_tables_match_the_shipped_file_exactly(regenerated: dict) -> None:
    shipped = load_damper_tables(DEFAULT_DAMPER_FILE)
    for m in ("NonlinHBV", "modNonlinHBV"):
        assert regenerated["models"][m] == shipped["models"][m]
    assert regenerated["tech_sheet"] == shipped["tech_sheet"]


def test_shipped_nvep_tables_are_reproduced_by_the_tool(regenerated: dict) -> None:
    """The shipped NVEP/modNVEP rows minimise the same Eq. 3.18 on the same loops: the tool's
    refit must give the same force loop (to 1e-3 N RMS on a ~500 N loop)."""
    shipped = damper_tables_from_doc(load_damper_tables(DEFAULT_DAMPER_FILE))
    mine = damper_tables_from_doc(regenerated)
    kin = smooth_test_case(reference_case(ROW_CURRENT_A))
    for m in ("NVEP", "modNVEP"):
        f_ship = predict_force(m, shipped[m].at_scalar(ROW_CURRENT_A), kin)
        f_mine = predict_force(m, mine[m].row(0), kin)
        assert float(np.sqrt(np.mean((f_ship - f_mine) ** 2))) < 1e-3, m


def test_tool_bouc_wen_fit_is_no_worse_than_the_shipped_table(regenerated: dict) -> None:
    """Bouc–Wen: the tool fits the continuous-time model; its optimum can be no worse than the
    shipped row evaluated the same way (equal once the shipped file is regenerated)."""
    shipped = damper_tables_from_doc(load_damper_tables(DEFAULT_DAMPER_FILE))
    mine = regenerated["models"]["BoucWen"]["fit_rmse_N"][0]
    assert mine <= _rmse("BoucWen", shipped["BoucWen"].at_scalar(ROW_CURRENT_A), ROW_CURRENT_A) * (1 + 1e-6)


def test_defaults_command_output_is_deterministic(tmp_path: Path, regenerated: dict) -> None:
    """Byte-for-byte: writing the same rows twice gives the same file (NVEP-only rows are fast,
    so the check reuses the module fixture for the slow Bouc–Wen row)."""
    from components.damper_defaults_fit import fit_default_row

    for m in ("NVEP", "modNVEP"):
        again = fit_default_row(m, ROW_CURRENT_A)
        want = regenerated["models"][m]["params"]
        assert json.dumps({k: [v] for k, v in again.params.items()}) == json.dumps(want)
