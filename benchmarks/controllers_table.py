"""Controller comparison tables for the README (issues 6 and 7): every controller scenario, quarter and full car.

Runs each ``scenarios/controllers/{quarter,full}_car_*.json`` through the orchestrator (the same
path as ``cosim run``: the same RoadSource, Wheel/SprungBody or FullCarBody, MRDamper FMUs and the
same KPI code for every row, only the controller FMU differs) and prints a Markdown table of KPI1
and KPI2 (Eqs. 6.1/6.2 of the sprung-mass / body heave acceleration), the RMS of the
KPI1-filtered acceleration, the damper energy (Eq. 8.2, summed over the corners of the full car),
the 2 % settling time of the sprung mass / body heave displacement after the bump onset (0.4 s)
and the peak acceleration.

    python benchmarks/controllers_table.py [--workers 2] [--only quarter|round|full]

Tables: quarter car, 0.02 m step bump at 30 mph (Test 1, Section 8.3.1); quarter car, 0.02 m
round bump at 30 mph (Test 3: the same scenarios with ``road.road_type=round_bump``, as
``cosim run --set`` would); full car, 0.02 m step bump at 90 km/h on both tracks.  The NMPC rows
(``quarter_car_nmpc_{preview,no_preview}.json``, ``full_car_nmpc_preview.json``, written by
``scenarios/controllers/make_nmpc_scenarios.py``) are the dual-rate NMPC, 10 moves of 10 ms,
100 ms preview.  After the quarter-car tables a check line compares the NMPC with preview
against MRPassive soft, PID and adaptive PID (RMS KPI1-filtered acceleration and settling time).
Nothing is typed in: every number comes from a co-simulation run now.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios" / "controllers"
ORDER = (
    "passive_soft",
    "passive_hard",
    "skyhook",
    "skyhook_continuous",
    "groundhook",
    "hybrid",
    "pid",
    "adaptive_pid",
    "cascade",
    "nmpc_no_preview",
    "nmpc_preview",
)
#: ``--set`` overrides of each road variant of the quarter-car scenarios.
ROADS = {"step": [], "round": ["road.road_type=round_bump"]}
#: Rows the NMPC with preview is checked against.
BASELINES = ("passive_soft", "pid", "adaptive_pid")


def run_one(job: tuple[str, str]) -> dict:
    """One scenario's row on road variant ``job[1]``; a scenario that cannot run gives a row with its error."""
    path, road = job
    try:
        return {**_run_one(path, ROADS[road]), "road": road}
    except Exception as err:  # noqa: BLE001 - report the scenario, keep the table going
        return {"scenario": Path(path).stem, "road": road, "error": f"{type(err).__name__}: {err}"}


def _run_one(path: str, overrides: list[str]) -> dict:
    sys.path.insert(0, str(ROOT))
    from mr_cosim.commands.run import builtin_fmu, kpi_registry
    from mr_cosim.components.metrics import ride as rm
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    t0 = time.perf_counter()
    prep = prepare(path, overrides, builtin_fmu, kpi_registry())
    result, _ = run_prepared(prep, None, progress=False, plots=False)
    f = result.frame
    full = "body.Zdd_b" in f.columns
    acc = f["body.Zdd_b" if full else "body.Zdd_s"].to_numpy()
    disp = f["body.Z_b" if full else "body.Z_s"].to_numpy()
    t = f["time"].to_numpy()
    currents = [c for c in f.columns if c.endswith(".I_eff")]
    energy = sum(rm.damper_energy_J(t, f[c].to_numpy()) for c in currents)
    cmd = [c for c in f.columns if c.endswith("I_cmd") or ".I_cmd_" in c]
    return {
        "scenario": Path(path).stem,
        "complete": result.complete,
        "name": prep.scenario.name,
        "kpi1": rm.kpi1(acc),
        "kpi2": rm.kpi2(acc),
        "kpi1_rms": rm.rms(rm.kpi_filtered_acceleration(acc, 1000.0, "low")),
        "energy_J": energy,
        "settling_s": rm.settling_time_s(t, disp, t_start_s=0.4),
        "peak_acc": rm.peak_abs(acc),
        "i_max": max(float(f[c].max()) for c in cmd) if cmd else math.nan,
        "wall_s": time.perf_counter() - t0,
        "n_failed": float(f["ctl.n_failed"].iloc[-1]) if "ctl.n_failed" in f.columns else math.nan,
        "median_solve_ms": 1e3 * float(f["ctl.solve_time"].median()) if "ctl.solve_time" in f.columns else math.nan,
    }


def _label(stem: str) -> str:
    key = stem.split("_car_", 1)[1]
    return {
        "passive_soft": "MRPassive - Soft (0 A)",
        "passive_hard": "MRPassive - Hard (1 A)",
        "skyhook": "Skyhook on/off",
        "skyhook_continuous": "Skyhook continuous",
        "groundhook": "Groundhook on/off",
        "hybrid": "Hybrid on/off",
        "pid": "PID" if stem.startswith("quarter") else "Full-car PID (heave)",
        "adaptive_pid": "Adaptive PID",
        "cascade": "Adaptive cascade PID",
        "nmpc_no_preview": "NMPC without preview",
        "nmpc_preview": "NMPC with preview (100 ms)",
    }.get(key, key)


def check(rows: list[dict]) -> str:
    """One line: the NMPC with preview against the :data:`BASELINES` (ratios < 1: NMPC better)."""
    by = {r["scenario"].split("_car_", 1)[1]: r for r in rows if "error" not in r}
    nmpc = by.get("nmpc_preview")
    if nmpc is None:
        return "NMPC with preview: no row."
    parts = []
    for key in BASELINES + ("nmpc_no_preview",):
        if key not in by:
            continue
        base = by[key]
        rms_ok = nmpc["kpi1_rms"] < base["kpi1_rms"]
        settle_ok = nmpc["settling_s"] < base["settling_s"]
        name = _label(nmpc["scenario"].replace("nmpc_preview", key))
        parts.append(
            f"{name}: RMS x{nmpc['kpi1_rms'] / base['kpi1_rms']:.3f} "
            f"({'lower' if rms_ok else 'NOT lower'}), settling {nmpc['settling_s']:.3f} vs "
            f"{base['settling_s']:.3f} s ({'shorter' if settle_ok else 'NOT shorter'})"
        )
    return "NMPC with preview against " + "; ".join(parts) + "."


def table(rows: list[dict], title: str) -> str:
    head = (
        f"**{title}**\n\n| controller | KPI1 | KPI2 | RMS KPI1-filtered acc. [m/s²] | energy [J] | "
        "settling time [s] | peak acc. [m/s²] | max current [A] |\n|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"| {_label(r['scenario'])} | failed: {r['error'].splitlines()[0]} |||||||")
            continue
        settle = "not settled" if not math.isfinite(r["settling_s"]) else f"{r['settling_s']:.3f}"
        flag = "" if r["complete"] else " (incomplete run)"
        lines.append(
            f"| {_label(r['scenario'])}{flag} | {r['kpi1']:.4f} | {r['kpi2']:.4f} | {r['kpi1_rms']:.4f} | "
            f"{r['energy_J']:.3f} | {settle} | {r['peak_acc']:.3f} | {r['i_max']:.3f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", choices=("quarter", "round", "full"), default=None)
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from mr_cosim.commands.run import builtin_fmu

    for name in (
        "RoadSource",
        "Wheel",
        "SprungBody",
        "MRDamper",
        "FullCarBody",
        "QuarterCarController",
        "FullCarController",
        "QuarterCarNMPCController",
        "FullCarNMPCController",
    ):
        builtin_fmu(name)  # build once before the workers start
    groups = [g for g in ("quarter", "round", "full") if args.only in (None, g)]
    rank = {k: i for i, k in enumerate(ORDER)}

    def key(p: Path) -> tuple:
        return rank.get(p.stem.split("_car_", 1)[1], 99), p.name

    jobs = [(str(p), "step") for p in sorted(SCENARIOS.glob("quarter_car_*.json"), key=key) if "quarter" in groups]
    jobs += [(str(p), "round") for p in sorted(SCENARIOS.glob("quarter_car_*.json"), key=key) if "round" in groups]
    jobs += [(str(p), "step") for p in sorted(SCENARIOS.glob("full_car_*.json"), key=key) if "full" in groups]
    t0 = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(max(1, args.workers)) as pool:
        rows = list(pool.map(run_one, jobs))
    out = []
    for group, road, title in (
        ("quarter", "step", "Quarter car, 0.02 m step bump at 30 mph (Test 1, Section 8.3.1)"),
        ("round", "round", "Quarter car, 0.02 m round bump at 30 mph (Test 3, Section 8.3.1)"),
        ("full", "step", "Full car, 0.02 m step bump at 90 km/h (body heave acceleration)"),
    ):
        if group not in groups:
            continue
        car = "full" if group == "full" else "quarter"
        sel = [r for r in rows if r["road"] == road and r["scenario"].startswith(car)]
        out.append(table(sel, title) + ("\n\n" + check(sel) if group != "full" else ""))
    print("\n\n".join(out))
    print(
        f"\n_{len(rows)} co-simulations (3 s each, modNVEP dampers, controllers at 10 ms) in "
        f"{time.perf_counter() - t0:.0f} s with `python benchmarks/controllers_table.py`._"
    )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
