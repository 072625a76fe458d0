"""Default PNG plots: time series and single-sided amplitude spectrum (matplotlib, Agg)."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mr_cosim.orchestrator.scenario import PlotSpec  # noqa: E402


def amplitude_spectrum(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum of a uniformly sampled signal (mean removed)."""
    n = len(x)
    dt = float(np.mean(np.diff(t))) if n > 1 else 1.0
    spec = np.abs(np.fft.rfft(x - np.mean(x))) * 2.0 / max(n, 1)
    return np.fft.rfftfreq(n, dt), spec


def write_plots(frame: pd.DataFrame, plots: list[PlotSpec], out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    t = frame["time"].to_numpy()
    for i, spec in enumerate(plots):
        ncols = 2 if spec.fft and len(t) > 2 else 1
        fig, axes = plt.subplots(1, ncols, figsize=(6 * ncols, 3.6), squeeze=False)
        for sig in spec.signals:
            x = frame[sig].to_numpy()
            axes[0, 0].plot(t, x, label=sig, lw=1)
            if ncols == 2:
                f, a = amplitude_spectrum(t, x)
                axes[0, 1].semilogy(f[1:], np.maximum(a[1:], 1e-300), label=sig, lw=1)
        axes[0, 0].set_xlabel("time [s]")
        axes[0, 0].legend(fontsize=7)
        axes[0, 0].grid(alpha=0.3)
        if ncols == 2:
            axes[0, 1].set_xlabel("frequency [Hz]")
            axes[0, 1].set_ylabel("amplitude")
            axes[0, 1].grid(alpha=0.3)
        fig.suptitle(spec.title or ", ".join(spec.signals)[:80], fontsize=9)
        fig.tight_layout()
        name = re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.title or "_".join(spec.signals))[:60]
        path = out_dir / f"{i:02d}_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
