"""Array backends shared by numeric (numpy) and symbolic (casadi) model code.

Model functions that the NMPC reuses (e.g. the NVEP / modNVEP damper force, Eqs. 3.9-3.17)
are written once against the small set of elementwise operations below, so the very same
function body evaluates numpy arrays for the plant and casadi ``SX``/``MX`` expressions for
the optimiser's prediction model.

Usage::

    xp = resolve_backend(None, v)      # numpy for floats/arrays, casadi for SX/MX/DM
    y = xp.tanh(v) * xp.fabs(v)

``resolve_backend`` also accepts the ``numpy`` or ``casadi`` module itself (``xp=np``),
which is how callers state a backend explicitly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

try:  # casadi is a hard dependency of the project, but keep numpy-only use importable
    import casadi as _ca
except ImportError:  # pragma: no cover - exercised only without casadi installed
    _ca = None

__all__ = [
    "Backend",
    "NUMPY",
    "MATH",
    "CASADI",
    "detect_backend_by_scan",
    "is_symbolic",
    "resolve_backend",
]


@dataclass(frozen=True)
class Backend:
    """Elementwise operations of one array library (name, tanh, |.|, min, max, select)."""

    name: str
    tanh: Callable[[Any], Any]
    fabs: Callable[[Any], Any]
    fmin: Callable[[Any, Any], Any]
    fmax: Callable[[Any, Any], Any]
    exp: Callable[[Any], Any]
    #: ``if_else(cond, a, b)``: elementwise ``a`` where ``cond`` else ``b``.
    if_else: Callable[[Any, Any, Any], Any]


def _np_if_else(cond: Any, a: Any, b: Any) -> Any:
    return np.where(cond, a, b)


NUMPY = Backend(
    name="numpy",
    tanh=np.tanh,
    fabs=np.abs,
    fmin=np.minimum,
    fmax=np.maximum,
    exp=np.exp,
    if_else=_np_if_else,
)

#: Plain-float backend (``math`` module): the same model code, ~10x faster than numpy on
#: scalars, chosen automatically when every argument is a Python/numpy scalar.
MATH = Backend(
    name="math",
    tanh=math.tanh,
    fabs=abs,
    fmin=min,
    fmax=max,
    exp=math.exp,
    if_else=lambda cond, a, b: a if cond else b,
)

if _ca is not None:
    CASADI: Backend | None = Backend(
        name="casadi",
        tanh=_ca.tanh,
        fabs=_ca.fabs,
        fmin=_ca.fmin,
        fmax=_ca.fmax,
        exp=_ca.exp,
        if_else=lambda cond, a, b: _ca.if_else(cond, a, b),
    )
    _SYMBOLIC_TYPES: tuple[type, ...] = (_ca.SX, _ca.MX, _ca.DM)
else:  # pragma: no cover
    CASADI = None
    _SYMBOLIC_TYPES = ()


def is_symbolic(value: Any) -> bool:
    """True if ``value`` is a casadi ``SX``, ``MX`` or ``DM`` object."""
    return bool(_SYMBOLIC_TYPES) and isinstance(value, _SYMBOLIC_TYPES)


def detect_backend_by_scan(*args: Any) -> Backend:
    """The general detection of :func:`resolve_backend` (``xp=None``) by ``isinstance`` scans.

    casadi if any argument is a casadi object, :data:`MATH` if all are real Python/numpy
    scalars (``int``/``float`` instances), else numpy.  :func:`resolve_backend` returns the
    same result; it only settles all-plain-float argument lists by exact type first.
    """
    if any(is_symbolic(a) for a in args):
        if CASADI is None:  # pragma: no cover
            raise ImportError("casadi is required for symbolic arguments")
        return CASADI
    if all(isinstance(a, (int, float)) for a in args):
        return MATH
    return NUMPY


#: Exact argument types that settle detection at once (:data:`MATH`): a plain ``float``/``int``
#: or a numpy ``float64`` (a ``float`` subclass) can be neither symbolic nor an array.
_PLAIN_SCALAR_TYPES: frozenset[type] = frozenset((float, int, np.float64))


def resolve_backend(xp: Backend | ModuleType | None, *args: Any) -> Backend:
    """Return the :class:`Backend` for an explicit ``xp`` or, if ``None``, for the arguments.

    Parameters
    ----------
    xp:
        ``None`` (detect: casadi if any argument is a casadi object, :data:`MATH` if all
        are real scalars, else numpy), the ``numpy``/``math``/``casadi`` module, or a
        :class:`Backend`.
    *args:
        The values the caller is about to combine (only inspected when ``xp is None``).

    The per-step plant calls pass a dozen Python floats (the damper law's inputs and table
    parameters); those are recognised by one exact-type look-up per argument before the
    general ``isinstance`` scan of :func:`detect_backend_by_scan` (same result; 0.7-0.8 us
    instead of 3.7-3.9 us CPU for 12 floats in two runs of
    ``python benchmarks/quarter_car_step.py --hot-only``).
    """
    if isinstance(xp, Backend):
        return xp
    if xp is None:
        plain = _PLAIN_SCALAR_TYPES
        for a in args:
            if type(a) not in plain:
                break
        else:
            return MATH
        return detect_backend_by_scan(*args)
    if xp is np:
        return NUMPY
    if xp is math:
        return MATH
    if _ca is not None and xp is _ca:
        return CASADI  # type: ignore[return-value]
    raise TypeError(
        f"xp: expected None, numpy, math, casadi or a mr_cosim.components.damper.backend.Backend, got {xp!r}"
    )
