"""Default NVEP / modNVEP / Bouc–Wen tables identified with the project's fitting tool (docs/models.md §7.1).

The project's one pipeline for the shipped RD-8041 data file. docs/models.md §7.1 asks for the
default NVEP, modNVEP and Bouc–Wen tables to come out of the identification tool fitted to
force loops generated from the tech-sheet reference; this module does exactly that:

* the reference — the tech-sheet-derived modNonlinHBV table and its 10 mm, 1 ms force loops
  at 1, 6 and 15 Hz — comes unchanged from :mod:`mr_cosim.components.damper.defaults`
  (:func:`~mr_cosim.components.damper.defaults.hbv_table`,
  :func:`~mr_cosim.components.damper.defaults.reference_loops`), as does the fit protocol
  :data:`~mr_cosim.components.damper.defaults.FIT_LOOPS_HZ`: NVEP and modNVEP are fitted **jointly** to
  the 1, 6 and 15 Hz loops of a current (one parameter set, Eq. 3.18 summed over all their
  samples; the 1 Hz loop alone reaches only 63 mm/s and leaves the post-yield slope
  unidentified), Bouc–Wen to the 1 Hz loop (thesis protocol, Section 3.4.1);
* every table current is fitted **independently** with
  :func:`mr_cosim.components.identification.damper_fit.fit_damper_model` (Fourier-smoothed kinematics, Table 3.1
  starting values from a NonlinHBV/modNonlinHBV seed fit, plain least squares by default), so
  any row can be regenerated on its own and compared with the shipped file (the tests do);
* the RMSE of every fitted row on each of the three loops is recorded; for Bouc–Wen the 6 and
  15 Hz values are extrapolation (not fitted), for NVEP/modNVEP all three are fitted loops.

The NonlinHBV / modNonlinHBV parts are the tech-sheet derivation of
:mod:`mr_cosim.components.damper.defaults`. The whole data file is written by one command::

    cosim fit-damper --defaults --out mr_cosim/data/damper_rd8041.json

Pure: returns the JSON-ready document; the CLI writes it with
``mr_cosim.datafiles.save_damper_tables``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache
from typing import Any

import casadi
import numpy as np
import scipy

from mr_cosim.components.damper import defaults as dd
from mr_cosim.components.damper.table import PARAM_SPECS, DamperTable, param_names
from mr_cosim.components.identification.bouc_wen_fit import AffineBoucWenFit, affine_table, fit_bouc_wen_current_affine
from mr_cosim.components.identification.damper_fit import (
    BOUC_WEN_FIXED,
    DamperTestCase,
    ModelFit,
    fit_damper_model,
    predict_force,
    smooth_test_case,
)

__all__ = [
    "FITTED_MODELS",
    "DEFAULTS_COMMAND",
    "reference_cases",
    "reference_case",
    "fit_default_row",
    "rmse_by_frequency",
    "fit_default_table",
    "fit_bouc_wen_default",
    "build_fitted_damper_data",
]

#: Models whose default tables are identified by fitting (docs/models.md §7.1).
FITTED_MODELS: tuple[str, ...] = ("NVEP", "modNVEP", "BoucWen")
#: The documented command that regenerates the shipped data file.
DEFAULTS_COMMAND: str = "cosim fit-damper --defaults --out mr_cosim/data/damper_rd8041.json"


@lru_cache(maxsize=16)
def reference_cases(current_A: float) -> tuple[DamperTestCase, ...]:
    """Reference test cases at ``current_A``: the modNonlinHBV default table's 10 mm, 1 ms loops
    at each of :data:`~mr_cosim.components.damper.defaults.FIT_FREQUENCIES_HZ` (second simulated cycle)."""
    i = float(current_A)
    loops = dd.reference_loops(dd.hbv_table("modNonlinHBV").at_scalar(i))
    return tuple(
        DamperTestCase(
            lp["t_s"],
            lp["x_m"],
            lp["F_N"],
            i,
            float(lp["frequency_Hz"]),
            label=f"reference {i:g} A, {lp['frequency_Hz']:g} Hz",
        )
        for lp in loops
    )


def reference_case(current_A: float, frequency_Hz: float = dd.LOOP_FREQUENCY_HZ) -> DamperTestCase:
    """One reference case at ``current_A`` and ``frequency_Hz`` (default: the 1 Hz protocol)."""
    for c in reference_cases(float(current_A)):
        if c.frequency_Hz == frequency_Hz:
            return c
    raise ValueError(f"frequency_Hz: reference loops exist at {dd.FIT_FREQUENCIES_HZ} Hz, got {frequency_Hz!r}")


def fit_default_row(model: str, current_A: float, robust: str = "off") -> ModelFit:
    """Fit ``model`` at ``current_A`` (one table row) to the loops of its fit protocol
    (:data:`~mr_cosim.components.damper.defaults.FIT_LOOPS_HZ`: jointly for NVEP/modNVEP)."""
    if model not in FITTED_MODELS:
        raise ValueError(f"model: expected one of {FITTED_MODELS}, got {model!r}")
    cases = [c for c in reference_cases(float(current_A)) if c.frequency_Hz in dd.FIT_LOOPS_HZ[model]]
    return fit_damper_model(model, cases, robust=robust)


def rmse_by_frequency(model: str, params: Mapping[str, float], current_A: float) -> dict[float, float]:
    """RMSE [N] of ``model`` with ``params`` on each reference loop at ``current_A``, evaluated as
    the fit evaluates it (:func:`mr_cosim.components.identification.damper_fit.predict_force` on smoothed kinematics)."""
    out = {}
    for c in reference_cases(float(current_A)):
        f = predict_force(model, params, smooth_test_case(c))
        out[float(c.frequency_Hz)] = float(np.sqrt(np.mean((f - c.f_N) ** 2)))
    return out


def fit_default_table(
    model: str,
    currents_A: Sequence[float] = dd.TABLE_CURRENTS_A,
    robust: str = "off",
    progress: Callable[[ModelFit, Mapping[float, float]], None] | None = None,
) -> tuple[DamperTable, list[ModelFit], dict[float, list[float]]]:
    """Fit every row of ``model``'s default table independently.

    Returns the table, the per-row fits and ``{frequency_Hz: RMSE [N] per row}`` on all
    reference loops. ``progress(fit, rmse_by_frequency)`` is called after each row.
    """
    fits: list[ModelFit] = []
    rmse: dict[float, list[float]] = {f: [] for f in dd.FIT_FREQUENCIES_HZ}
    for i in currents_A:
        ft = fit_default_row(model, i, robust)
        errs = rmse_by_frequency(model, ft.params, i)
        if progress is not None:
            progress(ft, errs)
        fits.append(ft)
        for f in rmse:
            rmse[f].append(errs[f])
    table = DamperTable(
        model=model,
        current_A=np.array([f.current_A for f in fits]),
        params={n: np.array([f.params[n] for f in fits]) for n in param_names(model)},
        frequency_Hz=dd.LOOP_FREQUENCY_HZ,
    )
    return table, fits, rmse


@lru_cache(maxsize=2)
def fit_bouc_wen_default(robust: str = "off") -> AffineBoucWenFit:
    """Spencer's current-affine Bouc-Wen fitted jointly to the 1/6/15 Hz reference loops at
    :data:`~mr_cosim.components.damper.defaults.BW_AFFINE_FIT_CURRENTS_A` (one law for all currents)."""
    cases = [
        c
        for i in dd.BW_AFFINE_FIT_CURRENTS_A
        for c in reference_cases(i)
        if c.frequency_Hz in dd.FIT_LOOPS_HZ["BoucWen"]
    ]
    return fit_bouc_wen_current_affine(cases, robust=robust)


def _bouc_wen_default_table(
    currents_A: Sequence[float],
    robust: str,
    progress: Callable[[ModelFit, Mapping[float, float]], None] | None = None,
) -> tuple[DamperTable, AffineBoucWenFit, dict[float, list[float]]]:
    fit = fit_bouc_wen_default(robust)
    table = affine_table(fit, currents_A, frequency_Hz=dd.LOOP_FREQUENCY_HZ)
    rmse: dict[float, list[float]] = {f: [] for f in dd.FIT_FREQUENCIES_HZ}
    for i in currents_A:
        errs = rmse_by_frequency("BoucWen", fit.params_at(i), i)
        for f in rmse:
            rmse[f].append(errs[f])
    return table, fit, rmse


def _units(model: str) -> dict[str, str]:
    return {s.name: s.unit for s in PARAM_SPECS[model]}


def _hbv_part(model: str) -> dict[str, Any]:
    """NonlinHBV / modNonlinHBV part: the tech-sheet derivation of mr_cosim.components.damper.defaults."""
    shifted = model == "modNonlinHBV"
    tab = dd.hbv_table(model)
    res = {f"{i:g}": dd.tech_sheet_residuals(dd.derive_hbv_parameters(i, shifted), i) for i in (0.0, 1.1)}
    return {
        **tab.to_dict(),
        "units": _units(model),
        "status": "derived",
        "provenance": (
            "Linear least squares (scipy.linalg.lstsq) of the thesis Appendix B tech-sheet "
            "forces at 5 and 50 mm/s and high-speed damping slopes at 0 A and 1.1 A "
            + ("(modNonlinHBV, Eqs. 3.1-3.8, with v_i and c_i); " if shifted else "(NonlinHBV: v_i = c_i = 0); ")
            + "intermediate currents linear in current (thesis Section 3.5 table "
            "interpolation between the two tested currents). components/damper/defaults.py"
        ),
        "tech_sheet_max_abs_residual_N": {
            k: max(abs(r["residual"]) for r in v if r["kind"] != "slope") for k, v in res.items()
        },
        "tech_sheet_max_abs_slope_residual_Nspm": {
            k: max(abs(r["residual"]) for r in v if r["kind"] == "slope") for k, v in res.items()
        },
    }


def _fitted_part(
    model: str,
    table: DamperTable,
    fits: Sequence[ModelFit],
    rmse: Mapping[float, Sequence[float]],
    robust: str,
    n_rows: int | None = None,
    bw: AffineBoucWenFit | None = None,
) -> dict[str, Any]:
    fit_hz = dd.FIT_LOOPS_HZ[model]
    freqs = ", ".join(f"{f:g}" for f in fit_hz)
    if len(fit_hz) > 1:
        how = (
            f"one parameter set per current fitted jointly to the {freqs} Hz loops (Eq. 3.18 "
            "summed over the samples of all of them; the 1 Hz loop alone reaches only 63 mm/s "
            "and leaves the post-yield slope unidentified)"
        )
    else:
        how = (
            f"each current fitted to the {freqs} Hz loop (thesis protocol); its RMSE on the "
            "other loops in fit_rmse_N_by_frequency_Hz is extrapolation"
        )
    extra = ""
    if model == "BoucWen":
        how = (
            "Spencer's current-affine structure (alpha, c0, c1 affine in the effective current; "
            "k0, k1, f0, gamma, beta shared; components/identification/bouc_wen_fit.py) fitted jointly to the "
            f"{freqs} Hz loops at {', '.join(f'{i:g}' for i in dd.BW_AFFINE_FIT_CURRENTS_A)} A "
            "(Eq. 3.18 summed over all of them), the affine law tabulated at every table current"
        )
        extra = (
            f" n = {BOUC_WEN_FIXED['n']:g} and A = {BOUC_WEN_FIXED['A']:g} held fixed (Spencer "
            "1997; (alpha, A, beta, gamma) -> (alpha/s, sA, beta/s, gamma/s) leaves the force "
            "unchanged); k1 identified (Spencer's accumulator stiffness; the reference loops "
            "carry none, so it is expected near 0); f0 = -k1*x0 of Spencer; internal states by "
            "the plant's backward Euler with error-controlled sub-steps "
            "(components/identification/bouc_wen_simulation.py) after one warm-up period."
        )
    # (kept independent of which rows were fitted, so a partial run writes the same text)
    extra += (
        " fit_params_at_bound lists, per row, fitted parameters that ended on a bound "
        "(the reference loops carry no information that needs them)."
    )
    return {
        **table.to_dict(),
        "units": _units(model),
        "status": "fitted",
        "provenance": (
            f"{DEFAULTS_COMMAND}: components/identification/damper_fit.py (thesis Section 3.4, Eq. 3.18, "
            f"robust={robust!r}) on the reference force loops of the modNonlinHBV default table "
            "(10 mm amplitude, 1 ms sampling, second simulated cycle; "
            f"components/damper/defaults.reference_loops), {how}; every current fitted "
            "independently after first-order Fourier smoothing of the displacement "
            "(Section 3.4.1), starting values after Table 3.1 from a NonlinHBV seed fit to the "
            "same loops. fit_rmse_N is the 1 Hz RMSE (Table 3.2 layout)." + extra
        ),
        "fitted_to_frequencies_Hz": list(fit_hz),
        "fit_rmse_N": list(rmse[dd.LOOP_FREQUENCY_HZ]),
        "fit_rmse_N_by_frequency_Hz": {f"{f:g}": list(v) for f, v in rmse.items()},
        "fit_converged": ([bool(f.converged) for f in fits] if bw is None else [bool(bw.converged)] * int(n_rows or 0)),
        "fit_params_at_bound": (
            [list(f.at_bound) for f in fits] if bw is None else [list(bw.at_bound)] * int(n_rows or 0)
        ),
        **(
            {}
            if bw is None
            else {
                "current_affine_coefficients": dict(bw.coefficients),
                "fit_failure": bw.failure,
                "fit_integration_error_N": list(bw.integration_error_N),
                "fit_substeps_per_sample": list(bw.bw_substeps),
                "fit_cases": [f"{i:g} A {f:g} Hz" for i, f in zip(bw.case_currents_A, bw.case_frequencies_Hz)],
            }
        ),
    }


def build_fitted_damper_data(
    robust: str = "off",
    progress: Callable[[ModelFit, Mapping[float, float]], None] | None = None,
    currents_A: Sequence[float] = dd.TABLE_CURRENTS_A,
) -> dict[str, Any]:
    """The complete damper data document (format ``mr-cosim-damper-tables`` v1), no file I/O.

    HBV models from the tech sheet (:mod:`mr_cosim.components.damper.defaults`), NVEP / modNVEP /
    Bouc–Wen fitted by :func:`fit_default_table` at ``currents_A`` (default: the table
    currents 0, 0.1, …, 1.1 A; a subset gives a partial document whose rows equal the
    corresponding rows of the full one, since every row is fitted independently).
    """
    models: dict[str, Any] = {m: _hbv_part(m) for m in ("NonlinHBV", "modNonlinHBV")}
    for m in FITTED_MODELS:
        if m == "BoucWen":
            table, bw, rmse = _bouc_wen_default_table(currents_A, robust)
            part = _fitted_part(m, table, [], rmse, robust, n_rows=len(currents_A), bw=bw)
        else:
            table, fits, rmse = fit_default_table(m, currents_A, robust=robust, progress=progress)
            part = _fitted_part(m, table, fits, rmse, robust)
        models[m] = part
    for m in models:
        DamperTable.from_dict(models[m])  # validate what will be written
    return {
        "format": dd.DATA_FORMAT,
        "format_version": dd.DATA_FORMAT_VERSION,
        "damper": "LORD RD-8041 (thesis Appendix B tech sheet, front-left corner)",
        "units": {"current_A": "A", "frequency_Hz": "Hz", "fit_rmse_N": "N"},
        "sign_convention": (
            "x_rel = Z_s - Z_us [m], v_rel = Zdot_s - Zdot_us [m/s], extension positive; F_d [N] "
            "positive when resisting extension. Tech-sheet rows mapped as printed: 'compression' "
            "rows = v_rel > 0, 'rebound' rows = v_rel < 0, forces unchanged "
            "(SHEET_TO_PROJECT_SIGN = +1, see components/damper/defaults.py)."
        ),
        "reference_loops": {
            "model": "modNonlinHBV",
            "frequency_Hz": dd.LOOP_FREQUENCY_HZ,
            "fit_frequencies_Hz": list(dd.FIT_FREQUENCIES_HZ),
            "fitted_loops_Hz": {m: list(dd.FIT_LOOPS_HZ[m]) for m in FITTED_MODELS},
            "amplitude_m": dd.LOOP_AMPLITUDE_M,
            "dt_s": dd.LOOP_DT_S,
            "cycles_simulated": 2,
            "cycles_compared": 1,
        },
        "current_rule": (
            "HBV: parameters linear in current between the 0 A and 1.1 A tech-sheet "
            "fits; NVEP/modNVEP/BoucWen: one independent fit per table current"
        ),
        "tech_sheet": {
            f"{k:g}": {kk: (dict(vv) if isinstance(vv, Mapping) else vv) for kk, vv in v.items()}
            for k, v in dd.TECH_SHEET.items()
        },
        "generated_by": {
            "code": DEFAULTS_COMMAND,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "casadi": casadi.__version__,
        },
        "models": models,
    }
