"""Build the toy FMUs (pythonfmu) once per test session."""

from __future__ import annotations

from pathlib import Path

from pythonfmu import FmuBuilder

HERE = Path(__file__).parent
TOYS = ("ToyMass", "ToySpring", "ToyController", "ToyRelay", "ToyHeater", "ToyFaulty")
_BUILT: dict[str, Path] = {}


def build_toys(dest: Path) -> dict[str, Path]:
    """Build every toy FMU into ``dest`` (once per process); returns name -> .fmu path."""
    if not _BUILT:
        dest.mkdir(parents=True, exist_ok=True)
        for name in TOYS:
            _BUILT[name] = Path(FmuBuilder.build_FMU(HERE / f"{name}.py", dest=dest, canGetAndSetFMUstate=True))
    return dict(_BUILT)


#: toys of the master's edge-case tests (built only by them)
EDGE_TOYS = ("ToyMass2", "ToyText", "ToyStair", "ToyBall")


def build_edge_toys(dest: Path) -> dict[str, Path]:
    """Build the edge-case toys (and the common ones) into ``dest``; returns name -> .fmu path."""
    out = build_toys(dest)
    for name in EDGE_TOYS:
        if name not in _BUILT:
            _BUILT[name] = Path(FmuBuilder.build_FMU(HERE / f"{name}.py", dest=dest, canGetAndSetFMUstate=True))
        out[name] = _BUILT[name]
    return out
