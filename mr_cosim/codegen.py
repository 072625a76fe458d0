"""casadi functions compiled to C once and cached on disk, keyed by a hash of their generated code.

:func:`compile_functions` is the :data:`mr_cosim.components.control.nmpc.solver.FunctionCompiler` the NMPC FMUs hand
to their solvers: it generates one C file for the given functions (``casadi.CodeGenerator``),
hashes it together with the compiler, flags and casadi version, and compiles it into
``<cache>/codegen/<prefix>_<hash>.so`` only when that library is missing (later runs, other
processes and other instances load it in milliseconds); the functions are then loaded with
``casadi.external`` under the same names, inputs and outputs.  Everything that changes the
arithmetic (model matrices, damper table, weights, horizon) is in the generated C, so the hash
is the cache key.  Without a C compiler, with ``MR_COSIM_CODEGEN=0`` or when compiling fails,
it logs one warning and returns ``None``: the caller keeps the interpreted functions (same
results to rounding, slower).

Cache folder: the user cache's ``codegen`` folder (as the P-LUT cache, :mod:`mr_cosim.toolchain`).
Compiler: ``$CC`` if set, else ``cc``, ``gcc`` or ``clang`` on the PATH.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from mr_cosim.toolchain import cache_dir, find_c_compiler

try:  # POSIX file locks; elsewhere two processes may compile the same key (the rename stays atomic)
    import fcntl
except ImportError:  # pragma: no cover - non-POSIX
    fcntl = None  # type: ignore[assignment]

logger = logging.getLogger(__name__)

#: Environment switch: ``0`` / ``false`` / ``no`` / ``off`` disables compilation (interpreted functions).
CODEGEN_ENV = "MR_COSIM_CODEGEN"
#: Compiler flags (``-O2``: about 1.3x faster solves than ``-O1`` for 1.3x the compile time).
CFLAGS: tuple[str, ...] = ("-O2", "-fPIC", "-shared")
#: Longest compile accepted [s] (the off-road NMPC compiles in about 10 s on a loaded 2-core machine).
COMPILE_TIMEOUT_S = 600.0
_warned: set[str] = set()


def codegen_cache_dir() -> Path:
    """The user cache's ``codegen`` folder (:func:`mr_cosim.toolchain.cache_dir`)."""
    return cache_dir("codegen")


def codegen_enabled() -> bool:
    """False when ``$MR_COSIM_CODEGEN`` is ``0``, ``false``, ``no`` or ``off``."""
    return os.environ.get(CODEGEN_ENV, "1").strip().lower() not in ("0", "false", "no", "off")


def find_compiler() -> str | None:
    """The C compiler (:func:`mr_cosim.toolchain.find_c_compiler`)."""
    return find_c_compiler()


def _warn_once(key: str, message: str) -> None:
    if key not in _warned:
        _warned.add(key)
        logger.warning(message)


def generate_source(functions: Sequence[ca.Function]) -> str:
    """The C source casadi generates for ``functions`` (one file, no header)."""
    with tempfile.TemporaryDirectory(prefix="mrcosim_cg_") as tmp:
        gen = ca.CodeGenerator("functions.c", {"with_header": False})
        for f in functions:
            gen.add(f)
        gen.generate(tmp + os.sep)
        return (Path(tmp) / "functions.c").read_text()


def library_key(source: str, compiler: str) -> str:
    """Cache key: sha256 of the source, compiler, flags, casadi version and platform (16 hex)."""
    h = hashlib.sha256()
    for part in (source, compiler, " ".join(CFLAGS), ca.__version__, sys.platform):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def compile_functions(
    functions: Sequence[ca.Function], prefix: str = "nmpc", cache_dir: str | os.PathLike[str] | None = None
) -> list[ca.Function] | None:
    """Compiled twins of ``functions`` (module docstring), or ``None`` (keep the interpreted ones)."""
    lib = _library(functions, prefix, cache_dir, "the NMPC solver runs interpreted")
    return None if lib is None else [ca.external(f.name(), str(lib)) for f in functions]


def compile_scalar(
    function: ca.Function, prefix: str, cache_dir: str | os.PathLike[str] | None = None
) -> ScalarKernel | None:
    """A :class:`ScalarKernel` running ``function`` (scalar inputs and outputs) as compiled C, or
    ``None`` (no compiler, codegen off, or the compile failed: one warning, keep the interpreted)."""
    for kind, sizes in (("input", function.sparsity_in), ("output", function.sparsity_out)):
        n = function.n_in() if kind == "input" else function.n_out()
        if any(sizes(i).numel() != 1 or sizes(i).nnz() != 1 for i in range(n)):
            raise ValueError(f"compile_scalar: every {kind} of {function.name()} must be a dense scalar")
    lib = _library([function], prefix, cache_dir, f"{prefix} runs interpreted")
    if lib is None:
        return None
    try:
        return ScalarKernel(lib, function)
    except (OSError, AttributeError) as exc:
        _warn_once(f"load:{lib}", f"loading {lib.name} failed ({exc}): {prefix} runs interpreted (same results)")
        return None


class ScalarKernel:
    """``kernel(*floats) -> tuple of floats``: one casadi-generated C function called through ctypes.

    casadi's own ``external`` costs about 20 us per call from Python in argument conversion; the
    generated entry point called directly with preallocated buffers costs about 1-2 us.  The call
    holds the GIL (``PyDLL``), so a kernel shared by FMU instances on several threads is safe.
    """

    def __init__(self, lib: Path, function: ca.Function) -> None:
        self.name = function.name()
        self.library = lib
        dll = ctypes.PyDLL(str(lib))
        fn = getattr(dll, self.name)
        fn.restype = ctypes.c_int
        fn.argtypes = None  # the arguments below are prebuilt ctypes objects: no per-call conversion
        n_in, n_out = function.n_in(), function.n_out()
        dbl = ctypes.c_double
        self._x = (dbl * max(n_in, 1))()
        self._y = (dbl * max(n_out, 1))()
        ptr = ctypes.POINTER(dbl)
        arg = (ptr * max(function.sz_arg(), 1))(*[ctypes.cast(ctypes.byref(self._x, 8 * i), ptr) for i in range(n_in)])
        res = (ptr * max(function.sz_res(), 1))(*[ctypes.cast(ctypes.byref(self._y, 8 * i), ptr) for i in range(n_out)])
        iw = (ctypes.c_longlong * max(function.sz_iw(), 1))()
        w = (dbl * max(function.sz_w(), 1))()
        self._call_args = tuple(ctypes.c_void_p(ctypes.addressof(b)) for b in (arg, res, iw, w)) + (ctypes.c_int(0),)
        self._fn, self._n_in, self._n_out = fn, n_in, n_out
        self._keep = (dll, arg, res, iw, w)

    def __call__(self, *args: float) -> tuple[float, ...]:
        if len(args) != self._n_in:
            raise TypeError(f"compiled {self.name} takes {self._n_in} arguments, got {len(args)}")
        self._x[: self._n_in] = args
        if self._fn(*self._call_args):
            raise RuntimeError(f"compiled {self.name} returned an error")
        return tuple(self._y[: self._n_out])

    def __reduce__(self):  # noqa: ANN204 - a loaded library does not pickle; rebuild from the file
        raise TypeError("a ScalarKernel holds a loaded library and cannot be pickled")


def _library(
    functions: Sequence[ca.Function], prefix: str, cache_dir: str | os.PathLike[str] | None, fallback: str
) -> Path | None:
    """The cached shared library of ``functions`` (compiled when missing), or ``None`` with one
    warning ending in ``fallback`` (no compiler, codegen disabled, compile failed)."""
    if not codegen_enabled():
        return None
    cc = find_compiler()
    if cc is None:
        _warn_once("cc", f"no C compiler found (set CC or install cc/gcc): {fallback} (same results, slower)")
        return None
    source = generate_source(functions)
    folder = Path(cache_dir) if cache_dir is not None else codegen_cache_dir()
    lib = folder / f"{prefix}_{library_key(source, cc)}.so"
    try:
        if not lib.is_file():
            _compile(source, lib, cc)
        return lib
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        _warn_once(f"fail:{lib}", f"compiling {lib.name} failed ({first}): {fallback} (same results, slower)")
        return None


def _compile(source: str, lib: Path, cc: str) -> None:
    """Compile ``source`` into ``lib`` under a lock (one compile per key across processes)."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with open(lib.with_suffix(".lock"), "w") as lock:
        if fcntl is not None:
            fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if lib.is_file():  # another process compiled it while we waited
                return
            src = lib.with_suffix(f".{os.getpid()}.c")
            tmp = lib.with_suffix(f".{os.getpid()}.tmp")
            src.write_text(source)
            try:
                proc = subprocess.run(
                    [cc, *CFLAGS, "-o", str(tmp), str(src), "-lm"],
                    capture_output=True,
                    text=True,
                    timeout=COMPILE_TIMEOUT_S,
                )
                if proc.returncode != 0:
                    raise RuntimeError(
                        f"{Path(cc).name} exit {proc.returncode}: {(proc.stderr or proc.stdout).strip()[:300]}"
                    )
                os.replace(tmp, lib)
            finally:
                for p in (src, tmp):
                    p.unlink(missing_ok=True)
        finally:
            if fcntl is not None:
                fcntl.flock(lock, fcntl.LOCK_UN)
