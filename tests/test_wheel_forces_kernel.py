"""The compiled Wong-Reece force kernel against the interpreted model it is generated from."""

from __future__ import annotations

import pickle

import casadi as ca
import numpy as np
import pytest

from mr_cosim import codegen
from mr_cosim.components.terrain.soil import DEFAULT_WHEEL, get_soil, soil_names
from mr_cosim.components.terrain.tyre_soil import FLOAT_OPS, RigidWheelModel
from mr_cosim.fmus.soil_plut import compile_wheel_forces
from mr_cosim.toolchain import find_c_compiler

needs_cc = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler")
Z = np.linspace(-0.01, 0.35, 19)  # lift-off, the working range, beyond R_u is clipped
SR = np.linspace(-5.0, 1.0, 25)  # the P-LUT's slip range


@pytest.mark.parametrize("soil", soil_names())
def test_scalar_path_is_the_vectorised_quadrature(soil):
    """Node-by-node sums vs numpy's: the same quadrature to rounding (1e-12 of the force scale)."""
    m = RigidWheelModel(get_soil(soil), DEFAULT_WHEEL)
    zz, ss = np.meshgrid(Z, SR, indexing="ij")
    ref = m.forces(zz, ss)
    got = np.array([[m.forces_scalar(z, s) for s in SR] for z in Z])
    scale = np.max(np.abs(ref.W_N))
    for k, a in enumerate((ref.W_N, ref.Fx_N, ref.torque_Nm)):
        np.testing.assert_allclose(got[..., k], a, rtol=0.0, atol=1e-12 * scale)
    assert m.forces_scalar(-0.01, 0.3) == (0.0, 0.0, 0.0)  # lift-off is exactly zero


@needs_cc
@pytest.mark.parametrize("soil", soil_names())
def test_compiled_kernel_matches_interpreted(soil, tmp_path, monkeypatch):
    monkeypatch.setattr(codegen, "codegen_cache_dir", lambda: tmp_path)
    m = RigidWheelModel(get_soil(soil), DEFAULT_WHEEL)
    assert compile_wheel_forces(m) and m.scalar_kernel is not None
    for z in Z:
        for s in SR:
            want = m.forces_arith(max(float(z), 0.0), float(s), FLOAT_OPS)
            got = m.forces_scalar(float(z), float(s))
            # casadi reorders a few products; the sums agree to 1e-12 of the largest term
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)
    copy = pickle.loads(pickle.dumps(m))  # a loaded library does not travel: the copy is interpreted
    assert copy.scalar_kernel is None and copy.forces_scalar(0.1, 0.2) == pytest.approx(m.forces_scalar(0.1, 0.2))


def test_without_codegen_the_model_stays_interpreted(monkeypatch):
    monkeypatch.setenv(codegen.CODEGEN_ENV, "0")
    m = RigidWheelModel(get_soil("dry_sand"), DEFAULT_WHEEL)
    assert not compile_wheel_forces(m) and m.scalar_kernel is None


def test_compile_scalar_refuses_non_scalar_functions():
    x = ca.SX.sym("x", 2)
    with pytest.raises(ValueError, match="dense scalar"):
        codegen.compile_scalar(ca.Function("vec", [x], [x]), prefix="t")


@needs_cc
def test_compiled_slope_is_the_derivative_of_the_load(tmp_path, monkeypatch):
    """dW/dz of the slope kernel (casadi's exact derivative) against a central difference of the
    interpreted quadrature: agreement to the difference's own error (1e-6 of the slope)."""
    monkeypatch.setattr(codegen, "codegen_cache_dir", lambda: tmp_path)
    m = RigidWheelModel(get_soil("dry_sand"), DEFAULT_WHEEL)
    assert compile_wheel_forces(m)
    h = 1e-7
    for z in (0.02, 0.08, 0.124, 0.2):
        for s in (-0.5, -0.0137, 0.1, 0.9):
            W, Fx, T, dW = m.forces_slope_scalar(z, s)
            assert (W, Fx, T) == pytest.approx(m.forces_scalar(z, s), rel=1e-12, abs=1e-9)
            fd = (m.forces_arith(z + h, s, FLOAT_OPS)[0] - m.forces_arith(z - h, s, FLOAT_OPS)[0]) / (2 * h)
            assert dW == pytest.approx(fd, rel=1e-6)
    m.use_scalar_kernel(None)  # interpreted: a forward difference of the same quadrature
    W, _, _, dW = m.forces_slope_scalar(0.124, -0.0137)
    assert dW == pytest.approx(fd_ref := (m.forces_scalar(0.124 + h, -0.0137)[0] - W) / h, rel=1e-3) and fd_ref > 0.0
