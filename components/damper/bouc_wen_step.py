"""The Bouc-Wen damper step as one casadi SX expression, for compiling to C (Section 3.4.2).

:meth:`mr_cosim.components.damper.mr_damper.MRDamper.step` advances the Bouc-Wen states over a
communication step in ``n_sub`` backward-Euler sub-steps, each with the current lag (exact ZOH,
Section 3.5), the table at the lagged current and the implicit ``z`` equation of
:func:`mr_cosim.components.damper.models.bouc_wen_be_residual` solved by Brent's method.  This
module writes the same step as straight-line arithmetic:

* the table at a current: piecewise-linear ramps over the rows, clamped at both ends (the
  columns that do not change with the current stay plain floats, so ``n = 2`` keeps its
  pow-free form);
* the implicit equation: the same residual, solved by a safeguarded Newton iteration of a fixed
  number of steps on the Bouc-Wen envelope ``[-z_u, z_u]`` (a Newton step leaving the bracket
  becomes a bisection), started at the previous ``z``; the two ends are taken exactly as the
  Brent path takes them;
* a flag ``ok`` that is 1 when every sub-step's last Newton step was within Brent's tolerance
  (``1e-15 z_u`` plus 4 ulp of ``z``).  The caller redoes the step by the Brent path when it is 0,
  so the compiled step is never less accurate than the interpreted one.

Units: SI (m, m/s, A, s, N).
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from mr_cosim.components.damper.models import (
    bouc_wen_be_residual,
    bouc_wen_be_ydot_coefficients,
    bouc_wen_force,
)
from mr_cosim.components.damper.table import DamperTable

__all__ = ["NEWTON_ITERATIONS", "table_at_sx", "bouc_wen_step_function", "bouc_wen_force_function"]

#: Newton iterations per sub-step: from the previous z the root is reached in 3-5 (quadratic
#: convergence); the rest absorb bisections at the kinks of |w| and |z| (tests count fallbacks).
NEWTON_ITERATIONS = 10
_EPS = 2.220446049250313e-16


def table_at_sx(table: DamperTable, i_eff: Any) -> dict[str, Any]:
    """The table's parameters at current ``i_eff`` [A] (SX), linear between rows, clamped at the
    ends (:meth:`DamperTable.at_scalar`'s interpolation); current-independent columns as floats."""
    cur = [float(c) for c in table.current_A]
    out: dict[str, Any] = {}
    for name in table.names:
        vals = [float(v) for v in table.params[name]]
        if all(v == vals[0] for v in vals):
            out[name] = vals[0]
            continue
        expr = vals[0]
        for k in range(len(cur) - 1):
            slope = (vals[k + 1] - vals[k]) / (cur[k + 1] - cur[k])
            expr = expr + slope * (ca.fmin(ca.fmax(i_eff, cur[k]), cur[k + 1]) - cur[k])
        out[name] = expr
    return out


def _z_bound(p: dict[str, Any]) -> Any:
    return (p["A"] / (p["beta"] + p["gamma"])) ** (1.0 / p["n"])


def _backward_euler_sx(x: Any, v: Any, y0: Any, z0: Any, p: dict[str, Any], h: Any, iterations: int):  # noqa: ANN202
    """``(y1, z1, ok)`` of one backward-Euler sub-step (module docstring), SX."""
    gain, base = bouc_wen_be_ydot_coefficients(x, v, y0, p, h)
    z_u = _z_bound(p)
    z0 = ca.fmin(ca.fmax(z0, -z_u), z_u)
    zs = ca.SX.sym("z")
    g_expr = bouc_wen_be_residual(zs, z0, v, gain, base, p, h, abs_fn=ca.fabs)
    pair = ca.vertcat(g_expr, ca.jacobian(g_expr, zs))

    def g(z_value: Any) -> tuple[Any, Any]:  # the residual and its slope at z_value
        out = ca.substitute(pair, zs, z_value)
        return out[0], out[1]

    r_hi, _ = g(z_u)
    r_lo, _ = g(-z_u)
    z, lo, hi, step = z0, -z_u, z_u, z_u
    for _ in range(iterations):
        r, d = g(z)
        lo = ca.if_else(r < 0, z, lo)
        hi = ca.if_else(r > 0, z, hi)
        newton = z - r / d
        bad = ca.logic_or(d <= 0, ca.logic_or(newton < lo, newton > hi))
        z_new = ca.if_else(bad, 0.5 * (lo + hi), newton)
        step = ca.fabs(z_new - z)
        z = z_new
    converged = step <= 1e-15 * z_u + 4 * _EPS * ca.fabs(z)
    z1 = ca.if_else(r_hi <= 0, z_u, ca.if_else(r_lo >= 0, -z_u, z))
    ok = ca.logic_or(ca.logic_or(r_hi <= 0, r_lo >= 0), converged)
    y1 = y0 + h * (gain * z1 + base)
    return y1, z1, ok


def bouc_wen_step_function(
    table: DamperTable, n_sub: int, tau_s: float, iterations: int = NEWTON_ITERATIONS
) -> ca.Function:
    """``bouc_wen_step(x, v, y0, z0, i0, i_cmd, dt) -> (y, z, ok)`` over ``n_sub`` sub-steps.

    ``x`` [m], ``v`` [m/s] held; ``y0``, ``z0`` [m] the Bouc-Wen states; ``i0`` [A] the effective
    current at the start, ``i_cmd`` [A] the (clipped) command; ``dt`` [s] the step.  Each sub-step
    lags the current over ``dt / n_sub`` (time constant ``tau_s``) and then solves the
    backward-Euler equation with the table at the lagged current, as ``MRDamper.step`` does.
    """
    if table.model != "BoucWen":
        raise ValueError(f"table: expected a BoucWen table, got {table.model!r}")
    if n_sub < 1:
        raise ValueError(f"n_sub: expected >= 1 sub-steps, got {n_sub!r}")
    x, v, y0, z0, i0, i_cmd, dt = (ca.SX.sym(n) for n in ("x", "v", "y0", "z0", "i0", "i_cmd", "dt"))
    h = dt / n_sub
    decay = ca.exp(-h / tau_s)
    y, z, i_e, ok = y0, z0, i0, ca.SX(1)
    for _ in range(n_sub):
        i_e = i_cmd + (i_e - i_cmd) * decay
        y, z, ok_k = _backward_euler_sx(x, v, y, z, table_at_sx(table, i_e), h, iterations)
        ok = ca.logic_and(ok, ok_k)
    return ca.Function(
        "bouc_wen_step",
        [x, v, y0, z0, i0, i_cmd, dt],
        [y, z, ok],
        ["x", "v", "y0", "z0", "i0", "i_cmd", "dt"],
        ["y", "z", "ok"],
    )


def bouc_wen_force_function(table: DamperTable, f_max_N: float) -> ca.Function:
    """``bouc_wen_force(x, v, y, z, i_eff) -> F`` [N]: the saturated Bouc-Wen force at a state."""
    x, v, y, z, i_eff = (ca.SX.sym(n) for n in ("x", "v", "y", "z", "i_eff"))
    f = bouc_wen_force(x, v, y, z, table_at_sx(table, i_eff))
    return ca.Function("bouc_wen_force", [x, v, y, z, i_eff], [ca.fmin(ca.fmax(f, -f_max_N), f_max_N)])
