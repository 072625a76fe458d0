"""Base class of every subsystem FMU: a hardened pythonfmu ``Fmi2Slave``.

What it adds on top of pythonfmu 0.7.0 (and why):

* **Declarative interface.**  A subclass lists ``VARIABLES`` (:class:`mr_cosim.fmus.variables.FmuVariable`);
  the values live in ``self.values`` (name -> value) and are registered with explicit
  getters/setters, so structured names such as ``preview[3]`` work.
* **No Python exception ever reaches pythonfmu's C++ layer.**  pythonfmu 0.7.0 turns any
  exception into ``fmi2Fatal`` *and releases the Python instance* (``cleanPyObject``), after
  which ``fmi2Terminate``/``fmi2FreeInstance`` touch freed objects (the
  "free(): corrupted unsorted chunks" crash of pythonfmu issue #228).  Here every callback
  catches, records the message and returns normally; ``do_step`` returns ``False``.
* **fmi2Error instead of fmi2Fatal/fmi2Discard.**  pythonfmu can only return fmi2Discard
  (``do_step`` -> False) or fmi2Fatal (exception).  The FMU binary built by
  :mod:`mr_cosim.fmus.builder` is a small C shim (``fmus/native/fmi2_status_shim.c``) in front of
  pythonfmu's library: after ``fmi2ExitInitializationMode``/``fmi2DoStep`` it reads the
  hidden status value reference :data:`STATUS_VR`, returns ``fmi2Error`` when this object
  recorded an error and calls the master's logger with the message (hidden string
  :data:`MESSAGE_VR`).  Without the shim (e.g. Windows) the same errors surface as
  fmi2Discard from the next ``doStep``.
* **Parameter and input validation**: invalid parameters -> error from
  ``exitInitializationMode`` naming the parameter; NaN/inf inputs -> error from ``doStep``
  naming the input; non-finite outputs -> error naming the output (never NaN silently).
* **Full FMU state**: ``_get_fmu_state`` captures every FMI value *and* the subclass's
  internal state (:meth:`get_internal_state`), communication time and error status; states
  serialise bit-exactly through :mod:`mr_cosim.fmus.state_codec`.
"""

from __future__ import annotations

import math
import os
import uuid
from abc import abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, ScalarVariable, String

from mr_cosim.fmus.state_codec import copy_state, state_from_bytes, state_to_bytes
from mr_cosim.fmus.variables import FmuVariable, Value

#: Hidden Integer value reference the C shim reads after ExitInitializationMode / DoStep:
#: 0 = OK, 3 = error (fmi2Error).  Not listed in modelDescription.xml.
STATUS_VR = 0x7FFFFFF0
#: Hidden Integer value reference the C shim sets to 1 right after instantiation / reset,
#: so the Python side knows the shim reports errors to the master's logger itself.
SHIM_VR = 0x7FFFFFF1
#: Hidden String value reference holding the last error message (read by the C shim).
MESSAGE_VR = 0x7FFFFFF2

_STATUS_OK = 0
_STATUS_ERROR = 3

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_DEFAULT_VALUE: dict[str, Value] = {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}


class ParameterError(ValueError):
    """An FMU parameter has an invalid value; the message names it and what was expected."""

    def __init__(self, name: str, expected: str, got: Any) -> None:
        super().__init__(f"parameter '{name}' = {got!r} is invalid: expected {expected}")
        self.parameter = name


class SubsystemSlave(Fmi2Slave):
    """pythonfmu slave with declarative variables, full state and contained failures."""

    #: The FMU interface (subclasses override).
    VARIABLES: ClassVar[tuple[FmuVariable, ...]] = ()
    #: One-line FMU description for modelDescription.xml.
    DESCRIPTION: ClassVar[str] = ""
    #: Default communication step size [s] written as DefaultExperiment.
    DEFAULT_STEP_S: ClassVar[float] = 1e-3
    #: Default stop time [s] written as DefaultExperiment.
    DEFAULT_STOP_S: ClassVar[float] = 1.0

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        cls = type(self)
        self.description = cls.DESCRIPTION or cls.__doc__.strip().splitlines()[0]
        self.author = "mr-cosim developers"
        self.license = "MIT"
        self.version = "0.1.0"
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=cls.DEFAULT_STOP_S, step_size=cls.DEFAULT_STEP_S
        )
        self.spec: dict[str, FmuVariable] = {}
        self.values: dict[str, Value] = {}
        self._error: str | None = None
        self._shim_present = False
        self._phase = "instantiated"
        self._time = 0.0
        self._start_time = 0.0
        self._built_parameters: dict[str, Value] | None = None
        # (instance token, count of parameter sets): equal in a saved state and at the last build
        # means the saved parameters are the built ones (setFMUstate then skips comparing them)
        self._parameters_version: tuple[str, int] = (uuid.uuid4().hex, 0)
        self._built_version: tuple[str, int] | None = None
        self._outputs_stale = False
        for var in cls.VARIABLES:
            self._declare(var)
        self._real_inputs = [v.name for v in cls.VARIABLES if v.causality == "input" and v.type == "Real"]
        self._real_outputs = [v.name for v in cls.VARIABLES if v.causality == "output" and v.type == "Real"]
        # hot-loop lookups (value reference -> name), built once from the registered variables:
        # every Real; the Real inputs (set without any further check, see set_real); the outputs
        self._real_vr_names: dict[int, str] = {}
        self._real_input_vrs: dict[int, str] = {}
        for vr, sv in self.vars.items():
            var = self.spec.get(sv.name)
            if var is None or var.type != "Real":
                continue
            self._real_vr_names[vr] = var.name
            if var.causality == "input" and var.resolved_variability != "constant":
                self._real_input_vrs[vr] = var.name
        self._output_names = frozenset(v.name for v in cls.VARIABLES if v.causality == "output")
        self._parameter_names = tuple(n for n, v in self.spec.items() if v.causality == "parameter")

    # ------------------------------------------------------------------ declaration
    def _declare(self, var: FmuVariable) -> None:
        if var.name in self.spec:
            raise ValueError(f"{type(self).__name__}: variable {var.name!r} declared twice")
        self.spec[var.name] = var
        self.values[var.name] = var.start if var.start is not None else _DEFAULT_VALUE[var.type]
        initial = var.resolved_initial
        kwargs: dict[str, Any] = dict(
            causality=Fmi2Causality[var.causality],
            variability=Fmi2Variability[var.resolved_variability],
            description=f"{var.description} [{var.unit}]" if var.type == "Real" else var.description,
            getter=(lambda n=var.name: self._get_output(n))
            if var.causality == "output"
            else (lambda n=var.name: self.values[n]),
        )
        if initial is not None and not (var.causality == "input"):
            kwargs["initial"] = Fmi2Initial[initial]
        if var.causality != "output" and var.resolved_variability != "constant":
            kwargs["setter"] = lambda value, n=var.name: self._set_value(n, value)
        self.register_variable(_TYPES[var.type](var.name, **kwargs), nested=False)

    def _set_value(self, name: str, value: Value) -> None:
        var = self.spec[name]
        if (
            var.causality == "parameter"
            and var.resolved_variability == "fixed"
            and self._phase
            in (
                "stepping",
                "terminated",
            )
        ):
            self._fail(f"parameter '{name}' is fixed: set it before exitInitializationMode")
            return
        self.values[name] = value
        if var.causality == "input":
            self._outputs_stale = True
        elif var.causality == "parameter":
            token, count = self._parameters_version
            self._parameters_version = (token, count + 1)

    def _get_output(self, name: str) -> Value:
        if self._outputs_stale and self._phase == "stepping" and self._error is None:
            self._outputs_stale = False
            try:
                names = self._real_inputs
                if self._finite_sum(names) or all(math.isfinite(float(self.values[n])) for n in names):
                    self.refresh_outputs()
            except Exception as exc:  # noqa: BLE001
                self._fail(f"output evaluation failed: {type(exc).__name__}: {exc}")
        return self.values[name]

    # ------------------------------------------------------------------ error handling
    def _fail(self, message: str) -> None:
        """Record an error: the next status query returns fmi2Error with ``message``."""
        full = f"{type(self).__name__} '{self.instance_name}': {message}"
        if self._error is None:
            self._error = full
        if not self._shim_present:
            self.log(full, Fmi2Status.error)

    # ------------------------------------------------------------------ parameter helpers
    def param(self, name: str) -> Any:
        """Current value of a declared variable (raises KeyError for unknown names)."""
        return self.values[name]

    def positive(self, name: str, *, allow_zero: bool = False) -> float:
        """A finite parameter > 0 (or >= 0); :class:`ParameterError` otherwise."""
        value = float(self.values[name])
        ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
        if not ok:
            raise ParameterError(name, "a finite value >= 0" if allow_zero else "a finite value > 0", value)
        return value

    def finite(self, name: str) -> float:
        """A finite parameter; :class:`ParameterError` otherwise."""
        value = float(self.values[name])
        if not math.isfinite(value):
            raise ParameterError(name, "a finite number", value)
        return value

    def in_range(self, name: str, low: float, high: float) -> float:
        """A parameter within [low, high]; :class:`ParameterError` otherwise."""
        value = float(self.values[name])
        if not (math.isfinite(value) and low <= value <= high):
            raise ParameterError(name, f"a value in [{low}, {high}]", value)
        return value

    def current_bounds(self) -> tuple[float, float]:
        """``(I_min, I_max)`` [A] from the parameters of those names, with ``0 <= I_min < I_max``."""
        i_min = self.positive("I_min", allow_zero=True)
        i_max = self.positive("I_max")
        if i_max <= i_min:
            raise ParameterError("I_max", f"a current above I_min = {i_min} A", i_max)
        return i_min, i_max

    def integer(self, name: str, low: int, high: int) -> int:
        """A whole-number parameter within [low, high]; :class:`ParameterError` otherwise."""
        value = self.values[name]
        number = float(value) if not isinstance(value, bool) else math.nan
        if not (math.isfinite(number) and number == int(number) and low <= int(number) <= high):
            raise ParameterError(name, f"an integer in [{low}, {high}]", value)
        return int(number)

    def choice(self, name: str, choices: tuple[str, ...]) -> str:
        """A string parameter out of ``choices``; :class:`ParameterError` otherwise."""
        value = str(self.values[name])
        if value not in choices:
            raise ParameterError(name, f"one of {list(choices)}", value)
        return value

    def data_file(self, name: str) -> str:
        """Resolve a file parameter: absolute path, else ``resources/data/<name>``, else cwd."""
        value = str(self.values[name])
        candidates = [value] if os.path.isabs(value) else []
        if self.resources:
            candidates.append(os.path.join(self.resources, "data", value))
        candidates.append(os.path.abspath(value))
        for path in candidates:
            if os.path.isfile(path):
                return path
        raise ParameterError(
            name, "an existing data file (absolute path or a file shipped in the FMU resources/data folder)", value
        )

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def initialise(self) -> None:
        """Validate parameters (raise :class:`ParameterError`), build the component models,
        and set the initial outputs from the current inputs."""

    @abstractmethod
    def step(self, t: float, dt: float) -> None:
        """Advance the internal states exactly from ``t`` to ``t + dt`` with the inputs held
        constant (zero-order hold), then write the outputs into ``self.values``."""

    def refresh_outputs(self) -> None:
        """Re-evaluate the direct feed-through outputs for new inputs at the present state
        (no time advance).  Called lazily when an output is read after an input was set, so
        ``ModelStructure/Outputs`` dependencies hold; subclasses with feed-through override."""

    @abstractmethod
    def get_internal_state(self) -> Any:
        """Every internal (non-FMI) state variable, as plain data (dicts, floats, arrays)."""

    @abstractmethod
    def set_internal_state(self, state: Any) -> None:
        """Restore what :meth:`get_internal_state` returned."""

    # ------------------------------------------------------------------ FMI callbacks
    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        try:
            if not math.isfinite(start_time):
                self._fail(f"setupExperiment: start time {start_time!r} is not finite")
                return
            self._start_time = float(start_time)
            self._time = float(start_time)
        except Exception as exc:  # noqa: BLE001 - must never reach pythonfmu's C++ layer
            self._fail(f"setupExperiment failed: {type(exc).__name__}: {exc}")

    def enter_initialization_mode(self) -> None:
        self._phase = "initialization"

    def exit_initialization_mode(self) -> None:
        if self._error is not None:
            return
        try:
            for name in self._real_inputs:
                self._check_finite(name, "input", "exitInitializationMode")
            if self._error is None:
                self._initialise_from_parameters()
                self._outputs_stale = False
                self._phase = "stepping"
                self._check_outputs("exitInitializationMode")
        except ParameterError as exc:
            self._fail(f"exitInitializationMode: {exc}")
        except Exception as exc:  # noqa: BLE001
            self._fail(f"exitInitializationMode failed: {type(exc).__name__}: {exc}")

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._error is not None:
            return False
        try:
            if self._phase != "stepping":
                self._fail(f"doStep called in phase '{self._phase}' (call exitInitializationMode first)")
                return False
            if not (math.isfinite(step_size) and step_size > 0.0):
                self._fail(f"doStep: communication step size {step_size!r} must be finite and > 0")
                return False
            if not math.isclose(current_time, self._time, rel_tol=1e-9, abs_tol=1e-12):
                self._fail(
                    f"doStep: currentCommunicationPoint {current_time!r} s does not match the FMU time "
                    f"{self._time!r} s (restore a saved FMU state to step from another time)"
                )
                return False
            if not self._all_finite(self._real_inputs, "input", "doStep"):
                return False
            self.step(float(current_time), float(step_size))
            self._outputs_stale = False
            self._time = float(current_time) + float(step_size)
            return self._check_outputs("doStep")
        except ParameterError as exc:
            self._fail(f"doStep: {exc}")
        except Exception as exc:  # noqa: BLE001
            self._fail(f"doStep failed at t={current_time!r} s: {type(exc).__name__}: {exc}")
        return False

    def _parameter_values(self) -> dict[str, Value]:
        values = self.values
        return {n: values[n] for n in self._parameter_names}

    def _initialise_from_parameters(self) -> None:
        self._built_parameters = None
        self.initialise()
        self._built_parameters = self._parameter_values()
        self._built_version = self._parameters_version

    def terminate(self) -> None:
        self._phase = "terminated"

    def _finite_sum(self, names: list[str]) -> bool:
        """True if the values of ``names`` are all finite numbers (a finite sum implies it: a NaN
        or infinity makes the sum non-finite); False if not, or if the sum overflowed."""
        values = self.values
        try:
            return math.isfinite(sum([values[n] for n in names]))
        except TypeError:
            return False

    def _all_finite(self, names: list[str], kind: str, where: str) -> bool:
        """:meth:`_check_finite` over ``names`` (one fast pass; on doubt a per-name pass whose
        message names the first bad one)."""
        if self._finite_sum(names):
            return True
        return all(self._check_finite(n, kind, where) for n in names)

    def _check_finite(self, name: str, kind: str, where: str) -> bool:
        value = self.values[name]
        if not math.isfinite(float(value)):
            self._fail(f"{where}: {kind} '{name}' = {value!r} is not finite ({self.spec[name].unit} expected)")
            return False
        return True

    def _check_outputs(self, where: str) -> bool:
        return self._all_finite(self._real_outputs, "output", where)

    # ------------------------------------------------------------------ get/set overrides
    def get_integer(self, vrs: list[int]) -> list[int]:
        out = []
        for vr in vrs:
            if vr == STATUS_VR:
                out.append(_STATUS_ERROR if self._error is not None else _STATUS_OK)
            else:
                out.extend(self._safe_get(super().get_integer, vr, 0))
        return out

    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        for vr, value in zip(vrs, values):
            if vr == SHIM_VR:
                self._shim_present = bool(value)
            else:
                self._safe_set(super().set_integer, vr, value)

    def get_string(self, vrs: list[int]) -> list[str]:
        out = []
        for vr in vrs:
            if vr == MESSAGE_VR:
                out.append(self._error or "")
            else:
                out.extend(self._safe_get(super().get_string, vr, ""))
        return out

    def get_real(self, vrs: list[int]) -> list[float]:
        # fast path (same values as pythonfmu's per-variable getters): names by value reference,
        # the lazy feed-through refresh run once if any output is read
        try:
            table = self._real_vr_names
            names = [table[vr] for vr in vrs]
            if self._outputs_stale and not self._output_names.isdisjoint(names):
                self._get_output(names[0])
            values = self.values
            return [float(values[n]) for n in names]
        except Exception:  # noqa: BLE001 - unknown reference or bad value: the checked path below
            pass
        try:
            return super().get_real(vrs)
        except Exception:  # noqa: BLE001 - fall back per reference to name the bad one
            getter = super().get_real
            return [v for vr in vrs for v in self._safe_get(getter, vr, math.nan)]

    def get_boolean(self, vrs: list[int]) -> list[bool]:
        getter = super().get_boolean
        return [v for vr in vrs for v in self._safe_get(getter, vr, False)]

    def set_real(self, vrs: list[int], values: list[float]) -> None:
        table = self._real_input_vrs
        if all(vr in table for vr in vrs):  # inputs only (the hot loop): what _set_value does for them
            store = self.values
            for vr, value in zip(vrs, values):
                store[table[vr]] = value
            if vrs:
                self._outputs_stale = True
            return
        for vr, value in zip(vrs, values):
            self._safe_set(super().set_real, vr, value)

    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        for vr, value in zip(vrs, values):
            self._safe_set(super().set_boolean, vr, value)

    def set_string(self, vrs: list[int], values: list[str]) -> None:
        for vr, value in zip(vrs, values):
            self._safe_set(super().set_string, vr, value)

    def _safe_get(self, getter: Any, vr: int, fallback: Any) -> list[Any]:
        try:
            return getter([vr])
        except Exception as exc:  # noqa: BLE001
            self._fail(f"get of value reference {vr} failed: {type(exc).__name__}: {exc}")
            return [fallback]

    def _safe_set(self, setter: Any, vr: int, value: Any) -> None:
        try:
            setter([vr], [value])
        except Exception as exc:  # noqa: BLE001
            self._fail(f"set of value reference {vr} to {value!r} failed: {type(exc).__name__}: {exc}")

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> dict[str, Any]:
        try:
            internal = self.get_internal_state() if self._phase in ("stepping", "terminated") else None
            return {
                "values": dict(self.values),  # scalars (immutable): a shallow copy is a full copy
                "internal": copy_state(internal),  # may hold arrays: deep copy through the codec
                "time": self._time,
                "start_time": self._start_time,
                "phase": self._phase,
                "error": self._error,
                "parameters_version": self._parameters_version,
            }
        except Exception as exc:  # noqa: BLE001
            self._fail(f"getFMUstate failed: {type(exc).__name__}: {exc}")
            return {"error": self._error}

    def _set_fmu_state(self, state: Mapping[str, Any]) -> None:
        try:
            snapshot = dict(state)
            if "values" not in snapshot:
                self._fail(f"setFMUstate: not a state of this FMU ({snapshot.get('error')})")
                return
            saved = snapshot["values"]
            unknown = () if saved.keys() == self.values.keys() else set(saved) - set(self.values)
            if unknown:
                self._fail(f"setFMUstate: state holds unknown variables {sorted(unknown)}")
                return
            self.values.update(snapshot["values"])
            self._time = float(snapshot["time"])
            self._start_time = float(snapshot["start_time"])
            self._phase = snapshot["phase"]
            self._error = snapshot["error"]
            version = snapshot.get("parameters_version")
            self._parameters_version = tuple(version) if version is not None else (uuid.uuid4().hex, 0)
            if snapshot["internal"] is not None:
                if (
                    self._parameters_version != self._built_version
                    and self._built_parameters != self._parameter_values()
                ):
                    saved_outputs = dict(self.values)
                    self._initialise_from_parameters()  # models for the restored parameters
                    self.values.update(saved_outputs)
                self.set_internal_state(copy_state(snapshot["internal"]))
            self._outputs_stale = False
        except Exception as exc:  # noqa: BLE001
            self._fail(f"setFMUstate failed: {type(exc).__name__}: {exc}")

    @staticmethod
    def _fmu_state_to_bytes(state: Any) -> bytes:
        return state_to_bytes(state)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Any:
        try:
            return state_from_bytes(state)
        except Exception as exc:  # noqa: BLE001 - a corrupt byte string becomes a failing state
            return {"error": f"deserializeFMUstate: corrupt state bytes ({type(exc).__name__}: {exc})"}


def declared_variables(cls: type[SubsystemSlave]) -> tuple[FmuVariable, ...]:
    """The declared interface of an FMU class (used by the builder's XML fix-up)."""
    return tuple(cls.VARIABLES)


__all__ = [
    "MESSAGE_VR",
    "ParameterError",
    "SHIM_VR",
    "STATUS_VR",
    "ScalarVariable",
    "SubsystemSlave",
    "declared_variables",
]
