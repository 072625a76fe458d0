"""P-LUT and plain LUT (thesis Section 5.5, Figs. 5.5 / 5.6) and their data files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from mr_cosim.components.terrain.plut import (
    PLUT,
    THESIS_LOADS_N,
    THESIS_SLIPS,
    ForceLUT,
    bilinear,
    generate_plut,
    thesis_load_zones,
)
from mr_cosim.components.terrain.sinkage import CONVERGED, LIFT_OFF, OVER_CAPACITY, static_sinkage
from mr_cosim.components.terrain.soil import DEFAULT_WHEEL, SOILS, TABLE_5_1_SOILS, Wheel
from mr_cosim.datafiles import PLUT_FORMAT_VERSION, load_plut, save_plut

ONLINE_TOL = 0.1  # N, Appendix D's recommended tolerance
SUB_LOADS = THESIS_LOADS_N[(THESIS_LOADS_N >= 3900.0) & (THESIS_LOADS_N <= 6100.0)]
SUB_SLIPS = THESIS_SLIPS[(THESIS_SLIPS >= -0.85) & (THESIS_SLIPS <= 0.85)]


@pytest.fixture(scope="module")
def tables() -> dict[str, PLUT]:
    """P-LUTs on a subset of the thesis grid (zone 4 around 5 kN, slips +/-0.85), tol 0.001 N."""
    return {
        name: generate_plut(SOILS[name], loads_N=SUB_LOADS, slips=SUB_SLIPS, tol_N=1e-3, workers=1, progress=False)
        for name in TABLE_5_1_SOILS
    }


def test_thesis_grid() -> None:
    assert THESIS_SLIPS.size == 600 and THESIS_SLIPS[0] == -5.0 and THESIS_SLIPS[-1] == 0.99
    np.testing.assert_allclose(np.diff(THESIS_SLIPS), 0.01, atol=1e-12)
    assert 0.0 in THESIS_SLIPS
    zones = thesis_load_zones()
    assert [z.size for z in zones] == [10, 9, 99, 120, 30]
    assert [(z[0], z[-1]) for z in zones] == [
        (0.1, 1.0),
        (2.0, 10.0),
        (20.0, 1000.0),
        (1050.0, 7000.0),
        (7100.0, 10000.0),
    ]
    assert np.all(np.diff(THESIS_LOADS_N) > 0) and THESIS_LOADS_N.size == 268


def test_hand_coded_bilinear_equals_scipy_regular_grid_interpolator(tables) -> None:
    P = tables["dry_sand"]
    rgi = RegularGridInterpolator((P.loads_N, P.slips), P.z_m, method="linear", bounds_error=False, fill_value=None)
    rng = np.random.default_rng(3)
    F = rng.uniform(3000.0, 7000.0, 3000)  # includes linear extrapolation on both sides
    s = rng.uniform(-1.2, 1.2, 3000)
    np.testing.assert_allclose(bilinear(P.loads_N, P.slips, P.z_m, F, s), rgi(np.c_[F, s]), rtol=0, atol=1e-12)
    for k in range(0, 3000, 97):
        assert P.sinkage_scalar(F[k], s[k]) == pytest.approx(float(P.sinkage(F[k], s[k])), abs=1e-14)
    # on the grid the interpolant returns the table
    i, j = 7, 30
    assert float(P.sinkage(P.loads_N[i], P.slips[j])) == P.z_m[i, j]


@pytest.mark.parametrize("name", TABLE_5_1_SOILS)
def test_plut_balances_the_load_off_grid_or_the_fallback_says_so(tables, name: str) -> None:
    P = tables[name]
    assert np.all(P.status == CONVERGED) and np.all(np.abs(P.residual_N) <= 1e-3)
    rng = np.random.default_rng(11)
    F = rng.uniform(4000.0, 6000.0, 300)
    s = rng.uniform(-0.8, 0.8, 300)
    z_table = P.sinkage(F, s)
    pre = P.model.vertical_reaction(z_table, s) - F  # residual of the interpolated sinkage
    n0 = P.fallback_count
    ev = P.evaluate(F, s, tol_N=ONLINE_TOL)
    np.testing.assert_array_equal(ev.fallback, np.abs(pre) > ONLINE_TOL)
    assert P.fallback_count - n0 == int(ev.fallback.sum())
    assert np.all(np.abs(ev.residual_N) <= ONLINE_TOL) and np.all(ev.status == CONVERGED)
    np.testing.assert_allclose(ev.W_N, F, atol=ONLINE_TOL)
    # bilinear interpolation on 50 N x 0.01 cells is good to a fraction of a newton
    assert np.max(np.abs(pre)) < 1.0
    # the scalar path makes the same decisions
    for k in range(0, 300, 37):
        w = P.evaluate_scalar(F[k], s[k], ONLINE_TOL)
        assert w.fallback == bool(ev.fallback[k]) and abs(w.residual_N) <= ONLINE_TOL
        assert w.Fx_N == pytest.approx(float(ev.Fx_N[k]), rel=1e-9, abs=1e-6)


@pytest.mark.parametrize("name", TABLE_5_1_SOILS)
def test_plut_fx_matches_direct_model_within_1_percent_at_5kN(tables, name: str) -> None:
    """Fig. 5.5: sinusoidal slip sweep +/-0.8 at 5000 N, P-LUT vs bisection + model (0.001 N)."""
    P = tables[name]
    s = 0.8 * np.sin(np.linspace(0.0, 2 * np.pi, 181))
    direct_z = static_sinkage(P.model, 5000.0, s, tol_N=1e-3).z_m
    direct = P.model.forces(direct_z, s).Fx_N
    ev = P.evaluate(np.full_like(s, 5000.0), s, tol_N=ONLINE_TOL)
    # 1 % of the local force, plus the force change a 0.1 N load tolerance allows near F_x = 0
    assert np.all(np.abs(ev.Fx_N - direct) <= 0.01 * np.abs(direct) + 0.1)
    # the plain LUT on the same grid follows the same path (Fig. 5.5's black points)
    lut = ForceLUT.from_plut(P)
    assert np.all(np.abs(lut.fx(5000.0, s) - direct) <= 0.01 * np.abs(direct) + 0.5)


def test_plut_fx_is_smooth_in_load_where_a_three_load_lut_is_triangular(tables) -> None:
    """Fig. 5.6: loads 4000 -> 6000 N. Three-load LUT (4, 5, 6 kN) vs P-LUT vs direct model."""
    P = tables["dry_sand"]
    F = np.linspace(4000.0, 6000.0, 201)
    sr = 0.3
    direct = P.model.forces(static_sinkage(P.model, F, sr, tol_N=1e-3).z_m, sr).Fx_N
    plut_fx = P.evaluate(F, np.full_like(F, sr), tol_N=ONLINE_TOL).Fx_N
    assert np.all(np.abs(plut_fx - direct) <= 0.01 * np.abs(direct))
    rows = [int(np.flatnonzero(P.loads_N == f)[0]) for f in (4000.0, 5000.0, 6000.0)]
    lut3 = ForceLUT(P.loads_N[rows], P.slips, ForceLUT.from_plut(P).Fx_N[rows], P.z_m[rows])
    lut_fx = lut3.fx(F, sr)
    # the true curve is concave in load; linear interpolation between 3 loads undershoots it
    mid = (F > 4000.0) & (F < 5000.0) | (F > 5000.0) & (F < 6000.0)
    assert np.all(lut_fx[mid] < direct[mid])
    assert np.max(np.abs(plut_fx - direct)) < 0.1 * np.max(np.abs(lut_fx - direct))
    # smoothness: slope change across 5000 N (kink of the LUT) vs the P-LUT's
    dF = F[1] - F[0]
    k = int(np.flatnonzero(F == 5000.0)[0])

    def kink(y: np.ndarray) -> float:
        return abs((y[k + 1] - y[k]) / dF - (y[k] - y[k - 1]) / dF)

    assert kink(plut_fx) < 0.1 * kink(lut_fx)


def test_lift_off_over_capacity_and_extrapolation_are_finite() -> None:
    P = generate_plut(
        SOILS["upland_sandy_loam"],
        loads_N=[1000.0, 5000.0, 10000.0],
        slips=[-5.0, 0.0, 0.99],
        tol_N=0.01,
        workers=1,
        progress=False,
    )
    # W(R_u, sr = -5) is about 6.4 kN on this soil: 10 kN would sink the wheel past its axle
    assert P.status[2, 0] == OVER_CAPACITY and P.z_m[2, 0] == DEFAULT_WHEEL.radius_m
    assert np.all(P.status[:2] == CONVERGED)
    ev = P.evaluate([-5.0, 0.0, 12000.0, 0.05], [0.2, 0.2, -6.0, 1.0])
    assert list(ev.status[:2]) == [LIFT_OFF, LIFT_OFF]
    assert np.all(ev.W_N[:2] == 0.0) and np.all(ev.Fx_N[:2] == 0.0) and np.all(ev.z_m[:2] == 0.0)
    assert ev.status[2] == OVER_CAPACITY
    for a in ev:
        assert np.all(np.isfinite(np.asarray(a, dtype=float)))
    w = P.evaluate_scalar(0.0, 0.5)
    assert w.status == LIFT_OFF and (w.W_N, w.Fx_N, w.z_m) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="F_z_N"):
        P.evaluate_scalar(float("nan"), 0.0)


def test_parallel_generation_equals_serial() -> None:
    kw = dict(
        loads_N=THESIS_LOADS_N[100:116], slips=THESIS_SLIPS[480:540], tol_N=0.01, progress=False, rows_per_chunk=4
    )
    a = generate_plut(SOILS["rubicon_sandy_loam"], workers=1, **kw)
    b = generate_plut(SOILS["rubicon_sandy_loam"], workers=2, **kw)
    np.testing.assert_array_equal(a.z_m, b.z_m)
    np.testing.assert_array_equal(a.status, b.status)


def test_save_load_round_trip_and_refusals(tmp_path, tables) -> None:
    P = tables["upland_sandy_loam"]
    path = save_plut(tmp_path / "upland", P)
    assert path.suffix == ".npz"
    Q = load_plut(path, expected_soil=SOILS["upland_sandy_loam"], expected_wheel=DEFAULT_WHEEL)
    assert Q.metadata() == P.metadata()
    for k, v in P.arrays().items():
        np.testing.assert_array_equal(Q.arrays()[k], v)
        assert Q.arrays()[k].dtype == v.dtype
    assert load_plut(path, expected_soil="upland_sandy_loam").soil == P.soil
    with pytest.raises(ValueError, match="soil mismatch"):
        load_plut(path, expected_soil=SOILS["dry_sand"])
    with pytest.raises(ValueError, match="soil mismatch"):
        load_plut(path, expected_soil="dry_sand")
    with pytest.raises(ValueError, match="wheel mismatch"):
        load_plut(path, expected_wheel=Wheel(radius_m=0.5))
    # a file with another format version is refused with the field named
    with np.load(path) as d:
        parts = {k: d[k] for k in d.files}
    meta = json.loads(str(parts["meta"]))
    meta["format_version"] = PLUT_FORMAT_VERSION + 1
    parts["meta"] = np.array(json.dumps(meta))
    bad = tmp_path / "bad.npz"
    np.savez(bad, **parts)
    with pytest.raises(ValueError, match="format_version"):
        load_plut(bad)
    with pytest.raises(FileNotFoundError):
        load_plut(tmp_path / "missing.npz")
    with pytest.raises(TypeError, match="PLUT"):
        save_plut(tmp_path / "x.npz", {"z": 1})


def test_plut_constructor_validates_shapes() -> None:
    with pytest.raises(ValueError, match="z_m"):
        PLUT(
            SOILS["dry_sand"],
            DEFAULT_WHEEL,
            np.array([1.0, 2.0]),
            np.array([0.0, 0.1]),
            np.zeros((3, 2)),
            np.zeros((2, 2)),
            np.zeros((2, 2)),
            0.1,
        )
    with pytest.raises(ValueError, match="strictly increasing"):
        generate_plut(SOILS["dry_sand"], loads_N=[2.0, 1.0], slips=[0.0, 0.1], workers=1, progress=False)


from hypothesis import example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_COARSE: dict[str, PLUT] = {}


def _coarse(name: str) -> PLUT:
    if name not in _COARSE:
        _COARSE[name] = generate_plut(
            SOILS[name],
            loads_N=[0.1, 10.0, 1000.0, 5000.0, 10000.0],
            slips=[-5.0, -1.0, 0.0, 0.5, 0.99],
            tol_N=0.01,
            workers=1,
            progress=False,
        )
    return _COARSE[name]


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(SOILS)), F=st.floats(-1000.0, 12000.0), sr=st.floats(-6.0, 1.0))
@example(name="dry_sand", F=-1000.0, sr=-6.0)
@example(name="upland_sandy_loam", F=12000.0, sr=-6.0)
@example(name="soft_soil", F=1e-6, sr=1.0)
@example(name="rubicon_sandy_loam", F=0.0, sr=1.0)
def test_plut_path_never_returns_nan_or_inf(name: str, F: float, sr: float) -> None:
    P = _coarse(name)
    w = P.evaluate_scalar(F, sr, tol_N=0.1)
    assert all(math.isfinite(float(v)) for v in w)
    assert 0.0 <= w.z_m <= P.wheel.radius_m
    assert math.isfinite(float(ForceLUT.from_plut(P).fx_scalar(F, sr)))
    if F <= 0.0:
        assert w.status == LIFT_OFF and (w.W_N, w.Fx_N) == (0.0, 0.0)


def test_cached_plut_generates_once_then_loads(tmp_path) -> None:
    from mr_cosim.datafiles import cached_plut

    kw = dict(loads_N=[100.0, 1000.0, 2000.0], slips=[-0.1, 0.0, 0.1], tol_N=0.01, workers=1)
    a = cached_plut("lete_sand", cache_dir=tmp_path, progress=False, **kw)
    files = list(tmp_path.glob("plut_lete_sand_v*.npz"))
    assert len(files) == 1
    mtime = files[0].stat().st_mtime_ns
    b = cached_plut(SOILS["lete_sand"], cache_dir=tmp_path, progress=False, **kw)
    assert files[0].stat().st_mtime_ns == mtime  # loaded, not regenerated
    np.testing.assert_array_equal(a.z_m, b.z_m)
    c = cached_plut("lete_sand", cache_dir=tmp_path, progress=False, **{**kw, "tol_N": 0.001})
    assert len(list(tmp_path.glob("plut_lete_sand_v*.npz"))) == 2 and c.tol_N == 0.001


def test_default_grid_covers_the_clipped_slip_of_a_spinning_wheel() -> None:
    """The slip of Eq. 5.3 is clipped to 1 (a wheel spinning without advancing); the default grid
    is the thesis grid plus sr = 1, so the table answers there within the online tolerance
    instead of extrapolating from 0.98/0.99 and falling back to bisection at every call."""
    from mr_cosim.components.terrain.plut import DEFAULT_SLIPS

    np.testing.assert_array_equal(DEFAULT_SLIPS[:-1], THESIS_SLIPS)
    assert DEFAULT_SLIPS[-1] == 1.0 and DEFAULT_SLIPS.size == 601
    loads = THESIS_LOADS_N[(THESIS_LOADS_N >= 3000.0) & (THESIS_LOADS_N <= 5000.0)]
    rng = np.random.default_rng(1)
    F = rng.uniform(3000.0, 5000.0, 200)
    for slips, expect_fallback in ((DEFAULT_SLIPS[-4:], False), (THESIS_SLIPS[-4:], True)):
        table = generate_plut(SOILS["dry_sand"], loads_N=loads, slips=slips, tol_N=1e-3, workers=1, progress=False)
        states = [table.evaluate_scalar(f, 1.0, tol_N=ONLINE_TOL) for f in F]
        assert all(abs(s.residual_N) <= ONLINE_TOL for s in states)  # either way the load is met
        if expect_fallback:
            assert table.fallback_count >= 0.9 * F.size
        else:
            assert table.fallback_count == 0


def test_cached_plut_key_follows_the_default_grid(tmp_path, monkeypatch) -> None:
    """A change of the default slip grid regenerates the cached table instead of loading the old one."""
    import mr_cosim.components.terrain.plut as plut
    from mr_cosim.datafiles import cached_plut

    loads = np.array([4000.0, 4050.0])
    monkeypatch.setattr(plut, "DEFAULT_SLIPS", np.array([0.0, 0.5]))
    a = cached_plut("lete_sand", cache_dir=tmp_path, progress=False, loads_N=loads, tol_N=0.01)
    monkeypatch.setattr(plut, "DEFAULT_SLIPS", np.array([0.0, 0.5, 1.0]))
    b = cached_plut("lete_sand", cache_dir=tmp_path, progress=False, loads_N=loads, tol_N=0.01)
    assert a.slips.size == 2 and b.slips.size == 3
    assert len(list(tmp_path.glob("plut_*.npz"))) == 2
