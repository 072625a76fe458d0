"""A synthetic "measured" LORD RD-8041: sinusoidal test data derived from the Appendix B sheet.

The thesis fits its models to INSTRON tests of a real RD-8041 (Section 3.4.1); those data are
lost. This module generates stand-in test data that carry what the modified models exist for
(Chapter 3) and what the tech-sheet-derived modNonlinHBV reference lacks:

* **force-velocity asymmetry about the origin**: separate compression (``v > 0``) and rebound
  post-yield slopes — the sheet's high-speed damping rows, 1003 / 833.7 N s/m at 0 A and
  4385 / 3765 N s/m at 1.1 A — blended smoothly across the origin;
* **accumulator force offset**: a gas-spring force ``c_acc + k_acc x`` independent of current,
  ``c_acc`` = the 0 A offset ``c_i`` of the tech-sheet modNonlinHBV derivation
  (:func:`mr_cosim.components.damper.defaults.derive_hbv_parameters`) and ``k_acc`` = 500 N/m
  (Spencer et al. 1997's accumulator stiffness k1 for a damper of this size; assumption);
* **pre-yield hysteresis**: the sheet's two 5 mm/s branches, as a velocity shift ``V_0`` that
  follows the sign of the acceleration smoothly (``tanh(a / A_HYST)``);
* smooth yield (``F_y tanh((C_pr − C_po) u / F_y)``, pre-yield slope ``C_pr`` at the origin);
* a first-order force lag ``TAU_F_S`` (fluid and mount compliance), which widens the loops with
  frequency, and measurement noise: force ``NOISE_F_N``, displacement ``NOISE_X_M`` (seeded).

``C_pr, V_0, F_y, v_i`` are the tech-sheet modNonlinHBV parameters, linear in current between
the 0 A and 1.1 A derivations (as :func:`mr_cosim.components.damper.defaults.hbv_table`); the post-yield
slopes are the sheet's rows, linear in current. Sign convention as everywhere: ``x = Z_s − Z_us``,
``F`` positive resisting extension; sheet "compression" = ``v > 0`` (``SHEET_TO_PROJECT_SIGN``).

Pure numpy; the CLI (``cosim fit-damper --measured``) writes the CSV and the fitted tables.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import lru_cache

import numpy as np

from mr_cosim.components.damper import defaults as dd

__all__ = [
    "MEASURED_CURRENTS_A",
    "MEASURED_FREQUENCIES_HZ",
    "MEASURED_CYCLES",
    "K_ACC_N_PER_M",
    "TAU_F_S",
    "A_HYST_MPS2",
    "NOISE_F_N",
    "NOISE_X_M",
    "SEED",
    "truth_parameters",
    "truth_force",
    "measured_test",
    "measured_tests",
    "description",
]

#: Test currents [A] (the default-table currents) and frequencies [Hz], 10 mm amplitude, 1 ms.
MEASURED_CURRENTS_A: tuple[float, ...] = dd.TABLE_CURRENTS_A
MEASURED_FREQUENCIES_HZ: tuple[float, ...] = dd.FIT_FREQUENCIES_HZ
#: Cycles recorded per test (after two settling cycles): about 1000, 500 and 330 samples.
MEASURED_CYCLES: Mapping[float, int] = {1.0: 1, 6.0: 3, 15.0: 5}
K_ACC_N_PER_M: float = 500.0
TAU_F_S: float = 1.0e-3
A_HYST_MPS2: float = 0.05
NOISE_F_N: float = 2.0
NOISE_X_M: float = 5.0e-6
SEED: int = 8041
_DT_INNER_S = 1.0e-4  # internal step of the force lag (10 per sample)


@lru_cache(maxsize=64)
def _ends() -> tuple[dict[str, float], dict[str, float]]:
    return dd.derive_hbv_parameters(0.0, True), dd.derive_hbv_parameters(1.1, True)


def truth_parameters(current_A: float) -> dict[str, float]:
    """Parameters of the synthetic damper at ``current_A`` [A] (SI; see module docstring)."""
    i = float(current_A)
    if not 0.0 <= i <= 1.1:
        raise ValueError(f"current_A: expected 0 ... 1.1 A, got {current_A!r}")
    lo, hi = _ends()
    s = i / 1.1
    lin = {k: (1.0 - s) * lo[k] + s * hi[k] for k in ("C_pr", "V_0", "F_y", "v_i")}
    hs0, hs1 = dd.TECH_SHEET[0.0]["high_speed_damping"], dd.TECH_SHEET[1.1]["high_speed_damping"]
    return {
        **lin,
        "C_po_comp": (1.0 - s) * hs0["compression"] + s * hs1["compression"],
        "C_po_reb": (1.0 - s) * hs0["rebound"] + s * hs1["rebound"],
        "c_acc": float(lo["c_i"]),
        "k_acc": K_ACC_N_PER_M,
    }


def truth_force(x: np.ndarray, v: np.ndarray, a: np.ndarray, p: Mapping[str, float]) -> np.ndarray:
    """Static (un-lagged) force [N] of the synthetic damper at motion ``x, v, a`` (SI)."""
    u = v - p["v_i"] - p["V_0"] * np.tanh(a / A_HYST_MPS2)
    blend = 0.5 * (1.0 + np.tanh(u / (0.1 * p["V_0"] + 1e-6)))
    c_po = p["C_po_reb"] + (p["C_po_comp"] - p["C_po_reb"]) * blend
    f_y = p["F_y"]
    mr = c_po * u + f_y * np.tanh((p["C_pr"] - c_po) * u / f_y)
    return p["c_acc"] + p["k_acc"] * x + mr


def measured_test(
    current_A: float,
    frequency_Hz: float,
    *,
    seed: int = SEED,
    amplitude_m: float = dd.LOOP_AMPLITUDE_M,
    dt_s: float = dd.LOOP_DT_S,
    noise: bool = True,
) -> dict[str, np.ndarray | float]:
    """One constant-current sinusoidal test: ``t_s, x_m`` (measured), ``f_N`` (measured),
    ``current_A``, ``frequency_Hz``. Deterministic for a given ``seed``."""
    f_hz = float(frequency_Hz)
    if not f_hz > 0.0:
        raise ValueError(f"frequency_Hz: expected > 0, got {frequency_Hz!r}")
    p = truth_parameters(current_A)
    cycles = MEASURED_CYCLES.get(f_hz, 1)
    n_per = int(round(1.0 / (f_hz * dt_s)))
    n_settle = 2 * n_per
    n = n_settle + cycles * n_per
    sub = int(round(dt_s / _DT_INNER_S))
    h = dt_s / sub
    t_in = h * np.arange(1, n * sub + 1)
    w = 2.0 * math.pi * f_hz
    x = amplitude_m * np.sin(w * t_in)
    v = amplitude_m * w * np.cos(w * t_in)
    a = -amplitude_m * w * w * np.sin(w * t_in)
    target = truth_force(x, v, a, p)
    # first-order lag dF/dt = (F_target - F)/tau, exact for a target held over each inner step
    decay = math.exp(-h / TAU_F_S)
    f = np.empty_like(target)
    fk = float(target[0])
    for k in range(target.size):
        fk = target[k] + (fk - target[k]) * decay
        f[k] = fk
    keep = slice((n_settle + 1) * sub - 1, n * sub, sub)
    t, xm, fm = t_in[keep], x[keep].copy(), f[keep].copy()
    t = t - t[0]
    if noise:
        # one stream per (current, frequency), so any test can be regenerated on its own
        rng = np.random.default_rng([int(seed), int(round(1000 * float(current_A))), int(round(1000 * f_hz))])
        xm = xm + rng.normal(0.0, NOISE_X_M, xm.size)
        fm = fm + rng.normal(0.0, NOISE_F_N, fm.size)
    return {"t_s": t, "x_m": xm, "f_N": fm, "current_A": float(current_A), "frequency_Hz": f_hz}


def measured_tests(
    currents_A: Sequence[float] = MEASURED_CURRENTS_A,
    frequencies_Hz: Sequence[float] = MEASURED_FREQUENCIES_HZ,
    seed: int = SEED,
) -> list[dict[str, np.ndarray | float]]:
    """The whole test matrix (currents × frequencies), in that order."""
    return [measured_test(i, f, seed=seed) for i in currents_A for f in frequencies_Hz]


def description() -> str:
    """One-paragraph provenance text for data files."""
    return (
        "Synthetic 'measured' LORD RD-8041 (components/damper/measured.py): 10 mm sinusoidal tests "
        f"at {', '.join(f'{f:g}' for f in MEASURED_FREQUENCIES_HZ)} Hz, 1 ms sampling, currents "
        f"{MEASURED_CURRENTS_A[0]:g}-{MEASURED_CURRENTS_A[-1]:g} A; force = accumulator "
        f"c_acc + k_acc x (c_acc = 0 A tech-sheet c_i, k_acc = {K_ACC_N_PER_M:g} N/m) + smooth "
        "biviscous MR force with the sheet's asymmetric compression/rebound high-speed damping, "
        "tech-sheet C_pr, V_0, F_y, v_i (linear in current), pre-yield hysteresis V_0 tanh(a/"
        f"{A_HYST_MPS2:g} m/s^2), a {TAU_F_S * 1e3:g} ms force lag; noise {NOISE_F_N:g} N (force), "
        f"{NOISE_X_M * 1e6:g} um (displacement), seed {SEED}."
    )
