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
    if not codegen_enabled():
        return None
    cc = find_compiler()
    if cc is None:
        _warn_once(
            "cc",
            "no C compiler found (set CC or install cc/gcc): the NMPC solver runs interpreted (same results, slower)",
        )
        return None
    source = generate_source(functions)
    folder = Path(cache_dir) if cache_dir is not None else codegen_cache_dir()
    lib = folder / f"{prefix}_{library_key(source, cc)}.so"
    try:
        if not lib.is_file():
            _compile(source, lib, cc)
        return [ca.external(f.name(), str(lib)) for f in functions]
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        _warn_once(
            f"fail:{lib}",
            f"compiling {lib.name} failed ({first}): the NMPC solver runs interpreted (same results, slower)",
        )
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
