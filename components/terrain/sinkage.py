"""Static sinkage by bisection on W(z, sr) = F_z (thesis Section 5.3.2, Fig. 5.3, Appendix D).

The solver is vectorised: it bisects any batch of (F_z, sr) at once in numpy, each element
keeping its own bracket and stopping when its load residual ``|W(z, sr) - F_z|`` is within the
user tolerance [N] (Appendix D studies 10 N … 0.001 N).

Start (Appendix D "cold start"): the first trial sinkage is 1 mm. The bracket is found by
stepping from the start point in the direction of the residual with a doubling step
(1, 2, 4, … mm upwards, or down to 0) capped at :func:`max_bracket_step_m` (``R_u / 80``, 5 mm on
the thesis wheel), then bisected. A *seeded* start (the P-LUT fallback) uses the table's sinkage
as the start point and a small first step.

Root rule. W(z, sr) is not monotonic everywhere (Upland sandy loam at sr < -3.5: at 4024 N,
sr = -4.77, W = F_z at z = 0.270, 0.312 and 0.339 m). The physical sinkage is the **first root met
as the wheel sinks from the surface**: the wheel stops sinking where the soil first carries the
load. The cold start marches down from the surface on the fixed points
:func:`cold_march_points` (1, 2, 4, 8 mm, then every ``R_u / 80``) and bisects the first interval
where ``W - F_z`` changes sign, so it finds that root whenever neighbouring roots are more than one
march step apart (the closest pair met on the Table 5.1 soils is ~8 mm apart).
:func:`is_first_root` checks a seeded result against the same rule.

Limits (no NaN is ever returned):

* ``F_z <= 0`` — wheel lift-off: ``z = 0``, status :data:`LIFT_OFF` (the force model gives
  exactly zero forces there).
* ``F_z > W(R_u, sr)`` — the load exceeds what the soil can bear before the wheel sinks to its
  axle (the rigid-wheel model is only defined for ``z <= R_u``): ``z = R_u``, status
  :data:`OVER_CAPACITY`, residual ``W(R_u) - F_z < 0``.
* bracket collapsed to floating-point resolution without meeting the tolerance: status
  :data:`NOT_CONVERGED` (best sinkage and its residual are returned).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mr_cosim.components.terrain.tyre_soil import RigidWheelModel

__all__ = [
    "CONVERGED",
    "LIFT_OFF",
    "OVER_CAPACITY",
    "NOT_CONVERGED",
    "STATUS_NAMES",
    "SinkageResult",
    "static_sinkage",
    "static_sinkage_scalar",
    "COLD_START_M",
    "ROOT_RULE",
    "max_bracket_step_m",
    "cold_march_points",
    "is_first_root",
]

CONVERGED = 0
LIFT_OFF = 1
OVER_CAPACITY = 2
NOT_CONVERGED = 3
STATUS_NAMES: dict[int, str] = {
    CONVERGED: "converged",
    LIFT_OFF: "lift_off",
    OVER_CAPACITY: "over_capacity",
    NOT_CONVERGED: "not_converged",
}

#: Appendix D cold-start sinkage [m].
COLD_START_M = 1e-3
#: Largest bracketing step as a fraction of the wheel radius.
MAX_STEP_FRACTION = 1.0 / 80.0
#: The sinkage root rule (part of the P-LUT cache key: a change regenerates cached tables).
ROOT_RULE = "first-root-from-surface/march 1-2-4 mm doubling capped at R/80"


def max_bracket_step_m(radius_m: float) -> float:
    """Largest bracketing step [m] (``R_u / 80``): the resolution of the first-root rule."""
    return float(radius_m) * MAX_STEP_FRACTION


def cold_march_points(radius_m: float) -> list[float]:
    """The sinkages [m] a cold start visits going down from the surface (doubling, capped), up to R_u."""
    R = float(radius_m)
    cap = max_bracket_step_m(R)
    pts, z, step = [], COLD_START_M, COLD_START_M
    while z < R:
        pts.append(z)
        z = min(z + step, R)
        step = min(2.0 * step, cap)
    pts.append(R)
    return pts


def is_first_root(model: RigidWheelModel, F_z_N: float, sr: float, z_m: float) -> bool:
    """True when no march point below ``z_m`` (other than its own march interval) already carries F_z.

    A root found from a seed is the rule's root when ``W < F_z`` on every cold-march point below the
    march interval that contains it (see the module docstring).
    """
    F = float(F_z_N)
    W = model.forces_scalar
    for p in cold_march_points(model.wheel.radius_m):
        if p >= z_m:
            return True
        if W(p, sr)[0] - F >= 0.0:
            # an earlier point carries the load: only fine if z_m lies in the interval right after it
            return False
    return True


@dataclass(frozen=True)
class SinkageResult:
    """Result of :func:`static_sinkage`, arrays shaped like the broadcast inputs.

    Attributes:
        z_m: static sinkage [m], in [0, R_u].
        residual_N: W(z, sr) - F_z [N] at ``z_m`` (0 for lift-off).
        iterations: force-model evaluations spent per element (bracketing + bisection).
        status: CONVERGED, LIFT_OFF, OVER_CAPACITY or NOT_CONVERGED per element.
    """

    z_m: NDArray[np.float64]
    residual_N: NDArray[np.float64]
    iterations: NDArray[np.int64]
    status: NDArray[np.int8]

    @property
    def ok(self) -> NDArray[np.bool_]:
        """True where the load is balanced within tolerance (or the wheel has lifted off)."""
        return (self.status == CONVERGED) | (self.status == LIFT_OFF)

    @property
    def over_capacity(self) -> NDArray[np.bool_]:
        return self.status == OVER_CAPACITY

    @property
    def lift_off(self) -> NDArray[np.bool_]:
        return self.status == LIFT_OFF

    def status_name(self) -> NDArray[np.str_]:
        """Status names per element."""
        return np.vectorize(STATUS_NAMES.__getitem__, otypes=[str])(self.status)


def _as_float_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got non-finite values")
    return a


@dataclass
class _Batch:
    """Per-element results of a vectorised sinkage search (filled in place)."""

    z: np.ndarray
    res: np.ndarray
    iters: np.ndarray
    status: np.ndarray


def _bracket(
    model: RigidWheelModel,
    F: np.ndarray,
    s: np.ndarray,
    tol: float,
    act: np.ndarray,
    z0: np.ndarray,
    step: np.ndarray,
    cap: float,
    R: float,
    out: _Batch,
    max_evaluations: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bracket the root from the start point with a doubling step (capped at ``cap``); returns
    the elements still to bisect with their brackets ``[lo, hi]``."""
    z, res, iters, status = out.z, out.res, out.iters, out.status
    zs = z0[act]
    r0 = model.vertical_reaction(zs, s[act]) - F[act]
    iters[act] += 1
    done = np.abs(r0) <= tol
    di = act[done]
    z[di], res[di], status[di] = zs[done], r0[done], CONVERGED
    keep = ~done
    act, zs, r0 = act[keep], zs[keep], r0[keep]
    up = r0 < 0.0
    lo = np.where(up, zs, 0.0)  # W(0) = 0 < F bounds from below
    hi = np.where(up, R, zs)
    stp = step[act].copy()
    pending = np.ones(act.size, dtype=bool)
    while np.any(pending):
        idx = np.flatnonzero(pending)
        trial = np.where(up[idx], np.minimum(zs[idx] + stp[idx], R), zs[idx] - stp[idx])
        floor = ~up[idx] & (trial <= 0.0)
        pending[idx[floor]] = False  # lo = 0 already brackets from below
        ei = idx[~floor]
        tr = trial[~floor]
        if ei.size:
            rt = model.vertical_reaction(tr, s[act[ei]]) - F[act[ei]]
            iters[act[ei]] += 1
            lo[ei] = np.where(rt < 0.0, tr, lo[ei])
            hi[ei] = np.where(rt >= 0.0, tr, hi[ei])
            hit = np.abs(rt) <= tol
            z[act[ei[hit]]] = tr[hit]
            res[act[ei[hit]]] = rt[hit]
            status[act[ei[hit]]] = CONVERGED
            crossed = np.where(up[ei], rt >= 0.0, rt <= 0.0)
            # sunk to the axle and still short of the load: beyond the soil's capacity
            over = up[ei] & (tr >= R) & ~crossed & ~hit
            oi = act[ei[over]]
            z[oi], res[oi], status[oi] = R, rt[over], OVER_CAPACITY
            zs[ei] = tr
            stp[ei] = np.minimum(2.0 * stp[ei], cap)
            pending[ei[crossed | hit | over]] = False
        pending &= iters[act] < max_evaluations
    m = status[act] == NOT_CONVERGED
    return act[m], lo[m], hi[m]


def _bisect(
    model: RigidWheelModel,
    F: np.ndarray,
    s: np.ndarray,
    tol: float,
    act: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    out: _Batch,
    max_evaluations: int,
) -> None:
    """Bisection on ``[lo, hi]`` until the load tolerance, a collapsed bracket or the evaluation cap."""
    z, res, iters, status = out.z, out.res, out.iters, out.status
    while act.size:
        mid = 0.5 * (lo + hi)
        rm = model.vertical_reaction(mid, s[act]) - F[act]
        iters[act] += 1
        z[act], res[act] = mid, rm
        hit = np.abs(rm) <= tol
        status[act[hit]] = CONVERGED
        lo = np.where(rm < 0.0, mid, lo)
        hi = np.where(rm >= 0.0, mid, hi)
        collapsed = (hi - lo) <= 4.0 * np.finfo(float).eps * np.maximum(hi, 1e-300)
        stop = hit | collapsed | (iters[act] >= max_evaluations)
        act, lo, hi = act[~stop], lo[~stop], hi[~stop]


def static_sinkage(
    model: RigidWheelModel,
    F_z_N: ArrayLike,
    sr: ArrayLike,
    tol_N: float = 0.1,
    z_start_m: ArrayLike | None = None,
    first_step_m: ArrayLike | None = None,
    max_evaluations: int = 200,
) -> SinkageResult:
    """Static sinkage z [m] with ``|W(z, sr) - F_z| <= tol_N`` by vectorised bisection.

    Args:
        model: rigid-wheel force model (gives W, Eq. 5.12).
        F_z_N: wheel-centre vertical load(s) [N], any shape broadcastable with ``sr``.
        sr: slip ratio(s) [-] (Eq. 5.3).
        tol_N: load tolerance [N], > 0.
        z_start_m: first trial sinkage [m]; default the 1 mm cold start (Appendix D). Pass the
            P-LUT value for a seeded start.
        first_step_m: first bracketing step [m]; default equal to the cold start (1 mm), or
            ``max(1e-3 z_start, 1e-7 m)`` for a seeded start.
        max_evaluations: cap on force-model evaluations per element.

    Returns:
        :class:`SinkageResult` (arrays of the broadcast shape; 0-d for scalar inputs).
    """
    tol = float(tol_N)
    if not np.isfinite(tol) or tol <= 0.0:
        raise ValueError(f"tol_N must be a finite tolerance > 0 N, got {tol_N!r}")
    F = _as_float_array("F_z_N", F_z_N)
    s = _as_float_array("sr", sr)
    F, s = np.broadcast_arrays(F, s)
    shape = F.shape
    F = F.ravel().copy()
    s = s.ravel().copy()
    R = model.wheel.radius_m
    n = F.size
    seeded = z_start_m is not None
    if z_start_m is None:
        z0 = np.full(n, COLD_START_M)
    else:
        z0 = np.clip(np.broadcast_to(_as_float_array("z_start_m", z_start_m), shape).ravel(), 0.0, R).copy()
    if first_step_m is None:
        step = np.maximum(1e-3 * z0, 1e-7) if seeded else np.full(n, COLD_START_M)
    else:
        step = np.broadcast_to(_as_float_array("first_step_m", first_step_m), shape).ravel().copy()
        if np.any(step <= 0.0):
            raise ValueError("first_step_m must be > 0 m")

    cap = max_bracket_step_m(R)
    step = np.minimum(step, cap)
    out = _Batch(np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64), np.full(n, NOT_CONVERGED, dtype=np.int8))
    lift = F <= 0.0
    out.status[lift] = LIFT_OFF
    act = np.flatnonzero(~lift)
    if act.size:
        act, lo, hi = _bracket(model, F, s, tol, act, z0, step, cap, R, out, max_evaluations)
        _bisect(model, F, s, tol, act, lo, hi, out, max_evaluations)
    z, res, iters, status = out.z, out.res, out.iters, out.status
    return SinkageResult(
        z_m=z.reshape(shape),
        residual_N=res.reshape(shape),
        iterations=iters.reshape(shape),
        status=status.reshape(shape),
    )


def static_sinkage_scalar(
    model: RigidWheelModel,
    F_z_N: float,
    sr: float,
    tol_N: float = 0.1,
    z_start_m: float | None = None,
    max_evaluations: int = 200,
    first_step_m: float | None = None,
) -> tuple[float, float, int, int]:
    """Single-wheel :func:`static_sinkage` in plain floats: (z [m], residual [N], evaluations, status).

    Same algorithm (cold start at 1 mm or a seed, doubling bracket, bisection on
    ``|W - F_z| <= tol_N``), on :meth:`RigidWheelModel.forces_scalar` — the per-step cost of running
    bisection online for one wheel. ``first_step_m`` overrides the first bracketing step (the
    P-LUT fallback passes ~1.5x the Newton step estimated from the table's dz/dF_z).
    """
    tol = float(tol_N)
    if not (tol > 0.0 and tol < float("inf")):
        raise ValueError(f"tol_N must be a finite tolerance > 0 N, got {tol_N!r}")
    F, s = float(F_z_N), float(sr)
    if F != F or s != s or abs(F) == float("inf") or abs(s) == float("inf"):
        raise ValueError(f"F_z_N and sr must be finite, got F_z_N={F_z_N!r}, sr={sr!r}")
    if F <= 0.0:
        return 0.0, 0.0, 0, LIFT_OFF
    R = model.wheel.radius_m
    W = model.forces_scalar
    seeded = z_start_m is not None
    z = min(max(float(z_start_m), 0.0), R) if seeded else COLD_START_M  # type: ignore[arg-type]
    if first_step_m is not None:
        step = float(first_step_m)
        if not step > 0.0:
            raise ValueError(f"first_step_m must be > 0 m, got {first_step_m!r}")
    else:
        step = max(1e-3 * z, 1e-7) if seeded else COLD_START_M
    cap = max_bracket_step_m(R)
    step = min(step, cap)
    r = W(z, s)[0] - F
    n = 1
    if abs(r) <= tol:
        return z, r, n, CONVERGED
    if r < 0.0:
        lo, hi = z, R
        while n < max_evaluations:
            t = min(z + step, R)
            rt = W(t, s)[0] - F
            n += 1
            if abs(rt) <= tol:
                return t, rt, n, CONVERGED
            if rt >= 0.0:
                hi = t
                break
            lo = z = t
            if t >= R:
                return R, rt, n, OVER_CAPACITY
            step = min(2.0 * step, cap)
    else:
        lo, hi = 0.0, z
        while n < max_evaluations:
            t = z - step
            if t <= 0.0:
                break
            rt = W(t, s)[0] - F
            n += 1
            if abs(rt) <= tol:
                return t, rt, n, CONVERGED
            if rt <= 0.0:
                lo = t
                break
            hi = z = t
            step = min(2.0 * step, cap)
    mid, rm = z, r
    while n < max_evaluations:
        mid = 0.5 * (lo + hi)
        rm = W(mid, s)[0] - F
        n += 1
        if abs(rm) <= tol:
            return mid, rm, n, CONVERGED
        if rm < 0.0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 4.0 * 2.220446049250313e-16 * hi:
            break
    return mid, rm, n, NOT_CONVERGED
