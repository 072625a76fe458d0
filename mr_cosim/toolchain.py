"""Where generated files go and which C compiler builds them (shared by the FMU builder, the
compiled stepping loop and the P-LUT cache)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

#: Environment variable that overrides the user cache folder.
CACHE_ENV = "MR_COSIM_CACHE"


def cache_dir(*parts: str) -> Path:
    """``$MR_COSIM_CACHE`` or the platform's user cache folder for mr-cosim (``platformdirs``:
    ``$XDG_CACHE_HOME/mr-cosim``, else ``~/.cache/mr-cosim`` on Linux), joined with ``parts``.
    Nothing is created."""
    env = os.environ.get(CACHE_ENV)
    if env:
        base = Path(env)
    else:
        from platformdirs import user_cache_path

        base = user_cache_path("mr-cosim", appauthor=False)
    return base.joinpath(*parts)


def find_c_compiler() -> str | None:
    """Full path of the C compiler: ``$CC`` when it is set (``None`` if it is not found: an explicit
    choice is not second-guessed), else the first of ``cc``, ``gcc``, ``clang`` on PATH."""
    cc = os.environ.get("CC")
    if cc:
        return shutil.which(cc)
    for candidate in ("cc", "gcc", "clang"):
        found = shutil.which(candidate)
        if found:
            return found
    return None


__all__ = ["CACHE_ENV", "cache_dir", "find_c_compiler"]
