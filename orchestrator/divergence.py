"""Flag explicit (Jacobi / Gauss–Seidel) runs whose coupled signals grow without bound.

An explicit coupling is a discrete-time system of its own; with too long a macro step it can be
unstable although every FMU is stable (e.g. a stiff wheel on a soft tyre at 10 ms).  Its
signature is geometric growth of the oscillation amplitude.  The recorded coupled signals are
cut into ``WINDOWS`` equal windows; the peak-to-peak amplitude of each is taken, and a signal
diverges when each of the last ``GROWING`` windows exceeds the one before by ``GROWTH`` or
more and the last is the largest of all.  A bump that decays, a ramp (constant peak-to-peak)
or an excitation that rises linearly does not meet this; a doubling every eighth of the run
does.  Non-finite values are caught earlier, by the master's finite-output check.
"""

from __future__ import annotations

import numpy as np

WINDOWS = 8
GROWING = 3
GROWTH = 2.0


def window_amplitudes(x: np.ndarray, windows: int = WINDOWS) -> np.ndarray:
    """Peak-to-peak amplitude of ``x`` in ``windows`` consecutive equal windows."""
    n = len(x) // windows
    if n < 2:
        return np.zeros(0)
    w = np.asarray(x[: n * windows], dtype=float).reshape(windows, n)
    return w.max(axis=1) - w.min(axis=1)


def diverging(x: np.ndarray) -> tuple[bool, float]:
    """(does ``x`` grow geometrically at the end of the run, growth factor over the last windows)."""
    a = window_amplitudes(x)
    if len(a) < GROWING + 1 or not np.all(np.isfinite(a)):
        return False, 1.0
    last = a[-(GROWING + 1) :]
    if last[0] <= 0.0:
        return False, 1.0
    ratios = last[1:] / np.maximum(last[:-1], np.finfo(float).tiny)
    grows = bool(np.all(ratios >= GROWTH) and a[-1] >= a[:-1].max())
    return grows, float(last[-1] / last[0])


def detect_divergence(frame, signals: list[str]) -> dict | None:  # noqa: ANN001 - a pandas DataFrame
    """``None``, or which of ``signals`` (columns of ``frame``) diverge and how fast."""
    found = []
    for sig in signals:
        if sig not in frame.columns or frame[sig].dtype == object:
            continue
        grows, factor = diverging(frame[sig].to_numpy(dtype=float))
        if grows:
            found.append((factor, sig))
    if not found:
        return None
    found.sort(reverse=True)
    t = frame["time"].to_numpy()
    span = (t[-1] - t[0]) * GROWING / WINDOWS if len(t) > 1 else 0.0
    worst = found[0][1]
    x = frame[worst].to_numpy(dtype=float)
    rest = [s for _f, s in found[1:]]
    names = ", ".join(rest[:4]) + (f" (+{len(rest) - 4} more)" if len(rest) > 4 else "")
    return {
        "signals": [s for _f, s in found],
        "growth_factor": found[0][0],
        "over_s": span,
        "max_abs": float(np.max(np.abs(x))),
        "message": (
            f"coupled signal {worst} grows without bound (x{found[0][0]:.3g} in the last {span:.3g} s, "
            f"|max| {np.max(np.abs(x)):.3g}); also growing: {names}. The explicit coupling is unstable at "
            "this step: use a smaller step or algorithm 'iterative'"
            if len(found) > 1
            else f"coupled signal {worst} grows without bound (x{found[0][0]:.3g} in the last {span:.3g} s, "
            f"|max| {np.max(np.abs(x)):.3g}). The explicit coupling is unstable at this step: use a "
            "smaller step or algorithm 'iterative'"
        ),
    }
