"""Controller comparison table for the README (issue 6): every controller scenario, quarter and full car.

Runs each ``scenarios/controllers/{quarter,full}_car_*.json`` through the orchestrator (the same
path as ``cosim run``) and prints a Markdown table of KPI1 and KPI2 (Eqs. 6.1/6.2 of the
sprung-mass / body heave acceleration), the RMS of the KPI1-filtered acceleration, the damper
energy (Eq. 8.2, summed over the corners of the full car), the 2 % settling time of the sprung
mass / body heave displacement after the bump onset (0.4 s) and the peak acceleration.

    python benchmarks/controllers_table.py [--workers 2] [--only quarter|full]

Quarter car: 0.02 m step bump at 30 mph (Test 1, Section 8.3.1); full car: 0.02 m step bump at
90 km/h on both tracks.  Nothing is typed in: every number comes from a co-simulation run now.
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
ORDER = ("passive_soft", "passive_hard", "skyhook", "skyhook_continuous", "groundhook", "hybrid", "pid",
         "adaptive_pid", "cascade")


def run_one(path: str) -> dict:
    """One scenario's row; a scenario that cannot run gives a row with its error message."""
    try:
        return _run_one(path)
    except Exception as err:  # noqa: BLE001 - report the scenario, keep the table going
        return {"scenario": Path(path).stem, "error": f"{type(err).__name__}: {err}"}


def _run_one(path: str) -> dict:
    sys.path.insert(0, str(ROOT))
    from components import ride_metrics as rm
    from cosim.commands.run import builtin_fmu, kpi_registry
    from orchestrator.runner import prepare, run_prepared

    t0 = time.perf_counter()
    prep = prepare(path, None, builtin_fmu, kpi_registry())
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
        "scenario": Path(path).stem, "complete": result.complete, "name": prep.scenario.name,
        "kpi1": rm.kpi1(acc), "kpi2": rm.kpi2(acc),
        "kpi1_rms": rm.rms(rm.kpi_filtered_acceleration(acc, 1000.0, "low")),
        "energy_J": energy, "settling_s": rm.settling_time_s(t, disp, t_start_s=0.4),
        "peak_acc": rm.peak_abs(acc),
        "i_max": max(float(f[c].max()) for c in cmd) if cmd else math.nan,
        "wall_s": time.perf_counter() - t0,
    }


def _label(stem: str) -> str:
    key = stem.split("_car_", 1)[1]
    return {"passive_soft": "MRPassive - Soft (0 A)", "passive_hard": "MRPassive - Hard (1 A)",
            "skyhook": "Skyhook on/off", "skyhook_continuous": "Skyhook continuous", "groundhook": "Groundhook on/off",
            "hybrid": "Hybrid on/off", "pid": "PID" if stem.startswith("quarter") else "Full-car PID (heave)",
            "adaptive_pid": "Adaptive PID", "cascade": "Adaptive cascade PID"}.get(key, key)


def table(rows: list[dict], title: str) -> str:
    head = (f"**{title}**\n\n| controller | KPI1 | KPI2 | RMS KPI1-filtered acc. [m/s²] | energy [J] | "
            "settling time [s] | peak acc. [m/s²] | max current [A] |\n|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(f"| {_label(r['scenario'])} | failed: {r['error'].splitlines()[0]} |||||||")
            continue
        settle = "not settled" if not math.isfinite(r["settling_s"]) else f"{r['settling_s']:.3f}"
        flag = "" if r["complete"] else " (incomplete run)"
        lines.append(f"| {_label(r['scenario'])}{flag} | {r['kpi1']:.4f} | {r['kpi2']:.4f} | {r['kpi1_rms']:.4f} | "
                     f"{r['energy_J']:.3f} | {settle} | {r['peak_acc']:.3f} | {r['i_max']:.3f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", choices=("quarter", "full"), default=None)
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    from cosim.commands.run import builtin_fmu

    for name in ("RoadSource", "Wheel", "SprungBody", "MRDamper", "FullCarBody", "QuarterCarController",
                 "FullCarController"):
        builtin_fmu(name)  # build once before the workers start
    groups = [g for g in ("quarter", "full") if args.only in (None, g)]
    rank = {k: i for i, k in enumerate(ORDER)}
    paths = sorted((p for g in groups for p in SCENARIOS.glob(f"{g}_car_*.json")),
                   key=lambda p: (p.name.startswith("full"), rank.get(p.stem.split("_car_", 1)[1], 99), p.name))
    t0 = time.perf_counter()
    with concurrent.futures.ProcessPoolExecutor(max(1, args.workers)) as pool:
        rows = list(pool.map(run_one, map(str, paths)))
    out = []
    if "quarter" in groups:
        out.append(table([r for r in rows if r["scenario"].startswith("quarter")],
                         "Quarter car, 0.02 m step bump at 30 mph (Test 1, Section 8.3.1)"))
    if "full" in groups:
        out.append(table([r for r in rows if r["scenario"].startswith("full")],
                         "Full car, 0.02 m step bump at 90 km/h (body heave acceleration)"))
    print("\n\n".join(out))
    print(f"\n_{len(rows)} co-simulations (3 s each, modNVEP dampers, controllers at 10 ms) in "
          f"{time.perf_counter() - t0:.0f} s with `python benchmarks/controllers_table.py`._")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
