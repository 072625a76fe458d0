"""Ride metrics: thesis KPIs (Eqs. 6.1-6.2), energy (Eq. 8.2), settling time, spectra, ISO 2631-1.

Thesis KPIs (Section 6.3, Anderson and Harty 2010)
--------------------------------------------------
The sprung-mass acceleration is filtered with a 4-pole Butterworth at 3 Hz (low-pass for
KPI1, high-pass for KPI2), zero phase (MATLAB ``filtfilt``; here ``scipy.signal.sosfiltfilt``
of the same digital Butterworth, designed for the signal's own sampling rate -- the thesis's
is 1000 Hz -- with MATLAB's end treatment: odd reflection over 3 (nfilt - 1) = 12 samples
and steady-state initial conditions), then::

    RMS_f = sqrt( int_0^t filt(Zdd_s)^2 dt / t )
    KPI1  = (5 - RMS_lp) * 2          (Eq. 6.1; 5 m/s^2 = ISO 2631 severe discomfort, 1 h)
    KPI2  = (3 - RMS_hp) * 10 / 3     (Eq. 6.2)

both clipped to 0 ... 10 (10 = no acceleration). The acceleration enters in m/s^2 as written;
``acceleration_unit="g"`` reads it in standard gravities instead, the convention the levels of
the thesis's Table 8.8 imply (docs/studies.md, "KPI units").  The integral is the rectangle sum
``sum f_k^2 dt`` over the ``N`` samples and ``t = N dt``, i.e. ``RMS_f`` is the RMS of the
filtered samples.  :func:`kpi_time_series` gives the running value KPI(t_k) the thesis plots
(Figs. 8.2e-f), computed from the zero-phase filtered whole record.

Energy (Eq. 8.2)
----------------
``E = int_0^t V I dt`` with ``V = 12 V``.  ``rule="zoh"`` (default) holds each current sample
until the next time stamp (left rectangles), matching a zero-order-hold current (Eq. 6.8);
``rule="trapezoid"`` uses the trapezoid rule.

Settling time
-------------
The 2 % settling time of a response ``y(t)`` (thesis Tables 8.3, 8.6: sprung displacement) is
the time, measured from ``t_start_s`` (default the first sample; the thesis bump starts at
0.4 s), after which ``|y - y_final|`` stays within ``fraction * max|y - y_final|`` -- 2 % of the
*peak deviation from the final value* over ``t >= t_start_s``.  This works for a step bump
(final value = bump height, peak deviation ~ step size) and a round bump (final value 0, where
a "2 % of the step" band would be empty).  ``y_final`` defaults to the last sample; pass it
explicitly when known (e.g. the road's final height).  The exit from the band is located by
linear interpolation between samples.  A record still outside the band at its end returns
``math.inf``.

ISO 2631-1 W_k (docs/models.md §6, ISO 8041 filter form)
-----------------------------------------------------
``W_k(s) = H_h H_l H_t H_s`` with band-limiting high-pass ``f1 = 0.4 Hz`` and low-pass
``f2 = 100 Hz`` (Q = 1/sqrt 2), acceleration-velocity transition ``f3 = f4 = 12.5 Hz``,
``Q4 = 0.63`` and upward step ``f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91``, gain 1.
It is discretised with the bilinear transform after prewarping every corner frequency
(``w' = 2 fs tan(w / (2 fs))``), via ``scipy.signal.bilinear_zpk`` and ``zpk2sos``, and applied
causally (``sosfilt``), so ``fs`` must exceed ``2 f2 = 200 Hz``.  The weighted RMS is
``a_w = sqrt(mean(a_wk^2))`` and ``VDV = (int a_wk^4 dt)^(1/4)`` [m/s^1.75].

Ride-handling (Section 2.2)
---------------------------
Suspension working space = RMS and peak of ``|Z_s - Z_us|``; dynamic tyre load = RMS (and
peak) of ``K_t (Z_us - Z_r)`` (displacements from static equilibrium), absolute and relative
to the static tyre load; a relative peak >= 1 means the (linear) tyre would lift off.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import fft as sp_fft
from scipy import integrate, signal

__all__ = [
    "THESIS_FS_HZ",
    "KPI_CUTOFF_HZ",
    "KPI_FILTER_ORDER",
    "KPI1_RMS_LIMIT_MPS2",
    "KPI2_RMS_LIMIT_MPS2",
    "DAMPER_VOLTAGE_V",
    "WK_PARAMETERS",
    "kpi_filter_sos",
    "kpi_filtered_acceleration",
    "kpi_from_rms",
    "KPI_ACCELERATION_UNITS",
    "STANDARD_GRAVITY_MPS2",
    "kpi_input",
    "kpi1",
    "kpi2",
    "kpi_time_series",
    "damper_energy_J",
    "damper_energy_series_J",
    "settling_time_s",
    "rms",
    "peak_abs",
    "amplitude_spectrum",
    "wk_analog_response",
    "wk_sos",
    "wk_weighted_acceleration",
    "wk_weighted_rms",
    "vibration_dose_value",
    "suspension_working_space",
    "dynamic_tyre_load",
    "sampling_rate_hz",
    "ride_kpis",
]

#: Sampling rate of the thesis's KPI filters [Hz] (Section 6.3).
THESIS_FS_HZ: float = 1000.0
#: Cut-off of the KPI Butterworth filters [Hz] (Eqs. 6.1-6.2).
KPI_CUTOFF_HZ: float = 3.0
#: Order ("4 pole") of the KPI Butterworth filters.
KPI_FILTER_ORDER: int = 4
#: RMS [m/s^2] at which KPI1 reaches 0 (Eq. 6.1).
KPI1_RMS_LIMIT_MPS2: float = 5.0
#: RMS [m/s^2] at which KPI2 reaches 0 (Eq. 6.2).
KPI2_RMS_LIMIT_MPS2: float = 3.0
#: Damper supply voltage of Eq. 8.2 [V].
DAMPER_VOLTAGE_V: float = 12.0

#: ISO 2631-1 W_k filter constants (frequencies in Hz), docs/models.md §6.
WK_PARAMETERS: dict[str, float] = {
    "f1": 0.4,
    "Q1": 1.0 / math.sqrt(2.0),
    "f2": 100.0,
    "Q2": 1.0 / math.sqrt(2.0),
    "f3": 12.5,
    "f4": 12.5,
    "Q4": 0.63,
    "f5": 2.37,
    "Q5": 0.91,
    "f6": 3.35,
    "Q6": 0.91,
}

Band = Literal["low", "high"]


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _signal(name: str, x: ArrayLike, min_len: int = 1) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {arr.shape}")
    if arr.size < min_len:
        raise ValueError(f"{name} needs at least {min_len} samples, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN/inf)")
    return arr


def _same_length(**arrays: np.ndarray) -> None:
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) > 1:
        raise ValueError(f"signals must have the same length, got {sizes}")


def sampling_rate_hz(t_s: ArrayLike, rtol: float = 1e-6) -> float:
    """Sampling rate [Hz] of a strictly increasing, uniformly sampled time vector ``t_s``."""
    t = _signal("t_s", t_s, min_len=2)
    dt = np.diff(t)
    if np.any(dt <= 0.0):
        raise ValueError("t_s must be strictly increasing")
    mean = float(np.mean(dt))
    if np.max(np.abs(dt - mean)) > rtol * mean:
        raise ValueError(
            f"t_s must be uniformly sampled (spacing varies by more than {rtol:g} relative); resample first"
        )
    return 1.0 / mean


# --------------------------------------------------------------------------------------------
# thesis KPIs
# --------------------------------------------------------------------------------------------
def kpi_filter_sos(
    fs_hz: float = THESIS_FS_HZ,
    band: Band = "low",
    cutoff_hz: float = KPI_CUTOFF_HZ,
    order: int = KPI_FILTER_ORDER,
) -> np.ndarray:
    """Digital Butterworth of the KPIs as second-order sections (``scipy.signal.butter``)."""
    fs = _positive("fs_hz", fs_hz)
    fc = _positive("cutoff_hz", cutoff_hz)
    if band not in ("low", "high"):
        raise ValueError(f"band must be 'low' (KPI1) or 'high' (KPI2), got {band!r}")
    if fc >= 0.5 * fs:
        raise ValueError(f"fs_hz ({fs} Hz) must exceed twice cutoff_hz ({fc} Hz)")
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    return signal.butter(int(order), fc, btype="lowpass" if band == "low" else "highpass", fs=fs, output="sos")


def _padlen(order: int) -> int:
    """MATLAB ``filtfilt``'s end-padding length 3 (nfilt - 1) with nfilt = order + 1."""
    return 3 * int(order)


def kpi_filtered_acceleration(
    acceleration_mps2: ArrayLike,
    fs_hz: float = THESIS_FS_HZ,
    band: Band = "low",
    cutoff_hz: float = KPI_CUTOFF_HZ,
    order: int = KPI_FILTER_ORDER,
) -> np.ndarray:
    """Zero-phase (forward-backward) Butterworth filtered acceleration ``filt(Zdd_s)`` [m/s^2].

    The forward-backward pass squares the magnitude response: ``|H_ff(f)| = |H(f)|^2``.
    """
    sos = kpi_filter_sos(fs_hz, band, cutoff_hz, order)
    pad = _padlen(order)
    a = _signal("acceleration_mps2", acceleration_mps2)
    if a.size <= pad:
        raise ValueError(
            f"acceleration_mps2 needs more than {pad} samples for the zero-phase order-{order} filter, got {a.size}"
        )
    return signal.sosfiltfilt(sos, a, padtype="odd", padlen=pad)


def kpi_from_rms(rms_mps2: float, limit_mps2: float) -> float:
    """Score ``10 (limit - RMS) / limit`` clipped to 0 ... 10 (Eq. 6.1: limit 5, Eq. 6.2: limit 3)."""
    limit = _positive("limit_mps2", limit_mps2)
    r = float(rms_mps2)
    if not math.isfinite(r) or r < 0.0:
        raise ValueError(f"rms_mps2 must be finite and >= 0, got {rms_mps2!r}")
    return float(min(10.0, max(0.0, 10.0 * (limit - r) / limit)))


#: Units the KPI equations may read the acceleration in: SI (the default, as Eqs. 6.1/6.2 and
#: their "5 m/s^2" limit are written) or standard gravities (the convention Table 8.8's levels
#: imply for the quarter car; docs/studies.md, "KPI units").
KPI_ACCELERATION_UNITS: tuple[str, ...] = ("m/s2", "g")
STANDARD_GRAVITY_MPS2: float = 9.80665


def kpi_input(acceleration_mps2: ArrayLike, acceleration_unit: str = "m/s2") -> np.ndarray:
    """The acceleration [m/s^2] expressed in ``acceleration_unit`` for Eqs. 6.1/6.2."""
    if acceleration_unit not in KPI_ACCELERATION_UNITS:
        raise ValueError(f"acceleration_unit: expected one of {KPI_ACCELERATION_UNITS}, got {acceleration_unit!r}")
    a = _signal("acceleration_mps2", acceleration_mps2)
    return a / STANDARD_GRAVITY_MPS2 if acceleration_unit == "g" else a


def kpi1(acceleration_mps2: ArrayLike, fs_hz: float = THESIS_FS_HZ, acceleration_unit: str = "m/s2") -> float:
    """KPI1 of Eq. 6.1 (primary ride, 3 Hz low-pass), 0 ... 10; the RMS in ``acceleration_unit``."""
    f = kpi_filtered_acceleration(kpi_input(acceleration_mps2, acceleration_unit), fs_hz, "low")
    return kpi_from_rms(math.sqrt(float(np.mean(f**2))), KPI1_RMS_LIMIT_MPS2)


def kpi2(acceleration_mps2: ArrayLike, fs_hz: float = THESIS_FS_HZ, acceleration_unit: str = "m/s2") -> float:
    """KPI2 of Eq. 6.2 (secondary ride, 3 Hz high-pass), 0 ... 10; the RMS in ``acceleration_unit``."""
    f = kpi_filtered_acceleration(kpi_input(acceleration_mps2, acceleration_unit), fs_hz, "high")
    return kpi_from_rms(math.sqrt(float(np.mean(f**2))), KPI2_RMS_LIMIT_MPS2)


def kpi_time_series(
    acceleration_mps2: ArrayLike,
    fs_hz: float = THESIS_FS_HZ,
    which: int = 1,
    acceleration_unit: str = "m/s2",
) -> np.ndarray:
    """Running KPI(t_k) of Eq. 6.1 (``which=1``) or 6.2 (``which=2``), t_k = (k+1)/fs.

    The last element equals :func:`kpi1` / :func:`kpi2` of the whole record.
    """
    if which not in (1, 2):
        raise ValueError(f"which must be 1 (Eq. 6.1) or 2 (Eq. 6.2), got {which!r}")
    f = kpi_filtered_acceleration(
        kpi_input(acceleration_mps2, acceleration_unit), fs_hz, "low" if which == 1 else "high"
    )
    limit = KPI1_RMS_LIMIT_MPS2 if which == 1 else KPI2_RMS_LIMIT_MPS2
    running_rms = np.sqrt(np.cumsum(f**2) / np.arange(1, f.size + 1))
    return np.clip(10.0 * (limit - running_rms) / limit, 0.0, 10.0)


# --------------------------------------------------------------------------------------------
# energy
# --------------------------------------------------------------------------------------------
def _energy_inputs(t_s: ArrayLike, current_A: ArrayLike, voltage_V: float | ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    t = _signal("t_s", t_s, min_len=1)
    i = _signal("current_A", current_A, min_len=1)
    _same_length(t_s=t, current_A=i)
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise ValueError("t_s must be strictly increasing")
    v = np.asarray(voltage_V, dtype=float)
    if v.ndim not in (0, 1) or (v.ndim == 1 and v.size != t.size) or not np.all(np.isfinite(v)):
        raise ValueError("voltage_V must be a finite scalar or an array as long as t_s")
    return t, i * v


def damper_energy_series_J(
    t_s: ArrayLike,
    current_A: ArrayLike,
    voltage_V: float | ArrayLike = DAMPER_VOLTAGE_V,
    rule: Literal["zoh", "trapezoid"] = "zoh",
) -> np.ndarray:
    """Cumulative electrical energy E(t_k) = int_0^t_k V I dt [J] (Eq. 8.2); E(t_0) = 0.

    ``rule="zoh"``: current sample k held on [t_k, t_{k+1}); ``"trapezoid"``: trapezoid rule.
    """
    t, p = _energy_inputs(t_s, current_A, voltage_V)
    if rule == "zoh":
        return np.concatenate(([0.0], np.cumsum(p[:-1] * np.diff(t))))
    if rule == "trapezoid":
        return integrate.cumulative_trapezoid(p, t, initial=0.0)
    raise ValueError(f"rule must be 'zoh' or 'trapezoid', got {rule!r}")


def damper_energy_J(
    t_s: ArrayLike,
    current_A: ArrayLike,
    voltage_V: float | ArrayLike = DAMPER_VOLTAGE_V,
    rule: Literal["zoh", "trapezoid"] = "zoh",
) -> float:
    """Total electrical energy over the record [J] (Eq. 8.2); see :func:`damper_energy_series_J`."""
    return float(damper_energy_series_J(t_s, current_A, voltage_V, rule)[-1])


# --------------------------------------------------------------------------------------------
# time-domain response metrics
# --------------------------------------------------------------------------------------------
def settling_time_s(
    t_s: ArrayLike,
    y: ArrayLike,
    fraction: float = 0.02,
    final_value: float | None = None,
    t_start_s: float | None = None,
) -> float:
    """Settling time [s] from ``t_start_s`` into the band ``fraction * peak deviation``.

    See the module docstring for the definition.  Returns 0.0 if the response never leaves
    the band after ``t_start_s``, ``math.inf`` if it is outside the band at the last sample.
    """
    t = _signal("t_s", t_s, min_len=2)
    x = _signal("y", y, min_len=2)
    _same_length(t_s=t, y=x)
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("t_s must be strictly increasing")
    frac = _positive("fraction", fraction)
    if frac >= 1.0:
        raise ValueError(f"fraction must be < 1, got {fraction!r}")
    y_final = float(x[-1]) if final_value is None else float(final_value)
    if not math.isfinite(y_final):
        raise ValueError(f"final_value must be finite, got {final_value!r}")
    t0 = float(t[0]) if t_start_s is None else float(t_start_s)
    if not (t[0] <= t0 < t[-1]):
        raise ValueError(f"t_start_s must lie in [t_s[0], t_s[-1]), got {t_start_s!r}")
    keep = t >= t0
    tt, dev = t[keep], np.abs(x[keep] - y_final)
    peak = float(dev.max())
    if peak == 0.0:
        return 0.0
    band = frac * peak
    outside = np.flatnonzero(dev > band)
    last = int(outside[-1])
    if last == dev.size - 1:
        return math.inf
    # linear interpolation of the exit from the band between samples last and last+1
    d0, d1 = dev[last], dev[last + 1]
    w = (d0 - band) / (d0 - d1) if d0 != d1 else 0.0
    return float(tt[last] + w * (tt[last + 1] - tt[last]) - t0)


def rms(x: ArrayLike) -> float:
    """Root mean square of the samples, sqrt(mean(x^2)) (units of x)."""
    a = _signal("x", x)
    return float(np.sqrt(np.mean(a**2)))


def peak_abs(x: ArrayLike) -> float:
    """Largest absolute sample, max|x| (units of x)."""
    return float(np.max(np.abs(_signal("x", x))))


def amplitude_spectrum(
    x: ArrayLike, fs_hz: float = THESIS_FS_HZ, remove_mean: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """One-sided FFT amplitude spectrum (Fig. 8.5): ``(f_hz, amplitude)``.

    Scaled so that a sinusoid ``a cos(2 pi f_k t)`` at a bin frequency gives ``a`` at f_k and
    a constant ``c`` gives ``c`` at 0 Hz: ``2|X_k|/N`` except the DC and (even N) Nyquist bins,
    ``|X_k|/N``.  No window (rectangular).
    """
    a = _signal("x", x, min_len=2)
    fs = _positive("fs_hz", fs_hz)
    if remove_mean:
        a = a - a.mean()
    n = a.size
    amp = np.abs(sp_fft.rfft(a)) / n
    if n % 2 == 0:
        amp[1:-1] *= 2.0
    else:
        amp[1:] *= 2.0
    return sp_fft.rfftfreq(n, d=1.0 / fs), amp


# --------------------------------------------------------------------------------------------
# ISO 2631-1 W_k
# --------------------------------------------------------------------------------------------
def wk_analog_response(f_hz: ArrayLike) -> np.ndarray:
    """Complex analog W_k(j 2 pi f) of ISO 2631-1 (docs/models.md §6 form), f in Hz."""
    f = np.asarray(f_hz, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise ValueError("f_hz must be finite and >= 0")
    p = WK_PARAMETERS
    s = 2j * np.pi * f
    w = {k: 2.0 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    h_h = s**2 / (s**2 + w["f1"] * s / p["Q1"] + w["f1"] ** 2)
    h_l = w["f2"] ** 2 / (s**2 + w["f2"] * s / p["Q2"] + w["f2"] ** 2)
    h_t = (1.0 + s / w["f3"]) / (1.0 + s / (p["Q4"] * w["f4"]) + s**2 / w["f4"] ** 2)
    h_s = (
        (w["f5"] ** 2 / w["f6"] ** 2)
        * (1.0 + s / (p["Q5"] * w["f5"]) + s**2 / w["f5"] ** 2)
        / (1.0 + s / (p["Q6"] * w["f6"]) + s**2 / w["f6"] ** 2)
    )
    return h_h * h_l * h_t * h_s


def wk_sos(fs_hz: float = THESIS_FS_HZ) -> np.ndarray:
    """Digital W_k as second-order sections: corner-prewarped bilinear transform (module doc)."""
    fs = _positive("fs_hz", fs_hz)
    p = WK_PARAMETERS
    if fs <= 2.0 * p["f2"]:
        raise ValueError(
            f"fs_hz must exceed {2.0 * p['f2']:g} Hz (twice the W_k band limit f2 = {p['f2']} Hz), got {fs}"
        )

    def warp(f: float) -> float:
        return 2.0 * fs * math.tan(math.pi * f / fs)

    w1, w2, w3, w4, w5, w6 = (warp(p[k]) for k in ("f1", "f2", "f3", "f4", "f5", "f6"))
    zeros = np.concatenate(
        (
            [0.0, 0.0],  # H_h: s^2
            [-w3],  # H_t: (s + w3)
            np.roots([1.0, w5 / p["Q5"], w5**2]),  # H_s numerator
        )
    )
    poles = np.concatenate(
        (
            np.roots([1.0, w1 / p["Q1"], w1**2]),
            np.roots([1.0, w2 / p["Q2"], w2**2]),
            np.roots([1.0, w4 / p["Q4"], w4**2]),
            np.roots([1.0, w6 / p["Q6"], w6**2]),
        )
    )
    # gains: H_h 1, H_l w2^2, H_t w4^2 / w3, H_s 1 (monic numerator and denominator)
    gain = w2**2 * w4**2 / w3
    zd, pd, kd = signal.bilinear_zpk(zeros, poles, gain, fs)
    return signal.zpk2sos(zd, pd, kd)


def wk_weighted_acceleration(acceleration_mps2: ArrayLike, fs_hz: float = THESIS_FS_HZ) -> np.ndarray:
    """W_k-weighted acceleration a_wk(t) [m/s^2] (causal, zero initial state)."""
    sos = wk_sos(fs_hz)
    return signal.sosfilt(sos, _signal("acceleration_mps2", acceleration_mps2, min_len=2))


def wk_weighted_rms(acceleration_mps2: ArrayLike, fs_hz: float = THESIS_FS_HZ) -> float:
    """ISO 2631-1 frequency-weighted RMS a_w [m/s^2] with W_k."""
    aw = wk_weighted_acceleration(acceleration_mps2, fs_hz)
    return float(np.sqrt(np.mean(aw**2)))


def vibration_dose_value(acceleration_mps2: ArrayLike, fs_hz: float = THESIS_FS_HZ) -> float:
    """ISO 2631-1 vibration dose value VDV = (int a_wk^4 dt)^(1/4) [m/s^1.75] with W_k."""
    aw = wk_weighted_acceleration(acceleration_mps2, fs_hz)
    return float((np.sum(aw**4) / _positive("fs_hz", fs_hz)) ** 0.25)


# --------------------------------------------------------------------------------------------
# ride-handling
# --------------------------------------------------------------------------------------------
def suspension_working_space(x_rel_m: ArrayLike) -> dict[str, float]:
    """RMS and peak of the suspension deflection Z_s - Z_us [m]."""
    x = _signal("x_rel_m", x_rel_m)
    return {"sws_rms_m": rms(x), "sws_peak_m": peak_abs(x)}


def dynamic_tyre_load(
    z_us_m: ArrayLike, z_r_m: ArrayLike, k_t_N_per_m: float, static_load_N: float
) -> dict[str, float]:
    """Dynamic tyre load K_t (Z_us - Z_r) [N]: RMS, and RMS / peak relative to the static load."""
    zu = _signal("z_us_m", z_us_m)
    zr = _signal("z_r_m", z_r_m)
    _same_length(z_us_m=zu, z_r_m=zr)
    kt = _positive("k_t_N_per_m", k_t_N_per_m)
    f0 = _positive("static_load_N", static_load_N)
    dyn = kt * (zu - zr)
    r = rms(dyn)
    return {"dtl_rms_N": r, "dtl_rms_rel": r / f0, "dtl_peak_rel": peak_abs(dyn) / f0}


# --------------------------------------------------------------------------------------------
# all at once
# --------------------------------------------------------------------------------------------
def ride_kpis(
    t_s: ArrayLike,
    zdd_s_mps2: ArrayLike,
    *,
    z_s_m: ArrayLike | None = None,
    current_A: ArrayLike | None = None,
    x_rel_m: ArrayLike | None = None,
    z_us_m: ArrayLike | None = None,
    z_r_m: ArrayLike | None = None,
    k_t_N_per_m: float | None = None,
    static_tyre_load_N: float | None = None,
    voltage_V: float = DAMPER_VOLTAGE_V,
    settling_final_value_m: float | None = None,
    settling_start_s: float | None = None,
    settling_fraction: float = 0.02,
) -> dict[str, float]:
    """Every ride metric that the given signals allow, as a flat dict of floats.

    Always (from the uniformly sampled ``t_s`` and sprung acceleration ``zdd_s_mps2``):
    ``kpi1``, ``kpi2``, ``acc_rms_mps2``, ``acc_peak_mps2``, ``wk_rms_mps2``,
    ``vdv_mps175`` (the last two only if fs > 200 Hz).  With ``current_A``: ``energy_J``
    (ZOH rule).  With ``z_s_m``: ``settling_time_s`` (may be ``inf``) and
    ``z_s_peak_m``.  With ``x_rel_m``: ``sws_rms_m``, ``sws_peak_m``.  With ``z_us_m``,
    ``z_r_m``, ``k_t_N_per_m`` and ``static_tyre_load_N``: ``dtl_rms_N``, ``dtl_rms_rel``,
    ``dtl_peak_rel``.
    """
    t = _signal("t_s", t_s, min_len=2)
    acc = _signal("zdd_s_mps2", zdd_s_mps2)
    _same_length(t_s=t, zdd_s_mps2=acc)
    fs = sampling_rate_hz(t)
    out: dict[str, float] = {
        "kpi1": kpi1(acc, fs),
        "kpi2": kpi2(acc, fs),
        "acc_rms_mps2": rms(acc),
        "acc_peak_mps2": peak_abs(acc),
    }
    if fs > 2.0 * WK_PARAMETERS["f2"]:
        out["wk_rms_mps2"] = wk_weighted_rms(acc, fs)
        out["vdv_mps175"] = vibration_dose_value(acc, fs)
    if current_A is not None:
        i = _signal("current_A", current_A)
        _same_length(t_s=t, current_A=i)
        out["energy_J"] = damper_energy_J(t, i, voltage_V)
    if z_s_m is not None:
        zs = _signal("z_s_m", z_s_m)
        _same_length(t_s=t, z_s_m=zs)
        out["settling_time_s"] = settling_time_s(t, zs, settling_fraction, settling_final_value_m, settling_start_s)
        out["z_s_peak_m"] = peak_abs(zs)
    if x_rel_m is not None:
        xr = _signal("x_rel_m", x_rel_m)
        _same_length(t_s=t, x_rel_m=xr)
        out.update(suspension_working_space(xr))
    tyre = (z_us_m, z_r_m, k_t_N_per_m, static_tyre_load_N)
    if any(v is not None for v in tyre):
        if any(v is None for v in tyre):
            raise ValueError("dynamic tyre load needs all of z_us_m, z_r_m, k_t_N_per_m and static_tyre_load_N")
        zu = _signal("z_us_m", z_us_m)
        _same_length(t_s=t, z_us_m=zu)
        out.update(dynamic_tyre_load(zu, z_r_m, k_t_N_per_m, static_tyre_load_N))  # type: ignore[arg-type]
    return out
