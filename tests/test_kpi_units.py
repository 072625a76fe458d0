"""KPI acceleration-unit option: the thesis's Eq. 6.1/6.2 read in g as well as in m/s²."""

from __future__ import annotations

import numpy as np
import pytest

from mr_cosim.components.metrics.ride import STANDARD_GRAVITY_MPS2, kpi1, kpi2, kpi_time_series


def _bump_response(fs: float = 1000.0) -> np.ndarray:
    t = np.arange(0.0, 5.0, 1.0 / fs)
    return np.where(
        t > 0.4,
        3.0 * np.exp(-1.5 * (t - 0.4)) * np.sin(2 * np.pi * 1.5 * (t - 0.4))
        + 0.4 * np.exp(-6 * (t - 0.4)) * np.sin(2 * np.pi * 12 * (t - 0.4)),
        0.0,
    )


def test_g_option_equals_the_si_kpi_of_the_acceleration_divided_by_g() -> None:
    a = _bump_response()
    assert kpi1(a, acceleration_unit="g") == pytest.approx(kpi1(a / STANDARD_GRAVITY_MPS2), rel=1e-12)
    assert kpi2(a, acceleration_unit="g") == pytest.approx(kpi2(a / STANDARD_GRAVITY_MPS2), rel=1e-12)
    # the same record scores closer to 10 in g (the RMS is 9.81x smaller), by Eq. 6.1's slope 2/unit
    d_si, d_g = 10 - kpi1(a), 10 - kpi1(a, acceleration_unit="g")
    assert d_g == pytest.approx(d_si / STANDARD_GRAVITY_MPS2, rel=1e-9)
    ts = kpi_time_series(a, which=1, acceleration_unit="g")
    assert ts[-1] == pytest.approx(kpi1(a, acceleration_unit="g"), rel=1e-12)


def test_unknown_unit_is_named() -> None:
    with pytest.raises(ValueError, match="acceleration_unit"):
        kpi1(_bump_response(), acceleration_unit="ft/s2")
