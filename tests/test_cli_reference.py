"""``cosim reference``: the interim quick-start job writes complete, consistent results."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from mr_cosim.cli import main


def test_reference_writes_signals_kpis_and_plot(tmp_path):
    out = tmp_path / "qb"
    assert main(["reference", "--out", str(out), "--t-end", "1.0", "--current", "0.5"]) == 0
    frame = pd.read_csv(out / "signals.csv")
    kpis = json.loads((out / "kpis.json").read_text())
    meta = json.loads((out / "metadata.json").read_text())
    assert (out / "signals.png").stat().st_size > 10_000
    assert np.isfinite(frame.to_numpy()).all()
    assert frame["t_s"].iloc[-1] == pytest.approx(1.0)
    # the 20 mm step is reached by the road; the current lag settles on the 0.5 A command
    assert frame["Z_r_m"].iloc[-1] == pytest.approx(0.02)
    assert frame["i_eff_A"].iloc[-1] == pytest.approx(0.5, rel=1e-9)
    # Eq. 8.2, zero-order-hold rule on the 1 ms samples of i_eff(t) = 0.5 (1 - exp(-t/tau)):
    # E = 12 V * 0.5 A * h * sum_k (1 - exp(-k h / tau)) for k = 0 .. 999, h = 1 ms, tau = 3 ms
    h, tau = 1e-3, 3e-3
    k = np.arange(1000)
    expected = 12.0 * 0.5 * h * np.sum(1.0 - np.exp(-k * h / tau))
    assert kpis["energy_J"] == pytest.approx(expected, rel=1e-6)
    assert 0.0 <= kpis["kpi1"] <= 10.0 and 0.0 <= kpis["kpi2"] <= 10.0
    assert meta["damper_model"] == "modNVEP" and meta["current_A"] == 0.5


def test_reference_rejects_bad_current_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "qb"
    assert main(["reference", "--out", str(out), "--current", "2.5"]) == 2
    assert "--current" in capsys.readouterr().err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []
