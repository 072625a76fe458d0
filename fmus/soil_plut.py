"""The P-LUT an off-road FMU runs (TyreSoil, TractionController, the off-road NMPC), and its compiled forces.

:func:`soil_plut` reads the FMU's ``soil`` and ``plut_file`` parameters: the named file (a name
shipped in resources/data or an absolute path) or, when empty, the cached thesis-grid table of the
soil (:func:`mr_cosim.datafiles.cached_plut`).  :func:`compile_wheel_forces` generates C from the same arithmetic the interpreted path runs
(:meth:`mr_cosim.components.terrain.tyre_soil.RigidWheelModel.forces_arith` on casadi symbols),
compiles it once into the codegen cache (:func:`mr_cosim.codegen.compile_scalar`) and installs it on
the model, so every scalar force evaluation (the P-LUT check, its fallback, the drive's torque)
runs in C.  Without a C compiler the model keeps the interpreted path (same results to rounding).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from mr_cosim.codegen import compile_scalar
from mr_cosim.components.terrain.plut import PLUT
from mr_cosim.components.terrain.soil import soil_names
from mr_cosim.components.terrain.tyre_soil import RigidWheelModel
from mr_cosim.datafiles import cached_plut, load_plut
from mr_cosim.fmus.slave_base import ParameterError

#: Parameter declaration text shared by the FMUs that take ``codegen``.
CODEGEN_DESCRIPTION = (
    "compile the Wong-Reece force quadrature to C once and cache it by a hash of the code "
    "(falls back to interpreted, same results to rounding, without a C compiler)"
)


def compile_wheel_forces(model: RigidWheelModel) -> bool:
    """Install a compiled twin of ``model.forces_arith`` on ``model``; True when it runs compiled."""
    if model.scalar_kernel is not None:
        return True
    z, sr = ca.SX.sym("z"), ca.SX.sym("sr")
    W, Fx, T = model.forces_arith(z, sr, ca)
    kernel = compile_scalar(ca.Function("wheel_forces", [z, sr], [W, Fx, T]), prefix="wheel_forces")
    if kernel is None:
        return False
    slope = ca.Function("wheel_forces_slope", [z, sr], [W, Fx, T, ca.jacobian(W, z)])
    model.use_scalar_kernel(kernel, compile_scalar(slope, prefix="wheel_forces_slope"))
    return True


def soil_plut(slave: Any, codegen: bool = False) -> PLUT:
    """The P-LUT of ``slave``'s ``soil`` / ``plut_file`` parameters (module docstring); with
    ``codegen`` its scalar forces run compiled (:func:`compile_wheel_forces`)."""
    soil = str(slave.values["soil"])
    if soil not in soil_names():
        raise ParameterError("soil", f"one of {list(soil_names())}", soil)
    if str(slave.values["plut_file"]):
        path = slave.data_file("plut_file")
        try:
            plut = load_plut(path, expected_soil=soil)
        except (OSError, ValueError) as exc:
            raise ParameterError("plut_file", f"a P-LUT file for soil {soil!r} ({exc})", path) from None
    else:
        plut = cached_plut(soil, progress=False)
    if codegen:
        compile_wheel_forces(plut.model)
    return plut
