"""Starting values of the damper-model fits (thesis Table 3.1) and the fits' bounds and scales.

(mod)NonlinHBV start from a graphical regression on the loop; NVEP/modNVEP/Bouc–Wen from a
NonlinHBV/modNonlinHBV parameter set by Table 3.1's rules (module docstring of
:mod:`mr_cosim.components.identification.damper_fit`).  SI units: m/s, N, N s/m, N/m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from mr_cosim.components.damper.table import MODEL_NAMES, PARAM_SPECS, param_names

if TYPE_CHECKING:
    from mr_cosim.components.identification.damper_fit import Kinematics

#: Bouc–Wen parameters held at Spencer et al. (1997) values during fitting (not jointly
#: identifiable with alpha, beta, gamma).
BOUC_WEN_FIXED: Mapping[str, float] = {"A": 301.0, "n": 2.0}
_BW_BETA_GAMMA0 = 3.63e6  # Spencer 1997: 363 cm^-2 [1/m^2]
_EPS_MIN, _EPS_MAX = 1e-6, 10.0  # Table 3.1 range [0 10] for eps_y, eps_c [m/s]


def hbv_graphical_start(kin: Kinematics, f_N: np.ndarray, shifted: bool) -> dict[str, float]:
    """Graphical (regression) estimates of the (mod)NonlinHBV parameters from one loop.

    See the module docstring. ``shifted`` adds ``c_i`` (the post-yield regression's common
    offset) and ``v_i = 0``.
    """
    return _graphical_start(kin.v_mps, kin.accel_sign, np.asarray(f_N, float), shifted)


def _graphical_start(v: np.ndarray, sgn: np.ndarray, f: np.ndarray, shifted: bool) -> dict[str, float]:
    """:func:`hbv_graphical_start` on sample arrays (one loop, or several loops stacked)."""
    vmax = float(np.max(np.abs(v)))
    post = np.abs(v) > 0.6 * vmax
    cols = [v[post], np.sign(v[post])] + ([np.ones(int(post.sum()))] if shifted else [])
    coef, *_ = np.linalg.lstsq(np.column_stack(cols), f[post], rcond=None)
    c_po, f_y = float(max(coef[0], 0.0)), float(max(coef[1], 0.0))
    c_i = float(coef[2]) if shifted else 0.0
    pre = np.abs(v) < 0.15 * vmax
    slopes, icpt = [], {}
    for s in (1.0, -1.0):
        m = pre & (sgn == s)
        if m.sum() >= 3:
            (k, b), *_ = np.linalg.lstsq(np.column_stack([v[m], np.ones(int(m.sum()))]), f[m] - c_i, rcond=None)
            slopes.append(k)
            icpt[s] = b
    c_pr = float(np.mean(slopes)) if slopes else 0.0
    c_pr = max(c_pr, 3.0 * c_po, f_y / max(0.1 * vmax, 1e-9), 1.0)
    v_0 = (icpt.get(-1.0, 0.0) - icpt.get(1.0, 0.0)) / (2.0 * c_pr) if len(icpt) == 2 else 0.0
    v_0 = float(min(max(v_0, 1e-3 * vmax), 0.5 * vmax))
    out = {"C_pr": c_pr, "C_po": c_po, "F_y": f_y, "V_0": v_0}
    if shifted:
        out.update(v_i=0.0, c_i=c_i)
    return out


def linear_start(v_mps: np.ndarray, f_N: np.ndarray) -> dict[str, float]:
    """Closed-form least-squares slope ``C_d = Σ F v / Σ v²`` [N s/m] of ``F = C_d v``, >= 0."""
    v = np.asarray(v_mps, float)
    f = np.asarray(f_N, float)
    vv = float(np.dot(v, v))
    if not vv > 0.0:
        raise ValueError("v_mps: the test has no velocity, the linear damping is unidentifiable")
    return {"C_d": max(float(np.dot(f, v)) / vv, 0.0)}


def starting_values(model: str, seed: Mapping[str, float], omega_rad_s: float) -> dict[str, float]:
    """Start of ``model``'s fit from a (mod)NonlinHBV parameter set ``seed`` (Table 3.1)."""
    if model in ("NonlinHBV", "modNonlinHBV"):
        out = {k: float(seed[k]) for k in ("C_pr", "C_po", "F_y", "V_0")}
        if model == "modNonlinHBV":
            out.update(v_i=float(seed.get("v_i", 0.0)), c_i=float(seed.get("c_i", 0.0)))
        return out
    if model in ("NVEP", "modNVEP"):
        v_y = max(float(seed["V_0"]), 1e-5)
        out = {
            "K_ve": 0.0,
            "C_ve": float(seed["C_pr"]),
            "v_y": v_y,
            "eps_y": v_y / 4.0,
            "F_c": float(seed["F_y"]),
            "eps_c": v_y / 4.0,
            "C_vi": float(seed["C_po"]),
        }
        if model == "modNVEP":
            out.update(v_i=0.0, c_i=0.0)
        return out
    if model == "BoucWen":
        z_env = math.sqrt(BOUC_WEN_FIXED["A"] / (2.0 * _BW_BETA_GAMMA0))
        return {
            "c0": max(float(seed["C_po"]), 1.0),
            "c1": float(seed["C_pr"]),
            "k0": 4690.0,
            "k1": 0.0,
            "f0": float(seed.get("c_i", 0.0)),
            "alpha": float(seed["F_y"]) / z_env,
            "gamma": _BW_BETA_GAMMA0,
            "beta": _BW_BETA_GAMMA0,
            **BOUC_WEN_FIXED,
        }
    if model == "Linear":
        return {"C_d": float(seed["C_po"])}
    raise ValueError(f"model: expected one of {MODEL_NAMES}, got {model!r}")


def free_names(model: str) -> tuple[str, ...]:
    """The parameters of ``model`` a fit identifies (Bouc–Wen's A and n are held)."""
    names = param_names(model)
    if model == "BoucWen":
        return tuple(n for n in names if n not in BOUC_WEN_FIXED)
    return names


def bounds_and_scale(
    model: str, names: Sequence[str], start: Mapping[str, float], vmax: float, fscale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds and typical magnitudes of the free parameters, from the test's peak velocity
    ``vmax`` [m/s] and peak force ``fscale`` [N]."""
    spec = {s.name: s for s in PARAM_SPECS[model]}
    lo, hi, sc = [], [], []
    for n in names:
        s = spec[n]
        low = s.lower if math.isfinite(s.lower) else -np.inf
        up = np.inf
        if n in ("eps_y", "eps_c"):
            low, up = _EPS_MIN, _EPS_MAX
        elif n == "v_i":
            low, up = -vmax, vmax
        elif n in ("c_i", "f0"):
            low, up = -10.0 * fscale, 10.0 * fscale
        elif n in ("gamma", "beta"):
            low = 0.0
        elif n == "C_pr":
            low = 1e-6
        elif n == "c0":
            low = 1e-6
        if s.unit == "m/s":
            typical = 0.1 * vmax
        elif s.unit == "N":
            typical = 0.1 * fscale
        elif s.unit == "N*s/m":
            typical = fscale / vmax
        elif s.unit == "N/m":
            typical = 0.1 * fscale / (vmax / 6.0)
        else:
            typical = 1.0
        lo.append(low)
        hi.append(up)
        sc.append(abs(start[n]) if start[n] != 0.0 else typical)
    return np.array(lo), np.array(hi), np.array(sc)


__all__ = ["BOUC_WEN_FIXED", "bounds_and_scale", "free_names", "hbv_graphical_start", "linear_start", "starting_values"]
