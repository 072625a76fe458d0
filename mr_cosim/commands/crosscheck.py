"""``cosim crosscheck DIR [--out OUT]``: run every FMU of a folder in the FMI cross-check layout.

For each ``<Name>.fmu`` under DIR (recursively): reads ``<Name>_ref.opt`` (start, stop, step,
relative tolerance), drives the FMU's inputs from ``<Name>_in.csv`` when there is one (linear
between rows, a repeated time is an event; other inputs keep their start values), runs it with
this master, writes ``<Name>_out.csv`` beside the FMU (or under OUT, same layout) and compares it
with ``<Name>_ref.csv`` by the cross-check's rule (fmpy's ``validate_result``: at most 10 % of a
variable's samples outside the reference band).  Prints a pass/fail table; exit code 0 when every
model passes, 1 when any fails, 2 when DIR holds no FMU.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "crosscheck",
        help="run a folder of FMUs in the FMI cross-check layout",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "folder",
        type=Path,
        metavar="DIR",
        help="folder with <Name>.fmu, <Name>_ref.opt, <Name>_ref.csv [, <Name>_in.csv]",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="write the <Name>_out.csv files here (same sub-folders) instead of beside the FMUs",
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    import warnings

    from mr_cosim.orchestrator.crosscheck import find_models, run_folder, table

    folder: Path = args.folder
    if not folder.is_dir():
        print(f"cosim crosscheck: {folder}: not a folder", file=sys.stderr)
        return 2
    models = find_models(folder)
    if not models:
        print(f"cosim crosscheck: {folder}: no .fmu files found", file=sys.stderr)
        return 2
    with warnings.catch_warnings():  # lenient model descriptions: the row says what failed
        warnings.simplefilter("ignore")
        cases = run_folder(folder, args.out)
    print(table(cases, folder))
    failed = sum(not c.passed for c in cases)
    print(f"\n{len(cases) - failed} of {len(cases)} passed" + (f", {failed} failed" if failed else ""))
    return 1 if failed else 0
