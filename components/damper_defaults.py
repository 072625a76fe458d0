"""Default RD-8041 damper parameter tables, derived from the thesis's tech sheet (SPEC Section 4).

The thesis's damper parameters survive only in lost figures; Appendix B keeps the tech sheet
of the modelled LORD RD-8041 (front-left corner). This module turns it into parameter tables
for every model, reproducibly:

1. **NonlinHBV / modNonlinHBV at 0 A and 1.1 A** (:func:`derive_hbv_parameters`): a linear
   least-squares solve (``scipy.linalg.lstsq``) of all tech-sheet points. With the sheet's
   5 mm/s forces on the pre-yield branches and its 50 mm/s forces and high-speed damping
   slopes on the post-yield lines, Eqs. 3.7/3.8 are linear in
   ``(C_pr, C_pr V_0, C_po, F_y, c_i - C_pr v_i, c_i - C_po v_i)``; NonlinHBV is the same
   solve with the two offsets fixed at 0. The branch/region each point was assigned to is
   then checked with the model code itself (:func:`tech_sheet_residuals`). The sheet's
   "low-speed damping" rows contradict its 5 mm/s forces (DAMPER_DATA.md) and its knee
   speeds are not a model parameter: both are reported, not fitted.
2. **Current table** (:func:`hbv_table`): rows at 0, 0.1, ..., 1.1 A, every parameter linear
   in current between the 0 A and 1.1 A values. Justification: the thesis's own lookup
   tables interpolate linearly in current between tested currents (Section 3.5); with the two
   currents the sheet gives, that is exactly this rule. It is monotone per parameter (no
   overshoot), keeps every parameter bound (they are convex), and invents no shape parameter
   (a saturating law would need a saturation current the sheet does not give).
3. **Reference loops** (:func:`reference_loop`): the modNonlinHBV table driven through
   ``x = X sin(2 pi f t)``, ``X = 10 mm``, ``f = 1 Hz``, sampled every 1 ms (thesis test
   protocol, Section 3.4.1) by :class:`components.mr_damper.MRDamper` at constant current;
   the second cycle is kept (the first settles the acceleration-sign / Bouc-Wen states).
4. **NVEP, modNVEP, Bouc-Wen** (:func:`fit_model_to_loops`): ``scipy.optimize.least_squares``
   of Eq. 3.18 per table current, starting values after Table 3.1 at 0 A and warm-started
   from the previous current above it. Fitted to the 1 Hz loop (the protocol; its RMSE is
   the reported ``fit_rmse_N``) together with 6 Hz and 15 Hz loops of the same amplitude
   (:data:`FIT_FREQUENCIES_HZ`) for NVEP/modNVEP: the 1 Hz loop never exceeds 63 mm/s, so
   alone it leaves the post-yield slope (the sheet's high-speed damping) unidentified, while
   vehicle bumps reach ~1 m/s. Bouc-Wen is fitted to the 1 Hz loop only (:data:`FIT_LOOPS_HZ`).
   RMSE on all three loops is stored for every fitted model. These are PROVISIONAL until the project's damper
   identification tool (components/damper_fit.py) refits them.

Sign mapping of the sheet. The sheet prints its "compression" rows with positive force at
+5/+50 mm/s and its "rebound" rows with negative force, i.e. force carries the sign of the
row's velocity, exactly as ``F_d`` carries the sign of ``v_rel`` in this project (F_d
resists extension, ``F_d = K_d v_rel`` for a linear damper). We take the signed pairs as
printed: sheet "compression" = ``v_rel > 0``, "rebound" = ``v_rel < 0``,
``(v_rel, F_d) = (v_sheet, F_sheet)`` (:data:`SHEET_TO_PROJECT_SIGN` = +1). Under this
mapping the fitted force offset ``c_i`` is negative: at rest the damper pushes its ends
apart, as the nitrogen accumulator of the RD-8041 does (DAMPER_DATA.md Section 2). The other
mapping, ``(v, F) -> (-v, -F)``, would only flip the signs of ``v_i`` and ``c_i`` (the
models are otherwise odd-symmetric), so the choice affects nothing but the offsets.

The module is pure (no file I/O). ``python -m components.damper_defaults --out FILE`` runs
the derivation and writes the data file through ``cosim.datafiles.save_damper_tables``.
"""
from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import scipy
from scipy.linalg import lstsq
from scipy.optimize import least_squares

from components.damper_models import mod_nonlin_hbv_force, mod_nvep_force, nonlin_hbv_force, nvep_force
from components.damper_table import PARAM_SPECS, DamperTable, param_names
from components.mr_damper import BW_MAX_SUBSTEP_S, MRDamper

__all__ = [
    "SHEET_TO_PROJECT_SIGN",
    "TECH_SHEET",
    "TechSheetPoint",
    "TABLE_CURRENTS_A",
    "LOOP_FREQUENCY_HZ",
    "LOOP_AMPLITUDE_M",
    "LOOP_DT_S",
    "DATA_FORMAT",
    "DATA_FORMAT_VERSION",
    "tech_sheet_points",
    "derive_hbv_parameters",
    "tech_sheet_residuals",
    "hbv_table",
    "FIT_FREQUENCIES_HZ",
    "FIT_LOOPS_HZ",
    "reference_loop",
    "reference_loops",
    "simulate_loop",
    "loop_rmse",
    "fit_model_to_loops",
    "fit_table",
    "build_damper_data",
    "main",
]

#: ``(v_rel, F_d) = SHEET_TO_PROJECT_SIGN * (v_sheet, F_sheet)``; see the module docstring.
SHEET_TO_PROJECT_SIGN: float = 1.0

#: Thesis Appendix B tech sheet (LORD RD-8041, front-left corner), as printed.
#: Velocities in mm/s (compression rows +, rebound rows -), forces in N, damping in N*s/m.
TECH_SHEET: Mapping[float, Mapping[str, Any]] = {
    0.0: {
        "knee_speed_mm_s": 16.0,
        "low_speed_damping": {"compression": 1400.0, "rebound": 1100.0},
        "high_speed_damping": {"compression": 1003.0, "rebound": 833.7},
        "force_at_5mm_s": {"compression": (-25.87, 82.9), "rebound": (-15.68, -120.1)},
        "force_at_50mm_s": {"compression": (157.5,), "rebound": (-164.5, -169.9)},
    },
    1.1: {
        "knee_speed_mm_s": 22.0,
        "low_speed_damping": {"compression": 83540.0, "rebound": 89000.0},
        "high_speed_damping": {"compression": 4385.0, "rebound": 3765.0},
        "force_at_5mm_s": {"compression": (-462.4, 997.8), "rebound": (508.9, -1034.0)},
        "force_at_50mm_s": {"compression": (1290.0,), "rebound": (-1290.0,)},
    },
}

#: Currents of the default tables [A].
TABLE_CURRENTS_A: tuple[float, ...] = tuple(round(0.1 * k, 10) for k in range(12))
#: Reference-loop protocol (thesis Section 3.4.1).
LOOP_FREQUENCY_HZ: float = 1.0
LOOP_AMPLITUDE_M: float = 0.010
LOOP_DT_S: float = 0.001
#: Frequencies of the 10 mm reference loops the fitted models are fitted to [Hz]: 1 Hz is the
#: thesis protocol (Section 3.4.1) and the reported fit RMSE; 6 Hz (the thesis's highest test
#: frequency, |v| <= 0.38 m/s) and 15 Hz (|v| <= 0.94 m/s, the vehicle bump range) pin the
#: post-yield slope, which the 1 Hz loop (|v| <= 63 mm/s) leaves unidentified: fitted to 1 Hz
#: alone, NVEP's C_vi at 1.1 A came out at 435 N*s/m against the sheet's 4075 N*s/m, i.e. the
#: force at 0.94 m/s was ~64 % low.
FIT_FREQUENCIES_HZ: tuple[float, ...] = (1.0, 6.0, 15.0)
#: Loops each fitted model is fitted to. Bouc-Wen keeps the 1 Hz protocol only: its
#: displacement-driven hysteresis cannot follow the reference's velocity-shift (V_0)
#: hysteresis over a 15x frequency range (fitted jointly, its 1 Hz RMSE rose to ~14 % of the
#: peak at every current above 0.2 A, whatever the start), so it is fitted where the thesis
#: compares it (Section 3.4.2) and its 6/15 Hz RMSE is reported as extrapolation.
FIT_LOOPS_HZ: Mapping[str, tuple[float, ...]] = {
    "NVEP": FIT_FREQUENCIES_HZ, "modNVEP": FIT_FREQUENCIES_HZ, "BoucWen": (1.0,),
}

DATA_FORMAT: str = "mr-cosim-damper-tables"
DATA_FORMAT_VERSION: int = 1

#: Bouc-Wen parameters held fixed in the fit: n = 2 (Spencer 1997) and A = 301 (Spencer's
#: value; A is redundant with the scale of z: (alpha, A, beta, gamma) ~ (s alpha, A/s, s beta,
#: s gamma) gives identical forces, so one of them must be fixed).
BW_FIXED: Mapping[str, float] = {"n": 2.0, "A": 301.0}


@dataclass(frozen=True)
class TechSheetPoint:
    """One tech-sheet observation in the project frame.

    ``kind`` is ``"pre"`` (force on a pre-yield branch; ``branch`` +1 = accelerating,
    Eq. 3.7, the lower of the two printed values; -1 = decelerating, Eq. 3.8, the upper),
    ``"post"`` (force on the post-yield line) or ``"slope"`` (post-yield damping [N*s/m];
    ``value`` is the slope). ``v_mps`` is the velocity [m/s], ``value`` the force [N].
    """

    current_A: float
    kind: str
    v_mps: float
    branch: float
    value: float
    label: str


def tech_sheet_points(current_A: float) -> list[TechSheetPoint]:
    """Tech-sheet observations at 0 or 1.1 A in the project sign convention."""
    if current_A not in TECH_SHEET:
        raise ValueError(f"current_A: tech sheet has {sorted(TECH_SHEET)} A, got {current_A!r}")
    sheet = TECH_SHEET[current_A]
    s = SHEET_TO_PROJECT_SIGN
    pts: list[TechSheetPoint] = []
    for row, vsign in (("compression", 1.0), ("rebound", -1.0)):
        v5 = s * vsign * 0.005
        lo, hi = sorted(sheet["force_at_5mm_s"][row])
        # V_0 > 0 puts the accelerating branch C_pr (v - V_0) below the decelerating one
        # in the sheet frame; a sign flip of the frame swaps the acceleration sign too.
        pts.append(TechSheetPoint(current_A, "pre", v5, s * 1.0, s * lo, f"5 mm/s {row} (lower)"))
        pts.append(TechSheetPoint(current_A, "pre", v5, -s * 1.0, s * hi, f"5 mm/s {row} (upper)"))
        for f in sheet["force_at_50mm_s"][row]:
            pts.append(TechSheetPoint(current_A, "post", s * vsign * 0.05, 0.0, s * f, f"50 mm/s {row}"))
        pts.append(TechSheetPoint(current_A, "slope", 0.0, 0.0, sheet["high_speed_damping"][row],
                                  f"high-speed damping {row}"))
    return pts


#: Weight of a slope row [m/s]: a slope error times 50 mm/s is the force error it makes at
#: the sheet's high-speed point, so slope and force residuals are compared in newtons.
_SLOPE_WEIGHT_MPS = 0.05


def derive_hbv_parameters(current_A: float, shifted: bool = True) -> dict[str, float]:
    """Least-squares (mod)NonlinHBV parameters from the tech sheet at ``current_A`` (0 or 1.1 A).

    ``shifted=True``: modNonlinHBV ``C_pr, C_po, F_y, V_0, v_i, c_i``; ``False``: NonlinHBV
    ``C_pr, C_po, F_y, V_0``. Unknowns ``theta = (C_pr, a = C_pr V_0, C_po, F_y[, b_pre,
    b_post])`` with ``b_pre = c_i - C_pr v_i`` and ``b_post = c_i - C_po v_i``; rows: pre-yield
    ``F = C_pr v -+ a + b_pre`` (Eqs. 3.7/3.8 middle cases), post-yield
    ``F = C_po v +- F_y + b_post`` (outer cases), slopes ``C_po``.
    """
    pts = tech_sheet_points(current_A)
    n_unk = 6 if shifted else 4
    rows, rhs = [], []
    for p in pts:
        r = np.zeros(n_unk)
        if p.kind == "pre":
            r[0], r[1] = p.v_mps, -p.branch
            if shifted:
                r[4] = 1.0
            val = p.value
        elif p.kind == "post":
            r[2], r[3] = p.v_mps, math.copysign(1.0, p.v_mps)
            if shifted:
                r[5] = 1.0
            val = p.value
        else:
            r[2] = _SLOPE_WEIGHT_MPS
            val = _SLOPE_WEIGHT_MPS * p.value
        rows.append(r)
        rhs.append(val)
    theta, _, rank, _ = lstsq(np.array(rows), np.array(rhs))
    if rank < n_unk:
        raise ValueError(f"tech sheet at {current_A} A does not determine the HBV parameters")
    c_pr, a, c_po, f_y = (float(t) for t in theta[:4])
    out = {"C_pr": c_pr, "C_po": c_po, "F_y": f_y, "V_0": a / c_pr}
    if shifted:
        b_pre, b_post = float(theta[4]), float(theta[5])
        v_i = (b_post - b_pre) / (c_pr - c_po)
        out["v_i"] = v_i
        out["c_i"] = b_post + c_po * v_i
    return out


def tech_sheet_residuals(params: Mapping[str, float], current_A: float) -> list[dict[str, Any]]:
    """Model minus tech sheet at every sheet point, evaluated with the model code itself.

    Force points use :func:`mod_nonlin_hbv_force` (or :func:`nonlin_hbv_force` without
    ``v_i``/``c_i``) on the point's acceleration branch; slope points use the model's
    numerical slope ``dF/dv`` at 50 mm/s on the point's side. Each entry: ``label``,
    ``kind``, ``v_mps``, ``sheet``, ``model``, ``residual``.
    """
    law = mod_nonlin_hbv_force if "v_i" in params else nonlin_hbv_force
    out = []
    for p in tech_sheet_points(current_A):
        if p.kind == "slope":
            side = 1.0 if "compression" in p.label else -1.0
            v0, dv = side * SHEET_TO_PROJECT_SIGN * 0.05, 1e-4
            model = float((law(v0 + dv, 1.0, params) - law(v0 - dv, 1.0, params)) / (2 * dv))
        else:
            branch = p.branch if p.kind == "pre" else 1.0
            model = float(law(p.v_mps, branch, params))
            if p.kind == "post":  # the post-yield line is the same on both branches
                other = float(law(p.v_mps, -1.0, params))
                if abs(other - model) > 1e-9 * max(1.0, abs(model)):
                    raise ValueError(f"{p.label}: 50 mm/s point is not on the post-yield line")
        out.append({"label": p.label, "kind": p.kind, "v_mps": p.v_mps, "sheet": p.value,
                    "model": model, "residual": model - p.value})
    return out


def hbv_table(model: str, currents_A: Sequence[float] = TABLE_CURRENTS_A) -> DamperTable:
    """(mod)NonlinHBV table: sheet-derived rows at 0 A and 1.1 A, linear in current between.

    Currents outside ``[0, 1.1]`` A are not extrapolated (the rule is interpolation only).
    """
    if model not in ("NonlinHBV", "modNonlinHBV"):
        raise ValueError(f"model: expected NonlinHBV or modNonlinHBV, got {model!r}")
    cur = np.asarray(currents_A, dtype=float)
    if cur.min() < 0.0 or cur.max() > 1.1:
        raise ValueError(f"currents_A: must lie in [0, 1.1] A, got {cur.tolist()}")
    shifted = model == "modNonlinHBV"
    p0 = derive_hbv_parameters(0.0, shifted)
    p1 = derive_hbv_parameters(1.1, shifted)
    w = cur / 1.1
    params = {n: p0[n] + w * (p1[n] - p0[n]) for n in param_names(model)}
    return DamperTable(model=model, current_A=cur, params=params, frequency_Hz=LOOP_FREQUENCY_HZ)


def simulate_loop(model: str, params: Mapping[str, float], *, frequency_Hz: float = LOOP_FREQUENCY_HZ,
                  amplitude_m: float = LOOP_AMPLITUDE_M, dt_s: float = LOOP_DT_S,
                  n_cycles: int = 2, keep_last: int = 1,
                  bw_max_substep_s: float = BW_MAX_SUBSTEP_S) -> dict[str, Any]:
    """Drive ``model`` with constant parameters through ``x = X sin(2 pi f t)`` at step ``dt_s``.

    Uses :class:`MRDamper` (state-based acceleration sign, Bouc-Wen backward Euler with
    sub-steps <= ``bw_max_substep_s``) with an unsaturated force limit, constant current.
    Returns ``t_s, x_m, v_mps, F_N`` of the last ``keep_last`` cycles and ``frequency_Hz``.
    """
    table = DamperTable.constant(model, params)
    d = MRDamper(model, table, f_max_N=1e300, bw_max_substep_s=bw_max_substep_s)
    n_per = int(round(1.0 / (frequency_Hz * dt_s)))
    n = n_per * n_cycles
    t = dt_s * np.arange(1, n + 1)
    w = 2.0 * math.pi * frequency_Hz
    x = amplitude_m * np.sin(w * t)
    v = amplitude_m * w * np.cos(w * t)
    f = np.empty(n)
    step = d.step
    for k in range(n):
        f[k] = step(float(x[k]), float(v[k]), 0.0, dt_s)
    sl = slice(n - n_per * keep_last, n)
    return {"t_s": t[sl], "x_m": x[sl], "v_mps": v[sl], "F_N": f[sl], "frequency_Hz": frequency_Hz}


def reference_loop(current_A: float, **kw: Any) -> dict[str, Any]:
    """Reference force loop of the modNonlinHBV default table at ``current_A`` (1 Hz, 10 mm, 1 ms)."""
    return simulate_loop("modNonlinHBV", hbv_table("modNonlinHBV").at_scalar(current_A), **kw)


def reference_loops(hbv_params: Mapping[str, float], model: str = "modNonlinHBV",
                    frequencies_Hz: Sequence[float] = FIT_FREQUENCIES_HZ) -> list[dict[str, Any]]:
    """Reference loops (10 mm, 1 ms sampling, second cycle) at each of ``frequencies_Hz``."""
    return [simulate_loop(model, hbv_params, frequency_Hz=f) for f in frequencies_Hz]


def loop_rmse(model: str, params: Mapping[str, float], loop: Mapping[str, Any]) -> float:
    """RMSE [N] of ``model`` against a reference loop (same motion, same sampling)."""
    sim = simulate_loop(model, params, frequency_Hz=float(loop["frequency_Hz"]))
    return float(np.sqrt(np.mean((sim["F_N"] - loop["F_N"]) ** 2)))


# ---------------------------------------------------------------------- fitting
def _fit_names(model: str) -> tuple[str, ...]:
    names = param_names(model)
    return tuple(n for n in names if not (model == "BoucWen" and n in BW_FIXED))


def _initial_guess(model: str, hbv: Mapping[str, float]) -> dict[str, float]:
    """Starting values after thesis Table 3.1 (C_vi = C_po, F_c = F_y, v_y = V_0, shifts 0)."""
    c_pr, c_po, f_y, v_0 = hbv["C_pr"], hbv["C_po"], hbv["F_y"], hbv["V_0"]
    if model in ("NVEP", "modNVEP"):
        g = {"K_ve": c_pr * v_0 / LOOP_AMPLITUDE_M, "C_ve": 0.1 * c_pr, "v_y": v_0,
             "eps_y": 0.25 * v_0, "F_c": f_y, "eps_c": f_y / (4.0 * c_pr), "C_vi": c_po}
        if model == "modNVEP":
            g.update(v_i=0.0, c_i=0.0)
        return g
    # Bouc-Wen: Spencer's structure; scale alpha so alpha * z_bound ~ F_y, c0 ~ C_po.
    z_b = math.sqrt(BW_FIXED["A"] / (2 * 3.63e6))
    return {"c0": c_po, "c1": 10.0 * c_pr, "k0": 4690.0, "k1": 500.0, "f0": hbv.get("c_i", 0.0),
            "alpha": f_y / z_b, "gamma": 3.63e6, "beta": 3.63e6, **BW_FIXED}


def _bounds(model: str, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    specs = {s.name: s for s in PARAM_SPECS[model]}
    lo = []
    for n in names:
        s = specs[n]
        lo.append(s.lower + (1e-9 if s.strict else 0.0) if math.isfinite(s.lower) else -np.inf)
    if model == "BoucWen":  # beta >= 0 too, so beta + gamma > 0 cannot be left by the fit
        lo = [0.0 if n == "beta" else v for n, v in zip(names, lo)]
    return np.array(lo), np.full(len(names), np.inf)


def fit_model_to_loops(model: str, loops: Sequence[Mapping[str, Any]], start: Mapping[str, float],
                       max_nfev: int | None = None) -> tuple[dict[str, float], list[float]]:
    """Least-squares fit (Eq. 3.18 summed over all loops' samples) of ``model``.

    Returns ``(params, rmse_N per loop)``. NVEP/modNVEP are evaluated algebraically on
    ``(x, v)``; BoucWen is simulated with :func:`simulate_loop` (two cycles, compared on the
    second), so the fitted parameters are those of the stepped model the plant uses.
    """
    names = _fit_names(model)
    fixed = {n: float(start[n]) for n in param_names(model) if n not in names}
    x0 = np.array([float(start[n]) for n in names])
    lo, hi = _bounds(model, names)
    x0 = np.where(np.isfinite(lo), np.maximum(x0, lo + 1e-9 * np.maximum(np.abs(x0), 1.0)), x0)
    scale = np.maximum(np.abs(x0), 1e-6)
    sizes = [len(lp["F_N"]) for lp in loops]
    f_ref = np.concatenate([lp["F_N"] for lp in loops])

    def params_of(theta: np.ndarray) -> dict[str, float]:
        return {**dict(zip(names, (float(t) for t in theta))), **fixed}

    if model in ("NVEP", "modNVEP"):
        law = nvep_force if model == "NVEP" else mod_nvep_force
        xs = np.concatenate([lp["x_m"] for lp in loops])
        vs = np.concatenate([lp["v_mps"] for lp in loops])

        def resid(theta: np.ndarray) -> np.ndarray:
            return law(xs, vs, params_of(theta)) - f_ref
    elif model == "BoucWen":
        def resid(theta: np.ndarray) -> np.ndarray:
            p = params_of(theta)
            sims = [simulate_loop("BoucWen", p, frequency_Hz=float(lp["frequency_Hz"]))["F_N"]
                    for lp in loops]
            return np.concatenate(sims) - f_ref
    else:
        raise ValueError(f"model: fit_model_to_loops fits NVEP, modNVEP or BoucWen, got {model!r}")
    sol = least_squares(resid, x0, bounds=(lo, hi), x_scale=scale, method="trf",
                        max_nfev=max_nfev, xtol=1e-10, ftol=1e-10)
    r = resid(sol.x)
    parts = np.split(r, np.cumsum(sizes)[:-1])
    return params_of(sol.x), [float(np.sqrt(np.mean(q ** 2))) for q in parts]


def fit_table(model: str, hbv_reference: DamperTable, max_nfev: int | None = None,
              progress: bool = False) -> tuple[DamperTable, dict[float, list[float]]]:
    """Fit ``model`` at every current of ``hbv_reference`` to its reference loops.

    The lowest current starts from :func:`_initial_guess` (modNVEP: from the NVEP optimum
    with zero shifts, Table 3.1); each next current starts from the previous solution (the
    tables then vary smoothly with current). Returns the table and ``{frequency_Hz: RMSE [N]
    per current}``.
    """
    rows: list[dict[str, float]] = []
    rmse: dict[float, list[float]] = {f: [] for f in FIT_FREQUENCIES_HZ}
    start: dict[str, float] | None = None
    fit_hz = FIT_LOOPS_HZ[model]
    for i in hbv_reference.current_A:
        hbv = hbv_reference.at_scalar(float(i))
        loops = reference_loops(hbv, hbv_reference.model)  # at every FIT_FREQUENCIES_HZ
        fit_loops = [lp for lp in loops if lp["frequency_Hz"] in fit_hz]
        if start is None:
            start = _initial_guess(model, hbv)
            if model == "modNVEP":
                p_nvep, _ = fit_model_to_loops("NVEP", fit_loops, _initial_guess("NVEP", hbv), max_nfev)
                start = {**p_nvep, "v_i": 0.0, "c_i": 0.0}
        t0 = time.perf_counter()
        p, _ = fit_model_to_loops(model, fit_loops, start, max_nfev)
        errs = [loop_rmse(model, p, lp) for lp in loops]
        if progress:
            txt = "  ".join(f"{f:g} Hz {e:7.2f} N" for f, e in zip(FIT_FREQUENCIES_HZ, errs))
            print(f"  {model:8s} I={i:4.2f} A  RMSE {txt}  ({time.perf_counter() - t0:5.1f} s)",
                  flush=True)
        rows.append(p)
        for f, e in zip(FIT_FREQUENCIES_HZ, errs):
            rmse[f].append(e)
        start = p
    params = {n: np.array([r[n] for r in rows]) for n in param_names(model)}
    return DamperTable(model, hbv_reference.current_A, params, LOOP_FREQUENCY_HZ), rmse


def _at_lower_bound(table: DamperTable) -> list[str]:
    """Parameters that sit at their lower bound 0 in some row (not identifiable from the loops)."""
    specs = {s.name: s for s in PARAM_SPECS[table.model]}
    out = []
    for n in table.names:
        vals = np.asarray(table.params[n])
        if specs[n].lower == 0.0 and np.any(vals < 1e-6 * max(1.0, float(np.max(np.abs(vals))))):
            out.append(n)
    return out


def _units(model: str) -> dict[str, str]:
    return {s.name: s.unit for s in PARAM_SPECS[model]}


def build_damper_data(max_nfev: int | None = None, progress: bool = False) -> dict[str, Any]:
    """Run the whole derivation and return the JSON-ready data document (no file I/O)."""
    hbv_tables = {m: hbv_table(m) for m in ("NonlinHBV", "modNonlinHBV")}
    ref = hbv_tables["modNonlinHBV"]
    models: dict[str, Any] = {}
    for m, tab in hbv_tables.items():
        shifted = m == "modNonlinHBV"
        res = {f"{i:g}": tech_sheet_residuals(derive_hbv_parameters(i, shifted), i) for i in (0.0, 1.1)}
        models[m] = {
            **tab.to_dict(),
            "units": _units(m),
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
    for m in ("NVEP", "modNVEP", "BoucWen"):
        if progress:
            print(f"fitting {m} ...", flush=True)
        tab, rmse = fit_table(m, ref, max_nfev=max_nfev, progress=progress)
        extra = ""
        if m == "BoucWen":
            extra = (f" n = {BW_FIXED['n']:g} and A = {BW_FIXED['A']:g} held fixed (Spencer 1997; A "
                     "is redundant with the scale of z); Spencer's control filter replaced by the "
                     "3 ms current lag; f0 = -k1*x0. Simulated with MRDamper stepping at 1 ms "
                     f"(backward Euler, sub-steps <= {BW_MAX_SUBSTEP_S:g} s), fitted on the "
                     "second cycle.")
        at_bound = _at_lower_bound(tab)
        if at_bound:
            extra += (f" Parameters at their lower bound 0 in some rows: {', '.join(at_bound)} "
                      "(the reference loops carry no information that needs them).")
        freqs = ", ".join(f"{f:g}" for f in FIT_LOOPS_HZ[m])
        models[m] = {
            **tab.to_dict(),
            "units": _units(m),
            "status": "provisional",
            "provenance": (
                "PROVISIONAL: scipy.optimize.least_squares (Eq. 3.18, plain squares) per current "
                "to reference force loops of the modNonlinHBV default table (10 mm amplitude, 1 ms "
                f"sampling, second cycle) at {freqs} Hz: 1 Hz is the thesis protocol (fit_rmse_N); "
                + ("the faster loops pin the post-yield slope to the sheet's high-speed damping "
                   "(the 1 Hz loop reaches only 63 mm/s). " if len(FIT_LOOPS_HZ[m]) > 1 else
                   "RMSE on the 6 and 15 Hz loops is extrapolation (see FIT_LOOPS_HZ). ")
                + "Table 3.1-style start at 0 A, warm start "
                "upward. To be replaced by the project's damper identification tool "
                "(components/damper_fit.py)." + extra
            ),
            "fit_rmse_N": rmse[LOOP_FREQUENCY_HZ],
            "fit_rmse_N_by_frequency_Hz": {f"{f:g}": v for f, v in rmse.items()},
            "fitted_to_frequencies_Hz": list(FIT_LOOPS_HZ[m]),
        }
    for m in models:
        tab = DamperTable.from_dict(models[m])  # validate what is written
        models[m]["current_A"] = tab.current_A.tolist()
    return {
        "format": DATA_FORMAT,
        "format_version": DATA_FORMAT_VERSION,
        "damper": "LORD RD-8041 (thesis Appendix B tech sheet, front-left corner)",
        "units": {"current_A": "A", "frequency_Hz": "Hz", "fit_rmse_N": "N"},
        "sign_convention": (
            "x_rel = Z_s - Z_us [m], v_rel = Zdot_s - Zdot_us [m/s], extension positive; F_d [N] "
            "positive when resisting extension. Tech-sheet rows mapped as printed: 'compression' "
            "rows = v_rel > 0, 'rebound' rows = v_rel < 0, forces unchanged "
            "(SHEET_TO_PROJECT_SIGN = +1, see components/damper_defaults.py)."
        ),
        "reference_loops": {"model": "modNonlinHBV", "frequency_Hz": LOOP_FREQUENCY_HZ,
                            "fit_frequencies_Hz": list(FIT_FREQUENCIES_HZ),
                            "amplitude_m": LOOP_AMPLITUDE_M, "dt_s": LOOP_DT_S,
                            "cycles_simulated": 2, "cycles_compared": 1},
        "current_rule": "parameters linear in current between the 0 A and 1.1 A tech-sheet fits",
        "tech_sheet": {f"{k:g}": {kk: (dict(vv) if isinstance(vv, Mapping) else vv)
                                  for kk, vv in v.items()} for k, v in TECH_SHEET.items()},
        "generated_by": {"code": "python -m components.damper_defaults",
                         "numpy": np.__version__, "scipy": scipy.__version__},
        "models": models,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Script entry: derive all default tables and write them with cosim.datafiles."""
    ap = argparse.ArgumentParser(prog="python -m components.damper_defaults",
                                 description="Derive the default RD-8041 damper tables.")
    ap.add_argument("--out", required=True, help="JSON file to write, e.g. cosim/data/damper_rd8041.json")
    ap.add_argument("--max-nfev", type=int, default=None, help="cap on least-squares evaluations per fit")
    args = ap.parse_args(argv)
    doc = build_damper_data(max_nfev=args.max_nfev, progress=True)
    from cosim.datafiles import save_damper_tables  # I/O lives in cosim/, imported at the edge

    save_damper_tables(args.out, doc)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
