"""Internal states of the modified Bouc–Wen damper along a sinusoidal test motion (for fitting).

Identification (thesis Section 3.4.2) evaluates the Spencer et al. (1997) model hundreds of
times along the same test motion, the first-order Fourier model of the measured displacement
(Section 3.4.1)::

    x(t) = a0 + a1 cos ωt + b1 sin ωt,   v(t) = ω (b1 cos ωt − a1 sin ωt)

The internal states ``(y, z)`` are advanced with the plant's scheme: backward-Euler sub-steps
whose residual is :func:`mr_cosim.components.damper.models.bouc_wen_be_residual` — the same function
:class:`mr_cosim.components.damper.mr_damper.MRDamper` solves — evaluated here on casadi symbols, with the
motion taken at each sub-step's end. The scalar implicit equation is solved on the Bouc–Wen
envelope ``|z| <= z_u`` by bisection followed by three clamped Newton steps (the plant uses
Brent's method on the same bracket: same root). Backward Euler is L-stable, so Spencer-scale
``β, γ`` (relaxation rates of ~10⁵ s⁻¹ at 15 Hz, 10 mm) cannot make it diverge, where the
explicit RK4 this module used before reached |z| = 98 mm against a 6.4 mm envelope.

Error control: :func:`integration_error_N` compares the force of ``m`` and ``2m`` sub-steps
per sample (first order: the error of the ``m`` run is about twice their difference);
:func:`choose_substeps` doubles ``m`` from the plant's sub-step until that estimate is below a
force tolerance. The fit (:mod:`mr_cosim.components.identification.damper_fit`) picks the sub-steps per test case,
re-checks them at the fitted parameters and reports failure if the tolerance is not met.

A fixed sub-step count keeps the simulated force a smooth function of the parameters, so the
least-squares solver's finite-difference Jacobians stay clean. The loop is compiled with casadi's
JIT (``compiler="shell"``) when a C compiler is available and falls back to casadi's virtual
machine otherwise.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from collections.abc import Mapping
from functools import lru_cache

import casadi as ca
import numpy as np

from mr_cosim.components.damper.models import bouc_wen_be_residual, bouc_wen_be_ydot_coefficients, bouc_wen_force
from mr_cosim.components.damper.table import param_names

__all__ = [
    "PLANT_SUBSTEP_S",
    "MAX_SUBSTEPS",
    "simulate_bouc_wen_states",
    "integration_error_N",
    "choose_substeps",
    "substeps_for",
]

#: The plant's largest backward-Euler sub-step [s] (``mr_damper.BW_MAX_SUBSTEP_S``): the
#: coarsest sub-step the fitting simulation starts its error control from.
PLANT_SUBSTEP_S: float = 2.5e-4
#: Most sub-steps per sample interval :func:`choose_substeps` tries.
MAX_SUBSTEPS: int = 256
_BISECTIONS = 20  # bracket 2 z_u / 2^20 ~ 1e-8 m at z_u = 6 mm, then Newton steps
_NAMES = param_names("BoucWen")


@lru_cache(maxsize=4)
def _substep(n_exp: float) -> ca.Function:
    """``(s[2], u = [t_end, h], p[10], q = [a0, a1, b1, ω]) -> s after one BE sub-step h``."""
    s = ca.SX.sym("s", 2)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", len(_NAMES))
    q = ca.SX.sym("q", 4)
    pd = {n: (n_exp if n == "n" else p[k]) for k, n in enumerate(_NAMES)}
    z_u = (pd["A"] / (pd["beta"] + pd["gamma"])) ** (1.0 / n_exp)
    h = u[1]
    wt = q[3] * u[0]
    c, sn = ca.cos(wt), ca.sin(wt)
    x = q[0] + q[1] * c + q[2] * sn
    v = q[3] * (q[2] * c - q[1] * sn)
    y = s[0]
    gain, base = bouc_wen_be_ydot_coefficients(x, v, y, pd, h)
    z0 = ca.fmin(ca.fmax(s[1], -z_u), z_u)
    zz = ca.SX.sym("zz")
    g_zz = bouc_wen_be_residual(zz, z0, v, gain, base, pd, h, abs_fn=ca.fabs)
    dg_zz = ca.jacobian(g_zz, zz)

    def g(z1: ca.SX) -> ca.SX:
        return ca.substitute(g_zz, zz, z1)

    lo, hi = -z_u, z_u
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        up = g(mid) > 0.0
        hi = ca.if_else(up, mid, hi)
        lo = ca.if_else(up, lo, mid)
    z1 = 0.5 * (lo + hi)
    for _ in range(3):  # Newton polish inside the final bracket (smooth in the parameters)
        gv, dgv = ca.substitute([g_zz, dg_zz], [zz], [z1])
        z1 = ca.fmin(ca.fmax(z1 - gv / dgv, lo), hi)
    st = ca.vertcat(y + h * (gain * z1 + base), z1)
    try:
        jit_opts = {"flags": ["-O1"], "directory": os.path.join(tempfile.gettempdir(), "")}
        return ca.Function("bw_be", [s, u, p, q], [st], {"jit": True, "compiler": "shell", "jit_options": jit_opts})
    except RuntimeError as exc:  # no C compiler: casadi's virtual machine is exact, just slower
        warnings.warn(
            f"Bouc-Wen fitting: casadi JIT unavailable ({str(exc).splitlines()[0]}); using the interpreter",
            RuntimeWarning,
            stacklevel=3,
        )
        return ca.Function("bw_be", [s, u, p, q], [st])


@lru_cache(maxsize=64)
def _loop(n_exp: float, n_substeps: int) -> ca.Function:
    return _substep(n_exp).mapaccum("bw_be_loop", n_substeps)


def substeps_for(dt_s: float, max_substep_s: float = PLANT_SUBSTEP_S) -> int:
    """Sub-steps per sample interval ``dt_s`` [s] so that each is at most ``max_substep_s``."""
    return max(1, math.ceil(dt_s / max_substep_s - 1e-9))


def simulate_bouc_wen_states(
    params: Mapping[str, float],
    t_s: np.ndarray,
    fourier: tuple[float, float, float, float],
    *,
    warmup_periods: int = 1,
    substeps: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Bouc–Wen internal states ``(y, z)`` [m] at the sample times ``t_s`` [s].

    Args:
        params: all Bouc–Wen parameters (``c0, c1, k0, k1, f0, alpha, gamma, beta, A, n``).
        t_s: strictly increasing sample times [s].
        fourier: ``(a0 [m], a1 [m], b1 [m], ω [rad/s])`` of the motion (Section 3.4.1).
        warmup_periods: whole periods integrated before ``t_s[0]`` (at the mean sample
            interval), starting from ``y = x``, ``z = 0``, so the states are on the periodic
            orbit at the first sample.
        substeps: backward-Euler sub-steps per sample interval; default: the plant's sub-step
            (:data:`PLANT_SUBSTEP_S`).

    Raises:
        ValueError: naming ``params``/``t_s``/``substeps``/``fourier`` on bad input, or when the
            integration becomes non-finite.
    """
    missing = [n for n in _NAMES if n not in params]
    if missing:
        raise ValueError(f"params: missing Bouc-Wen parameters {missing}")
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0.0):
        raise ValueError("t_s: expected a strictly increasing 1-D array of at least 2 times")
    a0, a1, b1, omega = (float(c) for c in fourier)
    if not omega > 0.0:
        raise ValueError(f"fourier: ω must be > 0 rad/s, got {omega}")
    dt_mean = (t[-1] - t[0]) / (t.size - 1)
    m = substeps_for(dt_mean) if substeps is None else int(substeps)
    if m < 1:
        raise ValueError(f"substeps: expected an integer >= 1, got {substeps}")
    bad = [n for n in ("A", "beta", "gamma") if not float(params[n]) >= 0.0]
    if bad or not float(params["beta"]) + float(params["gamma"]) > 0.0:
        raise ValueError(
            f"params: Bouc-Wen needs A, beta, gamma >= 0 and beta + gamma > 0, got "
            f"{ {n: float(params[n]) for n in ('A', 'beta', 'gamma')} }"
        )
    n_warm = int(np.ceil(warmup_periods * 2.0 * np.pi / omega / dt_mean - 1e-9)) if warmup_periods > 0 else 0
    grid = np.concatenate([t[0] - dt_mean * np.arange(n_warm, 0, -1), t])
    dts = np.diff(grid)
    frac = np.arange(1, m + 1) / m
    t_end = (grid[:-1, None] + dts[:, None] * frac[None, :]).ravel()
    u = np.vstack([t_end, np.repeat(dts / m, m)])
    pvec = np.array([float(params[n]) for n in _NAMES])
    x_start = a0 + a1 * np.cos(omega * grid[0]) + b1 * np.sin(omega * grid[0])
    loop = _loop(float(params["n"]), int(u.shape[1]))
    states = np.asarray(loop([x_start, 0.0], u, pvec, np.array([a0, a1, b1, omega])))[:, m - 1 :: m]
    if not np.all(np.isfinite(states)):
        raise ValueError("params: Bouc-Wen states became non-finite")
    at_grid = np.concatenate([np.array([[x_start], [0.0]]), states], axis=1)
    out = at_grid[:, n_warm:]
    return out[0], out[1]


def _force(
    params: Mapping[str, float], t: np.ndarray, fourier: tuple[float, float, float, float], substeps: int
) -> np.ndarray:
    a0, a1, b1, om = fourier
    x = a0 + a1 * np.cos(om * t) + b1 * np.sin(om * t)
    v = om * (b1 * np.cos(om * t) - a1 * np.sin(om * t))
    y, z = simulate_bouc_wen_states(params, t, fourier, substeps=substeps)
    return np.asarray(bouc_wen_force(x, v, y, z, params), dtype=float)


def integration_error_N(
    params: Mapping[str, float], t_s: np.ndarray, fourier: tuple[float, float, float, float], substeps: int
) -> float:
    """Estimated RMS force error [N] of the ``substeps`` run: ``2 RMS(F_m − F_2m)`` (first order)."""
    t = np.asarray(t_s, dtype=float)
    d = _force(params, t, fourier, substeps) - _force(params, t, fourier, 2 * int(substeps))
    return float(2.0 * np.sqrt(np.mean(d * d)))


def choose_substeps(
    params: Mapping[str, float],
    t_s: np.ndarray,
    fourier: tuple[float, float, float, float],
    tol_N: float,
    start: int | None = None,
) -> tuple[int, float]:
    """Fewest sub-steps (doubling from the plant's, or ``start``) whose :func:`integration_error_N`
    is at most ``tol_N`` [N]; returns ``(substeps, error_N)``. If :data:`MAX_SUBSTEPS` is not
    enough it returns that count and its (too large) error: the caller decides."""
    t = np.asarray(t_s, dtype=float)
    m = start if start is not None else substeps_for((t[-1] - t[0]) / (t.size - 1))
    while True:
        err = integration_error_N(params, t, fourier, m)
        if err <= tol_N or 2 * m > MAX_SUBSTEPS:
            return m, err
        m *= 2
