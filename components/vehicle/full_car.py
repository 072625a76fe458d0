"""Seven-degree-of-freedom full-car ride model, thesis Section 4.3 (Eqs. 4.10-4.31).

Gohrle et al. (2014) form.  Body coordinates ``q = [Z_b, phi, theta]`` (heave [m], pitch
[rad], roll [rad], about the body centre of mass), wheel heights ``Z_w`` [m] in corner order
FL, FR, RL, RR.  All displacements are measured from static equilibrium, positive up.

Sign conventions (fixed by ``T_G``, Eq. 4.10; small angles):

* The body height above corner ``i`` is ``z_corner = T_G^T q``, i.e.
  ``z_FL = Z_b - l_f phi + l_fl theta``, ``z_FR = Z_b - l_f phi - l_fr theta``,
  ``z_RL = Z_b + l_r phi + l_rl theta``, ``z_RR = Z_b + l_r phi - l_rr theta``.
* **Pitch** ``phi > 0`` is **nose down**: the front corners move down by ``l_f phi``, the rear
  corners up by ``l_r phi``.  A positive pitch moment ``M_phi`` drives ``phi`` positive.
* **Roll** ``theta > 0`` is **left side up**: the left corners rise by ``l_fl theta`` /
  ``l_rl theta``, the right corners sink.

Equations of motion (Eqs. 4.10-4.17; spring forces ``F_c = K_c Z_rel,c``, damper forces
``F_d`` [N] positive resisting extension as in the quarter car):

    Theta_b q''   = -T_G (H_c F_c + H_d F_d)                                  (4.10, 4.12)
                  = -A* q + B* Z_w - T_d F_d                                  (4.13)
    Theta_w Z_w'' = -K_t (Z_w - Z_r) + H_c K_c (T_c^T q - H_c Z_w) + H_d F_d   (4.14)
    Z_rel,c = T_c^T q - H_c Z_w,  Z_rel,d = T_d^T q - H_d Z_w                  (4.15-4.17)

with ``T_c = T_G H_c``, ``T_d = T_G H_d`` and the sub-matrices of Eqs. 4.19-4.22.  (Eq. 4.13
as printed has the spring term with a ``+`` sign; the state matrix of Eq. 4.23, used here,
has the restoring ``-A*``.)

Inertia assignment: Table 8.2 lists ``J_phi = 680`` and ``J_theta = 2100`` kg m^2, while
Section 4.3.1 names ``phi`` pitch and ``theta`` roll.  For a 1880 kg saloon with a 2.7-2.9 m
wheelbase and 1.6 m track, 680 kg m^2 (radius of gyration 0.60 m) is a roll inertia and
2100 kg m^2 (1.06 m) a pitch inertia: the values come from the dSPACE ASM car, which uses the
ISO 8855 names (``phi`` roll, ``theta`` pitch).  The defaults below therefore use
``J_pitch = 2100`` and ``J_roll = 680``; both are parameters.

Method 1 (Eqs. 4.18-4.25): one 14-state system.  Method 2 (Eqs. 4.26-4.31): a body
subsystem (6 states) and four wheel subsystems; each wheel is exactly the quarter-car
unsprung subsystem :func:`mr_cosim.components.vehicle.quarter_car.unsprung_state_space` with spring
``h_c^2 K_c``, damper force ratio ``h_d`` and ``Z_s`` = the body corner height ``z_corner``
(because ``(H_c K_c T_c^T q)_i = h_c,i^2 K_c,i z_corner,i``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import eigh

from mr_cosim.components.vehicle.discretise import DiscreteLTI, StateSpace
from mr_cosim.components.vehicle.quarter_car import unsprung_state_space

FloatArray = NDArray[np.float64]

CORNERS = ("FL", "FR", "RL", "RR")
BODY_COORDS = ("Z_b", "phi", "theta")

#: Eq. 4.18 state ordering.
METHOD1_STATES = (
    "Z_b",
    "phi",
    "theta",
    "Zdot_b",
    "phidot",
    "thetadot",
    *(f"Z_w_{c}" for c in CORNERS),
    *(f"Zdot_w_{c}" for c in CORNERS),
)
METHOD1_INPUTS = (*(f"F_d_{c}" for c in CORNERS), *(f"Z_r_{c}" for c in CORNERS))
#: Eq. 4.25 outputs followed by the body corner heights z_corner = T_G^T q.
METHOD1_OUTPUTS = (
    "Z_b",
    "phi",
    "theta",
    "Zdot_b",
    "phidot",
    "thetadot",
    "Zdd_b",
    "phidd",
    "thetadd",
    *(f"Z_w_{c}" for c in CORNERS),
    *(f"Zdot_w_{c}" for c in CORNERS),
    *(f"Zdd_w_{c}" for c in CORNERS),
    *(f"x_rel_{c}" for c in CORNERS),
    *(f"v_rel_{c}" for c in CORNERS),
    *(f"z_corner_{c}" for c in CORNERS),
)

#: Eq. 4.26 body states.
BODY_STATES = ("Z_b", "phi", "theta", "Zdot_b", "phidot", "thetadot")
BODY_INPUTS = (*(f"F_d_{c}" for c in CORNERS), *(f"Z_w_{c}" for c in CORNERS), *(f"Zdot_w_{c}" for c in CORNERS))
#: Eq. 4.29 outputs followed by the body corner heights and their rates (wheel inputs).
BODY_OUTPUTS = (
    "Z_b",
    "phi",
    "theta",
    "Zdot_b",
    "phidot",
    "thetadot",
    "Zdd_b",
    "phidd",
    "thetadd",
    *(f"Z_w_{c}" for c in CORNERS),
    *(f"Zdot_w_{c}" for c in CORNERS),
    *(f"x_rel_{c}" for c in CORNERS),
    *(f"v_rel_{c}" for c in CORNERS),
    *(f"z_corner_{c}" for c in CORNERS),
    *(f"zdot_corner_{c}" for c in CORNERS),
)


def _corner_vector(name: str, value: ArrayLike, positive: bool = True, allow_zero: bool = False) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(4, float(arr))
    if arr.shape != (4,):
        raise ValueError(f"FullCarParams.{name} must be a scalar or 4 values (FL, FR, RL, RR), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"FullCarParams.{name} must be finite, got {arr!r}")
    if positive and (np.any(arr < 0.0) if allow_zero else np.any(arr <= 0.0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"FullCarParams.{name} must be {bound} at every corner, got {arr!r}")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"FullCarParams.{name} must be a finite value > 0, got {value!r}")
    return value


@dataclass(frozen=True, eq=False)
class FullCarParams:
    """Full-car parameters: thesis Table 8.2 and the geometry defaults of docs/models.md §7.4.

    Attributes (per-corner values are FL, FR, RL, RR; a scalar is broadcast):
        M_b: body mass [kg].
        J_pitch: body pitch inertia about the lateral axis [kg m^2] (see module docstring).
        J_roll: body roll inertia about the longitudinal axis [kg m^2].
        m_w: wheel (unsprung) masses [kg].
        K_c: suspension spring stiffnesses [N/m].
        K_t: tyre stiffnesses [N/m].
        K_d: linear damping coefficients [N s/m] (0 A linear damper of Table 8.2).
        l_f: distance from the centre of mass forward to the front axle [m].
        l_r: distance from the centre of mass back to the rear axle [m].
        half_track: lateral distances l_fl, l_fr, l_rl, l_rr of the wheel centres from the
            centre line [m].
        h_c: spring force ratios, diagonal of H_c [-] (Section 4.3.1: 0.65).
        h_d: damper force ratios, diagonal of H_d [-] (0.65).
        g: gravitational acceleration [m/s^2] (static equilibrium only).
    """

    M_b: float = 1880.0
    J_pitch: float = 2100.0
    J_roll: float = 680.0
    m_w: FloatArray = field(default_factory=lambda: np.array([35.0, 35.0, 32.0, 32.0]))
    K_c: FloatArray = field(default_factory=lambda: np.array([130e3, 130e3, 123e3, 123e3]))
    K_t: FloatArray = field(default_factory=lambda: np.full(4, 270e3))
    K_d: FloatArray = field(default_factory=lambda: np.full(4, 3035.0))
    l_f: float = 1.20
    l_r: float = 1.50
    half_track: FloatArray = field(default_factory=lambda: np.full(4, 0.80))
    h_c: FloatArray = field(default_factory=lambda: np.full(4, 0.65))
    h_d: FloatArray = field(default_factory=lambda: np.full(4, 0.65))
    g: float = 9.81

    def __post_init__(self) -> None:
        for name in ("M_b", "J_pitch", "J_roll", "l_f", "l_r"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        g = float(self.g)
        if not math.isfinite(g) or g < 0.0:
            raise ValueError(f"FullCarParams.g must be a finite value >= 0, got {self.g!r}")
        object.__setattr__(self, "g", g)
        for name in ("m_w", "K_c", "K_t", "half_track", "h_c", "h_d"):
            object.__setattr__(self, name, _corner_vector(name, getattr(self, name)))
        object.__setattr__(self, "K_d", _corner_vector("K_d", self.K_d, allow_zero=True))

    @property
    def wheelbase(self) -> float:
        """``l_f + l_r`` [m] (rear-axle road delay = wheelbase / speed, Section 8.2)."""
        return self.l_f + self.l_r


@dataclass(frozen=True, eq=False)
class FullCarMatrices:
    """Matrices of Eqs. 4.10-4.22 (SI units)."""

    T_G: FloatArray  # 3x4, Eq. 4.10
    T_c: FloatArray  # T_G H_c
    T_d: FloatArray  # T_G H_d
    H_c: FloatArray  # 4x4 diagonal
    H_d: FloatArray
    K_c: FloatArray  # 4x4 diagonal
    K_t: FloatArray
    Theta_b: FloatArray  # diag(M_b, J_pitch, J_roll)
    Theta_w: FloatArray  # diag(m_w)
    A_star: FloatArray  # Eq. 4.19
    B_star: FloatArray  # Eq. 4.20
    H_star: FloatArray  # Eq. 4.21
    T_star: FloatArray  # Eq. 4.22


def transformation_matrix(p: FullCarParams) -> FloatArray:
    """``T_G`` of Eq. 4.10 (3x4): rows heave, pitch moment arm, roll moment arm."""
    lfl, lfr, lrl, lrr = p.half_track
    return np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [-p.l_f, -p.l_f, p.l_r, p.l_r],
            [lfl, -lfr, lrl, -lrr],
        ]
    )


def full_car_matrices(p: FullCarParams = FullCarParams()) -> FullCarMatrices:
    """Assemble Eqs. 4.10-4.22."""
    T_G = transformation_matrix(p)
    H_c, H_d = np.diag(p.h_c), np.diag(p.h_d)
    K_c, K_t = np.diag(p.K_c), np.diag(p.K_t)
    T_c, T_d = T_G @ H_c, T_G @ H_d
    return FullCarMatrices(
        T_G=T_G,
        T_c=T_c,
        T_d=T_d,
        H_c=H_c,
        H_d=H_d,
        K_c=K_c,
        K_t=K_t,
        Theta_b=np.diag([p.M_b, p.J_pitch, p.J_roll]),
        Theta_w=np.diag(p.m_w),
        A_star=T_c @ K_c @ T_c.T,
        B_star=T_c @ K_c @ H_c,
        H_star=H_c @ K_c @ T_c.T,
        T_star=H_c @ K_c @ H_c,
    )


def method1_state_space(p: FullCarParams = FullCarParams()) -> StateSpace:
    """Single state-space full car, Eqs. 4.18-4.25.

    States :data:`METHOD1_STATES` (m, rad, rad, m/s, rad/s, rad/s, 4 x m, 4 x m/s); inputs
    ``[F_d (4) N, Z_r (4) m]``; outputs :data:`METHOD1_OUTPUTS` (Eq. 4.25 plus ``z_corner``).
    """
    m = full_car_matrices(p)
    Tb_inv = np.linalg.inv(m.Theta_b)
    Tw_inv = np.linalg.inv(m.Theta_w)
    Z34, Z43, Z33, Z44 = np.zeros((3, 4)), np.zeros((4, 3)), np.zeros((3, 3)), np.zeros((4, 4))
    body_acc = np.hstack([-Tb_inv @ m.A_star, Z33, Tb_inv @ m.B_star, Z34])
    wheel_acc = np.hstack([Tw_inv @ m.H_star, Z43, -Tw_inv @ (m.T_star + m.K_t), Z44])
    A = np.vstack(
        [
            np.hstack([Z33, np.eye(3), Z34, Z34]),
            body_acc,
            np.hstack([Z43, Z43, Z44, np.eye(4)]),
            wheel_acc,
        ]
    )
    B_body = np.hstack([-Tb_inv @ m.T_d, Z34])
    B_wheel = np.hstack([Tw_inv @ m.H_d, Tw_inv @ m.K_t])
    B = np.vstack([np.zeros((3, 8)), B_body, np.zeros((4, 8)), B_wheel])
    I14 = np.eye(14)
    x_rel = np.hstack([m.T_d.T, Z43, -m.H_d, Z44])
    v_rel = np.hstack([Z43, m.T_d.T, Z44, -m.H_d])
    corner = np.hstack([m.T_G.T, Z43, Z44, Z44])
    C = np.vstack([I14[0:6], body_acc, I14[6:14], wheel_acc, x_rel, v_rel, corner])
    D = np.zeros((C.shape[0], 8))
    D[6:9] = B_body
    D[17:21] = B_wheel
    return StateSpace(A, B, C, D, METHOD1_STATES, METHOD1_INPUTS, METHOD1_OUTPUTS)


def body_state_space(p: FullCarParams = FullCarParams()) -> StateSpace:
    """Body subsystem of Method 2, Eqs. 4.26-4.29 (``[B_b, Gamma_b]`` side by side).

    States ``[Z_b, phi, theta, Zdot_b, phidot, thetadot]``; inputs
    ``[F_d (4) N, Z_w (4) m, Zdot_w (4) m/s]``; outputs :data:`BODY_OUTPUTS` (Eq. 4.29 plus the
    corner heights ``z_corner = T_G^T q`` and rates that feed the wheel subsystems).
    """
    m = full_car_matrices(p)
    Tb_inv = np.linalg.inv(m.Theta_b)
    Z33, Z34, Z43, Z44 = np.zeros((3, 3)), np.zeros((3, 4)), np.zeros((4, 3)), np.zeros((4, 4))
    A = np.block([[Z33, np.eye(3)], [-Tb_inv @ m.A_star, Z33]])
    B = np.block(
        [
            [Z34, Z34, Z34],
            [-Tb_inv @ m.T_d, Tb_inv @ m.B_star, Z34],
        ]
    )
    C = np.vstack(
        [
            np.eye(6),
            A[3:6],
            np.zeros((8, 6)),
            np.hstack([m.T_d.T, Z43]),
            np.hstack([Z43, m.T_d.T]),
            np.hstack([m.T_G.T, Z43]),
            np.hstack([Z43, m.T_G.T]),
        ]
    )
    D = np.vstack(
        [
            np.zeros((6, 12)),
            B[3:6],
            np.hstack([Z44, np.eye(4), Z44]),
            np.hstack([Z44, Z44, np.eye(4)]),
            np.hstack([Z44, -m.H_d, Z44]),
            np.hstack([Z44, Z44, -m.H_d]),
            np.zeros((8, 12)),
        ]
    )
    return StateSpace(A, B, C, D, BODY_STATES, BODY_INPUTS, BODY_OUTPUTS)


def wheel_state_spaces(p: FullCarParams = FullCarParams()) -> tuple[StateSpace, ...]:
    """Four wheel subsystems of Method 2 (Eqs. 4.30-4.31), corners FL, FR, RL, RR.

    Each is :func:`mr_cosim.components.vehicle.quarter_car.unsprung_state_space` with spring ``h_c^2 K_c``
    and damper ratio ``h_d``; inputs ``[F_d, z_corner, Z_r]`` (N, m, m).
    """
    return tuple(
        unsprung_state_space(p.m_w[i], p.h_c[i] ** 2 * p.K_c[i], p.K_t[i], damper_ratio=p.h_d[i]) for i in range(4)
    )


def make_method1_stepper(p: FullCarParams = FullCarParams()) -> DiscreteLTI:
    """Method 1 full car advanced exactly with ZOH inputs ``[F_d (4), Z_r (4)]``."""
    return DiscreteLTI(method1_state_space(p))


def make_body_stepper(p: FullCarParams = FullCarParams()) -> DiscreteLTI:
    """Body subsystem advanced with ZOH inputs ``[F_d (4), Z_w (4), Zdot_w (4)]``."""
    return DiscreteLTI(body_state_space(p))


def make_wheel_steppers(p: FullCarParams = FullCarParams()) -> tuple[DiscreteLTI, ...]:
    """Four wheel subsystems advanced with ZOH inputs ``[F_d, z_corner, Z_r]``."""
    return tuple(DiscreteLTI(ss) for ss in wheel_state_spaces(p))


# --------------------------------------------------------------------------- statics / modes
def mass_matrix(p: FullCarParams = FullCarParams()) -> FloatArray:
    """7x7 mass matrix for coordinates ``[Z_b, phi, theta, Z_w (4)]`` [kg, kg m^2]."""
    m = full_car_matrices(p)
    return np.block([[m.Theta_b, np.zeros((3, 4))], [np.zeros((4, 3)), m.Theta_w]])


def stiffness_matrix(p: FullCarParams = FullCarParams()) -> FloatArray:
    """7x7 symmetric stiffness matrix of Eqs. 4.13-4.14 for ``[Z_b, phi, theta, Z_w]``."""
    m = full_car_matrices(p)
    return np.block([[m.A_star, -m.B_star], [-m.H_star, m.T_star + m.K_t]])


def natural_frequencies_hz(p: FullCarParams = FullCarParams()) -> FloatArray:
    """Seven undamped natural frequencies [Hz], ``K v = w^2 M v``, ascending."""
    w2 = eigh(stiffness_matrix(p), mass_matrix(p), eigvals_only=True)
    return np.sqrt(w2) / (2.0 * np.pi)


def static_response(
    p: FullCarParams,
    body_load: ArrayLike = (0.0, 0.0, 0.0),
    wheel_load: ArrayLike = (0.0, 0.0, 0.0, 0.0),
    Z_r: ArrayLike = (0.0, 0.0, 0.0, 0.0),
) -> tuple[FloatArray, FloatArray]:
    """Static ``(q, Z_w)`` under generalised loads and road heights.

    ``body_load = [F_z (N, up), M_phi (N m, nose-down positive), M_theta (N m, left-up
    positive)]`` acts on ``q``; ``wheel_load`` [N, up] on the wheels; ``Z_r`` [m] road heights.
    """
    m = full_car_matrices(p)
    f = np.concatenate(
        [np.asarray(body_load, dtype=float), np.asarray(wheel_load, dtype=float) + m.K_t @ np.asarray(Z_r, float)]
    )
    if f.shape != (7,) or not np.all(np.isfinite(f)):
        raise ValueError("body_load needs 3, wheel_load and Z_r 4 finite values each")
    sol = np.linalg.solve(stiffness_matrix(p), f)
    return sol[:3], sol[3:]


@dataclass(frozen=True, eq=False)
class FullCarEquilibrium:
    """Static equilibrium under gravity from the unloaded geometry (road at 0).

    Attributes:
        q_abs: ``[Z_b, phi, theta]`` of the loaded body [m, rad, rad].
        Z_w_abs: wheel heights [m].
        spring_force: ``K_c Z_rel,c`` per corner [N] (negative: compressed).
        tyre_load: ``K_t (Z_r - Z_w)`` per corner [N] (positive: road pushes up).
    """

    q_abs: FloatArray
    Z_w_abs: FloatArray
    spring_force: FloatArray
    tyre_load: FloatArray


def static_equilibrium(p: FullCarParams = FullCarParams()) -> FullCarEquilibrium:
    """Gravity-loaded equilibrium (body weight at the centre of mass, wheel weights)."""
    q, zw = static_response(p, body_load=(-p.M_b * p.g, 0.0, 0.0), wheel_load=-p.m_w * p.g)
    m = full_car_matrices(p)
    z_rel_c = m.T_c.T @ q - m.H_c @ zw
    return FullCarEquilibrium(q_abs=q, Z_w_abs=zw, spring_force=m.K_c @ z_rel_c, tyre_load=-m.K_t @ zw)


def mechanical_energy(p: FullCarParams, x: ArrayLike, Z_r: ArrayLike) -> FloatArray:
    """Kinetic + spring + tyre energy [J] for Method 1 states ``x`` (shape (14,) or (14, n))."""
    m = full_car_matrices(p)
    x = np.asarray(x, dtype=float)
    Z_r = np.asarray(Z_r, dtype=float)
    q, qd, zw, zwd = x[0:3], x[3:6], x[6:10], x[10:14]
    kin = 0.5 * (
        np.einsum("i...,ij,j...->...", qd, m.Theta_b, qd) + np.einsum("i...,ij,j...->...", zwd, m.Theta_w, zwd)
    )
    z_rel_c = np.tensordot(m.T_c.T, q, axes=1) - np.tensordot(m.H_c, zw, axes=1)
    tyre = zw - Z_r
    pot = 0.5 * (
        np.einsum("i...,ij,j...->...", z_rel_c, m.K_c, z_rel_c) + np.einsum("i...,ij,j...->...", tyre, m.K_t, tyre)
    )
    return kin + pot
