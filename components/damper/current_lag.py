"""First-order lag from commanded to effective MR-damper current (thesis Section 3.5).

The thesis models the damper's response time (about 15 ms, Lord Corporation 2009) with the
transfer function ``I_e(s) / I_cmd(s) = 1 / (tau s + 1)``, ``tau = 0.003 s``, so that the
effective current reaches 99 % of a step within ``5 tau`` (Fig. 3.8). Used in the plant and,
discretised the same way, in the NMPC prediction (Eqs. 6.13-6.14).

With the command held constant over a step (zero-order hold) the exact discretisation is::

    i_eff[k+1] = i_cmd + (i_eff[k] - i_cmd) * exp(-dt / tau)

which is exact for any ``dt``: one step of ``2 h`` equals two steps of ``h``.
The electrical energy of Eq. 8.2, ``E = int V I dt`` with ``V = 12 V``, is integrated exactly
along the same exponential.

All functions are elementwise and accept floats or numpy arrays; the ones marked "any
backend" also accept casadi symbols (the NMPC discretises the lag with them).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from mr_cosim.components.damper.backend import Backend, resolve_backend

__all__ = [
    "TAU_S",
    "CURRENT_MIN_A",
    "CURRENT_MAX_A",
    "SUPPLY_VOLTAGE_V",
    "CurrentClippedWarning",
    "lag_decay",
    "lag_step",
    "lag_derivative",
    "lag_mean_current",
    "lag_energy_J",
    "clip_current",
]

#: Time constant of the current lag [s] (thesis Section 3.5, Fig. 3.8).
TAU_S: float = 0.003
#: Lower / upper bound of the damper current [A] (thesis Section 6.3: 0 ... 1.1 A).
CURRENT_MIN_A: float = 0.0
CURRENT_MAX_A: float = 1.1
#: Supply voltage of the RD-8041 used for the energy of Eq. 8.2 [V].
SUPPLY_VOLTAGE_V: float = 12.0


class CurrentClippedWarning(UserWarning):
    """A commanded current outside the damper's bounds was clipped to them."""


def _check_tau_dt(tau_s: float, dt_s: Any) -> None:
    if type(tau_s) is float and type(dt_s) is float and 0.0 < tau_s < math.inf and 0.0 <= dt_s < math.inf:
        return  # the per-step case (two valid Python floats; NaN fails the comparisons)
    if not (isinstance(tau_s, (int, float)) and math.isfinite(tau_s) and tau_s > 0.0):
        raise ValueError(f"tau_s: expected a finite time constant > 0 s, got {tau_s!r}")
    if isinstance(dt_s, (int, float)):
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise ValueError(f"dt_s: expected a finite step >= 0 s, got {dt_s!r}")
        return
    dt_arr = np.asarray(dt_s, dtype=float)
    if not np.all(np.isfinite(dt_arr)) or np.any(dt_arr < 0.0):
        raise ValueError(f"dt_s: expected finite step(s) >= 0 s, got {dt_s!r}")


def lag_decay(dt_s: Any, tau_s: float = TAU_S) -> Any:
    """Exact ZOH decay factor ``exp(-dt / tau)`` of the lag over a step ``dt_s`` [s]."""
    _check_tau_dt(tau_s, dt_s)
    return np.exp(-np.asarray(dt_s, dtype=float) / tau_s)


def lag_step(i_eff_A: Any, i_cmd_A: Any, dt_s: Any, tau_s: float = TAU_S, xp: Backend | None = None) -> Any:
    """Effective current after one step ``dt_s`` [s] with ``i_cmd_A`` held (exact ZOH).

    ``i_eff[k+1] = i_cmd + (i_eff[k] - i_cmd) exp(-dt/tau)`` (Section 3.5). Any backend:
    ``i_eff_A``/``i_cmd_A`` may be casadi symbols (``dt_s`` and ``tau_s`` are numbers).
    """
    _check_tau_dt(tau_s, dt_s)
    if xp is None and type(i_eff_A) is float and type(i_cmd_A) is float:  # fast scalar path
        return i_cmd_A + (i_eff_A - i_cmd_A) * math.exp(-dt_s / tau_s)
    b = resolve_backend(xp, i_eff_A, i_cmd_A)
    decay = math.exp(-float(dt_s) / tau_s) if np.ndim(dt_s) == 0 else np.exp(-np.asarray(dt_s) / tau_s)
    if b.name == "numpy":
        i_eff = np.asarray(i_eff_A, dtype=float)
        i_cmd = np.asarray(i_cmd_A, dtype=float)
        out = i_cmd + (i_eff - i_cmd) * decay
        return float(out) if out.ndim == 0 else out
    return i_cmd_A + (i_eff_A - i_cmd_A) * decay


def lag_derivative(i_eff_A: Any, i_cmd_A: Any, tau_s: float = TAU_S) -> Any:
    """Continuous-time lag ``d i_eff / dt = (i_cmd - i_eff) / tau`` [A/s] (for ODE solvers).

    Any backend (plain arithmetic).
    """
    _check_tau_dt(tau_s, 0.0)
    return (i_cmd_A - i_eff_A) / tau_s


def lag_mean_current(i_eff_A: Any, i_cmd_A: Any, dt_s: float, tau_s: float = TAU_S) -> Any:
    """Exact mean of the effective current over a ZOH step, ``(1/dt) int_0^dt i_eff dt`` [A].

    ``int_0^dt i_eff = i_cmd dt + (i_eff0 - i_cmd) tau (1 - exp(-dt/tau))``. For ``dt = 0``
    returns ``i_eff_A``.
    """
    _check_tau_dt(tau_s, dt_s)
    dt = float(dt_s)
    if type(i_eff_A) is float and type(i_cmd_A) is float:  # fast scalar path
        if dt == 0.0:
            return i_eff_A
        x = dt / tau_s
        return i_cmd_A + (i_eff_A - i_cmd_A) * (-math.expm1(-x) / x)
    i_eff = np.asarray(i_eff_A, dtype=float)
    i_cmd = np.asarray(i_cmd_A, dtype=float)
    if dt == 0.0:
        out = i_eff
    else:
        # -expm1(-x)/x is the exact, cancellation-free (1 - e^-x)/x
        x = dt / tau_s
        out = i_cmd + (i_eff - i_cmd) * (-math.expm1(-x) / x)
    return float(out) if np.ndim(out) == 0 else out


def lag_energy_J(
    i_eff_A: Any, i_cmd_A: Any, dt_s: float, tau_s: float = TAU_S, voltage_V: float = SUPPLY_VOLTAGE_V
) -> Any:
    """Electrical energy ``V int |i_eff| dt`` [J] over one ZOH step (Eq. 8.2, exact).

    The current stays between ``i_eff`` and ``i_cmd`` along the exponential, so with both
    of one sign ``|mean|`` is the exact mean of ``|i|``; the damper bounds (>= 0 A) ensure it.
    """
    mean = lag_mean_current(i_eff_A, i_cmd_A, dt_s, tau_s)
    if type(mean) is float:
        return voltage_V * abs(mean) * float(dt_s)
    return voltage_V * np.abs(mean) * float(dt_s)


def clip_current(
    i_cmd_A: Any,
    i_min_A: float = CURRENT_MIN_A,
    i_max_A: float = CURRENT_MAX_A,
    *,
    warn: bool = False,
    name: str = "i_cmd",
) -> tuple[Any, bool]:
    """Clip a commanded current to ``[i_min_A, i_max_A]`` and report whether it was clipped.

    Returns ``(clipped, was_clipped)``. Non-finite input raises ``ValueError`` (naming
    ``name``); clipping is never silent: the flag is returned and, with ``warn=True``, a
    :class:`CurrentClippedWarning` is issued.
    """
    if not (-math.inf < i_min_A <= i_max_A < math.inf):  # finite, ordered (NaN fails)
        raise ValueError(f"current bounds: expected finite i_min_A <= i_max_A, got {i_min_A!r}, {i_max_A!r}")
    if type(i_cmd_A) is float and not warn:  # fast scalar path
        if not math.isfinite(i_cmd_A):
            raise ValueError(f"{name}: expected a finite current in A, got {i_cmd_A!r}")
        c = min(max(i_cmd_A, i_min_A), i_max_A)
        return c, c != i_cmd_A
    arr = np.asarray(i_cmd_A, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite current in A, got {i_cmd_A!r}")
    clipped = np.clip(arr, i_min_A, i_max_A)
    was = bool(np.any(clipped != arr))
    if was and warn:
        warnings.warn(
            f"{name}={i_cmd_A!r} A outside [{i_min_A}, {i_max_A}] A: clipped",
            CurrentClippedWarning,
            stacklevel=2,
        )
    return (float(clipped) if clipped.ndim == 0 else clipped), was
