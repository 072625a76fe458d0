"""Fixed-step RK4 Bouc–Wen states used for fitting vs an independent tight ODE solution."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mr_cosim.components.identification.bouc_wen_simulation import simulate_bouc_wen_states
from mr_cosim.components.damper.mr_damper import bouc_wen_force, bouc_wen_state_derivative

#: Spencer et al. (1997) at 0 V, SI (DAMPER_DATA.md §3); f0 = -k1 x0
SPENCER = dict(c0=2100.0, c1=28300.0, k0=4690.0, k1=500.0, f0=-71.5, alpha=14000.0,
               gamma=3.63e6, beta=3.63e6, A=301.0, n=2.0)
X, W = 0.01, 2 * np.pi


def test_rk4_states_match_lsoda_at_tight_tolerance() -> None:
    t = np.arange(0.0, 1.0, 1e-3) + 0.2
    xf = lambda s: X * np.sin(W * s)  # noqa: E731
    vf = lambda s: X * W * np.cos(W * s)  # noqa: E731
    ref = solve_ivp(lambda s, y: bouc_wen_state_derivative(xf(s), vf(s), y[0], y[1], SPENCER),
                    (t[0] - 1.0, t[-1]), [xf(t[0] - 1.0), 0.0], method="LSODA", t_eval=t,
                    rtol=1e-10, atol=[1e-13, 1e-13])
    y, z = simulate_bouc_wen_states(SPENCER, t, (0.0, 0.0, X, W))
    z_env = np.sqrt(SPENCER["A"] / (SPENCER["beta"] + SPENCER["gamma"]))
    # RK4 with h = 0.1 ms: global error ~1e-8 m on z (envelope 6.4e-3 m), i.e. < 1e-5 relative
    assert np.max(np.abs(z - ref.y[1])) < 1e-5 * z_env
    assert np.max(np.abs(y - ref.y[0])) < 1e-8
    assert np.max(np.abs(z)) == pytest.approx(z_env, rel=0.02)  # sustained motion saturates |z|


def test_warm_up_puts_the_states_on_the_periodic_orbit() -> None:
    t = np.arange(0.0, 2.0, 1e-3)
    y, z = simulate_bouc_wen_states(SPENCER, t, (0.0, 0.0, X, W))
    f = bouc_wen_force(X * np.sin(W * t), X * W * np.cos(W * t), y, z, SPENCER)
    # one warm-up period before t = 0: the hysteresis (z) settles within a fraction of a cycle;
    # y relaxes with (c0 + c1)/k0 ≈ 6.5 s but, started at y = x, its transient moves the force
    # by < 0.1 % of the peak between the first and second fitted cycle
    assert np.max(np.abs(f[:1000] - f[1000:])) < 1e-3 * np.max(np.abs(f))
    # without warm-up the first cycle is visibly different (the z transient from z = 0)
    y0, z0 = simulate_bouc_wen_states(SPENCER, t, (0.0, 0.0, X, W), warmup_periods=0)
    f0 = bouc_wen_force(X * np.sin(W * t), X * W * np.cos(W * t), y0, z0, SPENCER)
    assert np.max(np.abs(f0[:1000] - f0[1000:])) > 1e-2 * np.max(np.abs(f0))


def test_bad_inputs_are_named() -> None:
    t = np.arange(0.0, 0.1, 1e-3)
    with pytest.raises(ValueError, match="params: missing Bouc-Wen parameters"):
        simulate_bouc_wen_states({"c0": 1.0}, t, (0.0, 0.0, X, W))
    with pytest.raises(ValueError, match="t_s: expected a strictly increasing"):
        simulate_bouc_wen_states(SPENCER, t[::-1], (0.0, 0.0, X, W))
    with pytest.raises(ValueError, match="fourier"):
        simulate_bouc_wen_states(SPENCER, t, (0.0, 0.0, X, 0.0))
