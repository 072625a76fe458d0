"""Build the signal-input / cross-check toy FMUs (pythonfmu) once per test session."""

from __future__ import annotations

from pathlib import Path

from pythonfmu import FmuBuilder

HERE = Path(__file__).parent
TOYS = ("ToyIntegrator", "ToyOscillator", "ToyLag")
_BUILT: dict[str, Path] = {}


def build_signal_toys(dest: Path) -> dict[str, Path]:
    """Build every toy into ``dest`` (once per process); returns name -> .fmu path."""
    if not _BUILT:
        dest.mkdir(parents=True, exist_ok=True)
        for name in TOYS:
            _BUILT[name] = Path(FmuBuilder.build_FMU(HERE / f"{name}.py", dest=dest, canGetAndSetFMUstate=True))
    return dict(_BUILT)
