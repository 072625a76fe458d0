"""A scalar time takes the plain-float path of the thesis bumps: same values as the array path.

The FMUs evaluate ``height``/``rate`` at one float time per step; those calls use ``math``
instead of numpy on a 0-d array and must give what the vectorised Eq. 8.1 gives. They agree to
rounding, not bit for bit on every machine: numpy's ``sin``/``cos`` may use SIMD kernels (e.g.
the AVX-512 ones, numpy issue #23523) that differ from libm's ``math.sin``/``math.cos`` by up to
a few ulp, so values are compared to ``ULPS`` ulp of the road's amplitude (the terms of Eq. 8.1
are at most the amplitude, or amplitude x angular rate for ``rate``).
"""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.road.profiles import FlatRoad, RoundBump, StepBump

#: Allowed difference between the math and numpy paths, in ulp of the road's amplitude: libm and
#: numpy's SIMD sin/cos are each within ~1 ulp of the true value; the products and sums of Eq. 8.1
#: add a few roundings more.
ULPS = 8

ROADS = {
    "step_30mph": StepBump.for_speed(13.4112),
    "step_90kph": StepBump.for_speed(25.0),
    "step_down": StepBump(-0.05, 0.1, 0.013),
    "round_30mph": RoundBump.for_speed(13.4112),
    "round_long": RoundBump(0.03, 0.25, 0.02, 0.5),
    "flat": FlatRoad(),
}


def _grid() -> np.ndarray:
    rng = np.random.default_rng(3)
    edges = [0.1, 0.113, 0.25, 0.27, 0.4, 0.4 + 0.5 / 13.4112, 0.42, 0.438, 0.75, 0.77]
    return np.concatenate([np.arange(-0.1, 1.2, 7e-4), rng.uniform(0.0, 1.0, 3000), edges])


@pytest.mark.parametrize("name", sorted(ROADS))
@pytest.mark.parametrize("method", ["height", "rate"])
def test_scalar_time_equals_array_evaluation_to_rounding(name: str, method: str) -> None:
    fn = getattr(ROADS[name], method)
    t = _grid()
    expected = fn(t)
    tol = ULPS * np.finfo(float).eps * max(float(np.max(np.abs(expected))), np.finfo(float).tiny)
    for kind in (float, np.float64):
        got = np.array([fn(kind(v)) for v in t.tolist()])
        bad = np.abs(got - expected) > tol
        assert not bad.any(), (kind, t[bad][:5], (got - expected)[bad][:5])
    assert abs(fn(1) - fn(np.array([1.0]))[0]) <= tol  # an int time
    value = fn(0.41)
    assert type(value) is np.float64  # a scalar in gives a numpy scalar out, as before


@pytest.mark.parametrize("name", sorted(ROADS))
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), np.float64("-inf")])
def test_non_finite_scalar_time_raises(name: str, bad: float) -> None:
    for method in ("height", "rate"):
        with pytest.raises(ValueError, match="t must be finite"):
            getattr(ROADS[name], method)(bad)
