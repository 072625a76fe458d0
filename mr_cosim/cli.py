"""``cosim`` console script.

Each subcommand lives in its own module under :mod:`mr_cosim.commands` and exposes
``register(subparsers)`` which adds its parser and sets ``func`` (a callable taking the
parsed ``argparse.Namespace`` and returning an exit code).  Add it to ``COMMANDS`` (command
name -> (module, one-line help)) to publish a new subcommand.

Only the chosen subcommand's module is imported (``cosim --help`` imports none), so start-up
does not pay for matplotlib, pandas or scipy; ``benchmarks/cli_startup.py`` measures it.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from mr_cosim import __version__

#: command -> (module in mr_cosim.commands, one-line help), in the order ``--help`` lists them.
COMMANDS: dict[str, tuple[str, str]] = {
    "reference": ("reference", "monolithic reference simulation of a quarter-car bump test (CSV, KPIs, plot)"),
    "build": ("build", "build the subsystem FMUs (pythonfmu) into a build folder"),
    "run": ("run", "run a co-simulation scenario (JSON or SSP package)"),
    "validate": ("validate", "validate a scenario without running it (initialises its FMUs)"),
    "export": ("export", "export a scenario as an SSP package (libcosim)"),
    "crosscheck": ("crosscheck", "run a folder of FMUs in the FMI cross-check layout against its references"),
    "fit-damper": (
        "fit_damper",
        "fit MR-damper models to sinusoidal test data (CSV) -> parameter/RMSE tables, data file, plots",
    ),
    "sweep": ("sweep", "run a parameter sweep on Dask"),
    "report": ("report", "HTML/Markdown report of run or sweep results"),
    "tune": ("tune", "tune controller gains by co-simulation (Eq. 6.3 / 6.7)"),
}


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (the first non-option argument), if known."""
    for arg in argv:
        if arg == "--":
            return None
        if not arg.startswith("-"):
            return arg if arg in COMMANDS else None
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with ``argv`` only the named subcommand is fully registered (lazy import)."""
    parser = argparse.ArgumentParser(
        prog="cosim",
        description="Co-simulation of semi-active MR-damper suspension (FMI 2.0 CS).",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    chosen = _chosen(argv) if argv is not None else None
    for name, (module_name, help_text) in COMMANDS.items():
        if argv is None or name == chosen:
            module = importlib.import_module(f"mr_cosim.commands.{module_name}")
            module.register(sub)
        else:
            sub.add_parser(name, help=help_text)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser(argv)
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except KeyboardInterrupt:  # also during start-up (imports, FMU builds, loading)
        print("cosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
