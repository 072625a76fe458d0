"""MR damper force laws: reductions, continuity, branch structure, casadi = numpy."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mr_cosim.components.damper.defaults import hbv_table
from mr_cosim.components.damper.mr_damper import (
    F_MAX_N,
    SMOOTH_MODELS,
    bouc_wen_force,
    bouc_wen_zdot,
    mod_nonlin_hbv_force,
    mod_nvep_force,
    model_force,
    nonlin_hbv_force,
    nvep_force,
    saturate_force,
    smooth_force_function,
    yield_velocities,
)
from mr_cosim.components.damper.table import DamperTable
from mr_cosim.datafiles import default_damper_table

RNG = np.random.default_rng(20211)


def _random_hbv(rng: np.random.Generator) -> dict[str, float]:
    c_po = rng.uniform(100.0, 5e3)
    return {
        "C_pr": c_po + rng.uniform(1e3, 8e4),
        "C_po": c_po,
        "F_y": rng.uniform(10.0, 2e3),
        "V_0": rng.uniform(1e-4, 3e-2),
    }


def _random_nvep(rng: np.random.Generator) -> dict[str, float]:
    return {
        "K_ve": rng.uniform(0, 1e5),
        "C_ve": rng.uniform(0, 5e4),
        "v_y": rng.uniform(0, 0.05),
        "eps_y": rng.uniform(1e-4, 1e-2),
        "F_c": rng.uniform(0, 2e3),
        "eps_c": rng.uniform(1e-4, 1e-2),
        "C_vi": rng.uniform(0, 5e3),
    }


@pytest.mark.parametrize("seed", range(5))
def test_mod_models_with_zero_shift_equal_originals_exactly(seed: int) -> None:
    """modNonlinHBV/modNVEP with v_i = c_i = 0 are NonlinHBV/NVEP (Section 3.3, last para)."""
    rng = np.random.default_rng(seed)
    v = np.concatenate([rng.uniform(-0.3, 0.3, 2000), [0.0, -0.0, 1e3, -1e3]])
    x = rng.uniform(-0.05, 0.05, v.size)
    sign = rng.choice([-1.0, 1.0], v.size)
    ph = _random_hbv(rng)
    # include the case boundaries themselves
    v1, v2 = yield_velocities(ph)
    v = np.concatenate([v, [v1, -v1, v2, -v2]])
    x = np.concatenate([x, np.zeros(4)])
    sign = np.concatenate([sign, [1.0, 1.0, -1.0, -1.0]])
    f_orig = nonlin_hbv_force(v, sign, ph)
    f_mod = mod_nonlin_hbv_force(v, sign, {**ph, "v_i": 0.0, "c_i": 0.0})
    np.testing.assert_array_equal(f_mod, f_orig)
    pn = _random_nvep(rng)
    np.testing.assert_array_equal(mod_nvep_force(x, v, {**pn, "v_i": 0.0, "c_i": 0.0}), nvep_force(x, v, pn))


def test_mod_shift_translates_the_curves() -> None:
    """Nonzero shifts translate the force-velocity curve by (v_i, c_i) (Fig. 3.1)."""
    ph = _random_hbv(RNG)
    pn = _random_nvep(RNG)
    v = np.linspace(-0.2, 0.2, 801)
    x = np.linspace(-0.01, 0.01, 801)
    v_i, c_i = 0.004, -37.0
    for s in (1.0, -1.0):
        np.testing.assert_allclose(
            mod_nonlin_hbv_force(v + v_i, s, {**ph, "v_i": v_i, "c_i": c_i}),
            nonlin_hbv_force(v, s, ph) + c_i,
            rtol=0,
            atol=1e-9,
        )
    np.testing.assert_allclose(
        mod_nvep_force(x, v + v_i, {**pn, "v_i": v_i, "c_i": c_i}), nvep_force(x, v, pn) + c_i, rtol=0, atol=1e-9
    )


@pytest.mark.parametrize("model", ["NonlinHBV", "modNonlinHBV"])
@pytest.mark.parametrize("current", [0.0, 0.55, 1.1])
def test_hbv_force_continuous_at_case_boundaries(model: str, current: float) -> None:
    """Each branch (Eq. 3.7, 3.8) is continuous at its transition points V_l1..V_r2."""
    p = hbv_table(model).at_scalar(current)
    v1, v2 = yield_velocities(p)
    v_i = p.get("v_i", 0.0)
    eps = 1e-9
    law = mod_nonlin_hbv_force if model == "modNonlinHBV" else nonlin_hbv_force
    slope_max = p["C_pr"]
    for sign, bounds in ((1.0, (-v1 + v_i, v2 + v_i)), (-1.0, (-v2 + v_i, v1 + v_i))):
        for vb in bounds:
            jump = abs(law(vb + eps, sign, p) - law(vb - eps, sign, p))
            # a continuous piecewise-linear function moves at most slope*2*eps across
            assert jump <= 2 * eps * slope_max * (1 + 1e-6) + 1e-9 * abs(law(vb, sign, p))
    # and it is genuinely piecewise: the slope changes from C_pr to C_po across V_r2
    vb = v2 + v_i
    h = 1e-5
    s_in = (law(vb - h, 1.0, p) - law(vb - 2 * h, 1.0, p)) / h
    s_out = (law(vb + 2 * h, 1.0, p) - law(vb + h, 1.0, p)) / h
    assert s_in == pytest.approx(p["C_pr"], rel=1e-6)
    assert s_out == pytest.approx(p["C_po"], rel=1e-6)


def test_hbv_branches_follow_acceleration_sign() -> None:
    """Accelerating branch C_pr (v - V_0) lies below the decelerating C_pr (v + V_0)."""
    p = {**hbv_table("NonlinHBV").at_scalar(0.5), "v_i": 0.0, "c_i": 0.0}
    assert yield_velocities(p)[0] > 0  # v = 0 lies inside both pre-yield bands
    f_acc = mod_nonlin_hbv_force(0.0, 1.0, p)
    f_dec = mod_nonlin_hbv_force(0.0, -1.0, p)
    assert f_acc == pytest.approx(-p["C_pr"] * p["V_0"], rel=1e-12)
    assert f_dec == pytest.approx(p["C_pr"] * p["V_0"], rel=1e-12)
    # at high speed both branches are the same post-yield line C_po v + F_y
    assert (
        mod_nonlin_hbv_force(1.0, 1.0, p)
        == mod_nonlin_hbv_force(1.0, -1.0, p)
        == pytest.approx(p["C_po"] + p["F_y"], rel=1e-12)
    )


def test_saturation_limits_force() -> None:
    f = np.array([-1e9, -9000.0, -8896.0, 0.0, 8000.0, 8896.0, 1e12])
    out = saturate_force(f)
    assert np.all(np.abs(out) <= F_MAX_N)
    np.testing.assert_array_equal(out, [-8896.0, -8896.0, -8896.0, 0.0, 8000.0, 8896.0, 8896.0])


@pytest.mark.parametrize("model", SMOOTH_MODELS)
def test_casadi_symbolic_equals_numpy(model: str) -> None:
    """The same code on casadi SX and MX reproduces numpy to 1e-12, table included."""
    table = default_damper_table(model)
    f_np = smooth_force_function(table)
    n = 400
    x = RNG.uniform(-0.06, 0.06, n)
    v = np.concatenate([RNG.uniform(-1.5, 1.5, n - 6), [0.0, 1e3, -1e3, 0.02, -0.02, 1e-9]])
    nodes = np.resize(table.current_A, 6)  # first table nodes (repeated for a one-row table)
    i = np.concatenate([RNG.uniform(-0.3, 1.4, n - 6), nodes])  # ends, nodes, outside
    ref = f_np(x, v, i)
    for sym in (ca.SX, ca.MX):
        xs, vs, is_ = sym.sym("x"), sym.sym("v"), sym.sym("i")
        fun = ca.Function("f", [xs, vs, is_], [smooth_force_function(table)(xs, vs, is_)])
        got = np.array(fun(x, v, i)).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12 * F_MAX_N)
    # some of them must saturate and some not, or the test would not exercise both
    assert np.any(np.abs(ref) == F_MAX_N) and np.any(np.abs(ref) < 1000.0)


def test_table_interpolation_symbolic_equals_numeric() -> None:
    table = default_damper_table("modNVEP")
    i_s = ca.SX.sym("i")
    sym = table.at(i_s)
    fun = ca.Function("p", [i_s], [ca.vertcat(*[sym[k] for k in table.names])])
    currents = np.concatenate([np.linspace(-0.5, 1.6, 97), table.current_A])
    for i in currents:
        num = table.at(float(i))
        got = np.array(fun(i)).ravel()
        want = np.array([num[k] for k in table.names])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
        fast = table.at_scalar(float(i))
        np.testing.assert_allclose([fast[k] for k in table.names], want, rtol=1e-14, atol=0)
    # clipped at the table ends, and said so
    assert table.at(-3.0) == table.at(0.0) and table.at(7.0) == table.at(1.1)
    assert table.out_of_range(-3.0) and table.out_of_range(7.0) and not table.out_of_range(1.1)
    np.testing.assert_array_equal(table.out_of_range(np.array([-0.1, 0.0, 0.5, 1.2])), [True, False, False, True])


def test_casadi_gradient_matches_finite_difference() -> None:
    """The NMPC differentiates the symbolic force: its AD slope must be the numeric one."""
    table = default_damper_table("modNVEP")
    xs, vs, is_ = ca.SX.sym("x"), ca.SX.sym("v"), ca.SX.sym("i")
    f = smooth_force_function(table, f_max_N=None)(xs, vs, is_)
    jac = ca.Function("j", [xs, vs, is_], [ca.jacobian(f, ca.vertcat(xs, vs))])
    f_np = smooth_force_function(table, f_max_N=None)
    for x, v, i in [(0.003, 0.02, 0.35), (-0.01, -0.3, 0.95), (0.0, 0.08, 0.05)]:
        g = np.array(jac(x, v, i)).ravel()
        h = 1e-7
        fd_x = (f_np(x + h, v, i) - f_np(x - h, v, i)) / (2 * h)
        fd_v = (f_np(x, v + h, i) - f_np(x, v - h, i)) / (2 * h)
        np.testing.assert_allclose(g, [fd_x, fd_v], rtol=1e-5, atol=1e-3)  # FD noise ~ F*eps/h


def test_model_force_dispatch_and_errors() -> None:
    p = {**_random_hbv(RNG), "v_i": 1e-3, "c_i": -2.0}
    assert model_force("modNonlinHBV", 0.0, 0.01, p, accel_sign=-1.0) == mod_nonlin_hbv_force(0.01, -1.0, p)
    with pytest.raises(ValueError, match="model"):
        model_force("Bingham", 0.0, 0.0, p)
    with pytest.raises(ValueError, match="C_pr must exceed C_po"):
        DamperTable.constant("NonlinHBV", {"C_pr": 10.0, "C_po": 20.0, "F_y": 1.0, "V_0": 0.0})
    with pytest.raises(ValueError, match="eps_y"):
        DamperTable.constant("NVEP", {**_random_nvep(RNG), "eps_y": 0.0})
    with pytest.raises(ValueError, match="missing"):
        DamperTable.constant("NVEP", {"K_ve": 1.0})
    with pytest.raises(ValueError, match="strictly increasing"):
        DamperTable("NonlinHBV", np.array([0.0, 0.0]), {k: np.array([v, v]) for k, v in _random_hbv(RNG).items()})


def test_bouc_wen_envelope_and_sign() -> None:
    """Bouc-Wen: zdot = A w at z = 0, and zdot = 0 on the envelope when w z > 0 (Spencer 1997)."""
    p = default_damper_table("BoucWen").at_scalar(0.5)
    w_v = 0.1  # piston velocity with y at rest gives w = v - ydot
    ydot = (p["c0"] * w_v) / (p["c0"] + p["c1"])
    assert bouc_wen_zdot(0.0, w_v, 0.0, 0.0, p) == pytest.approx(p["A"] * (w_v - ydot), rel=1e-12)
    z_u = (p["A"] / (p["beta"] + p["gamma"])) ** 0.5
    # choose v so that w > 0 with z = z_u
    v = 1.0
    assert v - (p["alpha"] * z_u + p["c0"] * v) / (p["c0"] + p["c1"]) > 0
    assert abs(bouc_wen_zdot(0.0, v, 0.0, z_u, p)) < 1e-9 * p["A"] * v
    # force = c1 ydot + k1 x + f0
    assert bouc_wen_force(0.01, 0.0, 0.0, 0.0, p) == pytest.approx(
        p["c1"] * p["k0"] * 0.01 / (p["c0"] + p["c1"]) + p["k1"] * 0.01 + p["f0"], rel=1e-12
    )


@pytest.mark.parametrize("model", ["NonlinHBV", "modNonlinHBV", "NVEP", "modNVEP", "BoucWen"])
def test_scalar_math_path_equals_numpy_arrays(model: str) -> None:
    """Float inputs take the plain-math backend; it must reproduce the numpy array path."""
    table = default_damper_table(model)
    rng = np.random.default_rng(7)
    x = rng.uniform(-0.05, 0.05, 300)
    v = np.concatenate([rng.uniform(-0.5, 0.5, 296), [0.0, 1e3, -1e3, 1e-7]])
    i = rng.uniform(-0.2, 1.3, 300)
    s = rng.choice([-1.0, 1.0], 300)
    z = rng.uniform(-1e-3, 1e-3, 300)
    vec = model_force(model, x, v, table.at(i), accel_sign=s, y=0.5 * x, z=z, f_max_N=F_MAX_N)
    sca = [
        model_force(
            model,
            float(a),
            float(b),
            table.at(float(c)),
            accel_sign=float(d),
            y=0.5 * float(a),
            z=float(e),
            f_max_N=F_MAX_N,
        )
        for a, b, c, d, e in zip(x, v, i, s, z)
    ]
    assert all(type(f) is float for f in sca)
    np.testing.assert_allclose(sca, vec, rtol=1e-13, atol=1e-9)
