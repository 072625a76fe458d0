"""The master's stepping loop compiled: executes the algorithms' step plans in C (``native/step_kernel.c``).

The Python master spends 10-20 us of interpreter time per macro step around the FMI calls.  The
kernel runs the macro step an algorithm describes as data (:meth:`MasterAlgorithm.plan`,
:mod:`mr_cosim.orchestrator.algorithms.plan`) — Jacobi, Gauss–Seidel, and the iterative scheme's group
step up to its first residual — calling the FMUs' C functions (resolved from their loaded
libraries, :meth:`FmuInstance.c_function`) directly on Real, Integer, Boolean and Enumeration
ports, then runs the observers (:mod:`mr_cosim.orchestrator.observers`): record programs in C, any other
observer and pre-step hook called back.  It hands back to Python whatever needs it:

* a group step whose first sweep does not converge: :meth:`Iterative.step_group` continues it
  from the saved checkpoints (its further sweeps run in the kernel, ``cosim_sweep``), then the
  kernel finishes the step;
* an FMI status above fmi2Warning, a non-finite output, an observer's exception: Python raises
  the error as the Python loop does.

Every operation is the Python code's in the same order and IEEE double arithmetic (compiled with
``-ffp-contract=off``), so results are bit-identical to the Python loop (tested).  The kernel is a
plain C99 shared library compiled on first use with the system C compiler into the cache
(``$MR_COSIM_CACHE`` or ``~/.cache/mr-cosim``, keyed by the source hash) and loaded with
``ctypes.PyDLL`` (the GIL stays held; Python FMUs take it recursively).  Its structures are
declared once, in the C source: the ctypes declarations are generated from it and checked against
the compiler's offsets.  Without a compiler, with ``COSIM_NATIVE=0``, or for a system it does not
cover (an algorithm without a plan, an FMU without the functions its ports need, a group member
without fmi2Get/Set/FreeFMUstate), the Python loop runs; ``NativeLoop.create`` says why.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from mr_cosim.orchestrator.algorithms import MasterAlgorithm
from mr_cosim.orchestrator.algorithms.plan import StepPlan
from mr_cosim.orchestrator.fmu_instance import FmuInstance, double_view
from mr_cosim.orchestrator.observers import Observer, RecordProgram, StepHook
from mr_cosim.toolchain import cache_dir, find_c_compiler

logger = logging.getLogger(__name__)

SOURCE = Path(__file__).resolve().parent / "native" / "step_kernel.c"
#: macro steps per kernel call (the master checks Ctrl-C and updates the progress bar in between)
CHUNK = 256

_DONE, _NEED_GROUP, _FMI_ERROR, _NON_FINITE, _INTERRUPTED, _HOOK_ERROR = 0, 1, 2, 3, 4, 5
#: the kernel's function ids (enum F_* of step_kernel.c: F_SET + kind, F_GET + kind, ...)
FUNCTIONS = (
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2DoStep",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
)
_KIND = {"Real": 0, "Integer": 1, "Boolean": 2}
_STATE_FUNCTIONS = ("fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate")
_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double
#: an observer or pre-step hook called from the kernel: (step, time) -> 0, or 1 on an exception
HOOK = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int64, ctypes.c_double)


# --------------------------------------------------------------------------- the structures
_C_TYPES = {"int64_t": _I, "double": _D, "int32_t": ctypes.c_int32}


def c_structures(source: str) -> dict[str, type[ctypes.Structure]]:
    """ctypes declarations of the ``typedef struct {...} Name;`` blocks of ``source`` (fields of
    type int64_t, int32_t, double, or any pointer / function-pointer typedef)."""
    text = re.sub(r"/\*.*?\*/", "", source, flags=re.S)
    out: dict[str, type[ctypes.Structure]] = {}
    for body, name in re.findall(r"typedef\s+struct\s*\{(.*?)\}\s*(\w+)\s*;", text, flags=re.S):
        fields = []
        for decl in filter(None, (d.strip() for d in body.split(";"))):
            base, rest = re.match(r"(?:const\s+)?(\w+)\s+(.*)", decl, flags=re.S).groups()
            for declarator in rest.split(","):
                declarator = declarator.strip()
                field = declarator.lstrip("*").strip()
                pointer = declarator.startswith("*") or base.endswith("_fn")
                fields.append((field, _P if pointer else _C_TYPES[base]))
        out[name] = type(name, (ctypes.Structure,), {"_fields_": fields})
    return out


_S = c_structures(SOURCE.read_text(encoding="utf-8")) if SOURCE.is_file() else {}
_Port, _Inst, _Record, _Plan, _Field = (_S.get(n) for n in ("Port", "Inst", "Record", "Plan", "Field"))


class KernelUnavailable(RuntimeError):
    """The compiled loop cannot run this system (the message says why); the Python loop runs."""


# --------------------------------------------------------------------------- building
def _cache_dir() -> Path:
    return cache_dir("native")


_KERNEL: ctypes.CDLL | None = None
_KERNEL_ERROR: str | None = None


def load_kernel() -> ctypes.CDLL:
    """The compiled kernel (built once per source version and cached); raises KernelUnavailable."""
    global _KERNEL, _KERNEL_ERROR
    if _KERNEL is not None:
        return _KERNEL
    if _KERNEL_ERROR is not None:
        raise KernelUnavailable(_KERNEL_ERROR)
    try:
        _KERNEL = _build_and_load()
    except KernelUnavailable as err:
        _KERNEL_ERROR = str(err)
        raise
    return _KERNEL


def _build_and_load() -> ctypes.CDLL:
    if not sys.platform.startswith(("linux", "darwin")):
        raise KernelUnavailable(f"no compiled loop on {sys.platform}")
    if not SOURCE.is_file():
        raise KernelUnavailable(f"kernel source {SOURCE} is missing (package data not installed)")
    key = "\0".join(
        [
            SOURCE.read_text(encoding="utf-8"),
            " ".join(_FLAGS),
            sys.platform,
            platform.machine(),
            platform.python_implementation(),
        ]
    )
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    target = _cache_dir() / f"step_kernel_{digest}.so"
    if target.is_file():
        try:
            return _load(target)
        except KernelUnavailable:
            try:
                target.unlink()  # a broken cache entry: build it again
            except OSError:
                pass
    _compile(target)
    return _load(target)


#: -ffp-contract=off: no fused multiply-add may change a rounding (bit-identical to Python)
_FLAGS = ("-O2", "-std=c99", "-D_POSIX_C_SOURCE=199309L", "-ffp-contract=off", "-fno-fast-math", "-shared", "-fPIC")


def _compile(target: Path) -> None:
    cc = find_c_compiler()
    if cc is None:
        raise KernelUnavailable("no C compiler found (set CC)")
    tmp = target.with_suffix(f".{os.getpid()}.tmp")
    cmd = [cc, *_FLAGS, "-o", str(tmp), str(SOURCE), "-lm"]
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        os.replace(tmp, target)  # atomic: concurrent builders (sweep workers) agree
    except (OSError, subprocess.CalledProcessError) as err:
        try:
            tmp.unlink()  # nothing half-written stays behind
        except OSError:
            pass
        detail = getattr(err, "stderr", "") or str(err)
        raise KernelUnavailable(f"compiling {SOURCE.name} into {target.parent} failed: {detail.strip()[:500]}") from err


def _load(target: Path) -> ctypes.CDLL:
    """Load the kernel and check the generated structures against the compiler's layout."""
    try:
        lib = ctypes.PyDLL(str(target))
        for name, args in (
            ("cosim_run", [_P, _I, _I]),
            ("cosim_finish_step", [_P, _I, _I]),
            ("cosim_sweep", [_P, _D, _I]),
            ("cosim_layout", [_I, _P, _P]),
        ):
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, _I
    except (OSError, AttributeError) as err:
        raise KernelUnavailable(f"loading {target} failed: {err}") from err
    for which, mirror in enumerate((_Plan, _Inst, _Port, _Record)):
        fields, size = ctypes.POINTER(_Field)(), _I()
        n = lib.cosim_layout(which, ctypes.byref(fields), ctypes.byref(size))
        c_layout = [(ctypes.string_at(fields[i].name).decode(), fields[i].offset) for i in range(n)]
        py_layout = [(name, getattr(mirror, name).offset) for name, _t in mirror._fields_]
        if c_layout != py_layout or size.value != ctypes.sizeof(mirror):
            raise KernelUnavailable(
                f"kernel structure {mirror.__name__} does not match the ctypes declaration generated from {SOURCE.name}"
            )
    return lib


# --------------------------------------------------------------------------- the loop
class NativeLoop:
    """The compiled loop bound to one system, step plan and set of observers (module docstring).

    ``timing``: time every FMI call the kernel makes (CLOCK_MONOTONIC wall time, about 40 ns per
    reading); :attr:`fmi_seconds` and :attr:`fmi_calls` then hold the totals.
    """

    def __init__(
        self,
        lib: ctypes.CDLL,
        system,
        alg: MasterAlgorithm,
        plan: StepPlan,  # noqa: ANN001
        observers: list[Observer],
        hooks: list[StepHook],
        t_init: float,
        h: float,
        n_settle: int,
        clock: ctypes.Array,
        interrupt: ctypes.c_int32,
        timing: bool = False,
    ):
        self.lib, self.system, self.alg, self.step_plan = lib, system, alg, plan
        self.t_init, self.h = t_init, h
        self._keep: list = []  # every buffer and callback the plan points into
        self._error: BaseException | None = None  # an observer's or hook's exception
        instances: list[FmuInstance] = system.instances
        self._index = {id(inst): i for i, inst in enumerate(instances)}
        blends = {m.instance: m.blend for m in plan.group.members} if plan.group else {}
        self.insts = (_Inst * len(instances))()
        for i, inst in enumerate(instances):
            self._fill_inst(self.insts[i], inst, blends.get(i))
        p = self.plan = _Plan()
        p.jacobi, p.period = int(plan.jacobi), plan.period
        p.n_inst, p.inst = len(instances), ctypes.addressof(self.insts)
        p.y, p.ny = system.y.ctypes.data, len(system.y)
        p.t_init, p.h, p.n_settle = t_init, h, n_settle
        starts = np.cumsum([0] + [len(d) for d in plan.schedule]).astype(np.int64)
        p.due_start = self._arr(starts)
        p.due_units = self._ints([u for d in plan.schedule for u in d])
        it = alg.stats.iterations
        p.iterations, p.n_iterations, p.stats_offset = it.ctypes.data, len(it), alg.stats_offset
        if plan.group is not None:
            self._fill_group(p, plan)
            alg.native_sweep = self._sweep  # the accelerator's re-sweeps run in the kernel too
            self._members = [(self.insts[m.instance], instances[m.instance]) for m in plan.group.members]
            self._yc = double_view(system.y)
        self._fill_observers(p, observers, hooks)
        self._ref = ctypes.byref(p)
        p.clock = ctypes.addressof(clock)
        p.interrupt = ctypes.addressof(interrupt)
        p.timing = int(timing)
        self.inst_seconds = np.zeros(len(instances))
        p.inst_seconds = self._arr(self.inst_seconds)

    # -- eligibility ----------------------------------------------------------------------
    @classmethod
    def create(
        cls,
        system,
        alg: MasterAlgorithm,
        observers: list[Observer],
        t_init: float,
        h: float,  # noqa: ANN001
        n_settle: int,
        clock: ctypes.Array,
        interrupt: ctypes.c_int32,
        timing: bool = False,
        hooks: list[StepHook] = (),
    ) -> NativeLoop:
        """The loop for this run, or :class:`KernelUnavailable` saying why not."""
        if os.environ.get("COSIM_NATIVE", "1").strip().lower() in ("0", "false", "no", "off"):
            raise KernelUnavailable("disabled by COSIM_NATIVE")
        plan = alg.plan()
        if plan is None:
            raise KernelUnavailable(f"algorithm {type(alg).__name__} has no step plan")
        for inst in system.instances:
            why = instance_obstacle(inst)
            if why:
                raise KernelUnavailable(f"component {inst.name}: {why}")
        if plan.group is not None:
            for m in plan.group.members:
                inst = system.instances[m.instance]
                if not all(inst.c_function(f) for f in _STATE_FUNCTIONS):
                    raise KernelUnavailable(
                        f"component {inst.name}: an iterative group member lacks fmi2Get/Set/FreeFMUstate"
                    )
        for ob in observers:
            prog = ob.record_program()
            for inst, kind, _port, _cols in prog.reads if prog else ():
                if kind not in _KIND or not inst.c_function(f"fmi2Get{kind}"):
                    raise KernelUnavailable(f"component {inst.name}: cannot read recorded {kind} values")
        return cls(
            load_kernel(),
            system,
            alg,
            plan,
            list(observers),
            list(hooks),
            t_init,
            h,
            n_settle,
            clock,
            interrupt,
            timing,
        )

    # -- plan construction ------------------------------------------------------------------
    def _arr(self, a: np.ndarray) -> int:
        a = np.ascontiguousarray(a)
        self._keep.append(a)
        return a.ctypes.data

    def _ints(self, values) -> int:  # noqa: ANN001
        return self._arr(np.array(list(values) or [0], dtype=np.int64))

    def _ports(self, inst: FmuInstance, ports: list, prefix: str, blend: tuple | None = None) -> tuple[int, int]:
        """A C array of Port for ``ports`` ((kind, _Port) pairs); returns (count, address)."""
        arr = (_Port * max(len(ports), 1))()
        self._keep.append(arr)
        for k, (kind, port) in enumerate(ports):
            q = arr[k]
            q.kind, q.n = _KIND[kind], port.n
            q.vr, q.slot = ctypes.addressof(port.vr), self._ints(port.index.tolist())
            q.buf = port.buf.ctypes.data
            q.direct = ctypes.cast(port.direct, ctypes.c_void_p).value if getattr(port, "direct", None) else None
            if blend is not None and any(b >= 0 for b in blend[k]):
                q.blend = self._ints(blend[k])
            q.fn = inst.c_function(f"{prefix}{kind}")
        return len(ports), ctypes.addressof(arr)

    def _fill_inst(self, s: _Inst, inst: FmuInstance, blend: tuple | None) -> None:
        s.c = inst.c.value
        s.do_step = inst.c_function("fmi2DoStep")
        s.get_state, s.set_state, s.free_state = (inst.c_function(f) for f in _STATE_FUNCTIONS)
        s.checkpoint = ctypes.addressof(inst.checkpoint_handle)
        s.step_size = inst.step_size
        s.time = inst.time
        s.n_in, s_in = self._ports(inst, inst.inputs, "fmi2Set", blend)
        setattr(s, "in", s_in)
        s.n_out, s.out = self._ports(inst, inst.outputs, "fmi2Get")
        s.comparable = int(all(kind == "Real" for kind, _p in inst.inputs))

    def _fill_group(self, p: _Plan, plan: StepPlan) -> None:
        g = plan.group
        p.n_members = len(g.members)
        p.members = self._ints(m.instance for m in g.members)
        p.member_refresh = self._ints(int(m.refresh) for m in g.members)
        n_if = len(g.interface)
        p.n_if = n_if
        p.cidx = self._ints(g.interface)
        alg = self.alg
        self.nominal = np.array(list(alg.nominal) + [0.0], dtype=np.float64)
        self.x_prev = np.zeros(n_if + 1)
        self.x_prev2 = np.zeros(n_if + 1)
        self.n_prev = np.zeros(1, dtype=np.int64)
        self._push_prev()
        self.x_n, self.scale, self.x = (np.zeros(n_if + 1) for _ in range(3))
        self.hx = np.zeros(2 * n_if + 1)  # H(x), then the scaled residuals (scratch)
        for name in ("nominal", "x_prev", "x_prev2", "n_prev", "x_n", "scale", "x", "hx"):
            setattr(p, name, self._arr(getattr(self, name)))
        p.predictor = {"constant": 0, "linear": 1, "quadratic": 2}[g.predictor]
        p.atol, p.rtol, p.blend, p.w0 = g.atol, g.rtol, g.input_blend, 1.0 - g.input_blend
        p.n_blend = len(g.blend_slots)
        p.blend_slots = self._ints(g.blend_slots)
        self.w0ys = np.zeros(len(g.blend_slots) + 1)
        p.w0ys = self._arr(self.w0ys)

    def _fill_observers(self, p: _Plan, observers: list[Observer], hooks: list[StepHook]) -> None:
        programs = [(ob, ob.record_program()) for ob in observers]
        native = [prog for _ob, prog in programs if prog is not None]
        called = [ob for ob, prog in programs if prog is None]
        recs = (_Record * max(len(native), 1))()
        self._keep.append(recs)
        for r, (ob, prog) in zip(recs, [(o, g) for o, g in programs if g is not None]):
            self._fill_record(r, ob.every, prog)
        p.n_records, p.records = len(native), ctypes.addressof(recs)
        after = [self._hook(lambda m, t, ob=ob: ob.observe(m, t)) for ob in called]
        before = [self._hook(hook.before_step) for hook in hooks]
        for n_name, name, fns in (("n_after", "after", after), ("n_before", "before", before)):
            table = (ctypes.c_void_p * max(len(fns), 1))(*[ctypes.cast(f, ctypes.c_void_p).value for f in fns])
            self._keep.append(table)
            setattr(p, n_name, len(fns))
            setattr(p, name, ctypes.addressof(table))
        p.after_every = self._ints(ob.every for ob in called)

    def _fill_record(self, r: _Record, every: int, prog: RecordProgram) -> None:
        r.every = every
        r.time, r.data = prog.time.ctypes.data, prog.data.ctypes.data
        r.capacity, r.ncols = len(prog.time), prog.data.shape[1]
        r.rows = prog.rows.ctypes.data
        r.t0, r.h = prog.t0, prog.h
        r.n_copy = len(prog.copy_slots)
        r.copy_col, r.copy_slot = self._ints(prog.copy_cols.tolist()), self._ints(prog.copy_slots.tolist())
        r.n_refresh = len(prog.refresh)
        r.refresh_inst = self._ints(self._index[id(i)] for i in prog.refresh)
        reads = (_Port * max(len(prog.reads), 1))()
        self._keep.append(reads)
        for q, (inst, kind, port, cols) in zip(reads, prog.reads):
            q.kind, q.n, q.vr = _KIND[kind], port.n, ctypes.addressof(port.vr)
            q.slot, q.buf = self._ints(cols.tolist()), port.buf.ctypes.data  # slot: the row's columns
            q.fn = inst.c_function(f"fmi2Get{kind}")
        r.n_read, r.read = len(prog.reads), ctypes.addressof(reads)
        r.read_inst = self._ints(self._index[id(inst)] for inst, _k, _p, _c in prog.reads)

    def _hook(self, fn) -> object:  # noqa: ANN001
        def call(n: int, t: float) -> int:
            try:
                fn(n, t)
            except BaseException as err:  # noqa: BLE001 - re-raised by run() once the kernel returned
                self._error = err
                return 1
            return 0

        cb = HOOK(call)
        self._keep.append(cb)
        return cb

    # -- running ----------------------------------------------------------------------------
    @property
    def fmi_seconds(self) -> float:
        return self.plan.fmi_seconds

    @property
    def fmi_calls(self) -> int:
        return self.plan.fmi_calls

    def fmi_seconds_by_component(self) -> dict[str, float]:
        """With ``timing``: wall time inside each component's FMI calls made by the kernel."""
        return {inst.name: float(s) for inst, s in zip(self.system.instances, self.inst_seconds)}

    def run(self, n0: int, n1: int) -> None:
        """Macro steps ``n0 .. n1-1`` with the master's after-step work (finite check,
        observers, Ctrl-C); raises SimulationError or KeyboardInterrupt as the Python loop would,
        with :attr:`completed` the number of macro steps (settle included) it completed."""
        lib, plan = self.lib, self.plan
        ref = self._ref
        self._sync_times_to_c()  # (initialisation set them)
        try:
            rc = lib.cosim_run(ref, n0, n1)
            while rc == _NEED_GROUP:  # Python finishes the group step, the kernel the rest of it
                n = plan.stop_n
                self.completed = n  # (if the group step raises)
                self._finish_group(n, self.t_init + n * self.h)
                rc = lib.cosim_finish_step(ref, n, plan.stop_pos + 1)
                if rc == _DONE and n + 1 < n1:
                    rc = lib.cosim_run(ref, n + 1, n1)
            if rc == _DONE:
                self.completed = n1
                return
            # as the Python loop counts: a step whose observer failed or that was interrupted
            # after it completed counts, a failed or non-finite one does not
            self.completed = plan.stop_n + (1 if rc == _INTERRUPTED or plan.stop_pos == -1 else 0)
            if rc == _INTERRUPTED:
                raise KeyboardInterrupt
            self._raise(rc)
        finally:
            self._sync_times_to_python()

    completed = 0

    def _finish_group(self, n: int, t: float) -> None:
        alg = self.alg
        n_if = len(self.step_plan.group.interface)
        self._sync_times_to_python()
        alg.nominal = self.nominal[:n_if].tolist()
        k = int(self.n_prev[0])
        alg.x_prev = self.x_prev[:n_if].tolist() if k >= 1 else None
        alg.x_prev2 = self.x_prev2[:n_if].tolist() if k >= 2 else None
        alg.w0ys = self.w0ys[: len(self.step_plan.group.blend_slots)].tolist()
        first = (self.x_n[:n_if].tolist(), self.scale[:n_if].tolist(), self.x[:n_if].tolist(), self.hx[:n_if].tolist())
        k_iter = alg.step_group(n, t, first=first)
        alg.record_iterations(n, k_iter)
        self._push_prev()
        self._sync_times_to_c()

    def _sweep(self, x: list[float], t: float, restore: bool) -> list[float]:
        """:meth:`Iterative.sweep` in the kernel (same operations, bit-identical)."""
        self.x[: len(x)] = x
        rc = self.lib.cosim_sweep(self._ref, t, int(restore))
        for s, inst in self._members:
            inst.time = s.time
        if rc != _DONE:
            self._raise(rc)
        yc = self._yc
        return [yc[i] for i in self.step_plan.group.interface]

    def _push_prev(self) -> None:
        alg = self.alg
        n_if = len(self.step_plan.group.interface)
        if alg.x_prev is not None:
            self.x_prev[:n_if] = alg.x_prev
        if alg.x_prev2 is not None:
            self.x_prev2[:n_if] = alg.x_prev2
        self.n_prev[0] = (alg.x_prev is not None) + (alg.x_prev2 is not None)

    def _sync_times_to_python(self) -> None:
        for s, inst in zip(self.insts, self.system.instances):
            inst.time = s.time

    def _sync_times_to_c(self) -> None:
        for s, inst in zip(self.insts, self.system.instances):
            s.time = inst.time

    def _raise(self, rc: int) -> None:
        p = self.plan
        system = self.system
        if rc == _HOOK_ERROR and self._error is not None:
            err, self._error = self._error, None
            raise err
        if rc == _NON_FINITE:
            from mr_cosim.orchestrator.master import _check_finite  # (the master imports this module)

            _check_finite(system, (self.t_init + p.stop_n * self.h) + self.h)  # raises, naming the variable
        if rc == _FMI_ERROR:
            inst = system.instances[p.err_inst]
            function = FUNCTIONS[p.err_func]
            try:
                inst.fail(function, int(p.err_status), p.err_time)
            finally:
                # as the Python group step's ``finally``: free the checkpoints still saved (none
                # outside a group step: freed handles are cleared), unless freeing them failed
                if self.step_plan.group is not None and function != "fmi2FreeFMUstate":
                    self.alg.free_checkpoints()
        raise RuntimeError(f"step kernel returned {rc}")


def instance_obstacle(inst: FmuInstance) -> str | None:
    """Why the compiled loop cannot step ``inst`` (a C function its ports need is missing), or None."""
    needed = ["fmi2DoStep"] + [f"fmi2Set{k}" for k, _p in inst.inputs] + [f"fmi2Get{k}" for k, _p in inst.outputs]
    missing = [f for f in dict.fromkeys(needed) if not inst.c_function(f)]
    if any(k not in _KIND for k, _p in inst.inputs + inst.outputs):
        return "has connected ports of a type the compiled loop does not set or read"
    return f"does not export {', '.join(missing)}" if missing else None
