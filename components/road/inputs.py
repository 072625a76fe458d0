"""Argument checks and array conventions shared by the road models (SI: s, m, m/s)."""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


def finite_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def positive_float(name: str, value: Any) -> float:
    v = finite_float(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def as_time(t: ArrayLike, name: str = "t") -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN/inf), got {t!r}")
    return arr


#: Exact types of a scalar time evaluated on the plain-float path (bool is excluded: not a time).
SCALAR_TIME_TYPES: frozenset[type] = frozenset((float, int, np.float64))


def scalar_time(t: Any) -> float | None:
    """``t`` as a finite Python float if it is a plain scalar time, else ``None``.

    ``None`` (array-like input, or a non-finite scalar) sends the caller down the array path,
    which also raises the error for a non-finite time.
    """
    if type(t) in SCALAR_TIME_TYPES:
        v = float(t)
        if math.isfinite(v):
            return v
    return None


def out_array(arr: np.ndarray) -> np.ndarray:
    """0-d arrays become numpy scalars, everything else is returned as is."""
    return arr[()] if arr.ndim == 0 else arr


__all__ = ["SCALAR_TIME_TYPES", "as_time", "finite_float", "out_array", "positive_float", "scalar_time"]
