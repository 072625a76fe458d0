"""Ride KPIs (Eqs. 6.1-6.2), energy (Eq. 8.2), settling time, spectrum, ISO 2631-1 W_k."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize, signal

from mr_cosim.components.metrics.ride import (
    amplitude_spectrum,
    damper_energy_J,
    damper_energy_series_J,
    dynamic_tyre_load,
    kpi1,
    kpi2,
    kpi_filtered_acceleration,
    kpi_from_rms,
    kpi_time_series,
    peak_abs,
    ride_kpis,
    rms,
    sampling_rate_hz,
    settling_time_s,
    suspension_working_space,
    vibration_dose_value,
    wk_analog_response,
    wk_sos,
    wk_weighted_acceleration,
    wk_weighted_rms,
)

FS = 1000.0


def butter_mag2(f: float, fc: float = 3.0, n: int = 4, fs: float = FS, high: bool = False) -> float:
    """|H|^2 of the bilinear (prewarped) digital Butterworth, written from its closed form."""
    r = math.tan(math.pi * f / fs) / math.tan(math.pi * fc / fs)
    if high:
        r = 1.0 / r
    return 1.0 / (1.0 + r ** (2 * n))


def sine(f: float, amp: float, duration: float, fs: float = FS) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, duration, 1.0 / fs)
    return t, amp * np.sin(2 * np.pi * f * t)


def fitted_amplitude(t: np.ndarray, x: np.ndarray, f: float) -> float:
    """Least-squares amplitude of the f-Hz component of x."""
    basis = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(*coef))


@pytest.mark.parametrize("f", [0.5, 1.0, 3.0, 5.0, 10.0])
@pytest.mark.parametrize("band", ["low", "high"])
def test_filtfilt_gain_is_butterworth_magnitude_squared(f: float, band: str) -> None:
    t, x = sine(f, 1.0, 12.0)
    y = kpi_filtered_acceleration(x, FS, band)
    inner = slice(3000, 9000)  # away from the end transients
    gain = fitted_amplitude(t[inner], y[inner], f)
    assert gain == pytest.approx(butter_mag2(f, high=band == "high"), rel=2e-4, abs=1e-6)
    # zero phase: the filtered sinusoid is in phase with the input
    if gain > 0.1:
        assert np.corrcoef(y[inner], x[inner])[0, 1] > 0.9999


def burst(f: float, amp: float, fs: float = FS) -> tuple[np.ndarray, np.ndarray]:
    """60 s sinusoid that starts and ends at rest: 1 s quiet, 2 s raised-cosine tapers."""
    t = np.arange(0.0, 60.0, 1.0 / fs)
    w = np.clip(np.minimum(t - 1.0, 59.0 - t) / 2.0, 0.0, 1.0)
    return t, amp * (0.5 - 0.5 * np.cos(np.pi * w)) * np.sin(2 * np.pi * f * t)


def test_kpis_of_known_sinusoids_match_hand_calculation() -> None:
    """KPI = score(|H|^2 * RMS(input)) for a record at rest at both ends (no filtfilt end effects).

    The 2 s tapers widen the line by ~0.5 Hz, over which |H|^2 changes by < 0.4 %, on < 10 %
    of the record: the hand value holds to ~1e-4 KPI points.
    """
    amp = 2.0
    _, x1 = burst(1.0, amp)
    r1 = rms(x1)  # = amp * sqrt(mean(w^2) / 2), Parseval
    # 1 Hz passes the 3 Hz low-pass (|H|^2 = 0.99985) and is removed by the high-pass
    assert kpi1(x1) == pytest.approx((5 - r1 * butter_mag2(1.0)) * 2, abs=5e-4)
    assert kpi2(x1) == pytest.approx((3 - r1 * butter_mag2(1.0, high=True)) * 10 / 3, abs=5e-4)
    assert kpi2(x1) > 9.999
    # 10 Hz: the reverse
    _, x10 = burst(10.0, amp)
    r10 = rms(x10)
    assert kpi1(x10) == pytest.approx((5 - r10 * butter_mag2(10.0)) * 2, abs=5e-4)
    assert kpi1(x10) > 9.999
    assert kpi2(x10) == pytest.approx((3 - r10 * butter_mag2(10.0, high=True)) * 10 / 3, abs=5e-4)
    # a record that does not start at rest carries filtfilt's end transients (as in MATLAB):
    # bounded, and shrinking with the record length
    short = 2 * np.sin(2 * np.pi * 1.0 * np.arange(0.0, 10.0, 1e-3))
    long = 2 * np.sin(2 * np.pi * 1.0 * np.arange(0.0, 40.0, 1e-3))
    assert 10 - kpi2(long) < 10 - kpi2(short) < 0.05


def test_kpi_limits_clipping_and_score_mapping() -> None:
    _, x = sine(1.0, 20.0, 10.0)
    assert kpi1(x) == 0.0  # RMS 14 m/s^2 > 5
    _, y = sine(10.0, 20.0, 10.0)
    assert kpi2(y) == 0.0
    z = np.zeros(1000)
    assert kpi1(z) == 10.0 and kpi2(z) == 10.0
    assert kpi_from_rms(2.5, 5.0) == pytest.approx(5.0)
    assert kpi_from_rms(1.5, 3.0) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="rms_mps2"):
        kpi_from_rms(-1.0, 5.0)


def test_kpi_independent_of_sampling_rate_and_time_series_end() -> None:
    _, a = sine(1.5, 1.0, 20.0, fs=1000.0)
    _, b = sine(1.5, 1.0, 20.0, fs=400.0)
    assert kpi1(b, fs_hz=400.0) == pytest.approx(kpi1(a), abs=2e-3)
    series = kpi_time_series(a, FS, which=1)
    assert series.shape == a.shape and series[-1] == pytest.approx(kpi1(a), abs=1e-12)
    assert kpi_time_series(a, FS, which=2)[-1] == pytest.approx(kpi2(a), abs=1e-12)


def test_kpi_bad_input() -> None:
    with pytest.raises(ValueError, match="acceleration_mps2 needs more than 12 samples"):
        kpi1(np.zeros(12))
    with pytest.raises(ValueError, match="fs_hz"):
        kpi1(np.zeros(100), fs_hz=5.0)
    with pytest.raises(ValueError, match="finite"):
        kpi2(np.array([0.0] * 50 + [np.nan]))
    with pytest.raises(ValueError, match="which"):
        kpi_time_series(np.zeros(100), FS, which=3)


def test_energy_of_constant_and_ramp_current() -> None:
    t = np.arange(0, 3001) * 1e-3  # 0 ... 3 s
    assert damper_energy_J(t, np.ones_like(t)) == pytest.approx(12.0 * 1.0 * 3.0, rel=1e-12)
    assert damper_energy_J(t, 0.5 * np.ones_like(t), rule="trapezoid") == pytest.approx(18.0, rel=1e-12)
    # ramp I = t: trapezoid exact V T^2 / 2; ZOH (left rectangles) lower by V T dt / 2
    assert damper_energy_J(t, t, rule="trapezoid") == pytest.approx(12.0 * 4.5, rel=1e-12)
    assert damper_energy_J(t, t, rule="zoh") == pytest.approx(12.0 * (4.5 - 3.0 * 1e-3 / 2), rel=1e-12)
    e = damper_energy_series_J(t, np.ones_like(t), voltage_V=10.0)
    assert e[0] == 0.0 and np.all(np.diff(e) > 0) and e[1000] == pytest.approx(10.0)
    with pytest.raises(ValueError, match="same length"):
        damper_energy_J(t, np.ones(10))
    with pytest.raises(ValueError, match="rule"):
        damper_energy_J(t, t, rule="simpson")  # type: ignore[arg-type]


def damped_reference_settling(final: float, b: float, sigma: float, wd: float, frac: float) -> float:
    """Exact last exit of y = final + b e^{-sigma t} cos(wd t) from the band frac*|b|."""
    g = lambda t: math.exp(-sigma * t) * abs(math.cos(wd * t)) - frac  # noqa: E731
    t_env = math.log(1 / frac) / sigma  # envelope reaches the band here
    grid = np.linspace(0.0, t_env, 200001)
    vals = np.exp(-sigma * grid) * np.abs(np.cos(wd * grid)) - frac
    last = int(np.flatnonzero(vals > 0)[-1])
    return optimize.brentq(g, grid[last], grid[last + 1], xtol=1e-14)


def test_settling_time_of_analytic_damped_sinusoid() -> None:
    zeta, fn = 0.25, 1.2
    wn = 2 * math.pi * fn
    sigma, wd = zeta * wn, wn * math.sqrt(1 - zeta**2)
    t = np.arange(0.0, 8.0, 1e-3)
    final, b = 0.02, -0.02
    y = final + b * np.exp(-sigma * t) * np.cos(wd * t)
    ref = damped_reference_settling(final, b, sigma, wd, 0.02)
    got = settling_time_s(t, y, final_value=final)
    assert got == pytest.approx(ref, abs=2e-5)
    # peak deviation |b| at t = 0, so 2 % is of the step; band 5 % settles sooner
    assert settling_time_s(t, y, fraction=0.05, final_value=final) < got
    # with a quiet lead-in and t_start at the onset, the same number comes out
    t2 = np.arange(0.0, 8.4, 1e-3)
    y2 = np.where(t2 < 0.4, final + b, final + b * np.exp(-sigma * (t2 - 0.4)) * np.cos(wd * (t2 - 0.4)))
    assert settling_time_s(t2, y2, final_value=final, t_start_s=0.4) == pytest.approx(ref, abs=2e-5)
    # default final value = last sample (settled: ~final)
    assert settling_time_s(t, y) == pytest.approx(ref, abs=1e-3)


def test_settling_time_edge_cases() -> None:
    t = np.linspace(0, 1, 101)
    assert settling_time_s(t, np.full_like(t, 3.0)) == 0.0
    assert settling_time_s(t, np.sin(2 * np.pi * 5 * t + 0.3), final_value=0.0) == math.inf
    with pytest.raises(ValueError, match="t_start_s"):
        settling_time_s(t, t, t_start_s=2.0)
    with pytest.raises(ValueError, match="fraction"):
        settling_time_s(t, t, fraction=0.0)


def test_rms_peak_and_amplitude_spectrum() -> None:
    t, x = sine(5.0, 3.0, 2.0)
    assert rms(x) == pytest.approx(3.0 / math.sqrt(2), rel=1e-12)
    assert peak_abs(x) == pytest.approx(3.0, rel=1e-6)
    f, a = amplitude_spectrum(x + 0.7, FS)
    assert f[1] == pytest.approx(0.5) and f[-1] == pytest.approx(500.0)
    k = int(np.argmax(a[1:])) + 1
    assert f[k] == pytest.approx(5.0) and a[k] == pytest.approx(3.0, rel=1e-9)
    assert a[0] == pytest.approx(0.7, rel=1e-9)
    others = np.delete(a, [0, k])
    assert np.max(others) < 1e-9
    # odd length: no Nyquist bin, same scaling
    f_odd, a_odd = amplitude_spectrum(np.cos(2 * np.pi * 4 * np.arange(999) / 999.0) * 2.0, 999.0)
    assert a_odd[4] == pytest.approx(2.0, rel=1e-9) and f_odd[4] == pytest.approx(4.0)
    _, a_centered = amplitude_spectrum(x + 0.7, FS, remove_mean=True)
    assert a_centered[0] == pytest.approx(0.0, abs=1e-12)


# ISO 2631-1 Table 3 (W_k, x 1e-3) at selected 1/3-octave centre frequencies
ISO_WK_TABLE = {
    0.5: 418,
    1.0: 482,
    2.0: 531,
    4.0: 967,
    5.0: 1039,
    6.3: 1054,
    8.0: 1036,
    10.0: 988,
    16.0: 768,
    31.5: 405,
    63.0: 186,
}


def wk_independent(f: np.ndarray) -> np.ndarray:
    """|W_k(j 2 pi f)| from the formulas of docs/models.md §6, multiplied out as polynomials."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    w = lambda hz: 2 * np.pi * hz  # noqa: E731
    q = 1 / math.sqrt(2)
    hh = np.polyval([1, 0, 0], s) / np.polyval([1, w(0.4) / q, w(0.4) ** 2], s)
    hl = w(100) ** 2 / np.polyval([1, w(100) / q, w(100) ** 2], s)
    ht = np.polyval([1 / w(12.5), 1], s) / np.polyval([1 / w(12.5) ** 2, 1 / (0.63 * w(12.5)), 1], s)
    hs = (
        (w(2.37) ** 2 / w(3.35) ** 2)
        * np.polyval([1 / w(2.37) ** 2, 1 / (0.91 * w(2.37)), 1], s)
        / np.polyval([1 / w(3.35) ** 2, 1 / (0.91 * w(3.35)), 1], s)
    )
    return np.abs(hh * hl * ht * hs)


def test_wk_matches_iso_table_and_independent_evaluation() -> None:
    f = np.array(list(ISO_WK_TABLE))
    table = np.array(list(ISO_WK_TABLE.values())) * 1e-3
    np.testing.assert_allclose(np.abs(wk_analog_response(f)), wk_independent(f), rtol=1e-12)
    # ISO table values are rounded to 3 significant digits
    np.testing.assert_allclose(wk_independent(f), table, rtol=2e-3)
    assert wk_independent(np.array([1.0]))[0] == pytest.approx(0.48, abs=0.005)
    # the digital filter at fs = 1 kHz: corner-prewarped bilinear, < 0.1 % below 20 Hz
    low = f[f <= 20]
    _, h = signal.sosfreqz(wk_sos(FS), worN=low, fs=FS)
    np.testing.assert_allclose(np.abs(h), wk_independent(low), rtol=1e-3)


@pytest.mark.parametrize("f", [1.0, 6.3])
def test_weighted_rms_and_vdv_of_a_sinusoid(f: float) -> None:
    amp, dur = 1.5, 60.0
    t, x = sine(f, amp, dur)
    gain = wk_independent(np.array([f]))[0]
    aw = wk_weighted_acceleration(x, FS)
    assert fitted_amplitude(t[30000:], aw[30000:], f) == pytest.approx(amp * gain, rel=1e-3)
    assert wk_weighted_rms(x, FS) == pytest.approx(amp * gain / math.sqrt(2), rel=5e-3)
    # VDV of a sinusoid of amplitude c over T: (c^4 * 3/8 * T)^(1/4)
    assert vibration_dose_value(x, FS) == pytest.approx((amp * gain) * (3 / 8 * dur) ** 0.25, rel=5e-3)
    with pytest.raises(ValueError, match="fs_hz must exceed 200"):
        wk_sos(100.0)


def test_working_space_and_dynamic_tyre_load() -> None:
    t, x = sine(2.0, 0.01, 2.0)
    sws = suspension_working_space(x)
    assert sws["sws_rms_m"] == pytest.approx(0.01 / math.sqrt(2), rel=1e-12)
    assert sws["sws_peak_m"] == pytest.approx(0.01, rel=1e-6)
    kt, static = 270_000.0, (561 + 35) * 9.81
    zr = np.zeros_like(x)
    dtl = dynamic_tyre_load(x, zr, kt, static)
    assert dtl["dtl_rms_N"] == pytest.approx(kt * 0.01 / math.sqrt(2), rel=1e-12)
    assert dtl["dtl_rms_rel"] == pytest.approx(kt * 0.01 / math.sqrt(2) / static, rel=1e-12)
    assert dtl["dtl_peak_rel"] > 0.46  # 2700 N / 5847 N
    with pytest.raises(ValueError, match="static_load_N"):
        dynamic_tyre_load(x, zr, kt, 0.0)


def test_ride_kpis_collects_everything_consistently() -> None:
    t = np.arange(0.0, 5.0, 1e-3)
    acc = 0.8 * np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 9.0 * t)
    zs = 0.02 + 0.01 * np.exp(-2 * t) * np.cos(2 * np.pi * 1.2 * t)
    cur = np.where(t > 1.0, 0.6, 0.0)
    out = ride_kpis(
        t,
        acc,
        z_s_m=zs,
        current_A=cur,
        x_rel_m=zs - 0.02,
        z_us_m=zs * 0.1,
        z_r_m=np.zeros_like(t),
        k_t_N_per_m=270e3,
        static_tyre_load_N=5847.0,
        settling_final_value_m=0.02,
    )
    assert out["kpi1"] == kpi1(acc) and out["kpi2"] == kpi2(acc)
    assert out["energy_J"] == pytest.approx(12 * 0.6 * 4.0, rel=1e-3)
    assert out["wk_rms_mps2"] == wk_weighted_rms(acc)
    assert out["settling_time_s"] == settling_time_s(t, zs, final_value=0.02)
    assert set(out) >= {"acc_rms_mps2", "acc_peak_mps2", "vdv_mps175", "sws_rms_m", "dtl_rms_rel", "z_s_peak_m"}
    assert all(isinstance(v, float) for v in out.values())
    # minimal call: only the acceleration KPIs
    assert set(ride_kpis(t, acc)) == {"kpi1", "kpi2", "acc_rms_mps2", "acc_peak_mps2", "wk_rms_mps2", "vdv_mps175"}
    with pytest.raises(ValueError, match="needs all of"):
        ride_kpis(t, acc, z_us_m=zs)
    with pytest.raises(ValueError, match="uniformly sampled"):
        ride_kpis(np.r_[t[:-1], t[-1] + 0.5], acc)
    assert sampling_rate_hz(t) == pytest.approx(1000.0)


@settings(max_examples=50, deadline=None)
@given(
    data=st.lists(st.floats(-1e4, 1e4), min_size=13, max_size=600),
    fs=st.sampled_from([201.0, 500.0, 1000.0, 2000.0]),
)
def test_metrics_never_nan(data: list, fs: float) -> None:
    x = np.array(data)
    t = np.arange(x.size) / fs
    out = ride_kpis(t, x, z_s_m=x, current_A=np.abs(x), x_rel_m=x)
    for key, value in out.items():
        assert not math.isnan(value), key
        if key != "settling_time_s":
            assert math.isfinite(value), key
    assert 0.0 <= out["kpi1"] <= 10.0 and 0.0 <= out["kpi2"] <= 10.0


@pytest.mark.parametrize("band", ["low", "high"])
def test_kpi_filter_reproduces_matlab_style_filtfilt(band: str) -> None:
    """Same result as the transfer-function filtfilt MATLAB runs: [b, a] = butter(4, 3/(fs/2)),
    odd reflection over 3 (nfilt - 1) = 12 samples, steady-state initial conditions."""
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(size=3000)) * 0.01 + np.sin(2 * np.pi * 7 * np.arange(3000) / FS)
    b, a = signal.butter(4, 3.0 / (FS / 2), btype=band)
    ref = signal.filtfilt(b, a, x, padtype="odd", padlen=3 * (max(len(a), len(b)) - 1))
    # the [b, a] form of a 3 Hz filter at 1 kHz loses ~7 digits to coefficient rounding
    np.testing.assert_allclose(kpi_filtered_acceleration(x, FS, band), ref, rtol=0, atol=1e-7 * np.abs(x).max())
