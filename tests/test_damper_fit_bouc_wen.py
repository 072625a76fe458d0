"""Backward-Euler Bouc–Wen states used for fitting vs an independent tight ODE solution."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mr_cosim.components.damper.mr_damper import bouc_wen_force, bouc_wen_state_derivative
from mr_cosim.components.identification.bouc_wen_simulation import (
    choose_substeps,
    integration_error_N,
    simulate_bouc_wen_states,
)

#: Spencer et al. (1997) at 0 V, SI (docs/models.md §7.2); f0 = -k1 x0
SPENCER = dict(
    c0=2100.0, c1=28300.0, k0=4690.0, k1=500.0, f0=-71.5, alpha=14000.0, gamma=3.63e6, beta=3.63e6, A=301.0, n=2.0
)
X, W = 0.01, 2 * np.pi


def _lsoda_force(freq_hz: float, t: np.ndarray) -> np.ndarray:
    w = 2 * np.pi * freq_hz
    xf = lambda s: X * np.sin(w * s)  # noqa: E731
    vf = lambda s: X * w * np.cos(w * s)  # noqa: E731
    ref = solve_ivp(
        lambda s, y: bouc_wen_state_derivative(xf(s), vf(s), y[0], y[1], SPENCER),
        (t[0] - 1.0 / freq_hz, t[-1]),
        [xf(t[0] - 1.0 / freq_hz), 0.0],
        method="LSODA",
        t_eval=t,
        rtol=1e-10,
        atol=[1e-13, 1e-13],
    )
    return bouc_wen_force(xf(t), vf(t), ref.y[0], ref.y[1], SPENCER), ref.y[1]


def test_backward_euler_states_converge_to_lsoda_at_first_order() -> None:
    t = np.arange(0.0, 1.0, 1e-3) + 0.2
    f_ref, z_ref = _lsoda_force(1.0, t)
    z_env = np.sqrt(SPENCER["A"] / (SPENCER["beta"] + SPENCER["gamma"]))
    errs = {}
    for m in (4, 16):
        y, z = simulate_bouc_wen_states(SPENCER, t, (0.0, 0.0, X, W), substeps=m)
        errs[m] = np.max(np.abs(z - z_ref))
        assert np.max(np.abs(z)) <= z_env * (1 + 1e-12)  # the envelope is invariant
    # backward Euler is first order: 4x the sub-steps, about 1/4 of the error (3...5 allows
    # for the error's location moving between samples)
    assert 3.0 < errs[4] / errs[16] < 5.0
    y, z = simulate_bouc_wen_states(SPENCER, t, (0.0, 0.0, X, W))  # the plant's 0.25 ms sub-step
    f = bouc_wen_force(X * np.sin(W * t), X * W * np.cos(W * t), y, z, SPENCER)
    # force error below 0.1 % of the RMS force (185 N) at the plant's sub-step
    assert np.sqrt(np.mean((f - f_ref) ** 2)) < 1e-3 * np.sqrt(np.mean(f_ref**2))


def test_spencer_scale_parameters_integrate_at_15_hz_and_the_error_estimate_is_honest() -> None:
    # the explicit RK4 with 10 sub-steps reached |z| = 98 mm (envelope 6.4 mm) here
    t = np.arange(0.0, 1.0 / 15.0, 1e-3) + 0.2
    f_ref, _ = _lsoda_force(15.0, t)
    w15 = 2 * np.pi * 15.0
    fourier = (0.0, 0.0, X, w15)
    y, z = simulate_bouc_wen_states(SPENCER, t, fourier, substeps=4)
    f = bouc_wen_force(X * np.sin(w15 * t), X * w15 * np.cos(w15 * t), y, z, SPENCER)
    true_err = np.sqrt(np.mean((f - f_ref) ** 2))
    est = integration_error_N(SPENCER, t, fourier, 4)
    assert true_err < 5e-3 * np.sqrt(np.mean(f_ref**2))  # 0.5 % of the 1.4 kN RMS force
    # the step-doubling estimate has the true error's size (first-order Richardson; the
    # reference carries its own sub-newton warm-up differences, hence the wide factor)
    assert 0.3 * true_err < est < 3.0 * true_err
    m, err = choose_substeps(SPENCER, t, fourier, tol_N=0.5)
    assert err <= 0.5 and m > 4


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
