"""The output directory of a run: checked before any FMU loads, locked for the run, and every
result file written to a temporary name and renamed into place (``os.replace``, atomic on one
file system), so a reader never sees a half-written file and a crash leaves the old one."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

try:  # POSIX: an advisory lock the kernel releases when the process dies (no stale locks)
    import fcntl
except ImportError:  # pragma: no cover - Windows: exclusive creation of the lock file instead
    fcntl = None  # type: ignore[assignment]

LOCK_NAME = ".cosim.lock"


class OutputDirError(Exception):
    """The output directory cannot be used (CLI exit code 2, one line)."""

    exit_code = 2


class OutputLock:
    """Exclusive use of an output directory by one run; release with :meth:`release` (or ``with``)."""

    def __init__(self, directory: Path, fd: int, path: Path, created: bool = False):
        self.directory, self._fd, self.path = directory, fd, path
        #: the directory did not exist before: removed again on release if nothing was written
        self.created = created

    def release(self) -> None:
        if self._fd < 0:
            return
        with contextlib.suppress(OSError):
            os.unlink(self.path)
        if fcntl is not None:
            with contextlib.suppress(OSError):
                fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)
        self._fd = -1
        if self.created:  # (a run refused before writing anything leaves no empty folder behind)
            with contextlib.suppress(OSError):
                self.directory.rmdir()

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _who(path: Path) -> str:
    try:
        text = path.read_text(encoding="utf-8").strip()
    except OSError:
        return ""
    return f" ({text})" if text else ""


def claim_output_dir(directory: str | Path) -> OutputLock:
    """Create ``directory`` if needed, check that files can be written there and lock it.

    Raises :class:`OutputDirError` naming the directory and the reason: a file is in the way,
    no permission, or another run holds the lock."""
    out = Path(directory)
    if out.exists() and not out.is_dir():
        raise OutputDirError(
            f"output directory {out}: exists and is not a directory; expected a directory "
            "(or a path that does not exist yet)"
        )
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputDirError(f"output directory {out}: cannot create it: {err.strerror or err}") from None
    try:  # the real test of writability (os.access ignores ACLs, read-only mounts, quotas)
        fd, probe = tempfile.mkstemp(prefix=".cosim-probe-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputDirError(f"output directory {out}: not writable: {err.strerror or err}") from None
    lock = out / LOCK_NAME
    stamp = f"pid {os.getpid()} on {socket.gethostname()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}"
    if fcntl is not None:
        for _attempt in range(10):
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                raise OutputDirError(
                    f"output directory {out}: another run is writing there{_who(lock)}; "
                    "wait for it to finish or choose another --out"
                ) from None
            try:  # the holder unlinks the file on release: make sure ours is still the file at that path
                same = os.fstat(fd).st_ino == os.stat(lock).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.write(fd, stamp.encode())
                return OutputLock(out, fd, lock, created)
            os.close(fd)
        raise OutputDirError(f"output directory {out}: cannot take the lock {lock}")
    try:  # pragma: no cover - non-POSIX fallback
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:  # pragma: no cover
        raise OutputDirError(
            f"output directory {out}: another run is writing there{_who(lock)} "
            f"(if not, delete {lock}); choose another --out"
        ) from None
    os.write(fd, stamp.encode())  # pragma: no cover
    return OutputLock(out, fd, lock, created)  # pragma: no cover


def temporary_name(path: Path) -> Path:
    """Where ``path`` is written before it is renamed into place (same directory)."""
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it to ``path``, else delete it."""
    path = Path(path)
    tmp = temporary_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def replace_directory(new: Path, target: Path) -> None:
    """Put the finished directory ``new`` at ``target`` (the previous one is removed after)."""
    old = None
    if target.exists():
        old = target.with_name(f".{target.name}.old-{os.getpid()}")
        os.replace(target, old)
    os.replace(new, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
