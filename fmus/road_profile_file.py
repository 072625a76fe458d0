"""Distance-height road profile files (CSV or Parquet) for the RoadSource FMU.

CSV: a header row, ``#`` comment lines allowed anywhere (provenance), columns by name (default
``distance_m``, ``height_m``; SI: m).  Parquet: the same columns.  Problems raise
:class:`ProfileFileError` naming the file, the row (CSV: the line in the file) and the column.

``python -m mr_cosim.fmus.road_profile_file OUT.csv`` writes the shipped example profile (an ISO 8608
class C realisation of :class:`mr_cosim.components.road.profiles.ISO8608Profile`; synthetic, not a measurement).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from mr_cosim.components.road.profiles import ISO8608Profile, MeasuredProfile

#: Settings of the shipped example (mr_cosim/data/road_profile_iso8608_C.csv).
EXAMPLE = {"road_class": "C", "seed": 8608, "n_min_cpm": 0.01, "n_max_cpm": 5.0, "length_m": 120.0, "spacing_m": 0.05}


class ProfileFileError(ValueError):
    """A road profile file that cannot be used (the message names file, row and column)."""


def _lines(path: Path) -> list[tuple[int, str]]:
    out = []
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, start=1):
            text = line.strip()
            if text and not text.startswith("#"):
                out.append((number, text))
    return out


def read_road_profile(
    path: str | Path, distance_column: str = "distance_m", height_column: str = "height_m", height_scale: float = 1.0
) -> MeasuredProfile:
    """The profile of a CSV/Parquet file; heights multiplied by ``height_scale`` (e.g. 1e-3 for mm)."""
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise ProfileFileError(f"road profile file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        lines = _lines(path)
        if len(lines) < 3:
            raise ProfileFileError(f"{name}: expected a header row and at least two data rows")
        header = [c.strip().strip('"') for c in lines[0][1].split(",")]
        cols = []
        for col in (distance_column, height_column):
            if col not in header:
                raise ProfileFileError(f"{name}, line {lines[0][0]}: no column '{col}' (columns: {', '.join(header)})")
            cols.append(header.index(col))
        data = np.empty((len(lines) - 1, 2))
        for k, (number, text) in enumerate(lines[1:]):
            cells = [c.strip() for c in text.split(",")]
            for j, (col, idx) in enumerate(zip((distance_column, height_column), cols)):
                cell = cells[idx] if idx < len(cells) else ""
                try:
                    data[k, j] = float(cell)
                except ValueError:
                    raise ProfileFileError(f"{name}, line {number}, column '{col}': '{cell}' is not a number") from None
                if not math.isfinite(data[k, j]):
                    raise ProfileFileError(
                        f"{name}, line {number}, column '{col}': value is {cell}; expected a finite number"
                    )
        rows = [number for number, _ in lines[1:]]
        where = lambda i: f"line {rows[i]}"  # noqa: E731
    elif suffix in (".parquet", ".pq"):
        import pandas as pd

        try:
            frame = pd.read_parquet(path)
        except Exception as err:  # noqa: BLE001 - any unreadable file is reported in one line
            raise ProfileFileError(f"{name}: cannot read the file: {err}") from None
        for col in (distance_column, height_column):
            if col not in frame.columns:
                raise ProfileFileError(f"{name}: no column '{col}' (columns: {', '.join(map(str, frame.columns))})")
        data = frame[[distance_column, height_column]].to_numpy(dtype=float)
        where = lambda i: f"row {i + 1}"  # noqa: E731
        bad = np.argwhere(~np.isfinite(data))
        if len(bad):
            i, j = (int(x) for x in bad[0])
            raise ProfileFileError(
                f"{name}, {where(i)}, column '{(distance_column, height_column)[j]}': value is "
                f"{data[i, j]!r}; expected a finite number"
            )
        if len(data) < 2:
            raise ProfileFileError(f"{name}: expected at least two rows")
    else:
        raise ProfileFileError(f"{name}: unsupported file type '{suffix}'; expected .csv, .parquet or .pq")
    back = np.flatnonzero(np.diff(data[:, 0]) <= 0.0)
    if len(back):
        i = int(back[0]) + 1
        raise ProfileFileError(
            f"{name}, {where(i)}, column '{distance_column}': distance {data[i, 0]!r} m is not "
            f"after the previous row's {data[i - 1, 0]!r} m; expected strictly increasing distance"
        )
    return MeasuredProfile(data[:, 0], data[:, 1] * height_scale, provenance=str(path))


def write_road_profile(path: str | Path, distance_m: np.ndarray, height_m: np.ndarray, provenance: str) -> None:
    """CSV with ``#`` provenance lines, then ``distance_m,height_m`` at round-trip precision."""
    lines = [f"# {line}" for line in provenance.strip().splitlines()]
    lines.append("distance_m,height_m")
    lines += [
        f"{d!r},{z!r}" for d, z in zip(np.asarray(distance_m, float).tolist(), np.asarray(height_m, float).tolist())
    ]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_example_profile(path: str | Path) -> MeasuredProfile:
    """The shipped example: ISO 8608 class C (seed, band and sampling in :data:`EXAMPLE`)."""
    e = EXAMPLE
    iso = ISO8608Profile(road_class=e["road_class"], seed=e["seed"], n_min_cpm=e["n_min_cpm"], n_max_cpm=e["n_max_cpm"])
    d = np.round(np.arange(0.0, e["length_m"] + 0.5 * e["spacing_m"], e["spacing_m"]), 9)
    z = np.asarray(iso.height_at_distance(d), dtype=float)
    z = z - z[0]  # starts level with the static equilibrium (Z_r = 0)
    provenance = (
        f"Example road profile for mr-cosim: an ISO 8608 class {e['road_class']} realisation, NOT a measurement.\n"
        f"mr_cosim.components.road.profiles.ISO8608Profile(road_class='{e['road_class']}', seed={e['seed']}, "
        f"n_min_cpm={e['n_min_cpm']}, n_max_cpm={e['n_max_cpm']}, waviness=2), shifted so height(0) = 0,\n"
        f"sampled every {e['spacing_m']} m over {e['length_m']} m. Regenerate: python -m mr_cosim.fmus.road_profile_file OUT.csv\n"
        "Columns: distance along the track [m], road height positive up [m]."
    )
    write_road_profile(path, d, z, provenance)
    return MeasuredProfile(d, z, provenance)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="write the example ISO 8608 road profile file")
    parser.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    prof = write_example_profile(args.out)
    print(
        f"{args.out}: {len(prof.distance_m)} samples, {prof.end_m} m, height RMS {float(np.std(prof.height_m)):.4g} m"
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
