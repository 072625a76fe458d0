"""``cosim export SCENARIO --ssp OUT.ssp``: write the scenario as an SSP 1.0 package.

The package (SystemStructure.ssd + the FMUs, parameter values, connections, OSP
FixedStepAlgorithm/StepSizeHint annotations) runs in libcosim
(``libcosimpy.CosimExecution.from_ssp_file``) with its fixed-step (Jacobi-like) master.
Exit code 0 written, 2 scenario error.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mr_cosim.commands.run import add_scenario_arguments, builtin_fmu, kpi_registry
from mr_cosim.orchestrator.errors import ScenarioError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("export", help="export a scenario as an SSP package (libcosim)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(p)
    p.add_argument("--ssp", type=Path, required=True, metavar="OUT.ssp", help="SSP archive to write")
    p.set_defaults(func=main)


def main(args: argparse.Namespace, resolver=builtin_fmu) -> int:  # noqa: ANN001
    from mr_cosim.orchestrator.runner import prepare
    from mr_cosim.orchestrator.ssp import export_ssp

    try:
        prep = prepare(args.scenario, args.overrides, resolver, kpi_registry())
    except ScenarioError as err:
        print(f"cosim export: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    if prep.scenario.inputs:
        print(f"cosim export: {args.scenario}: $.inputs: signal inputs from files are not part of an SSP 1.0 "
              "system structure; expected a scenario without 'inputs' (drive them by an FMU instead)",
              file=sys.stderr)
        return 2
    if prep.scenario.algorithm.name != "jacobi":
        print(f"note: libcosim runs the exported system with its fixed-step (Jacobi-like) master, "
              f"not '{prep.scenario.algorithm.name}'", file=sys.stderr)
    path = export_ssp(prep.scenario, prep.infos, args.ssp)
    print(f"wrote {path}")
    return 0
