"""The shipped RD-8041 data file is what the documented command produces.

``cosim fit-damper --defaults --out mr_cosim/data/damper_rd8041.json`` rebuilds the whole file
(about 75 s on the 2-core test machine, too slow for the suite); ``--currents`` restricts the
fitted rows, and since every current is fitted independently (fixed Table 3.1 starts, no warm
start, no random numbers) a partial run computes exactly what the full run computed for those
rows. The pipeline is deterministic on one machine, but another BLAS/LAPACK kernel, SIMD width
or scipy version may stop the solver at another point within its tolerances (``least_squares``
ftol = xtol = 1e-10), and parameters the loops do not identify (Bouc–Wen ``k1`` at its bound 0,
worth < 1e-10 N over a 10 mm stroke) then take any value. So the rows are compared by what they
produce, not by their values:

* force curves on every reference loop (1, 6 and 15 Hz): the RMS difference between the
  regenerated and the shipped row's predicted force stays below 1e-4 of the loop's peak force.
  Two optima within ftol differ in cost by <= 1e-10 relative, i.e. in force by about
  sqrt(1e-10) * RMSE ~ 1e-5 * 7 % of the peak; a stale file (a change of data, protocol or
  model) moves the curves by percent;
* the fit's RMSE to rtol 1e-6: it is stationary at the optimum (first-order parameter changes
  change it at second order), so solver noise moves it by ~1e-10 relative; one loop's RMSE in a
  joint fit is not stationary, and is compared to the force tolerance above (it moves by at most
  the RMS force difference).

The derived (tech-sheet, linear least squares) tables are compared to rtol 1e-12: LAPACK
``gelsd`` on those 6-unknown systems differs by up to 5e-14 relative between kernels.

Rows checked: 0.5 A (an interpolated row of the linear current rule, not a tech-sheet current)
and 1.1 A (the tech-sheet current where the joint 1/6/15 Hz fit matters most).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mr_cosim.cli import main
from mr_cosim.components.damper.defaults import FIT_FREQUENCIES_HZ, FIT_LOOPS_HZ, TABLE_CURRENTS_A
from mr_cosim.components.identification.damper_fit import predict_force, smooth_test_case
from mr_cosim.components.identification.defaults_fit import (
    DEFAULTS_COMMAND,
    FITTED_MODELS,
    fit_default_row,
    reference_cases,
)
from mr_cosim.datafiles import DEFAULT_DAMPER_FILE, damper_tables_from_doc, load_damper_tables

#: The regenerating fixture fits 6 rows (~30 s CPU); its tests share one xdist worker.
pytestmark = [pytest.mark.timeout(600), pytest.mark.xdist_group("damper_defaults")]

ROWS_A = (0.5, 1.1)
#: RMS force difference allowed between regenerated and shipped rows, per peak force (see above).
FORCE_RTOL = 1e-4
#: Derived-table parameters: LAPACK rounding of a well-conditioned 6-unknown least squares.
DERIVED_RTOL = 1e-12
#: Row-indexed fields of a fitted model part (one entry per table current).
ROW_FIELDS = ("fit_rmse_N", "fit_converged", "fit_params_at_bound")


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("defaults") / "damper_rd8041.json"
    assert main(["fit-damper", "--defaults", "--currents", ",".join(f"{i:g}" for i in ROWS_A), "--out", str(out)]) == 0
    return load_damper_tables(out)


@pytest.fixture(scope="module")
def shipped() -> dict:
    return load_damper_tables(DEFAULT_DAMPER_FILE)


def _rows(doc_part: dict, idx: list[int]) -> dict:
    """The row-indexed content of a fitted part restricted to rows ``idx``."""
    return {
        "current_A": [doc_part["current_A"][k] for k in idx],
        "params": {n: [v[k] for k in idx] for n, v in doc_part["params"].items()},
        "fit_rmse_N_by_frequency_Hz": {
            f: [v[k] for k in idx] for f, v in doc_part["fit_rmse_N_by_frequency_Hz"].items()
        },
        **{f: [doc_part[f][k] for k in idx] for f in ROW_FIELDS},
    }


def test_shipped_rows_are_reproduced(regenerated: dict, shipped: dict) -> None:
    idx = [TABLE_CURRENTS_A.index(i) for i in ROWS_A]
    for m in FITTED_MODELS:
        mine, ship = _rows(regenerated["models"][m], [0, 1]), _rows(shipped["models"][m], idx)
        assert mine["current_A"] == ship["current_A"], m
        assert set(mine["params"]) == set(ship["params"]), m
        for k, current in enumerate(ROWS_A):
            p_mine = {n: v[k] for n, v in mine["params"].items()}
            p_ship = {n: v[k] for n, v in ship["params"].items()}
            for case in reference_cases(current):
                kin = smooth_test_case(case)
                diff = predict_force(m, p_mine, kin) - predict_force(m, p_ship, kin)
                peak = float(np.max(np.abs(case.f_N)))
                rms = float(np.sqrt(np.mean(diff**2)))
                assert rms <= FORCE_RTOL * peak, (m, current, case.frequency_Hz, rms, peak)
        # one loop's RMSE is not stationary (a joint fit trades error between loops), but it moves
        # by no more than the RMS of the force difference (triangle inequality), bounded above
        for k, current in enumerate(ROWS_A):
            peaks = {float(c.frequency_Hz): float(np.max(np.abs(c.f_N))) for c in reference_cases(current)}
            for f, v in mine["fit_rmse_N_by_frequency_Hz"].items():
                got, want = v[k], ship["fit_rmse_N_by_frequency_Hz"][f][k]
                assert abs(got - want) <= FORCE_RTOL * peaks[float(f)], (m, current, f, got, want)
        np.testing.assert_allclose(mine["fit_rmse_N"], ship["fit_rmse_N"], rtol=1e-6)
        assert mine["fit_converged"] == ship["fit_converged"], m
        assert mine["fit_params_at_bound"] == ship["fit_params_at_bound"], m
        mine, ship = regenerated["models"][m], shipped["models"][m]
        # numbers of the fit itself are compared by what they produce: the current-affine Bouc-Wen
        # coefficients through the rows' force curves above; its integration-error estimates (the
        # difference of two force curves of the fitted law) to twice the force tolerance
        fitted = ("current_affine_coefficients", "fit_integration_error_N")
        if "current_affine_coefficients" in mine:
            assert set(mine["current_affine_coefficients"]) == set(ship["current_affine_coefficients"]), m
        if "fit_integration_error_N" in mine:
            peak = max(float(np.max(np.abs(c.f_N))) for i in ROWS_A for c in reference_cases(i))
            np.testing.assert_allclose(
                mine["fit_integration_error_N"], ship["fit_integration_error_N"], rtol=0, atol=2 * FORCE_RTOL * peak
            )
        # everything else that is not per row (status, provenance, units, frequency...) is identical
        fixed = {
            k: v
            for k, v in mine.items()
            if k not in ("current_A", "params", "fit_rmse_N_by_frequency_Hz", *fitted) + ROW_FIELDS
        }
        assert fixed == {k: ship[k] for k in fixed}, m
        assert set(mine) == set(ship), m


def test_shipped_derived_parts_and_metadata_are_reproduced(regenerated: dict, shipped: dict) -> None:
    for m in ("NonlinHBV", "modNonlinHBV"):
        mine, ship = regenerated["models"][m], shipped["models"][m]
        assert set(mine) == set(ship) and set(mine["params"]) == set(ship["params"]), m
        for name, values in mine["params"].items():
            np.testing.assert_allclose(values, ship["params"][name], rtol=DERIVED_RTOL, atol=0, err_msg=f"{m}.{name}")
        for key in ("tech_sheet_max_abs_residual_N", "tech_sheet_max_abs_slope_residual_Nspm"):
            # residuals of the same least squares: rounding of the parameters times the largest
            # tech-sheet force (~2 kN), i.e. ~1e-12 * 2e3 N
            for at, value in mine[key].items():
                assert value == pytest.approx(ship[key][at], rel=1e-9, abs=1e-8), (m, key, at)
        rest = {
            k
            for k in mine
            if k not in ("params", "tech_sheet_max_abs_residual_N", "tech_sheet_max_abs_slope_residual_Nspm")
        }
        assert {k: mine[k] for k in rest} == {k: ship[k] for k in rest}, m
    assert {k: v for k, v in regenerated.items() if k != "models"} == {
        k: v for k, v in shipped.items() if k != "models"
    }
    assert shipped["generated_by"]["code"] == DEFAULTS_COMMAND
    assert shipped["models"]["NVEP"]["current_A"] == list(TABLE_CURRENTS_A)


def test_shipped_fitted_parts_say_how_they_were_made(shipped: dict) -> None:
    for m in FITTED_MODELS:
        part = shipped["models"][m]
        assert part["status"] == "fitted"
        assert (
            DEFAULTS_COMMAND in part["provenance"] and "components/identification/damper_fit.py" in part["provenance"]
        )
        assert part["fitted_to_frequencies_Hz"] == list(FIT_LOOPS_HZ[m])
        assert set(part["fit_rmse_N_by_frequency_Hz"]) == {f"{f:g}" for f in FIT_FREQUENCIES_HZ}
        assert part["fit_rmse_N"] == part["fit_rmse_N_by_frequency_Hz"]["1"]
        assert all(part["fit_converged"]), m
    assert shipped["models"]["NVEP"]["fitted_to_frequencies_Hz"] == [1.0, 6.0, 15.0]
    assert shipped["models"]["BoucWen"]["fitted_to_frequencies_Hz"] == [1.0, 6.0, 15.0]


def test_row_fit_is_deterministic_in_process(regenerated: dict) -> None:
    """A second fit of the same row in this process writes the same JSON text (NVEP rows are
    fast; the Bouc–Wen row is covered by the fixture's comparison with the shipped file)."""
    for m in ("NVEP", "modNVEP"):
        again = fit_default_row(m, ROWS_A[0])
        want = {n: v[0] for n, v in regenerated["models"][m]["params"].items()}
        assert json.dumps(again.params) == json.dumps(want)


def test_regenerated_tables_load_and_interpolate(regenerated: dict) -> None:
    tables = damper_tables_from_doc(regenerated)
    for m in FITTED_MODELS:
        np.testing.assert_array_equal(tables[m].current_A, ROWS_A)
        p = tables[m].at(0.8)
        assert all(np.isfinite(v) for v in p.values()), m
