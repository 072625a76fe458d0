"""``cosim tune SCENARIO --controller NAME``: tune controller gains by co-simulation (Eqs. 6.3 / 6.7).

Each evaluation runs the scenario through the orchestrator with the candidate gains set on the
controller component (``--component``, default ``ctl``) and scores the recorded acceleration with
``(10 - KPI1) + (10 - KPI2)`` (Eq. 6.3), plus ``w_i`` times the mean normalised current for the
adaptive PID and the cascade (Eq. 6.7).  Global stage: scipy differential evolution (seeded,
``--workers`` processes); local stage: bounded Nelder-Mead.  Writes ``tuned_gains.json`` (a
scenario fragment: merge it into the scenario's components) and ``tuning_report.json`` (every
evaluation, both stages, settings) into ``--out``; the same seed gives the same gains.

Controllers: pid, adaptive_pid, skyhook, groundhook, hybrid (quarter car, QuarterCarController),
full_car_pid, cascade (FullCarController; the cascade keeps the scenario's heave gains, Section 7.2.3).
Exit codes: 0 done, 2 bad arguments or scenario.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _bounds(text: str) -> list[tuple[float, float]]:
    try:
        data = json.loads(text)
        pairs = [(float(lo), float(hi)) for lo, hi in data]
    except (ValueError, TypeError) as err:
        raise argparse.ArgumentTypeError(f"--bounds: expected a JSON list of [lo, hi] pairs ({err})") from None
    return pairs


def register(subparsers: argparse._SubParsersAction) -> None:
    from mr_cosim.tuning import CONTROLLERS

    p = subparsers.add_parser(
        "tune",
        help="tune controller gains by co-simulation (Eq. 6.3 / 6.7)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", type=Path, help="scenario JSON file with a controller component")
    p.add_argument("--controller", required=True, choices=sorted(CONTROLLERS), help="what to tune")
    p.add_argument("--component", default="ctl", help="controller component name in the scenario (default ctl)")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="scenario override applied to every evaluation (as in cosim run)",
    )
    p.add_argument("--bounds", type=_bounds, default=None, help="JSON list of [lo, hi] per tuned parameter")
    p.add_argument("--current-weight", type=float, default=None, help="w_i of Eq. 6.7 (default per controller)")
    p.add_argument("--seed", type=int, default=0, help="differential-evolution seed (default 0)")
    p.add_argument("--maxiter", type=int, default=5, help="differential-evolution generations (default 5)")
    p.add_argument("--popsize", type=int, default=4, help="population = popsize x parameters (default 4)")
    p.add_argument("--local-maxfev", type=int, default=30, help="Nelder-Mead evaluations (default 30, 0 = skip)")
    p.add_argument("--workers", type=int, default=2, help="parallel co-simulations (default 2)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default results/tune_<scenario>_<name>)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from mr_cosim.orchestrator.errors import ScenarioError
    from mr_cosim.tuning import CONTROLLERS, TuningProblem, tune, write_outputs

    if not args.scenario.is_file():
        print(f"cosim tune: scenario file {args.scenario} not found", file=sys.stderr)
        return 2
    try:
        problem = TuningProblem(
            str(args.scenario),
            CONTROLLERS[args.controller],
            args.component,
            tuple(args.overrides),
            tuple(args.bounds) if args.bounds else None,
            args.current_weight,
        )
        result = tune(
            problem,
            seed=args.seed,
            maxiter=args.maxiter,
            popsize=args.popsize,
            local_maxfev=args.local_maxfev,
            workers=args.workers,
            progress=not args.no_progress,
        )
    except ScenarioError as err:
        print(f"cosim tune: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    except ValueError as err:
        print(f"cosim tune: {err}", file=sys.stderr)
        return 2
    out = args.out or Path("results") / f"tune_{args.scenario.stem}_{args.controller}"
    paths = write_outputs(result, out)
    best = result.best
    print(
        f"{args.controller}: J = {result.objective:.6g} (KPI1 {best.get('kpi1', float('nan')):.4f}, "
        f"KPI2 {best.get('kpi2', float('nan')):.4f}) after {len(result.history)} co-simulations in "
        f"{result.wall_s:.1f} s"
    )
    print("gains: " + ", ".join(f"{k} = {v:.6g}" for k, v in result.gains.items()))
    print(f"fragment: {paths['fragment']}\nreport: {paths['report']}")
    return 0
