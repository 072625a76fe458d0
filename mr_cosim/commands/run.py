"""``cosim run SCENARIO [--set comp.param=value ...] [--out DIR]``: run a co-simulation scenario.

Built-in FMU names resolve through the FMU builder (``mr_cosim.fmus.builder.ensure_built``); paths ending
in ``.fmu`` are used as they are (relative to the scenario file).  KPIs use the ride metrics of
``mr_cosim.components.metrics.ride`` plus the orchestrator's generic statistics.

Exit codes: 0 complete, 1 the run stopped early (FMU error/discard, non-finite output; partial
results are written and flagged incomplete), 2 scenario error (nothing ran), 130 Ctrl-C.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

from mr_cosim.orchestrator.errors import ScenarioError
from mr_cosim.orchestrator.kpi import GENERIC_KPIS, KpiFunction

DEFAULT_OUT = Path("results")


def builtin_fmu(name: str) -> Path:
    """Path of the built-in FMU ``name``, building it if missing or stale."""
    try:
        from mr_cosim.fmus.builder import ensure_built
        from mr_cosim.fmus.registry import FMUS
    except ImportError as err:  # pragma: no cover - the FMU builder is part of the package
        raise LookupError(f"'{name}' is not a .fmu path and the FMU builder is unavailable ({err})") from None
    if name not in FMUS:
        import difflib

        close = difflib.get_close_matches(name, list(FMUS), n=2, cutoff=0.5)
        hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
        raise LookupError(f"unknown built-in FMU '{name}'; expected a .fmu path or one of {sorted(FMUS)}{hint}")
    return Path(ensure_built([name])[name])


def kpi_registry() -> dict[str, KpiFunction]:
    """Generic statistics plus the ride metrics of ``mr_cosim.components.metrics.ride`` (if present)."""
    reg: dict[str, KpiFunction] = dict(GENERIC_KPIS)
    try:
        from mr_cosim.components.metrics import ride as rm
    except ImportError:
        return reg

    def fs(t):  # noqa: ANN001, ANN202
        return rm.sampling_rate_hz(t)

    reg.update({
        "kpi1": lambda t, x, **o: rm.kpi1(x, fs_hz=fs(t)),
        "kpi2": lambda t, x, **o: rm.kpi2(x, fs_hz=fs(t)),
        "energy": lambda t, x, **o: rm.damper_energy_J(t, x, **o),
        "settling_time": lambda t, x, **o: rm.settling_time_s(t, x, **o),
        "rms": lambda t, x, **o: rm.rms(x),
        "peak": lambda t, x, **o: rm.peak_abs(x),
        "wk_rms": lambda t, x, **o: rm.wk_weighted_rms(x, fs_hz=fs(t)),
        "vdv": lambda t, x, **o: rm.vibration_dose_value(x, fs_hz=fs(t)),
    })
    return reg


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, help="scenario JSON file")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="COMP.PARAM=VALUE",
                   help="override a component parameter (or any dotted scenario key, e.g. algorithm.name=jacobi)")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("run", help="run a co-simulation scenario",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scenario_arguments(p)
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default: results/<scenario file stem>)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace, resolver: Callable[[str], Path] = builtin_fmu) -> int:
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    registry = kpi_registry()
    try:
        prep = prepare(args.scenario, args.overrides, resolver, registry)
    except ScenarioError as err:
        print(f"cosim run: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    for w in prep.warnings:
        print(f"warning: {w}", file=sys.stderr)
    out = args.out if args.out is not None else DEFAULT_OUT / args.scenario.stem
    try:
        result, paths = run_prepared(prep, out, registry, progress=not args.no_progress,
                                     plots=not args.no_plots)
    except ScenarioError as err:
        print(f"cosim run: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    st = result.statistics
    print(f"{prep.scenario.name}: {'complete' if result.complete else 'INCOMPLETE'}; "
          f"{result.simulated_time_s:.6g} s simulated in {result.wall_time_s:.3g} s "
          f"(real-time factor {result.real_time_factor:.3g}); "
          f"{result.algorithm.get('name')} mean iterations {st.get('iterations_mean', 0):.3g}")
    if st.get("nonconverged_steps"):
        print(f"warning: {st['nonconverged_steps']} macro steps did not converge "
              f"(max scaled residual {st['max_final_residual_scaled']:.3g}); the smallest-residual iterate was accepted",
              file=sys.stderr)
    print(f"results: {out}")
    if not result.complete:
        print(f"cosim run: stopped early: {result.error}; partial results written to {paths['csv']}",
              file=sys.stderr)
    return result.exit_code
