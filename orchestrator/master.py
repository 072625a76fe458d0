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
core (measured: stepping CPU 25 % above wall time for Jacobi on quarter_car_bump).  ``simulate``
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Sequence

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
    return {"iterations_in_init_mode": k1, "change_in_init_mode": c1,
            "iterations_after_exit": k2, "change_after_exit": c2,
            "converged": bool(c1 <= ini.tolerance and c2 <= ini.tolerance)}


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


def simulate(scenario: Scenario, infos: dict[str, FmuInfo], log_file: str | Path | None = None,
             progress: bool = True, blas_threads: int | None = 1, native: bool | None = None,
             time_fmi_calls: bool = False, observers: Sequence[Observer] = (),
             hooks: Sequence[StepHook] = (), signal_inputs: SignalInputs | None = None) -> RunResult:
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
        raise ValueError("the scenario has signal inputs: pass signal_inputs=mr_cosim.orchestrator.signals."
                         "load_signal_inputs(scenario, scenario_file, infos)")
    log: IO[str] | None = open(log_file, "w", encoding="utf-8") if log_file else None
    clock = (ctypes.c_double * 1)(scenario.start_time)  # the macro-step time (the kernel writes it too)

    def sink(instance: str, status: str, category: str, message: str) -> None:
        if log is not None:
            log.write(f"t={clock[0]:.6f} [{instance}] {status} {category}: {message.rstrip()}\n")

    h = scenario.step
    n_main = scenario.n_steps()
    settle = scenario.initialisation.settle
    n_settle = int(round(settle.duration / h)) if settle else 0
    t_init = scenario.start_time - n_settle * h
    signals = recorded_signals(scenario, infos)
    wall0 = time.perf_counter()
    try:
        system = build_system(scenario, infos, log_sink=sink, needed=set(signals),
                              logging_on=scenario.fmu_debug_logging)
    except BaseException as err:
        if log is not None:
            log.close()
        if isinstance(err, SimulationError):  # (LoadError) a shared library or fmi2Instantiate failed
            return _failed_before_start(scenario, err, "load", time.perf_counter() - wall0)
        raise
    try:
        rec = Recorder(system, signals, n_main, scenario.record_every(), scenario.start_time, h)
    except BaseException:
        system.close()
        if log is not None:
            log.close()
        raise
    alg = None
    terminated: dict | None = None
    init_info: dict = {}
    complete, exit_code, error, failure = False, 1, None, None
    n_done = 0
    loop0: float | None = None
    cpu0 = 0.0
    bar = _Progress(n_main + n_settle, progress)
    interrupted = _InterruptFlag()
    blas = threadpool_limits(limits=blas_threads, user_api="blas") if blas_threads else None
    kernel: NativeLoop | None = None
    watchers: list[Observer] = [rec, *observers]
    loop_note = "python"
    n_total = n_settle + n_main
    hooks = list(hooks)
    sig_hook = None
    phase = "setup"
    try:
        if scenario.inputs:  # signal values at the communication points t_init + n h
            sig_hook = SignalHook(signal_inputs.feed(t_init, h), system.y, system.signal_slots)
            hooks.insert(0, sig_hook)
        alg = make_algorithm(system, n_main)
        alg.stats_offset = n_settle
        if native is not False:
            try:
                kernel = NativeLoop.create(system, alg, watchers, t_init, h, n_settle, clock, interrupted.flag,
                                           timing=time_fmi_calls, hooks=list(hooks))
                loop_note = "native"
            except KernelUnavailable as why:
                if native:
                    raise RuntimeError(f"compiled stepping loop unavailable: {why}") from why
                loop_note = f"python ({why})"
        if sig_hook is not None:  # the values initialisation sees
            sig_hook.before_step(0, t_init)
        phase = "initialise"
        init_info = initialise(system, t_init)
        phase = "step"
        _check_finite(system, t_init)
        if n_settle == 0:
            for ob in watchers:
                ob.observe(0, scenario.start_time)
        loop0 = time.perf_counter()
        cpu0 = time.process_time()
        if kernel is not None:
            n = 0
            try:
                while n < n_total:
                    n_next = min(n + CHUNK, n_total)
                    kernel.run(n, n_next)  # checks Ctrl-C (interrupted.flag) after every step
                    n = n_next
                    if interrupted.set:  # (a handler that ran only once the kernel returned:
                        raise KeyboardInterrupt  # FMUs that never run Python code)
                    bar.update(n)
            finally:
                n_done = max(kernel.completed - n_settle, 0)
        else:
            y = system.y
            step = alg.step
            total = np.add.reduce  # = y.sum(), without the method's Python-level dispatch
            before = [hook.before_step for hook in hooks]
            for n in range(n_total):
                t = t_init + n * h
                clock[0] = t
                for hook in before:
                    hook(n, t)
                step(n, t)
                if not math.isfinite(total(y)):
                    _check_finite(system, t + h)
                m = n + 1 - n_settle
                if m >= 0:
                    n_done = m
                    for ob in watchers:
                        if m == 0 or m % ob.every == 0:
                            ob.observe(m, t + h)
                if interrupted.set:
                    raise KeyboardInterrupt
                if n & 255 == 255:
                    bar.update(n + 1)
        complete, exit_code = True, 0
    except FmuTerminated as err:  # the FMU ended the simulation: stop there, as FMPy does
        complete, exit_code = True, 0
        terminated = {"component": err.component, "time_s": err.time_s, "message": err.detail}
        n_done = max(0, min(n_done, int(math.floor((err.time_s - scenario.start_time) / h + 1e-9))))
        _record_final(system, rec, err.time_s)
    except SimulationError as err:
        error = str(err)
        failure = {"component": err.component, "time_s": err.time_s, "variable": err.variable,
                   "message": err.detail, "phase": phase}
        exit_code = err.exit_code
    except KeyboardInterrupt:
        error = f"interrupted (Ctrl-C) at t = {clock[0]:.6g} s"
        failure = {"component": None, "time_s": clock[0], "variable": None, "message": "KeyboardInterrupt",
                   "phase": phase}
        exit_code = 130
    finally:
        loop_end = time.perf_counter()
        cpu_end = time.process_time()
        interrupted.restore()
        if blas is not None:
            blas.restore_original_limits()
        bar.close()
        system.close()
        if log is not None:
            log.close()
    wall = time.perf_counter() - wall0
    frame = rec.frame()
    stats = alg.stats.summary(n_done) if alg else {}
    if loop0 is not None:
        stats["stepping_wall_time_s"] = loop_end - loop0
        stats["stepping_cpu_time_s"] = cpu_end - cpu0
        stats["stepping_real_time_factor"] = (n_done * h / (loop_end - loop0)) if loop_end > loop0 else math.inf
    stats["stepping_loop"] = loop_note
    if kernel is not None and time_fmi_calls:
        stats["native_fmi_wall_time_s"] = kernel.fmi_seconds
        stats["native_fmi_calls"] = kernel.fmi_calls
        stats["native_fmi_wall_time_by_component_s"] = kernel.fmi_seconds_by_component()
    if terminated is not None:
        stats["terminated_by"] = terminated
    warnings: list[str] = []
    if complete and scenario.algorithm.name in ("jacobi", "gauss_seidel"):
        coupled = {c.from_ for c in scenario.connections}
        div = detect_divergence(frame, [s for s in signals if s in coupled] or signals)
        if div is not None:
            stats["divergence"] = div
            warnings.append(f"diverging: {div['message']}")
            exit_code = DIVERGED_EXIT_CODE
    return RunResult(
        frame=frame, complete=complete, exit_code=exit_code, error=error, failure=failure,
        algorithm=alg.describe() if alg else {"name": scenario.algorithm.name},
        statistics=stats,
        initialisation=init_info, wall_time_s=wall, simulated_time_s=n_done * h,
        iterations=alg.stats.iterations[:n_done].copy() if alg else np.zeros(0, dtype=np.int32),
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
        frame=pd.DataFrame({"time": np.zeros(0)}), complete=False, exit_code=err.exit_code, error=str(err),
        failure={"component": err.component, "time_s": err.time_s, "variable": err.variable,
                 "message": err.detail, "phase": phase},
        algorithm={"name": scenario.algorithm.name}, statistics={}, initialisation={},
        wall_time_s=wall, simulated_time_s=0.0)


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
