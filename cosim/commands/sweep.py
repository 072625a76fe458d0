"""``cosim sweep SWEEP.json [--workers N | --scheduler ADDRESS | --serial] [--out DIR]``.

Runs every case of a sweep file (see :mod:`cosim.sweep`) on Dask distributed: a LocalCluster of
``--workers`` single-threaded worker processes by default, or the cluster at ``--scheduler``.
Writes ``OUT/results.parquet`` and ``OUT/results.csv`` (one row per case), ``OUT/sweep.json``
(the expanded cases) and each case's result folder ``OUT/cases/<case_id>``.

Exit codes: 0 every case complete, 1 some case failed (recorded in the table), 2 the sweep file
or a case's scenario is invalid (nothing ran), 130 Ctrl-C.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.errors import ScenarioError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("sweep", help="run a parameter sweep on Dask", description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("sweep", type=Path, help="sweep JSON file")
    p.add_argument("--out", type=Path, default=None, help="output directory (default: results/sweeps/<sweep file stem>)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="address of an existing Dask scheduler (e.g. tcp://host:8786)")
    where.add_argument("--serial", action="store_true", help="run the cases one by one in this process (no Dask)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from cosim import sweep as sw

    try:
        spec = sw.load_sweep(args.sweep)
        cases = sw.expand_cases(spec, args.sweep)
        sw.prepare_resources(cases)
    except ScenarioError as err:
        print(f"cosim sweep: sweep error\n{err}", file=sys.stderr)
        return 2
    if not args.serial and args.scheduler is None and args.workers < 1:
        print(f"cosim sweep: --workers must be >= 1 (got {args.workers})", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else Path("results") / "sweeps" / args.sweep.stem
    out.mkdir(parents=True, exist_ok=True)
    sw.write_manifest(spec, args.sweep, cases, out)
    bar = tqdm(total=len(cases), desc=spec.name[:40], unit="case", disable=args.no_progress, file=sys.stderr)

    def progress(oc: sw.Outcome) -> None:
        bar.update(1)
        if oc.status != "complete":
            bar.write(f"{oc.case.case_id} ({oc.case.label}) failed after {oc.attempts} attempt(s): {oc.error}")

    try:
        if args.serial:
            outcomes = sw.run_cases_serial(cases, out, spec.retries, spec.plots, progress)
        else:
            from distributed import Client

            cluster = None if args.scheduler else sw.local_cluster(args.workers)
            try:
                with Client(args.scheduler or cluster) as client:
                    outcomes = sw.run_cases_dask(cases, out, client, spec.retries, spec.plots, progress)
            finally:
                if cluster is not None:
                    cluster.close()
    finally:
        bar.close()
    table = sw.results_table(outcomes, out)
    paths = sw.write_table(table, out)
    n_ok = int((table["status"] == "complete").sum())
    print(f"{spec.name}: {n_ok}/{len(table)} cases complete; table {paths['parquet']} and {paths['csv']}")
    return 0 if n_ok == len(table) else 1
