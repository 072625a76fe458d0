"""The master's stepping loop compiled: runs the algorithms' macro steps in C (``native/step_kernel.c``).

The Python master spends 10-20 us of interpreter time per macro step around the FMI calls
(loops, list comprehensions, ctypes argument handling), 12-20 % of the FMI call time of the
on-road quarter car (``benchmarks/orchestrator_speed.py``).  The kernel runs the same steps —
Jacobi, Gauss–Seidel, and the iterative scheme's common case of a group step converging in its
first sweep — with the FMUs' C functions called directly, and records the chosen signals.  It
hands back to Python (:meth:`NativeLoop.run`) whatever needs it:

* a group step whose first sweep does not converge: the Python accelerator continues it from the
  saved checkpoints (``Iterative._step_group(first=...)``; its further sweeps run in the kernel,
  ``cosim_sweep``), then the kernel finishes the step;
* an FMI status above fmi2Warning and a non-finite output: Python raises the
  :class:`~mr_cosim.orchestrator.errors.SimulationError` naming component, time and variable, as the Python
  loop does.

Every operation is the Python code's in the same order and IEEE double arithmetic (compiled with
``-ffp-contract=off``), so results are bit-identical to the Python loop (tested).  The kernel is a
plain C99 shared library compiled on first use with the system C compiler into the cache
(``$MR_COSIM_CACHE`` or ``~/.cache/mr-cosim``, keyed by the source hash) and loaded with
``ctypes.PyDLL`` (the GIL stays held; Python FMUs take it recursively).  Without a compiler, with
``COSIM_NATIVE=0``, or for a system it does not cover (non-Real ports, FMUs without
fmi2Get/SetFMUstate in an iterative group), the Python loop runs; ``NativeLoop.create`` says why.
"""
from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

from mr_cosim.toolchain import cache_dir, find_c_compiler
from mr_cosim.orchestrator.algorithms import GaussSeidel, Iterative, Jacobi, MasterAlgorithm
from mr_cosim.orchestrator.algorithms.fused import FusedMember
from mr_cosim.orchestrator.fmu_instance import FmuInstance
from mr_cosim.orchestrator.recorder import Recorder

logger = logging.getLogger(__name__)

SOURCE = Path(__file__).resolve().parent / "native" / "step_kernel.c"
#: macro steps per kernel call (the master checks Ctrl-C and updates the progress bar in between)
CHUNK = 256

_DONE, _NEED_GROUP, _FMI_ERROR, _NON_FINITE, _INTERRUPTED = 0, 1, 2, 3, 4
_FUNCTIONS = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetFMUstate", "fmi2SetFMUstate",
              "fmi2FreeFMUstate")
_P = ctypes.c_void_p
_I = ctypes.c_int64
_D = ctypes.c_double


class _Inst(ctypes.Structure):
    _fields_ = [("c", _P), ("set_real", _P), ("get_real", _P), ("do_step", _P), ("get_state", _P),
                ("set_state", _P), ("free_state", _P), ("checkpoint", _P), ("step_size", _D),
                ("n_in", _I), ("in_vr", _P), ("in_slot", _P), ("in_buf", _P), ("in_blend", _P),
                ("n_out", _I), ("out_vr", _P), ("out_ptr", _P), ("time", _D)]


class _Plan(ctypes.Structure):
    _fields_ = [("algorithm", _I), ("n_inst", _I), ("inst", _P), ("period", _I), ("due_start", _P),
                ("due_units", _P), ("y", _P), ("ny", _I), ("t_init", _D), ("h", _D), ("n_settle", _I),
                ("n_members", _I), ("members", _P), ("member_refresh", _P), ("n_if", _I), ("cidx", _P),
                ("nominal", _P), ("x_prev", _P), ("x_prev2", _P), ("n_prev", _P), ("predictor", _I),
                ("atol", _D), ("rtol", _D), ("blend", _D), ("w0", _D), ("n_blend", _I),
                ("blend_slots", _P), ("w0ys", _P), ("x_n", _P), ("scale", _P), ("x", _P), ("hx", _P),
                ("iterations", _P), ("n_iterations", _I), ("stats_offset", _I),
                ("rec_time", _P), ("rec_data", _P), ("rec_capacity", _I), ("rec_ncols", _I),
                ("rec_rows", _P), ("rec_every", _I), ("rec_t0", _D), ("rec_h", _D), ("n_rec_y", _I),
                ("rec_cols_y", _P), ("rec_idx_y", _P), ("n_refresh", _I), ("refresh_inst", _P),
                ("n_extra", _I), ("extra_inst", _P), ("extra_start", _P), ("extra_vr", _P),
                ("extra_cols", _P), ("extra_buf", _P), ("clock", _P), ("interrupt", _P), ("timing", _I),
                ("fmi_seconds", _D), ("fmi_calls", _I), ("stop_n", _I), ("stop_pos", _I),
                ("err_inst", _I), ("err_func", _I), ("err_status", _I), ("err_time", _D)]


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
    key = "\0".join([SOURCE.read_text(encoding="utf-8"), " ".join(_FLAGS), sys.platform, platform.machine(),
                     platform.python_implementation()])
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
_FLAGS = ("-O2", "-std=c99", "-D_POSIX_C_SOURCE=199309L", "-ffp-contract=off", "-fno-fast-math",
          "-shared", "-fPIC")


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
        raise KernelUnavailable(f"compiling {SOURCE.name} into {target.parent} failed: "
                                f"{detail.strip()[:500]}") from err


class _Field(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("offset", _I)]


def _load(target: Path) -> ctypes.CDLL:
    """Load the kernel and check its structures against the ctypes mirrors field by field."""
    try:
        lib = ctypes.PyDLL(str(target))
        for name, args in (("cosim_run", [_P, _I, _I]), ("cosim_finish_step", [_P, _I, _I]),
                           ("cosim_sweep", [_P, _D, _I]), ("cosim_layout", [_I, _P, _P])):
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, _I
    except (OSError, AttributeError) as err:
        raise KernelUnavailable(f"loading {target} failed: {err}") from err
    for which, mirror in ((0, _Plan), (1, _Inst)):
        fields, size = ctypes.POINTER(_Field)(), _I()
        n = lib.cosim_layout(which, ctypes.byref(fields), ctypes.byref(size))
        c_layout = [(fields[i].name.decode(), fields[i].offset) for i in range(n)]
        py_layout = [(name, getattr(mirror, name).offset) for name, _t in mirror._fields_]
        if c_layout != py_layout or size.value != ctypes.sizeof(mirror):
            raise KernelUnavailable(f"kernel structure {mirror.__name__[1:]} does not match its ctypes "
                                    "mirror in orchestrator/native_loop.py")
    return lib


# --------------------------------------------------------------------------- the plan
def _address(fn: object) -> int:
    return ctypes.cast(fn, ctypes.c_void_p).value


class NativeLoop:
    """The compiled loop bound to one system, algorithm and recorder (see the module docstring).

    ``timing``: time every FMI call the kernel makes (CLOCK_MONOTONIC wall time, about 40 ns per
    reading); :attr:`fmi_seconds` and :attr:`fmi_calls` then hold the totals.
    """

    def __init__(self, lib: ctypes.CDLL, system, alg: MasterAlgorithm, rec: Recorder, t_init: float,  # noqa: ANN001
                 h: float, n_settle: int, clock: ctypes.Array, interrupt: ctypes.c_int32, timing: bool = False):
        self.lib, self.system, self.alg, self.rec = lib, system, alg, rec
        self.t_init, self.h = t_init, h
        self._keep: list = []  # every buffer the plan points into
        instances: list[FmuInstance] = system.instances
        index = {id(inst): i for i, inst in enumerate(instances)}
        self.insts = (_Inst * len(instances))()
        for i, inst in enumerate(instances):
            self._fill_inst(self.insts[i], inst)
        p = self.plan = _Plan()
        p.n_inst, p.inst = len(instances), ctypes.addressof(self.insts)
        p.y, p.ny = system.y.ctypes.data, len(system.y)
        p.t_init, p.h, p.n_settle = t_init, h, n_settle
        p.period = alg.period
        if isinstance(alg, Jacobi):
            p.algorithm = 0
            schedule = [[index[id(u)] for u in due] for due in alg._due]
        elif isinstance(alg, GaussSeidel):
            p.algorithm = 1
            schedule = [[index[id(u)] for u in due] for due in alg._due]
        else:
            p.algorithm = 2
            schedule = [[-1 if u is alg.group_unit else index[id(u)] for u in due] for due in alg._due]
            self._fill_group(p, alg, index)
        starts = np.cumsum([0] + [len(d) for d in schedule]).astype(np.int64)
        p.due_start = self._arr(starts)
        p.due_units = self._arr(np.array([u for d in schedule for u in d] or [0], dtype=np.int64))
        it = alg.stats.iterations
        p.iterations, p.n_iterations, p.stats_offset = it.ctypes.data, len(it), alg.stats_offset
        self._fill_recorder(p, rec, index)
        self._ref = ctypes.byref(p)
        if isinstance(alg, Iterative) and alg.group_unit is not None:
            alg.native_sweep = self._sweep  # the accelerator's re-sweeps run in the kernel too
            self._members = [(self.insts[index[id(m)]], m) for m in alg.members]
        p.clock = ctypes.addressof(clock)
        self._interrupt = interrupt
        p.interrupt = ctypes.addressof(interrupt)
        p.timing = int(timing)

    # -- eligibility ----------------------------------------------------------------------
    @classmethod
    def create(cls, system, alg: MasterAlgorithm, rec: Recorder, t_init: float, h: float,  # noqa: ANN001
               n_settle: int, clock: ctypes.Array, interrupt: ctypes.c_int32,
               timing: bool = False) -> NativeLoop:
        """The loop for this run, or :class:`KernelUnavailable` saying why not."""
        if os.environ.get("COSIM_NATIVE", "1").strip().lower() in ("0", "false", "no", "off"):
            raise KernelUnavailable("disabled by COSIM_NATIVE")
        if type(alg) not in (Jacobi, GaussSeidel, Iterative):
            raise KernelUnavailable(f"algorithm {type(alg).__name__} has no compiled loop")
        for inst in system.instances:
            why = _instance_obstacle(inst)
            if why:
                raise KernelUnavailable(f"component {inst.name}: {why}")
        if isinstance(alg, Iterative):
            if alg.group_unit is not None:
                if not all(isinstance(s, FusedMember) for s in alg.sweepers):
                    raise KernelUnavailable("an iterative group member has ports the fused sweep does not cover")
                if alg._raw_checkpoints is None:
                    raise KernelUnavailable("an iterative group member lacks fmi2Get/FreeFMUstate")
        if any(kind != "Real" for _i, kind, _p, _c in rec.extra):
            raise KernelUnavailable("recorded non-Real variables are read by the Python recorder")
        return cls(load_kernel(), system, alg, rec, t_init, h, n_settle, clock, interrupt, timing)

    # -- plan construction ------------------------------------------------------------------
    def _arr(self, a: np.ndarray) -> int:
        a = np.ascontiguousarray(a)
        self._keep.append(a)
        return a.ctypes.data

    def _fill_inst(self, s: _Inst, inst: FmuInstance) -> None:
        f = inst.slave._functions  # the FMU's own functions (not any Python wrapper around them)
        addr = {name: (_address(f[name]) if f.get(name) is not None else None) for name in _FUNCTIONS}
        s.c = inst.c.value
        s.set_real, s.do_step, s.get_real = addr["fmi2SetReal"], addr["fmi2DoStep"], addr["fmi2GetReal"]
        s.get_state, s.set_state, s.free_state = (addr["fmi2GetFMUstate"], addr["fmi2SetFMUstate"],
                                                  addr["fmi2FreeFMUstate"])
        s.checkpoint = ctypes.addressof(inst._checkpoint)
        s.step_size = inst.step_size
        s.time = inst.time
        ports_in = [p for _k, p in inst.inputs]
        if ports_in:
            (port,) = ports_in
            s.n_in, s.in_vr, s.in_buf = port.n, ctypes.addressof(port.vr), port.buf.ctypes.data
            s.in_slot = self._arr(port.index.astype(np.int64))
            s.in_blend = self._arr(np.full(port.n, -1, dtype=np.int64))
        ports_out = [p for _k, p in inst.outputs]
        if ports_out:
            (port,) = ports_out
            s.n_out, s.out_vr = port.n, ctypes.addressof(port.vr)
            s.out_ptr = ctypes.cast(port.direct, ctypes.c_void_p).value

    def _fill_group(self, p: _Plan, alg: Iterative, index: dict[int, int]) -> None:
        spec = alg.spec
        if alg.group_unit is None:
            p.n_members = 0
            return
        members = [index[id(m)] for m in alg.members]
        p.n_members = len(members)
        p.members = self._arr(np.array(members, dtype=np.int64))
        p.member_refresh = self._arr(np.array([int(r) for r in alg.refresh], dtype=np.int64))
        for m, sweeper in zip(alg.members, alg.sweepers):
            # the fused sweep's blended inputs: w0ys index per input (-1: plain)
            blend = np.full(max(m.inputs[0][1].n if m.inputs else 1, 1), -1, dtype=np.int64)
            for (_set, _vr, _cn, _ptr, _cbuf, _plain, mixed, _kind) in sweeper.ports:
                for j, _slot, b in mixed:
                    blend[j] = b
            self.insts[index[id(m)]].in_blend = self._arr(blend)
        n_if = len(alg.cidx_list)
        p.n_if = n_if
        p.cidx = self._arr(np.array(alg.cidx_list or [0], dtype=np.int64))
        self.nominal = np.array(alg.nominal + [0.0], dtype=np.float64)
        self.x_prev = np.zeros(n_if + 1)
        self.x_prev2 = np.zeros(n_if + 1)
        self.n_prev = np.zeros(1, dtype=np.int64)
        self._push_prev()
        self.x_n, self.scale, self.x = (np.zeros(n_if + 1) for _ in range(3))
        self.hx = np.zeros(2 * n_if + 1)  # H(x), then the scaled residuals (scratch)
        for name in ("nominal", "x_prev", "x_prev2", "n_prev", "x_n", "scale", "x", "hx"):
            setattr(p, name, self._arr(getattr(self, name)))
        p.predictor = {"constant": 0, "linear": 1, "quadratic": 2}[spec.predictor]
        p.atol, p.rtol, p.blend, p.w0 = spec.atol, spec.rtol, spec.input_blend, 1.0 - spec.input_blend
        p.n_blend = len(alg.blend_slots)
        p.blend_slots = self._arr(np.array(alg.blend_slots or [0], dtype=np.int64))
        self.w0ys = np.zeros(len(alg.blend_slots) + 1)
        p.w0ys = self._arr(self.w0ys)

    def _fill_recorder(self, p: _Plan, rec: Recorder, index: dict[int, int]) -> None:
        p.rec_time, p.rec_data = rec.time.ctypes.data, rec.data.ctypes.data
        p.rec_capacity, p.rec_ncols = len(rec.time), rec.data.shape[1]
        self.rows = np.array([rec.rows], dtype=np.int64)
        p.rec_rows = self._arr(self.rows)
        p.rec_every, p.rec_t0, p.rec_h = rec.every, rec.t0, rec.h
        p.n_rec_y = len(rec.idx_y)
        p.rec_cols_y = self._arr(rec.cols_y.astype(np.int64) if len(rec.cols_y) else np.zeros(1, np.int64))
        p.rec_idx_y = self._arr(rec.idx_y.astype(np.int64) if len(rec.idx_y) else np.zeros(1, np.int64))
        refresh = [index[id(i)] for i in rec._refresh_insts]
        p.n_refresh = len(refresh)
        p.refresh_inst = self._arr(np.array(refresh or [0], dtype=np.int64))
        p.n_extra = len(rec.extra)
        starts, vrs, cols = [0], [], []
        extra_inst = []
        for inst, _kind, port, c in rec.extra:
            extra_inst.append(index[id(inst)])
            vrs += list(port.vr[: port.n])
            cols += c.tolist()
            starts.append(len(vrs))
        p.extra_inst = self._arr(np.array(extra_inst or [0], dtype=np.int64))
        p.extra_start = self._arr(np.array(starts, dtype=np.int64))
        p.extra_vr = self._arr(np.array(vrs or [0], dtype=np.uint32))
        p.extra_cols = self._arr(np.array(cols or [0], dtype=np.int64))
        p.extra_buf = self._arr(np.zeros(max(len(vrs), 1)))

    # -- running ----------------------------------------------------------------------------
    @property
    def fmi_seconds(self) -> float:
        return self.plan.fmi_seconds

    @property
    def fmi_calls(self) -> int:
        return self.plan.fmi_calls

    def run(self, n0: int, n1: int) -> None:
        """Macro steps ``n0 .. n1-1`` with the master's after-step work (finite check,
        recording, Ctrl-C); raises SimulationError or KeyboardInterrupt as the Python loop would,
        with :attr:`completed` the number of macro steps (settle included) it completed."""
        lib, plan = self.lib, self.plan
        ref = ctypes.byref(plan)
        self.rows[0] = self.rec.rows  # (the master records the first row itself)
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
            # as the Python loop counts: a step that failed in the recorder or was interrupted
            # after it completed counts, a failed or non-finite one does not
            self.completed = plan.stop_n + (1 if rc == _INTERRUPTED or plan.stop_pos == -1 else 0)
            if rc == _INTERRUPTED:
                raise KeyboardInterrupt
            self._raise(rc)
        finally:
            self.rec.rows = int(self.rows[0])
            self._sync_times_to_python()

    completed = 0

    def _finish_group(self, n: int, t: float) -> None:
        alg: Iterative = self.alg
        n_if = len(alg.cidx_list)
        self._sync_times_to_python()
        alg.nominal = self.nominal[:n_if].tolist()
        k = int(self.n_prev[0])
        alg.x_prev = self.x_prev[:n_if].tolist() if k >= 1 else None
        alg.x_prev2 = self.x_prev2[:n_if].tolist() if k >= 2 else None
        alg.w0ys = self.w0ys[: len(alg.blend_slots)].tolist()
        first = (self.x_n[:n_if].tolist(), self.scale[:n_if].tolist(), self.x[:n_if].tolist(),
                 self.hx[:n_if].tolist())
        k_iter = alg._step_group(n, t, first=first)
        alg.record_iterations(n, k_iter)
        self._push_prev()
        self._sync_times_to_c()

    def _sweep(self, x: list[float], t: float, restore: bool) -> list[float]:
        """:meth:`Iterative._sweep` in the kernel (same operations, bit-identical)."""
        alg: Iterative = self.alg
        self.x[: len(x)] = x
        rc = self.lib.cosim_sweep(self._ref, t, int(restore))
        for s, inst in self._members:
            inst.time = s.time
        if rc != _DONE:
            self._raise(rc)
        yc = alg.yc
        return [yc[i] for i in alg.cidx_list]

    def _push_prev(self) -> None:
        alg: Iterative = self.alg
        n_if = len(alg.cidx_list)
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
        if rc == _NON_FINITE:
            from mr_cosim.orchestrator.master import _check_finite  # (the master imports this module)

            _check_finite(system, (self.t_init + p.stop_n * self.h) + self.h)  # raises, naming the variable
        if rc == _FMI_ERROR:
            inst = system.instances[p.err_inst]
            try:
                inst._fail(_FUNCTIONS[p.err_func], int(p.err_status), p.err_time)
            finally:
                # as the Python group step's ``finally``: free the checkpoints still saved (none
                # outside a group step: freed handles are cleared), unless freeing them failed
                if isinstance(self.alg, Iterative) and _FUNCTIONS[p.err_func] != "fmi2FreeFMUstate":
                    self.alg.free_checkpoints()
        raise RuntimeError(f"step kernel returned {rc}")


def _instance_obstacle(inst: FmuInstance) -> str | None:
    if any(kind != "Real" for kind, _p in inst.inputs) or any(kind != "Real" for kind, _p in inst.outputs):
        return "has non-Real connected or recorded ports"
    if len(inst.inputs) > 1 or len(inst.outputs) > 1:
        return "has more than one port per type"
    if any(p.direct is None for _k, p in inst.outputs):
        return "outputs are not read in place"
    f = inst.slave._functions
    if any(f.get(name) is None for name in _FUNCTIONS[:3]):
        return "lacks fmi2SetReal/fmi2DoStep/fmi2GetReal"
    return None
