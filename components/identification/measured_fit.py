"""Every damper model fitted to the synthetic "measured" RD-8041 (thesis Section 8.3's arrangement).

Section 8.3 runs the plant with one damper model fitted to the measured damper and lets the NMPC
predict with each of the four models fitted to the same measurements. This module fits
NonlinHBV, modNonlinHBV, NVEP and modNVEP — one parameter set per current, jointly to the 1, 6
and 15 Hz tests of that current (Eq. 3.18 summed over their samples) — and Spencer's
current-affine Bouc–Wen (jointly over :data:`BW_FIT_CURRENTS_A` and the three frequencies) to
the tests of :mod:`mr_cosim.components.damper.measured`, and names the plant model: the model with the
lowest RMSE over all tests. The thesis's Linear damping (K_d = 3035 N s/m) is copied unchanged.

Pure: returns the JSON-ready document (format ``mr-cosim-damper-tables`` v1); the CLI
(``cosim fit-damper --measured --out mr_cosim/data/damper_rd8041_measured.json``) writes it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import casadi
import numpy as np
import scipy

from mr_cosim.components.damper import defaults as dd
from mr_cosim.components.damper import measured as meas
from mr_cosim.components.damper.models import THESIS_LINEAR_DAMPING_NSPM
from mr_cosim.components.damper.table import PARAM_SPECS, DamperTable, param_names
from mr_cosim.components.identification.bouc_wen_fit import affine_table, fit_bouc_wen_current_affine
from mr_cosim.components.identification.damper_fit import (
    DamperTestCase,
    ModelFit,
    fit_damper_model,
    predict_force,
    smooth_test_case,
)

__all__ = [
    "MEASURED_COMMAND",
    "PER_CURRENT_MODELS",
    "BW_FIT_CURRENTS_A",
    "measured_cases",
    "fit_measured_row",
    "case_rmse",
    "build_measured_damper_data",
    "best_model",
]

MEASURED_COMMAND: str = "cosim fit-damper --measured --out mr_cosim/data/damper_rd8041_measured.json"
PER_CURRENT_MODELS: tuple[str, ...] = ("NonlinHBV", "modNonlinHBV", "NVEP", "modNVEP")
BW_FIT_CURRENTS_A: tuple[float, ...] = (0.0, 0.5, 1.1)


def measured_cases(current_A: float) -> list[DamperTestCase]:
    """The synthetic tests at ``current_A`` (one per frequency) as fitting cases."""
    out = []
    for f in meas.MEASURED_FREQUENCIES_HZ:
        d = meas.measured_test(current_A, f)
        out.append(
            DamperTestCase(
                d["t_s"], d["x_m"], d["f_N"], float(current_A), float(f), label=f"measured {current_A:g} A, {f:g} Hz"
            )
        )
    return out


def fit_measured_row(model: str, current_A: float, robust: str = "off") -> ModelFit:
    """``model`` fitted jointly to the 1/6/15 Hz measured tests at ``current_A``."""
    if model not in PER_CURRENT_MODELS:
        raise ValueError(f"model: expected one of {PER_CURRENT_MODELS}, got {model!r}")
    return fit_damper_model(model, measured_cases(current_A), robust=robust)


def case_rmse(model: str, params: Mapping[str, float], current_A: float) -> dict[float, float]:
    """RMSE [N] of ``model`` with ``params`` on each measured test at ``current_A``."""
    out = {}
    for c in measured_cases(current_A):
        f = predict_force(model, params, smooth_test_case(c))
        out[float(c.frequency_Hz)] = float(np.sqrt(np.mean((f - c.f_N) ** 2)))
    return out


def best_model(doc: Mapping[str, Any]) -> str:
    """The fitted model with the lowest RMS error over every measured test of ``doc``."""
    score = {}
    for m, part in doc["models"].items():
        if "fit_rmse_N_by_frequency_Hz" not in part:
            continue
        vals = np.array([v for per_f in part["fit_rmse_N_by_frequency_Hz"].values() for v in per_f])
        score[m] = float(np.sqrt(np.mean(vals**2)))
    return min(score, key=score.__getitem__)


def _part(
    model: str,
    table: DamperTable,
    rmse: Mapping[float, Sequence[float]],
    converged: list[bool],
    at_bound: list[list[str]],
    how: str,
    extra: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    return {
        **table.to_dict(),
        "units": {s.name: s.unit for s in PARAM_SPECS[model]},
        "status": "fitted",
        "provenance": f"{MEASURED_COMMAND}: components/identification/damper_fit.py (thesis Section 3.4, Eq. 3.18) on "
        f"the synthetic measured RD-8041 tests; {how}",
        "fitted_to_frequencies_Hz": list(meas.MEASURED_FREQUENCIES_HZ),
        "fit_rmse_N": list(rmse[1.0]),
        "fit_rmse_N_by_frequency_Hz": {f"{f:g}": list(v) for f, v in rmse.items()},
        "fit_converged": converged,
        "fit_params_at_bound": at_bound,
        **(extra or {}),
    }


def build_measured_damper_data(
    robust: str = "off",
    currents_A: Sequence[float] = meas.MEASURED_CURRENTS_A,
    progress: Callable[[str, float, Mapping[float, float]], None] | None = None,
) -> dict[str, Any]:
    """The damper data document of every model fitted to the synthetic measured RD-8041."""
    models: dict[str, Any] = {}
    for m in PER_CURRENT_MODELS:
        fits, rmse = [], {f: [] for f in meas.MEASURED_FREQUENCIES_HZ}
        for i in currents_A:
            ft = fit_measured_row(m, i, robust)
            errs = case_rmse(m, ft.params, i)
            if progress is not None:
                progress(m, i, errs)
            fits.append(ft)
            for f in rmse:
                rmse[f].append(errs[f])
        table = DamperTable(
            model=m,
            current_A=np.array([float(i) for i in currents_A]),
            params={n: np.array([f.params[n] for f in fits]) for n in param_names(m)},
            frequency_Hz=1.0,
        )
        models[m] = _part(
            m,
            table,
            rmse,
            [bool(f.converged) for f in fits],
            [list(f.at_bound) for f in fits],
            "one parameter set per current, fitted jointly to its 1, 6 and 15 Hz tests, "
            "starting values after Table 3.1 from a NonlinHBV seed fit.",
        )
    bw_cases = [c for i in BW_FIT_CURRENTS_A for c in measured_cases(i)]
    bw = fit_bouc_wen_current_affine(bw_cases, robust=robust)
    table = affine_table(bw, currents_A)
    rmse = {f: [] for f in meas.MEASURED_FREQUENCIES_HZ}
    for i in currents_A:
        errs = case_rmse("BoucWen", bw.params_at(i), i)
        if progress is not None:
            progress("BoucWen", i, errs)
        for f in rmse:
            rmse[f].append(errs[f])
    models["BoucWen"] = _part(
        "BoucWen",
        table,
        rmse,
        [bool(bw.converged)] * len(currents_A),
        [list(bw.at_bound)] * len(currents_A),
        "Spencer's current-affine structure (alpha, c0, c1 affine in the effective current, k0, k1, "
        "f0, gamma, beta shared, A = 301 and n = 2 fixed; components/identification/bouc_wen_fit.py) fitted jointly "
        f"to the 1, 6 and 15 Hz tests at {', '.join(f'{i:g}' for i in BW_FIT_CURRENTS_A)} A; k1 identified "
        "(the accumulator's gas spring).",
        {
            "current_affine_coefficients": dict(bw.coefficients),
            "fit_failure": bw.failure,
            "fit_integration_error_N": list(bw.integration_error_N),
            "fit_substeps_per_sample": list(bw.bw_substeps),
        },
    )
    models["Linear"] = {
        **DamperTable.constant("Linear", {"C_d": THESIS_LINEAR_DAMPING_NSPM}).to_dict(),
        "units": {"C_d": "N*s/m"},
        "status": "thesis",
        "provenance": "Linear damping K_d = 3035 N s/m of thesis Tables 8.1/8.2 (not fitted).",
    }
    for m in models:
        DamperTable.from_dict(models[m])
    doc = {
        "format": dd.DATA_FORMAT,
        "format_version": dd.DATA_FORMAT_VERSION,
        "damper": "synthetic 'measured' LORD RD-8041 (derived from the thesis Appendix B sheet)",
        "units": {"current_A": "A", "frequency_Hz": "Hz", "fit_rmse_N": "N"},
        "sign_convention": (
            "x_rel = Z_s - Z_us [m], v_rel = Zdot_s - Zdot_us [m/s], extension positive; "
            "F_d [N] positive when resisting extension; sheet 'compression' = v_rel > 0."
        ),
        "measured_data": {
            "description": meas.description(),
            "truth_parameters": {f"{i:g}": meas.truth_parameters(i) for i in currents_A},
            "frequencies_Hz": list(meas.MEASURED_FREQUENCIES_HZ),
            "cycles": {f"{k:g}": v for k, v in meas.MEASURED_CYCLES.items()},
            "amplitude_m": dd.LOOP_AMPLITUDE_M,
            "dt_s": dd.LOOP_DT_S,
            "seed": meas.SEED,
        },
        "generated_by": {
            "code": MEASURED_COMMAND,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "casadi": casadi.__version__,
        },
        "models": models,
    }
    doc["plant_model"] = best_model(doc)
    doc["plant_model_rule"] = (
        "the fitted model with the lowest RMS error over every measured test "
        "(components/identification/measured_fit.py best_model); Study 1's plant damper"
    )
    return doc
