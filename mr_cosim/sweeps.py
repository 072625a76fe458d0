"""Parameter sweeps: a sweep file -> one co-simulation per case on Dask -> one tidy table.

A sweep file (JSON, validated by :class:`SweepFile`) names a base scenario and what to vary::

    {
      "name": "slope sweep",
      "scenario": "../scenarios/offroad_slope_passive.json",   # relative to the sweep file
      "set": {"stop_time": 5.0},                                # overrides applied to every case
      "grid": {"tyre.slope": {"start": -10, "stop": 10, "num": 5, "scale": 0.017453292519943295}},
      "cases": [{"label": "dry sand", "set": {"tyre.soil": "dry_sand"}},
                {"label": "Upland", "set": {"tyre.soil": "upland_sandy_loam"}}]
    }

Overrides are the ``cosim run --set`` mechanism (``comp.param`` = a component parameter, any
other dotted path = a scenario key).  ``grid`` is a Cartesian product of value lists (or ranges
``{"start", "stop", "num" | "step", "scale"}``, ``scale`` converting e.g. degrees to radians);
``cases`` is an explicit list, each case optionally with its own ``scenario`` file and a
``label``.  With both, every case is crossed with every grid point.

Each case runs the same functions as ``cosim run`` (:func:`mr_cosim.orchestrator.runner.prepare` and
:func:`~mr_cosim.orchestrator.runner.run_prepared`) inside a Dask worker process (a
``distributed.LocalCluster`` with one thread per worker by default, or an existing scheduler),
writing its usual result folder under ``OUT/cases/<case_id>``.  A case that raises or stops
early is retried once; a case whose worker process dies is reported by Dask as ``KilledWorker``
(the local scheduler's ``allowed-failures`` is 0, so only the tasks running on that worker are
affected; at most one task per worker thread is in flight) and is retried once too.  Failures
are recorded, never lose the other cases.  The table ``OUT/results.parquet`` (+ ``.csv``) has a
row per case: ``case_id``, ``label``, ``scenario``, one column per varied key, ``status``
(``complete`` | ``failed``), ``error``, ``attempts``, ``wall_time_s`` (case wall time in the
worker), ``cpu_time_s`` (CPU time of the worker process over the case), ``simulated_time_s``, ``worker``, ``result_dir`` and one column per KPI of the scenario.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from mr_cosim.orchestrator.errors import Issue, ScenarioError
from mr_cosim.orchestrator.scenario import json_path

if TYPE_CHECKING:
    import concurrent.futures

ParamValue = bool | int | float | str

#: Columns every results table has, in this order (KPI and varied-parameter columns follow/precede).
BASE_COLUMNS = ("case_id", "label", "scenario")
STATUS_COLUMNS = (
    "status",
    "error",
    "attempts",
    "wall_time_s",
    "cpu_time_s",
    "simulated_time_s",
    "worker",
    "result_dir",
)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class RangeSpec(_Strict):
    """``start`` … ``stop`` (inclusive) in ``num`` points or steps of ``step``, times ``scale``."""

    start: float
    stop: float
    num: int | None = Field(default=None, ge=1, description="number of points (linspace)")
    step: float | None = Field(default=None, description="spacing (stop included when on the grid)")
    scale: float = Field(default=1.0, description="factor applied to every value (e.g. deg -> rad)")

    @model_validator(mode="after")
    def _one_of(self) -> RangeSpec:
        if (self.num is None) == (self.step is None):
            raise ValueError("give exactly one of 'num' or 'step'")
        if self.step is not None:
            if self.step == 0 or (self.stop - self.start) * self.step < 0:
                raise ValueError(f"step {self.step} does not lead from start {self.start} to stop {self.stop}")
        return self

    def values(self) -> list[float]:
        if self.num is not None:
            raw = np.linspace(self.start, self.stop, self.num)
        else:
            n = int(math.floor((self.stop - self.start) / self.step + 1e-9)) + 1
            raw = self.start + self.step * np.arange(n)
        return [float(v) * self.scale for v in raw]


class CaseSpec(_Strict):
    """One explicit case: a label, optionally its own scenario file, and overrides."""

    label: str | None = None
    scenario: str | None = Field(default=None, description="scenario file relative to the sweep file")
    set: dict[str, ParamValue] = Field(default_factory=dict, description="overrides 'comp.param' or 'key.path'")
    thesis: dict[str, float] = Field(default_factory=dict, description="the thesis's published values (for the report)")


class FindingSpec(_Strict):
    """A qualitative claim of the thesis the report checks: ``cases`` better than ``than`` on ``kpi``."""

    claim: str
    kpi: str
    better: str = Field(pattern="^(higher|lower)$")
    cases: list[str] = Field(min_length=1, description="case labels that should be better")
    than: list[str] = Field(min_length=1, description="case labels they should beat")
    mode: str = Field(
        default="all",
        pattern="^(all|each|gain)$",
        description="'all': every case beats every 'than'; 'each': pairwise in order "
        "(cases[i] beats than[i], e.g. a monotone trend); 'gain': cases = [A, A0] and "
        "than = [B, B0], the gain A - A0 beats the gain B - B0 (e.g. a controller's gain over "
        "MRPassive on the road against off the road)",
    )

    @model_validator(mode="after")
    def _gain_pairs(self) -> FindingSpec:
        if self.mode == "gain" and not len(self.cases) == len(self.than) == 2:
            raise ValueError("mode 'gain' needs cases = [case, its baseline] and than = [case, its baseline]")
        return self


class SweepFile(_Strict):
    """A parameter sweep over a base scenario (see the module docstring)."""

    schema_ref: str | None = Field(default=None, alias="$schema")
    name: str = "sweep"
    description: str | None = None
    scenario: str | None = Field(default=None, description="base scenario file, relative to the sweep file")
    set: dict[str, ParamValue] = Field(default_factory=dict, description="overrides applied to every case")
    grid: dict[str, list[ParamValue] | RangeSpec] = Field(default_factory=dict)
    cases: list[CaseSpec] = Field(default_factory=list)
    retries: int = Field(default=1, ge=0, le=5, description="re-runs of a failed case")
    plots: bool = Field(default=False, description="write each case's PNG plots")
    findings: list[FindingSpec] = Field(default_factory=list)

    @field_validator("grid")
    @classmethod
    def _grid_values(cls, v: dict[str, Any]) -> dict[str, Any]:
        for key, values in v.items():
            if isinstance(values, list) and not values:
                raise ValueError(f"grid '{key}' has no values")
        return v

    @model_validator(mode="after")
    def _has_scenario(self) -> SweepFile:
        if self.scenario is None and (not self.cases or any(c.scenario is None for c in self.cases)):
            raise ValueError("give a base 'scenario' or a 'scenario' in every case")
        if not self.grid and not self.cases:
            raise ValueError("nothing to vary: give 'grid' and/or 'cases'")
        return self


class SweepError(ScenarioError):
    """The sweep file is malformed (exit code 2); issues name the file and the JSON path."""


def load_sweep(path: str | Path) -> SweepFile:
    """Read and validate a sweep file; errors name the file and the JSON path."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise SweepError(path, [Issue("$", f"cannot read the sweep file: {err.strerror}")]) from None
    except json.JSONDecodeError as err:
        raise SweepError(
            path, [Issue("$", f"invalid JSON at line {err.lineno}, column {err.colno}: {err.msg}")]
        ) from None
    try:
        return SweepFile.model_validate(data)
    except ValidationError as err:
        issues = []
        errors = err.errors(include_url=False)
        clean_locs = [tuple(p for p in e["loc"] if not _is_type_tag(p)) for e in errors]
        for e, loc in zip(errors, clean_locs):
            # a union (list | range) reports both branches: keep the branch that matched the input's type
            if e["type"] == "list_type" and any(o != loc and o[: len(loc)] == loc for o in clean_locs):
                continue
            msg = e["msg"].removeprefix("Value error, ")
            if e["type"] == "extra_forbidden":
                msg = f"unknown key; expected one of {sorted(SweepFile.model_fields)} (see mr_cosim/sweeps.py)"
            elif e["type"] != "missing" and not isinstance(e.get("input"), (dict, list)):
                msg = f"{msg} (got {e.get('input')!r})"
            issues.append(Issue(json_path(loc), msg))
        raise SweepError(path, issues) from None


def _is_type_tag(part: Any) -> bool:
    """pydantic puts union member names ('list[...]', 'RangeSpec', 'int') into error locations."""
    return isinstance(part, str) and (
        part in ("RangeSpec", "bool", "int", "float", "str") or part.startswith(("list[", "function-"))
    )


@dataclass(frozen=True)
class Case:
    """One expanded case: where its scenario is, its overrides and what was varied."""

    case_id: str
    label: str
    scenario: Path
    overrides: tuple[str, ...]
    varied: dict[str, ParamValue]
    thesis: dict[str, float] = field(default_factory=dict)


def _override(key: str, value: ParamValue) -> str:
    return f"{key}={json.dumps(value)}"


def expand_cases(sweep: SweepFile, sweep_file: str | Path) -> list[Case]:
    """Every case of the sweep (cases × grid), with ids ``case_000`` … in order."""
    base_dir = Path(sweep_file).resolve().parent
    grid_keys = list(sweep.grid)
    grid_values = [g.values() if isinstance(g, RangeSpec) else list(g) for g in sweep.grid.values()]
    points = [dict(zip(grid_keys, combo)) for combo in itertools.product(*grid_values)] if grid_keys else [{}]
    explicit = sweep.cases or [CaseSpec()]
    cases = []
    for spec, point in itertools.product(explicit, points):
        scenario = (base_dir / (spec.scenario or sweep.scenario)).resolve()
        varied = {**spec.set, **point}
        overrides = tuple(_override(k, v) for k, v in {**sweep.set, **varied}.items())
        parts = [spec.label] if spec.label else []
        parts += [f"{k}={_short(v)}" for k, v in point.items()]
        if not parts:
            parts = [f"{k}={_short(v)}" for k, v in varied.items()] or [scenario.stem]
        cases.append(Case(f"case_{len(cases):03d}", ", ".join(parts), scenario, overrides, varied, dict(spec.thesis)))
    return cases


def _short(v: ParamValue) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


# -- one case (runs in the worker process) ------------------------------------------------


class CaseFailed(RuntimeError):
    """A case raised, could not be prepared, or stopped early (message says which)."""


def fmu_resolver(fmu_paths: Mapping[str, str] | None = None) -> Callable[[str], Path]:
    """Built-in FMU name -> path: the path in ``fmu_paths`` when that file exists here, else
    ``cosim run``'s resolver (which hashes the FMU's source closure to find or build it).

    The client resolves every FMU of a sweep once (:func:`prepare_resources`); the cases then
    skip the ~0.3 s source hash per FMU and component type.  On a remote worker where the
    client's path does not exist the worker resolves (and if need be builds) it itself.
    """
    from mr_cosim.commands.run import builtin_fmu

    known = dict(fmu_paths or {})

    def resolve(name: str) -> Path:
        path = known.get(name)
        return Path(path) if path is not None and os.path.isfile(path) else builtin_fmu(name)

    return resolve


def run_case(
    scenario: str, overrides: list[str], out_dir: str, plots: bool = False, fmu_paths: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """Run one case exactly as ``cosim run`` does and return its KPIs and timings.

    ``fmu_paths``: built-in FMU name -> built FMU file, as :func:`prepare_resources` returns
    (see :func:`fmu_resolver`).  Raises :class:`CaseFailed` (a plain, picklable exception)
    when the scenario is invalid, an FMU fails, or the run stops early; partial results stay
    in ``out_dir``.
    """
    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    t0, c0 = time.perf_counter(), time.process_time()
    registry = kpi_registry()
    try:
        prep = prepare(scenario, list(overrides), fmu_resolver(fmu_paths), registry)
        result, paths = run_prepared(prep, out_dir, registry, progress=False, plots=plots)
    except ScenarioError as err:
        raise CaseFailed(f"scenario error: {err}") from None
    except Exception as err:  # noqa: BLE001 - anything an FMU or the master raises fails the case
        raise CaseFailed(f"{type(err).__name__}: {err}") from None
    if not result.complete:
        raise CaseFailed(f"run stopped early: {result.error}")
    kpis: dict[str, Any] = {}
    if "kpis" in paths:
        kpis = json.loads(Path(paths["kpis"]).read_text())["kpis"]
    return {
        "kpis": kpis,
        "wall_time_s": time.perf_counter() - t0,
        "cpu_time_s": time.process_time() - c0,
        "simulated_time_s": float(result.simulated_time_s),
        "worker": f"pid {os.getpid()}",
    }


# -- running a sweep ------------------------------------------------------------------------


def builtin_fmu_names(cases: Iterable[Case]) -> set[str]:
    """Names of the built-in FMUs (not ``.fmu`` paths) the cases use, after their overrides."""
    from mr_cosim.orchestrator.scenario import load_scenario

    names: set[str] = set()
    for case in cases:
        scenario, _ = load_scenario(case.scenario, list(case.overrides))
        names |= {c.fmu for c in scenario.components.values() if not c.fmu.lower().endswith(".fmu")}
    return names


def prepare_resources(cases: list[Case]) -> dict[str, str]:
    """Validate every case, build the built-in FMUs and the P-LUTs they need, once, here.

    Done before any case runs so workers never race to build the same file.  Returns the
    built-in FMU name -> FMU file map to hand to :func:`run_case` (``fmu_paths``).  Raises
    :class:`ScenarioError` naming the case when one does not validate.
    """
    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.orchestrator.runner import prepare
    from mr_cosim.orchestrator.scenario import load_scenario

    for case in cases:
        try:
            load_scenario(case.scenario, list(case.overrides))
        except ScenarioError as err:
            raise ScenarioError(
                err.file, [Issue(f"{case.case_id} ({case.label}) {i.json_path}", i.message) for i in err.issues]
            ) from None
    names = builtin_fmu_names(cases)
    paths: dict[str, str] = {}
    if names:
        from mr_cosim.fmus.builder import ensure_built

        paths = {n: str(p) for n, p in ensure_built(sorted(names)).items()}
    resolver = fmu_resolver(paths)
    soils: set[str] = set()
    registry = kpi_registry()
    for case in cases:
        try:
            prepare(case.scenario, list(case.overrides), resolver, registry)
        except ScenarioError as err:
            raise ScenarioError(
                err.file, [Issue(f"{case.case_id} ({case.label}) {i.json_path}", i.message) for i in err.issues]
            ) from None
        scenario, _ = load_scenario(case.scenario, list(case.overrides))
        for comp in scenario.components.values():
            if comp.fmu == "TyreSoil" and not str(comp.parameters.get("plut_file", "")):
                soils.add(str(comp.parameters.get("soil", "dry_sand")))
    if soils:
        from mr_cosim.datafiles import cached_plut

        for soil in sorted(soils):
            cached_plut(soil, progress=False)
    return paths


@dataclass
class Outcome:
    """What happened to one case."""

    case: Case
    status: str = "failed"
    error: str = ""
    attempts: int = 0
    payload: dict[str, Any] = field(default_factory=dict)


def _error_text(err: BaseException) -> str:
    name = type(err).__name__
    text = str(err)
    if name == "KilledWorker":
        return f"worker process died while running the case (KilledWorker: {text})"
    return text if isinstance(err, CaseFailed) else f"{name}: {text}"


def run_cases_serial(
    cases: list[Case],
    out: Path,
    retries: int = 1,
    plots: bool = False,
    progress: Callable[[Outcome], None] | None = None,
    fmu_paths: Mapping[str, str] | None = None,
) -> list[Outcome]:
    """Run the cases one after another in this process (no isolation: a crash ends the sweep)."""
    outcomes = []
    for case in cases:
        oc = Outcome(case)
        while oc.attempts <= retries:
            oc.attempts += 1
            try:
                oc.payload = run_case(
                    str(case.scenario), list(case.overrides), str(out / "cases" / case.case_id), plots, fmu_paths
                )
                oc.status, oc.error = "complete", ""
                break
            except CaseFailed as err:
                oc.error = str(err)
        outcomes.append(oc)
        if progress:
            progress(oc)
    return outcomes


#: How long a sweep waits for a live Dask worker before it reports that all workers died [s]
#: (a nanny restarts a crashed local worker in seconds on an idle machine, but took over 120 s
#: on a 2-core machine under a load average of 30).
WORKER_TIMEOUT_S = 300.0


class NoWorkers(RuntimeError):
    """No Dask worker came up (or came back) within the timeout; the message says what was awaited."""


def _no_worker_text(client: Any, timeout_s: float) -> str:
    address = getattr(getattr(client, "scheduler", None), "address", None) or "the scheduler"
    return f"not run: no Dask worker alive at {address} for {timeout_s:g} s (all workers died and none was restarted)"


def wait_for_workers(client: Any, n_workers: int, timeout_s: float = WORKER_TIMEOUT_S) -> None:
    """``client.wait_for_workers(n_workers)`` with a timeout: :class:`NoWorkers` names what it awaited."""
    from distributed import TimeoutError as DaskTimeout  # asyncio's: not the builtin one before 3.11

    try:
        client.wait_for_workers(n_workers, timeout=timeout_s)
    except (TimeoutError, DaskTimeout) as err:
        address = getattr(getattr(client, "scheduler", None), "address", None) or "the scheduler"
        alive = len(client.nthreads())
        raise NoWorkers(f"waited {timeout_s:g} s for {n_workers} Dask worker(s) at {address}; {alive} came up") from err


def run_cases_dask(
    cases: list[Case],
    out: Path,
    client: Any,
    retries: int = 1,
    plots: bool = False,
    progress: Callable[[Outcome], None] | None = None,
    poll_s: float = 0.5,
    fmu_paths: Mapping[str, str] | None = None,
    worker_timeout_s: float = WORKER_TIMEOUT_S,
) -> list[Outcome]:
    """Run the cases on a ``distributed.Client``.

    At most one case per *live* worker thread is in flight (re-counted every ``poll_s``), so a
    worker that dies only takes its own case with it, also while the nanny restarts it; a retry
    goes to the front of the queue.  When no worker has been alive for ``worker_timeout_s``
    seconds, every case not finished is recorded as failed with a message saying so (the
    sweep returns; nothing waits forever).  ``fmu_paths`` as for :func:`run_case`.
    """
    from distributed import TimeoutError as DaskTimeout
    from distributed import wait

    queue = list(cases)
    outcomes = {c.case_id: Outcome(c) for c in cases}
    in_flight: dict[Any, str] = {}
    no_worker_since: float | None = None

    def submit(case: Case) -> None:
        oc = outcomes[case.case_id]
        oc.attempts += 1
        fut = client.submit(
            run_case,
            str(case.scenario),
            list(case.overrides),
            str(out / "cases" / case.case_id),
            plots,
            fmu_paths,
            key=f"{case.case_id}-attempt{oc.attempts}-{time.time_ns()}",
            pure=False,
        )
        in_flight[fut] = case.case_id

    def give_up() -> None:
        text = _no_worker_text(client, worker_timeout_s)
        for fut, case_id in list(in_flight.items()):
            fut.cancel()
            queue.insert(0, outcomes[case_id].case)
        in_flight.clear()
        for case in queue:
            oc = outcomes[case.case_id]
            oc.status, oc.error = "failed", f"{text}; last error: {oc.error}" if oc.error else text
            if progress:
                progress(oc)
        queue.clear()

    while queue or in_flight:
        capacity = sum(client.nthreads().values())
        if capacity == 0:
            now = time.monotonic()
            no_worker_since = now if no_worker_since is None else no_worker_since
            if now - no_worker_since >= worker_timeout_s:
                give_up()
                break
            if not in_flight:
                try:
                    client.wait_for_workers(1, timeout=max(poll_s, worker_timeout_s - (now - no_worker_since)))
                except (TimeoutError, DaskTimeout):
                    pass  # the next round sees no capacity for worker_timeout_s and gives up
                continue
        else:
            no_worker_since = None
        while queue and len(in_flight) < capacity:
            submit(queue.pop(0))
        if not in_flight:
            continue
        try:
            done, _ = wait(list(in_flight), timeout=poll_s, return_when="FIRST_COMPLETED")
        except DaskTimeout:
            continue
        for fut in done:
            oc = outcomes[in_flight.pop(fut)]
            try:
                oc.payload = fut.result()
                oc.status, oc.error = "complete", ""
            except Exception as err:  # noqa: BLE001 - CaseFailed, KilledWorker, anything the worker raised
                oc.error = _error_text(err)
                if oc.attempts <= retries:
                    queue.insert(0, oc.case)
                    fut.release()
                    continue
            fut.release()
            if progress:
                progress(oc)
    return [outcomes[c.case_id] for c in cases]


def local_cluster(n_workers: int) -> Any:
    """A ``LocalCluster`` of ``n_workers`` single-threaded worker processes.

    ``allowed-failures = 0``: a task running on a worker that dies fails at once with
    ``KilledWorker`` (our own retry re-runs it once); workers are not daemons so a case may use
    process pools (P-LUT generation).  Each worker preloads this module, whose
    :func:`dask_setup` imports what every case needs while the worker starts.

    The workers are started with the ``forkserver`` method, the server preloading those modules
    once (:func:`_forkserver_preload`): each worker is a fork that has them imported already,
    instead of a fresh interpreter importing them (docs/design-notes.md).  A worker the nanny
    restarts after a crash is spawned with Dask's default method.
    """
    import logging

    import dask
    from distributed import LocalCluster

    with dask.config.set(
        {
            "distributed.scheduler.allowed-failures": 0,
            "distributed.worker.daemon": False,
            "distributed.worker.multiprocessing-method": "forkserver",
        }
    ):
        _forkserver_preload()
        return LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.ERROR,
            preload=[__name__],
        )


def _forkserver_preload() -> None:
    """Make the forkserver import Dask and the case modules before it forks the workers.

    Dask sets its own forkserver preload list the first time it asks for the context; asking first
    and then replacing the list keeps ours (it takes effect when the forkserver starts, i.e. for
    the first forkserver cluster of this process)."""
    from distributed.utils import get_mp_context

    from mr_cosim.fmus.registry import FMU_SPECS

    ctx = get_mp_context()
    if hasattr(ctx, "set_forkserver_preload"):
        ctx.set_forkserver_preload(
            [
                "distributed",
                __name__,
                "mr_cosim.orchestrator.runner",
                "mr_cosim.commands.run",
                *(spec.module for spec in FMU_SPECS),
            ]
        )


def start_local_cluster(n_workers: int) -> concurrent.futures.Future[Any]:
    """Start :func:`local_cluster` in a background thread; ``.result()`` is the cluster.

    ``cosim sweep`` starts the cluster this way before it validates the cases and builds the
    FMUs, so worker spawn and imports overlap with that client-side work.
    """
    import concurrent.futures

    pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="cosim-cluster")
    future = pool.submit(local_cluster, n_workers)
    pool.shutdown(wait=False)
    return future


#: How long a local cluster may take to start (its own worker start-up timeouts are shorter) [s].
CLUSTER_START_TIMEOUT_S = 300.0


def cluster_from(future: concurrent.futures.Future[Any], timeout_s: float = CLUSTER_START_TIMEOUT_S) -> Any:
    """The cluster of :func:`start_local_cluster`, waiting at most ``timeout_s`` (:class:`NoWorkers`)."""
    import concurrent.futures

    try:
        return future.result(timeout=timeout_s)
    except concurrent.futures.TimeoutError as err:
        raise NoWorkers(f"the local Dask cluster did not start within {timeout_s:g} s") from err


def discard_cluster(future: concurrent.futures.Future[Any], timeout_s: float = CLUSTER_START_TIMEOUT_S) -> None:
    """Close a cluster from :func:`start_local_cluster` (waits at most ``timeout_s`` for it to start)."""
    try:
        future.result(timeout=timeout_s).close()
    except Exception:  # noqa: BLE001 - a cluster that failed (or is still failing) to start has nothing to close
        pass


def preload_case_modules() -> None:
    """Import what every case imports: the master, ``cosim run``'s resolver and KPIs, and every
    built-in FMU's slave module with the libraries behind them (numpy, scipy, pandas, casadi,
    fmpy, pythonfmu).

    The built-in FMUs run in-process and import their own bundled copy of ``fmus``/``components``
    (under a per-FMU package name) at their first instantiation, but share these third-party
    libraries.  Done while the client validates, off the critical path
    (docs/design-notes.md)."""
    import importlib

    import mr_cosim.commands.run  # noqa: F401
    import mr_cosim.orchestrator.runner  # noqa: F401
    from mr_cosim.fmus.registry import FMU_SPECS

    for spec in FMU_SPECS:
        try:
            importlib.import_module(spec.module)
        except ImportError:  # an FMU missing from this checkout; a case using it reports that
            pass


def dask_setup(worker: Any) -> None:  # noqa: ARG001 - the Dask preload hook's signature
    """Dask worker preload hook (:func:`local_cluster`): :func:`preload_case_modules`."""
    preload_case_modules()


def results_table(outcomes: list[Outcome], out: Path) -> pd.DataFrame:
    """The tidy table: one row per case (see the module docstring for the columns)."""
    varied_keys: list[str] = []
    kpi_keys: list[str] = []
    for oc in outcomes:
        varied_keys += [k for k in oc.case.varied if k not in varied_keys]
        kpi_keys += [k for k in oc.payload.get("kpis", {}) if k not in kpi_keys]
    rows = []
    for oc in outcomes:
        row: dict[str, Any] = {"case_id": oc.case.case_id, "label": oc.case.label, "scenario": str(oc.case.scenario)}
        row.update({k: oc.case.varied.get(k) for k in varied_keys})
        kpis = oc.payload.get("kpis", {})
        errors = [oc.error] if oc.error else []
        kvals: dict[str, float] = {}
        for k in kpi_keys:
            v = kpis.get(k)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                kvals[k] = float(v)
            else:  # not a KPI of this case's scenario (None), or the KPI's error message
                kvals[k] = float("nan")
                if v is not None:
                    errors.append(f"KPI {k}: {v}")
        row.update(
            {
                "status": oc.status,
                "error": "; ".join(errors),
                "attempts": oc.attempts,
                "wall_time_s": oc.payload.get("wall_time_s", float("nan")),
                "cpu_time_s": oc.payload.get("cpu_time_s", float("nan")),
                "simulated_time_s": oc.payload.get("simulated_time_s", float("nan")),
                "worker": oc.payload.get("worker", ""),
                "result_dir": str(Path("cases") / oc.case.case_id),
            }
        )
        for k, v in kvals.items():
            row[k if k not in row else f"kpi_{k}"] = v
        rows.append(row)
    frame = pd.DataFrame(rows)
    for col in varied_keys:
        kinds = {type(v) for v in frame[col] if v is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:
            frame[col] = frame[col].map(lambda v: None if v is None else str(v))
    return frame


def write_table(frame: pd.DataFrame, out: Path) -> dict[str, Path]:
    paths = {"parquet": out / "results.parquet", "csv": out / "results.csv"}
    frame.to_parquet(paths["parquet"], index=False)
    frame.to_csv(paths["csv"], index=False, float_format="%.10g")
    return paths


def write_manifest(sweep: SweepFile, sweep_file: Path, cases: list[Case], out: Path) -> Path:
    """``OUT/sweep.json``: the sweep file as given plus every expanded case (read by ``cosim report``)."""
    doc = {
        "format": "mr-cosim-sweep",
        "version": 1,
        "sweep_file": str(sweep_file),
        "code_version": code_version(),
        "sweep": sweep.model_dump(mode="json", by_alias=True, exclude_none=True),
        "cases": [
            {
                "case_id": c.case_id,
                "label": c.label,
                "scenario": str(c.scenario),
                "overrides": list(c.overrides),
                "varied": c.varied,
                "thesis": c.thesis,
            }
            for c in cases
        ],
    }
    path = out / "sweep.json"
    path.write_text(json.dumps(doc, indent=2) + "\n")
    return path


def code_version() -> str:
    """``git describe --always --dirty`` of the checkout this module runs from, or ``unknown``."""
    import subprocess

    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "sweep"
