"""Exact sinkage: the P-LUT value refined to the root of W(z) = F_z, continuous in the load."""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.terrain.plut import EXACT_SINKAGE_RTOL, THESIS_LOADS_N, THESIS_SLIPS, generate_plut
from mr_cosim.components.terrain.sinkage import CONVERGED, static_sinkage_scalar
from mr_cosim.components.terrain.soil import SOILS

SR = -0.015  # a driven wheel on dry sand (the flat off-road run near 11.2 s: -0.0137)
DF = 0.01  # N between neighbouring loads
LOADS = 5850.0 + DF * np.arange(1001)


@pytest.fixture(scope="module")
def coarse():
    """The thesis grid around 5.85 kN and small slips: its residuals straddle the 0.1 N acceptance."""
    return generate_plut(
        SOILS["dry_sand"],
        loads_N=THESIS_LOADS_N[(THESIS_LOADS_N >= 5700.0) & (THESIS_LOADS_N <= 6000.0)],
        slips=THESIS_SLIPS[(THESIS_SLIPS >= -0.05) & (THESIS_SLIPS <= 0.02)],
        tol_N=1e-3,
        workers=1,
        progress=False,
    )


def test_refined_sinkage_is_the_root_and_continuous(coarse):
    exact = [coarse.evaluate_scalar(F, SR, 0.1, exact_N=EXACT_SINKAGE_RTOL * F) for F in LOADS]
    z = np.array([w.z_m for w in exact])
    assert all(w.status == CONVERGED and abs(w.residual_N) <= EXACT_SINKAGE_RTOL * F for w, F in zip(exact, LOADS))
    # the same roots a tight bisection finds from the surface, to the compliance times the tolerance
    ref = np.array([static_sinkage_scalar(coarse.model, F, SR, tol_N=1e-10 * F)[0] for F in LOADS])
    slope = (z[-1] - z[0]) / (LOADS[-1] - LOADS[0])  # m/N, positive
    assert slope > 0.0
    np.testing.assert_allclose(z, ref, rtol=0.0, atol=2.0 * slope * EXACT_SINKAGE_RTOL * LOADS[-1])
    # continuous: every step between neighbouring loads is the local slope times the load step
    steps = np.diff(z)
    assert np.all(steps > 0.0) and steps.max() <= 1.1 * slope * DF
    assert coarse.inexact_count == 0


def test_the_thesis_acceptance_jumps_where_the_fallback_switches(coarse):
    """Without the refinement the sinkage is the table value within 0.1 N or a bisection result,
    and switching between them moves z by far more than the load step explains."""
    thesis = [coarse.evaluate_scalar(F, SR, 0.1) for F in LOADS]
    z = np.array([w.z_m for w in thesis])
    assert all(abs(w.residual_N) <= 0.1 for w in thesis)
    assert len({w.fallback for w in thesis}) == 2  # both paths occur on this load range
    slope = (z[-1] - z[0]) / (LOADS[-1] - LOADS[0])
    assert np.abs(np.diff(z)).max() > 5.0 * slope * DF
