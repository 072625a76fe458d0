"""Quarter-car vehicle model, thesis Section 4.2 (Eqs. 4.1-4.9).

Equations of motion (positive up, measured from static equilibrium; ``F_d`` [N] positive when
the damper resists extension, see docs/ARCHITECTURE.md "Conventions"):

    m_s  Z''_s  = -K_c (Z_s - Z_us) - F_d                             (Eq. 4.1)
    m_us Z''_us =  K_c (Z_s - Z_us) + F_d - K_t (Z_us - Z_r)            (Eq. 4.2)

Two formulations:

* Method 1 (Eqs. 4.3-4.5): one state space, states ``[Z_s, Z_us, Zdot_s, Zdot_us]``
  (m, m, m/s, m/s), inputs ``[F_d, Z_r]`` (N, m), outputs Eq. 4.5
  ``[Z_s, Z_us, Z_s-Z_us, Zdot_s, Zdot_us, Zdot_s-Zdot_us, Zdd_s, Zdd_us]``.
* Method 2 (Eqs. 4.6-4.9): a sprung subsystem (states ``[Z_s, Zdot_s]``, inputs
  ``[F_d, Z_us, Zdot_us]`` = thesis ``u`` then ``omega_s``) and an unsprung (wheel) subsystem
  (states ``[Z_us, Zdot_us]``, inputs ``[F_d, Z_s, Z_r]`` = ``u`` then ``omega_u``).  Each is
  usable alone (they become separate FMUs).  The wheel subsystem is shared with the full car
  (Section 4.3.2): there it sees an effective spring ``h_c^2 K_c`` and a damper force ratio
  ``h_d`` (see :mod:`mr_cosim.components.vehicle.full_car`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import eigh

from mr_cosim.components.vehicle.discretise import DiscreteLTI, StateSpace

FloatArray = NDArray[np.float64]

METHOD1_STATES = ("Z_s", "Z_us", "Zdot_s", "Zdot_us")
METHOD1_INPUTS = ("F_d", "Z_r")
#: Eq. 4.5 outputs.
METHOD1_OUTPUTS = ("Z_s", "Z_us", "x_rel", "Zdot_s", "Zdot_us", "v_rel", "Zdd_s", "Zdd_us")

SPRUNG_STATES = ("Z_s", "Zdot_s")
SPRUNG_INPUTS = ("F_d", "Z_us", "Zdot_us")
#: Eq. 4.7 outputs (Eq. 4.5 without Zdd_us).
SPRUNG_OUTPUTS = ("Z_s", "Z_us", "x_rel", "Zdot_s", "Zdot_us", "v_rel", "Zdd_s")

UNSPRUNG_STATES = ("Z_us", "Zdot_us")
UNSPRUNG_INPUTS = ("F_d", "Z_s", "Z_r")
#: Eq. 4.9 outputs (with the optional Zdd_us row).
UNSPRUNG_OUTPUTS = ("Z_us", "Zdot_us", "Zdd_us")


def _require_positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a finite value > 0, got {value!r}")
    return value


def _require_nonnegative(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0.0:
        raise ValueError(f"{name} must be a finite value >= 0, got {value!r}")
    return value


@dataclass(frozen=True)
class QuarterCarParams:
    """Quarter-car parameters, thesis Tables 4.1 and 8.1 (front-left corner of the ASM car).

    Attributes:
        m_s: sprung (quarter body) mass [kg].
        m_us: unsprung (wheel) mass [kg].
        K_c: suspension spring stiffness [N/m].
        K_t: tyre vertical stiffness [N/m].
        K_d: linear damping coefficient [N s/m] (the 0 A linear damper of Table 8.1).
        g: gravitational acceleration [m/s^2] (static equilibrium only).
    """

    m_s: float = 561.0
    m_us: float = 35.0
    K_c: float = 130_000.0
    K_t: float = 270_000.0
    K_d: float = 3035.0
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("m_s", "m_us", "K_c", "K_t"):
            object.__setattr__(self, name, _require_positive(f"QuarterCarParams.{name}", getattr(self, name)))
        for name in ("K_d", "g"):
            object.__setattr__(self, name, _require_nonnegative(f"QuarterCarParams.{name}", getattr(self, name)))


# --------------------------------------------------------------------------- Method 1
def method1_state_space(p: QuarterCarParams = QuarterCarParams()) -> StateSpace:
    """Single state-space quarter car, Eqs. 4.3-4.5.

    States ``[Z_s, Z_us, Zdot_s, Zdot_us]`` [m, m, m/s, m/s]; inputs ``[F_d, Z_r]`` [N, m];
    outputs :data:`METHOD1_OUTPUTS` [m, m, m, m/s, m/s, m/s, m/s^2, m/s^2].
    """
    ms, mus, kc, kt = p.m_s, p.m_us, p.K_c, p.K_t
    acc_s = np.array([[-kc / ms, kc / ms, 0.0, 0.0]])
    acc_us = np.array([[kc / mus, -(kc + kt) / mus, 0.0, 0.0]])
    A = np.block(
        [
            [np.zeros((2, 2)), np.eye(2)],
            [acc_s],
            [acc_us],
        ]
    )
    B = np.array(
        [
            [0.0, 0.0],
            [0.0, 0.0],
            [-1.0 / ms, 0.0],
            [1.0 / mus, kt / mus],
        ]
    )
    C = np.vstack(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [1.0, -1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [0.0, 0.0, 1.0, -1.0],
            acc_s,
            acc_us,
        ]
    )
    D = np.zeros((8, 2))
    D[6] = B[2]
    D[7] = B[3]
    return StateSpace(A, B, C, D, METHOD1_STATES, METHOD1_INPUTS, METHOD1_OUTPUTS)


# --------------------------------------------------------------------------- Method 2
def sprung_state_space(m_s: float, K_c: float) -> StateSpace:
    """Sprung-mass subsystem of Method 2, Eqs. 4.6-4.7 (``[B_s, Gamma_s]`` side by side).

    ``m_s Z''_s = -K_c (Z_s - Z_us) - F_d``.
    States ``[Z_s, Zdot_s]`` [m, m/s]; inputs ``[F_d, Z_us, Zdot_us]`` [N, m, m/s];
    outputs :data:`SPRUNG_OUTPUTS`.  Args: ``m_s`` [kg], ``K_c`` [N/m].
    (The printed ``D_s`` has eight rows with a stray ``-1``; the seven outputs of Eq. 4.7
    need ``D_s = [0, 0, 0, 0, 0, 0, -1/m_s]^T``, which is used here.)
    """
    ms = _require_positive("m_s", m_s)
    kc = _require_positive("K_c", K_c)
    A = np.array([[0.0, 1.0], [-kc / ms, 0.0]])
    B = np.array([[0.0, 0.0, 0.0], [-1.0 / ms, kc / ms, 0.0]])
    C = np.array(
        [
            [1.0, 0.0],
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [0.0, 0.0],
            [0.0, 1.0],
            [-kc / ms, 0.0],
        ]
    )
    D = np.array(
        [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [-1.0 / ms, kc / ms, 0.0],
        ]
    )
    return StateSpace(A, B, C, D, SPRUNG_STATES, SPRUNG_INPUTS, SPRUNG_OUTPUTS)


def unsprung_state_space(m_us: float, K_c: float, K_t: float, damper_ratio: float = 1.0) -> StateSpace:
    """Unsprung-mass (wheel) subsystem of Method 2, Eqs. 4.8-4.9; also the full-car wheel.

    ``m_us Z''_us = K_c (Z_s - Z_us) + r F_d - K_t (Z_us - Z_r)`` with force ratio
    ``r = damper_ratio`` (1 for the quarter car; ``h_d`` with ``K_c -> h_c^2 K_c`` and
    ``Z_s ->`` body corner displacement for the full car, Eq. 4.30).
    States ``[Z_us, Zdot_us]`` [m, m/s]; inputs ``[F_d, Z_s, Z_r]`` [N, m, m];
    outputs :data:`UNSPRUNG_OUTPUTS` [m, m/s, m/s^2].
    Args: ``m_us`` [kg], ``K_c`` [N/m], ``K_t`` [N/m], ``damper_ratio`` [-].
    """
    mus = _require_positive("m_us", m_us)
    kc = _require_positive("K_c", K_c)
    kt = _require_positive("K_t", K_t)
    r = _require_positive("damper_ratio", damper_ratio)
    acc = np.array([-(kc + kt) / mus, 0.0])
    A = np.vstack([[0.0, 1.0], acc])
    B = np.array([[0.0, 0.0, 0.0], [r / mus, kc / mus, kt / mus]])
    C = np.vstack([np.eye(2), acc])
    D = np.vstack([np.zeros((2, 3)), B[1]])
    return StateSpace(A, B, C, D, UNSPRUNG_STATES, UNSPRUNG_INPUTS, UNSPRUNG_OUTPUTS)


def method2_state_spaces(p: QuarterCarParams = QuarterCarParams()) -> tuple[StateSpace, StateSpace]:
    """``(sprung, unsprung)`` subsystems of Method 2 for parameters ``p`` (Eqs. 4.6-4.9)."""
    return sprung_state_space(p.m_s, p.K_c), unsprung_state_space(p.m_us, p.K_c, p.K_t)


def make_method1_stepper(p: QuarterCarParams = QuarterCarParams()) -> DiscreteLTI:
    """Method 1 quarter car advanced exactly with ZOH inputs ``[F_d, Z_r]``."""
    return DiscreteLTI(method1_state_space(p))


def make_sprung_stepper(p: QuarterCarParams = QuarterCarParams()) -> DiscreteLTI:
    """Sprung-mass subsystem (Eq. 4.6) advanced with ZOH inputs ``[F_d, Z_us, Zdot_us]``."""
    return DiscreteLTI(sprung_state_space(p.m_s, p.K_c))


def make_unsprung_stepper(p: QuarterCarParams = QuarterCarParams()) -> DiscreteLTI:
    """Unsprung-mass subsystem (Eq. 4.8) advanced with ZOH inputs ``[F_d, Z_s, Z_r]``."""
    return DiscreteLTI(unsprung_state_space(p.m_us, p.K_c, p.K_t))


# --------------------------------------------------------------------------- statics / modes
def mass_matrix(p: QuarterCarParams = QuarterCarParams()) -> FloatArray:
    """Mass matrix ``diag(m_s, m_us)`` [kg] for coordinates ``[Z_s, Z_us]``."""
    return np.diag([p.m_s, p.m_us])


def stiffness_matrix(p: QuarterCarParams = QuarterCarParams()) -> FloatArray:
    """Stiffness matrix [N/m] of Eqs. 4.1-4.2 for coordinates ``[Z_s, Z_us]``."""
    return np.array([[p.K_c, -p.K_c], [-p.K_c, p.K_c + p.K_t]])


def natural_frequencies_hz(p: QuarterCarParams = QuarterCarParams()) -> FloatArray:
    """Undamped natural frequencies [Hz] (body, wheel hop), ``K v = w^2 M v``, ascending."""
    w2 = eigh(stiffness_matrix(p), mass_matrix(p), eigvals_only=True)
    return np.sqrt(w2) / (2.0 * np.pi)


def mode_shapes(p: QuarterCarParams = QuarterCarParams()) -> tuple[FloatArray, FloatArray]:
    """``(omega [rad/s], shapes)``: columns of ``shapes`` are the ``[Z_s, Z_us]`` mode shapes."""
    w2, v = eigh(stiffness_matrix(p), mass_matrix(p))
    return np.sqrt(w2), v


@dataclass(frozen=True)
class QuarterCarEquilibrium:
    """Static equilibrium under gravity, absolute positions from the unloaded geometry.

    Attributes:
        Z_s_abs: sprung-mass displacement from its unloaded position [m] (negative: sinks).
        Z_us_abs: unsprung-mass displacement from its unloaded position [m].
        spring_compression: ``-(Z_s_abs - Z_us_abs)`` [m].
        tyre_compression: ``-Z_us_abs`` [m] (road at 0).
        spring_force: static spring load [N] (= m_s g).
        tyre_load: static wheel load on the road [N] (= (m_s + m_us) g).
    """

    Z_s_abs: float
    Z_us_abs: float
    spring_compression: float
    tyre_compression: float
    spring_force: float
    tyre_load: float


def static_equilibrium(p: QuarterCarParams = QuarterCarParams()) -> QuarterCarEquilibrium:
    """Solve ``K z = f_gravity`` for the static deflections under gravity (Eqs. 4.1-4.2)."""
    f = -p.g * np.array([p.m_s, p.m_us])
    z_s, z_us = np.linalg.solve(stiffness_matrix(p), f)
    spring = -(z_s - z_us)
    tyre = -z_us
    return QuarterCarEquilibrium(
        Z_s_abs=float(z_s),
        Z_us_abs=float(z_us),
        spring_compression=float(spring),
        tyre_compression=float(tyre),
        spring_force=float(p.K_c * spring),
        tyre_load=float(p.K_t * tyre),
    )


def mechanical_energy(p: QuarterCarParams, x: FloatArray, Z_r: FloatArray | float) -> FloatArray:
    """Kinetic + spring + tyre potential energy [J] about equilibrium for states ``x``.

    ``x`` has Method 1 ordering along its first axis (shape ``(4,)`` or ``(4, n)``).
    """
    x = np.asarray(x, dtype=float)
    zs, zus, vs, vus = x[0], x[1], x[2], x[3]
    return (
        0.5 * p.m_s * vs**2
        + 0.5 * p.m_us * vus**2
        + 0.5 * p.K_c * (zs - zus) ** 2
        + 0.5 * p.K_t * (zus - np.asarray(Z_r)) ** 2
    )
