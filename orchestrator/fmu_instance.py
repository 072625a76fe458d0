"""One FMI 2.0 Co-Simulation instance with batched, preallocated get/set (fmpy + raw ctypes).

The hot-loop methods (:meth:`FmuInstance.set_inputs`, :meth:`do_step`, :meth:`get_outputs`)
call the FMU's C functions directly with value-reference arrays and numpy buffers built once,
so a macro step costs one fmi2Set*/fmi2DoStep/fmi2Get* call per FMU and type — no per-signal
Python objects.  A Real output port whose slots in the signal vector are contiguous (the usual
case, see :func:`mr_cosim.orchestrator.system.build_system`) is read by fmi2GetReal straight into the
signal vector (:meth:`FmuInstance.bind_signal_vector`).  Status codes above fmi2Warning raise
:class:`SimulationError`.
"""

from __future__ import annotations

import ctypes
import itertools
import os
import weakref
from collections.abc import Callable

import numpy as np
from fmpy import fmi2
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from mr_cosim.orchestrator.errors import FmuTerminated, LoadError, SimulationError
from mr_cosim.orchestrator.model_info import FmuInfo

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_INT_P = ctypes.POINTER(ctypes.c_int)

#: log sink: (instance name, status name, category, message)
LogSink = Callable[[str, str, str, str], None]


def _reason(err: BaseException) -> str:
    text = str(err).strip() or type(err).__name__
    return text.splitlines()[0]


def double_view(array: np.ndarray) -> ctypes.Array:
    """A ctypes double array sharing the memory of the float64 C-contiguous ``array`` (indexing it
    gives Python floats, much cheaper than numpy scalars for a few values)."""
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        raise ValueError("double_view needs a C-contiguous float64 array")
    return (ctypes.c_double * max(len(array), 1)).from_address(array.ctypes.data)


def _vr_array(vrs: list[int]) -> ctypes.Array:
    return (ctypes.c_uint * max(len(vrs), 1))(*vrs)


#: Prototype without argument conversion: the hot-loop calls pass ctypes objects of the exact
#: FMI 2.0 types (fmi2Component = c_void_p, value-reference array, size_t count, value pointer),
#: which saves fmpy's per-argument ``argtypes`` conversion (about 0.5 us per call here).
_RAW = ctypes.CFUNCTYPE(ctypes.c_int)


#: fmi2DoStep(fmi2Component, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)
_DO_STEP = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int)


def _raw(address: int | None) -> object | None:
    """The C function at ``address``, untyped (None stays None)."""
    if not address:
        return None
    return _RAW(address)


class _Port:
    """Value references of one FMI type and where their values live in the signal vector."""

    def __init__(self, vrs: list[int], index: np.ndarray, is_real: bool, names: list[str] = ()):
        self.n = len(vrs)
        self.cn = ctypes.c_size_t(self.n)  # the count as passed to the untyped C functions
        self.names = list(names)
        self.vr = _vr_array(vrs)
        self.index = np.asarray(index, dtype=np.intp)
        self.buf = np.zeros(max(self.n, 1), dtype=np.float64 if is_real else np.int32)
        self.ptr = self.buf.ctypes.data_as(_DOUBLE_P if is_real else _INT_P)
        self.view = self.buf[: self.n]  # exact-size view, made once
        self.is_real = is_real
        #: pointer into the signal vector at this port's first slot when the slots are contiguous
        #: (fmi2GetReal then writes the values in place), else None (copy through ``buf``)
        self.direct: object | None = None


#: componentEnvironment value -> the instance it was given to.  fmpy's C logger proxy (which
#: formats printf-style messages) keeps ONE Python callback for the whole process, the last one
#: registered; so every instance registers the same dispatcher and passes its own id as
#: componentEnvironment, which the FMU hands back with every message (FMI 2.0 §2.1.5).
_ROUTES: weakref.WeakValueDictionary[int, FmuInstance] = weakref.WeakValueDictionary()
_NEXT_ENV = itertools.count(1)


def _dispatch(env, instance, status, category, message) -> None:  # noqa: ANN001 - ctypes callback
    inst = _ROUTES.get(env or 0)
    if inst is None:  # an FMU that does not pass componentEnvironment back: match the name
        name = (instance or b"").decode("utf-8", "replace")
        inst = next((i for i in list(_ROUTES.values()) if i.name == name), None)
    if inst is not None:
        inst._log(env, instance, status, category, message)


_DISPATCH = fmi2.fmi2CallbackLoggerTYPE(_dispatch)  # one C callback, alive for the process


class FmuInstance:
    """A live FMU instance (``name`` is the scenario's component name)."""

    def __init__(
        self,
        name: str,
        info: FmuInfo,
        unzip_dir: str,
        ratio: int,
        base_step: float,
        log_sink: LogSink | None = None,
        logging_on: bool = True,
    ):
        self.name = name
        self.info = info
        self.ratio = ratio
        self.step_size = ratio * base_step
        self.last_message = ""
        self.last_problem = ""
        self._sink = log_sink
        cwd = os.getcwd()
        try:
            self.slave = FMU2Slave(
                guid=info.guid, unzipDirectory=unzip_dir, modelIdentifier=info.model_identifier, instanceName=name
            )
        except Exception as err:  # noqa: BLE001 - a missing/unloadable shared library, a missing symbol
            os.chdir(cwd)  # (fmpy changes into the binaries folder to load and stays there on failure)
            raise LoadError(name, 0.0, f"cannot load the FMU's shared library: {_reason(err)}") from None
        self._env = next(_NEXT_ENV)
        _ROUTES[self._env] = self
        cb = fmi2.fmi2CallbackFunctions()
        cb.logger = _DISPATCH
        cb.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        cb.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        cb.stepFinished = fmi2.fmi2StepFinishedTYPE()
        cb.componentEnvironment = self._env
        try:  # fmpy's C proxy formats printf-style messages ("%s", args) before calling _dispatch
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))
        except Exception:  # noqa: BLE001 - without it, messages arrive unformatted
            pass
        self._callbacks = cb
        try:
            self.slave.instantiate(callbacks=cb, loggingOn=logging_on)
        except Exception as err:  # noqa: BLE001 - fmpy raises a plain Exception when it returns NULL
            why = (self.last_problem or self.last_message).strip()
            last = f": {why}" if why else f" ({_reason(err)})"
            self._terminated = True
            raise LoadError(name, 0.0, f"fmi2Instantiate failed{last}") from None
        self.c = ctypes.c_void_p(self.slave.component)  # fmi2Component, as the raw calls need it
        if not logging_on:
            # keep warnings and errors (cheap: no debug traffic), per the FMU's log categories
            wanted = [
                c.name
                for c in info.md.logCategories
                if c.name in ("logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal")
            ]
            if wanted and str(info.md.generationTool or "").lower().startswith("pythonfmu"):
                wanted.append("")  # pythonfmu reports a Python exception with an empty category
            if wanted:
                try:
                    self.slave.setDebugLogging(True, wanted)
                except Exception:  # noqa: BLE001 - optional for the FMU
                    pass
        # our own bindings of the FMU's C functions (status is checked here, not by fmpy)
        do_step = self.c_function("fmi2DoStep")
        self._do_step = _DO_STEP(do_step) if do_step else None  # typed: the doubles convert fastest
        self._get = {k: _raw(self.c_function(f"fmi2Get{k}")) for k in ("Real", "Integer", "Boolean")}
        self._set = {k: _raw(self.c_function(f"fmi2Set{k}")) for k in ("Real", "Integer", "Boolean")}
        # state functions, raw (called per macro step by the iterative scheme); optional in FMI 2.0
        self._get_state = _raw(self.c_function("fmi2GetFMUstate"))
        self._set_state = _raw(self.c_function("fmi2SetFMUstate"))
        self._free_state = _raw(self.c_function("fmi2FreeFMUstate"))
        # the one checkpoint of save_checkpoint / restore_checkpoint / discard_checkpoint
        self._checkpoint = ctypes.c_void_p()
        self._checkpoint_ref = ctypes.byref(self._checkpoint)
        self.inputs: list[tuple[str, _Port]] = []
        self.outputs: list[tuple[str, _Port]] = []
        # hot-loop views: (raw C setter/getter, port)
        self._in_fast: list[tuple[object, _Port]] = []
        self._out_fast: list[tuple[object, _Port]] = []
        self._plans: dict[int, tuple[list, list]] = {}  # blend plans prepared by set_inputs_blended
        self._all_real_inputs = True
        self._all_small_inputs = True
        self._yc: ctypes.Array | None = None  # ctypes view of the bound signal vector
        self.time = 0.0
        self._terminated = False
        #: worst status returned so far (FMI 2.0: after Error only fmi2FreeInstance is allowed,
        #: after Fatal no function at all)
        self.worst_status = 0

    # -- the FMU's C API ------------------------------------------------------------------
    def c_function(self, name: str) -> int | None:
        """Address of the FMU's exported C function ``name`` (e.g. ``"fmi2DoStep"``) in its
        loaded shared library, or None if it does not export it (optional FMI 2.0 functions)."""
        try:
            return ctypes.cast(getattr(self.slave.dll, name), ctypes.c_void_p).value
        except AttributeError:
            return None

    @property
    def checkpoint_handle(self) -> ctypes.c_void_p:
        """The fmi2FMUstate handle of :meth:`save_checkpoint` (NULL when none is saved)."""
        return self._checkpoint

    @property
    def can_checkpoint(self) -> bool:
        """The FMU exports fmi2GetFMUstate, fmi2SetFMUstate and fmi2FreeFMUstate."""
        return None not in (self._get_state, self._set_state, self._free_state)

    def fail(self, function: str, status: int, time_s: float, variable: str | None = None) -> None:
        """Raise the :class:`SimulationError` of ``function`` returning ``status`` at ``time_s``."""
        self._fail(function, status, time_s, variable)

    # -- logging ------------------------------------------------------------------------
    def _log(self, env, instance, status, category, message) -> None:  # noqa: ANN001 - ctypes callback
        text = (message or b"").decode("utf-8", "replace")
        self.last_message = text
        if status >= 1:  # the FMU's reason for a warning/discard/error, kept for the failure message
            self.last_problem = text
        if self._sink is not None:
            name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else str(status)
            self._sink(self.name, name, (category or b"").decode("utf-8", "replace"), text)

    def _fail(self, function: str, status: int, time_s: float, variable: str | None = None) -> None:
        self.worst_status = max(self.worst_status, status if 0 <= status <= 4 else 4)
        name = STATUS_NAMES[status] if 0 <= status < len(STATUS_NAMES) else f"illegal status {status}"
        reason = (self.last_problem or self.last_message).strip()
        last = f" (FMU log: {reason})" if reason else ""
        if function == "fmi2DoStep" and status == 2:
            t_end = self.terminated_at()
            if t_end is not None:
                raise FmuTerminated(self.name, t_end, f"the FMU ended the simulation (fmi2Terminated){last}")
        raise SimulationError(self.name, time_s, f"{function} returned {name}{last}", variable)

    def terminated_at(self) -> float | None:
        """After a discarded step: fmi2LastSuccessfulTime if the FMU reports fmi2Terminated, else None
        (also when the FMU does not implement the status inquiries)."""
        try:
            if not self.slave.getBooleanStatus(fmi2.fmi2Terminated):
                return None
        except Exception:  # noqa: BLE001 - optional in practice (pythonfmu 0.7 refuses the inquiry)
            return None
        try:
            t_last = float(self.slave.getRealStatus(fmi2.fmi2LastSuccessfulTime))
        except Exception:  # noqa: BLE001
            t_last = self.time
        self.time = t_last
        return t_last

    # -- ports (set up once) --------------------------------------------------------------
    def add_port(self, direction: str, fmi_type: str, vrs: list[int], index: np.ndarray, names: list[str] = ()) -> None:
        if not vrs:
            return
        kind = "Integer" if fmi_type == "Enumeration" else fmi_type
        port = _Port(vrs, index, kind == "Real", names)
        port.kind = kind
        if direction == "in":
            self.inputs.append((kind, port))
            self._in_fast.append((self._set[kind], port))
            port.scratch = np.zeros(port.n)  # comparison buffer of set_inputs_if_changed
            self._all_real_inputs = all(p.is_real for _s, p in self._in_fast)
            self._all_small_inputs = all(p.n <= self.SMALL_PORT for _s, p in self._in_fast)
        else:
            self.outputs.append((kind, port))
            self._out_fast.append((self._get[kind], port))

    def bind_signal_vector(self, y: np.ndarray) -> None:
        """Let fmi2GetReal write each Real output port with contiguous slots straight into ``y``
        (which must stay the same array for the instance's life: the algorithms update it in place),
        and let :meth:`set_inputs_if_changed` read ``y`` through a ctypes view (Python floats)."""
        if y.dtype == np.float64 and y.flags.c_contiguous:
            self._yc = double_view(y)
            for _setter, port in self._in_fast:
                if port.is_real:
                    port.cbuf = double_view(port.buf)
                    port.slots = port.index.tolist()
        base = y.ctypes.data
        for _getter, port in self._out_fast:
            idx = port.index
            if (
                port.is_real
                and y.dtype == np.float64
                and y.flags.c_contiguous
                and port.n
                and int(idx[-1]) - int(idx[0]) == port.n - 1
                and np.all(np.diff(idx) == 1)
            ):
                port.direct = ctypes.cast(base + 8 * int(idx[0]), _DOUBLE_P)
                port.view = y[int(idx[0]) : int(idx[0]) + port.n]  # what read-back sees

    # -- hot loop -----------------------------------------------------------------------
    def set_inputs(self, y: np.ndarray) -> None:
        """Gather this instance's connected inputs from the signal vector ``y`` and set them."""
        c = self.c
        for setter, port in self._in_fast:
            if port.is_real:
                y.take(port.index, out=port.view)
            else:
                port.view[:] = y[port.index]
            status = setter(c, port.vr, port.cn, port.ptr)
            if status > 1:
                self._fail(f"fmi2Set{port.kind}", status, self.time)

    def set_inputs_if_changed(self, y: np.ndarray) -> bool:
        """:meth:`set_inputs` unless every (Real) input already holds its value in ``y`` (the
        buffers keep the values set last), so the FMU is not marked stale for nothing (pythonfmu
        FMUs re-evaluate feed-through outputs after any set).  Returns whether it set them."""
        yc = self._yc
        if yc is not None and self._in_fast and self._all_real_inputs and self._all_small_inputs:
            # a few values per port: Python floats through the ctypes views (same comparison:
            # a NaN never equals itself, so it counts as changed)
            for _setter, port in self._in_fast:
                if [yc[s] for s in port.slots] != port.cbuf[: port.n]:
                    break
            else:
                return False
            c = self.c
            for setter, port in self._in_fast:
                cbuf = port.cbuf
                for j, s in enumerate(port.slots):
                    cbuf[j] = yc[s]
                status = setter(c, port.vr, port.cn, port.ptr)
                if status > 1:
                    self._fail(f"fmi2Set{port.kind}", status, self.time)
            return True
        if self._in_fast and self._all_real_inputs:
            changed = False
            for _setter, port in self._in_fast:
                y.take(port.index, out=port.scratch)
                if not changed:  # (a NaN never equals itself: it counts as changed)
                    if port.n <= self.SMALL_PORT:  # a few values: Python lists compare faster
                        changed = port.scratch.tolist() != port.view.tolist()
                    else:
                        changed = not (port.scratch == port.view).all()
            if not changed:
                return False
            c = self.c
            for setter, port in self._in_fast:  # the values gathered above
                port.view[:] = port.scratch
                status = setter(c, port.vr, port.cn, port.ptr)
                if status > 1:
                    self._fail(f"fmi2Set{port.kind}", status, self.time)
            return True
        self.set_inputs(y)
        return True

    def set_inputs_blended(
        self, y: np.ndarray, y_start: np.ndarray, blend: float, plan: list[tuple[np.ndarray | None, np.ndarray | None]]
    ) -> None:
        """Like :meth:`set_inputs`, but the inputs at positions ``plan[k][0]`` of Real port ``k``
        get ``blend * y[src] + (1 - blend) * y_start[src]`` (``src = plan[k][1]``)."""
        c = self.c
        prepared = self._plans.get(id(plan))
        if prepared is None or prepared[0] is not plan:
            prepared = self._plans[id(plan)] = (plan, self._prepare_plan(plan))
        w0 = 1.0 - blend
        for (setter, port), (pos, src), small in zip(self._in_fast, plan, prepared[1]):
            if port.is_real:
                if small is not None:  # a few values: scalar Python indexing beats numpy fancy indexing
                    buf = port.buf
                    for j, s_ in small:
                        buf[j] = blend * y[s_] + w0 * y_start[s_]
                else:
                    y.take(port.index, out=port.view)
                    if pos is not None:
                        port.view[pos] = blend * port.view[pos] + w0 * y_start.take(src)
            else:
                port.view[:] = y[port.index]
            status = setter(c, port.vr, port.cn, port.ptr)
            if status > 1:
                self._fail(f"fmi2Set{port.kind}", status, self.time)

    #: ports with at most this many values set their blended inputs element by element
    SMALL_PORT = 8

    def _prepare_plan(self, plan: list) -> list:
        """Per input port: None (vectorised path) or [(position, source slot)] for a small Real port
        whose every value is blended (the common case of a coupled group's interface)."""
        out = []
        for (_setter, port), (pos, src) in zip(self._in_fast, plan):
            if port.is_real and pos is not None and port.n <= self.SMALL_PORT and len(pos) == port.n:
                out.append(list(zip(pos.tolist(), src.tolist())))
            else:
                out.append(None)
        return out

    def get_outputs(self, y: np.ndarray) -> None:
        """Read this instance's outputs into their slots of ``y``."""
        c = self.c
        for getter, port in self._out_fast:
            direct = port.direct
            if direct is not None:
                status = getter(c, port.vr, port.cn, direct)
            else:
                status = getter(c, port.vr, port.cn, port.ptr)
                y[port.index] = port.view
            if status > 1:
                self._fail(f"fmi2Get{port.kind}", status, self.time)

    def do_step(self, t: float, no_set_prior: bool = True) -> None:
        self.time = t
        status = self._do_step(self.c, t, self.step_size, no_set_prior)
        if status > 1:
            self._fail("fmi2DoStep", status, t)
        self.time = t + self.step_size

    def make_port(self, fmi_type: str, vrs: list[int]) -> tuple[str, _Port]:
        kind = "Integer" if fmi_type == "Enumeration" else fmi_type
        return kind, _Port(vrs, np.zeros(len(vrs)), kind == "Real")

    def read_port(self, kind: str, port: _Port) -> np.ndarray:
        """Batched fmi2Get of a port made by :meth:`make_port` (values as float64)."""
        status = self._get[kind](self.c, port.vr, port.cn, port.ptr)
        if status > 1:
            self._fail(f"fmi2Get{kind}", status, self.time)
        return port.view

    def get_strings(self, vrs: list[int]) -> list[str]:
        """fmi2GetString of ``vrs`` (recording String outputs; not in the hot loop)."""
        try:
            return [v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v) for v in self.slave.getString(vrs)]
        except FMICallException as err:
            self._fail(err.function, err.status, self.time)

    # -- setup / state ------------------------------------------------------------------
    def set_start_value(self, variable: str, value: object) -> None:
        v = self.info.variables[variable]
        vr = [v.valueReference]
        try:
            if v.type == "Real":
                self.slave.setReal(vr, [float(value)])
            elif v.type in ("Integer", "Enumeration"):
                self.slave.setInteger(vr, [int(value)])
            elif v.type == "Boolean":
                self.slave.setBoolean(vr, [bool(value)])
            else:
                self.slave.setString(vr, [str(value)])
        except FMICallException as err:
            self._fail(err.function, err.status, self.time, variable)

    def call(self, method: str, *args, **kwargs):  # noqa: ANN002, ANN003 - thin wrapper
        """Call an fmpy convenience method (setup phase), turning failures into SimulationError."""
        try:
            return getattr(self.slave, method)(*args, **kwargs)
        except FMICallException as err:
            self._fail(err.function, err.status, self.time)

    def get_state(self) -> ctypes.c_void_p:
        """fmi2GetFMUstate (a new state; free it with :meth:`free_state`)."""
        if self._get_state is None:
            return self.call("getFMUstate")
        state = ctypes.c_void_p()
        status = self._get_state(self.c, ctypes.byref(state))
        if status > 1:
            self._fail("fmi2GetFMUstate", status, self.time)
        return state

    def set_state(self, state: ctypes.c_void_p) -> None:
        """fmi2SetFMUstate."""
        if self._set_state is None:
            self.call("setFMUstate", state)
            return
        status = self._set_state(self.c, state)
        if status > 1:
            self._fail("fmi2SetFMUstate", status, self.time)

    def free_state(self, state: ctypes.c_void_p) -> None:
        """fmi2FreeFMUstate (the handle is cleared)."""
        if self._free_state is None:
            self.call("freeFMUstate", state)
            return
        status = self._free_state(self.c, ctypes.byref(state))
        state.value = None  # (pythonfmu leaves the freed handle in place)
        if status > 1:
            self._fail("fmi2FreeFMUstate", status, self.time)

    def save_checkpoint(self) -> None:
        """fmi2GetFMUstate into this instance's one checkpoint (discard the previous one first)."""
        if self._get_state is None:
            self._checkpoint = self.call("getFMUstate")
            return
        status = self._get_state(self.c, self._checkpoint_ref)
        if status > 1:
            self._fail("fmi2GetFMUstate", status, self.time)

    def restore_checkpoint(self) -> None:
        """fmi2SetFMUstate from the checkpoint (it stays saved)."""
        self.set_state(self._checkpoint)

    def discard_checkpoint(self) -> None:
        """fmi2FreeFMUstate of the checkpoint, if one is saved."""
        if not self._checkpoint:
            return
        if self._free_state is None:
            self.call("freeFMUstate", self._checkpoint)
            self._checkpoint = ctypes.c_void_p()
            return
        status = self._free_state(self.c, self._checkpoint_ref)
        self._checkpoint.value = None  # (pythonfmu leaves the freed handle in place)
        if status > 1:
            self._fail("fmi2FreeFMUstate", status, self.time)

    def close(self, fatal: bool = False) -> None:
        """Terminate and free the instance as far as FMI 2.0 allows; never raises.

        ``fatal``: an instance of the same FMU returned fmi2Fatal, so no call is made at all.
        """
        if self._terminated:
            return
        self._terminated = True
        if fatal or self.worst_status >= 4:
            return
        if self.worst_status < 3:
            try:
                self.slave.terminate()
            except Exception:  # noqa: BLE001 - an FMU in error state may refuse to terminate
                pass
        try:
            self.slave.freeInstance()
        except Exception:  # noqa: BLE001
            pass
