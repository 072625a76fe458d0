"""Soil catalogue and wheel geometry (thesis Tables 2.2 / 5.1, docs/models.md §7.3, Section 5.3.2)."""

from __future__ import annotations

import math

import pytest

from mr_cosim.components.terrain.soil import (
    DEFAULT_WHEEL,
    SOILS,
    TABLE_5_1_SOILS,
    Soil,
    Wheel,
    get_soil,
    user_soil,
)

# (n, k_c [kN/m^(n+1)], k_phi [kN/m^(n+2)], c [kPa], phi [deg], rho) as printed in Tables 2.2 / 5.1
TABLE = {
    "dry_sand": (1.1, 0.99, 1528.43, 1.04, 28.0, 2000.0),
    "upland_sandy_loam": (1.10, 74.6, 2080.0, 3.3, 33.7, 1557.0),
    "rubicon_sandy_loam": (0.66, 6.9, 752.0, 3.7, 29.8, 1561.0),
    "lete_sand": (0.79, 102.0, 5301.0, 1.3, 31.1, 1600.0),
    "grenville_loam": (1.01, 0.06, 5880.0, 3.1, 29.8, 1326.0),
    "soft_soil": (0.8, 16.5, 911.0, 3.71, 25.6, None),
}


@pytest.mark.parametrize("name", sorted(TABLE))
def test_catalogue_matches_tables_in_si(name: str) -> None:
    n, kc, kphi, c, phi, rho = TABLE[name]
    s = get_soil(name)
    assert s.n == n
    assert s.k_c_N_per_m_n1 == pytest.approx(1000.0 * kc, rel=1e-12)
    assert s.k_phi_N_per_m_n2 == pytest.approx(1000.0 * kphi, rel=1e-12)
    assert s.c_Pa == pytest.approx(1000.0 * c, rel=1e-12)
    assert s.phi_rad == pytest.approx(math.radians(phi), rel=1e-12)
    assert s.rho_kg_m3 == rho
    assert s.provenance and "Table" in s.provenance


def test_shear_modulus_and_theta_m_defaults_follow_soil_data() -> None:
    assert SOILS["dry_sand"].k_x_m == 0.025
    assert SOILS["lete_sand"].k_x_m == 0.012
    for name in ("upland_sandy_loam", "rubicon_sandy_loam", "grenville_loam", "soft_soil"):
        assert SOILS[name].k_x_m == 0.025
        assert "no published value" in SOILS[name].provenance
        assert (SOILS[name].c1, SOILS[name].c2) == (0.43, 0.32)
    # dry sand uses the loose-sand value quoted in docs/models.md §7.3 and says so
    assert (SOILS["dry_sand"].c1, SOILS["dry_sand"].c2) == (0.18, 0.32)
    assert "loose-sand" in SOILS["dry_sand"].provenance
    assert set(TABLE_5_1_SOILS) <= set(SOILS)


def test_exit_angle_rule() -> None:
    s = SOILS["dry_sand"]
    assert s.exit_angle_rad(0.1, 0.4) == 0.0
    r = user_soil("x", 1.0, 1.0, 1000.0, 1.0, 30.0, rebound_ratio=0.5)
    assert r.exit_angle_rad(0.1, 0.4) == pytest.approx(-math.acos(1.0 - 0.5 * 0.1 / 0.4), rel=1e-14)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(n=0.0), "Soil.n"),
        (dict(n=float("nan")), "Soil.n"),
        (dict(phi_deg=95.0), "Soil.phi_rad"),
        (dict(c_kPa=-1.0), "Soil.c_Pa"),
        (dict(k_x_m=0.0), "Soil.k_x_m"),
        (dict(c1=0.8, c2=0.3), "Soil.c1"),
        (dict(rebound_ratio=1.5), "Soil.rebound_ratio"),
        (dict(k_c_kN=-1.0), "Soil.k_c_N_per_m_n1"),
        (dict(rho_kg_m3=-3.0), "Soil.rho_kg_m3"),
    ],
)
def test_user_soil_validation_names_the_field(kwargs: dict, field: str) -> None:
    base = dict(name="mine", n=1.0, k_c_kN=10.0, k_phi_kN=1000.0, c_kPa=2.0, phi_deg=30.0)
    base.update(kwargs)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        user_soil(**base)


def test_user_soil_round_trip_and_unknown_keys() -> None:
    s = user_soil("mine", 0.9, 5.0, 800.0, 2.0, 27.0, k_x_m=0.02)
    assert s.provenance == "user-defined"
    assert Soil.from_dict(s.to_dict()) == s
    d = s.to_dict()
    d["bogus"] = 1
    with pytest.raises(ValueError, match="bogus"):
        Soil.from_dict(d)
    with pytest.raises(KeyError, match="dry_sand"):
        get_soil("moon_dust")


def test_wheel_geometry_and_validation() -> None:
    assert (DEFAULT_WHEEL.radius_m, DEFAULT_WHEEL.width_m, DEFAULT_WHEEL.treaded) == (0.4, 0.2, False)
    assert Wheel(void_ratio=0.3).treaded
    for kwargs, field in [
        (dict(radius_m=0.0), "radius_m"),
        (dict(width_m=-1.0), "width_m"),
        (dict(void_ratio=0.95), "void_ratio"),
        (dict(radius_m=float("inf")), "radius_m"),
    ]:
        with pytest.raises(ValueError, match=field):
            Wheel(**kwargs)
    assert Wheel.from_dict(Wheel(0.5, 0.3, 0.2).to_dict()) == Wheel(0.5, 0.3, 0.2)
