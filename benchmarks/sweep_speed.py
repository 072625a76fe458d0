"""Sweep speed: 8 real study cases with ``cosim sweep --workers 2`` against ``cosim sweep --serial``.

    python benchmarks/sweep_speed.py [--workers 2] [--repeat 1] [--stop-time 5.0]

Cases: Study 1 quarter car, Test 1 (0.02 m step at 30 mph) and Test 3 (round bump at 30 mph),
each with MRPassive, PID, Adaptive PID and the millisecond NMPC (modNVEP), 5 s simulated as in
the study (``scenarios/studies/study1_qc_test{1,3}_*``).  Both modes are run as a user runs them:
a fresh ``cosim sweep`` process each, timed from process start to exit ("end to end": imports,
validating the cases and resolving/building the FMUs, starting the LocalCluster, running, writing
the table, shutting down).  The "cases only" ratio uses the ``cases_s`` phase each run writes to
``OUT/timing.json`` (from the first case submitted to the last result).  "case CPU" sums the CPU
time each case's process spent inside the case (``cpu_time_s`` of the results table), and
"cores" = case CPU / cases wall is how many cores the cases actually got; the CPU-time
view divides the serial case CPU by the case CPU of the busiest Dask worker (the speed-up the
case split allows when each process gets a core; start-up not included).  Every case's recorded results
and KPIs are compared between the two modes (must be bit-identical).

On a machine shared with other jobs the parallel ratios fall: the two workers then get less than
two cores (compare "cores" with the worker count and the printed load average).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "scenarios" / "studies"
#: slowest first (the NMPC cases), as a sweep file should list them: the cases start in this order,
#: so the two workers finish together (the serial run does the same work in the same order)
CASES = [
    (f"Test {n} {label}", STUDIES / f"study1_qc_{test}_{stem}.json")
    for label, stem in (
        ("NMPC modNVEP", "nmpc_modnvep"),
        ("MRPassive", "mrpassive"),
        ("PID", "pid"),
        ("Adaptive PID", "adaptive_pid"),
    )
    for n, test in ((1, "test1_step30"), (3, "test3_round30"))
]
COSIM = [sys.executable, "-m", "mr_cosim.cli"]


def run_sweep(sweep_file: Path, out: Path, mode: list[str]) -> dict[str, float]:
    """One ``cosim sweep`` process: its end-to-end wall time, its timing.json and the case CPU.

    (The process CPU of the workers is not measurable from here: they are forked by Dask's
    forkserver, not children of this process.)"""
    t0 = time.perf_counter()
    proc = subprocess.run(
        [*COSIM, "sweep", str(sweep_file), "--out", str(out), "--no-progress", *mode],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"cosim sweep {' '.join(mode)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    timing = json.loads((out / "timing.json").read_text())
    table = pd.read_parquet(out / "results.parquet")
    case_cpu = float(table["cpu_time_s"].sum())
    busiest = float(table.groupby("worker")["cpu_time_s"].sum().max())
    return {
        "wall_s": wall,
        "case_cpu_s": case_cpu,
        "busiest_worker_cpu_s": busiest,
        **{k: v for k, v in timing.items() if k.endswith("_s")},
    }


def identical(a: Path, b: Path) -> bool:
    ta, tb = pd.read_parquet(a / "results.parquet"), pd.read_parquet(b / "results.parquet")
    same = True
    for (_, ra), (_, rb) in zip(ta.iterrows(), tb.iterrows()):
        fa = pd.read_parquet(a / ra["result_dir"] / "results.parquet")
        fb = pd.read_parquet(b / rb["result_dir"] / "results.parquet")
        ka = json.loads((a / ra["result_dir"] / "kpis.json").read_text())["kpis"]
        kb = json.loads((b / rb["result_dir"] / "kpis.json").read_text())["kpis"]
        same &= ra["status"] == rb["status"] == "complete" and fa.equals(fb) and ka == kb
    return bool(same and len(ta) == len(tb) == len(CASES))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1, help="serial/parallel pairs to run")
    ap.add_argument("--stop-time", type=float, default=5.0, help="simulated time per case [s] (study: 5)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="sweep_speed_") as tmp:
        sweep_file = Path(tmp) / "eight_study_cases.json"
        sweep_file.write_text(
            json.dumps(
                {
                    "name": "8 Study 1 quarter-car cases",
                    "set": {"stop_time": args.stop_time},
                    "cases": [{"label": label, "scenario": str(path)} for label, path in CASES],
                },
                indent=2,
            )
        )
        print(
            f"{len(CASES)} cases x {args.stop_time:g} s simulated: Study 1 quarter car Tests 1 and 3 x "
            "(MRPassive, PID, Adaptive PID, NMPC modNVEP)"
        )
        print(
            f"{'run':<5}{'mode':<22}{'end-to-end wall':>16}{'validate+build':>15}{'wait workers':>13}"
            f"{'cases':>8}{'case CPU':>9}{'cores':>7}"
        )
        ratios = []
        for r in range(args.repeat):
            load = os.getloadavg()[0]
            rows = {}
            for name, mode in (
                ("serial", ["--serial"]),
                (f"Dask, {args.workers} workers", ["--workers", str(args.workers)]),
            ):
                out = Path(tmp) / f"{r}_{mode[0].strip('-')}"
                rows[name] = (run_sweep(sweep_file, out, mode), out)
                t = rows[name][0]
                print(
                    f"{r:<5}{name:<22}{t['wall_s']:15.1f}s{t['prepare_s']:14.1f}s{t['wait_for_workers_s']:12.1f}s"
                    f"{t['cases_s']:7.1f}s{t['case_cpu_s']:8.1f}s{t['case_cpu_s'] / t['cases_s']:7.2f}"
                )
            (s, s_out), (d, d_out) = rows.values()
            same = identical(s_out, d_out)
            ratios.append((s["wall_s"] / d["wall_s"], s["cases_s"] / d["cases_s"]))
            print(
                f"     speed-up serial / Dask: end to end {ratios[-1][0]:.2f} x, cases only {ratios[-1][1]:.2f} x; "
                f"per-case results identical: {same}; load average (1 min) at start {load:.1f} "
                f"on {os.cpu_count()} CPUs"
            )
            print(
                f"     CPU-time view (less sensitive to other jobs): serial cases {s['case_cpu_s']:.1f} s of CPU; "
                f"Dask busiest worker {d['busiest_worker_cpu_s']:.1f} s of case CPU, i.e. "
                f"{s['case_cpu_s'] / d['busiest_worker_cpu_s']:.2f} x if every process had a core"
            )
        if args.repeat > 1:
            e2e, warm = zip(*ratios)
            print(
                f"range over {args.repeat} runs: end to end {min(e2e):.2f} ... {max(e2e):.2f} x, "
                f"cases only {min(warm):.2f} ... {max(warm):.2f} x"
            )


if __name__ == "__main__":
    main()
