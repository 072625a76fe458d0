"""``cosim sweep SWEEP.json [--workers N | --scheduler ADDRESS | --serial] [--out DIR]``.

Runs every case of a sweep file (see :mod:`mr_cosim.sweeps`) on Dask distributed: a LocalCluster of
``--workers`` single-threaded worker processes by default, or the cluster at ``--scheduler``.
Writes ``OUT/results.parquet`` and ``OUT/results.csv`` (one row per case), ``OUT/sweep.json``
(the expanded cases), ``OUT/timing.json`` (seconds spent validating/building, waiting for the
workers, running the cases, in total) and each case's result folder ``OUT/cases/<case_id>``.
A local cluster starts in the background while the cases are validated and the FMUs built.

Exit codes: 0 every case complete, 1 some case failed (recorded in the table) or no Dask worker came
up, 2 the sweep file or a case's scenario is invalid (nothing ran), 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import pandas as pd

from mr_cosim.orchestrator.errors import Issue, ScenarioError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "sweep",
        help="run a parameter sweep on Dask",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("sweep", type=Path, help="sweep JSON file")
    p.add_argument(
        "--out", type=Path, default=None, help="output directory (default: results/sweeps/<sweep file stem>)"
    )
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes (default 2)")
    where.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="address of an existing Dask scheduler (e.g. tcp://host:8786)",
    )
    where.add_argument("--serial", action="store_true", help="run the cases one by one in this process (no Dask)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


class DaskMissing(RuntimeError):
    """``cosim sweep`` on a cluster without the ``sweep`` extra installed."""


def _require_dask() -> None:
    import importlib.util

    if importlib.util.find_spec("distributed") is None:
        raise DaskMissing(
            "running cases on Dask needs the 'sweep' extra: pip install 'mr-cosim[sweep]' "
            "(or run the cases one by one with --serial)"
        )


def run_sweep(
    sweep_file: Path,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    serial: bool = False,
    out: Path | None = None,
    progress: bool = False,
) -> tuple[pd.DataFrame, dict[str, Path], dict]:
    """Run every case of ``sweep_file``; returns (table, written paths, timing).

    Raises :class:`ScenarioError` for an invalid sweep or case (nothing ran), :class:`DaskMissing`
    when Dask is needed but not installed.
    """
    from tqdm import tqdm

    from mr_cosim import sweeps as sw

    if not serial and scheduler is None and workers < 1:
        raise ScenarioError(sweep_file, [Issue("--workers", f"expected a whole number >= 1, got {workers}")])
    if not serial:
        _require_dask()
    t_start = time.perf_counter()
    starting = None
    try:
        spec = sw.load_sweep(sweep_file)
        cases = sw.expand_cases(spec, sweep_file)
        # the local cluster starts (worker spawn + imports) while this process validates and builds
        starting = sw.start_local_cluster(workers) if not serial and scheduler is None else None
        fmu_paths = sw.prepare_resources(cases)
    except BaseException:
        if starting is not None:
            sw.discard_cluster(starting)
        raise
    t_prepared = time.perf_counter()
    out = out if out is not None else Path("results") / "sweeps" / sweep_file.stem
    out.mkdir(parents=True, exist_ok=True)
    sw.write_manifest(spec, sweep_file, cases, out)
    bar = tqdm(total=len(cases), desc=spec.name[:40], unit="case", disable=not progress, file=sys.stderr)

    def report(oc: sw.Outcome) -> None:
        bar.update(1)
        if oc.status != "complete":
            bar.write(f"{oc.case.case_id} ({oc.case.label}) failed after {oc.attempts} attempt(s): {oc.error}")

    t_ready = t_cases = t_prepared
    try:
        if serial:
            t_ready = time.perf_counter()
            outcomes = sw.run_cases_serial(cases, out, spec.retries, spec.plots, report, fmu_paths)
            t_cases = time.perf_counter()
        else:
            from distributed import Client

            cluster = sw.cluster_from(starting) if starting is not None else None
            try:
                with Client(scheduler or cluster) as client:
                    if cluster is not None:
                        sw.wait_for_workers(client, workers)
                    t_ready = time.perf_counter()
                    outcomes = sw.run_cases_dask(
                        cases, out, client, spec.retries, spec.plots, report, fmu_paths=fmu_paths
                    )
                    t_cases = time.perf_counter()
            finally:
                if cluster is not None:
                    cluster.close()
    except BaseException:
        if starting is not None and not starting.done():
            sw.discard_cluster(starting)
        raise
    finally:
        bar.close()
    table = sw.results_table(outcomes, out)
    paths = sw.write_table(table, out)
    timing = {
        "prepare_s": t_prepared - t_start,
        "wait_for_workers_s": t_ready - t_prepared,
        "cases_s": t_cases - t_ready,
        "total_s": time.perf_counter() - t_start,
        "mode": "serial" if serial else ("scheduler" if scheduler else f"local {workers} workers"),
    }
    (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    paths["timing"] = out / "timing.json"
    table.attrs["name"] = spec.name
    return table, paths, timing


def main(args: argparse.Namespace) -> int:
    try:
        table, paths, timing = run_sweep(
            args.sweep,
            workers=args.workers,
            scheduler=args.scheduler,
            serial=args.serial,
            out=args.out,
            progress=not args.no_progress,
        )
    except ScenarioError as err:
        print(f"cosim sweep: sweep error\n{err}", file=sys.stderr)
        return 2
    except DaskMissing as err:
        print(f"cosim sweep: {err}", file=sys.stderr)
        return 2
    except Exception as err:
        from mr_cosim import sweeps as sw

        if not isinstance(err, sw.NoWorkers):
            raise
        print(f"cosim sweep: {err}; no case ran", file=sys.stderr)
        return 1
    n_ok = int((table["status"] == "complete").sum())
    print(f"{table.attrs['name']}: {n_ok}/{len(table)} cases complete; table {paths['parquet']} and {paths['csv']}")
    print(
        f"time: {timing['total_s']:.1f} s (validate + build {timing['prepare_s']:.1f} s, waiting for workers "
        f"{timing['wait_for_workers_s']:.1f} s, cases {timing['cases_s']:.1f} s); {paths['timing']}"
    )
    return 0 if n_ok == len(table) else 1
