"""Damper-model fits over a whole test matrix (thesis Section 3.4, Appendix A): one fit per case or
per current, the current tables they give per frequency (Section 3.5), the leave-one-out check
of Fig. 3.6 and the RMSE table in the layout of Table 3.2.  SI units.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from mr_cosim.components.damper.table import DamperTable, param_names
from mr_cosim.components.identification.damper_fit import (
    DamperTestCase,
    ModelFit,
    fit_damper_model,
    predict_force,
    smooth_test_case,
)


def fit_test_matrix(
    cases: Sequence[DamperTestCase],
    model: str,
    *,
    robust: str = "off",
    confidence: float = 0.95,
    joint_frequencies: bool = False,
) -> list[ModelFit]:
    """Fit ``model`` to every case of a test matrix (currents × frequencies), in order.

    ``joint_frequencies=True`` fits one parameter set per current jointly to all of that
    current's cases (frequencies), see :func:`fit_damper_model`; the fits are returned in
    order of first appearance of each current.
    """
    if not cases:
        raise ValueError("cases: need at least one test case")
    if not joint_frequencies:
        return [fit_damper_model(model, c, robust=robust, confidence=confidence) for c in cases]
    groups: dict[float, list[DamperTestCase]] = {}
    for c in cases:
        groups.setdefault(c.current_A, []).append(c)
    return [fit_damper_model(model, g, robust=robust, confidence=confidence) for g in groups.values()]


def _frequency_key(f_Hz: float) -> float:
    """Group test frequencies that agree to 0.1 % (fitted frequencies scatter slightly)."""
    return float(f"{f_Hz:.3g}")


def tables_from_fits(fits: Sequence[ModelFit]) -> dict[float, DamperTable]:
    """Per-frequency current tables ``{frequency_Hz: DamperTable}`` from fitted cases (Section 3.5).

    Within a frequency each current must appear once; rows are sorted by current.
    """
    if not fits:
        raise ValueError("fits: need at least one fitted case")
    model = fits[0].model
    if any(ft.model != model for ft in fits):
        raise ValueError(f"fits: all fits must be of one model, got {sorted({ft.model for ft in fits})}")
    groups: dict[float, list[ModelFit]] = {}
    for ft in fits:
        groups.setdefault(_frequency_key(ft.frequency_Hz), []).append(ft)
    tables: dict[float, DamperTable] = {}
    for freq, group in sorted(groups.items()):
        group = sorted(group, key=lambda g: g.current_A)
        cur = [g.current_A for g in group]
        if len(set(cur)) != len(cur):
            raise ValueError(f"fits: current repeated at {freq} Hz: {cur}")
        tables[freq] = DamperTable(
            model=model,
            current_A=np.array(cur),
            params={n: np.array([g.params[n] for g in group]) for n in param_names(model)},
            frequency_Hz=freq,
        )
    return tables


@dataclass(frozen=True)
class LeaveOneOut:
    """Table-interpolation check of one held-out case (thesis Fig. 3.6)."""

    model: str
    current_A: float
    frequency_Hz: float
    params_interpolated: dict[str, float]
    params_best_fit: dict[str, float]
    rmse_interpolated_N: float
    rmse_best_fit_N: float


def leave_one_out(
    cases: Sequence[DamperTestCase],
    fits: Sequence[ModelFit],
    current_A: float,
    frequency_Hz: float | None = None,
) -> LeaveOneOut:
    """Hold out the case at ``current_A`` (and ``frequency_Hz``), interpolate its parameters
    from the remaining rows of that frequency's table, and compare force RMSE with the best fit.

    ``cases`` and ``fits`` correspond one-to-one (as returned by :func:`fit_test_matrix`).
    The held-out current must lie strictly inside the remaining currents (no extrapolation).
    """
    if len(cases) != len(fits):
        raise ValueError(f"cases and fits must correspond one-to-one, got {len(cases)} and {len(fits)}")
    idx = [
        k
        for k, ft in enumerate(fits)
        if abs(ft.current_A - current_A) < 1e-9
        and (frequency_Hz is None or _frequency_key(ft.frequency_Hz) == _frequency_key(frequency_Hz))
    ]
    if len(idx) != 1:
        raise ValueError(
            f"current_A/frequency_Hz: expected exactly one case at {current_A} A, {frequency_Hz} Hz, found {len(idx)}"
        )
    k = idx[0]
    held = fits[k]
    freq = _frequency_key(held.frequency_Hz)
    rest = [ft for j, ft in enumerate(fits) if j != k and _frequency_key(ft.frequency_Hz) == freq]
    if not rest:
        raise ValueError(f"no other case at {freq} Hz to interpolate from")
    table = tables_from_fits(rest)[freq]
    lo, hi = table.current_range_A
    if not lo < current_A < hi:
        raise ValueError(f"current_A={current_A} A is not inside the remaining table range [{lo}, {hi}] A")
    p_int = table.at(float(current_A))
    kin = smooth_test_case(cases[k])
    f_int = predict_force(held.model, p_int, kin)
    rmse_int = float(np.sqrt(np.mean((f_int - cases[k].f_N) ** 2)))
    return LeaveOneOut(
        held.model, held.current_A, held.frequency_Hz, dict(p_int), dict(held.params), rmse_int, held.rmse_N
    )


def rmse_table(fits_by_model: Mapping[str, Sequence[ModelFit]]) -> tuple[list[str], list[float], np.ndarray]:
    """RMSE matrix in the layout of Table 3.2: rows = models, columns = currents [A].

    Returns ``(models, currents_A, rmse_N)`` with ``rmse_N[i, j]`` the RMSE of model ``i`` at
    current ``j`` (``nan`` where that model was not fitted at that current — the "−" of
    Table 3.2). Use one frequency per call.
    """
    models = list(fits_by_model)
    currents = sorted({ft.current_A for fits in fits_by_model.values() for ft in fits})
    out = np.full((len(models), len(currents)), np.nan)
    for i, m in enumerate(models):
        for ft in fits_by_model[m]:
            out[i, currents.index(ft.current_A)] = ft.rmse_N
    return models, currents, out


__all__ = ["LeaveOneOut", "fit_test_matrix", "leave_one_out", "rmse_table", "tables_from_fits"]
