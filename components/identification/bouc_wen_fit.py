"""Spencer's current-affine Bouc–Wen identified jointly over currents and frequencies.

Spencer et al. (1997) make three parameters affine in the control input and keep the rest
constant (DAMPER_DATA §3)::

    alpha = alpha_a + alpha_b i,   c0 = c0_a + c0_b i,   c1 = c1_a + c1_b i

with ``i`` the effective current [A] here (the 3 ms lag replaces Spencer's control filter).
``k0, k1, f0, gamma, beta`` are shared by all currents; ``A = 301`` and ``n = 2`` are fixed
(``(alpha, A, beta, gamma) -> (alpha/s, sA, beta/s, gamma/s)`` leaves the force unchanged).
``k1`` (the accumulator's gas-spring stiffness in Spencer's model) is identified: a 10 mm loop
carries a displacement-phase force component that only ``k1 x`` produces at every frequency
alike, and a measured damper with an accumulator has one; on data without it, it comes out
near 0. The ``b`` coefficients are bounded at 0 (forces do not fall with current).

One least-squares problem (Eq. 3.18 summed over every sample of every test) with the
error-controlled backward-Euler simulation of :mod:`mr_cosim.components.identification.bouc_wen_simulation` (sub-steps
per test chosen at the start, re-checked at the result). The result tabulates exactly into a
:class:`~mr_cosim.components.damper.table.DamperTable` (linear interpolation of an affine law).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from mr_cosim.components.damper.table import DamperTable, param_names
from mr_cosim.components.identification.bouc_wen_simulation import integration_error_N
from mr_cosim.components.identification.damper_fit import (
    BOUC_WEN_FIXED,
    NOT_MOVED_REL,
    DamperTestCase,
    Kinematics,
    _fourier_tuple,
    _graphical_start,
    bw_integration_tolerance_N,
    bw_substeps,
    fit_failures,
    predict_force,
    smooth_test_case,
    starting_values,
)
from mr_cosim.components.identification.robust_least_squares import ROBUST_OPTIONS, robust_least_squares

__all__ = [
    "AFFINE_PARAMS",
    "SHARED_PARAMS",
    "COEFFICIENTS",
    "AffineBoucWenFit",
    "params_at",
    "fit_bouc_wen_current_affine",
    "affine_table",
]

AFFINE_PARAMS: tuple[str, ...] = ("alpha", "c0", "c1")
SHARED_PARAMS: tuple[str, ...] = ("k0", "k1", "f0", "gamma", "beta")
COEFFICIENTS: tuple[str, ...] = tuple(f"{n}_{s}" for n in AFFINE_PARAMS for s in ("a", "b")) + SHARED_PARAMS


def params_at(coefficients: Mapping[str, float], current_A: float) -> dict[str, float]:
    """All ten Bouc–Wen parameters at ``current_A`` from the affine coefficients."""
    i = float(current_A)
    out = {n: float(coefficients[f"{n}_a"]) + float(coefficients[f"{n}_b"]) * i for n in AFFINE_PARAMS}
    out.update({n: float(coefficients[n]) for n in SHARED_PARAMS})
    out.update(BOUC_WEN_FIXED)
    return {n: out[n] for n in param_names("BoucWen")}


@dataclass(frozen=True)
class AffineBoucWenFit:
    """Result of :func:`fit_bouc_wen_current_affine` (SI units; see the module docstring).

    ``case_*`` are per test case in input order; ``converged`` is False when the solver failed,
    a coefficient never moved from its start (off its bounds) or the integration error of a
    case exceeds :func:`mr_cosim.components.identification.damper_fit.bw_integration_tolerance_N` (``failure`` says which).
    """

    coefficients: dict[str, float]
    rmse_N: float
    case_rmse_N: tuple[float, ...]
    case_currents_A: tuple[float, ...]
    case_frequencies_Hz: tuple[float, ...]
    converged: bool
    failure: str
    at_bound: tuple[str, ...]
    not_moved: tuple[str, ...]
    bw_substeps: tuple[int, ...]
    integration_error_N: tuple[float, ...]
    start: dict[str, float] = field(default_factory=dict)
    robust: str = "off"

    def params_at(self, current_A: float) -> dict[str, float]:
        return params_at(self.coefficients, current_A)


def _start(cases: Sequence[DamperTestCase], kins: Sequence[Kinematics]) -> dict[str, float]:
    """Per-current graphical modNonlinHBV estimates mapped to Bouc–Wen starts, regressed on current."""
    currents = sorted({c.current_A for c in cases})
    per: dict[float, dict[str, float]] = {}
    for i in currents:
        idx = [k for k, c in enumerate(cases) if c.current_A == i]
        v = np.concatenate([kins[k].v_mps for k in idx])
        sgn = np.concatenate([kins[k].accel_sign for k in idx])
        f = np.concatenate([cases[k].f_N for k in idx])
        seed = _graphical_start(v, sgn, f, shifted=True)
        per[i] = starting_values("BoucWen", seed, kins[idx[0]].fourier.omega_rad_s)
    cur = np.array(currents)
    out: dict[str, float] = {}
    for n in AFFINE_PARAMS:
        vals = np.array([per[i][n] for i in currents])
        if cur.size > 1 and np.ptp(cur) > 0:
            b, a = np.polyfit(cur, vals, 1)
        else:
            a, b = float(vals[0]), 0.0
        b = max(float(b), 0.0)
        a = max(float(a), 1e-3 * float(np.max(vals)), 1e-6)
        out[f"{n}_a"], out[f"{n}_b"] = a, b
    for n in SHARED_PARAMS:
        out[n] = float(np.mean([per[i][n] for i in currents]))
    return out


def _start_of(
    cases: list[DamperTestCase], kins: list[Kinematics], start: Mapping[str, float] | None, fixed: dict[str, float]
) -> dict[str, float]:
    """Every coefficient's start: the given ones (or estimates from the loops), the fixed ones held."""
    st = dict(_start(cases, kins) if start is None else {k: float(v) for k, v in start.items()})
    unknown = sorted(set(fixed) - set(COEFFICIENTS))
    if unknown:
        raise ValueError(f"fixed: unknown coefficients {unknown}; expected some of {COEFFICIENTS}")
    st.update(fixed)
    missing = [n for n in COEFFICIENTS if n not in st]
    if missing:
        raise ValueError(f"start: missing coefficients {missing}")
    return st


def _bounds_and_scale(
    names: list[str], st: Mapping[str, float], fscale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds and typical magnitudes of the fitted coefficients (``fscale``: the tests' peak force [N])."""
    lo, hi, sc = [], [], []
    for n in names:
        if n.endswith("_a"):
            lo.append(1e-6 if n != "alpha_a" else 0.0)
            hi.append(np.inf)
        elif n.endswith("_b") or n in ("k0", "k1"):
            lo.append(0.0)
            hi.append(np.inf)
        elif n in ("gamma", "beta"):
            lo.append(0.0)
            hi.append(np.inf)
        else:  # f0
            lo.append(-10.0 * fscale)
            hi.append(10.0 * fscale)
        typ = {"f0": 0.1 * fscale, "k1": 100.0, "k0": 1000.0}.get(n, 0.0)
        if n.endswith("_b"):
            typ = max(st[n[:-2] + "_a"], 1.0)
        sc.append(abs(st[n]) if st[n] != 0.0 else max(typ, 1.0))
    return np.array(lo), np.array(hi), np.array(sc)


def fit_bouc_wen_current_affine(
    cases: Sequence[DamperTestCase],
    *,
    robust: str = "off",
    start: Mapping[str, float] | None = None,
    fixed: Mapping[str, float] | None = None,
    max_nfev: int | None = None,
) -> AffineBoucWenFit:
    """Identify the current-affine Bouc–Wen coefficients from tests at several currents.

    Args:
        cases: constant-current sinusoidal tests (any currents and frequencies; at least two
            currents for the ``b`` coefficients to be identified).
        robust: ``"off"``, ``"lar"`` or ``"bisquare"`` (Table A.1).
        start: starting coefficients (all of :data:`COEFFICIENTS`); default from the loops.
        fixed: coefficients held at the given values (e.g. ``{"k1": 0.0}``).
        max_nfev: cap on residual evaluations per solver call.
    """
    if robust not in ROBUST_OPTIONS:
        raise ValueError(f"robust: expected one of {ROBUST_OPTIONS}, got {robust!r}")
    cases = list(cases)
    if not cases or not all(isinstance(c, DamperTestCase) for c in cases):
        raise ValueError("cases: expected a non-empty sequence of DamperTestCase")
    kins = [smooth_test_case(c) for c in cases]
    fixed = {k: float(v) for k, v in (fixed or {}).items()}
    st = _start_of(cases, kins, start, fixed)
    names = [n for n in COEFFICIENTS if n not in fixed]
    fs = [c.f_N for c in cases]
    lo_a, hi_a, sc_a = _bounds_and_scale(names, st, max(float(np.max(np.abs(f))) for f in fs) or 1.0)
    tols = [bw_integration_tolerance_N(f) for f in fs]
    subs = [bw_substeps(params_at(st, c.current_A), k, tol)[0] for c, k, tol in zip(cases, kins, tols)]
    f_all = np.concatenate(fs)

    def coefs(p: np.ndarray) -> dict[str, float]:
        return {**fixed, **dict(zip(names, p.tolist()))}

    def residual(p: np.ndarray) -> np.ndarray:
        cf = coefs(p)
        return (
            np.concatenate(
                [
                    predict_force("BoucWen", params_at(cf, c.current_A), k, bw_substeps=m)
                    for c, k, m in zip(cases, kins, subs)
                ]
            )
            - f_all
        )

    p0 = np.array([st[n] for n in names])
    kw = dict(lower=lo_a, upper=hi_a, scale=sc_a, robust=robust, max_nfev=max_nfev)
    res = robust_least_squares(residual, p0, **kw)  # type: ignore[arg-type]
    errs: list[float] = []
    for _ in range(3):
        cf = coefs(res.params)
        checks = [
            bw_substeps(params_at(cf, c.current_A), k, tol, start=m) for c, k, tol, m in zip(cases, kins, tols, subs)
        ]
        if [m for m, _ in checks] == subs:
            errs = [e for _, e in checks]
            break
        subs = [m for m, _ in checks]
        res = robust_least_squares(residual, res.params, **kw)  # type: ignore[arg-type]
    else:
        cf = coefs(res.params)
        errs = [
            integration_error_N(params_at(cf, c.current_A), k.t_s, _fourier_tuple(k), m)
            for c, k, m in zip(cases, kins, subs)
        ]
    at_bound = tuple(n for n, b in zip(names, res.at_bound) if b)
    not_moved = tuple(
        n
        for n, pf, ps, s in zip(names, res.params, p0, sc_a)
        if abs(pf - ps) <= NOT_MOVED_REL * max(abs(s), abs(ps)) and n not in at_bound
    )
    failure = fit_failures(res, not_moved, f_all, errs, tols, cases, what="coefficients")
    parts = np.split(np.asarray(res.residuals, float), np.cumsum([f.size for f in fs])[:-1])
    return AffineBoucWenFit(
        coefficients={n: float(v) for n, v in coefs(res.params).items()},
        rmse_N=float(res.rmse),
        case_rmse_N=tuple(float(np.sqrt(np.mean(r * r))) for r in parts),
        case_currents_A=tuple(float(c.current_A) for c in cases),
        case_frequencies_Hz=tuple(
            float(c.frequency_Hz if c.frequency_Hz is not None else k.fourier.frequency_Hz) for c, k in zip(cases, kins)
        ),
        converged=not failure,
        failure="; ".join(failure),
        at_bound=at_bound,
        not_moved=not_moved,
        bw_substeps=tuple(int(m) for m in subs),
        integration_error_N=tuple(float(e) for e in errs),
        start={n: float(st[n]) for n in COEFFICIENTS},
        robust=robust,
    )


def affine_table(
    fit: AffineBoucWenFit | Mapping[str, float], currents_A: Sequence[float], frequency_Hz: float = 1.0
) -> DamperTable:
    """The affine law tabulated at ``currents_A`` (exact between rows: the law is linear)."""
    cf = fit.coefficients if isinstance(fit, AffineBoucWenFit) else fit
    rows = [params_at(cf, i) for i in currents_A]
    if any(not math.isfinite(v) for r in rows for v in r.values()):
        raise ValueError("fit: non-finite Bouc-Wen coefficients")
    return DamperTable(
        model="BoucWen",
        current_A=np.array([float(i) for i in currents_A]),
        params={n: np.array([r[n] for r in rows]) for n in param_names("BoucWen")},
        frequency_Hz=frequency_Hz,
    )
