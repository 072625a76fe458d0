"""Roads of time: thesis bumps (Eq. 8.1), the full-car corner source and ``road_from_dict``; the
spatial profiles (ISO 8608, measured) live in :mod:`mr_cosim.components.road.spatial` and are
re-exported here, so this module is the road catalogue.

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

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from mr_cosim.components.road.inputs import as_time, finite_float, out_array, positive_float, scalar_time
from mr_cosim.components.road.spatial import (
    ISO8608_CLASSES,
    ISO8608_N0_CPM,
    ISO8608Profile,
    MeasuredProfile,
    ProfileAtSpeed,
    iso8608_gd_n0,
    iso8608_psd,
    iso8608_road,
)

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
    "MeasuredProfile",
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


#: Corner order of :meth:`FullCarRoad.corner_heights`: front-left, front-right, rear-left, rear-right.
CORNER_ORDER: tuple[str, ...] = ("FL", "FR", "RL", "RR")


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------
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
    v = positive_float("speed_mps", speed_mps)
    length = positive_float("rise_length_m", rise_length_m)
    return length / v


def rear_axle_delay_s(wheelbase_m: float, speed_mps: float) -> float:
    """Time by which the rear axle follows the front over the same road point: L / V [s]."""
    return positive_float("wheelbase_m", wheelbase_m) / positive_float("speed_mps", speed_mps)


@dataclass(frozen=True)
class FlatRoad:
    """A flat road, Z_r = 0 m everywhere (the static-equilibrium case)."""

    def height(self, t: ArrayLike) -> np.ndarray:
        """Z_r(t) = 0 [m]."""
        if scalar_time(t) is not None:
            return np.float64(0.0)
        return out_array(np.zeros_like(as_time(t)))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt = 0 [m/s]."""
        if scalar_time(t) is not None:
            return np.float64(0.0)
        return out_array(np.zeros_like(as_time(t)))

    def height_at_distance(self, s: ArrayLike) -> np.ndarray:
        """Z_r(s) = 0 [m]."""
        return out_array(np.zeros_like(as_time(s, "s")))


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
        object.__setattr__(self, "height_m", finite_float("height_m", self.height_m))
        object.__setattr__(self, "start_s", finite_float("start_s", self.start_s))
        object.__setattr__(self, "rise_time_s", positive_float("rise_time_s", self.rise_time_s))

    @classmethod
    def for_speed(
        cls,
        speed_mps: float,
        height_m: float = THESIS_BUMP_HEIGHT_M,
        start_s: float = THESIS_BUMP_START_S,
        rise_length_m: float = RISE_LENGTH_M,
    ) -> StepBump:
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
        ts = scalar_time(t)
        if ts is not None:
            return np.float64(_step_height(self.height_m, self.start_s, self.rise_time_s, ts))
        tau = self._phase(as_time(t))
        return out_array(0.5 * self.height_m * (1.0 - np.cos(np.pi * tau)))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt [m/s]: A/2 * pi/t_e * sin(pi (t - t_b)/t_e) during the rise, 0 elsewhere."""
        ts = scalar_time(t)
        if ts is not None:
            return np.float64(_step_rate(self.height_m, self.start_s, self.rise_time_s, ts))
        tt = as_time(t)
        tau = (tt - self.start_s) / self.rise_time_s
        inside = (tau > 0.0) & (tau < 1.0)
        r = np.where(
            inside,
            0.5 * self.height_m * np.pi / self.rise_time_s * np.sin(np.pi * np.clip(tau, 0.0, 1.0)),
            0.0,
        )
        return out_array(r)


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
        object.__setattr__(self, "height_m", finite_float("height_m", self.height_m))
        object.__setattr__(self, "start_s", finite_float("start_s", self.start_s))
        object.__setattr__(self, "rise_time_s", positive_float("rise_time_s", self.rise_time_s))
        object.__setattr__(self, "fall_delay_s", positive_float("fall_delay_s", self.fall_delay_s))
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
    ) -> RoundBump:
        """Round bump with rise time L_e / V and fall delay fall_length_m / V [s].

        ``fall_length_m`` defaults to 0.038 s x 13.4112 m/s (0.5096 m), the thesis's delay at
        30 mph, so ``for_speed(13.4112)`` has ``fall_delay_s = 0.038``.
        """
        v = positive_float("speed_mps", speed_mps)
        return cls(
            height_m,
            start_s,
            rise_time_for_speed(v, rise_length_m),
            positive_float("fall_length_m", fall_length_m) / v,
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
        ts = scalar_time(t)
        if ts is not None:
            a, t_b, t_e = self.height_m, self.start_s, self.rise_time_s
            return np.float64(_step_height(a, t_b, t_e, ts) - _step_height(a, t_b + self.fall_delay_s, t_e, ts))
        tt = as_time(t)
        return out_array(np.asarray(self._rise.height(tt) - self._fall.height(tt)))

    def rate(self, t: ArrayLike) -> np.ndarray:
        """dZ_r/dt [m/s]."""
        ts = scalar_time(t)
        if ts is not None:
            a, t_b, t_e = self.height_m, self.start_s, self.rise_time_s
            return np.float64(_step_rate(a, t_b, t_e, ts) - _step_rate(a, t_b + self.fall_delay_s, t_e, ts))
        tt = as_time(t)
        return out_array(np.asarray(self._rise.rate(tt) - self._fall.rate(tt)))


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
        object.__setattr__(self, "wheelbase_m", positive_float("wheelbase_m", self.wheelbase_m))
        object.__setattr__(self, "speed_mps", positive_float("speed_mps", self.speed_mps))

    @property
    def rear_delay_s(self) -> float:
        """Rear-axle delay L / V [s]."""
        return self.wheelbase_m / self.speed_mps

    def _corners(self, t: ArrayLike, method: str) -> np.ndarray:
        tt = as_time(t)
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
