"""Report figures (matplotlib Agg -> PNG bytes): overlaid time series and amplitude spectra (Fig. 8.5)."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def amplitude_spectrum(t_s: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum [units of x] vs frequency [Hz] (``mr_cosim.components.metrics.ride``)."""
    from mr_cosim.components.metrics.ride import amplitude_spectrum as spectrum
    from mr_cosim.components.metrics.ride import sampling_rate_hz

    return spectrum(x, sampling_rate_hz(t_s), remove_mean=True)


def _png(fig: plt.Figure) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def overlay_time_series(frames: dict[str, pd.DataFrame], signal: str, ylabel: str) -> bytes:
    """``signal`` of every case against time, one line per case label."""
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for label, frame in frames.items():
        ax.plot(frame["time"].to_numpy(), frame[signal].to_numpy(), lw=1, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _png(fig)


def overlay_spectra(frames: dict[str, pd.DataFrame], signal: str, ylabel: str, f_max_hz: float = 30.0) -> bytes:
    """Amplitude spectra of ``signal`` for every case up to ``f_max_hz`` (thesis Fig. 8.5 layout)."""
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for label, frame in frames.items():
        f, a = amplitude_spectrum(frame["time"].to_numpy(), frame[signal].to_numpy())
        keep = (f > 0) & (f <= f_max_hz)
        ax.plot(f[keep], a[keep], lw=1, label=label)
    ax.axvspan(0.0, 3.0, color="0.9", zorder=0, label="primary ride (< 3 Hz)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"amplitude of {ylabel}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _png(fig)
