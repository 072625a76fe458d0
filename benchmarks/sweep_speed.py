"""Sweep speed: 8 quarter-car cases on a 2-worker Dask LocalCluster vs the same 8 in series.

    python benchmarks/sweep_speed.py [--stop-time 2.0] [--workers 2]

Cases: the Study 1 Test 1 quarter car (MRPassive - Hard) at 30 and 50 mph with a constant
current of 0.1, 0.25, 0.5 and 1 A (``sweeps/speed_current_grid.json``).  "Series" runs the same
case function one case after another in this process (no Dask); "Dask" runs them with
``cosim sweep``'s scheduler loop on ``--workers`` single-threaded worker processes.  Every process
(this one too) first runs one 0.05 s case, so imports and FMU loading are not in the timed part;
the cluster start + warm-up time is printed separately and in a second ratio.  Prints the wall
times, their ratio, the summed per-case CPU time (on a machine shared with other processes,
CPU/wall shows how many cores the cases really got) and checks that every case's recorded
results are bit-identical between the two.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import pandas as pd

from cosim import sweep as sw

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "sweeps" / "speed_current_grid.json"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stop-time", type=float, default=2.0, help="simulated time per case [s]")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    spec = sw.load_sweep(SWEEP)
    spec.set["stop_time"] = args.stop_time
    cases = sw.expand_cases(spec, SWEEP)
    assert len(cases) == 8, len(cases)
    sw.prepare_resources(cases)
    with tempfile.TemporaryDirectory() as tmp:
        out_serial, out_dask = Path(tmp) / "serial", Path(tmp) / "dask"
        warm_case = (str(cases[0].scenario), list(cases[0].overrides) + ["stop_time=0.05"])

        def warm_up() -> None:  # imports + FMU loading once per process, as the first case would pay
            sw.run_case(*warm_case, str(Path(tmp) / f"warm_{os.getpid()}"))

        warm_up()
        t0 = time.perf_counter()
        serial = sw.run_cases_serial(cases, out_serial)
        t_serial = time.perf_counter() - t0

        from distributed import Client

        t0 = time.perf_counter()
        cluster = sw.local_cluster(args.workers)
        with Client(cluster) as client:
            client.run(warm_up)
            t_ready = time.perf_counter() - t0
            parallel = sw.run_cases_dask(cases, out_dask, client)
        cluster.close()
        t_dask_total = time.perf_counter() - t0
        t_dask = t_dask_total - t_ready

        identical = True
        for a, b in zip(serial, parallel):
            assert a.status == b.status == "complete", (a.error, b.error)
            fa = pd.read_parquet(out_serial / "cases" / a.case.case_id / "results.parquet")
            fb = pd.read_parquet(out_dask / "cases" / b.case.case_id / "results.parquet")
            identical &= fa.equals(fb) and a.payload["kpis"] == b.payload["kpis"]
        workers = {oc.payload["worker"] for oc in parallel}
        cpu_serial = sum(oc.payload["cpu_time_s"] for oc in serial)
        cpu_dask = sum(oc.payload["cpu_time_s"] for oc in parallel)
    print(f"8 cases x {args.stop_time:g} s simulated (quarter car, 1 ms plant, 10 ms controller)")
    print(f"{'':<32}{'wall':>8}  {'case CPU':>9}  {'CPU/wall':>8}")
    print(f"{'series (this process)':<32}{t_serial:7.1f}s  {cpu_serial:8.1f}s  {cpu_serial / t_serial:8.2f}")
    print(f"{f'Dask LocalCluster, {args.workers} workers':<32}{t_dask:7.1f}s  {cpu_dask:8.1f}s  {cpu_dask / t_dask:8.2f}"
          f"   (worker processes used: {len(workers)})")
    print(f"{'  + cluster start and warm-up':<32}{t_ready:7.1f}s  (total {t_dask_total:.1f} s)")
    print(f"{'speed-up series / Dask (wall)':<32}{t_serial / t_dask:8.2f} x   "
          f"(with cluster start and warm-up: {t_serial / t_dask_total:.2f} x)")
    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs: other processes share the cores; "
          "CPU/wall is the number of cores the cases actually got")
    print(f"per-case results identical: {identical}")


if __name__ == "__main__":
    main()
