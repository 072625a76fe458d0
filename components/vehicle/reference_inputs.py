"""The inputs of the monolithic reference (:mod:`.reference`): the road (heights and rates,
memoised per time, since the right-hand side and the event functions ask for the same time in
turn), the times where it is not smooth, and the commanded current, clipped to its bounds.
Units: s, m, m/s, A.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def road_functions(road: Any, n: int) -> tuple[Callable[[float], FloatArray], Callable[[float], FloatArray] | None]:
    """``(height(t) -> (n,), rate(t) -> (n,) | None)`` from a Road object or a callable."""
    if hasattr(road, "corner_heights"):  # mr_cosim.components.road.profiles.FullCarRoad
        h_fn = road.corner_heights
        r_fn = getattr(road, "corner_rates", None)
    elif hasattr(road, "height"):
        h_fn = road.height
        r_fn = getattr(road, "rate", None)
    elif callable(road):
        h_fn, r_fn = road, None
    else:
        raise TypeError(
            "road must be a callable t -> Z_r [m] or an object with "
            f".height(t) (and optionally .rate(t)); got {type(road).__name__}"
        )

    last_h: list[Any] = [None, None]

    def height(t: float) -> FloatArray:
        if last_h[0] != t:  # rhs and event functions query the same t in turn
            last_h[0] = t
            last_h[1] = np.broadcast_to(np.asarray(h_fn(t), dtype=float), (n,)).astype(float)
        return last_h[1]

    if r_fn is None:
        return height, None

    last_r: list[Any] = [None, None]

    def rate(t: float) -> FloatArray:
        if last_r[0] != t:
            last_r[0] = t
            last_r[1] = np.broadcast_to(np.asarray(r_fn(t), dtype=float), (n,)).astype(float)
        return last_r[1]

    return height, rate


def road_breakpoints(road: Any) -> tuple[float, ...]:
    """Times [s] where a thesis road profile is not smooth (restart points for the solver).

    Duck-typed on :mod:`mr_cosim.components.road.profiles`: a step bump (``start_s``, ``rise_time_s``) gives
    its start and end, a round bump (``fall_delay_s``) also the fall start and end, a
    :class:`mr_cosim.components.road.profiles.FullCarRoad` its tracks' times and the same delayed by
    ``rear_delay_s``.  Other roads give ``()``.
    """
    if hasattr(road, "left") and hasattr(road, "rear_delay_s"):
        tracks = [road.left] + ([road.right] if getattr(road, "right", None) is not None else [])
        times = {b for tr in tracks for b in road_breakpoints(tr)}
        return tuple(sorted(times | {b + float(road.rear_delay_s) for b in times}))
    start, rise = getattr(road, "start_s", None), getattr(road, "rise_time_s", None)
    if start is None or rise is None:
        return ()
    times = {float(start), float(start) + float(rise)}
    fall = getattr(road, "fall_delay_s", None)
    if fall is not None:
        times |= {float(start) + float(fall), float(start) + float(fall) + float(rise)}
    return tuple(sorted(times))


def clipped_command(value: Any, n: int, i_min: float, i_max: float, t: float) -> FloatArray:
    i = np.broadcast_to(np.asarray(value, dtype=float), (n,)).astype(float)
    if not np.all(np.isfinite(i)):
        raise ValueError(f"current: commanded current must be finite, got {i!r} at t={t} s")
    return np.clip(i, i_min, i_max)


def current_function(current: Any, n: int, i_min: float, i_max: float) -> Callable[[float], FloatArray]:
    if not callable(current):
        const = clipped_command(current, n, i_min, i_max, 0.0)
        return lambda t: const
    last: list[Any] = [None, None]

    def cmd(t: float) -> FloatArray:
        if last[0] != t:
            last[0] = t
            last[1] = clipped_command(current(t), n, i_min, i_max, t)
        return last[1]

    return cmd


__all__ = ["clipped_command", "current_function", "road_breakpoints", "road_functions"]
