"""Run a scenario: instantiate, initialise consistently, (settle,) step, record.

Initialisation (avoids libcosim issue #609, where values changed by fmi2ExitInitializationMode
never reached the connected inputs before the first step):

1. setupExperiment, start values, enterInitializationMode;
2. propagate outputs → connected inputs until no connected value changes by more than
   ``initialisation.tolerance`` (or ``max_iterations``);
3. exitInitializationMode, then the same propagation again, so the first doStep sees the
   outputs as they are after initialisation;
4. optional settle phase: the chosen algorithm runs for ``settle.duration`` before start_time
   (not recorded), so the system starts from its static equilibrium.

The master steps in one thread, and in-process (Python) FMUs make many tiny numpy calls: with
OpenBLAS's default thread pool its idle workers spin after such calls and burn CPU on the other
core (docs/design-notes.md).  ``simulate``
therefore limits the BLAS thread pool to ``blas_threads`` (default 1, via threadpoolctl) for the
run and restores it afterwards; results are the same (bit-identical frames on quarter_car_bump).

A failing FMU (discard/error/fatal), a non-finite output or Ctrl-C ends the run early with the
samples recorded so far; :class:`RunResult` says why and where.
"""

from __future__ import annotations

import ctypes
import math
import signal
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from mr_cosim.orchestrator.algorithms import make_algorithm
from mr_cosim.orchestrator.divergence import detect_divergence
from mr_cosim.orchestrator.errors import FmuTerminated, SimulationError
from mr_cosim.orchestrator.model_info import FmuInfo
from mr_cosim.orchestrator.native_loop import CHUNK, KernelUnavailable, NativeLoop
from mr_cosim.orchestrator.observers import Observer, StepHook
from mr_cosim.orchestrator.recorder import Recorder
from mr_cosim.orchestrator.scenario import Scenario
from mr_cosim.orchestrator.signals import SignalHook, SignalInputs
from mr_cosim.orchestrator.system import System, build_system

#: Exit code of a run that completed but whose explicit coupling diverged (see mr_cosim.orchestrator.divergence).
DIVERGED_EXIT_CODE = 3

#: Runs expected to take longer than this [s] of wall time get a progress bar.
PROGRESS_AFTER_S = 1.0


@dataclass
class RunResult:
    frame: pd.DataFrame
    complete: bool
    exit_code: int
    error: str | None
    failure: dict | None
    algorithm: dict
    statistics: dict
    initialisation: dict
    wall_time_s: float
    simulated_time_s: float
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int32))
    warnings: list[str] = field(default_factory=list)
    #: the signal inputs driven from files (mr_cosim.orchestrator.signals.Signal.describe)
    signal_inputs: list[dict] = field(default_factory=list)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second (> 1: faster than real time)."""
        return self.simulated_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


def recorded_signals(scenario: Scenario, infos: dict[str, FmuInfo]) -> list[str]:
    if scenario.recording.signals:
        return list(scenario.recording.signals)
    return [f"{n}.{o.name}" for n, i in infos.items() for o in i.outputs]


def _propagate(system: System, tolerance: float, max_iterations: int) -> tuple[int, float]:
    """Outputs → inputs until the signal vector stops changing; returns (iterations, last change)."""
    y = system.y
    change = math.inf
    k = 0
    for k in range(1, max_iterations + 1):
        before = y.copy()
        for inst in system.instances:
            inst.get_outputs(y)
        for inst in system.instances:
            inst.set_inputs(y)
        diff = np.abs(y - before)
        change = float(diff.max()) if len(y) else 0.0
        if k > 1 and change <= tolerance:
            break
    return k, change


def initialise(system: System, t_start: float) -> dict:
    """Steps 1–3 above; returns iteration counts and residual changes."""
    sc = system.scenario
    ini = sc.initialisation
    for inst in system.instances:
        inst.time = t_start
        inst.call("setupExperiment", startTime=t_start, stopTime=sc.stop_time)
        for pname, value in sc.components[inst.name].parameters.items():
            inst.set_start_value(pname, value)
    for inst in system.instances:
        inst.call("enterInitializationMode")
    k1, c1 = _propagate(system, ini.tolerance, ini.max_iterations)
    for inst in system.instances:
        inst.call("exitInitializationMode")
    k2, c2 = _propagate(system, ini.tolerance, ini.max_iterations)
    return {
        "iterations_in_init_mode": k1,
        "change_in_init_mode": c1,
        "iterations_after_exit": k2,
        "change_after_exit": c2,
        "converged": bool(c1 <= ini.tolerance and c2 <= ini.tolerance),
    }


class _Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled = total, enabled
        self.t_start = time.perf_counter()
        self.bar = None
        self.done = 0

    def update(self, n_done: int) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            if time.perf_counter() - self.t_start < PROGRESS_AFTER_S:
                return
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="step", desc="cosim", leave=False)
        self.bar.update(n_done - self.done)
        self.done = n_done

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def simulate(
    scenario: Scenario,
    infos: dict[str, FmuInfo],
    log_file: str | Path | None = None,
    progress: bool = True,
    blas_threads: int | None = 1,
    native: bool | None = None,
    time_fmi_calls: bool = False,
    observers: Sequence[Observer] = (),
    hooks: Sequence[StepHook] = (),
    signal_inputs: SignalInputs | None = None,
) -> RunResult:
    """Run ``scenario`` with already-loaded model descriptions; never leaves FMUs alive.

    ``blas_threads``: BLAS thread-pool size during the run (None: leave it as it is).
    ``native``: step with the compiled loop (:mod:`mr_cosim.orchestrator.native_loop`; same results):
    None = when available, False = never, True = required (``RuntimeError`` if it cannot run).
    ``time_fmi_calls``: the compiled loop times its FMI calls (statistics ``native_fmi_*``).
    ``observers`` (after the recorder) and ``hooks``: see :mod:`mr_cosim.orchestrator.observers`.
    ``signal_inputs``: the scenario's checked signal inputs (:func:`mr_cosim.orchestrator.signals.load_signal_inputs`;
    required when ``scenario.inputs`` is not empty), written into the signal vector before each macro
    step by a :class:`~mr_cosim.orchestrator.signals.SignalHook` and held over it."""
    if scenario.inputs and (signal_inputs is None or len(signal_inputs) != len(scenario.inputs)):
        raise ValueError(
            "the scenario has signal inputs: pass signal_inputs=mr_cosim.orchestrator.signals."
            "load_signal_inputs(scenario, scenario_file, infos)"
        )
    run = _Run(scenario, infos, log_file)
    try:
        run.load()
    except SimulationError as err:  # (LoadError) a shared library or fmi2Instantiate failed
        return _failed_before_start(scenario, err, "load", time.perf_counter() - run.wall0)
    run.execute(progress, blas_threads, native, time_fmi_calls, [run.rec, *observers], list(hooks), signal_inputs)
    return run.result(time_fmi_calls, signal_inputs)


class _Run:
    """One run of :func:`simulate`, phase by phase: load, choose the stepping loop, initialise,
    step, and the result with its statistics.  The call sequence of a macro step itself is the
    algorithm's (:mod:`mr_cosim.orchestrator.algorithms`), executed by the compiled loop or by
    :meth:`_step_python`."""

    def __init__(self, scenario: Scenario, infos: dict[str, FmuInfo], log_file: str | Path | None) -> None:
        self.scenario, self.infos = scenario, infos
        self.h = scenario.step
        self.n_main = scenario.n_steps()
        settle = scenario.initialisation.settle
        self.n_settle = int(round(settle.duration / self.h)) if settle else 0
        self.n_total = self.n_settle + self.n_main
        self.t_init = scenario.start_time - self.n_settle * self.h
        self.signals = recorded_signals(scenario, infos)
        self.log: IO[str] | None = open(log_file, "w", encoding="utf-8") if log_file else None
        self.clock = (ctypes.c_double * 1)(scenario.start_time)  # the macro-step time (the kernel writes it too)
        self.wall0 = time.perf_counter()
        self.alg = None
        self.kernel: NativeLoop | None = None
        self.loop_note = "python"
        self.phase = "setup"
        self.terminated: dict | None = None
        self.init_info: dict = {}
        self.complete, self.exit_code, self.error, self.failure = False, 1, None, None
        self.n_done = 0
        self.loop0: float | None = None
        self.cpu0 = self.loop_end = self.cpu_end = 0.0

    def _sink(self, instance: str, status: str, category: str, message: str) -> None:
        if self.log is not None:
            self.log.write(f"t={self.clock[0]:.6f} [{instance}] {status} {category}: {message.rstrip()}\n")

    def _close_log(self) -> None:
        if self.log is not None:
            self.log.close()

    def load(self) -> None:
        """Instantiate every FMU and set up the recorder (nothing is left alive on an error)."""
        sc = self.scenario
        try:
            self.system = build_system(
                sc, self.infos, log_sink=self._sink, needed=set(self.signals), logging_on=sc.fmu_debug_logging
            )
        except BaseException:
            self._close_log()
            raise
        try:
            self.rec = Recorder(self.system, self.signals, self.n_main, sc.record_every(), sc.start_time, self.h)
        except BaseException:
            self.system.close()
            self._close_log()
            raise

    def _choose_loop(
        self, native: bool | None, watchers: list[Observer], hooks: list[StepHook], interrupt: Any, timing: bool
    ) -> None:
        """The compiled loop when it can run this system (and ``native`` allows), else Python."""
        if native is False:
            return
        try:
            self.kernel = NativeLoop.create(
                self.system,
                self.alg,
                watchers,
                self.t_init,
                self.h,
                self.n_settle,
                self.clock,
                interrupt,
                timing=timing,
                hooks=list(hooks),
            )
            self.loop_note = "native"
        except KernelUnavailable as why:
            if native:
                raise RuntimeError(f"compiled stepping loop unavailable: {why}") from why
            self.loop_note = f"python ({why})"

    def execute(
        self,
        progress: bool,
        blas_threads: int | None,
        native: bool | None,
        timing: bool,
        watchers: list[Observer],
        hooks: list[StepHook],
        signal_inputs: SignalInputs | None,
    ) -> None:
        """Initialise and step; records how the run ended (complete, failed, terminated, interrupted)."""
        sc, system = self.scenario, self.system
        bar = _Progress(self.n_total, progress)
        interrupted = _InterruptFlag()
        blas = threadpool_limits(limits=blas_threads, user_api="blas") if blas_threads else None
        try:
            sig_hook = None
            if sc.inputs:  # signal values at the communication points t_init + n h
                sig_hook = SignalHook(signal_inputs.feed(self.t_init, self.h), system.y, system.signal_slots)
                hooks.insert(0, sig_hook)
            self.alg = make_algorithm(system, self.n_main)
            self.alg.stats_offset = self.n_settle
            self._choose_loop(native, watchers, hooks, interrupted.flag, timing)
            if sig_hook is not None:  # the values initialisation sees
                sig_hook.before_step(0, self.t_init)
            self.phase = "initialise"
            self.init_info = initialise(system, self.t_init)
            self.phase = "step"
            _check_finite(system, self.t_init)
            if self.n_settle == 0:
                for ob in watchers:
                    ob.observe(0, sc.start_time)
            self.loop0 = time.perf_counter()
            self.cpu0 = time.process_time()
            if self.kernel is not None:
                self._step_compiled(bar, interrupted)
            else:
                self._step_python(bar, interrupted, watchers, hooks)
            self.complete, self.exit_code = True, 0
        except FmuTerminated as err:  # the FMU ended the simulation: stop there, as FMPy does
            self.complete, self.exit_code = True, 0
            self.terminated = {"component": err.component, "time_s": err.time_s, "message": err.detail}
            self.n_done = max(0, min(self.n_done, int(math.floor((err.time_s - sc.start_time) / self.h + 1e-9))))
            _record_final(system, self.rec, err.time_s)
        except SimulationError as err:
            self.error = str(err)
            self.failure = {
                "component": err.component,
                "time_s": err.time_s,
                "variable": err.variable,
                "message": err.detail,
                "phase": self.phase,
            }
            self.exit_code = err.exit_code
        except KeyboardInterrupt:
            self.error = f"interrupted (Ctrl-C) at t = {self.clock[0]:.6g} s"
            self.failure = {
                "component": None,
                "time_s": self.clock[0],
                "variable": None,
                "message": "KeyboardInterrupt",
                "phase": self.phase,
            }
            self.exit_code = 130
        finally:
            self.loop_end = time.perf_counter()
            self.cpu_end = time.process_time()
            interrupted.restore()
            if blas is not None:
                blas.restore_original_limits()
            bar.close()
            system.close()
            self._close_log()

    def _step_compiled(self, bar: _Progress, interrupted: _InterruptFlag) -> None:
        n = 0
        try:
            while n < self.n_total:
                n_next = min(n + CHUNK, self.n_total)
                self.kernel.run(n, n_next)  # checks Ctrl-C (interrupted.flag) after every step
                n = n_next
                if interrupted.set:  # (a handler that ran only once the kernel returned:
                    raise KeyboardInterrupt  # FMUs that never run Python code)
                bar.update(n)
        finally:
            self.n_done = max(self.kernel.completed - self.n_settle, 0)

    def _step_python(
        self, bar: _Progress, interrupted: _InterruptFlag, watchers: list[Observer], hooks: list[StepHook]
    ) -> None:
        """The Python stepping loop: hooks, the algorithm's macro step, finiteness, observers."""
        system, clock, h, t_init, n_settle = self.system, self.clock, self.h, self.t_init, self.n_settle
        y = system.y
        step = self.alg.step
        total = np.add.reduce  # = y.sum(), without the method's Python-level dispatch
        before = [hook.before_step for hook in hooks]
        for n in range(self.n_total):
            t = t_init + n * h
            clock[0] = t
            for hook in before:
                hook(n, t)
            step(n, t)
            if not math.isfinite(total(y)):
                _check_finite(system, t + h)
            m = n + 1 - n_settle
            if m >= 0:
                self.n_done = m
                for ob in watchers:
                    if m == 0 or m % ob.every == 0:
                        ob.observe(m, t + h)
            if interrupted.set:
                raise KeyboardInterrupt
            if n & 255 == 255:
                bar.update(n + 1)

    def _statistics(self, timing: bool) -> dict:
        stats = self.alg.stats.summary(self.n_done) if self.alg else {}
        if self.loop0 is not None:
            span = self.loop_end - self.loop0
            stats["stepping_wall_time_s"] = span
            stats["stepping_cpu_time_s"] = self.cpu_end - self.cpu0
            stats["stepping_real_time_factor"] = (self.n_done * self.h / span) if span > 0 else math.inf
        stats["stepping_loop"] = self.loop_note
        if self.kernel is not None and timing:
            stats["native_fmi_wall_time_s"] = self.kernel.fmi_seconds
            stats["native_fmi_calls"] = self.kernel.fmi_calls
            stats["native_fmi_wall_time_by_component_s"] = self.kernel.fmi_seconds_by_component()
        if self.terminated is not None:
            stats["terminated_by"] = self.terminated
        return stats

    def result(self, timing: bool, signal_inputs: SignalInputs | None) -> RunResult:
        """The run's frame, flags and statistics; a diverging explicit coupling is flagged."""
        sc = self.scenario
        wall = time.perf_counter() - self.wall0
        frame = self.rec.frame()
        stats = self._statistics(timing)
        warnings: list[str] = []
        if self.complete and sc.algorithm.name in ("jacobi", "gauss_seidel"):
            coupled = {c.from_ for c in sc.connections}
            div = detect_divergence(frame, [s for s in self.signals if s in coupled] or self.signals)
            if div is not None:
                stats["divergence"] = div
                warnings.append(f"diverging: {div['message']}")
                self.exit_code = DIVERGED_EXIT_CODE
        alg = self.alg
        return RunResult(
            frame=frame,
            complete=self.complete,
            exit_code=self.exit_code,
            error=self.error,
            failure=self.failure,
            algorithm=alg.describe() if alg else {"name": sc.algorithm.name},
            statistics=stats,
            initialisation=self.init_info,
            wall_time_s=wall,
            simulated_time_s=self.n_done * self.h,
            iterations=alg.stats.iterations[: self.n_done].copy() if alg else np.zeros(0, dtype=np.int32),
            signal_inputs=signal_inputs.describe() if signal_inputs is not None else [],
            warnings=warnings,
        )


def _record_final(system: System, rec: Recorder, t_end: float) -> None:
    """FMPy's forced last sample: the outputs as they are at fmi2LastSuccessfulTime, unless a
    row at that time is already recorded."""
    if rec.rows and abs(rec.time[rec.rows - 1] - t_end) <= 1e-9 * max(1.0, abs(t_end)):
        return
    try:
        for inst in system.instances:
            if inst.worst_status < 3:
                inst.get_outputs(system.y)
    except SimulationError:
        return
    n = (t_end - rec.t0) / rec.h  # the recorder's time axis is t0 + n h
    if rec.rows < len(rec.time):
        rec.record(0)
        rec.time[rec.rows - 1] = rec.t0 + n * rec.h


def _failed_before_start(scenario: Scenario, err: SimulationError, phase: str, wall: float) -> RunResult:
    """The result of a run whose FMUs could not even be loaded/instantiated (nothing stepped)."""
    return RunResult(
        frame=pd.DataFrame({"time": np.zeros(0)}),
        complete=False,
        exit_code=err.exit_code,
        error=str(err),
        failure={
            "component": err.component,
            "time_s": err.time_s,
            "variable": err.variable,
            "message": err.detail,
            "phase": phase,
        },
        algorithm={"name": scenario.algorithm.name},
        statistics={},
        initialisation={},
        wall_time_s=wall,
        simulated_time_s=0.0,
    )


class _InterruptFlag:
    """SIGINT sets a flag that the master loop checks after each macro step.

    A KeyboardInterrupt raised *inside* a Python-based FMU (pythonfmu) would surface as an
    fmi2Fatal from that FMU; deferring it to the master keeps every FMU usable for cleanup.
    """

    def __init__(self) -> None:
        self.set = False
        self.flag = ctypes.c_int32(0)  # the same, for the compiled loop
        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)

    def _handler(self, signum, frame) -> None:  # noqa: ANN001
        if self.set:  # second Ctrl-C: stop immediately
            raise KeyboardInterrupt
        self.set = True
        self.flag.value = 1

    def restore(self) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None


def _check_finite(system: System, t: float) -> None:
    bad = system.nonfinite()
    if bad:
        comp, var = bad[0].split(".", 1)
        others = f" (also {', '.join(bad[1:4])})" if len(bad) > 1 else ""
        raise SimulationError(comp, t, f"output is not finite{others}", var)
