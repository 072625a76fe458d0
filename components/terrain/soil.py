"""Soil catalogue and rigid-wheel geometry for the tyre–soil model (thesis Chapter 5).

Soils are the Bekker–Reece parameter sets of Tables 2.2 / 5.1 (Wong 2008; 2009). The thesis
prints them in kN units (k_c in kN/m^(n+1), k_phi in kN/m^(n+2), c in kPa, phi in degrees);
:meth:`Soil.from_table_units` converts at the boundary, everything inside is SI
(N/m^(n+1), N/m^(n+2), Pa, rad).

Parameters the thesis does not state (docs/models.md §7.3):

* angle of maximum stress coefficients ``c1 = 0.43``, ``c2 = 0.32`` (Eq. 5.6);
* exit (rear) angle ``theta_r = 0`` (Wong–Reece) unless a rebound ratio ``lambda`` is given,
  then ``theta_r = -arccos(1 - lambda z / R_u)``;
* shear deformation modulus ``k_x`` (Janosi–Hanamoto K, Eq. 5.10): 0.025 m for dry sand
  (Iagnemma 2004), 0.012 m for LETE sand (Project Chrono's LETE preset), 0.025 m where no value
  is published — each soil's ``provenance`` field says which.

The wheel (Section 5.3.2) is rigid with unloaded radius ``R_u`` and width ``b``; a treaded tyre
is described by its void ratio (groove area / tread area, 0 for a treadless slick), which
:mod:`mr_cosim.components.terrain.tyre_soil` uses to split normal and shear load paths.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

__all__ = [
    "Soil",
    "Wheel",
    "SOILS",
    "TABLE_5_1_SOILS",
    "DEFAULT_WHEEL",
    "get_soil",
    "soil_names",
    "user_soil",
]

#: Default angle-of-maximum-stress coefficients (Eq. 5.6), Wong–Reece values.
C1_DEFAULT = 0.43
C2_DEFAULT = 0.32
#: Default shear deformation modulus [m] where no published value exists.
KX_DEFAULT_M = 0.025


def _require_finite(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class Soil:
    """Bekker–Reece soil parameter set, SI units.

    Attributes:
        name: identifier (catalogue key for catalogue soils).
        n: sinkage exponent [-] (Eq. 5.5), 0 < n <= 2.
        k_c_N_per_m_n1: cohesive modulus k_c [N/m^(n+1)], >= 0.
        k_phi_N_per_m_n2: frictional modulus k_phi [N/m^(n+2)], >= 0 (k_c + k_phi > 0).
        c_Pa: cohesion c [Pa] (Eq. 5.9), >= 0.
        phi_rad: internal friction angle [rad] (Eq. 5.9), 0 <= phi < pi/2.
        k_x_m: shear deformation modulus [m] (Eq. 5.10), > 0.
        c1, c2: angle of maximum stress coefficients (Eq. 5.6); c1, c2 >= 0, c1 + c2 < 1 so
            that theta_M stays strictly inside the contact patch for every slip.
        rebound_ratio: lambda in theta_r = -arccos(1 - lambda z / R_u); 0 gives theta_r = 0.
        rho_kg_m3: bulk density [kg/m^3] (Table 2.2), informational, ``None`` if unknown.
        provenance: where each value comes from (free text).
    """

    name: str
    n: float
    k_c_N_per_m_n1: float
    k_phi_N_per_m_n2: float
    c_Pa: float
    phi_rad: float
    k_x_m: float = KX_DEFAULT_M
    c1: float = C1_DEFAULT
    c2: float = C2_DEFAULT
    rebound_ratio: float = 0.0
    rho_kg_m3: float | None = None
    provenance: str = "user-defined"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"Soil.name must be a non-empty string, got {self.name!r}")
        for f in fields(self):
            if f.name in ("name", "provenance", "rho_kg_m3"):
                continue
            object.__setattr__(self, f.name, _require_finite(f"Soil.{f.name}", getattr(self, f.name)))
        if not 0.0 < self.n <= 2.0:
            raise ValueError(f"Soil.n (sinkage exponent) must be in (0, 2], got {self.n}")
        if self.k_c_N_per_m_n1 < 0.0:
            raise ValueError(f"Soil.k_c_N_per_m_n1 must be >= 0 N/m^(n+1), got {self.k_c_N_per_m_n1}")
        if self.k_phi_N_per_m_n2 < 0.0:
            raise ValueError(f"Soil.k_phi_N_per_m_n2 must be >= 0 N/m^(n+2), got {self.k_phi_N_per_m_n2}")
        if self.k_c_N_per_m_n1 + self.k_phi_N_per_m_n2 <= 0.0:
            raise ValueError("Soil.k_c_N_per_m_n1 and Soil.k_phi_N_per_m_n2 cannot both be zero")
        if self.c_Pa < 0.0:
            raise ValueError(f"Soil.c_Pa (cohesion) must be >= 0 Pa, got {self.c_Pa}")
        if not 0.0 <= self.phi_rad < math.pi / 2:
            raise ValueError(f"Soil.phi_rad (friction angle) must be in [0, pi/2) rad, got {self.phi_rad}")
        if self.k_x_m <= 0.0:
            raise ValueError(f"Soil.k_x_m (shear deformation modulus) must be > 0 m, got {self.k_x_m}")
        if self.c1 < 0.0 or self.c2 < 0.0 or self.c1 + self.c2 >= 1.0:
            raise ValueError(
                f"Soil.c1, Soil.c2 must be >= 0 with c1 + c2 < 1 (theta_M inside the contact), "
                f"got c1={self.c1}, c2={self.c2}"
            )
        if not 0.0 <= self.rebound_ratio <= 1.0:
            raise ValueError(f"Soil.rebound_ratio must be in [0, 1], got {self.rebound_ratio}")
        if self.rho_kg_m3 is not None:
            rho = _require_finite("Soil.rho_kg_m3", self.rho_kg_m3)
            if rho <= 0.0:
                raise ValueError(f"Soil.rho_kg_m3 must be > 0 kg/m^3 or None, got {rho}")
            object.__setattr__(self, "rho_kg_m3", rho)

    @classmethod
    def from_table_units(
        cls,
        name: str,
        n: float,
        k_c_kN: float,
        k_phi_kN: float,
        c_kPa: float,
        phi_deg: float,
        **kwargs: object,
    ) -> Soil:
        """Build from the thesis's table units (kN/m^(n+1), kN/m^(n+2), kPa, degrees)."""
        return cls(
            name=name,
            n=n,
            k_c_N_per_m_n1=1000.0 * _require_finite("k_c_kN", k_c_kN),
            k_phi_N_per_m_n2=1000.0 * _require_finite("k_phi_kN", k_phi_kN),
            c_Pa=1000.0 * _require_finite("c_kPa", c_kPa),
            phi_rad=math.radians(_require_finite("phi_deg", phi_deg)),
            **kwargs,  # type: ignore[arg-type]
        )

    def to_dict(self) -> dict[str, object]:
        """Plain dict of all fields (SI), for metadata in data files."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> Soil:
        """Inverse of :meth:`to_dict`; unknown keys are an error naming the key."""
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown Soil field(s): {sorted(unknown)}; expected a subset of {sorted(known)}")
        return cls(**data)  # type: ignore[arg-type]

    def exit_angle_rad(self, z_m: float, radius_m: float) -> float:
        """Exit angle theta_r [rad]: 0, or -arccos(1 - lambda z / R_u) with a rebound ratio."""
        if self.rebound_ratio == 0.0:
            return 0.0
        zz = min(max(z_m, 0.0), radius_m)
        return -math.acos(1.0 - self.rebound_ratio * zz / radius_m)


@dataclass(frozen=True)
class Wheel:
    """Rigid wheel geometry (Section 5.3.2).

    Attributes:
        radius_m: unloaded radius R_u [m], > 0.
        width_m: width b [m], > 0 (replaces the bevameter plate width in Eq. 5.5).
        void_ratio: groove area / tread area [-] in [0, 0.9]; 0 is a treadless (slick) tyre.
    """

    radius_m: float = 0.4
    width_m: float = 0.2
    void_ratio: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            object.__setattr__(self, f.name, _require_finite(f"Wheel.{f.name}", getattr(self, f.name)))
        if self.radius_m <= 0.0:
            raise ValueError(f"Wheel.radius_m must be > 0 m, got {self.radius_m}")
        if self.width_m <= 0.0:
            raise ValueError(f"Wheel.width_m must be > 0 m, got {self.width_m}")
        if not 0.0 <= self.void_ratio <= 0.9:
            raise ValueError(f"Wheel.void_ratio must be in [0, 0.9], got {self.void_ratio}")

    @property
    def treaded(self) -> bool:
        """True for a treaded tyre (void ratio > 0)."""
        return self.void_ratio > 0.0

    def to_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, object]) -> Wheel:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown Wheel field(s): {sorted(unknown)}; expected a subset of {sorted(known)}")
        return cls(**data)  # type: ignore[arg-type]


#: The thesis's wheel: R_u = 0.4 m, b = 0.2 m, treadless.
DEFAULT_WHEEL = Wheel()

_WONG = "Wong (2008; 2009) via thesis Table 2.2/5.1"
_KX_NONE = "k_x = 0.025 m default: no published value (docs/models.md §7.3)"
_CC = "c1 = 0.43, c2 = 0.32 (Wong-Reece, docs/models.md §7.3)"

SOILS: dict[str, Soil] = {
    "dry_sand": Soil.from_table_units(
        "dry_sand",
        1.1,
        0.99,
        1528.43,
        1.04,
        28.0,
        rho_kg_m3=2000.0,
        k_x_m=0.025,
        c1=0.18,
        provenance=(
            f"{_WONG}, Table 5.1 Soil 1; k_x = 0.025 m (Iagnemma 2004); c1 = 0.18, c2 = 0.32 "
            "(the loose-sand values of docs/models.md §7.3: with c1 = 0.43 the slip-sinkage on this "
            "near-cohesionless sand leaves no drawbar pull at sr = 1, contradicting Figs. 5.8-5.10)"
        ),
    ),
    "upland_sandy_loam": Soil.from_table_units(
        "upland_sandy_loam",
        1.10,
        74.6,
        2080.0,
        3.3,
        33.7,
        rho_kg_m3=1557.0,
        provenance=f"{_WONG}, Table 5.1 Soil 2 (51 % moisture); {_KX_NONE}; {_CC}",
    ),
    "rubicon_sandy_loam": Soil.from_table_units(
        "rubicon_sandy_loam",
        0.66,
        6.9,
        752.0,
        3.7,
        29.8,
        rho_kg_m3=1561.0,
        provenance=f"{_WONG}, Table 5.1 Soil 3 (43 % moisture); {_KX_NONE}; {_CC}",
    ),
    "lete_sand": Soil.from_table_units(
        "lete_sand",
        0.79,
        102.0,
        5301.0,
        1.3,
        31.1,
        rho_kg_m3=1600.0,
        k_x_m=0.012,
        provenance=f"{_WONG}, Table 2.2; k_x = 0.012 m (Project Chrono LETE preset); {_CC}",
    ),
    "grenville_loam": Soil.from_table_units(
        "grenville_loam",
        1.01,
        0.06,
        5880.0,
        3.1,
        29.8,
        rho_kg_m3=1326.0,
        provenance=f"{_WONG}, Table 2.2 (24 % moisture); {_KX_NONE}; {_CC}",
    ),
    "soft_soil": Soil.from_table_units(
        "soft_soil",
        0.8,
        16.5,
        911.0,
        3.71,
        25.6,
        rho_kg_m3=None,
        provenance=f"thesis Table 2.2 'Soft soil' row (no density given); {_KX_NONE}; {_CC}",
    ),
}

#: The three soils of Table 5.1 used for the P-LUT and Chapter 8.
TABLE_5_1_SOILS: tuple[str, ...] = ("dry_sand", "upland_sandy_loam", "rubicon_sandy_loam")


def soil_names() -> tuple[str, ...]:
    """Names of the catalogue soils."""
    return tuple(SOILS)


def get_soil(name: str) -> Soil:
    """Catalogue soil by name; a clear error lists the valid names."""
    try:
        return SOILS[name]
    except KeyError:
        raise KeyError(f"unknown soil {name!r}; expected one of {sorted(SOILS)}") from None


def user_soil(
    name: str,
    n: float,
    k_c_kN: float,
    k_phi_kN: float,
    c_kPa: float,
    phi_deg: float,
    **kwargs: object,
) -> Soil:
    """A user-defined soil in the thesis's table units (validated; see :class:`Soil`)."""
    kwargs.setdefault("provenance", "user-defined")
    return Soil.from_table_units(name, n, k_c_kN, k_phi_kN, c_kPa, phi_deg, **kwargs)
