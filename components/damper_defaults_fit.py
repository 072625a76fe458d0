"""Default NVEP / modNVEP / Bouc–Wen tables identified with the project's fitting tool (SPEC §4).

SPEC §4 asks for the default NVEP, modNVEP and Bouc–Wen tables of the RD-8041 to come from the
project's own identification tool fitted to force loops generated from the tech-sheet
reference. This module does exactly that and nothing else:

* the reference — the tech-sheet-derived modNonlinHBV table and its 1 Hz, 10 mm, 1 ms force
  loops — is taken unchanged from :mod:`components.damper_defaults` (the damper engineer's
  derivation: :func:`~components.damper_defaults.hbv_table`,
  :func:`~components.damper_defaults.reference_loop`);
* every table current is fitted **independently** with
  :func:`components.damper_fit.fit_damper_model` (Fourier-smoothed kinematics, Eq. 3.18,
  Table 3.1 starting values, plain least squares by default). Independence means any single
  row can be re-derived and checked on its own (the tests do), and the table inherits no
  ordering artefacts from warm starts.

The NonlinHBV / modNonlinHBV parts of the document are the tech-sheet derivation of
:mod:`components.damper_defaults`, reassembled here in the same layout so the whole data file
can be written by one command::

    cosim fit-damper --defaults --out cosim/data/damper_rd8041.json

Pure: returns the JSON-ready document; the CLI writes it with
``cosim.datafiles.save_damper_tables``.
"""
from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

import casadi
import numpy as np
import scipy

from components import damper_defaults as dd
from components.damper_fit import BOUC_WEN_FIXED, DamperTestCase, ModelFit, fit_damper_model
from components.damper_table import PARAM_SPECS, DamperTable, param_names

__all__ = [
    "FITTED_MODELS",
    "DEFAULTS_COMMAND",
    "reference_case",
    "fit_default_row",
    "fit_default_table",
    "build_fitted_damper_data",
]

#: Models whose default tables are identified by fitting (SPEC §4).
FITTED_MODELS: tuple[str, ...] = ("NVEP", "modNVEP", "BoucWen")
#: The documented command that regenerates the shipped data file.
DEFAULTS_COMMAND: str = "cosim fit-damper --defaults --out cosim/data/damper_rd8041.json"


def reference_case(current_A: float) -> DamperTestCase:
    """Reference test case at ``current_A``: the modNonlinHBV default loop (1 Hz, 10 mm, 1 ms)."""
    loop = dd.reference_loop(float(current_A))
    return DamperTestCase(loop["t_s"], loop["x_m"], loop["F_N"], float(current_A),
                          dd.LOOP_FREQUENCY_HZ, label=f"reference {current_A:g} A")


def fit_default_row(model: str, current_A: float, robust: str = "off") -> ModelFit:
    """Fit ``model`` to the reference loop at ``current_A`` (one table row)."""
    if model not in FITTED_MODELS:
        raise ValueError(f"model: expected one of {FITTED_MODELS}, got {model!r}")
    return fit_damper_model(model, reference_case(current_A), robust=robust)


def fit_default_table(
    model: str, currents_A: Sequence[float] = dd.TABLE_CURRENTS_A, robust: str = "off",
    progress: Callable[[ModelFit], None] | None = None,
) -> tuple[DamperTable, list[ModelFit]]:
    """Fit every row of ``model``'s default table; returns the table and the per-row fits."""
    fits = []
    for i in currents_A:
        ft = fit_default_row(model, i, robust)
        if progress is not None:
            progress(ft)
        fits.append(ft)
    table = DamperTable(model=model, current_A=np.array([f.current_A for f in fits]),
                        params={n: np.array([f.params[n] for f in fits]) for n in param_names(model)},
                        frequency_Hz=dd.LOOP_FREQUENCY_HZ)
    return table, fits


def _units(model: str) -> dict[str, str]:
    return {s.name: s.unit for s in PARAM_SPECS[model]}


def _hbv_part(model: str) -> dict[str, Any]:
    """NonlinHBV / modNonlinHBV part: the tech-sheet derivation of components.damper_defaults."""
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
            + ("(modNonlinHBV, Eqs. 3.1-3.8, with v_i and c_i); " if shifted else
               "(NonlinHBV: v_i = c_i = 0); ")
            + "intermediate currents linear in current (thesis Section 3.5 table "
              "interpolation between the two tested currents). components/damper_defaults.py"
        ),
        "tech_sheet_max_abs_residual_N": {
            k: max(abs(r["residual"]) for r in v if r["kind"] != "slope") for k, v in res.items()
        },
        "tech_sheet_max_abs_slope_residual_Nspm": {
            k: max(abs(r["residual"]) for r in v if r["kind"] == "slope") for k, v in res.items()
        },
    }


def _fitted_part(model: str, table: DamperTable, fits: Sequence[ModelFit], robust: str) -> dict[str, Any]:
    extra = ""
    if model == "BoucWen":
        extra = (f" n = {BOUC_WEN_FIXED['n']:g} and A = {BOUC_WEN_FIXED['A']:g} held fixed (Spencer "
                 "1997; (alpha, A, beta, gamma) -> (alpha/s, sA, beta/s, gamma/s) leaves the force "
                 "unchanged); f0 = -k1*x0 of Spencer; internal states by fixed-step RK4 "
                 "(components/bouc_wen_simulation.py) after one warm-up period.")
    return {
        **table.to_dict(),
        "units": _units(model),
        "status": "fitted",
        "provenance": (
            f"components/damper_fit.py (thesis Section 3.4, Eq. 3.18, robust={robust!r}): each "
            "current fitted independently to the reference force loop of the modNonlinHBV default "
            "table (1 Hz, 10 mm amplitude, 1 ms sampling, second simulated cycle; "
            "components/damper_defaults.reference_loop) after first-order Fourier smoothing of "
            "the displacement (Section 3.4.1); starting values after Table 3.1 from a NonlinHBV "
            "seed fit." + extra
        ),
        "fit_rmse_N": [f.rmse_N for f in fits],
        "fit_converged": [bool(f.converged) for f in fits],
        "fit_params_at_bound": [list(f.at_bound) for f in fits],
    }


def build_fitted_damper_data(
    robust: str = "off", progress: Callable[[ModelFit], None] | None = None,
    currents_A: Sequence[float] = dd.TABLE_CURRENTS_A,
) -> dict[str, Any]:
    """The complete damper data document (format ``mr-cosim-damper-tables`` v1), no file I/O.

    HBV models from the tech sheet (:mod:`components.damper_defaults`), NVEP / modNVEP /
    Bouc–Wen fitted by :func:`fit_default_table` at ``currents_A`` (default: the table
    currents 0, 0.1, …, 1.1 A; a subset gives a quick partial document with the same rows).
    """
    models: dict[str, Any] = {m: _hbv_part(m) for m in ("NonlinHBV", "modNonlinHBV")}
    for m in FITTED_MODELS:
        table, fits = fit_default_table(m, currents_A, robust=robust, progress=progress)
        models[m] = _fitted_part(m, table, fits, robust)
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
            "(SHEET_TO_PROJECT_SIGN = +1, see components/damper_defaults.py)."
        ),
        "reference_loops": {"model": "modNonlinHBV", "frequency_Hz": dd.LOOP_FREQUENCY_HZ,
                            "amplitude_m": dd.LOOP_AMPLITUDE_M, "dt_s": dd.LOOP_DT_S,
                            "cycles_simulated": 2, "cycles_compared": 1},
        "current_rule": ("HBV: parameters linear in current between the 0 A and 1.1 A tech-sheet "
                         "fits; NVEP/modNVEP/BoucWen: one independent fit per table current"),
        "tech_sheet": {f"{k:g}": {kk: (dict(vv) if isinstance(vv, Mapping) else vv)
                                  for kk, vv in v.items()} for k, v in dd.TECH_SHEET.items()},
        "generated_by": {"code": DEFAULTS_COMMAND, "numpy": np.__version__,
                         "scipy": scipy.__version__, "casadi": casadi.__version__},
        "models": models,
    }
