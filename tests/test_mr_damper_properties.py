"""Hypothesis property tests: no NaN/inf from any damper model over wide input ranges."""

from __future__ import annotations

import math
import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mr_cosim.components.damper.current_lag import CurrentClippedWarning
from mr_cosim.components.damper.mr_damper import F_MAX_N, MODEL_NAMES, model_force
from mr_cosim.datafiles import default_damper_table, default_mr_damper

velocity = st.one_of(
    st.just(0.0), st.just(1e3), st.just(-1e3), st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
)
displacement = st.floats(-0.5, 0.5, allow_nan=False, allow_infinity=False)
current = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
step = st.tuples(displacement, velocity, current, st.sampled_from([1e-5, 1e-4, 1e-3, 1e-2]))


@settings(max_examples=40, deadline=None)
@given(model=st.sampled_from(MODEL_NAMES), steps=st.lists(step, min_size=1, max_size=12))
def test_stateful_damper_stays_finite_and_bounded(model: str, steps: list) -> None:
    d = default_mr_damper(model)
    e_prev = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CurrentClippedWarning)
        for x, v, i, dt in steps:
            f = d.step(x, v, i, dt)
            s = d.get_state()
            assert math.isfinite(f) and abs(f) <= F_MAX_N
            assert all(math.isfinite(val) for val in s.values())
            assert 0.0 <= s["i_eff_A"] <= 1.1
            assert s["energy_J"] >= e_prev
            e_prev = s["energy_J"]
            if model == "BoucWen":
                p = d.params()
                z_u = (p["A"] / (p["beta"] + p["gamma"])) ** (1.0 / p["n"])
                assert abs(s["bw_z_m"]) <= z_u * (1 + 1e-12)
    clipped = sum(1 for _, _, i, _ in steps if not 0.0 <= i <= 1.1)
    assert d.get_state()["n_current_clipped"] == clipped


@settings(max_examples=40, deadline=None)
@given(
    model=st.sampled_from(MODEL_NAMES),
    xs=st.lists(displacement, min_size=1, max_size=30),
    vs=st.lists(velocity, min_size=30, max_size=30),
    cur=st.lists(current, min_size=30, max_size=30),
    sign=st.sampled_from([-1.0, 1.0]),
    z_frac=st.floats(-1.0, 1.0),
)
def test_pure_force_laws_are_finite_on_arrays(model, xs, vs, cur, sign, z_frac) -> None:
    n = len(xs)
    x, v, i = np.array(xs), np.array(vs[:n]), np.array(cur[:n])
    table = default_damper_table(model)
    p = table.at(i)  # outside the table range: clipped to its ends
    z = 0.0
    if model == "BoucWen":
        z = z_frac * (p["A"] / (p["beta"] + p["gamma"])) ** 0.5
    f = model_force(model, x, v, p, accel_sign=sign, y=0.1 * x, z=z)
    assert np.all(np.isfinite(f))
    fs = model_force(model, x, v, p, accel_sign=sign, y=0.1 * x, z=z, f_max_N=F_MAX_N)
    assert np.all(np.abs(fs) <= F_MAX_N)
