"""The iterative master's bracketing fallback: regula falsi on a folded interface map."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from scipy.optimize import brentq

from mr_cosim.orchestrator.algorithms import iterative
from mr_cosim.orchestrator.algorithms.iterative import Iterative


def _scheme(g, max_iterations=30):  # noqa: ANN001
    """An Iterative whose sweep is the map ``g`` (no FMUs): what _bracket sees of a group."""
    it = object.__new__(Iterative)
    it.spec = SimpleNamespace(max_iterations=max_iterations)
    calls = []

    def sweep(x, t, restore):  # noqa: ANN001
        assert restore  # every bracketing sweep re-steps from the saved states
        calls.append(list(x))
        return g(x)

    it.sweep = sweep
    return it, calls


def _folded(x):  # noqa: ANN001
    """Damper force out for force in, the shape met on loam: a bump below the fixed point near
    127.4 N (local maximum of the residual) and a steep fall through it (slope -40)."""
    f = x[0]
    out = 128.0 + 10.0 * math.exp(-((f - 126.3) ** 2)) - 40.0 * (f - 127.3)
    return [out, 0.5 * x[1] + 1e-3 * f]  # a weakly coupled second value (a displacement)


SCALE = [1e-6 * 130.0 + 1e-9, 1e-9 + 1e-6 * 0.1]


def _scaled(x, hx):  # noqa: ANN001
    return max(abs(b - a) / c for a, b, c in zip(x, hx, SCALE))


def test_opposite_signs_in_the_history_bracket_the_fixed_point():
    it, calls = _scheme(_folded)
    history = [(x, _folded(x)) for x in ([125.2, 0.2], [127.9, 0.26])]  # residuals +, -
    sweeps, x, res, scaled = it._bracket(history, 0.0, SCALE)
    assert res <= 1.0 and sweeps == len(calls) <= 30
    assert _scaled(x, _folded(x)) == pytest.approx(res)
    root = brentq(lambda f: _folded([f, 0.0])[0] - f, 126.5, 128.5)
    assert x[0] == pytest.approx(root, abs=2.0 * SCALE[0])  # |out - in| <= scale, slope 41


def test_one_sign_searches_towards_the_output_first():
    it, calls = _scheme(_folded)
    history = [(x, _folded(x)) for x in ([124.0, 0.2], [125.0, 0.25], [125.5, 0.25])]  # all +
    assert all(hx[0] > x[0] for x, hx in history)
    sweeps, x, res, _ = it._bracket(history, 0.0, SCALE)
    assert res <= 1.0 and sweeps <= iterative.BRACKET_SEARCH + 30


def test_a_map_without_a_fixed_point_ends_unconverged():
    """A jump over the diagonal (out = in + 5 below 10, in - 5 above): a sign change but no root."""

    def jump(x):  # noqa: ANN001
        return [x[0] + (5.0 if x[0] < 10.0 else -5.0), x[1]]

    it, calls = _scheme(jump, max_iterations=20)
    history = [(x, jump(x)) for x in ([9.0, 0.0], [11.0, 0.0])]
    sweeps, x, res, _ = it._bracket(history, 0.0, [1e-6, 1e-6])
    assert res > 1.0 and math.isfinite(res)
    assert sweeps <= 20 + iterative.BRACKET_SEARCH
    assert abs(x[0] - 10.0) < 1e-3  # the iterates close in on the jump


def test_no_sign_change_within_the_search_gives_up():
    def drift(x):  # noqa: ANN001 - out = in + 1 everywhere: no fixed point
        return [x[0] + 1.0]

    it, calls = _scheme(drift)
    sweeps, x, res, _ = it._bracket([([0.0], [1.0])], 0.0, [1e-3])
    assert sweeps == iterative.BRACKET_SEARCH and res > 1.0
