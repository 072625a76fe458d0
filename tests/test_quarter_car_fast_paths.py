"""The scalar fast paths of the per-step plant calls give exactly the general paths' values.

``resolve_backend`` settles all-plain-float arguments by exact type (must agree with the
general ``isinstance`` scan), and ``DiscreteLTI.step`` / ``output`` / ``state`` check
finiteness on Python floats and reuse ``C x`` (must equal the plain matrix expressions bit
for bit, and still reject non-finite values with a clear error).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mr_cosim.components.damper.backend import CASADI, MATH, NUMPY, detect_backend_by_scan, resolve_backend
from mr_cosim.components.vehicle import quarter_car as qc
from mr_cosim.components.vehicle.discretise import DiscreteLTI, zoh

ARGUMENT_LISTS = [
    (),
    (1.0, 2.0, -3.5),
    (1, 2.0),
    (True, 1.0),
    (np.float64(0.3), 1.0),
    (np.int64(2), 1.0),
    (np.float32(0.5),),
    (np.array(0.2), 1.0),
    (np.array([1.0, 2.0]), 1.0),
    (1.0, ca.SX.sym("v")),
    (ca.MX.sym("x"), 2.0),
    (ca.DM(1.0), 1.0),
]


@pytest.mark.parametrize("args", ARGUMENT_LISTS, ids=lambda a: ",".join(type(x).__name__ for x in a))
def test_resolve_backend_agrees_with_the_general_scan(args: tuple) -> None:
    assert resolve_backend(None, *args) is detect_backend_by_scan(*args)


def test_resolve_backend_choices() -> None:
    assert resolve_backend(None, 1.0, 2.0) is MATH
    assert resolve_backend(None, np.array([1.0]), 2.0) is NUMPY
    assert resolve_backend(None, 1.0, ca.SX.sym("x")) is CASADI
    assert resolve_backend(np, 1.0) is NUMPY  # an explicit backend wins over detection


def _reference(lti: DiscreteLTI, dt: float):
    """The plain expressions: stacked ZOH matrix, and C x + D u."""
    Ad, Bd = zoh(lti.system.A, lti.system.B, dt)
    C, D = lti.system.C, lti.system.D
    M = np.block([[Ad, Bd], [C @ Ad, C @ Bd + D]])
    return M, C, D


@pytest.mark.parametrize("make", [qc.make_sprung_stepper, qc.make_unsprung_stepper, qc.make_method1_stepper])
def test_step_and_output_equal_the_plain_expressions_bit_for_bit(make) -> None:
    p = qc.QuarterCarParams()
    lti = make(p)
    n, m = lti.system.n_states, lti.system.n_inputs
    rng = np.random.default_rng(7)
    refs = {dt: _reference(lti, dt) for dt in (1e-3, 2.5e-4)}
    x = np.zeros(n)
    for k in range(300):
        dt = 1e-3 if k % 3 else 2.5e-4
        M, C, D = refs[dt]
        u = rng.normal(scale=[300.0, 0.01, 0.02][:m] if m == 3 else [300.0, 0.01])
        # several output reads at one state (the cached C x), with different inputs
        for scale in (1.0, 0.5):
            assert np.array_equal(lti.output(u * scale), C @ x + D @ (u * scale))
        y = lti.step(u, dt)
        r = M @ np.concatenate([x, u])
        assert np.array_equal(y, r[n:])
        x = r[:n]
        assert np.array_equal(lti.state, x)
        if k % 50 == 49:  # a restored state invalidates the cached C x
            x = rng.normal(scale=0.01, size=n)
            lti.state = x
            assert np.array_equal(lti.output(u), C @ x + D @ u)


def test_inputs_of_other_types_still_convert() -> None:
    lti_a, lti_b = qc.make_sprung_stepper(), qc.make_sprung_stepper()
    u = [120.0, 0.002, -0.01]
    ya = lti_a.step(u, 1e-3)  # a list
    yb = lti_b.step(np.array(u), 1e-3)  # the fast path (float64 array of the right shape)
    assert np.array_equal(ya, yb)
    u32 = np.array(u, dtype=np.float32)  # converted to float64 as before
    assert np.array_equal(lti_a.output(u32), lti_b.output(u32.astype(np.float64).tolist()))
    assert np.array_equal(lti_a.output(np.array([u])), lti_b.output(u))  # (1, 3) is reshaped
    with pytest.raises(ValueError, match="input must have 3 entries"):
        lti_a.output([1.0, 2.0])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_are_still_rejected(bad: float) -> None:
    lti = qc.make_sprung_stepper()
    with pytest.raises(ValueError, match="input must contain only finite values"):
        lti.output(np.array([1.0, bad, 0.0]))
    with np.errstate(invalid="ignore"), pytest.raises(ValueError, match="input must contain only finite values"):
        lti.step(np.array([bad, 0.0, 0.0]), 1e-3)
    with pytest.raises(ValueError, match="state must contain only finite values"):
        lti.state = [0.0, bad]
    assert np.array_equal(lti.state, [0.0, 0.0])  # the rejected values left no trace


def test_finite_values_whose_sum_overflows_are_accepted() -> None:
    """The fast check is a float sum; an overflow must fall back to the exact test."""
    lti = qc.make_sprung_stepper()
    lti.state = [1e308, 1e308]
    assert np.array_equal(lti.state, [1e308, 1e308])
    C, D = lti.system.C, lti.system.D
    with np.errstate(over="ignore", invalid="ignore"):
        y = lti.output(np.array([1e308, 1e308, 0.0]))
        assert np.array_equal(y, C @ np.array([1e308, 1e308]) + D @ np.array([1e308, 1e308, 0.0]), equal_nan=True)


def test_slip_ratio_scalar_equals_the_vectorised_slip_ratio() -> None:
    """Eq. 5.3 in plain floats: the same value as the numpy version for spinning, locked, rolling,
    reversing and standing wheels (clipped to [-5, 1], regularised at omega -> 0), same errors."""
    from mr_cosim.components.terrain.wheel_longitudinal import V_EPS_M_S, slip_ratio, slip_ratio_scalar

    rng = np.random.default_rng(3)
    omegas = np.concatenate([rng.uniform(-30.0, 30.0, 300), [0.0, -0.0, 1e-9, 20.8325, 20.8325]])
    speeds = np.concatenate([rng.uniform(-10.0, 12.0, 300), [0.0, 3.0, -1e-9, 0.0, 8.3]])
    for w, v in zip(omegas, speeds):
        expected = float(slip_ratio(w, v, 0.4, V_EPS_M_S))
        got = slip_ratio_scalar(float(w), float(v), 0.4, V_EPS_M_S)
        assert got == expected
        assert -5.0 <= got <= 1.0
    assert slip_ratio_scalar(20.8325, 0.0, 0.4) == 1.0  # spinning from standstill
    assert slip_ratio_scalar(0.0, 5.0, 0.4) == -5.0  # locked wheel, clipped
    with pytest.raises(ValueError, match="finite"):
        slip_ratio_scalar(float("nan"), 0.0, 0.4)
    with pytest.raises(ValueError, match="v_eps"):
        slip_ratio_scalar(1.0, 0.0, 0.4, v_eps_m_s=0.0)
