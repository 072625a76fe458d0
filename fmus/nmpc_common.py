"""What the two NMPC controller FMUs share (thesis Sections 6.6, 7.3): the solver and horizon
parameters, the solver-statistics outputs, the dual-rate solve schedule (Eq. 6.8), the FMU
state, the per-process cache of built controllers and the preview resampling.

A subclass declares its own model parameters and measurement inputs, builds its component NMPC in
``initialise`` (through :func:`built_controller`) and hands it to :meth:`NMPCControllerSlave.start`;
it implements :meth:`~NMPCControllerSlave.solve` (one component ``step`` from the inputs) and
:meth:`~NMPCControllerSlave.command_values` (the current outputs of a solve).
"""

from __future__ import annotations

import copy
import math
import os
import time
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

import numpy as np

from mr_cosim.components.control.nmpc.solver import METHODS
from mr_cosim.components.damper.current_lag import CURRENT_MAX_A, CURRENT_MIN_A, TAU_S
from mr_cosim.components.damper.models import F_MAX_N
from mr_cosim.components.damper.mr_damper import HYSTERETIC_SIGN_MODELS, SMOOTH_MODELS
from mr_cosim.fmus.mr_damper_fmu import DEFAULT_DATA_FILE, DEFAULT_MODEL
from mr_cosim.fmus.slave_base import ParameterError, SubsystemSlave
from mr_cosim.fmus.variables import output, parameter

#: Damper models the prediction can use (BoucWen's implicit states have no casadi form).
NMPC_MODELS = SMOOTH_MODELS + HYSTERETIC_SIGN_MODELS
#: Number of preview inputs (= RoadSource's preview outputs).
N_PREVIEW_MAX = 30
#: ``status`` output codes.
STATUS_CODES = {"optimal": 0.0, "max_iter": 1.0, "failed_hold": 2.0}


def solver_parameters(lag_equations: str) -> tuple[Any, ...]:
    """Bounds, NLP and damper-model parameters every NMPC FMU declares."""
    return (
        parameter("I_min", CURRENT_MIN_A, "A", "lowest current (bound of the moves)"),
        parameter("I_max", CURRENT_MAX_A, "A", "highest current (bound of the moves)"),
        parameter(
            "I_passive", CURRENT_MIN_A, "A", "MRPassive current beyond the control horizon and before the first solve"
        ),
        parameter("max_iter", 35, "1", "NLP iteration cap (thesis: 35 fmincon iterations)", type="Integer"),
        parameter("method", "gauss-newton", "1", f"NLP method, one of {', '.join(METHODS)}", type="String"),
        parameter("tol", 1e-4, "A", "Gauss-Newton stopping tolerance on the current step"),
        parameter("rtol_cost", 1e-4, "1", "Gauss-Newton stop when the relative cost decrease is below this"),
        parameter(
            "jit",
            False,
            "1",
            "JIT-compile the horizon with the system C compiler (seconds per instance, faster solves)",
            type="Boolean",
        ),
        parameter("preview_spacing", 0.01, "s", "time between the preview inputs (RoadSource preview_spacing)"),
        parameter(
            "model",
            DEFAULT_MODEL,
            "1",
            f"damper model of the prediction, one of {', '.join(NMPC_MODELS)}",
            type="String",
        ),
        parameter(
            "data_file",
            DEFAULT_DATA_FILE,
            "1",
            "damper parameter table file (JSON): a name shipped in resources/data or an absolute path",
            type="String",
        ),
        parameter("tau", TAU_S, "s", f"current-lag time constant ({lag_equations})"),
        parameter("f_max", F_MAX_N, "N", "damper force saturation (Section 6.6.1)"),
    )


def solver_outputs(what: str) -> tuple[Any, ...]:
    """The solver-statistics outputs every NMPC FMU has (``what``: the current(s) it holds)."""
    return (
        output(
            "status",
            "1",
            f"solver status of the last solve: 0 optimal, 1 iteration cap, 2 failed (holding the last feasible {what})",
        ),
        output("iterations", "1", "NLP iterations of the last solve"),
        output("solve_time", "s", "wall-clock time of the last solve"),
        output(
            "solve_cpu_time",
            "s",
            "CPU time of the calling thread in the last solve (what the solve cost "
            "without the waits of a loaded machine)",
        ),
        output("compiled", "1", "1 when the solver runs code-generated C (codegen), 0 when it is interpreted"),
        output("cost", "1", "Eq. 6.20 cost of the last solution (0 after a failure)"),
        output("n_solves", "1", "number of controller solves since the start"),
        output("n_failed", "1", f"number of failed solves ({what} held) since the start"),
        output(
            "step_time_total",
            "s",
            "wall-clock time spent in this FMU's doStep since the start (solves and their data handling)",
        ),
    )


#: Built controllers per process, keyed by the FMU class, its parameter values and the data files
#: they read (:func:`built_controller`).  Small: a process rarely holds more than a few configurations.
_BUILT: OrderedDict[tuple, Any] = OrderedDict()
_BUILT_MAX = 8


def built_controller(slave: SubsystemSlave, files: tuple[str, ...], build: Callable[[], Any]) -> Any:
    """A component NMPC for ``slave``'s present parameters: built by ``build()`` once per process and
    configuration, then handed out as a shallow copy with its own (reset) warm start and last
    current.  The copies share only the casadi solver, whose calls hold no state; re-initialising
    (fmi2Reset, a second instance, setFMUstate with other parameters) then costs no rebuild.
    ``files``: data files read by ``build`` (their size and mtime are part of the key)."""
    stamps = tuple((f, os.stat(f).st_size, os.stat(f).st_mtime_ns) for f in files)
    key = (
        type(slave).__name__,
        tuple(sorted((k, repr(v)) for k, v in slave._parameter_values().items())),
        slave.resources,
        stamps,
    )
    if key not in _BUILT:
        _BUILT[key] = build()
        while len(_BUILT) > _BUILT_MAX:
            _BUILT.popitem(last=False)
    _BUILT.move_to_end(key)
    nmpc = copy.copy(_BUILT[key])
    nmpc.reset()
    return nmpc


def preview_sample_times(n_samples: int, dt_s: float, off_road: bool) -> np.ndarray:
    """Times [s] after the sampling instant of the prediction's road inputs (module docstring)."""
    return dt_s * (np.arange(n_samples) + (1 if off_road else 0))


def road_samples(z_r_m: float, preview_m: np.ndarray, spacing_s: float, times_s: np.ndarray) -> np.ndarray:
    """Preview knots ``[Z_r, preview[1], ...]`` at ``k * spacing_s`` interpolated to ``times_s``."""
    knots = np.concatenate([[z_r_m], np.asarray(preview_m, dtype=float)])
    return np.interp(times_s, spacing_s * np.arange(knots.size), knots)


def knots_needed(n_samples: int, dt_s: float, spacing_s: float, off_road: bool) -> int:
    """Number of preview inputs the prediction horizon reaches into."""
    last = float(preview_sample_times(n_samples, dt_s, off_road)[-1])
    return max(1, int(math.ceil(last / spacing_s - 1e-9)))


class NMPCControllerSlave(SubsystemSlave):
    """The dual-rate solve schedule (Eq. 6.8), solver statistics and FMU state of an NMPC FMU."""

    DEFAULT_STEP_S = 0.01
    DEFAULT_STOP_S = 3.0

    def horizon_settings(self) -> dict[str, Any]:
        """Keyword arguments every NMPC settings record takes, from the common parameters."""
        i_min, i_max = self.current_bounds()
        return dict(
            n_p=self.integer("N_p", 1, 3000),
            hold_samples=self.integer("hold_samples", 1, 1000),
            dt_s=self.positive("dt"),
            n_moves_max=self.integer("n_moves_max", 1, 10),
            i_min_A=i_min,
            i_max_A=i_max,
            i_passive_A=self.in_range("I_passive", i_min, i_max),
            max_iter=self.integer("max_iter", 1, 10_000),
            method=self.choice("method", METHODS),
            tol=self.positive("tol"),
            rtol_cost=self.positive("rtol_cost", allow_zero=True),
            jit=bool(self.values["jit"]),
        )

    def preview_knots(self, n_samples: int, dt_s: float, off_road: bool) -> int:
        """Preview inputs the horizon reaches into (``ParameterError`` beyond the 30 inputs)."""
        self.spacing_s = self.positive("preview_spacing")
        need = knots_needed(n_samples, dt_s, self.spacing_s, off_road)
        if need > N_PREVIEW_MAX:
            raise ParameterError(
                "N_p",
                f"a horizon N_p * hold_samples * dt = {n_samples * dt_s:g} s within "
                f"{N_PREVIEW_MAX} preview inputs of preview_spacing = {self.spacing_s:g} s",
                self.values["N_p"],
            )
        self._sample_times = preview_sample_times(n_samples, dt_s, off_road)
        return need

    def start(self, nmpc: Any, settings: Any, passive: dict[str, float]) -> None:
        """Hand over the built controller; outputs at their passive values before the first solve."""
        self.nmpc, self.settings = nmpc, settings
        self.period_s = settings.hold_samples * settings.dt_s
        self.next_solve_s = self._time
        self.n_solves = self.n_failed = 0
        self.step_time_total_s = 0.0
        self.values.update(passive)
        self.values.update(
            {
                "status": 0.0,
                "iterations": 0.0,
                "solve_time": 0.0,
                "solve_cpu_time": 0.0,
                "compiled": float(bool(getattr(nmpc.solver, "compiled", False))),
                "cost": 0.0,
                "n_solves": 0.0,
                "n_failed": 0.0,
                "step_time_total": 0.0,
            }
        )

    def solve(self) -> Any:  # pragma: no cover - every NMPC FMU defines it
        """One component NMPC step from the present inputs."""
        raise NotImplementedError

    def command_values(self, result: Any) -> dict[str, float]:  # pragma: no cover
        """The current output(s) of a solve, clipped to the bounds."""
        raise NotImplementedError

    def step(self, t: float, dt: float) -> None:
        t_in = time.perf_counter()
        try:
            self._solve_if_due(t)
        finally:
            self.step_time_total_s += time.perf_counter() - t_in
            self.values["step_time_total"] = self.step_time_total_s

    def _solve_if_due(self, t: float) -> None:
        """Solve at or past the next point of the controller grid ``t_start + m * period``."""
        if t < self.next_solve_s - 1e-9 * self.period_s:
            return
        while self.next_solve_s <= t + 1e-9 * self.period_s:
            self.next_solve_s += self.period_s
        t0, c0 = time.perf_counter(), time.thread_time()
        res = self.solve()
        elapsed, cpu = time.perf_counter() - t0, time.thread_time() - c0
        self.n_solves += 1
        self.n_failed += int(not res.success)
        self.values.update(self.command_values(res))
        self.values.update(
            {
                "status": STATUS_CODES[res.status],
                "iterations": float(res.iterations),
                "solve_time": float(elapsed),
                "solve_cpu_time": float(cpu),
                "cost": float(res.cost) if res.success else 0.0,
                "n_solves": float(self.n_solves),
                "n_failed": float(self.n_failed),
            }
        )

    def get_internal_state(self) -> Any:
        return {
            "memory": self.nmpc.memory.get_state(),
            "next_solve_s": self.next_solve_s,
            "n_solves": self.n_solves,
            "n_failed": self.n_failed,
            "step_time_total": self.step_time_total_s,
        }

    def set_internal_state(self, state: Any) -> None:
        self.nmpc.memory.set_state(state["memory"])
        self.next_solve_s = float(state["next_solve_s"])
        self.n_solves, self.n_failed = int(state["n_solves"]), int(state["n_failed"])
        self.step_time_total_s = float(state.get("step_time_total", 0.0))


__all__ = [
    "N_PREVIEW_MAX",
    "NMPC_MODELS",
    "NMPCControllerSlave",
    "STATUS_CODES",
    "built_controller",
    "knots_needed",
    "preview_sample_times",
    "road_samples",
    "solver_outputs",
    "solver_parameters",
]
