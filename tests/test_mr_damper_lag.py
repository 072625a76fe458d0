"""Current lag (Section 3.5), clipping, energy (Eq. 8.2)."""

from __future__ import annotations

import math
import warnings

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from mr_cosim.components.damper.current_lag import (
    TAU_S,
    CurrentClippedWarning,
    clip_current,
    lag_derivative,
    lag_energy_J,
    lag_mean_current,
    lag_step,
)
from mr_cosim.datafiles import default_mr_damper


def test_step_response_reaches_99_percent_in_five_tau() -> None:
    """1 A step: i_eff(5 tau) = 1 - e^-5 (= 99.33 %) exactly (Fig. 3.8)."""
    i = lag_step(0.0, 1.0, 5 * TAU_S)
    assert i == pytest.approx(1.0 - math.exp(-5.0), rel=1e-15)
    assert i >= 0.99
    # and on a 1 ms grid (15 steps) it is the same number up to rounding
    i_grid = 0.0
    for _ in range(15):
        i_grid = lag_step(i_grid, 1.0, 1e-3)
    assert i_grid == pytest.approx(1.0 - math.exp(-5.0), rel=1e-14)
    # not yet at 4 tau
    assert lag_step(0.0, 1.0, 4 * TAU_S) < 0.99


def test_lag_matches_transfer_function_ode() -> None:
    """The exact discretisation agrees with the ODE d i/dt = (i_cmd - i)/tau integrated numerically."""
    sol = solve_ivp(lambda t, y: [lag_derivative(y[0], 0.7)], (0.0, 0.01), [0.2], rtol=1e-12, atol=1e-14, t_eval=[0.01])
    assert lag_step(0.2, 0.7, 0.01) == pytest.approx(sol.y[0, -1], abs=1e-10)


def test_variable_step_equals_repeated_steps() -> None:
    """Exactness: one step of dt equals any split into smaller steps with the same command."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        i0, ic = rng.uniform(0, 1.1, 2)
        parts = rng.uniform(1e-5, 4e-3, rng.integers(2, 9))
        i = i0
        for h in parts:
            i = lag_step(i, ic, float(h))
        assert i == pytest.approx(lag_step(i0, ic, float(parts.sum())), rel=1e-13, abs=1e-15)
    # the stateful damper too: dt = 2 ms once vs 2 x 1 ms
    a, b = default_mr_damper("NVEP"), default_mr_damper("NVEP")
    a.step(0.0, 0.1, 0.9, 2e-3)
    b.step(0.0, 0.1, 0.9, 1e-3)
    b.step(0.0, 0.1, 0.9, 1e-3)
    assert a.i_eff_A == pytest.approx(b.i_eff_A, rel=1e-14)
    assert a.energy_J == pytest.approx(b.energy_J, rel=1e-13)


def test_lag_on_casadi_symbols() -> None:
    i0, ic = ca.SX.sym("i0"), ca.SX.sym("ic")
    f = ca.Function("lag", [i0, ic], [lag_step(i0, ic, 1e-3)])
    assert float(f(0.1, 0.8)) == pytest.approx(lag_step(0.1, 0.8, 1e-3), rel=1e-15)


def test_energy_is_exact_integral_of_v_times_i() -> None:
    """Eq. 8.2 over one ZOH step equals V * quad(i_eff(t)) with the analytic exponential."""
    i0, ic, dt = 0.9, 0.2, 4e-3
    ref, _ = quad(lambda t: ic + (i0 - ic) * math.exp(-t / TAU_S), 0.0, dt, epsabs=1e-16)
    assert lag_energy_J(i0, ic, dt) == pytest.approx(12.0 * ref, rel=1e-12)
    assert lag_mean_current(i0, ic, 0.0) == i0
    # constant 1 A for 30 s at 12 V is 360 J
    d = default_mr_damper("modNVEP", i_eff0_A=1.0)
    for _ in range(300):
        d.step(0.0, 0.0, 1.0, 0.1)
    assert d.energy_J == pytest.approx(360.0, rel=1e-12)


def test_current_clipping_is_flagged_and_warned() -> None:
    assert clip_current(1.5) == (1.1, True)
    assert clip_current(-0.2) == (0.0, True)
    assert clip_current(0.4) == (0.4, False)
    with pytest.warns(CurrentClippedWarning):
        clip_current(2.0, warn=True)
    arr, was = clip_current(np.array([-1.0, 0.5, 3.0]))
    np.testing.assert_array_equal(arr, [0.0, 0.5, 1.1])
    assert was
    with pytest.raises(ValueError, match="i_cmd"):
        clip_current(float("nan"))
    d = default_mr_damper("modNonlinHBV")
    with pytest.warns(CurrentClippedWarning):
        d.step(0.0, 0.05, 7.0, 1e-3)
    assert d.last_current_clipped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per instance: no second warning
        d.step(0.0, 0.05, -3.0, 1e-3)
    assert d.get_state()["n_current_clipped"] == 2.0
    d.step(0.0, 0.05, 0.5, 1e-3)
    assert not d.last_current_clipped
    # a clipped command behaves exactly like the bound
    a = default_mr_damper("NVEP", warn_on_clip=False)
    b = default_mr_damper("NVEP")
    for _ in range(20):
        fa = a.step(0.001, 0.2, 10.0, 1e-3)
        fb = b.step(0.001, 0.2, 1.1, 1e-3)
    assert fa == fb and a.i_eff_A == b.i_eff_A and a.i_eff_A <= 1.1
