"""Spatial road profiles: seeded ISO 8608 random roads and measured distance–height profiles,
and driving either at a constant speed (docs/models.md §6).

A spatial profile has ``height_at_distance(s)`` [m] and ``slope_at_distance(s)`` [-] over the
travelled distance ``s`` [m]; :class:`ProfileAtSpeed` turns one into a road of time
(``height(t)``, ``rate(t)``, see :mod:`mr_cosim.components.road.profiles`).
"""

from __future__ import annotations

import bisect
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mr_cosim.components.road.inputs import as_time, finite_float, out_array, positive_float, scalar_time

#: ISO 8608 road classes in order; class k has geometric-mean G_d(n_0) = 16e-6 * 4**k m^3.
ISO8608_CLASSES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H")
#: ISO 8608 reference spatial frequency n_0 [cycles/m].
ISO8608_N0_CPM: float = 0.1


_TWO_PI = 2.0 * math.pi
#: Work-array budget (number of float64 elements) for the chunked sum of cosines.
_CHUNK_ELEMENTS = 1_000_000
#: 1-D distance arrays at least this long and uniform to _UNIFORM_TOL_M use the fast grid path.
_UNIFORM_MIN_SAMPLES = 64
_UNIFORM_TOL_M = 1e-9


# --------------------------------------------------------------------------------------------
# ISO 8608
# --------------------------------------------------------------------------------------------
def _class_index(road_class: str) -> int:
    if not isinstance(road_class, str) or road_class.upper() not in ISO8608_CLASSES:
        raise ValueError(f"road_class must be one of {', '.join(ISO8608_CLASSES)} (ISO 8608), got {road_class!r}")
    return ISO8608_CLASSES.index(road_class.upper())


def iso8608_gd_n0(road_class: str) -> float:
    """Geometric-mean displacement PSD G_d(n_0) [m^3] of an ISO 8608 class (A -> 16e-6 m^3)."""
    return 16e-6 * 4.0 ** _class_index(road_class)


def iso8608_psd(n_cpm: ArrayLike, road_class: str = "C", waviness: float = 2.0) -> np.ndarray:
    """ISO 8608 displacement PSD G_d(n) = G_d(n_0) (n/n_0)^(-w) [m^3], n in cycles/m (> 0)."""
    n = np.asarray(n_cpm, dtype=float)
    if not np.all(np.isfinite(n)) or np.any(n <= 0.0):
        raise ValueError("n_cpm must be finite and > 0 (spatial frequency in cycles/m)")
    w = positive_float("waviness", waviness)
    return out_array(iso8608_gd_n0(road_class) * (n / ISO8608_N0_CPM) ** (-w))


def _psd_bin_integral(n_lo: np.ndarray, n_hi: np.ndarray, gd_n0: float, w: float) -> np.ndarray:
    """Exact integral of G_d(n) over [n_lo, n_hi] [m^2]."""
    n0 = ISO8608_N0_CPM
    if abs(w - 1.0) < 1e-12:
        return gd_n0 * n0 * np.log(n_hi / n_lo)
    return gd_n0 * n0**w * (n_hi ** (1.0 - w) - n_lo ** (1.0 - w)) / (1.0 - w)


@dataclass(frozen=True, eq=False)
class ISO8608Profile:
    """Seeded ISO 8608 random road profile as a function of distance (docs/models.md §6).

    Parameters
    ----------
    road_class:
        "A" .. "H" (case-insensitive).
    seed:
        Non-negative integer for ``numpy.random.default_rng``.
    n_min_cpm, n_max_cpm:
        Spatial-frequency band [cycles/m] of the generated cosines (default 0.01 .. 10).
    delta_n_cpm:
        Bin width [cycles/m]; the profile has ``round((n_max - n_min)/delta_n)`` cosines.
    waviness:
        PSD exponent w (ISO 8608: 2).
    gd_n0_m3:
        Override of G_d(n_0) [m^3]; ``None`` uses the class geometric mean.

    The profile has zero mean over the band and variance ``int G_d dn`` over
    ``[n_min, n_max]`` (:attr:`variance_m2`).
    """

    road_class: str = "C"
    seed: int = 0
    n_min_cpm: float = 0.01
    n_max_cpm: float = 10.0
    delta_n_cpm: float = 0.005
    waviness: float = 2.0
    gd_n0_m3: float | None = None
    _n: np.ndarray = field(init=False, repr=False)
    _amp: np.ndarray = field(init=False, repr=False)
    _phase: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        _class_index(self.road_class)
        object.__setattr__(self, "road_class", self.road_class.upper())
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        n_min = positive_float("n_min_cpm", self.n_min_cpm)
        n_max = positive_float("n_max_cpm", self.n_max_cpm)
        dn = positive_float("delta_n_cpm", self.delta_n_cpm)
        w = positive_float("waviness", self.waviness)
        if n_max <= n_min:
            raise ValueError(f"n_max_cpm ({n_max}) must be > n_min_cpm ({n_min})")
        count = int(round((n_max - n_min) / dn))
        if count < 1:
            raise ValueError(
                f"delta_n_cpm ({dn}) must be smaller than the band n_max_cpm - n_min_cpm ({n_max - n_min})"
            )
        if count > 200_000:
            raise ValueError(f"delta_n_cpm ({dn}) gives {count} cosines; use at most 200000")
        gd = iso8608_gd_n0(self.road_class) if self.gd_n0_m3 is None else positive_float("gd_n0_m3", self.gd_n0_m3)
        edges = np.linspace(n_min, n_max, count + 1)
        rng = np.random.default_rng(int(self.seed))
        phase = rng.uniform(0.0, _TWO_PI, count)
        jitter = rng.uniform(0.0, 1.0, count)
        n = edges[:-1] + jitter * np.diff(edges)
        amp = np.sqrt(2.0 * _psd_bin_integral(edges[:-1], edges[1:], gd, w))
        object.__setattr__(self, "gd_n0_m3", gd)
        object.__setattr__(self, "_n", n)
        object.__setattr__(self, "_amp", amp)
        object.__setattr__(self, "_phase", phase)

    @property
    def n_components(self) -> int:
        """Number of cosines in the profile."""
        return int(self._n.size)

    @property
    def variance_m2(self) -> float:
        """Profile variance [m^2] = sum of a_k^2 / 2 = integral of G_d over the band."""
        return float(0.5 * np.sum(self._amp**2))

    @property
    def height_bound_m(self) -> float:
        """Upper bound of |Z_r| [m]: the sum of the cosine amplitudes."""
        return float(np.sum(self._amp))

    def psd(self, n_cpm: ArrayLike) -> np.ndarray:
        """The target PSD G_d(n) [m^3] of this profile."""
        n = np.asarray(n_cpm, dtype=float)
        if not np.all(np.isfinite(n)) or np.any(n <= 0.0):
            raise ValueError("n_cpm must be finite and > 0 (spatial frequency in cycles/m)")
        return out_array(self.gd_n0_m3 * (n / ISO8608_N0_CPM) ** (-self.waviness))

    def _cosine_sum(self, s: np.ndarray, derivative: bool) -> np.ndarray:
        """sum_k a_k cos(2 pi n_k s + phi_k) (or its s-derivative), vectorised over ``s``."""
        if s.ndim == 1 and s.size >= _UNIFORM_MIN_SAMPLES:
            spacing = (s[-1] - s[0]) / (s.size - 1)
            grid = s[0] + spacing * np.arange(s.size)
            if spacing != 0.0 and np.max(np.abs(s - grid)) <= _UNIFORM_TOL_M:
                return self._cosine_sum_uniform(float(s[0]), float(spacing), s.size, derivative)
        flat = s.ravel()
        out = np.empty_like(flat)
        omega = _TWO_PI * self._n
        weights = -self._amp * omega if derivative else self._amp
        step = max(1, _CHUNK_ELEMENTS // self._n.size)
        for i in range(0, flat.size, step):
            arg = np.multiply.outer(flat[i : i + step], omega)
            arg += self._phase
            out[i : i + step] = (np.sin(arg) if derivative else np.cos(arg)) @ weights
        return out.reshape(s.shape)

    def _cosine_sum_uniform(self, s0: float, ds: float, count: int, derivative: bool) -> np.ndarray:
        """Same sum on the uniform grid s_j = s0 + j ds, as a complex matrix product.

        With s_j = s_b + m ds (block start s_b, offset m < B):
        exp(i(w_k s_j + phi_k)) = exp(i w_k m ds) * exp(i(w_k s_b + phi_k)), so the whole grid
        is Re/Im of (B x K table) @ (K x blocks) -- one BLAS product instead of count x K cosines.
        """
        omega = _TWO_PI * self._n
        k = omega.size
        block = int(max(16, min(512, _CHUNK_ELEMENTS // max(k, 1))))
        n_blocks = -(-count // block)
        table = np.exp(1j * np.multiply.outer(np.arange(block) * ds, omega))  # (B, K)
        weights = self._amp * omega if derivative else self._amp
        out = np.empty(n_blocks * block)
        group = max(1, _CHUNK_ELEMENTS // max(k, 1))
        for g0 in range(0, n_blocks, group):
            starts = s0 + ds * block * np.arange(g0, min(n_blocks, g0 + group))
            rot = weights[:, None] * np.exp(1j * (np.multiply.outer(omega, starts) + self._phase[:, None]))
            prod = table @ rot  # (B, blocks in group)
            vals = -prod.imag if derivative else prod.real
            out[g0 * block : g0 * block + vals.size] = vals.T.ravel()
        return out[:count]

    def height_at_distance(self, s: ArrayLike) -> np.ndarray:
        """Z_r(s) = sum_k a_k cos(2 pi n_k s + phi_k) [m], s in m."""
        return out_array(self._cosine_sum(as_time(s, "s"), derivative=False))

    def slope_at_distance(self, s: ArrayLike) -> np.ndarray:
        """dZ_r/ds [m/m] (analytic derivative of :meth:`height_at_distance`)."""
        return out_array(self._cosine_sum(as_time(s, "s"), derivative=True))


@dataclass(frozen=True, eq=False)
class MeasuredProfile:
    """A measured distance-height road profile (profilometer record), linear between samples.

    ``distance_m`` strictly increasing [m], ``height_m`` [m] positive up, same length >= 2,
    finite.  Before the first sample the first height is held (a level run-up, e.g. for the rear
    axle behind the start); past the last sample :class:`ValueError` (the data end there).
    """

    distance_m: np.ndarray
    height_m: np.ndarray
    provenance: str = ""

    def __post_init__(self) -> None:
        d = np.array(self.distance_m, dtype=float).ravel()
        z = np.array(self.height_m, dtype=float).ravel()
        if d.shape != z.shape or d.size < 2:
            raise ValueError(f"distance_m and height_m must have the same length >= 2, got {d.size} and {z.size}")
        for name, arr in (("distance_m", d), ("height_m", z)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ValueError(f"{name}[{int(bad[0])}] is not finite ({arr[bad[0]]!r})")
        step = np.flatnonzero(np.diff(d) <= 0.0)
        if step.size:
            i = int(step[0]) + 1
            raise ValueError(
                f"distance_m must be strictly increasing: distance_m[{i}] = {d[i]!r} <= "
                f"distance_m[{i - 1}] = {d[i - 1]!r}"
            )
        d.flags.writeable = False
        z.flags.writeable = False
        object.__setattr__(self, "distance_m", d)
        object.__setattr__(self, "height_m", z)
        slopes = np.diff(z) / np.diff(d)
        slopes.flags.writeable = False
        object.__setattr__(self, "_slopes", slopes)
        object.__setattr__(self, "_d_list", d.tolist())
        object.__setattr__(self, "_z_list", z.tolist())
        object.__setattr__(self, "_end_tol", float(d[-1]) * (1.0 + 1e-12) + 1e-12)

    @property
    def end_m(self) -> float:
        """Distance of the last sample [m]."""
        return float(self.distance_m[-1])

    def _check(self, s: np.ndarray) -> np.ndarray:
        arr = as_time(s, "s")
        if arr.size and float(np.max(arr)) > self._end_tol:
            raise ValueError(
                f"distance {float(np.max(arr))!r} m is past the end of the measured profile ({self.end_m!r} m)"
            )
        return arr

    def _segment(self, s: float) -> int:
        """Index j of the segment [d_j, d_j+1) holding the plain float s (-1 before the start)."""
        if not s <= self._end_tol:
            self._check(np.asarray(s))  # raises (past the end, or not finite)
        d = self._d_list
        return min(bisect.bisect_right(d, s) - 1, len(d) - 2)

    def height_at_distance(self, s: ArrayLike) -> np.ndarray:
        """Z_r(s) [m], linear between samples (first height held before the first sample)."""
        v = scalar_time(s)
        if v is not None:  # plain-float path (the FMU's per-step call), np.interp's arithmetic
            j = self._segment(v)
            if j < 0:
                return self._z_list[0]
            d, z = self._d_list, self._z_list
            return (z[j + 1] - z[j]) / (d[j + 1] - d[j]) * (v - d[j]) + z[j]
        arr = self._check(s)
        return out_array(np.interp(arr, self.distance_m, self.height_m))

    def slope_at_distance(self, s: ArrayLike) -> np.ndarray:
        """dZ_r/ds [m/m]: the slope of the segment ahead of s (0 before the first sample)."""
        v = scalar_time(s)
        if v is not None:
            j = self._segment(v)
            return 0.0 if j < 0 else float(self._slopes[j])
        arr = self._check(s)
        i = np.clip(np.searchsorted(self.distance_m, arr, side="right") - 1, 0, len(self._slopes) - 1)
        return out_array(np.where(arr < self.distance_m[0], 0.0, self._slopes[i]))


@dataclass(frozen=True, eq=False)
class ProfileAtSpeed:
    """A spatial profile driven over at constant speed: Z_r(t) = z(s_0 + V t).

    ``profile`` is anything with ``height_at_distance(s)`` and ``slope_at_distance(s)``.
    """

    profile: Any
    speed_mps: float
    start_distance_m: float = 0.0

    def __post_init__(self) -> None:
        for attr in ("height_at_distance", "slope_at_distance"):
            if not callable(getattr(self.profile, attr, None)):
                raise TypeError(f"profile must provide {attr}(s), got {type(self.profile).__name__}")
        object.__setattr__(self, "speed_mps", positive_float("speed_mps", self.speed_mps))
        object.__setattr__(self, "start_distance_m", finite_float("start_distance_m", self.start_distance_m))

    def distance(self, t: ArrayLike) -> np.ndarray:
        """Distance travelled s(t) = s_0 + V t [m]."""
        return out_array(self.start_distance_m + self.speed_mps * as_time(t))

    def height(self, t: ArrayLike) -> np.ndarray:
        """Z_r(t) [m]."""
        v = scalar_time(t)
        if v is not None and isinstance(self.profile, MeasuredProfile):  # plain floats, same arithmetic
            return self.profile.height_at_distance(self.start_distance_m + self.speed_mps * v)
        return self.profile.height_at_distance(self.distance(t))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt = V dZ_r/ds [m/s]."""
        v = scalar_time(t)
        if v is not None and isinstance(self.profile, MeasuredProfile):
            return self.speed_mps * self.profile.slope_at_distance(self.start_distance_m + self.speed_mps * v)
        return out_array(self.speed_mps * np.asarray(self.profile.slope_at_distance(self.distance(t))))

    def height_at_distance(self, s: ArrayLike) -> np.ndarray:
        """Z_r(s) [m] of the underlying profile."""
        return self.profile.height_at_distance(s)

    def slope_at_distance(self, s: ArrayLike) -> np.ndarray:
        """dZ_r/ds [m/m] of the underlying profile."""
        return self.profile.slope_at_distance(s)


def iso8608_road(
    road_class: str,
    speed_mps: float,
    seed: int = 0,
    start_distance_m: float = 0.0,
    **profile_kwargs: Any,
) -> ProfileAtSpeed:
    """ISO 8608 road of a class driven at ``speed_mps``: ``ProfileAtSpeed(ISO8608Profile(...))``."""
    return ProfileAtSpeed(
        ISO8608Profile(road_class=road_class, seed=seed, **profile_kwargs), speed_mps, start_distance_m
    )


__all__ = [
    "ISO8608_CLASSES",
    "ISO8608_N0_CPM",
    "ISO8608Profile",
    "MeasuredProfile",
    "ProfileAtSpeed",
    "iso8608_gd_n0",
    "iso8608_psd",
    "iso8608_road",
]
