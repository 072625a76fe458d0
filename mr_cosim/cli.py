"""``cosim`` console script.

Each subcommand lives in its own module under :mod:`mr_cosim.commands` and exposes
``register(subparsers)`` which adds its parser and sets ``func`` (a callable taking the
parsed ``argparse.Namespace`` and returning an exit code).  Add a module name to
``COMMANDS`` to publish a new subcommand.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from typing import Sequence

from mr_cosim import __version__

#: Subcommand modules in :mod:`mr_cosim.commands`, in the order ``--help`` lists them.
COMMANDS: tuple[str, ...] = (
    "reference",
    "build",
    "run",
    "validate",
    "export",
    "crosscheck",
    "fit_damper",
    "sweep",
    "report",
    "tune",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulation of semi-active MR-damper suspension (FMI 2.0 CS).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"mr_cosim.commands.{name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
