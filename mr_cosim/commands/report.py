"""``cosim report RESULTS_DIR... [--out DIR] [--title TEXT]``: HTML + Markdown study report.

RESULTS_DIR is a ``cosim run`` result folder, a folder of run folders, or a ``cosim sweep``
output folder.  Writes ``OUT/report.html`` (self-contained: PNG plots embedded as base64),
``OUT/report.md`` and ``OUT/figures/*.png``: the tables of thesis Chapter 8 (settling time,
energy, KPI1/KPI2), time-series and FFT plots and each run's provenance (see
:mod:`mr_cosim.report`).  Exit codes: 0 written, 2 a folder holds no results.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "report",
        help="HTML/Markdown report of run or sweep results",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("results", type=Path, nargs="+", metavar="RESULTS_DIR", help="run, runs or sweep folder(s)")
    p.add_argument(
        "--out", type=Path, default=Path("results") / "report", help="output folder (default results/report)"
    )
    p.add_argument("--title", default="mr-cosim study report", help="report title")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from mr_cosim.report import ReportError, write_report

    try:
        paths = write_report(list(args.results), args.out, args.title)
    except ReportError as err:
        print(f"cosim report: {err}", file=sys.stderr)
        return 2
    print(f"report: {paths['html']} and {paths['markdown']}")
    return 0
