"""Joint identification: one parameter set fitted to several test cases (frequencies) of one current.

``fit_damper_model(model, [case_1, case_2, ...])`` stacks the cases' residuals, i.e. minimises
Eq. 3.18 summed over all their samples. Checked here: (a) stacking is exact (two copies of a
case give the single-case optimum, since the objective is only doubled); (b) per-case RMSEs
recombine to the overall RMSE; (c) synthetic round trip over 1/6/15 Hz; (d) on the tech-sheet
reference the joint fit identifies the post-yield slope that a 1 Hz fit leaves open (the reason
the default NVEP/modNVEP tables are fitted jointly); (e) bad input is named.
"""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.damper.table import param_names
from mr_cosim.components.identification.damper_fit import (
    DamperTestCase,
    fit_damper_model,
    predict_force,
    smooth_test_case,
)
from mr_cosim.components.identification.defaults_fit import reference_cases
from mr_cosim.components.identification.fit_batch import fit_test_matrix

TRUE_NVEP = dict(K_ve=2000.0, C_ve=9000.0, v_y=0.008, eps_y=0.002, F_c=110.0, eps_c=0.003, C_vi=900.0)


def _synthetic(freq_Hz: float, current_A: float, rng: np.random.Generator, noise_N: float) -> DamperTestCase:
    t = np.arange(0.0, 1.0 / freq_Hz, 1e-3)
    x = 0.01 * np.sin(2 * np.pi * freq_Hz * t)
    f0 = predict_force("NVEP", TRUE_NVEP, smooth_test_case(DamperTestCase(t, x, 0 * t, current_A, freq_Hz)))
    return DamperTestCase(t, x, f0 + rng.normal(0.0, noise_N, t.size), current_A, freq_Hz, label=f"{freq_Hz:g} Hz")


def test_two_copies_of_a_case_give_the_single_case_optimum() -> None:
    """Objective 2·J(p) has the minimiser of J(p): stacking must not change the parameters
    (to the solver's 1e-10 relative step tolerance, amplified by conditioning -> 1e-6)."""
    case = _synthetic(1.0, 0.0, np.random.default_rng(3), 2.0)
    single = fit_damper_model("NVEP", case)
    double = fit_damper_model("NVEP", [case, case])
    for n in param_names("NVEP"):
        assert double.params[n] == pytest.approx(single.params[n], rel=1e-6, abs=1e-9), n
    assert double.rmse_N == pytest.approx(single.rmse_N, rel=1e-9)
    assert double.n_samples == 2 * single.n_samples
    assert single.case_rmse_N == (single.rmse_N,) or single.case_rmse_N[0] == pytest.approx(single.rmse_N, rel=1e-12)


def test_joint_round_trip_over_three_frequencies() -> None:
    """2 N noise on loops of ~±150 N (1 Hz) to ~±1 kN (15 Hz): the joint fit recovers the
    dominant parameters within 2 % and every case's RMSE equals the noise within 15 %
    (sampling error of an RMS over >= 67 samples); per-case RMSEs recombine to the total."""
    rng = np.random.default_rng(11)
    cases = [_synthetic(f, 0.3, rng, 2.0) for f in (1.0, 6.0, 15.0)]
    fit = fit_damper_model("NVEP", cases)
    assert fit.converged and fit.current_A == 0.3
    assert fit.case_frequencies_Hz == (1.0, 6.0, 15.0) and fit.frequency_Hz == 1.0
    for n in ("F_c", "C_vi"):
        assert fit.params[n] == pytest.approx(TRUE_NVEP[n], rel=0.02), n
    for r in fit.case_rmse_N:
        assert r == pytest.approx(2.0, rel=0.15)
    sizes = np.array([c.f_N.size for c in cases])
    total = np.sqrt(np.sum(sizes * np.array(fit.case_rmse_N) ** 2) / sizes.sum())
    assert total == pytest.approx(fit.rmse_N, rel=1e-9)
    assert fit.label == "1 Hz + 6 Hz + 15 Hz"


def test_joint_fit_identifies_the_post_yield_slope_a_1hz_fit_leaves_open() -> None:
    """Tech-sheet reference at 1.1 A: the 1 Hz loop (|v| <= 63 mm/s) hardly constrains NVEP's
    post-yield slope; fitted jointly to 1/6/15 Hz, C_vi comes within 10 % of the sheet's
    C_po = 4075 N s/m (the reference's own post-yield slope; NVEP's smooth yield shifts it a
    little) and the 15 Hz RMSE falls to well under half of the 1 Hz fit's extrapolation error."""
    cases = list(reference_cases(1.1))
    one = fit_damper_model("NVEP", cases[0])
    joint = fit_damper_model("NVEP", cases)
    kin15 = smooth_test_case(cases[2])
    err_one = float(np.sqrt(np.mean((predict_force("NVEP", one.params, kin15) - cases[2].f_N) ** 2)))
    assert joint.case_rmse_N[2] < 0.5 * err_one
    assert joint.params["C_vi"] == pytest.approx(4075.0, rel=0.10)
    assert abs(one.params["C_vi"] - 4075.0) > 0.3 * 4075.0


def test_fit_test_matrix_groups_cases_by_current_when_joint() -> None:
    rng = np.random.default_rng(5)
    cases = [_synthetic(f, i, rng, 1.0) for i in (0.0, 0.6) for f in (1.0, 6.0)]
    fits = fit_test_matrix(cases, "NVEP", joint_frequencies=True)
    assert [f.current_A for f in fits] == [0.0, 0.6]
    assert all(f.case_frequencies_Hz == (1.0, 6.0) and f.n_samples == 1000 + 167 for f in fits)
    separate = fit_test_matrix(cases, "NVEP")
    assert len(separate) == 4 and all(len(f.case_rmse_N) == 1 for f in separate)


def test_joint_fit_bad_input_is_named() -> None:
    rng = np.random.default_rng(1)
    a, b = _synthetic(1.0, 0.0, rng, 1.0), _synthetic(6.0, 0.5, rng, 1.0)
    with pytest.raises(ValueError, match=r"case: a joint fit identifies one parameter set at one current"):
        fit_damper_model("NVEP", [a, b])
    with pytest.raises(ValueError, match="case: need at least one test case"):
        fit_damper_model("NVEP", [])
    with pytest.raises(ValueError, match=r"kinematics: expected one per case \(2\), got 1"):
        fit_damper_model("NVEP", [a, a], kinematics=[smooth_test_case(a)])
