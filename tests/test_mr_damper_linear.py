"""The "Linear" damper model: F = C_d v (the thesis's Linear Damping case, Section 8.3).

K_d = 3035 N s/m is the thesis's value (Tables 8.1/8.2). The law is checked exactly (it is one
product, so numpy, math and casadi must agree bit for bit or to one rounding), against the
current (no effect on the force), for dissipation, and in the stateful MRDamper, whose current
lag and Eq. 8.2 energy still count a commanded current.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mr_cosim.components.control.nmpc.prediction import prediction_damper_force
from mr_cosim.components.damper.models import THESIS_LINEAR_DAMPING_NSPM, linear_force
from mr_cosim.components.damper.mr_damper import (
    F_MAX_N,
    SMOOTH_MODELS,
    MRDamper,
    lag_energy_J,
    lag_step,
    model_force,
    smooth_force_function,
)
from mr_cosim.components.damper.table import MODEL_NAMES, PARAM_SPECS, DamperTable
from mr_cosim.datafiles import default_damper_table, default_mr_damper

C_D = 3035.0


def test_registered_with_the_thesis_coefficient() -> None:
    assert "Linear" in MODEL_NAMES and "Linear" in SMOOTH_MODELS
    assert [s.name for s in PARAM_SPECS["Linear"]] == ["C_d"]
    assert THESIS_LINEAR_DAMPING_NSPM == C_D
    t = default_damper_table("Linear")
    assert t.current_A.tolist() == [0.0] and t.params["C_d"].tolist() == [C_D]


def test_force_is_c_d_times_v_on_every_backend() -> None:
    p = {"C_d": C_D}
    v = np.linspace(-2.0, 2.0, 41)
    x = np.linspace(0.05, -0.05, 41)  # deflection must not matter
    np.testing.assert_array_equal(model_force("Linear", x, v, p), C_D * v)
    np.testing.assert_array_equal(linear_force(v, p, xp=np), C_D * v)
    # scalar floats stay floats
    f = model_force("Linear", 0.01, -0.3, p)
    assert type(f) is float and f == C_D * -0.3
    # casadi SX and MX, parameters from the table at a symbolic current
    table = default_damper_table("Linear")
    for sym in (ca.SX, ca.MX):
        xs, vs, is_ = sym.sym("x"), sym.sym("v"), sym.sym("i")
        fun = ca.Function("f", [xs, vs, is_], [model_force("Linear", xs, vs, table.at(is_, xp=ca), xp=ca)])
        got = np.array([float(fun(xx, vv, 0.7)) for xx, vv in zip(x, v)])
        np.testing.assert_array_equal(got, C_D * v)


def test_force_does_not_depend_on_current_numpy_and_casadi() -> None:
    table = default_damper_table("Linear")
    f = smooth_force_function(table)  # saturated at F_MAX_N
    v = np.array([-5.0, -0.4, -1e-6, 0.0, 1e-6, 0.4, 5.0])
    ref = np.clip(C_D * v, -F_MAX_N, F_MAX_N)
    for i in (-0.5, 0.0, 0.3, 1.1, 3.0):  # inside and outside the table range
        np.testing.assert_array_equal(f(np.zeros_like(v), v, np.full_like(v, i)), ref)
    assert np.any(np.abs(ref) == F_MAX_N)  # the saturation branch is exercised
    # symbolically: dF/di is identically zero (the NMPC would have no control authority)
    xs, vs, is_ = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("i")
    dfdi = ca.Function("g", [xs, vs, is_], [ca.jacobian(f(xs, vs, is_), is_)])
    assert all(float(dfdi(0.01, vv, ii)) == 0.0 for vv in (-0.4, 0.4) for ii in (0.0, 0.5, 1.1))


def test_nmpc_prediction_uses_the_same_law() -> None:
    table = default_damper_table("Linear")
    law = prediction_damper_force("Linear", table)
    xs, vs, is_, ss = (ca.SX.sym(n) for n in ("x", "v", "i", "s"))
    fun = ca.Function("f", [xs, vs, is_, ss], [law(xs, vs, is_, ss)])
    for v in (-0.8, 0.0, 0.25):
        assert float(fun(0.02, v, 0.9, -1.0)) == C_D * v


@settings(max_examples=60, deadline=None)
@given(
    v=st.floats(-1e3, 1e3, allow_nan=False),
    x=st.floats(-0.5, 0.5, allow_nan=False),
    i=st.floats(-10.0, 10.0, allow_nan=False),
)
def test_dissipative_for_every_motion(v: float, x: float, i: float) -> None:
    """F v >= 0: a linear damper with C_d >= 0 never returns power, saturated or not."""
    p = default_damper_table("Linear").at(i)
    for f_max in (None, F_MAX_N):
        f = model_force("Linear", x, v, p, f_max_N=f_max)
        assert f * v >= 0.0 and math.isfinite(f)


def test_table_rejects_a_negative_coefficient() -> None:
    with pytest.raises(ValueError, match=r"Linear table row 0.*C_d \[N\*s/m\] must be >= 0"):
        DamperTable.constant("Linear", {"C_d": -1.0})
    with pytest.raises(ValueError, match="C_d must be finite"):
        DamperTable.constant("Linear", {"C_d": math.nan})


def test_mr_damper_step_force_ignores_current_but_energy_counts_it() -> None:
    """MRDamper with Linear: F = sat(C_d v) whatever i_cmd; Eq. 8.2 still integrates the lagged
    current (exact ZOH energy of mr_cosim.components.damper.current_lag), 0 J at the thesis's 0 A."""
    a, b = default_mr_damper("Linear"), default_mr_damper("Linear")
    i_eff, e = 0.0, 0.0
    for k in range(200):
        t = 1e-3 * k
        x, v = 0.02 * math.sin(8 * t), 0.16 * math.cos(8 * t) + 0.5 * math.sin(31 * t)
        i_cmd = 1.0 if (k // 25) % 2 else 0.2
        fa = a.step(x, v, i_cmd, 1e-3)
        fb = b.step(x, v, 0.0, 1e-3)
        assert fa == fb == C_D * v
        e += lag_energy_J(i_eff, i_cmd, 1e-3, a.tau_s, a.voltage_V)
        i_eff = lag_step(i_eff, i_cmd, 1e-3, a.tau_s)
    assert a.i_eff_A == pytest.approx(i_eff, rel=1e-12)
    assert a.energy_J == pytest.approx(e, rel=1e-12) and a.energy_J > 0.0
    assert b.energy_J == 0.0 and b.i_eff_A == 0.0
    # saturation at 8896 N (Section 6.6.1) applies to the linear damper too
    assert a.step(0.0, 10.0, 0.0, 1e-3) == F_MAX_N
    assert a.force(0.0, -10.0) == -F_MAX_N


def test_mr_damper_rejects_another_models_table() -> None:
    with pytest.raises(ValueError, match="holds 'modNVEP' parameters, model is 'Linear'"):
        MRDamper("Linear", default_damper_table("modNVEP"))
