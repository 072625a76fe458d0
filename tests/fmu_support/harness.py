"""Test harness for the subsystem FMUs: build once per process, drive through fmpy's FMI 2.0 API.

``built_fmus(tmp_root)`` builds every available FMU once per Python process (pytest-xdist
workers build their own copy).  :class:`Instance` wraps ``fmpy.fmi2.FMU2Slave`` with variables
by name, a capturing logger (through fmpy's native printf proxy) and the raw FMI status of
``fmi2ExitInitializationMode`` / ``fmi2DoStep`` so tests can assert ``fmi2Error``.
"""

from __future__ import annotations

import ctypes
import json
import math
import tempfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = range(5)

_BUILT: dict[str, Path] = {}
_UNZIPPED: dict[str, tuple[Any, str]] = {}


def built_fmus(build_dir: Path) -> dict[str, Path]:
    """Build (once per process) all available FMUs into ``build_dir``; name -> path."""
    if not _BUILT:
        from mr_cosim.fmus.builder import ensure_built

        _BUILT.update(ensure_built(None, build_dir))
    return dict(_BUILT)


def has_status_shim(path: Path) -> bool:
    """True when the FMU's linux64 binary is the fmi2Error status shim (built with a C compiler)."""
    import zipfile

    with zipfile.ZipFile(path) as z:
        return "binaries/linux64/pythonfmu-export.so" in z.namelist()


def expected_error_status(path: Path) -> int:
    """fmi2Error with the shim; pythonfmu alone can only report fmi2Discard."""
    return FMI_ERROR if has_status_shim(path) else FMI_DISCARD


def damper_data_file(directory: Path) -> Path:
    """A damper table file for every model: the shipped one if present, else a small file
    with the derived NonlinHBV/modNonlinHBV tables and plausible 0 A / 1.1 A rows for the rest."""
    shipped = Path(__file__).resolve().parents[2] / "mr_cosim" / "data" / "damper_rd8041.json"
    if shipped.is_file():
        return shipped
    from mr_cosim.components.damper.defaults import hbv_table

    def two_rows(model: str, at0: Mapping[str, float], at1: Mapping[str, float]) -> dict[str, Any]:
        return {
            "model": model,
            "current_A": [0.0, 1.1],
            "frequency_Hz": 1.0,
            "params": {k: [at0[k], at1[k]] for k in at0},
        }

    nvep0 = {"K_ve": 2.0e4, "C_ve": 1.2e3, "v_y": 0.02, "eps_y": 0.005, "F_c": 80.0, "eps_c": 0.004, "C_vi": 950.0}
    nvep1 = {"K_ve": 9.0e4, "C_ve": 6.0e3, "v_y": 0.02, "eps_y": 0.005, "F_c": 950.0, "eps_c": 0.004, "C_vi": 4000.0}
    bw0 = {
        "c0": 900.0,
        "c1": 2.0e4,
        "k0": 50.0,
        "k1": 500.0,
        "f0": -20.0,
        "alpha": 3.0e4,
        "gamma": 3.0e5,
        "beta": 3.0e5,
        "A": 301.0,
        "n": 2.0,
    }
    bw1 = {**bw0, "c0": 4000.0, "c1": 1.0e5, "alpha": 2.0e5}
    models = {
        "NonlinHBV": hbv_table("NonlinHBV").to_dict(),
        "modNonlinHBV": hbv_table("modNonlinHBV").to_dict(),
        "NVEP": two_rows("NVEP", nvep0, nvep1),
        "modNVEP": two_rows("modNVEP", {**nvep0, "v_i": 0.001, "c_i": -30.0}, {**nvep1, "v_i": 0.001, "c_i": -30.0}),
        "BoucWen": two_rows("BoucWen", bw0, bw1),
    }
    path = directory / "damper_test_tables.json"
    path.write_text(json.dumps({"format": "test", "models": models}))
    return path


def _unzipped(path: Path) -> tuple[Any, str]:
    key = str(path)
    if key not in _UNZIPPED:
        _UNZIPPED[key] = (read_model_description(key), extract(key, unzipdir=tempfile.mkdtemp(prefix="fmu_")))
    return _UNZIPPED[key]


@dataclass
class Instance:
    """One FMU instance driven by name; ``messages`` collects (status, category, text)."""

    path: Path
    name: str = "inst"
    messages: list[tuple[int, str, str]] = field(default_factory=list)

    def __post_init__(self) -> None:
        md, unzipdir = _unzipped(self.path)
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )

        def log(_env: Any, _inst: bytes, status: int, category: bytes, message: bytes) -> None:
            self.messages.append((status, (category or b"").decode(), (message or b"").decode()))

        self._log_cb = fmi2CallbackLoggerTYPE(log)
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._log_cb
        self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self._callbacks.freeMemory = defaultCallbacks.freeMemory
        addLoggerProxy(ctypes.byref(self._callbacks))
        # With the shim, errors reach the logger even with logging off (as FMI 2.0 requires);
        # pythonfmu alone forwards messages only with logging on.
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=not has_status_shim(self.path))
        self.time = 0.0

    # ------------------------------------------------------------- values
    def set(self, **values: Any) -> None:
        for key, value in values.items():
            v = self.vars[key]
            vr = [v.valueReference]
            if v.type == "Real":
                self.slave.setReal(vr, [float(value)])
            elif v.type == "Integer":
                self.slave.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean(vr, [bool(value)])
            else:
                self.slave.setString(vr, [str(value)])

    def get(self, names: Iterable[str]) -> np.ndarray:
        names = list(names)
        return np.array(self.slave.getReal([self.vars[n].valueReference for n in names]))

    def outputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]

    def inputs(self) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == "input" and v.type == "Real"]

    # ------------------------------------------------------------- lifecycle
    def initialise(
        self,
        parameters: Mapping[str, Any] | None = None,
        start_time: float = 0.0,
        inputs: Mapping[str, float] | None = None,
    ) -> int:
        self.slave.setupExperiment(startTime=start_time)
        self.slave.enterInitializationMode()
        self.set(**(parameters or {}))
        self.set(**(inputs or {}))
        self.time = start_time
        return exit_init_status(self)

    def step(self, dt: float) -> int:
        """fmi2DoStep from the current time; returns the FMI status."""
        func = self.slave.dll.fmi2DoStep
        func.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
        status = int(func(self.slave.component, self.time, dt, 1))
        if status == FMI_OK:
            self.time += dt
        return status

    def run(
        self, inputs: Callable[[float], Mapping[str, float]], steps: Iterable[float], record: Iterable[str]
    ) -> np.ndarray:
        """Step with ``inputs(t)`` set before each step; rows of ``record`` after each step."""
        record = list(record)
        rows = []
        for dt in steps:
            self.set(**inputs(self.time))
            status = self.step(dt)
            if status != FMI_OK:
                raise AssertionError(f"doStep returned {status}: {self.messages[-3:]}")
            rows.append(self.get(record))
        return np.array(rows)

    def errors(self) -> list[str]:
        return [m for s, _, m in self.messages if s == FMI_ERROR]

    def free(self) -> None:
        self.slave.freeInstance()


def exit_init_status(inst: Instance) -> int:
    func = inst.slave.dll.fmi2ExitInitializationMode
    func.argtypes = [ctypes.c_void_p]
    return int(func(inst.slave.component))


def finite(values: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(values)))


def close(a: np.ndarray, b: np.ndarray, rel: float = 1e-12) -> bool:
    """|a - b| <= rel * max(1, max|b|) elementwise per column scale."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.maximum(1.0, np.max(np.abs(b), axis=0)) if b.ndim == 2 else max(1.0, float(np.max(np.abs(b))))
    return bool(np.all(np.abs(a - b) <= rel * scale))


__all__ = [
    "FMI_DISCARD",
    "FMI_ERROR",
    "FMI_FATAL",
    "FMI_OK",
    "Instance",
    "built_fmus",
    "close",
    "damper_data_file",
    "exit_init_status",
    "finite",
    "math",
]
