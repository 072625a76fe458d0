"""One sinkage root rule for the P-LUT and the bisection (mr_cosim.components.terrain.sinkage, mr_cosim.components.terrain.plut).

Upland sandy loam braking at 4024 N, sr = -4.77: W(z) = F_z at z = 0.270, 0.312 and 0.339 m; the rule
is the first root met as the wheel sinks from the surface.
"""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.terrain.plut import generate_plut
from mr_cosim.components.terrain.sinkage import (
    CONVERGED,
    cold_march_points,
    is_first_root,
    static_sinkage,
    static_sinkage_scalar,
)
from mr_cosim.components.terrain.soil import SOILS
from mr_cosim.components.terrain.tyre_soil import RigidWheelModel

F, SR = 4024.0, -4.77
MODEL = RigidWheelModel(SOILS["upland_sandy_loam"])


def _roots() -> np.ndarray:
    z = np.linspace(1e-4, MODEL.wheel.radius_m, 8001)
    r = MODEL.vertical_reaction(z, SR) - F
    i = np.flatnonzero(np.diff(np.sign(r)))
    return z[i]


def test_the_case_has_three_roots_and_both_solvers_take_the_first() -> None:
    roots = _roots()
    assert roots.size == 3 and roots[0] == pytest.approx(0.270, abs=1e-3)
    vec = static_sinkage(MODEL, F, SR, tol_N=1e-3)
    z_s, res, _, status = static_sinkage_scalar(MODEL, F, SR, tol_N=1e-3)
    assert int(vec.status) == status == CONVERGED
    # the root is bracketed within one 0.2 mm scan cell
    assert float(vec.z_m) == pytest.approx(roots[0], abs=1e-4)
    assert z_s == pytest.approx(float(vec.z_m), abs=1e-6)
    assert abs(res) <= 1e-3


def test_is_first_root_rejects_the_deeper_roots() -> None:
    roots = _roots()
    z1 = float(static_sinkage(MODEL, F, SR, tol_N=1e-3).z_m)
    assert is_first_root(MODEL, F, SR, z1)
    for seed in (0.5 * (roots[1] + roots[2]), roots[2] + 0.02):
        zr = float(static_sinkage(MODEL, F, SR, tol_N=1e-3, z_start_m=seed).z_m)
        assert zr > 0.3  # a seeded bisection near a deeper root converges there ...
        assert not is_first_root(MODEL, F, SR, zr)  # ... and the rule check catches it


def test_march_points_start_at_the_cold_start_and_are_capped() -> None:
    pts = np.array(cold_march_points(0.4))
    assert pts[0] == 1e-3 and pts[-1] == 0.4
    assert np.all(np.diff(pts) <= 0.4 / 80 + 1e-15) and np.all(np.diff(pts) > 0.0)


def test_plut_and_cold_bisection_agree_in_the_loam_braking_region() -> None:
    """A table over the three-root region: online P-LUT F_x equals the cold-bisection F_x within 1 N,
    including at the issue's point and at a seeded fallback that would find a deeper root."""
    loads = np.arange(3900.0, 4201.0, 50.0)
    slips = np.round(np.arange(-4.90, -4.59, 0.01), 10)
    table = generate_plut(SOILS["upland_sandy_loam"], loads_N=loads, slips=slips, tol_N=1e-3, progress=False)
    rng = np.random.default_rng(16)
    pts = [(F, SR)] + list(zip(rng.uniform(3900.0, 4200.0, 25), rng.uniform(-4.9, -4.6, 25)))
    for Fi, si in pts:
        ws = table.evaluate_scalar(float(Fi), float(si))
        z, _, _, _ = static_sinkage_scalar(MODEL, float(Fi), float(si), tol_N=1e-3)
        assert ws.Fx_N == pytest.approx(MODEL.forces_scalar(z, float(si))[1], abs=1.0)
    vec = table.evaluate(np.array([F]), np.array([SR]))
    assert float(vec.z_m[0]) == pytest.approx(_roots()[0], abs=2e-3)
