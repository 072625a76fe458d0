"""NMPC with preview against MRPassive, the tuned PID and adaptive PID (on-road results).

Component closed loop (:mod:`mr_cosim.components.vehicle.closed_loop`: Method-2 quarter car + modNVEP
damper with current lag at 1 ms, Jacobi coupling) from the passive static equilibrium over the
thesis's 0.02 m step bump (Test 1) and round bump (Test 3) at 30 mph, 2.9 s (bump at 0.4 s, then
2.5 s).  Every controller runs at 10 ms with its current held (Eq. 6.8):

* MRPassive soft (0 A);
* PID and adaptive PID with the gains ``cosim tune`` wrote into
  ``scenarios/controllers/quarter_car_{pid,adaptive_pid}.json`` (read here, not copied);
* the dual-rate NMPC (Section 6.6.2; 10 moves of 10 ms, 1 ms prediction, 100 ms preview, Q/R of
  Table 8.1, 35 iterations), with the road preview and without it (every preview sample = the
  road under the wheel now).

Measured on this code (``python tests/test_nmpc_vs_classical.py`` prints them; the margins below
are set from them; RMS of the KPI1-filtered sprung acceleration [m/s^2] / 2 % settling
time of Z_s from 0.4 s [s]):

============  ==============  ==============  ==============  ===============  ===============
road          MRPassive soft  PID             adaptive PID    NMPC no preview  NMPC preview
============  ==============  ==============  ==============  ===============  ===============
step, 30 mph  0.883 / 2.058   0.414 / 0.867   0.421 / 1.046   0.2364 / 0.759   0.2363 / 0.760
round, 30 mph 0.368 / 1.463   0.172 / 0.895   0.171 / 1.077   0.1100 / 0.609   0.1123 / 0.474
============  ==============  ==============  ==============  ===============  ===============

Energy (Eq. 8.2) [J]: step 0 / 10.8 / 2.6 / 9.5 / 9.6, round 0 / 2.2 / 0.9 / 1.9 / 2.3.  The
NMPC with preview beats MRPassive, PID and adaptive PID on both numbers on both roads; against
the NMPC without preview it is equal on the step, and on the round bump its RMS is slightly
higher (the settling time there swings with small preview details).  The co-simulation of
the same scenarios (``python benchmarks/controllers_table.py``, FMUs and the iterative master)
gives the same ranking; see README "Controllers on the thesis bumps".
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mr_cosim.components.control.classical import PID, AdaptiveGains
from mr_cosim.components.control.classical.adaptive_pid import COMPONENT_NAMES, AdaptivePID
from mr_cosim.components.control.nmpc.prediction import discretise_quarter_car, prediction_damper_force
from mr_cosim.components.control.nmpc.quarter_car import NMPCSettings, QuarterCarNMPC
from mr_cosim.components.damper.mr_damper import MRDamper
from mr_cosim.components.metrics import ride as rm
from mr_cosim.components.road.preview import preview_heights
from mr_cosim.components.road.profiles import SPEED_30MPH_MPS, FlatRoad, RoundBump, StepBump
from mr_cosim.components.vehicle.closed_loop import QuarterCarPlant, passive_output_scales, simulate_closed_loop
from mr_cosim.datafiles import default_damper_table

ROOT = Path(__file__).resolve().parents[1]
DT_S = 1e-3
HOLD = 10  # plant steps per controller step (10 ms)
T_END_S = 2.9  # bump at 0.4 s, then 2.5 s
F_MAX_N = 8896.0
ROADS = {"step": StepBump.for_speed(SPEED_30MPH_MPS), "round": RoundBump.for_speed(SPEED_30MPH_MPS)}


def _ctl_params(name: str) -> dict[str, Any]:
    data = json.loads((ROOT / "scenarios" / "controllers" / f"quarter_car_{name}.json").read_text())
    return data["components"]["ctl"]["parameters"]


def _settled_plant(table: Any) -> QuarterCarPlant:
    """Plant at the passive (0 A) static equilibrium (1 s on a flat road)."""
    plant = QuarterCarPlant(MRDamper("modNVEP", table), dt_s=DT_S)
    simulate_closed_loop(plant, FlatRoad(), 1.0, constant_current_A=0.0)
    return plant


def _classical_policy(ctl: Any) -> Callable[[QuarterCarPlant, float], float]:
    """PID / adaptive PID on the plant's measurements at the sampling instant (FMU inputs)."""

    def policy(plant: QuarterCarPlant, t: float) -> float:  # noqa: ARG001
        zs, vs = plant.sprung.state
        zus, vus = plant.unsprung.state
        x_rel, v_rel = zs - zus, vs - vus
        f_d = plant.damper.force(x_rel, v_rel)
        zdd_s = float(plant.sprung.output(np.array([f_d, zus, vus]))[6])
        return ctl.step({"Zdd_s": zdd_s, "x_rel": x_rel, "v_rel": v_rel}, HOLD * DT_S)

    return policy


def _nmpc_policy(nmpc: QuarterCarNMPC, road: Any, preview: bool) -> Callable[[QuarterCarPlant, float], float]:
    n = nmpc.settings.n_samples
    nmpc.reset()

    def policy(plant: QuarterCarPlant, t: float) -> float:
        ahead = preview_heights(road, t, n, DT_S, first_index=0) if preview else np.full(n, float(road.height(t)))
        return nmpc.step(plant.nmpc_state(), ahead).current_A

    return policy


def _run(plant: QuarterCarPlant, road: Any, policy: Callable[[QuarterCarPlant, float], float]) -> dict:
    """Closed loop as :func:`simulate_closed_loop` with any 10 ms policy; KPIs of the record."""
    n = int(round(T_END_S / DT_S))
    t = np.arange(n) * DT_S
    acc, zs, current = np.empty(n), np.empty(n), np.empty(n)
    e0, i_cmd = plant.damper.energy_J, 0.0
    for k in range(n):
        if k % HOLD == 0:
            i_cmd = policy(plant, t[k])
        zs[k], current[k] = plant.sprung.state[0], i_cmd
        acc[k] = plant.step(i_cmd, float(road.height(t[k])))[1]
    return {
        "acc": acc,
        "current": current,
        "rms": rm.rms(rm.kpi_filtered_acceleration(acc, 1.0 / DT_S, "low")),
        "settling": rm.settling_time_s(t, zs, t_start_s=0.4),
        "peak": rm.peak_abs(acc),
        "energy": plant.damper.energy_J - e0,
    }


@pytest.fixture(scope="module")
def runs() -> dict[str, dict[str, dict]]:
    table = default_damper_table("modNVEP")
    model = discretise_quarter_car(dt_s=DT_S)
    # Eq. 6.20 normalisation from the MRPassive step-bump response (as the NMPC FMU's default)
    scales = passive_output_scales(_settled_plant(table), ROADS["step"], 3.0)
    nmpc = QuarterCarNMPC(
        model,
        prediction_damper_force("modNVEP", table),
        F_MAX_N,
        scales,
        NMPCSettings(n_p=10, hold_samples=HOLD, max_iter=35),
    )
    pid, apid = _ctl_params("pid"), _ctl_params("adaptive_pid")
    out: dict[str, dict[str, dict]] = {}
    for name, road in ROADS.items():
        out[name] = {
            "soft": _run(_settled_plant(table), road, lambda plant, t: 0.0),
            "pid": _run(_settled_plant(table), road, _classical_policy(PID(pid["K_P"], pid["K_I"], pid["K_D"]))),
            "adaptive_pid": _run(
                _settled_plant(table),
                road,
                _classical_policy(AdaptivePID(AdaptiveGains(**{c: apid[c] for c in COMPONENT_NAMES}))),
            ),
            "nmpc_preview": _run(_settled_plant(table), road, _nmpc_policy(nmpc, road, True)),
            "nmpc_no_preview": _run(_settled_plant(table), road, _nmpc_policy(nmpc, road, False)),
        }
    # the harness loop is the component closed loop: same record as simulate_closed_loop
    ref = simulate_closed_loop(_settled_plant(table), ROADS["step"], T_END_S, controller=nmpc)
    out["reference_acc"] = {"acc": ref["Zddot_s_mps2"]}
    return out


def test_harness_is_the_component_closed_loop(runs):
    np.testing.assert_allclose(runs["step"]["nmpc_preview"]["acc"], runs["reference_acc"]["acc"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("road", list(ROADS))
def test_nmpc_preview_lowers_kpi1_filtered_rms(runs, road):
    """Measured ratios NMPC/baseline: step 0.27 (soft), 0.57 (PID), 0.56 (adaptive); round 0.31,
    0.65, 0.66.  Asserted with a margin: below 0.5x MRPassive soft and 0.8x each PID."""
    r = runs[road]
    nmpc = r["nmpc_preview"]["rms"]
    assert nmpc < 0.5 * r["soft"]["rms"]
    assert nmpc < 0.8 * r["pid"]["rms"]
    assert nmpc < 0.8 * r["adaptive_pid"]["rms"]


@pytest.mark.parametrize("road", list(ROADS))
def test_nmpc_preview_settles_faster(runs, road):
    """Measured gaps to the fastest classical controller (PID): 0.107 s (step), 0.42 s (round);
    asserted: at least 0.05 s shorter than PID and adaptive PID, and under half of MRPassive's."""
    r = runs[road]
    nmpc = r["nmpc_preview"]["settling"]
    assert np.isfinite(nmpc)
    assert nmpc < r["pid"]["settling"] - 0.05
    assert nmpc < r["adaptive_pid"]["settling"] - 0.05
    assert nmpc < 0.5 * r["soft"]["settling"]


def test_preview_acts_before_the_bump_and_no_preview_does_not(runs):
    """The two variants differ only in what the controller sees: with preview the current rises
    before the bump reaches the wheel (measured up to 0.55 A), without it the road ahead
    looks flat and the plant is at equilibrium, so the optimum stays 0 A until the bump arrives."""
    t_bump = ROADS["step"].start_s
    for road in ROADS:
        t = np.arange(runs[road]["nmpc_preview"]["current"].size) * DT_S
        before = t < t_bump
        assert np.max(runs[road]["nmpc_preview"]["current"][before]) > 0.1
        assert np.max(runs[road]["nmpc_no_preview"]["current"][before]) < 1e-6


def test_preview_is_no_worse_than_no_preview_on_the_step(runs):
    """Step bump: preview and no preview are measured equal within solver accuracy (RMS 0.2363
    against 0.2364 m/s^2, settling 0.760 against 0.759 s; 0.2355 / 0.2368 and 0.765 / 0.764 s in
    the FMU co-simulation).  Asserted: preview no worse by more than 0.5 % RMS / 10 ms."""
    with_p, without = runs["step"]["nmpc_preview"], runs["step"]["nmpc_no_preview"]
    assert with_p["rms"] <= 1.005 * without["rms"]
    assert with_p["settling"] <= without["settling"] + 0.01


def test_preview_on_the_round_bump_does_not_lower_the_rms(runs):
    """Round bump: preview does *not* lower the RMS.  Measured RMS with / without preview
    0.1123 / 0.1100 m/s^2 here (+2.1 %), 0.1196 / 0.1094 in the FMU co-simulation (+9.3 %, its
    preview is 10 ms knots interpolated linearly); the settling time swings either way with such
    details (0.474 / 0.609 s here, 0.622 / 0.477 s in the co-simulation), so it is not asserted.
    The bump lasts about 75 ms: the preview changes only the few controller steps before it, after
    it both variants see the same flat road, and during the impact both choose 0 A (the
    damper can only dissipate).  Asserted: a regression bound on the measured shortfall -- RMS
    with preview within 15 % of the RMS without it -- not a claim that preview helps."""
    with_p, without = runs["round"]["nmpc_preview"], runs["round"]["nmpc_no_preview"]
    assert with_p["rms"] < 1.15 * without["rms"]


def main() -> None:
    """Print the measured numbers of the module docstring: ``python tests/test_nmpc_vs_classical.py``."""
    out = runs.__wrapped__() if hasattr(runs, "__wrapped__") else runs._fixture_function()
    t_bump = ROADS["step"].start_s
    print(
        "| road | controller | RMS KPI1-filt. [m/s²] | settling [s] | peak [m/s²] | energy [J] | "
        "max current before the bump [A] |\n|---|---|---|---|---|---|---|"
    )
    for road in ROADS:
        for name, r in out[road].items():
            before = np.max(r["current"][np.arange(r["current"].size) * DT_S < t_bump])
            print(
                f"| {road} | {name} | {r['rms']:.4f} | {r['settling']:.3f} | {r['peak']:.3f} | "
                f"{r['energy']:.3f} | {before:.3f} |"
            )


if __name__ == "__main__":
    main()
