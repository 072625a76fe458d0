"""Fitting the linear damper F = C_d v (damper_fit and ``cosim fit-damper --model Linear/all``)."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pandas as pd
import pytest

from mr_cosim.cli import main
from mr_cosim.commands.fit_damper import _models
from mr_cosim.components.damper.table import MODEL_NAMES
from mr_cosim.components.identification.damper_fit import (
    DamperTestCase,
    fit_damper_model,
    linear_start,
    smooth_test_case,
)
from mr_cosim.datafiles import damper_tables_from_doc, load_damper_tables


def _linear_case(c_d: float, current: float, noise_N: float, seed: int = 0) -> DamperTestCase:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 2.0, 1e-3)
    w = 2 * math.pi * 1.5
    x = 0.01 * np.sin(w * t) + 0.002
    f = c_d * 0.01 * w * np.cos(w * t) + rng.normal(0.0, noise_N, t.size)
    return DamperTestCase(t, x, f, current, 1.5, label=f"{current}A")


def test_recovers_the_coefficient_of_a_linear_damper() -> None:
    """Noise-free data: C_d to 1e-6 (the Fourier smoothing of an exact sinusoid is exact)."""
    fit = fit_damper_model("Linear", _linear_case(3035.0, 0.0, 0.0))
    assert fit.params["C_d"] == pytest.approx(3035.0, rel=1e-6)
    assert fit.rmse_N < 1e-6 * 3035.0 * 0.1


def test_noisy_fit_is_the_least_squares_slope_with_a_covering_interval() -> None:
    case = _linear_case(2500.0, 0.4, 5.0, seed=3)
    kin = smooth_test_case(case)
    fit = fit_damper_model("Linear", case, kinematics=kin)
    closed = linear_start(kin.v_mps, case.f_N)["C_d"]
    assert fit.params["C_d"] == pytest.approx(closed, rel=1e-8)  # Eq. 3.18 is linear in C_d
    assert fit.ci_low["C_d"] <= 2500.0 <= fit.ci_high["C_d"]
    assert 4.0 < fit.rmse_N < 6.0  # what is left is the 5 N noise


def test_linear_fit_of_an_mr_loop_is_its_equivalent_viscous_slope() -> None:
    """On a hysteretic modNonlinHBV loop the linear fit is the closed-form slope Σ F v / Σ v²,
    and its RMSE exceeds the modNonlinHBV fit's (a line cannot follow the yield force)."""
    from mr_cosim.components.identification.defaults_fit import reference_case

    case = reference_case(0.5)
    kin = smooth_test_case(case)
    lin = fit_damper_model("Linear", case, kinematics=kin)
    assert lin.params["C_d"] == pytest.approx(linear_start(kin.v_mps, case.f_N)["C_d"], rel=1e-8)
    hbv = fit_damper_model("modNonlinHBV", case, kinematics=kin)
    assert lin.rmse_N > 3.0 * hbv.rmse_N


def test_linear_start_rejects_a_motionless_test() -> None:
    with pytest.raises(ValueError, match="no velocity"):
        linear_start(np.zeros(10), np.ones(10))


def test_model_all_includes_linear() -> None:
    assert _models(argparse.Namespace(model=["all"])) == list(MODEL_NAMES)
    assert "Linear" in MODEL_NAMES


def test_cli_fits_linear_into_a_loadable_table(tmp_path) -> None:
    rows = []
    for i, c_d in ((0.0, 1000.0), (1.0, 3000.0)):
        case = _linear_case(c_d, i, 1.0, seed=int(i))
        rows.append(
            pd.DataFrame(
                {
                    "time_s": case.t_s,
                    "displacement_m": case.x_m,
                    "force_N": case.f_N,
                    "current_A": i,
                    "frequency_Hz": 1.5,
                }
            )
        )
    csv = tmp_path / "lin.csv"
    pd.concat(rows).to_csv(csv, index=False)
    out = tmp_path / "fit"
    assert main(["fit-damper", str(csv), "--model", "Linear", "--no-plot", "--out", str(out)]) == 0
    tables = damper_tables_from_doc(load_damper_tables(out / "damper_tables_1.5Hz.json"))
    t = tables["Linear"]
    np.testing.assert_allclose(t.params["C_d"], [1000.0, 3000.0], rtol=2e-3)
    assert t.at_scalar(0.5)["C_d"] == pytest.approx(0.5 * (t.params["C_d"][0] + t.params["C_d"][1]))
    assert "Linear" in (out / "rmse.md").read_text()
