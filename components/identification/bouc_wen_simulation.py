"""Internal states of the modified Bouc–Wen damper along a sinusoidal test motion (for fitting).

Identification (thesis Section 3.4.2) evaluates the Spencer et al. (1997) model hundreds of
times along the same test motion, the first-order Fourier model of the measured displacement
(Section 3.4.1)::

    x(t) = a0 + a1 cos ωt + b1 sin ωt,   v(t) = ω (b1 cos ωt − a1 sin ωt)

This module integrates the internal states ``(y, z)`` of
:func:`mr_cosim.components.damper.mr_damper.bouc_wen_state_derivative` — the project's single implementation of
the equations, evaluated on casadi symbols — with classical fixed-step RK4, ``substeps`` steps
per sample interval unrolled into one casadi function and looped over the samples with
``mapaccum``:

* a fixed step makes the simulated force a smooth function of the parameters, so
  finite-difference Jacobians in the least-squares solver are clean (an adaptive ODE solver's
  step selection would add noise of the order of its tolerance);
* with the default 10 sub-steps at 1 ms sampling (h = 0.1 ms) RK4 is stable for relaxation
  rates up to 2.78/h ≈ 2.8·10⁴ s⁻¹; the ``z`` relaxation rate is about
  ``2 (β + γ) |v − ẏ| |z|`` ≈ 3·10³ s⁻¹ for Spencer's parameters at 60 mm/s. Against an LSODA
  solution at rtol 1e-10 the states agree to ~1e-8 m (tested).

The loop is compiled with casadi's JIT (``compiler="shell"``, i.e. the system C compiler) when
one is available — about 10× faster — and falls back to casadi's virtual machine otherwise.

Pure numpy/casadi; no file I/O beyond casadi's own temporary JIT files (in the system temp
folder).
"""
from __future__ import annotations

import os
import tempfile
import warnings
from functools import lru_cache
from typing import Mapping

import casadi as ca
import numpy as np

from mr_cosim.components.damper.table import param_names
from mr_cosim.components.damper.mr_damper import bouc_wen_state_derivative

__all__ = ["DEFAULT_SUBSTEPS", "simulate_bouc_wen_states"]

#: RK4 steps per sample interval (see the module docstring).
DEFAULT_SUBSTEPS: int = 10
_NAMES = param_names("BoucWen")


@lru_cache(maxsize=8)
def _sample_step(substeps: int, n_exp: float) -> ca.Function:
    """``(s[2], u = [t_k, Δt_k], p[10], q = [a0, a1, b1, ω]) -> s after Δt_k`` (RK4 sub-steps).

    ``n_exp`` (Bouc–Wen exponent) is a numeric constant so the model's n = 2 path applies.
    """
    s = ca.SX.sym("s", 2)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", len(_NAMES))
    q = ca.SX.sym("q", 4)
    pd = {n: (n_exp if n == "n" else p[k]) for k, n in enumerate(_NAMES)}

    def rhs(t: ca.SX, st: ca.SX) -> ca.SX:
        wt = q[3] * t
        c, sn = ca.cos(wt), ca.sin(wt)
        x = q[0] + q[1] * c + q[2] * sn
        v = q[3] * (q[2] * c - q[1] * sn)
        ydot, zdot = bouc_wen_state_derivative(x, v, st[0], st[1], pd)
        return ca.vertcat(ydot, zdot)

    h = u[1] / substeps
    st = s
    for k in range(substeps):
        tk = u[0] + k * h
        k1 = rhs(tk, st)
        k2 = rhs(tk + 0.5 * h, st + 0.5 * h * k1)
        k3 = rhs(tk + 0.5 * h, st + 0.5 * h * k2)
        k4 = rhs(tk + h, st + h * k3)
        st = st + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    try:
        # temporary C/object files go to the system temp folder, not the caller's cwd
        jit_opts = {"flags": ["-O1"], "directory": os.path.join(tempfile.gettempdir(), "")}
        return ca.Function("bw_rk4", [s, u, p, q], [st],
                           {"jit": True, "compiler": "shell", "jit_options": jit_opts})
    except RuntimeError as exc:  # no C compiler: casadi's virtual machine is exact, just slower
        warnings.warn(f"Bouc-Wen fitting: casadi JIT unavailable ({str(exc).splitlines()[0]}); "
                      "using the interpreter", RuntimeWarning, stacklevel=3)
        return ca.Function("bw_rk4", [s, u, p, q], [st])


@lru_cache(maxsize=32)
def _loop(substeps: int, n_exp: float, n_samples: int) -> ca.Function:
    return _sample_step(substeps, n_exp).mapaccum("bw_rk4_loop", n_samples)


def simulate_bouc_wen_states(
    params: Mapping[str, float],
    t_s: np.ndarray,
    fourier: tuple[float, float, float, float],
    *,
    warmup_periods: int = 1,
    substeps: int = DEFAULT_SUBSTEPS,
) -> tuple[np.ndarray, np.ndarray]:
    """Bouc–Wen internal states ``(y, z)`` [m] at the sample times ``t_s`` [s].

    Args:
        params: all Bouc–Wen parameters (``c0, c1, k0, k1, f0, alpha, gamma, beta, A, n``).
        t_s: strictly increasing sample times [s].
        fourier: ``(a0 [m], a1 [m], b1 [m], ω [rad/s])`` of the motion (Section 3.4.1).
        warmup_periods: whole periods integrated before ``t_s[0]`` (at the mean sample
            interval), starting from ``y = x``, ``z = 0``, so the states are on the periodic
            orbit at the first sample.
        substeps: RK4 steps per sample interval.

    Raises:
        ValueError: naming ``params``/``t_s``/``substeps``/``fourier`` on bad input, or when the
            integration becomes non-finite (parameters too stiff for the step).
    """
    missing = [n for n in _NAMES if n not in params]
    if missing:
        raise ValueError(f"params: missing Bouc-Wen parameters {missing}")
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0.0):
        raise ValueError("t_s: expected a strictly increasing 1-D array of at least 2 times")
    if int(substeps) < 1:
        raise ValueError(f"substeps: expected an integer >= 1, got {substeps}")
    a0, a1, b1, omega = (float(c) for c in fourier)
    if not omega > 0.0:
        raise ValueError(f"fourier: ω must be > 0 rad/s, got {omega}")
    dt_mean = (t[-1] - t[0]) / (t.size - 1)
    n_warm = int(np.ceil(warmup_periods * 2.0 * np.pi / omega / dt_mean - 1e-9)) if warmup_periods > 0 else 0
    grid = np.concatenate([t[0] - dt_mean * np.arange(n_warm, 0, -1), t])
    u = np.vstack([grid[:-1], np.diff(grid)])
    pvec = np.array([float(params[n]) for n in _NAMES])
    x_start = a0 + a1 * np.cos(omega * grid[0]) + b1 * np.sin(omega * grid[0])
    loop = _loop(int(substeps), float(params["n"]), int(u.shape[1]))
    states = np.asarray(loop([x_start, 0.0], u, pvec, np.array([a0, a1, b1, omega])))
    if not np.all(np.isfinite(states)):
        raise ValueError("params: Bouc-Wen states became non-finite (too stiff for the RK4 step; "
                         "increase substeps)")
    at_grid = np.concatenate([np.array([[x_start], [0.0]]), states], axis=1)
    out = at_grid[:, n_warm:]
    return out[0], out[1]
