"""Offline controller tuning by co-simulation (thesis Sections 6.3.1, 6.4.1, 7.2.3).

Objective of a gain vector: run the scenario through the orchestrator with the gains set on the
controller component and score the recorded acceleration (sprung mass, or body heave for the
full car) with the ride-comfort KPIs of :mod:`mr_cosim.components.metrics.ride`::

    J = (10 - KPI1) + (10 - KPI2)                         (Eq. 6.3)
    J = (10 - KPI1) + (10 - KPI2) + w_i (mean I / I_max)   (Eq. 6.7, adaptive PID, cascade)

The current term is the time average of the commanded current normalised by ``I_max``
(1.1 A), so it lies in 0 ... 1 like the thesis's normalised weighted sum.

Search: :func:`scipy.optimize.differential_evolution` within the bounds (seeded, deferred updating,
evaluations mapped over a process pool: parallel and reproducible), then a bounded
Nelder-Mead stage from its best point.  Every evaluation is a complete co-simulation
(:func:`mr_cosim.orchestrator.runner.prepare` + :func:`mr_cosim.orchestrator.runner.run_prepared`); a run that stops
early scores :data:`FAILED_OBJECTIVE`.  The result is a scenario fragment with the tuned gains and
a report of every evaluation.
"""

from __future__ import annotations

import concurrent.futures
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution, minimize

from mr_cosim.components.control.classical.adaptive_pid import COMPONENT_NAMES
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A
from mr_cosim.components.metrics.ride import kpi1, kpi2, sampling_rate_hz

#: Objective of a co-simulation that did not complete (worse than any KPI pair: max 20 + w_i).
FAILED_OBJECTIVE = 100.0


@dataclass(frozen=True)
class ControllerSpec:
    """What a tuner varies for one controller: FMU parameter names, default bounds, objective."""

    name: str
    parameters: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    acceleration: str  # "component.variable" scored by the KPIs
    currents: tuple[str, ...]  # variables of the controller component averaged in Eq. 6.7
    current_weight: float = 0.0  # w_i of Eq. 6.7 (0: Eq. 6.3)
    description: str = ""
    mode: str = ""  # the controller FMU's ``mode`` parameter these gains belong to


_ADAPTIVE_BOUNDS = (
    (0.0, 0.5),
    (0.0, 0.5),
    (0.0, 0.5),
    (0.0, 3.0),
    (0.0, 3.0),
    (0.0, 3.0),
    (0.0, 0.02),
    (0.0, 0.02),
    (0.0, 0.02),
)
_FULL_CURRENTS = ("I_cmd_FL", "I_cmd_FR", "I_cmd_RL", "I_cmd_RR")

CONTROLLERS: dict[str, ControllerSpec] = {
    s.name: s
    for s in (
        ControllerSpec(
            "pid",
            ("K_P", "K_I", "K_D"),
            ((0.0, 0.5), (0.0, 3.0), (0.0, 0.02)),
            "body.Zdd_s",
            ("I_cmd",),
            0.0,
            "quarter-car PID on Zdd_s, Eq. 6.3 (Section 6.3.1)",
            mode="pid",
        ),
        ControllerSpec(
            "adaptive_pid",
            COMPONENT_NAMES,
            _ADAPTIVE_BOUNDS,
            "body.Zdd_s",
            ("I_cmd",),
            1.0,
            "quarter-car adaptive PID, Eq. 6.7 (Section 6.4.1)",
            mode="adaptive_pid",
        ),
        ControllerSpec(
            "skyhook",
            ("c_sky",),
            ((0.0, 60000.0),),
            "body.Zdd_s",
            ("I_cmd",),
            0.0,
            "skyhook damping, Eq. 6.3 objective",
            mode="skyhook",
        ),
        ControllerSpec(
            "groundhook",
            ("c_gnd",),
            ((0.0, 60000.0),),
            "body.Zdd_s",
            ("I_cmd",),
            0.0,
            "groundhook damping, Eq. 6.3 objective",
            mode="groundhook",
        ),
        ControllerSpec(
            "hybrid",
            ("c_sky", "c_gnd", "mu"),
            ((0.0, 60000.0), (0.0, 60000.0), (0.0, 1.0)),
            "body.Zdd_s",
            ("I_cmd",),
            0.0,
            "hybrid skyhook/groundhook, Eq. 6.3 objective",
            mode="hybrid",
        ),
        ControllerSpec(
            "full_car_pid",
            ("K_P", "K_I", "K_D"),
            ((0.0, 0.5), (0.0, 3.0), (0.0, 0.02)),
            "body.Zdd_b",
            _FULL_CURRENTS,
            0.0,
            "full-car PID on the heave acceleration (Section 7.2.3)",
            mode="pid",
        ),
        ControllerSpec(
            "cascade",
            ("K_P_pitch", "K_I_pitch", "K_D_pitch", *COMPONENT_NAMES),
            ((0.0, 2.0), (0.0, 2.0), (0.0, 0.02), *_ADAPTIVE_BOUNDS),
            "body.Zdd_b",
            _FULL_CURRENTS,
            1.0,
            "adaptive cascade PID, heave gains fixed from the full-car PID (Section 7.2.3), Eq. 6.7",
            mode="cascade",
        ),
    )
}


@dataclass(frozen=True)
class TuningProblem:
    """One tuning problem: scenario file, controller component and what to vary (picklable)."""

    scenario: str
    controller: ControllerSpec
    component: str = "ctl"
    overrides: tuple[str, ...] = ()
    bounds: tuple[tuple[float, float], ...] | None = None
    current_weight: float | None = None
    i_max_A: float = CURRENT_MAX_A

    def __post_init__(self) -> None:
        b = self.resolved_bounds
        if len(b) != len(self.controller.parameters):
            raise ValueError(
                f"bounds: expected {len(self.controller.parameters)} (lo, hi) pairs for "
                f"{list(self.controller.parameters)}, got {len(b)}"
            )
        for name, (lo, hi) in zip(self.controller.parameters, b):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"bounds[{name}]: expected finite lo < hi, got ({lo}, {hi})")
        if not math.isfinite(self.weight) or self.weight < 0:
            raise ValueError(f"current_weight: expected a finite weight >= 0, got {self.weight}")

    @property
    def resolved_bounds(self) -> tuple[tuple[float, float], ...]:
        return tuple(self.bounds) if self.bounds is not None else self.controller.bounds

    @property
    def weight(self) -> float:
        return self.controller.current_weight if self.current_weight is None else float(self.current_weight)

    def gains(self, x: Sequence[float]) -> dict[str, float]:
        return {n: float(v) for n, v in zip(self.controller.parameters, x)}

    def gain_overrides(self, x: Sequence[float]) -> list[str]:
        return [f"{self.component}.{n}={json.dumps(v)}" for n, v in self.gains(x).items()]


def objective_from_frame(frame: Any, problem: TuningProblem) -> dict[str, float]:
    """KPI1, KPI2, mean normalised current and the Eq. 6.3 / 6.7 objective of a recorded run."""
    t = frame["time"].to_numpy()
    acc = frame[problem.controller.acceleration].to_numpy()
    fs = sampling_rate_hz(t)
    k1, k2 = kpi1(acc, fs_hz=fs), kpi2(acc, fs_hz=fs)
    cols = [f"{problem.component}.{c}" for c in problem.controller.currents]
    mean_i = float(np.mean(frame[cols].to_numpy())) / problem.i_max_A
    return {
        "kpi1": k1,
        "kpi2": k2,
        "mean_current_norm": mean_i,
        "objective": (10.0 - k1) + (10.0 - k2) + problem.weight * mean_i,
    }


#: Built-in FMU paths resolved in this process (the builder's content hash costs ~0.4 s per FMU;
#: the sources do not change during a tuning run).  Forked pool workers inherit it.
_FMU_PATHS: dict[str, Path] = {}


def cached_builtin_fmu(name: str) -> Path:
    """:func:`mr_cosim.commands.run.builtin_fmu`, memoised per process."""
    if name not in _FMU_PATHS:
        from mr_cosim.commands.run import builtin_fmu

        _FMU_PATHS[name] = builtin_fmu(name)
    return _FMU_PATHS[name]


def evaluate(problem: TuningProblem, x: Sequence[float]) -> dict[str, Any]:
    """One real co-simulation at gains ``x``; a record with the gains, KPIs and objective."""
    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.orchestrator.runner import prepare, run_prepared

    t0 = time.perf_counter()
    record: dict[str, Any] = {"gains": problem.gains(x)}
    prep = prepare(
        problem.scenario, list(problem.overrides) + problem.gain_overrides(x), cached_builtin_fmu, kpi_registry()
    )
    signals = set(prep.scenario.recording.signals or [])
    needed = {problem.controller.acceleration, *(f"{problem.component}.{c}" for c in problem.controller.currents)}
    if prep.scenario.recording.signals is not None and not needed <= signals:
        raise ValueError(f"scenario recording.signals: the tuner needs {sorted(needed - signals)} recorded")
    result, _ = run_prepared(prep, None, progress=False, plots=False)
    if not result.complete:
        record.update(objective=FAILED_OBJECTIVE, error=result.error)
    else:
        record.update(objective_from_frame(result.frame, problem))
    record["wall_s"] = time.perf_counter() - t0
    return record


def _evaluate_pair(args: tuple[TuningProblem, tuple[float, ...]]) -> dict[str, Any]:
    return evaluate(*args)


@dataclass
class TuningResult:
    problem: TuningProblem
    x: np.ndarray
    objective: float
    best: dict[str, Any]
    history: list[dict[str, Any]] = field(default_factory=list)
    global_stage: dict[str, Any] = field(default_factory=dict)
    local_stage: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def gains(self) -> dict[str, float]:
        return self.problem.gains(self.x)

    def fragment(self) -> dict[str, Any]:
        """Scenario fragment: ``{"components": {ctl: {"parameters": gains}}}``."""
        return {"components": {self.problem.component: {"parameters": self.gains}}}

    def report(self) -> dict[str, Any]:
        return {
            "scenario": self.problem.scenario,
            "controller": self.problem.controller.name,
            "description": self.problem.controller.description,
            "component": self.problem.component,
            "overrides": list(self.problem.overrides),
            "objective_form": "Eq. 6.7" if self.problem.weight > 0 else "Eq. 6.3",
            "current_weight": self.problem.weight,
            "parameters": list(self.problem.controller.parameters),
            "bounds": [list(b) for b in self.problem.resolved_bounds],
            "settings": self.settings,
            "gains": self.gains,
            "objective": self.objective,
            "best": self.best,
            "global_stage": self.global_stage,
            "local_stage": self.local_stage,
            "evaluations": len(self.history),
            "wall_time_s": self.wall_s,
            "history": self.history,
        }


class _Evaluator:
    """Evaluations with a history, parallel over a process pool, memoised per gain vector."""

    def __init__(self, problem: TuningProblem, workers: int, progress: Callable[[int], None] | None) -> None:
        self.problem = problem
        self.workers = max(1, int(workers))
        self.pool = concurrent.futures.ProcessPoolExecutor(self.workers) if self.workers > 1 else None
        self.history: list[dict[str, Any]] = []
        self.cache: dict[tuple[float, ...], dict[str, Any]] = {}
        self.progress = progress
        self.stage = "global"

    def many(self, xs: Iterable[Sequence[float]]) -> list[dict[str, Any]]:
        keys = [tuple(float(v) for v in x) for x in xs]
        todo = [k for k in dict.fromkeys(keys) if k not in self.cache]
        pairs = [(self.problem, k) for k in todo]
        records = (
            list(self.pool.map(_evaluate_pair, pairs))
            if self.pool and len(pairs) > 1
            else [evaluate(self.problem, k) for k in todo]
        )
        for k, rec in zip(todo, records):
            rec["stage"] = self.stage
            rec["index"] = len(self.history)
            self.cache[k] = rec
            self.history.append(rec)
            if self.progress:
                self.progress(1)
        return [self.cache[k] for k in keys]

    def objective(self, x: Sequence[float]) -> float:
        return float(self.many([x])[0]["objective"])

    def map(self, func: Callable, xs: Iterable[Sequence[float]]) -> list[float]:  # noqa: ARG002
        """``workers`` callable of differential_evolution (``func`` is our own objective)."""
        return [float(r["objective"]) for r in self.many(list(xs))]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def check_scenario(problem: TuningProblem, scenario: Any) -> None:
    """The controller component exists and runs the ``mode`` the tuned gains belong to."""
    comp = scenario.components.get(problem.component)
    if comp is None:
        raise ValueError(
            f"component: the scenario has no component {problem.component!r} "
            f"(components: {sorted(scenario.components)})"
        )
    mode = comp.parameters.get("mode")
    if problem.controller.mode and mode != problem.controller.mode:
        raise ValueError(
            f"components.{problem.component}.parameters.mode: tuning {problem.controller.name!r} "
            f"needs mode {problem.controller.mode!r}, the scenario has {mode!r}"
        )


def tune(
    problem: TuningProblem,
    *,
    seed: int = 0,
    maxiter: int = 5,
    popsize: int = 4,
    local_maxfev: int = 30,
    workers: int = 2,
    tol: float = 1e-3,
    progress: bool = True,
) -> TuningResult:
    """Differential evolution (global) then bounded Nelder-Mead (local); see the module docstring."""
    for name, value, lo in (
        ("maxiter", maxiter, 0),
        ("popsize", popsize, 1),
        ("local_maxfev", local_maxfev, 0),
        ("workers", workers, 1),
    ):
        if int(value) != value or value < lo:
            raise ValueError(f"{name}: expected an integer >= {lo}, got {value!r}")
    bounds = problem.resolved_bounds
    n = len(bounds)
    n_pop = popsize * n
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_pop * (maxiter + 1) + local_maxfev, unit="run", desc=f"tune {problem.controller.name}")
    t0 = time.perf_counter()
    from mr_cosim.commands.run import kpi_registry
    from mr_cosim.orchestrator.runner import prepare

    prep = prepare(problem.scenario, list(problem.overrides), cached_builtin_fmu, kpi_registry())  # builds once, here
    check_scenario(problem, prep.scenario)
    ev = _Evaluator(problem, workers, bar.update if bar else None)
    try:
        de = differential_evolution(
            ev.objective,
            bounds,
            seed=seed,
            maxiter=maxiter,
            popsize=popsize,
            tol=tol,
            polish=False,
            updating="deferred",
            workers=ev.map,
            init="latinhypercube",
        )
        global_stage = {
            "x": [float(v) for v in de.x],
            "objective": float(de.fun),
            "nfev": int(de.nfev),
            "nit": int(de.nit),
            "message": str(de.message),
        }
        x_best, f_best = np.asarray(de.x, dtype=float), float(de.fun)
        local_stage: dict[str, Any] = {"skipped": True}
        if local_maxfev > 0:
            ev.stage = "local"
            span = np.array([hi - lo for lo, hi in bounds])
            simplex = np.vstack(
                [x_best]
                + [
                    np.clip(
                        x_best + 0.05 * span * np.eye(n)[k] * (1 if x_best[k] + 0.05 * span[k] <= bounds[k][1] else -1),
                        [b[0] for b in bounds],
                        [b[1] for b in bounds],
                    )
                    for k in range(n)
                ]
            )
            loc = minimize(
                ev.objective,
                x_best,
                method="Nelder-Mead",
                bounds=bounds,
                options={"maxfev": local_maxfev, "initial_simplex": simplex, "xatol": 1e-6, "fatol": 1e-6},
            )
            local_stage = {
                "x": [float(v) for v in loc.x],
                "objective": float(loc.fun),
                "nfev": int(loc.nfev),
                "message": str(loc.message),
            }
            if loc.fun < f_best:
                x_best, f_best = np.asarray(loc.x, dtype=float), float(loc.fun)
    finally:
        ev.close()
        if bar is not None:
            bar.close()
    best = ev.cache[tuple(float(v) for v in x_best)]
    settings = {
        "seed": seed,
        "maxiter": maxiter,
        "popsize": popsize,
        "local_maxfev": local_maxfev,
        "workers": workers,
        "tol": tol,
        "global": "scipy.optimize.differential_evolution (latinhypercube, deferred updating, no polish)",
        "local": "scipy.optimize.minimize Nelder-Mead with bounds",
    }
    return TuningResult(
        problem, x_best, f_best, best, ev.history, global_stage, local_stage, settings, time.perf_counter() - t0
    )


def write_outputs(result: TuningResult, out_dir: str | Path) -> dict[str, Path]:
    """Write ``tuned_gains.json`` (scenario fragment) and ``tuning_report.json`` into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"fragment": out / "tuned_gains.json", "report": out / "tuning_report.json"}
    paths["fragment"].write_text(json.dumps(result.fragment(), indent=2) + "\n")
    paths["report"].write_text(json.dumps(result.report(), indent=2, default=float) + "\n")
    return paths


def merge_fragment(scenario: dict[str, Any], fragment: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``scenario`` with the fragment's component parameters merged in."""
    import copy

    out = copy.deepcopy(scenario)
    for name, comp in fragment.get("components", {}).items():
        if name not in out.get("components", {}):
            raise ValueError(f"fragment: component {name!r} is not in the scenario")
        out["components"][name].setdefault("parameters", {}).update(comp.get("parameters", {}))
    return out
