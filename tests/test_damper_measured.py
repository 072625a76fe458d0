"""The synthetic measured RD-8041 carries asymmetry and an accumulator offset, and the shipped
tables fitted to it are what the documented command produces (compared by produced force)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from mr_cosim.components.damper import measured as meas
from mr_cosim.components.identification.damper_fit import predict_force, smooth_test_case
from mr_cosim.components.identification.measured_fit import (
    MEASURED_COMMAND,
    best_model,
    fit_measured_row,
    measured_cases,
)
from mr_cosim.datafiles import DAMPER_DATA_DIR, damper_tables_from_doc, load_damper_tables

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = DAMPER_DATA_DIR / "damper_rd8041_measured.json"


@pytest.fixture(scope="module")
def shipped() -> dict:
    return load_damper_tables(SHIPPED)


def test_truth_is_asymmetric_about_the_origin_and_offset_by_the_accumulator() -> None:
    for i in (0.0, 1.1):
        p = meas.truth_parameters(i)
        v = np.array([0.5, -0.5])
        f = meas.truth_force(np.zeros(2), v, np.zeros(2), p)
        # compression (v > 0) is stiffer than rebound by the sheet's high-speed rows: at +-0.5 m/s
        # (yield saturated, tanh = +-1 to 1e-15) F(+v) + F(-v) = (C_comp - C_reb) v
        # - (C_comp + C_reb) v_i + 2 c_acc
        asym = f[0] + f[1]
        expect = (p["C_po_comp"] - p["C_po_reb"]) * 0.5 - (p["C_po_comp"] + p["C_po_reb"]) * p["v_i"] + 2 * p["c_acc"]
        assert asym == pytest.approx(expect, rel=1e-6)
        assert abs(asym) > 50.0  # N: far above the 2 N force noise
        # at rest in the middle of the stroke only the accumulator force remains (plus the
        # pre-yield force of the velocity shift v_i)
        f0 = meas.truth_force(np.zeros(1), np.array([p["v_i"]]), np.zeros(1), p)[0]
        assert f0 == pytest.approx(p["c_acc"], abs=1e-9)
        fx = meas.truth_force(np.array([0.01]), np.array([p["v_i"]]), np.zeros(1), p)[0]
        assert fx - f0 == pytest.approx(p["k_acc"] * 0.01, rel=1e-9)


def test_tests_are_deterministic_and_noisy_as_documented() -> None:
    a, b = meas.measured_test(0.5, 6.0), meas.measured_test(0.5, 6.0)
    np.testing.assert_array_equal(a["f_N"], b["f_N"])
    clean = meas.measured_test(0.5, 6.0, noise=False)
    resid = a["f_N"] - clean["f_N"]
    assert np.std(resid) == pytest.approx(meas.NOISE_F_N, rel=0.2)  # 500 samples: ~3 % sampling error
    assert a["t_s"].size == 3 * round(1000 / 6)  # three cycles of 167 samples


def test_shipped_file_says_how_it_was_made_and_names_the_best_model_as_plant(shipped: dict) -> None:
    assert shipped["generated_by"]["code"] == MEASURED_COMMAND
    assert shipped["measured_data"]["seed"] == meas.SEED
    assert shipped["plant_model"] == best_model(shipped)
    spec = importlib.util.spec_from_file_location("make_studies", ROOT / "scenarios" / "studies" / "make_studies.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.MEASURED_PLANT_MODEL == shipped["plant_model"]
    assert mod.MEASURED_DAMPER_FILE == SHIPPED.name


def test_a_shipped_row_is_reproduced_by_its_fit(shipped: dict) -> None:
    """modNVEP at 0.5 A refitted: same produced force on every test (not parameter values)."""
    table = damper_tables_from_doc(shipped)["modNVEP"]
    fit = fit_measured_row("modNVEP", 0.5)
    for c in measured_cases(0.5):
        kin = smooth_test_case(c)
        f_ship = predict_force("modNVEP", table.at_scalar(0.5), kin)
        f_new = predict_force("modNVEP", fit.params, kin)
        # the solver's own tolerances move the optimum by far less than 0.1 % of the peak force
        assert np.max(np.abs(f_new - f_ship)) < 1e-3 * np.max(np.abs(c.f_N)), c.label
