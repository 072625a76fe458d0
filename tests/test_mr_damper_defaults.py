"""Default RD-8041 tables: tech-sheet reproduction, monotone current rule, loop energy, data file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mr_cosim.components.damper.defaults import (
    FIT_FREQUENCIES_HZ,
    TABLE_CURRENTS_A,
    TECH_SHEET,
    derive_hbv_parameters,
    hbv_table,
    simulate_loop,
    tech_sheet_residuals,
)
from mr_cosim.components.damper.mr_damper import F_MAX_N, MODEL_NAMES, MRDamper, model_force
from mr_cosim.components.identification.defaults_fit import reference_case, rmse_by_frequency
from mr_cosim.datafiles import (
    DEFAULT_DAMPER_FILE,
    damper_tables_from_doc,
    default_damper_table,
    load_damper_tables,
    save_damper_tables,
)

#: Largest RMSE of a fitted default, as a fraction of the reference loop's peak force, per
#: loop frequency. Thesis Table 3.2 reports 4-15 N RMSE on measured loops of roughly
#: +-200 N (0 A) to +-1 kN (1 A), i.e. up to ~7 % of the peak: every loop a model is fitted
#: to is held to that. Bouc-Wen is one current-affine law (Spencer) fitted jointly to all
#: three loops at 0, 0.5, 1.1 A; its displacement-driven hysteresis cannot follow the
#: reference's velocity shift V_0 over 1-15 Hz (shipped: 68-256 N at 1 Hz, 88-132 N at 6/15 Hz),
#: so it is held to 50 % (1 Hz) and 25 %: a regression guard rather than a quality claim.
FIT_QUALITY = {
    "NVEP": {1.0: 0.07, 6.0: 0.07, 15.0: 0.07},
    "modNVEP": {1.0: 0.07, 6.0: 0.07, 15.0: 0.07},
    "BoucWen": {1.0: 0.50, 6.0: 0.25, 15.0: 0.25},
}


def _sheet_inconsistency_bounds(current: float) -> tuple[float, float]:
    """Smallest misfit ANY model with one pre-yield slope and no post-yield hysteresis must make.

    5 mm/s: the two printed branches have slopes (lower pair, upper pair) over the 10 mm/s
    span; a single C_pr misses each point by at least half the slope difference times 5 mm/s.
    50 mm/s: the sheet prints two different rebound forces at the same speed (0 A); a
    single-valued post-yield line misses each by half their difference.
    """
    s = TECH_SHEET[current]
    c_lo, c_hi = sorted(s["force_at_5mm_s"]["compression"])
    r_lo, r_hi = sorted(s["force_at_5mm_s"]["rebound"])
    slope_lower, slope_upper = (c_lo - r_lo) / 0.01, (c_hi - r_hi) / 0.01
    pre = abs(slope_lower - slope_upper) / 2 * 0.005
    reb = s["force_at_50mm_s"]["rebound"]
    post = (max(reb) - min(reb)) / 2
    return pre, post


@pytest.mark.parametrize("current", [0.0, 1.1])
def test_mod_nonlin_hbv_reproduces_tech_sheet(current: float) -> None:
    """modNonlinHBV hits every sheet force within the sheet's own inconsistency + 0.05 N rounding.

    (The printed forces have 0.01-0.1 N resolution; 0.05 N covers the rounding.)
    """
    p = derive_hbv_parameters(current, shifted=True)
    pre, post = _sheet_inconsistency_bounds(current)
    for r in tech_sheet_residuals(p, current):
        if r["kind"] == "pre":
            assert abs(r["residual"]) <= pre + 0.05, r
        elif r["kind"] == "post":
            assert abs(r["residual"]) <= post + 0.05, r
    # the post-yield slope is the mean of the printed compression/rebound high-speed damping
    hs = TECH_SHEET[current]["high_speed_damping"]
    assert p["C_po"] == pytest.approx((hs["compression"] + hs["rebound"]) / 2, rel=1e-12)


@pytest.mark.parametrize("current", [0.0, 1.1])
def test_nonlin_hbv_reproduces_tech_sheet_up_to_its_offset(current: float) -> None:
    """NonlinHBV is odd in v, so it misses the sheet by the sheet's asymmetry and no more."""
    p = derive_hbv_parameters(current, shifted=False)
    s = TECH_SHEET[current]
    pre, post = _sheet_inconsistency_bounds(current)
    # the sheet's force offsets at 5 and 50 mm/s: half-sum of symmetric points
    off5 = abs(sum(s["force_at_5mm_s"]["compression"]) + sum(s["force_at_5mm_s"]["rebound"])) / 4
    c50 = s["force_at_50mm_s"]["compression"][0]
    r50 = np.mean(s["force_at_50mm_s"]["rebound"])
    off50 = abs(c50 + r50) / 2
    for r in tech_sheet_residuals(p, current):
        if r["kind"] == "pre":
            assert abs(r["residual"]) <= pre + off5 + 0.05, r
        elif r["kind"] == "post":
            assert abs(r["residual"]) <= post + off50 + 0.05, r


def test_derived_values_agree_with_independent_hand_reading() -> None:
    """The hand numbers of docs/models.md §7.1 (2 significant digits) are reproduced by the solve."""
    hand = {
        0.0: {"C_pr": 9.6e3, "V_0": 5.5e-3, "C_po": 918.0, "F_y": 116.0},
        1.1: {"C_pr": 5.3e4, "V_0": 1.4e-2, "C_po": 4075.0, "F_y": 1086.0},
    }
    for i, ref in hand.items():
        p = derive_hbv_parameters(i, shifted=True)
        for k, v in ref.items():
            assert p[k] == pytest.approx(v, rel=0.012), (i, k)  # half a unit in the 2nd digit
    p0 = derive_hbv_parameters(0.0, shifted=True)
    assert -20.0 <= p0["c_i"] <= 0.0  # accumulator pushes the ends apart (negative offset)


def test_current_rule_is_linear_and_monotone() -> None:
    t = hbv_table("modNonlinHBV")
    np.testing.assert_allclose(t.current_A, TABLE_CURRENTS_A)
    p0, p1 = derive_hbv_parameters(0.0), derive_hbv_parameters(1.1)
    for k in t.names:
        vals = t.params[k]
        assert vals[0] == pytest.approx(p0[k], rel=1e-12) and vals[-1] == pytest.approx(p1[k], rel=1e-12)
        d = np.diff(vals)
        assert np.all(d >= -1e-12 * np.abs(vals).max()) or np.all(d <= 1e-12 * np.abs(vals).max()), k
        np.testing.assert_allclose(np.diff(d), 0.0, atol=1e-9 * np.abs(vals).max())


def _cycle_energy(model: str, current: float) -> tuple[float, float]:
    """Energy dissipated per 1 Hz, 10 mm cycle (loop area, int F dx) and peak |F|."""
    table = default_damper_table(model)
    loop = simulate_loop(model, table.at_scalar(current))
    f, v, t = loop["F_N"], loop["v_mps"], loop["t_s"]
    dt = t[1] - t[0]
    # periodic trapezoid = rectangle sum over one full period
    return float(np.sum(f * v) * dt), float(np.max(np.abs(f)))


#: Models whose force depends on the current. "Linear" (the thesis's Linear Damping case,
#: F = K_d v) is current-independent by definition: its loop cannot grow with current, and
#: it is not fitted to the modNonlinHBV reference loops; its own test follows.
MR_MODELS = tuple(m for m in MODEL_NAMES if m != "Linear")


@pytest.mark.parametrize("model", MR_MODELS)
def test_loop_energy_positive_and_growing_with_current(model: str) -> None:
    energies = [_cycle_energy(model, i)[0] for i in TABLE_CURRENTS_A[::2] + (1.1,)]
    assert energies[0] > 0.0
    assert np.all(np.diff(energies) > 0.0), energies
    # and the same ordering as the reference modNonlinHBV loops within 15 % (fit quality)
    ref = [_cycle_energy("modNonlinHBV", i)[0] for i in (0.0, 1.1)]
    assert energies[0] == pytest.approx(ref[0], rel=0.15)
    assert energies[-1] == pytest.approx(ref[1], rel=0.15)


def test_linear_loop_energy_is_the_viscous_ellipse_at_every_current() -> None:
    """Linear: per 1 Hz, 10 mm cycle E = pi C_d omega X^2 (ellipse area), same at 0 and 1.1 A.

    The rectangle sum of F v dt over one sampled period of cos^2 is exact (a discrete
    orthogonality identity), so 1e-12 relative is rounding only.
    """
    c_d = default_damper_table("Linear").at_scalar(0.0)["C_d"]
    assert c_d == 3035.0  # thesis Tables 8.1/8.2: K_d = 3035 N s/m
    want = math.pi * c_d * (2 * math.pi * 1.0) * 0.01**2
    for i in (0.0, 0.55, 1.1):
        e, peak = _cycle_energy("Linear", i)
        assert e == pytest.approx(want, rel=1e-12), i
        assert peak == pytest.approx(c_d * 2 * math.pi * 0.01, rel=1e-9)  # cos = 1 is sampled


def test_shipped_file_is_consistent_with_its_provenance(tmp_path) -> None:
    doc = load_damper_tables(DEFAULT_DAMPER_FILE)
    assert doc["format_version"] == 1 and set(doc["models"]) == set(MODEL_NAMES)
    tables = damper_tables_from_doc(doc)
    # the derived tables are what the code derives today, to LAPACK rounding (gelsd on these
    # 6-unknown systems differs by up to 5e-14 relative between OpenBLAS kernels)
    for m in ("NonlinHBV", "modNonlinHBV"):
        want = hbv_table(m)
        for k in want.names:
            np.testing.assert_allclose(tables[m].params[k], want.params[k], rtol=1e-12, atol=1e-15)
        assert doc["models"][m]["status"] == "derived"
    # fitted tables (mr_cosim.components.identification.defaults_fit via mr_cosim.components.identification.damper_fit): their stored
    # RMSE is what the stored parameters achieve on the reference loops, evaluated as the fit
    # evaluates them; fit quality per loop as FIT_QUALITY says
    for m in ("NVEP", "modNVEP", "BoucWen"):
        part = doc["models"][m]
        assert part["status"] == "fitted" and "components/identification/damper_fit.py" in part["provenance"]
        assert part["fit_rmse_N"] == part["fit_rmse_N_by_frequency_Hz"]["1"]
        for k in (0, 5, 11):
            i = float(tables[m].current_A[k])
            rmse = rmse_by_frequency(m, tables[m].at_scalar(i), i)
            for f in FIT_FREQUENCIES_HZ:
                # a forward evaluation (no optimiser): the loops and the orthogonal Fourier
                # smoothing are accurate to rounding of the peak force (~1e-13 x ~1 kN), which
                # bounds the change of an RMSE; abs/rel 1e-9 leave a 10x margin (the smallest
                # stored RMSE is 4e-4 of its loop's peak force)
                assert rmse[f] == pytest.approx(part["fit_rmse_N_by_frequency_Hz"][f"{f:g}"][k], rel=1e-9, abs=1e-9)
                peak = np.max(np.abs(reference_case(i, f).f_N))
                assert rmse[f] < FIT_QUALITY[m][f] * peak, (m, i, f, rmse[f], peak)
    # the Linear part is the thesis's coefficient, current-independent, not a fit
    lin = doc["models"]["Linear"]
    assert lin["status"] == "thesis" and "Tables 8.1" in lin["provenance"]
    assert lin["current_A"] == [0.0] and lin["params"] == {"C_d": [3035.0]}
    # writer/loader round trip
    out = save_damper_tables(tmp_path / "d.json", doc)
    assert load_damper_tables(out) == doc
    with pytest.raises(ValueError, match="format"):
        save_damper_tables(tmp_path / "x.json", {**doc, "format": "other"})


def test_mr_damper_defaults_saturate_at_8896_N() -> None:
    for model in MODEL_NAMES:
        d = MRDamper(model, default_damper_table(model), i_eff0_A=1.1)
        for v in (50.0, -50.0, 1e3, -1e3):
            f = d.step(0.05, v, 1.1, 1e-3)
            assert abs(f) == F_MAX_N, (model, v, f)
        raw = model_force(model, 0.05, 50.0, d.params(), y=0.0, z=0.0)
        assert abs(raw) > F_MAX_N  # the limit is active, not merely unreached


def test_knee_speed_is_reported_not_fitted() -> None:
    """(v1 + v2)/2 = F_y/(C_pr - C_po) is the model's knee; compare with the sheet (info)."""
    for i in (0.0, 1.1):
        p = derive_hbv_parameters(i)
        knee = p["F_y"] / (p["C_pr"] - p["C_po"]) * 1e3
        assert (
            math.isfinite(knee)
            and 0.5 * TECH_SHEET[i]["knee_speed_mm_s"] < knee < 1.5 * TECH_SHEET[i]["knee_speed_mm_s"]
        )


def test_fitted_nvep_models_follow_the_sheet_at_vehicle_speeds() -> None:
    """At 0.3-1 m/s (bumps) NVEP/modNVEP must give the sheet's post-yield line within 5 %.

    The reference there is C_po (v - v_i) +- F_y + c_i from the tech sheet's high-speed damping
    and 50 mm/s forces; 5 % is the sheet's own compression/rebound high-speed damping spread
    (1003 vs 833.7 N s/m is +-9 % about the mean; half of it).
    """
    ref = hbv_table("modNonlinHBV")
    v = np.array([-1.0, -0.6, -0.3, 0.3, 0.6, 1.0])
    for m in ("NVEP", "modNVEP"):
        table = default_damper_table(m)
        for i in TABLE_CURRENTS_A:
            f_ref = model_force("modNonlinHBV", 0.0, v, ref.at_scalar(i), accel_sign=1.0)
            f = model_force(m, 0.0, v, table.at_scalar(i))
            np.testing.assert_allclose(f, f_ref, rtol=0.05, err_msg=f"{m} at {i} A")
