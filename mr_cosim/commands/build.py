"""``cosim build [NAME ...]``: build the subsystem FMUs (only those whose sources changed).

Builds into ``--out`` (default ``$MRCOSIM_FMU_DIR`` or ``./build/fmus``); see
:mod:`mr_cosim.fmus.builder` for what goes into each FMU.  Prints one line per FMU with its path,
whether it was rebuilt and the build time.
"""

from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "build",
        help="build the subsystem FMUs (pythonfmu) into a build folder",
        description="Build FMI 2.0 Co-Simulation FMUs of the subsystems; unchanged FMUs are reused.",
    )
    parser.add_argument("names", nargs="*", metavar="NAME", help="FMUs to build (default: all); see --list")
    parser.add_argument("--out", default=None, help="build folder (default: $MRCOSIM_FMU_DIR or ./build/fmus)")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--list", action="store_true", help="list the FMU names and exit")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mr_cosim.fmus import builder, registry

    available = registry.fmu_names()
    if args.list:
        for name in available:
            print(name)
        return 0
    unknown = [n for n in args.names if n not in registry.FMUS]
    if unknown:
        print(f"cosim build: unknown FMU(s) {unknown}; known: {list(registry.FMUS)}", file=sys.stderr)
        return 2
    missing = [n for n in args.names if n not in available]
    if missing:
        print(f"cosim build: FMU(s) {missing} are not available in this checkout", file=sys.stderr)
        return 2
    try:
        results = builder.build_all(args.names or None, args.out, force=args.force)
    except Exception as exc:  # noqa: BLE001 - report, don't traceback, on the command line
        print(f"cosim build: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    for r in results:
        state = "built" if r.rebuilt else "up to date"
        shim = "" if r.shim else " (no C compiler: errors surface as fmi2Discard)"
        print(f"{r.name:12s} {state:10s} {r.seconds:6.2f} s  {r.path}{shim}")
    return 0
