"""``cosim run SCENARIO [--set comp.param=value ...] [--out DIR]``: run a co-simulation scenario.

Built-in FMU names resolve through the FMU builder (``mr_cosim.fmus.builder.ensure_built``); paths ending
in ``.fmu`` are used as they are (relative to the scenario file).  KPIs use the ride metrics of
``mr_cosim.components.metrics.ride`` plus the orchestrator's generic statistics.

Exit codes: 0 complete (also when an FMU ends the simulation itself with fmi2Terminated: the
results end at its fmi2LastSuccessfulTime), 1 the run stopped early (an FMU could not be loaded,
instantiated or initialised, an FMU error/discard, a non-finite output; partial results are
written and flagged incomplete), 2 scenario or output-directory error (nothing ran),
3 complete but the coupling diverged (Jacobi/Gauss-Seidel coupled signals growing without bound:
results written, flagged in metadata.json "divergence"), 130 Ctrl-C.

SCENARIO may also be an SSP 1.0 package (``system.ssp``): its FMUs, connections, parameter
bindings, default experiment and OSP step-size annotations become the scenario (algorithm
jacobi, as libcosim runs it); ``--set`` works on it as on a JSON scenario.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from mr_cosim.orchestrator.errors import ScenarioError

if TYPE_CHECKING:
    from mr_cosim.orchestrator.kpi import KpiFunction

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


#: ride metrics of ``mr_cosim.components.metrics.ride``: KPI kind -> (function name, passes fs_hz, passes options)
_RIDE_KPIS = {
    "kpi1": ("kpi1", True, False),
    "kpi2": ("kpi2", True, False),
    "energy": ("damper_energy_J", None, True),
    "settling_time": ("settling_time_s", None, True),
    "rms": ("rms", False, False),
    "peak": ("peak_abs", False, False),
    "wk_rms": ("wk_weighted_rms", True, False),
    "vdv": ("vibration_dose_value", True, False),
}


def _ride_kpi(function: str, fs: bool | None, options: bool) -> KpiFunction:
    def kpi(t, x, **o):  # noqa: ANN001, ANN202 - the KPI hook's signature
        from mr_cosim.components.metrics import ride as rm  # (scipy: imported when a KPI is computed)

        f = getattr(rm, function)
        if fs is None:  # (time, values, **options)
            return f(t, x, **o)
        # (kpi1/kpi2 take the option acceleration_unit "m/s2" | "g", docs/studies.md)
        return f(x, fs_hz=rm.sampling_rate_hz(t), **o) if fs else f(x)

    return kpi


def kpi_registry() -> dict[str, KpiFunction]:
    """Generic statistics plus the ride metrics of ``mr_cosim.components.metrics.ride`` (if present)."""
    import importlib.util

    from mr_cosim.orchestrator.kpi import GENERIC_KPIS

    reg: dict[str, KpiFunction] = dict(GENERIC_KPIS)
    if importlib.util.find_spec("mr_cosim.components.metrics.ride") is None:
        return reg
    reg.update({kind: _ride_kpi(*spec) for kind, spec in _RIDE_KPIS.items()})
    return reg


def add_scenario_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=Path, help="scenario JSON file")
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="COMP.PARAM=VALUE",
        help="override a component parameter (or any dotted scenario key, e.g. algorithm.name=jacobi)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "run",
        help="run a co-simulation scenario",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_scenario_arguments(p)
    p.add_argument("--out", type=Path, default=None, help="output directory (default: results/<scenario file stem>)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="never show a progress bar")
    p.set_defaults(func=main)


def main(args: argparse.Namespace, resolver: Callable[[str], Path] = builtin_fmu) -> int:
    from mr_cosim.orchestrator.output_dir import OutputDirError, claim_output_dir

    out = args.out if args.out is not None else DEFAULT_OUT / args.scenario.stem
    try:  # before any FMU is built or loaded
        lock = claim_output_dir(out)
    except OutputDirError as err:
        print(f"cosim run: {err}", file=sys.stderr)
        return err.exit_code
    try:
        return _run(args, resolver, out, lock)
    finally:
        lock.release()


def _run(args: argparse.Namespace, resolver: Callable[[str], Path], out: Path, lock) -> int:  # noqa: ANN001
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    registry = kpi_registry()
    try:
        prep = prepare(args.scenario, args.overrides, resolver, registry)
    except ScenarioError as err:
        print(f"cosim run: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    for w in prep.warnings:
        print(f"warning: {w}", file=sys.stderr)
    try:
        result, paths = run_prepared(
            prep, out, registry, progress=not args.no_progress, plots=not args.no_plots, lock=lock
        )
    except ScenarioError as err:
        print(f"cosim run: scenario error\n{err}", file=sys.stderr)
        return err.exit_code
    except OSError as err:  # writing the results (disk full, permissions changed during the run)
        print(f"cosim run: cannot write the results into {out}: {err.strerror or err}", file=sys.stderr)
        return 1
    st = result.statistics
    state = ("DIVERGED" if st.get("divergence") else "complete") if result.complete else "INCOMPLETE"
    print(
        f"{prep.scenario.name}: {state}; "
        f"{result.simulated_time_s:.6g} s simulated in {result.wall_time_s:.3g} s "
        f"(real-time factor {result.real_time_factor:.3g}); "
        f"{result.algorithm.get('name')} mean iterations {st.get('iterations_mean', 0):.3g}"
    )
    if st.get("nonconverged_steps"):
        print(
            f"warning: {st['nonconverged_steps']} macro steps did not converge "
            f"(max scaled residual {st['max_final_residual_scaled']:.3g}); the smallest-residual iterate was accepted",
            file=sys.stderr,
        )
    ended = st.get("terminated_by")
    if ended:
        print(
            f"note: component '{ended['component']}' ended the simulation at t = {ended['time_s']:.6g} s "
            "(fmi2Discard + fmi2Terminated); results end there"
        )
    div = st.get("divergence")
    if div:
        print(f"cosim run: DIVERGING: {div['message']}", file=sys.stderr)
    print(f"results: {out}")
    if not result.complete and (result.failure or {}).get("phase") == "load":
        print(
            f"cosim run: could not start: {result.error}; nothing ran ({paths['metadata']} says why)", file=sys.stderr
        )
    elif not result.complete:
        print(f"cosim run: stopped early: {result.error}; partial results written to {paths['csv']}", file=sys.stderr)
    return result.exit_code
