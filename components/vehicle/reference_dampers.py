"""Continuous-time damper laws the monolithic reference integrates (:mod:`.reference`).

A law gives the damper force [N] (positive resisting extension, docs/models.md §1) from the
deflection [m], rate [m/s], effective current [A], acceleration sign and internal states, and
the rates of those internal states (Bouc–Wen ``y, z``; thesis Section 3.4.2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@runtime_checkable
class DamperLaw(Protocol):
    """A continuous-time damper law the reference can integrate.

    ``force(x, v, i_eff, accel_sign, internal)`` returns the force [N] (positive resisting
    extension) at deflection ``x`` [m], rate ``v`` [m/s], effective current ``i_eff`` [A],
    acceleration sign (+1/-1, used only when ``uses_accel_sign``) and internal states;
    ``internal_rate`` returns their time derivative.  ``uses_current`` says whether a
    current-lag state is needed.
    """

    n_internal: int
    uses_accel_sign: bool
    uses_current: bool

    def force(self, x: float, v: float, i_eff: float, accel_sign: float, internal: FloatArray) -> float: ...

    def internal_rate(self, x: float, v: float, i_eff: float, internal: FloatArray) -> FloatArray: ...


@dataclass(frozen=True)
class LinearDamper:
    """Linear viscous damper ``F_d = K_d v_rel`` [N] (Tables 8.1/8.2 "linear damping")."""

    K_d: float = 3035.0
    n_internal: int = 0
    uses_accel_sign: bool = False
    uses_current: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.K_d) and self.K_d >= 0.0):
            raise ValueError(f"LinearDamper.K_d must be a finite value >= 0 N s/m, got {self.K_d!r}")

    def force(self, x: float, v: float, i_eff: float, accel_sign: float, internal: FloatArray) -> float:
        return self.K_d * v

    def internal_rate(self, x: float, v: float, i_eff: float, internal: FloatArray) -> FloatArray:
        return np.empty(0)


@dataclass(frozen=True)
class CallableDamper:
    """Any smooth law ``f(x_rel [m], v_rel [m/s], i_eff [A]) -> F_d [N]``."""

    function: Callable[[float, float, float], float]
    uses_current: bool = True
    n_internal: int = 0
    uses_accel_sign: bool = False

    def force(self, x: float, v: float, i_eff: float, accel_sign: float, internal: FloatArray) -> float:
        return float(self.function(x, v, i_eff))

    def internal_rate(self, x: float, v: float, i_eff: float, internal: FloatArray) -> FloatArray:
        return np.empty(0)


class MRDamperLaw:
    """Adapter from :mod:`mr_cosim.components.damper.mr_damper` (model name + :class:`DamperTable`).

    Parameters are interpolated in the table at ``i_eff`` (``DamperTable.at_scalar``), the
    force of :func:`mr_cosim.components.damper.mr_damper.model_force` is saturated at ``f_max_N``
    (Section 6.6.1, 8896 N).  BoucWen carries internal states ``[y, z]`` [m] whose rates are
    :func:`mr_cosim.components.damper.mr_damper.bouc_wen_state_derivative`.
    """

    def __init__(self, model: str, table: Any, f_max_N: float = 8896.0) -> None:
        from mr_cosim.components.damper import mr_damper as mr

        if model not in mr.MODEL_NAMES:
            raise ValueError(f"model: expected one of {mr.MODEL_NAMES}, got {model!r}")
        if getattr(table, "model", None) != model:
            raise ValueError(f"table: holds {getattr(table, 'model', None)!r} parameters, model is {model!r}")
        if not (math.isfinite(f_max_N) and f_max_N > 0.0):
            raise ValueError(f"f_max_N must be a finite force > 0 N, got {f_max_N!r}")
        self.model = model
        self.table = table
        self.f_max_N = float(f_max_N)
        self._mr = mr
        self.n_internal = 2 if model == "BoucWen" else 0
        self.uses_accel_sign = model in mr.HYSTERETIC_SIGN_MODELS
        self.uses_current = True

    def force(self, x: float, v: float, i_eff: float, accel_sign: float, internal: FloatArray) -> float:
        p = self.table.at_scalar(float(i_eff))
        y, z = (float(internal[0]), float(internal[1])) if self.n_internal else (0.0, 0.0)
        f = float(self._mr.model_force(self.model, x, v, p, accel_sign=accel_sign, y=y, z=z))
        return min(max(f, -self.f_max_N), self.f_max_N)

    def forces(self, x: FloatArray, v: FloatArray, i_eff: FloatArray, accel_sign: FloatArray) -> FloatArray:
        """Vectorised :meth:`force` for several dampers without internal states."""
        p = self.table.at(np.asarray(i_eff, dtype=float))
        f = self._mr.model_force(self.model, np.asarray(x), np.asarray(v), p, accel_sign=np.asarray(accel_sign))
        return np.clip(np.asarray(f, dtype=float), -self.f_max_N, self.f_max_N)

    def internal_rate(self, x: float, v: float, i_eff: float, internal: FloatArray) -> FloatArray:
        if not self.n_internal:
            return np.empty(0)
        p = self.table.at_scalar(float(i_eff))
        ydot, zdot = self._mr.bouc_wen_state_derivative(x, v, float(internal[0]), float(internal[1]), p)
        return np.array([float(ydot), float(zdot)])


__all__ = ["CallableDamper", "DamperLaw", "LinearDamper", "MRDamperLaw"]
