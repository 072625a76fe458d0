"""Road profiles: thesis bumps (Eq. 8.1), ISO 8608 random roads and the full-car corner source.

All heights are road surface heights ``Z_r`` [m], positive up; all times [s]; distances [m];
speeds [m/s].  Every road object is a small frozen dataclass with the same duck-typed interface
(:class:`Road`):

* ``height(t)`` -> ``Z_r(t)`` [m],
* ``rate(t)``   -> ``dZ_r/dt(t)`` [m/s] (analytic, for wheel models that use ``Zdot_r``),

both vectorised over numpy arrays (a scalar in gives a numpy scalar out, an array in gives an
array of the same shape out).  The bumps and the flat road evaluate a plain scalar time (a
Python ``float``/``int`` or numpy ``float64``, as an FMU passes every step) with ``math`` on
floats instead of numpy on a 0-d array: the same operations in the same order, hence the same
values where numpy's float64 ``cos``/``sin`` round as the C library's do (numpy 2.4 here: the
same bits on 2.1 million points; ``tests/test_road_scalar.py`` checks scalar against array
evaluation bit for bit).  ``StepBump.height`` costs 0.45-0.48 us CPU per call instead of
9.5-9.6 us, ``RoundBump.height`` 0.65 us instead of 33-35 us, in two runs of
``python benchmarks/quarter_car_step.py --hot-only``.  Spatial profiles
(:class:`ISO8608Profile`) have ``height_at_distance(s)`` and ``slope_at_distance(s)``
instead; :class:`ProfileAtSpeed` drives
one at a constant speed and then has all four methods.

Thesis bumps (Section 8.2)
--------------------------
Eq. 8.1 (its case conditions are garbled as printed; the evident intent is implemented)::

    Z_r(t) = 0                                          t <  t_b
           = A/2 * (1 - cos(pi * (t - t_b) / t_e))       t_b <= t < t_b + t_e
           = A                                          t >= t_b + t_e

with ``t_b = 0.4 s``.  The thesis gives the rise time ``t_e = 0.02 s`` at 90 km/h (25 m/s) and
``t_e = 0.037 s`` at 30 mph (13.4112 m/s).  Both are the time to cover a fixed rise length
``L_e = 0.5 m`` (25 m/s x 0.02 s = 0.5 m exactly; 0.5 m / 13.4112 m/s = 0.03728 s, which the
thesis quotes sampled at its 1 ms step as 0.037 s), so the speed-dependent rule implemented by
:func:`rise_time_for_speed` is ``t_e = L_e / V`` with ``L_e = RISE_LENGTH_M = 0.5 m``.

The round bump is "the subtraction of two separate profiles", the second starting at
0.438 s instead of 0.4 s (at 30 mph): ``Z_r = step(t) - step(t - d)`` with the fall delay
``d = 0.038 s`` (:data:`ROUND_BUMP_FALL_DELAY_S`).  For other speeds :meth:`RoundBump.for_speed`
keeps the delay's *length* fixed, ``d = 0.038 s x 13.4112 m/s = 0.5096 m`` over ``V``.

Rear axle (Section 8.2): the rear wheels see the front profile delayed by ``wheelbase / V``
(:func:`rear_axle_delay_s`, :class:`FullCarRoad`).

ISO 8608 (docs/models.md §6)
-------------------------
One-sided displacement PSD ``G_d(n) = G_d(n_0) (n / n_0)^(-w)``, ``n_0 = 0.1 cycles/m``,
``w = 2``, class geometric means ``G_d(n_0) = 16e-6 * 4**k m^3`` for classes A..H
(k = 0..7; each class spans x2 / /2 around its mean -- the *means* are used, not the upper
limits some libraries use).  The profile is a sum of cosines with random phases: the band
``n_min .. n_max`` (default 0.01 .. 10 cycles/m) is cut into bins of width ``delta_n``; each
bin contributes one cosine whose variance equals the PSD integrated exactly over the bin, at a
frequency drawn uniformly inside the bin (so the profile does not repeat every
``1/delta_n`` metres), with a uniform random phase; all drawn from
``numpy.random.default_rng(seed)`` -- reproducible for a seed, different across seeds.
"""
from __future__ import annotations

import bisect
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "RISE_LENGTH_M",
    "THESIS_BUMP_HEIGHT_M",
    "THESIS_BUMP_START_S",
    "SPEED_30MPH_MPS",
    "SPEED_90KPH_MPS",
    "ROUND_BUMP_FALL_DELAY_S",
    "ROUND_BUMP_FALL_LENGTH_M",
    "ISO8608_CLASSES",
    "ISO8608_N0_CPM",
    "CORNER_ORDER",
    "Road",
    "FlatRoad",
    "StepBump",
    "RoundBump",
    "ISO8608Profile",
    "ProfileAtSpeed",
    "FullCarRoad",
    "rise_time_for_speed",
    "rear_axle_delay_s",
    "iso8608_gd_n0",
    "iso8608_psd",
    "iso8608_road",
    "road_from_dict",
]

#: Bump rise length L_e [m]: t_e = L_e / V reproduces 0.02 s at 25 m/s and 0.037 s at 30 mph.
RISE_LENGTH_M: float = 0.5
#: Thesis bump height A [m] (Section 8.2, Fig. 8.1).
THESIS_BUMP_HEIGHT_M: float = 0.02
#: Thesis bump onset t_b [s] (Section 8.2).
THESIS_BUMP_START_S: float = 0.4
#: 30 mph in m/s, as the thesis uses it (Section 8.2).
SPEED_30MPH_MPS: float = 13.4112
#: 90 km/h in m/s.
SPEED_90KPH_MPS: float = 25.0
#: Round bump: second (subtracted) step starts this much later [s] (0.438 s - 0.4 s, at 30 mph).
ROUND_BUMP_FALL_DELAY_S: float = 0.038
#: The same delay as a length [m], used to scale it with speed: 0.038 s x 13.4112 m/s.
ROUND_BUMP_FALL_LENGTH_M: float = ROUND_BUMP_FALL_DELAY_S * SPEED_30MPH_MPS

#: ISO 8608 road classes in order; class k has geometric-mean G_d(n_0) = 16e-6 * 4**k m^3.
ISO8608_CLASSES: tuple[str, ...] = ("A", "B", "C", "D", "E", "F", "G", "H")
#: ISO 8608 reference spatial frequency n_0 [cycles/m].
ISO8608_N0_CPM: float = 0.1

#: Corner order of :meth:`FullCarRoad.corner_heights`: front-left, front-right, rear-left, rear-right.
CORNER_ORDER: tuple[str, ...] = ("FL", "FR", "RL", "RR")

_TWO_PI = 2.0 * math.pi
#: Work-array budget (number of float64 elements) for the chunked sum of cosines.
_CHUNK_ELEMENTS = 1_000_000
#: 1-D distance arrays at least this long and uniform to _UNIFORM_TOL_M use the fast grid path.
_UNIFORM_MIN_SAMPLES = 64
_UNIFORM_TOL_M = 1e-9


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------
def _finite_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _positive_float(name: str, value: Any) -> float:
    v = _finite_float(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v


def _as_time(t: ArrayLike, name: str = "t") -> np.ndarray:
    arr = np.asarray(t, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN/inf), got {t!r}")
    return arr


#: Exact types of a scalar time evaluated on the plain-float path (bool is excluded: not a time).
_SCALAR_TIME_TYPES: frozenset[type] = frozenset((float, int, np.float64))


def _scalar_time(t: Any) -> float | None:
    """``t`` as a finite Python float if it is a plain scalar time, else ``None``.

    ``None`` (array-like input, or a non-finite scalar) sends the caller down the array path,
    which also raises the error for a non-finite time.
    """
    if type(t) in _SCALAR_TIME_TYPES:
        v = float(t)
        if math.isfinite(v):
            return v
    return None


def _step_height(height_m: float, start_s: float, rise_time_s: float, t: float) -> float:
    """Eq. 8.1 at one time ``t`` [s] in plain floats (the array path's operations, in order)."""
    tau = (t - start_s) / rise_time_s
    tau = 0.0 if tau < 0.0 else (1.0 if tau > 1.0 else tau)  # np.clip(tau, 0, 1)
    return 0.5 * height_m * (1.0 - math.cos(math.pi * tau))


def _step_rate(height_m: float, start_s: float, rise_time_s: float, t: float) -> float:
    """dZ_r/dt of Eq. 8.1 at one time ``t`` [s] in plain floats (0 outside the rise)."""
    tau = (t - start_s) / rise_time_s
    if 0.0 < tau < 1.0:
        return 0.5 * height_m * math.pi / rise_time_s * math.sin(math.pi * tau)
    return 0.0


def _out(arr: np.ndarray) -> np.ndarray:
    """0-d arrays become numpy scalars, everything else is returned as is."""
    return arr[()] if arr.ndim == 0 else arr


@runtime_checkable
class Road(Protocol):
    """What a time-domain road source provides (duck-typed)."""

    def height(self, t: ArrayLike) -> np.ndarray:
        """Road height Z_r(t) [m]."""
        ...

    def rate(self, t: ArrayLike) -> np.ndarray:
        """Road height rate dZ_r/dt(t) [m/s]."""
        ...


# --------------------------------------------------------------------------------------------
# thesis bumps
# --------------------------------------------------------------------------------------------
def rise_time_for_speed(speed_mps: float, rise_length_m: float = RISE_LENGTH_M) -> float:
    """Speed-dependent bump rise time t_e = L_e / V [s] (Section 8.2, see module docstring).

    ``rise_time_for_speed(25.0) == 0.02``; ``rise_time_for_speed(13.4112) = 0.03728`` (0.037 s
    in the thesis).
    """
    v = _positive_float("speed_mps", speed_mps)
    length = _positive_float("rise_length_m", rise_length_m)
    return length / v


def rear_axle_delay_s(wheelbase_m: float, speed_mps: float) -> float:
    """Time by which the rear axle follows the front over the same road point: L / V [s]."""
    return _positive_float("wheelbase_m", wheelbase_m) / _positive_float("speed_mps", speed_mps)


@dataclass(frozen=True)
class FlatRoad:
    """A flat road, Z_r = 0 m everywhere (the static-equilibrium case)."""

    def height(self, t: ArrayLike) -> np.ndarray:
        """Z_r(t) = 0 [m]."""
        if _scalar_time(t) is not None:
            return np.float64(0.0)
        return _out(np.zeros_like(_as_time(t)))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt = 0 [m/s]."""
        if _scalar_time(t) is not None:
            return np.float64(0.0)
        return _out(np.zeros_like(_as_time(t)))

    def height_at_distance(self, s: ArrayLike) -> np.ndarray:
        """Z_r(s) = 0 [m]."""
        return _out(np.zeros_like(_as_time(s, "s")))


@dataclass(frozen=True)
class StepBump:
    """Half-cosine step bump of Eq. 8.1.

    Parameters
    ----------
    height_m:
        Step height A [m] (any finite value; negative gives a step down). Thesis: 0.02 m.
    start_s:
        Onset time t_b [s]. Thesis: 0.4 s.
    rise_time_s:
        Rise time t_e [s], > 0. Thesis: 0.02 s at 25 m/s, 0.037 s at 30 mph; see
        :meth:`for_speed` for the speed-dependent rule t_e = L_e / V.
    """

    height_m: float = THESIS_BUMP_HEIGHT_M
    start_s: float = THESIS_BUMP_START_S
    rise_time_s: float = 0.02

    def __post_init__(self) -> None:
        object.__setattr__(self, "height_m", _finite_float("height_m", self.height_m))
        object.__setattr__(self, "start_s", _finite_float("start_s", self.start_s))
        object.__setattr__(self, "rise_time_s", _positive_float("rise_time_s", self.rise_time_s))

    @classmethod
    def for_speed(
        cls,
        speed_mps: float,
        height_m: float = THESIS_BUMP_HEIGHT_M,
        start_s: float = THESIS_BUMP_START_S,
        rise_length_m: float = RISE_LENGTH_M,
    ) -> "StepBump":
        """Step bump whose rise time follows the speed: t_e = rise_length_m / speed_mps."""
        return cls(height_m, start_s, rise_time_for_speed(speed_mps, rise_length_m))

    @property
    def end_s(self) -> float:
        """Time t_b + t_e [s] at which the profile reaches A."""
        return self.start_s + self.rise_time_s

    def _phase(self, t: np.ndarray) -> np.ndarray:
        return np.clip((t - self.start_s) / self.rise_time_s, 0.0, 1.0)

    def height(self, t: ArrayLike) -> np.ndarray:
        """Z_r(t) of Eq. 8.1 [m]."""
        ts = _scalar_time(t)
        if ts is not None:
            return np.float64(_step_height(self.height_m, self.start_s, self.rise_time_s, ts))
        tau = self._phase(_as_time(t))
        return _out(0.5 * self.height_m * (1.0 - np.cos(np.pi * tau)))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt [m/s]: A/2 * pi/t_e * sin(pi (t - t_b)/t_e) during the rise, 0 elsewhere."""
        ts = _scalar_time(t)
        if ts is not None:
            return np.float64(_step_rate(self.height_m, self.start_s, self.rise_time_s, ts))
        tt = _as_time(t)
        tau = (tt - self.start_s) / self.rise_time_s
        inside = (tau > 0.0) & (tau < 1.0)
        r = np.where(
            inside,
            0.5 * self.height_m * np.pi / self.rise_time_s * np.sin(np.pi * np.clip(tau, 0.0, 1.0)),
            0.0,
        )
        return _out(r)


@dataclass(frozen=True)
class RoundBump:
    """Round bump of Section 8.2: ``StepBump(t) - StepBump(t - fall_delay_s)``.

    The profile rises as Eq. 8.1 from ``start_s``, holds A for ``fall_delay_s - rise_time_s``
    and falls back with the mirrored half cosine, ending at ``start_s + fall_delay_s +
    rise_time_s``.  ``fall_delay_s`` must be >= ``rise_time_s`` so the crest reaches A.
    Thesis (30 mph): start 0.4 s, second step at 0.438 s -> ``fall_delay_s = 0.038``.
    """

    height_m: float = THESIS_BUMP_HEIGHT_M
    start_s: float = THESIS_BUMP_START_S
    rise_time_s: float = 0.037
    fall_delay_s: float = ROUND_BUMP_FALL_DELAY_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "height_m", _finite_float("height_m", self.height_m))
        object.__setattr__(self, "start_s", _finite_float("start_s", self.start_s))
        object.__setattr__(self, "rise_time_s", _positive_float("rise_time_s", self.rise_time_s))
        object.__setattr__(self, "fall_delay_s", _positive_float("fall_delay_s", self.fall_delay_s))
        if self.fall_delay_s < self.rise_time_s:
            raise ValueError(
                f"fall_delay_s ({self.fall_delay_s} s) must be >= rise_time_s "
                f"({self.rise_time_s} s) so that the round bump reaches its height"
            )

    @classmethod
    def for_speed(
        cls,
        speed_mps: float,
        height_m: float = THESIS_BUMP_HEIGHT_M,
        start_s: float = THESIS_BUMP_START_S,
        rise_length_m: float = RISE_LENGTH_M,
        fall_length_m: float = ROUND_BUMP_FALL_LENGTH_M,
    ) -> "RoundBump":
        """Round bump with rise time L_e / V and fall delay fall_length_m / V [s].

        ``fall_length_m`` defaults to 0.038 s x 13.4112 m/s (0.5096 m), the thesis's delay at
        30 mph, so ``for_speed(13.4112)`` has ``fall_delay_s = 0.038``.
        """
        v = _positive_float("speed_mps", speed_mps)
        return cls(
            height_m,
            start_s,
            rise_time_for_speed(v, rise_length_m),
            _positive_float("fall_length_m", fall_length_m) / v,
        )

    @property
    def _rise(self) -> StepBump:
        return StepBump(self.height_m, self.start_s, self.rise_time_s)

    @property
    def _fall(self) -> StepBump:
        return StepBump(self.height_m, self.start_s + self.fall_delay_s, self.rise_time_s)

    @property
    def end_s(self) -> float:
        """Time [s] after which the road is flat (0 m) again."""
        return self.start_s + self.fall_delay_s + self.rise_time_s

    def height(self, t: ArrayLike) -> np.ndarray:
        """Z_r(t) [m]: step(t) - step(t - fall_delay_s), both Eq. 8.1."""
        ts = _scalar_time(t)
        if ts is not None:
            a, t_b, t_e = self.height_m, self.start_s, self.rise_time_s
            return np.float64(_step_height(a, t_b, t_e, ts)
                              - _step_height(a, t_b + self.fall_delay_s, t_e, ts))
        tt = _as_time(t)
        return _out(np.asarray(self._rise.height(tt) - self._fall.height(tt)))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt [m/s]."""
        ts = _scalar_time(t)
        if ts is not None:
            a, t_b, t_e = self.height_m, self.start_s, self.rise_time_s
            return np.float64(_step_rate(a, t_b, t_e, ts)
                              - _step_rate(a, t_b + self.fall_delay_s, t_e, ts))
        tt = _as_time(t)
        return _out(np.asarray(self._rise.rate(tt) - self._fall.rate(tt)))


# --------------------------------------------------------------------------------------------
# ISO 8608
# --------------------------------------------------------------------------------------------
def _class_index(road_class: str) -> int:
    if not isinstance(road_class, str) or road_class.upper() not in ISO8608_CLASSES:
        raise ValueError(
            f"road_class must be one of {', '.join(ISO8608_CLASSES)} (ISO 8608), got {road_class!r}"
        )
    return ISO8608_CLASSES.index(road_class.upper())


def iso8608_gd_n0(road_class: str) -> float:
    """Geometric-mean displacement PSD G_d(n_0) [m^3] of an ISO 8608 class (A -> 16e-6 m^3)."""
    return 16e-6 * 4.0 ** _class_index(road_class)


def iso8608_psd(n_cpm: ArrayLike, road_class: str = "C", waviness: float = 2.0) -> np.ndarray:
    """ISO 8608 displacement PSD G_d(n) = G_d(n_0) (n/n_0)^(-w) [m^3], n in cycles/m (> 0)."""
    n = np.asarray(n_cpm, dtype=float)
    if not np.all(np.isfinite(n)) or np.any(n <= 0.0):
        raise ValueError("n_cpm must be finite and > 0 (spatial frequency in cycles/m)")
    w = _positive_float("waviness", waviness)
    return _out(iso8608_gd_n0(road_class) * (n / ISO8608_N0_CPM) ** (-w))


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
        n_min = _positive_float("n_min_cpm", self.n_min_cpm)
        n_max = _positive_float("n_max_cpm", self.n_max_cpm)
        dn = _positive_float("delta_n_cpm", self.delta_n_cpm)
        w = _positive_float("waviness", self.waviness)
        if n_max <= n_min:
            raise ValueError(f"n_max_cpm ({n_max}) must be > n_min_cpm ({n_min})")
        count = int(round((n_max - n_min) / dn))
        if count < 1:
            raise ValueError(
                f"delta_n_cpm ({dn}) must be smaller than the band n_max_cpm - n_min_cpm ({n_max - n_min})"
            )
        if count > 200_000:
            raise ValueError(f"delta_n_cpm ({dn}) gives {count} cosines; use at most 200000")
        gd = iso8608_gd_n0(self.road_class) if self.gd_n0_m3 is None else _positive_float(
            "gd_n0_m3", self.gd_n0_m3
        )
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
        return _out(self.gd_n0_m3 * (n / ISO8608_N0_CPM) ** (-self.waviness))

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
        return _out(self._cosine_sum(_as_time(s, "s"), derivative=False))

    def slope_at_distance(self, s: ArrayLike) -> np.ndarray:
        """dZ_r/ds [m/m] (analytic derivative of :meth:`height_at_distance`)."""
        return _out(self._cosine_sum(_as_time(s, "s"), derivative=True))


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
            raise ValueError(f"distance_m must be strictly increasing: distance_m[{i}] = {d[i]!r} <= "
                             f"distance_m[{i - 1}] = {d[i - 1]!r}")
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
        arr = _as_time(s, "s")
        if arr.size and float(np.max(arr)) > self._end_tol:
            raise ValueError(f"distance {float(np.max(arr))!r} m is past the end of the measured profile "
                             f"({self.end_m!r} m)")
        return arr

    def _segment(self, s: float) -> int:
        """Index j of the segment [d_j, d_j+1) holding the plain float s (-1 before the start)."""
        if not s <= self._end_tol:
            self._check(np.asarray(s))  # raises (past the end, or not finite)
        d = self._d_list
        return min(bisect.bisect_right(d, s) - 1, len(d) - 2)

    def height_at_distance(self, s: ArrayLike) -> np.ndarray:
        """Z_r(s) [m], linear between samples (first height held before the first sample)."""
        v = _scalar_time(s)
        if v is not None:  # plain-float path (the FMU's per-step call), np.interp's arithmetic
            j = self._segment(v)
            if j < 0:
                return self._z_list[0]
            d, z = self._d_list, self._z_list
            return (z[j + 1] - z[j]) / (d[j + 1] - d[j]) * (v - d[j]) + z[j]
        arr = self._check(s)
        return _out(np.interp(arr, self.distance_m, self.height_m))

    def slope_at_distance(self, s: ArrayLike) -> np.ndarray:
        """dZ_r/ds [m/m]: the slope of the segment ahead of s (0 before the first sample)."""
        v = _scalar_time(s)
        if v is not None:
            j = self._segment(v)
            return 0.0 if j < 0 else float(self._slopes[j])
        arr = self._check(s)
        i = np.clip(np.searchsorted(self.distance_m, arr, side="right") - 1, 0, len(self._slopes) - 1)
        return _out(np.where(arr < self.distance_m[0], 0.0, self._slopes[i]))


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
        object.__setattr__(self, "speed_mps", _positive_float("speed_mps", self.speed_mps))
        object.__setattr__(
            self, "start_distance_m", _finite_float("start_distance_m", self.start_distance_m)
        )

    def distance(self, t: ArrayLike) -> np.ndarray:
        """Distance travelled s(t) = s_0 + V t [m]."""
        return _out(self.start_distance_m + self.speed_mps * _as_time(t))

    def height(self, t: ArrayLike) -> np.ndarray:
        """Z_r(t) [m]."""
        v = _scalar_time(t)
        if v is not None and isinstance(self.profile, MeasuredProfile):  # plain floats, same arithmetic
            return self.profile.height_at_distance(self.start_distance_m + self.speed_mps * v)
        return self.profile.height_at_distance(self.distance(t))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt = V dZ_r/ds [m/s]."""
        v = _scalar_time(t)
        if v is not None and isinstance(self.profile, MeasuredProfile):
            return self.speed_mps * self.profile.slope_at_distance(self.start_distance_m + self.speed_mps * v)
        return _out(self.speed_mps * np.asarray(self.profile.slope_at_distance(self.distance(t))))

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


# --------------------------------------------------------------------------------------------
# full car
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class FullCarRoad:
    """Road heights under the four wheels of the full car (Section 8.2).

    The front wheels see the left/right track roads at time t; the rear wheels the same
    tracks delayed by ``wheelbase_m / speed_mps`` (:func:`rear_axle_delay_s`).  The thesis
    uses the same profile left and right (``right=None``).  Output order is
    :data:`CORNER_ORDER` = (FL, FR, RL, RR) along the last axis.
    """

    left: Any
    wheelbase_m: float
    speed_mps: float
    right: Any = None

    def __post_init__(self) -> None:
        for name in ("left", "right"):
            track = getattr(self, name)
            if track is None and name == "right":
                continue
            if not (callable(getattr(track, "height", None)) and callable(getattr(track, "rate", None))):
                raise TypeError(f"{name} must be a road with height(t) and rate(t)")
        object.__setattr__(self, "wheelbase_m", _positive_float("wheelbase_m", self.wheelbase_m))
        object.__setattr__(self, "speed_mps", _positive_float("speed_mps", self.speed_mps))

    @property
    def rear_delay_s(self) -> float:
        """Rear-axle delay L / V [s]."""
        return self.wheelbase_m / self.speed_mps

    def _corners(self, t: ArrayLike, method: str) -> np.ndarray:
        tt = _as_time(t)
        right = self.left if self.right is None else self.right
        tr = tt - self.rear_delay_s
        cols = [
            getattr(self.left, method)(tt),
            getattr(right, method)(tt),
            getattr(self.left, method)(tr),
            getattr(right, method)(tr),
        ]
        return np.stack([np.asarray(c, dtype=float) for c in cols], axis=-1)

    def corner_heights(self, t: ArrayLike) -> np.ndarray:
        """Z_r [m] at (FL, FR, RL, RR); shape ``np.shape(t) + (4,)``."""
        return self._corners(t, "height")

    def corner_rates(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt [m/s] at (FL, FR, RL, RR); shape ``np.shape(t) + (4,)``."""
        return self._corners(t, "rate")


# --------------------------------------------------------------------------------------------
# construction from plain data (scenario files, FMU parameters)
# --------------------------------------------------------------------------------------------
_ROAD_KEYS: dict[str, set[str]] = {
    "flat": set(),
    "step_bump": {"height_m", "start_s", "rise_time_s", "speed_mps", "rise_length_m"},
    "round_bump": {
        "height_m",
        "start_s",
        "rise_time_s",
        "fall_delay_s",
        "speed_mps",
        "rise_length_m",
        "fall_length_m",
    },
    "iso8608": {
        "road_class",
        "seed",
        "speed_mps",
        "start_distance_m",
        "n_min_cpm",
        "n_max_cpm",
        "delta_n_cpm",
        "waviness",
        "gd_n0_m3",
    },
}


def road_from_dict(spec: Mapping[str, Any]) -> Any:
    """Build a road from a plain mapping, e.g. from a scenario file or FMU parameters.

    ``{"type": "flat"}``;
    ``{"type": "step_bump", "height_m": 0.02, "start_s": 0.4, "rise_time_s": 0.02}`` or with
    ``"speed_mps"`` (and optional ``"rise_length_m"``) instead of ``"rise_time_s"``;
    ``{"type": "round_bump", ...}`` likewise (plus ``"fall_delay_s"`` or ``"fall_length_m"``);
    ``{"type": "iso8608", "road_class": "C", "seed": 0, "speed_mps": 25.0, ...}``.
    Unknown types or keys raise ``ValueError`` naming them.
    """
    if not isinstance(spec, Mapping):
        raise TypeError(f"road spec must be a mapping, got {type(spec).__name__}")
    kind = spec.get("type")
    if kind not in _ROAD_KEYS:
        raise ValueError(f"road spec 'type' must be one of {sorted(_ROAD_KEYS)}, got {kind!r}")
    params = {k: v for k, v in spec.items() if k != "type"}
    unknown = set(params) - _ROAD_KEYS[kind]
    if unknown:
        raise ValueError(
            f"unknown key(s) {sorted(unknown)} for road type {kind!r}; allowed: {sorted(_ROAD_KEYS[kind])}"
        )
    if kind == "flat":
        return FlatRoad()
    if kind == "iso8608":
        if "speed_mps" not in params:
            raise ValueError("road type 'iso8608' needs 'speed_mps' (m/s)")
        speed = params.pop("speed_mps")
        start = params.pop("start_distance_m", 0.0)
        return ProfileAtSpeed(ISO8608Profile(**params), speed, start)
    # bumps
    if "speed_mps" in params and ("rise_time_s" in params or "fall_delay_s" in params):
        raise ValueError(
            f"road type {kind!r}: give either 'speed_mps' (rise/fall from lengths) or "
            "'rise_time_s'/'fall_delay_s', not both"
        )
    cls = StepBump if kind == "step_bump" else RoundBump
    if "speed_mps" in params:
        speed = params.pop("speed_mps")
        return cls.for_speed(speed, **params)
    for key in ("rise_length_m", "fall_length_m"):
        if key in params:
            raise ValueError(f"road type {kind!r}: {key!r} needs 'speed_mps'")
    return cls(**params)
