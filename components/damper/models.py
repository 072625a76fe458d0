"""Pure MR-damper force laws (thesis Chapter 3; Spencer et al. 1997).

Sign convention (docs/ARCHITECTURE.md): ``x`` is the damper (suspension) deflection
``Z_s - Z_us`` [m], ``v`` its rate ``Zdot_s - Zdot_us`` [m/s], extension positive, and the
force ``F`` [N] is positive when it resists extension (a linear damper is ``F = K_d v``).
The force laws below are written in that frame; see :mod:`mr_cosim.components.damper.defaults` for
how the tech sheet's compression/rebound rows map onto it.

Every function is elementwise and side-effect free. Parameters ``p`` are a mapping such as
``DamperTable.at(i_eff)`` returns (floats, arrays, or casadi expressions). The models return
the *unsaturated* model force; :func:`saturate_force` applies the +-8896 N limit.

* NonlinHBV (Snyder et al. 2001) and modNonlinHBV (Eqs. 3.1-3.8): piecewise linear, six
  cases chosen by the sign of the piston acceleration, which the caller supplies from state
  (``accel_sign >= 0`` selects Eq. 3.7, ``< 0`` Eq. 3.8; see :func:`accel_sign_update`).
* NVEP (Snyder et al. 2001) and modNVEP (Eqs. 3.9-3.17): smooth (tanh) in ``x`` and ``v``;
  work unchanged on numpy arrays and casadi SX/MX (``xp``: see :mod:`mr_cosim.components.damper.backend`).
* Linear (the *Linear Damping* case of thesis Section 8.3, Tables 8.3 and 8.6):
  ``F = C_d v`` with ``C_d = K_d = 3035 N s/m``, "the linear damping of the damper when there
  is no current supplied" (Tables 8.1 and 8.2); independent of current and deflection.
* Modified Bouc-Wen (Spencer et al. 1997, thesis Section 3.4.2)::

      F     = c1 ydot + k1 x + f0                       (f0 = -k1 x0 of the paper)
      ydot  = (alpha z + c0 v + k0 (x - y)) / (c0 + c1)
      zdot  = -gamma |v - ydot| z |z|^(n-1) - beta (v - ydot) |z|^n + A (v - ydot)

  with internal states ``y`` [m] and ``z`` [m]. Spencer makes ``alpha, c0, c1`` affine in a
  filtered control ``u`` (``udot = -eta (u - v_cmd)``); here every parameter comes from the
  current table (linear in current between rows, i.e. piecewise affine) evaluated at the
  *effective* current, and the first-order current lag (tau = 3 ms, Section 3.5) takes the
  place of Spencer's control filter, so all models share one control filter.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from scipy.optimize import brentq

from mr_cosim.components.damper.backend import Backend, resolve_backend

__all__ = [
    "F_MAX_N",
    "yield_velocities",
    "nonlin_hbv_force",
    "mod_nonlin_hbv_force",
    "nvep_force",
    "mod_nvep_force",
    "linear_force",
    "THESIS_LINEAR_DAMPING_NSPM",
    "bouc_wen_ydot",
    "bouc_wen_zdot",
    "bouc_wen_state_derivative",
    "bouc_wen_force",
    "bouc_wen_backward_euler",
    "bouc_wen_be_residual",
    "bouc_wen_be_ydot_coefficients",
    "bouc_wen_z_bound",
    "saturate_force",
    "accel_sign_update",
]

#: Force saturation [N]: maximum tensile strength of the RD-8041 (thesis Section 6.6.1).
F_MAX_N: float = 8896.0

#: Linear damping coefficient K_d [N s/m] of thesis Tables 8.1 (quarter car) and 8.2 (full car,
#: 3035 I_4x4): "the linear damping of the damper when there is no current supplied".
THESIS_LINEAR_DAMPING_NSPM: float = 3035.0

Params = Mapping[str, Any]


def saturate_force(force_N: Any, f_max_N: float = F_MAX_N, xp: Backend | None = None) -> Any:
    """Clip a damper force to ``[-f_max_N, f_max_N]`` [N] (Section 6.6.1). Any backend."""
    b = resolve_backend(xp, force_N)
    return b.fmin(b.fmax(force_N, -f_max_N), f_max_N)


def accel_sign_update(v: float, v_prev: float, sign_prev: float) -> float:
    """Sign of the piston acceleration from the velocity history (state, not a global).

    ``+1`` if ``v > v_prev``, ``-1`` if ``v < v_prev``, else the previous sign (a held
    velocity keeps the branch it is on).
    """
    if v > v_prev:
        return 1.0
    if v < v_prev:
        return -1.0
    return 1.0 if sign_prev >= 0.0 else -1.0


# --------------------------------------------------------------------------- HBV
def yield_velocities(p: Params) -> tuple[Any, Any]:
    """Compressive and tensile yield velocities ``(v1, v2)`` [m/s] (Eqs. 3.1, 3.2).

    ``v1 = (F_y - C_pr V_0)/(C_pr - C_po)``, ``v2 = (F_y + C_pr V_0)/(C_pr - C_po)``.
    """
    den = p["C_pr"] - p["C_po"]
    return (p["F_y"] - p["C_pr"] * p["V_0"]) / den, (p["F_y"] + p["C_pr"] * p["V_0"]) / den


def nonlin_hbv_force(v: Any, accel_sign: Any, p: Params, xp: Backend | None = None) -> Any:
    """Nonlinear hysteretic biviscous force [N] (Snyder et al. 2001; Eqs. 3.7-3.8 with no shift).

    Args: ``v`` piston velocity [m/s]; ``accel_sign`` sign of the piston acceleration
    (``>= 0``: accelerating branch ``C_pr (v - V_0)`` on ``-v1 <= v <= v2``; ``< 0``:
    decelerating branch ``C_pr (v + V_0)`` on ``-v2 <= v <= v1``); ``p`` with ``C_pr, C_po,
    F_y, V_0``. Outside the pre-yield band ``F = C_po v +- F_y``.
    """
    b = resolve_backend(xp, v, accel_sign, *p.values())
    v1, v2 = yield_velocities(p)
    c_pr, c_po, f_y, v_0 = p["C_pr"], p["C_po"], p["F_y"], p["V_0"]
    post_lo = c_po * v - f_y
    post_hi = c_po * v + f_y
    f_acc = b.if_else(v <= -v1, post_lo, b.if_else(v <= v2, c_pr * (v - v_0), post_hi))
    f_dec = b.if_else(v >= v1, post_hi, b.if_else(v >= -v2, c_pr * (v + v_0), post_lo))
    return b.if_else(accel_sign >= 0, f_acc, f_dec)


def mod_nonlin_hbv_force(v: Any, accel_sign: Any, p: Params, xp: Backend | None = None) -> Any:
    """Modified nonlinear hysteretic biviscous force [N] (modNonlinHBV, Eqs. 3.1-3.8).

    Transition points ``V_l1 = -v2 + v_i``, ``V_l2 = -v1 + v_i``, ``V_r1 = v1 + v_i``,
    ``V_r2 = v2 + v_i`` (Eqs. 3.3-3.6). ``accel_sign >= 0`` (Eq. 3.7)::

        C_po (v - v_i) - F_y + c_i        v <= V_l2
        C_pr (v - v_i - V_0) + c_i        V_l2 <= v <= V_r2
        C_po (v - v_i) + F_y + c_i        V_r2 <= v

    ``accel_sign < 0`` (Eq. 3.8)::

        C_po (v - v_i) + F_y + c_i        V_r1 <= v
        C_pr (v - v_i + V_0) + c_i        V_l1 <= v <= V_r1
        C_po (v - v_i) - F_y + c_i        v <= V_l1

    ``p`` holds ``C_pr, C_po, F_y, V_0, v_i, c_i``. Continuous in ``v`` on each branch.
    """
    b = resolve_backend(xp, v, accel_sign, *p.values())
    v1, v2 = yield_velocities(p)
    v_i, c_i = p["v_i"], p["c_i"]
    c_pr, c_po, f_y, v_0 = p["C_pr"], p["C_po"], p["F_y"], p["V_0"]
    v_l1, v_l2, v_r1, v_r2 = -v2 + v_i, -v1 + v_i, v1 + v_i, v2 + v_i
    u = v - v_i
    post_lo = c_po * u - f_y + c_i
    post_hi = c_po * u + f_y + c_i
    f_acc = b.if_else(v <= v_l2, post_lo, b.if_else(v <= v_r2, c_pr * (u - v_0) + c_i, post_hi))
    f_dec = b.if_else(v >= v_r1, post_hi, b.if_else(v >= v_l1, c_pr * (u + v_0) + c_i, post_lo))
    return b.if_else(accel_sign >= 0, f_acc, f_dec)


# -------------------------------------------------------------------------- NVEP
def nvep_force(x: Any, v: Any, p: Params, xp: Backend | None = None) -> Any:
    """Nonlinear viscoelastic-plastic force [N] (Snyder et al. 2001; Eqs. 3.9-3.17 unshifted).

    ``F = S_ve (K_ve x + C_ve v) + S_vi C_vi v + F_c tanh(v / (4 eps_c))`` with
    ``S_ve = (1 - tanh((|v| - v_y)/(4 eps_y)))/2`` and ``S_vi = (1 + tanh(...))/2``.
    Args: ``x`` [m], ``v`` [m/s], ``p`` with ``K_ve, C_ve, v_y, eps_y, F_c, eps_c, C_vi``.
    Any backend (numpy or casadi).
    """
    b = resolve_backend(xp, x, v, *p.values())
    t = b.tanh((b.fabs(v) - p["v_y"]) / (4.0 * p["eps_y"]))
    s_ve = 0.5 * (1.0 - t)
    s_vi = 0.5 * (1.0 + t)
    return s_ve * (p["K_ve"] * x + p["C_ve"] * v) + s_vi * (p["C_vi"] * v) + p["F_c"] * b.tanh(v / (4.0 * p["eps_c"]))


def mod_nvep_force(x: Any, v: Any, p: Params, xp: Backend | None = None) -> Any:
    """Modified NVEP force [N] (modNVEP, Eqs. 3.9-3.17).

    ``f_pr = S_ve (K_ve x + C_ve (v - v_i))`` (3.9-3.11),
    ``S_ve = (1 - tanh((|v - v_i| - v_y)/(4 eps_y)))/2`` (3.10),
    ``f_po = S_vi C_vi (v - v_i)``, ``S_vi = (1 + tanh((|v - v_i| - v_y)/(4 eps_y)))/2``
    (3.12-3.14), ``f_c = F_c tanh((v - v_i)/(4 eps_c))`` (3.15-3.16),
    ``F = f_pr + f_po + f_c + c_i`` (3.17). Any backend (numpy or casadi).
    """
    b = resolve_backend(xp, x, v, *p.values())
    u = v - p["v_i"]
    t = b.tanh((b.fabs(u) - p["v_y"]) / (4.0 * p["eps_y"]))
    s_ve = 0.5 * (1.0 - t)
    s_vi = 0.5 * (1.0 + t)
    f_pr = s_ve * (p["K_ve"] * x + p["C_ve"] * u)
    f_po = s_vi * (p["C_vi"] * u)
    f_c = p["F_c"] * b.tanh(u / (4.0 * p["eps_c"]))
    return f_pr + f_po + f_c + p["c_i"]


# ------------------------------------------------------------------------ Linear
def linear_force(v: Any, p: Params, xp: Backend | None = None) -> Any:
    """Linear viscous damper force ``F = C_d v`` [N] (Linear Damping case, thesis Section 8.3).

    Args: ``v`` piston velocity [m/s]; ``p`` with ``C_d`` [N s/m] (Tables 8.1/8.2: K_d = 3035
    N s/m). Elementwise on floats, numpy arrays and casadi SX/MX alike: a product needs no
    backend function, so ``xp`` is accepted only for the signature the other laws share.
    Unsaturated like the other laws (:func:`saturate_force` applies the limit).
    """
    return p["C_d"] * v


# --------------------------------------------------------------------- Bouc-Wen
def bouc_wen_ydot(x: Any, v: Any, y: Any, z: Any, p: Params) -> Any:
    """Internal velocity ``ydot = (alpha z + c0 v + k0 (x - y)) / (c0 + c1)`` [m/s] (Spencer 1997)."""
    return (p["alpha"] * z + p["c0"] * v + p["k0"] * (x - y)) / (p["c0"] + p["c1"])


def _abs_pow(z: Any, n: Any, b: Backend) -> Any:
    """``|z|**n`` for the n = 2 default without a pow call (exact and symbolic-friendly)."""
    if isinstance(n, (int, float)) and float(n) == 2.0:
        return z * z
    return b.fabs(z) ** n


def bouc_wen_zdot(x: Any, v: Any, y: Any, z: Any, p: Params, xp: Backend | None = None) -> Any:
    """Evolutionary variable rate [m/s] (Spencer 1997)::

    zdot = -gamma |w| z |z|^(n-1) - beta w |z|^n + A w,   w = v - ydot
    """
    b = resolve_backend(xp, x, v, y, z, *p.values())
    w = v - bouc_wen_ydot(x, v, y, z, p)
    n = p["n"]
    zn = _abs_pow(z, n, b)
    if isinstance(n, (int, float)) and float(n) == 2.0:
        z_zn1 = z * b.fabs(z)
    else:
        z_zn1 = z * b.fabs(z) ** (n - 1.0)
    return -p["gamma"] * b.fabs(w) * z_zn1 - p["beta"] * w * zn + p["A"] * w


def bouc_wen_state_derivative(x: Any, v: Any, y: Any, z: Any, p: Params, xp: Backend | None = None) -> tuple[Any, Any]:
    """``(ydot, zdot)`` of the modified Bouc-Wen internal states (for ODE solvers)."""
    return bouc_wen_ydot(x, v, y, z, p), bouc_wen_zdot(x, v, y, z, p, xp=xp)


def bouc_wen_force(x: Any, v: Any, y: Any, z: Any, p: Params) -> Any:
    """Modified Bouc-Wen force ``F = c1 ydot + k1 x + f0`` [N] (Spencer 1997, ``f0 = -k1 x0``)."""
    return p["c1"] * bouc_wen_ydot(x, v, y, z, p) + p["k1"] * x + p["f0"]


def bouc_wen_z_bound(p: Params) -> float:
    """Envelope ``(A / (beta + gamma))^(1/n)`` [m] that ``|z|`` approaches under sustained motion."""
    return float((p["A"] / (p["beta"] + p["gamma"])) ** (1.0 / p["n"]))


def bouc_wen_be_ydot_coefficients(x: Any, v: Any, y0: Any, p: Params, h: Any) -> tuple[Any, Any]:
    """``(gain, base)`` with ``ydot1 = gain z1 + base`` for one backward-Euler step ``h`` [s].

    ``y`` enters the Spencer equations linearly, so ``y1 = y0 + h ydot1`` is eliminated
    exactly: ``ydot1 = (alpha z1 + c0 v + k0 (x - y0)) / (c0 + c1 + k0 h)``. Any backend.
    """
    den = p["c0"] + p["c1"] + p["k0"] * h
    return p["alpha"] / den, (p["c0"] * v + p["k0"] * (x - y0)) / den


def bouc_wen_be_residual(z1: Any, z0: Any, v: Any, gain: Any, base: Any, p: Params, h: Any, abs_fn: Any = abs) -> Any:
    """Backward-Euler residual ``z1 - z0 - h zdot(z1)`` [m] of the evolutionary variable.

    The one definition of the implicit step, used by the plant (:func:`bouc_wen_backward_euler`,
    floats, Brent's method) and by the fitting simulation (:mod:`mr_cosim.components.identification.bouc_wen_simulation`,
    casadi symbols); ``abs_fn`` is the backend's absolute value.
    """
    w = v - (gain * z1 + base)
    n = p["n"]
    az = abs_fn(z1)
    if isinstance(n, (int, float)) and float(n) == 2.0:
        zn, z_zn1 = z1 * z1, z1 * az
    else:
        zn, z_zn1 = az**n, z1 * az ** (n - 1.0)
    return z1 - z0 - h * (-p["gamma"] * abs_fn(w) * z_zn1 - p["beta"] * w * zn + p["A"] * w)


def bouc_wen_backward_euler(x: float, v: float, y0: float, z0: float, p: Params, h: float) -> tuple[float, float]:
    """One backward-Euler step ``h`` [s] of ``(y, z)`` with ``x``, ``v`` held (scalars).

    Backward Euler is L-stable, so the stiff ``z`` relaxation (time constant
    ``1/((beta+gamma)|w| z)``, well below 1 ms at high velocity) never destabilises the step.
    ``y`` is eliminated exactly (it enters linearly)::

        ydot1 = (alpha z1 + c0 v + k0 (x - y0)) / (c0 + c1 + k0 h),  y1 = y0 + h ydot1

    and the scalar equation ``z1 - z0 - h zdot(z1) = 0`` is solved with Brent's method on the
    Bouc-Wen envelope ``|z| <= z_u = (A/(beta+gamma))^(1/n)`` (:func:`bouc_wen_z_bound`),
    which the continuous dynamics leave invariant; ``z0`` outside it is projected onto it.
    """
    fp = {k: float(p[k]) for k in ("c0", "c1", "k0", "alpha", "gamma", "beta", "A", "n")}
    gain, base = bouc_wen_be_ydot_coefficients(x, v, y0, fp, h)

    def resid(z1: float) -> float:
        return bouc_wen_be_residual(z1, z0, v, gain, base, fp, h, abs_fn=abs)

    # |z| <= z_u is invariant for gamma >= 0, beta + gamma > 0 (DamperTable enforces it).
    # A state outside (the envelope shrinks when the current, hence beta/gamma, changes) is
    # first projected onto it. On [-z_u, z_u] the residual satisfies g(-z_u) <= 0 <= g(z_u)
    # exactly, so a root is bracketed; a wrong sign at an end can only be rounding and
    # means that end is the root.
    z_u = bouc_wen_z_bound(p)
    if not math.isfinite(z_u):
        raise FloatingPointError(f"Bouc-Wen backward Euler: non-finite z envelope for {dict(p)!r}")
    z0 = min(max(z0, -z_u), z_u)
    r_hi = resid(z_u)
    r_lo = resid(-z_u)
    if not (math.isfinite(r_hi) and math.isfinite(r_lo)):
        raise FloatingPointError(
            f"Bouc-Wen backward Euler: non-finite residual (x={x!r}, v={v!r}, y0={y0!r}, z0={z0!r}, h={h!r})"
        )
    if r_hi <= 0.0:
        z1 = z_u
    elif r_lo >= 0.0:
        z1 = -z_u
    else:
        z1 = brentq(resid, -z_u, z_u, xtol=1e-15 * z_u, maxiter=200)
    ydot1 = gain * z1 + base
    return y0 + h * ydot1, z1
