"""``cosim validate SCENARIO [--set ...] [--no-init]``: check a scenario against the schema and its FMUs.

Reports every problem (file, JSON path, what was expected) before anything runs: schema
errors, unknown variables (with "did you mean"), output→output, type and causality mismatches,
unconnected inputs without a start value, start values outside their declared range,
algebraic loops, signal-input files (missing file or column, bad time, NaN/inf, too short).  Then
it initialises: every FMU's shared library is loaded, instantiated with the scenario's values,
taken through fmi2Enter/ExitInitializationMode (connected values propagated as in a run),
terminated and freed, and each FMU's own message is reported (a negative mass, a missing data
file, a slope out of range).  ``--no-init`` skips that step.  SCENARIO may be an SSP package.
A valid scenario's report also lists the signal inputs and the unconnected inputs that keep their
FMU's start value.  Exit code 0 valid, 2 invalid.
"""

from __future__ import annotations

import argparse
import sys

from mr_cosim.commands.run import add_scenario_arguments, builtin_fmu, kpi_registry
from mr_cosim.orchestrator.errors import ScenarioError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "validate",
        help="validate a scenario without running it",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--no-init", action="store_true", help="skip loading and initialising the FMUs (schema and wiring checks only)"
    )
    p.set_defaults(func=main)


def main(args: argparse.Namespace, resolver=builtin_fmu) -> int:  # noqa: ANN001
    from mr_cosim.orchestrator.runner import prepare

    try:
        prep = prepare(args.scenario, args.overrides, resolver, kpi_registry())
        for w in prep.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if not getattr(args, "no_init", False):
            from mr_cosim.orchestrator.probe import probe_initialisation

            issues = probe_initialisation(prep.scenario, prep.infos)
            if issues:
                raise ScenarioError(prep.file, issues)
    except ScenarioError as err:
        print(f"cosim validate: {len(err.issues)} problem(s)\n{err}", file=sys.stderr)
        return err.exit_code
    sc = prep.scenario
    init = "not initialised (--no-init)" if getattr(args, "no_init", False) else "every FMU initialised"
    print(
        f"{args.scenario}: valid ({len(sc.components)} components, {len(sc.connections)} connections, "
        f"algorithm {sc.algorithm.name}, {sc.n_steps()} steps of {sc.step} s; {init})"
    )
    for note in prep.notes:
        print(f"  {note}")
    return 0
