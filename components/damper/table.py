"""Current-dependent MR-damper parameter tables (thesis Section 3.5).

The thesis forms one lookup table per model parameter over the damper current (and
frequency; the 1 Hz tables are the default here) and interpolates linearly between the
tested currents. :class:`DamperTable` holds such a table for one model and returns the
parameters at an (effective) current, clipped to the table's current range:

* numerically with :func:`numpy.interp` (floats or arrays of currents);
* symbolically (casadi ``SX``/``MX``) with a ``casadi.interpolant(..., 'linear', ...)`` per
  parameter evaluated at the clipped current, so the NMPC sees the same table.

Which parameters each model needs, their units and their admissible ranges are listed in
:data:`PARAM_SPECS`; a table is validated on construction (a clear ``ValueError`` names the
model, parameter and table row).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from mr_cosim.components.damper.backend import Backend, resolve_backend

__all__ = [
    "MODEL_NAMES",
    "PARAM_SPECS",
    "ParamSpec",
    "DamperTable",
    "param_names",
]

#: Damper models implemented (thesis Chapter 3; Spencer et al. 1997 for BoucWen; "Linear" is
#: the Linear Damping case of thesis Section 8.3, F = K_d v with K_d of Tables 8.1/8.2).
MODEL_NAMES: tuple[str, ...] = ("NonlinHBV", "modNonlinHBV", "NVEP", "modNVEP", "BoucWen", "Linear")


@dataclass(frozen=True)
class ParamSpec:
    """Name, unit, admissible lower bound (inclusive unless ``strict``) and meaning."""

    name: str
    unit: str
    lower: float = -math.inf
    strict: bool = False
    meaning: str = ""


def _specs(*items: ParamSpec) -> tuple[ParamSpec, ...]:
    return items


_HBV = _specs(
    ParamSpec("C_pr", "N*s/m", 0.0, True, "pre-yield damping slope"),
    ParamSpec("C_po", "N*s/m", 0.0, False, "post-yield damping slope (< C_pr)"),
    ParamSpec("F_y", "N", 0.0, False, "yield force"),
    ParamSpec("V_0", "m/s", 0.0, False, "zero-force velocity intercept of the pre-yield branches"),
)
_SHIFT = _specs(
    ParamSpec("v_i", "m/s", -math.inf, False, "velocity shift of the force-velocity origin"),
    ParamSpec("c_i", "N", -math.inf, False, "force shift (accumulator offset)"),
)
_NVEP = _specs(
    ParamSpec("K_ve", "N/m", 0.0, False, "pre-yield stiffness"),
    ParamSpec("C_ve", "N*s/m", 0.0, False, "pre-yield damping coefficient"),
    ParamSpec("v_y", "m/s", 0.0, False, "yield velocity"),
    ParamSpec("eps_y", "m/s", 0.0, True, "smoothing of the pre/post-yield shaping functions"),
    ParamSpec("F_c", "N", 0.0, False, "yield force constant"),
    ParamSpec("eps_c", "m/s", 0.0, True, "smoothing of the yield-force shaping function"),
    ParamSpec("C_vi", "N*s/m", 0.0, False, "post-yield damping coefficient"),
)
_BW = _specs(
    ParamSpec("c0", "N*s/m", 0.0, True, "viscous damping at large velocity (Spencer c0)"),
    ParamSpec("c1", "N*s/m", 0.0, False, "viscous damping for force roll-off at low velocity"),
    ParamSpec("k0", "N/m", 0.0, False, "stiffness at large velocity"),
    ParamSpec("k1", "N/m", 0.0, False, "accumulator stiffness"),
    ParamSpec("f0", "N", -math.inf, False, "force offset = -k1*x0 of Spencer (accumulator)"),
    ParamSpec("alpha", "N/m", 0.0, False, "evolutionary-variable gain"),
    ParamSpec("gamma", "1/m^2", 0.0, False, "Bouc-Wen shape parameter gamma (n=2 units)"),
    ParamSpec("beta", "1/m^2", -math.inf, False, "Bouc-Wen shape parameter beta (n=2 units)"),
    ParamSpec("A", "-", 0.0, True, "Bouc-Wen parameter A"),
    ParamSpec("n", "-", 1.0, False, "Bouc-Wen exponent n"),
)
_LINEAR = _specs(
    ParamSpec("C_d", "N*s/m", 0.0, False, "linear damping coefficient (K_d of Tables 8.1/8.2)"),
)

#: Parameters of each model, in a fixed order (the order of fitted parameter vectors).
PARAM_SPECS: Mapping[str, tuple[ParamSpec, ...]] = MappingProxyType(
    {
        "NonlinHBV": _HBV,
        "modNonlinHBV": _HBV + _SHIFT,
        "NVEP": _NVEP,
        "modNVEP": _NVEP + _SHIFT,
        "BoucWen": _BW,
        "Linear": _LINEAR,
    }
)


def param_names(model: str) -> tuple[str, ...]:
    """Parameter names of ``model`` in table order."""
    _check_model(model)
    return tuple(s.name for s in PARAM_SPECS[model])


def _check_model(model: str) -> None:
    if model not in PARAM_SPECS:
        raise ValueError(f"model: expected one of {MODEL_NAMES}, got {model!r}")


def _validate_row(model: str, row: Mapping[str, float], where: str) -> None:
    for spec in PARAM_SPECS[model]:
        val = row[spec.name]
        if not math.isfinite(val):
            raise ValueError(f"{model} table {where}: parameter {spec.name} must be finite, got {val!r}")
        if (spec.strict and not val > spec.lower) or (not spec.strict and val < spec.lower):
            op = ">" if spec.strict else ">="
            raise ValueError(
                f"{model} table {where}: parameter {spec.name} [{spec.unit}] must be {op} {spec.lower}, got {val!r}"
            )
    if model in ("NonlinHBV", "modNonlinHBV") and not row["C_pr"] > row["C_po"]:
        raise ValueError(
            f"{model} table {where}: C_pr must exceed C_po (Eqs. 3.1-3.2 divide by "
            f"C_pr - C_po), got C_pr={row['C_pr']!r}, C_po={row['C_po']!r}"
        )
    if model == "BoucWen" and not row["beta"] + row["gamma"] > 0.0:
        raise ValueError(
            f"{model} table {where}: beta + gamma must be > 0 (bounded hysteresis), got "
            f"beta={row['beta']!r}, gamma={row['gamma']!r}"
        )


@dataclass(frozen=True, eq=False)
class DamperTable:
    """Parameter table of one damper model over current, linear interpolation in current.

    Attributes
    ----------
    model: one of :data:`MODEL_NAMES`.
    current_A: strictly increasing currents [A] of the table rows.
    params: ``{name: values}`` with one value per row, names from :data:`PARAM_SPECS`.
    frequency_Hz: test frequency the table was identified at (informative).

    A single-row table is a constant parameter set. Linear interpolation preserves every
    bound in :data:`PARAM_SPECS` (all bounds are convex), so validating the rows suffices.
    """

    model: str
    current_A: np.ndarray
    params: Mapping[str, np.ndarray]
    frequency_Hz: float = 1.0
    _casadi_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _check_model(self.model)
        cur = np.array(self.current_A, dtype=float).ravel()
        if cur.size == 0 or not np.all(np.isfinite(cur)):
            raise ValueError(f"{self.model} table: current_A must be a non-empty finite array, got {self.current_A!r}")
        if cur.size > 1 and not np.all(np.diff(cur) > 0):
            raise ValueError(f"{self.model} table: current_A must be strictly increasing, got {cur.tolist()}")
        names = param_names(self.model)
        given = set(self.params)
        missing = [n for n in names if n not in given]
        extra = sorted(given - set(names))
        if missing or extra:
            raise ValueError(
                f"{self.model} table: parameters missing {missing} / unexpected {extra}; expected exactly {list(names)}"
            )
        arrays: dict[str, np.ndarray] = {}
        for n in names:
            a = np.array(self.params[n], dtype=float).ravel()
            if a.size != cur.size:
                raise ValueError(
                    f"{self.model} table: parameter {n} has {a.size} values, expected one per current ({cur.size})"
                )
            a.setflags(write=False)
            arrays[n] = a
        cur.setflags(write=False)
        for k in range(cur.size):
            _validate_row(self.model, {n: float(arrays[n][k]) for n in names}, f"row {k} (I={cur[k]} A)")
        object.__setattr__(self, "current_A", cur)
        object.__setattr__(self, "params", MappingProxyType(arrays))
        # plain-float copies for the fast scalar path used once per simulation step
        object.__setattr__(self, "_names", names)
        object.__setattr__(self, "_cur_list", cur.tolist())
        object.__setattr__(self, "_rows_list", [[float(arrays[n][k]) for n in names] for k in range(cur.size)])

    # ------------------------------------------------------------------ access
    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in table order."""
        return self._names  # type: ignore[attr-defined]

    @property
    def current_range_A(self) -> tuple[float, float]:
        """(lowest, highest) table current [A]; queries outside are clipped to it."""
        return float(self.current_A[0]), float(self.current_A[-1])

    def out_of_range(self, i_eff_A: Any) -> Any:
        """True where a current [A] lies outside the table range (``at`` clips it there)."""
        i = np.asarray(i_eff_A, dtype=float)
        lo, hi = self.current_range_A
        out = (i < lo) | (i > hi)
        return bool(out) if out.ndim == 0 else out

    def row(self, k: int) -> dict[str, float]:
        """Parameters of table row ``k`` as floats."""
        return {n: float(self.params[n][k]) for n in self.names}

    def at(self, i_eff_A: Any, xp: Backend | None = None) -> dict[str, Any]:
        """Parameters at effective current ``i_eff_A`` [A], linear in current, clipped at the ends.

        Floats give floats, arrays give arrays (same shape); casadi symbols (or
        ``xp=casadi``) give casadi expressions built from ``casadi.interpolant('linear')``.
        """
        b = resolve_backend(xp, i_eff_A)
        if b.name in ("numpy", "math"):
            i = np.asarray(i_eff_A, dtype=float)
            if not np.all(np.isfinite(i)):
                raise ValueError(f"i_eff_A: expected a finite current in A, got {i_eff_A!r}")
            if self.current_A.size == 1:
                out = {n: np.full(i.shape, self.params[n][0]) for n in self.names}
            else:
                out = {n: np.interp(i, self.current_A, self.params[n]) for n in self.names}
            if i.ndim == 0:
                return {n: float(v) for n, v in out.items()}
            return out
        return self._at_casadi(i_eff_A)

    def at_scalar(self, i_eff_A: float) -> dict[str, float]:
        """Fast path of :meth:`at` for one finite float current [A] (``np.interp``'s formula)."""
        cur = self._cur_list  # type: ignore[attr-defined]
        rows = self._rows_list  # type: ignore[attr-defined]
        names = self._names  # type: ignore[attr-defined]
        if i_eff_A <= cur[0]:
            return dict(zip(names, rows[0]))
        if i_eff_A >= cur[-1]:
            return dict(zip(names, rows[-1]))
        k = bisect.bisect_right(cur, i_eff_A) - 1
        dx = cur[k + 1] - cur[k]
        t = i_eff_A - cur[k]
        lo, hi = rows[k], rows[k + 1]
        return {n: (b - a) / dx * t + a for n, a, b in zip(names, lo, hi)}

    def _at_casadi(self, i_sym: Any) -> dict[str, Any]:
        import casadi as ca

        if self.current_A.size == 1:
            return {n: float(self.params[n][0]) + 0 * i_sym for n in self.names}
        lo, hi = self.current_range_A
        i_c = ca.fmin(ca.fmax(i_sym, lo), hi)
        out = {}
        for n in self.names:
            f = self._casadi_cache.get(n)
            if f is None:
                f = ca.interpolant(f"{self.model}_{n}", "linear", [self.current_A.tolist()], self.params[n].tolist())
                self._casadi_cache[n] = f
            out[n] = f(i_c)
        return out

    # --------------------------------------------------------------- plain data
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict: model, current_A, params (lists of floats), frequency_Hz."""
        return {
            "model": self.model,
            "frequency_Hz": float(self.frequency_Hz),
            "current_A": self.current_A.tolist(),
            "params": {n: self.params[n].tolist() for n in self.names},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DamperTable:
        """Inverse of :meth:`to_dict` (extra keys such as units are ignored)."""
        for key in ("model", "current_A", "params"):
            if key not in data:
                raise ValueError(f"damper table: missing field {key!r}")
        return cls(
            model=str(data["model"]),
            current_A=np.asarray(data["current_A"], float),
            params={k: np.asarray(v, float) for k, v in dict(data["params"]).items()},
            frequency_Hz=float(data.get("frequency_Hz", 1.0)),
        )

    @classmethod
    def constant(cls, model: str, params: Mapping[str, float], current_A: float = 0.0) -> DamperTable:
        """A one-row table (parameters independent of current)."""
        return cls(model=model, current_A=np.array([current_A]), params={k: np.array([v]) for k, v in params.items()})
