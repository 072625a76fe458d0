"""``cosim export SCENARIO --ssp OUT.ssp``: write the scenario as an SSP 1.0 package.

The package (SystemStructure.ssd + the FMUs, parameter values, connections, OSP
FixedStepAlgorithm/StepSizeHint annotations) runs in libcosim
(``libcosimpy.CosimExecution.from_ssp_file``) with its fixed-step (Jacobi-like) master, and in
``cosim run OUT.ssp``.  What such an engine does differently: Gauss-Seidel and iterative
coupling become Jacobi (a stiff off-road tyre/soil contact can then oscillate or diverge), and
a multi-rate component (a 10 ms controller) publishes its outputs at the end of its macro step,
one slow step later than here.  The notes printed by the command say which applies.
Exit code 0 written, 2 scenario error.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mr_cosim.commands.run import add_scenario_arguments, builtin_fmu, kpi_registry
from mr_cosim.orchestrator.errors import ScenarioError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export",
        help="export a scenario as an SSP package (libcosim)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(p)
    p.add_argument("--ssp", type=Path, required=True, metavar="OUT.ssp", help="SSP archive to write")
    p.set_defaults(func=main)


def export_notes(scenario) -> list[str]:  # noqa: ANN001 - a Scenario
    """What a Jacobi-like fixed-step engine (libcosim) does differently with this scenario."""
    notes = []
    if scenario.algorithm.name != "jacobi":
        notes.append(
            f"libcosim runs the exported system with its fixed-step (Jacobi-like) master, not "
            f"'{scenario.algorithm.name}': every simulator steps on the values of the step's start, "
            "so strongly coupled parts (a stiff tyre or soil contact) can oscillate or diverge "
            "where our coupling is stable; compare with `cosim run --set algorithm.name=jacobi` first"
        )
    slow = sorted(n for n in scenario.components if scenario.ratio(n) > 1)
    if slow:
        notes.append(
            f"multi-rate: libcosim publishes the outputs of {', '.join(slow)} at the END of their "
            "macro step, this master right after the step is taken (a ZOH from the sampling instant), "
            "so their commands reach the plant one slow step later in libcosim"
        )
    if scenario.recording.refresh_outputs:
        notes.append(
            "recording.refresh_outputs is true here: recorded feed-through outputs (accelerations) are "
            "re-read at the sampling instant; libcosim's observers read them as left by the step, so "
            "compare with --set recording.refresh_outputs=false"
        )
    return notes


def main(args: argparse.Namespace, resolver=builtin_fmu) -> int:  # noqa: ANN001
    from mr_cosim.orchestrator.runner import prepare
    from mr_cosim.orchestrator.ssp import export_ssp

    try:
        prep = prepare(args.scenario, args.overrides, resolver, kpi_registry())
    except ScenarioError as err:
        print(f"cosim export: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    if prep.scenario.inputs:
        print(
            f"cosim export: {args.scenario}: $.inputs: signal inputs from files are not part of an SSP 1.0 "
            "system structure; expected a scenario without 'inputs' (drive them by an FMU instead)",
            file=sys.stderr,
        )
        return 2
    for line in export_notes(prep.scenario):
        print(f"note: {line}", file=sys.stderr)
    path = export_ssp(prep.scenario, prep.infos, args.ssp)
    print(f"wrote {path}")
    return 0
