"""First-order Fourier smoothing of sinusoidal damper-test displacement (thesis Section 3.4.1).

Before the piston velocity is obtained by differentiation, the measured displacement is
replaced by a first-order Fourier model (the procedure of Snyder et al. 2001 adopted in
Section 3.4.1)::

    x(t) = a0 + a1 cos(ω t) + b1 sin(ω t)                      [m]
    v(t) = ω (b1 cos(ω t) − a1 sin(ω t))                       [m/s]
    a(t) = −ω² (a1 cos(ω t) + b1 sin(ω t))                     [m/s²]

With ω known (the test-rig frequency) the fit is linear least squares; otherwise ω is found
by variable projection: for each trial ω the coefficients are the linear least-squares solution
and a bounded scalar search (``scipy.optimize.minimize_scalar``) minimises the residual around
the periodogram peak, followed by a Levenberg–Marquardt polish of all four coefficients.

Pure numpy/scipy, no file I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

__all__ = ["FourierFit", "fit_first_order_fourier", "check_time_displacement"]


@dataclass(frozen=True)
class FourierFit:
    """First-order Fourier model of a displacement signal.

    Attributes:
        a0_m: mean displacement [m].
        a1_m: cosine amplitude [m].
        b1_m: sine amplitude [m].
        omega_rad_s: angular frequency ω [rad/s].
        rms_residual_m: RMS of measured minus fitted displacement [m].
    """

    a0_m: float
    a1_m: float
    b1_m: float
    omega_rad_s: float
    rms_residual_m: float

    @property
    def frequency_Hz(self) -> float:
        """Oscillation frequency ω / 2π [Hz]."""
        return self.omega_rad_s / (2.0 * np.pi)

    @property
    def amplitude_m(self) -> float:
        """Displacement amplitude √(a1² + b1²) [m]."""
        return float(np.hypot(self.a1_m, self.b1_m))

    def displacement(self, t_s: np.ndarray) -> np.ndarray:
        """Smoothed displacement x(t) = a0 + a1 cos ωt + b1 sin ωt [m]."""
        wt = self.omega_rad_s * np.asarray(t_s, dtype=float)
        return self.a0_m + self.a1_m * np.cos(wt) + self.b1_m * np.sin(wt)

    def velocity(self, t_s: np.ndarray) -> np.ndarray:
        """Analytic derivative v(t) = ω (b1 cos ωt − a1 sin ωt) [m/s]."""
        w = self.omega_rad_s
        wt = w * np.asarray(t_s, dtype=float)
        return w * (self.b1_m * np.cos(wt) - self.a1_m * np.sin(wt))

    def acceleration(self, t_s: np.ndarray) -> np.ndarray:
        """Analytic second derivative a(t) = −ω² (a1 cos ωt + b1 sin ωt) [m/s²]."""
        w = self.omega_rad_s
        wt = w * np.asarray(t_s, dtype=float)
        return -w * w * (self.a1_m * np.cos(wt) + self.b1_m * np.sin(wt))


def check_time_displacement(t_s: np.ndarray, x_m: np.ndarray, *, min_samples: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Validate a (time, displacement) pair; return them as float arrays.

    Raises:
        ValueError: naming ``t_s``/``x_m`` when shapes differ, values are non-finite, time is not
            strictly increasing, or there are fewer than ``min_samples`` samples.
    """
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(x_m, dtype=float)
    if t.ndim != 1 or x.ndim != 1 or t.shape != x.shape:
        raise ValueError(f"t_s and x_m must be 1-D arrays of equal length, got shapes {t.shape} and {x.shape}")
    if t.size < min_samples:
        raise ValueError(f"need at least {min_samples} samples of t_s/x_m, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t_s contains NaN or infinite values")
    if not np.all(np.isfinite(x)):
        raise ValueError("x_m contains NaN or infinite values")
    if np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0))
        raise ValueError(f"t_s must be strictly increasing; t_s[{k + 1}] = {t[k + 1]} <= t_s[{k}] = {t[k]}")
    return t, x


def _linear_coefficients(t: np.ndarray, x: np.ndarray, omega: float) -> tuple[np.ndarray, float]:
    """Least-squares (a0, a1, b1) for fixed ω and the residual sum of squares."""
    wt = omega * t
    basis = np.column_stack([np.ones_like(t), np.cos(wt), np.sin(wt)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    resid = x - basis @ coef
    return coef, float(resid @ resid)


def _periodogram_peak(t: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """Angular frequency [rad/s] of the periodogram peak and the grid spacing [rad/s]."""
    n = t.size
    dt = (t[-1] - t[0]) / (n - 1)
    nfft = 8 * int(2 ** np.ceil(np.log2(n)))
    spectrum = np.abs(np.fft.rfft(x - x.mean(), n=nfft))
    freqs = np.fft.rfftfreq(nfft, d=dt)
    k = int(np.argmax(spectrum[1:])) + 1
    return 2.0 * np.pi * freqs[k], 2.0 * np.pi * (freqs[1] - freqs[0])


def _polish_omega(t: np.ndarray, x: np.ndarray, omega0: float) -> float:
    """Gauss–Newton polish of (a0, a1, b1, ω) with the analytic Jacobian.

    The bounded scalar search is limited to ~√eps relative accuracy in ω because the residual
    is flat at its minimum; the full nonlinear least-squares step is not.
    """
    coef0, _ = _linear_coefficients(t, x, omega0)

    def fun(p: np.ndarray) -> np.ndarray:
        wt = p[3] * t
        return p[0] + p[1] * np.cos(wt) + p[2] * np.sin(wt) - x

    def jac(p: np.ndarray) -> np.ndarray:
        wt = p[3] * t
        c, s = np.cos(wt), np.sin(wt)
        return np.column_stack([np.ones_like(t), c, s, t * (p[2] * c - p[1] * s)])

    sol = least_squares(fun, np.r_[coef0, omega0], jac=jac, method="lm", xtol=1e-15, ftol=1e-15)
    return float(sol.x[3])


def fit_first_order_fourier(t_s: np.ndarray, x_m: np.ndarray, frequency_Hz: float | None = None) -> FourierFit:
    """Fit x(t) = a0 + a1 cos ωt + b1 sin ωt to measured displacement (Section 3.4.1).

    Args:
        t_s: sample times [s], strictly increasing.
        x_m: measured piston displacement [m].
        frequency_Hz: known test frequency [Hz]; ``None`` fits ω too (needs ≥ ~1 cycle).

    Returns:
        The :class:`FourierFit`, whose ``velocity``/``acceleration`` are the analytic derivatives.
    """
    t, x = check_time_displacement(t_s, x_m)
    t0 = t[0]
    tt = t - t0  # conditioning; the phase is shifted back below
    if frequency_Hz is not None:
        if not np.isfinite(frequency_Hz) or frequency_Hz <= 0.0:
            raise ValueError(f"frequency_Hz must be a positive finite number, got {frequency_Hz}")
        omega = 2.0 * np.pi * float(frequency_Hz)
    else:
        span = tt[-1]
        w_peak, dw = _periodogram_peak(tt, x)
        if w_peak * span < np.pi:
            raise ValueError("cannot estimate the test frequency from less than half a cycle; pass frequency_Hz")
        res = minimize_scalar(
            lambda w: _linear_coefficients(tt, x, w)[1],
            bounds=(max(w_peak - 2.0 * dw, 0.5 * w_peak), w_peak + 2.0 * dw),
            method="bounded",
            options={"xatol": 1e-10 * w_peak},
        )
        omega = _polish_omega(tt, x, float(res.x))
    (a0, a1s, b1s), sse = _linear_coefficients(tt, x, omega)
    # rotate the phase from the shifted time origin back to t = 0
    c, s = np.cos(omega * t0), np.sin(omega * t0)
    a1 = a1s * c - b1s * s
    b1 = a1s * s + b1s * c
    return FourierFit(float(a0), float(a1), float(b1), omega, float(np.sqrt(sse / t.size)))
