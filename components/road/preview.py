"""Road preview: what a look-ahead sensor hands the controller / NMPC at time t (Section 6.6).

The thesis feeds the controller the road profile "in advance of the values being fed to the
vehicle plant model"; the preview horizon has as many points as the prediction horizon
(Section 6.6.3), spaced at the prediction step (1 ms) or, for the dual-rate NMPC, at the
controller step (0.01 s per preview step, Section 8.4.2).

Convention (used everywhere in this project)
--------------------------------------------
``preview_heights(road, t, n_points, spacing_s)`` returns the ``n_points`` road heights

    Z_r(t + (k + first_index) * spacing_s),  k = 0 .. n_points - 1,

and ``first_index`` defaults to **1**: the *next* N heights, strictly ahead of the plant's
current input ``Z_r(t)`` (which the controller already has as a measurement).  The NMPC of
Eqs. 6.9-6.12 advances x_{k+1} = A_d x_k + ... + Gamma_d w_k from the road at samples
k .. k+N_p-1; it asks with ``first_index=0`` to get exactly those ZOH inputs.  Both are the
same sensor, just indexed differently; the choice is explicit in every call.

Distance-based preview (a sensor that samples the road every ``spacing_m`` metres ahead of the
axle) uses ``preview_heights_at_distance(profile, s, n_points, spacing_m)`` with the same index
convention.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "preview_offsets",
    "preview_times",
    "preview_heights",
    "preview_rates",
    "preview_heights_at_distance",
    "PreviewSampler",
]


def _check_count(n_points: Any) -> int:
    if isinstance(n_points, bool) or not isinstance(n_points, numbers.Integral) or n_points < 1:
        raise ValueError(f"n_points must be an integer >= 1, got {n_points!r}")
    return int(n_points)


def _check_first(first_index: Any) -> int:
    if isinstance(first_index, bool) or not isinstance(first_index, numbers.Integral) or first_index < 0:
        raise ValueError(f"first_index must be an integer >= 0, got {first_index!r}")
    return int(first_index)


def _check_spacing(name: str, spacing: Any) -> float:
    if isinstance(spacing, bool) or not isinstance(spacing, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {spacing!r}")
    v = float(spacing)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {spacing!r}")
    return v


def preview_offsets(n_points: int, spacing: float, first_index: int = 1) -> np.ndarray:
    """Offsets ``(k + first_index) * spacing`` for k = 0 .. n_points-1 (s or m, as ``spacing``)."""
    n = _check_count(n_points)
    d = _check_spacing("spacing", spacing)
    return (np.arange(n) + _check_first(first_index)) * d


def preview_times(t: ArrayLike, n_points: int, spacing_s: float, first_index: int = 1) -> np.ndarray:
    """Preview sample times [s]; shape ``np.shape(t) + (n_points,)``."""
    tt = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(tt)):
        raise ValueError(f"t must be finite, got {t!r}")
    return tt[..., None] + preview_offsets(n_points, spacing_s, first_index)


def preview_heights(road: Any, t: ArrayLike, n_points: int, spacing_s: float, first_index: int = 1) -> np.ndarray:
    """Road heights Z_r [m] at the preview times of :func:`preview_times` from any road with
    ``height(t)``; shape ``np.shape(t) + (n_points,)``."""
    if not callable(getattr(road, "height", None)):
        raise TypeError(f"road must provide height(t), got {type(road).__name__}")
    return np.asarray(road.height(preview_times(t, n_points, spacing_s, first_index)), dtype=float)


def preview_rates(road: Any, t: ArrayLike, n_points: int, spacing_s: float, first_index: int = 1) -> np.ndarray:
    """Road height rates dZ_r/dt [m/s] at the preview times (for Zdot_r-driven wheel models)."""
    if not callable(getattr(road, "rate", None)):
        raise TypeError(f"road must provide rate(t), got {type(road).__name__}")
    return np.asarray(road.rate(preview_times(t, n_points, spacing_s, first_index)), dtype=float)


def preview_heights_at_distance(
    profile: Any, s: ArrayLike, n_points: int, spacing_m: float, first_index: int = 1
) -> np.ndarray:
    """Heights Z_r [m] at distances ``s + (k + first_index) * spacing_m`` from any profile with
    ``height_at_distance(s)``; shape ``np.shape(s) + (n_points,)``."""
    if not callable(getattr(profile, "height_at_distance", None)):
        raise TypeError(f"profile must provide height_at_distance(s), got {type(profile).__name__}")
    ss = np.asarray(s, dtype=float)
    if not np.all(np.isfinite(ss)):
        raise ValueError(f"s must be finite, got {s!r}")
    return np.asarray(
        profile.height_at_distance(ss[..., None] + preview_offsets(n_points, spacing_m, first_index)),
        dtype=float,
    )


@dataclass(frozen=True, eq=False)
class PreviewSampler:
    """A configured preview sensor over a road: ``sampler(t)`` -> next ``n_points`` heights [m].

    ``spacing_s`` is the time between preview points (1 ms plant step, or 0.01 s for the
    dual-rate NMPC); ``first_index`` as in the module docstring (default 1 = strictly ahead).
    """

    road: Any
    n_points: int
    spacing_s: float
    first_index: int = 1

    def __post_init__(self) -> None:
        if not callable(getattr(self.road, "height", None)):
            raise TypeError(f"road must provide height(t), got {type(self.road).__name__}")
        _check_count(self.n_points)
        object.__setattr__(self, "spacing_s", _check_spacing("spacing_s", self.spacing_s))
        _check_first(self.first_index)

    @property
    def horizon_s(self) -> float:
        """Look-ahead of the farthest point [s]: (n_points - 1 + first_index) * spacing_s."""
        return (self.n_points - 1 + self.first_index) * self.spacing_s

    def times(self, t: ArrayLike) -> np.ndarray:
        """Preview sample times [s]."""
        return preview_times(t, self.n_points, self.spacing_s, self.first_index)

    def __call__(self, t: ArrayLike) -> np.ndarray:
        """Preview heights Z_r [m]; shape ``np.shape(t) + (n_points,)``."""
        return preview_heights(self.road, t, self.n_points, self.spacing_s, self.first_index)

    def rates(self, t: ArrayLike) -> np.ndarray:
        """Preview height rates dZ_r/dt [m/s]."""
        return preview_rates(self.road, t, self.n_points, self.spacing_s, self.first_index)
