"""Data-file I/O for the shipped data (mr_cosim/data/) and user-supplied files.

components/ never touches files; the loaders here turn files into the plain objects the
components accept.
"""

from __future__ import annotations

# --------------------------------------------------------------------- damper tables
# (damper engineer) JSON damper-table files, format "mr-cosim-damper-tables" version 1:
#   {"format", "format_version", "damper", "units", "sign_convention", "provenance"...,
#    "models": {model: {"model", "frequency_Hz", "current_A", "params": {name: [..]},
#                       "units", "status", "provenance", "fit_rmse_N" (fitted models)}}}
# The shipped default file is written by `cosim fit-damper --defaults --out
# mr_cosim/data/damper_rd8041.json` (components/identification/defaults_fit.py) and nothing else.
import json
import math
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from mr_cosim.toolchain import cache_dir  # (at import: an FMU's vendored package may be gone by call time)

DAMPER_DATA_DIR: Path = Path(__file__).resolve().parent / "data"
#: Default damper data file (LORD RD-8041, thesis Appendix B; derivation in
#: components/damper/defaults.py, fitted parts by components/identification/defaults_fit.py).
DEFAULT_DAMPER_FILE: Path = DAMPER_DATA_DIR / "damper_rd8041.json"
DAMPER_FORMAT = "mr-cosim-damper-tables"
DAMPER_FORMAT_VERSIONS = (1,)


def _json_safe(obj: Any, where: str = "document") -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"{where}: non-finite number {obj!r} cannot be written")
    if isinstance(obj, Mapping):
        return {str(k): _json_safe(v, f"{where}.{k}") for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    return obj


def save_damper_tables(path: str | Path, doc: Mapping[str, Any]) -> Path:
    """Write a damper-table document (as built by ``mr_cosim.components.identification.defaults_fit``) as JSON."""
    if doc.get("format") != DAMPER_FORMAT:
        raise ValueError(f"doc['format']: expected {DAMPER_FORMAT!r}, got {doc.get('format')!r}")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(_json_safe(doc), indent=1, allow_nan=False)
    out.write_text(text + "\n", encoding="utf-8")
    return out


def load_damper_tables(path: str | Path = DEFAULT_DAMPER_FILE) -> dict[str, Any]:
    """Read and check a damper-table JSON document; returns the raw dict.

    Raises ``ValueError`` naming the field on a wrong format/version or a missing model part.
    Use :func:`damper_tables_from_doc` to get ``DamperTable`` objects.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"damper table file not found: {p}") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{p}: not valid JSON ({exc})") from None
    if doc.get("format") != DAMPER_FORMAT:
        raise ValueError(f"{p}: field 'format' must be {DAMPER_FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("format_version") not in DAMPER_FORMAT_VERSIONS:
        raise ValueError(
            f"{p}: field 'format_version' must be one of {DAMPER_FORMAT_VERSIONS}, got {doc.get('format_version')!r}"
        )
    if not isinstance(doc.get("models"), dict) or not doc["models"]:
        raise ValueError(f"{p}: field 'models' must be a non-empty object")
    return doc


def damper_tables_from_doc(doc: Mapping[str, Any]) -> dict[str, Any]:
    """``{model: mr_cosim.components.damper.table.DamperTable}`` from a loaded document (validated)."""
    from mr_cosim.components.damper.table import DamperTable

    out = {}
    for name, part in doc["models"].items():
        table = DamperTable.from_dict(part)
        if table.model != name:
            raise ValueError(f"models.{name}: holds parameters of model {table.model!r}")
        out[name] = table
    return out


@lru_cache(maxsize=8)
def _default_tables(path: str) -> dict[str, Any]:
    return damper_tables_from_doc(load_damper_tables(path))


def default_damper_table(model: str = "modNVEP", path: str | Path = DEFAULT_DAMPER_FILE) -> Any:
    """Shipped default ``DamperTable`` of ``model`` (from ``mr_cosim/data/damper_rd8041.json``)."""
    tables = _default_tables(str(Path(path).resolve()))
    if model not in tables:
        raise ValueError(f"model: {path} has tables for {sorted(tables)}, got {model!r}")
    return tables[model]


def default_mr_damper(model: str = "modNVEP", path: str | Path = DEFAULT_DAMPER_FILE, **kwargs: Any) -> Any:
    """``mr_cosim.components.damper.mr_damper.MRDamper(model, default_damper_table(model), **kwargs)``."""
    from mr_cosim.components.damper.mr_damper import MRDamper

    return MRDamper(model, default_damper_table(model, path), **kwargs)


# --------------------------------------------------------------------- P-LUT tables
# (tyre-soil engineer) NumPy .npz P-LUT files, format "mr-cosim-plut" version 1:
#   arrays loads_N (nF,), slips (nS,), z_m (nF, nS), status (nF, nS) int8, residual_N (nF, nS)
#   and "meta": a JSON string {"format", "format_version", "soil": {Soil fields, SI},
#   "wheel": {Wheel fields}, "tol_N", "n_nodes", "pressure_form", grid sizes and ranges}.
PLUT_FORMAT = "mr-cosim-plut"
PLUT_FORMAT_VERSION = 1
_PLUT_ARRAYS = ("loads_N", "slips", "z_m", "status", "residual_N")


def save_plut(path: str | Path, table: Any) -> Path:
    """Write a ``mr_cosim.components.terrain.plut.PLUT`` as a versioned ``.npz`` (soil, wheel, tolerance, grid)."""
    import numpy as np

    for attr in ("metadata", "arrays"):
        if not callable(getattr(table, attr, None)):
            raise TypeError(
                f"table must be a mr_cosim.components.terrain.plut.PLUT (no {attr}()), got {type(table).__name__}"
            )
    meta = dict(table.metadata())
    meta["format"] = PLUT_FORMAT
    meta["format_version"] = PLUT_FORMAT_VERSION
    out = Path(path)
    if out.suffix != ".npz":
        out = out.with_suffix(out.suffix + ".npz") if out.suffix else out.with_suffix(".npz")
    out.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: np.asarray(v) for k, v in table.arrays().items()}
    np.savez_compressed(out, meta=np.array(json.dumps(_json_safe(meta, "meta"), allow_nan=False)), **arrays)
    return out


def load_plut(path: str | Path, expected_soil: Any = None, expected_wheel: Any = None) -> Any:
    """Read a P-LUT ``.npz`` written by :func:`save_plut`; returns a ``mr_cosim.components.terrain.plut.PLUT``.

    Args:
        path: the file.
        expected_soil: a ``mr_cosim.components.terrain.soil.Soil`` or a soil name; refuse a table made for another
            soil (all soil parameters must match for a ``Soil``).
        expected_wheel: a ``mr_cosim.components.terrain.soil.Wheel``; refuse a table made for another wheel.

    Raises ``ValueError`` naming the field on a wrong format/version, missing arrays, or a soil
    or wheel mismatch; ``FileNotFoundError`` if the file does not exist.
    """
    import numpy as np

    from mr_cosim.components.terrain.plut import PLUT
    from mr_cosim.components.terrain.soil import Soil, Wheel

    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"P-LUT file not found: {p}")
    try:
        with np.load(p, allow_pickle=False) as data:
            files = set(data.files)
            if "meta" not in files:
                raise ValueError(f"{p}: not a P-LUT file (no 'meta' entry)")
            meta = json.loads(str(data["meta"]))
            missing = [k for k in _PLUT_ARRAYS if k not in files]
            if missing:
                raise ValueError(f"{p}: P-LUT arrays missing: {missing}")
            arrays = {k: np.array(data[k]) for k in _PLUT_ARRAYS}
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"{p}: unreadable P-LUT file ({exc})") from None
    if meta.get("format") != PLUT_FORMAT:
        raise ValueError(f"{p}: meta.format: expected {PLUT_FORMAT!r}, got {meta.get('format')!r}")
    if meta.get("format_version") != PLUT_FORMAT_VERSION:
        raise ValueError(
            f"{p}: meta.format_version: expected {PLUT_FORMAT_VERSION}, got {meta.get('format_version')!r}; "
            "regenerate the table with mr_cosim.components.terrain.plut.generate_plut"
        )
    table = PLUT.from_parts(meta, arrays)
    if expected_soil is not None:
        if isinstance(expected_soil, str):
            if table.soil.name != expected_soil:
                raise ValueError(f"{p}: soil mismatch: table is for {table.soil.name!r}, expected {expected_soil!r}")
        elif isinstance(expected_soil, Soil):
            if table.soil != expected_soil:
                diff = sorted(k for k, v in expected_soil.to_dict().items() if table.soil.to_dict().get(k) != v)
                raise ValueError(
                    f"{p}: soil mismatch: table is for {table.soil.name!r}, expected {expected_soil.name!r} "
                    f"(differing fields: {diff})"
                )
        else:
            raise TypeError(f"expected_soil must be a Soil or a soil name, got {type(expected_soil).__name__}")
    if expected_wheel is not None:
        if not isinstance(expected_wheel, Wheel):
            raise TypeError(f"expected_wheel must be a Wheel, got {type(expected_wheel).__name__}")
        if table.wheel != expected_wheel:
            raise ValueError(f"{p}: wheel mismatch: table is for {table.wheel}, expected {expected_wheel}")
    return table


def plut_cache_dir() -> Path:
    """Directory for generated P-LUT files (:func:`mr_cosim.toolchain.cache_dir`)."""
    return cache_dir()


def cached_plut(
    soil: Any, wheel: Any = None, cache_dir: str | Path | None = None, progress: bool = True, **generate_kwargs: Any
) -> Any:
    """P-LUT for a soil on the default grid (the thesis grid plus sr = 1,
    ``mr_cosim.components.terrain.plut.DEFAULT_SLIPS``), loaded from the cache or generated once and saved.

    Args:
        soil: a ``mr_cosim.components.terrain.soil.Soil`` or a catalogue name.
        wheel: a ``mr_cosim.components.terrain.soil.Wheel`` (default the thesis wheel).
        cache_dir: where tables live (default :func:`plut_cache_dir`).
        progress: tqdm progress bar while generating.
        generate_kwargs: passed to ``mr_cosim.components.terrain.plut.generate_plut`` (e.g. ``tol_N``); they are
            part of the cache key.

    A cached file whose soil, wheel, tolerance, grid or model settings differ is regenerated.
    """
    import hashlib

    from mr_cosim.components.terrain.plut import DEFAULT_SLIPS, THESIS_LOADS_N, generate_plut
    from mr_cosim.components.terrain.soil import DEFAULT_WHEEL, Soil, Wheel, get_soil

    s = get_soil(soil) if isinstance(soil, str) else soil
    if not isinstance(s, Soil):
        raise TypeError(f"soil must be a Soil or a soil name, got {type(soil).__name__}")
    w = DEFAULT_WHEEL if wheel is None else wheel
    if not isinstance(w, Wheel):
        raise TypeError(f"wheel must be a Wheel, got {type(wheel).__name__}")
    # the resolved grid is part of the key, so a change of the default grid regenerates
    grid = {
        "loads_N": generate_kwargs.get("loads_N", THESIS_LOADS_N),
        "slips": generate_kwargs.get("slips", DEFAULT_SLIPS),
    }
    from mr_cosim.components.terrain.sinkage import ROOT_RULE

    key = json.dumps(
        {
            "soil": s.to_dict(),
            "wheel": w.to_dict(),
            "root_rule": ROOT_RULE,
            "grid": {k: hashlib.sha1(np.asarray(v, dtype=float).tobytes()).hexdigest() for k, v in grid.items()},
            "kw": {
                k: (list(map(float, v)) if hasattr(v, "__len__") else v) for k, v in sorted(generate_kwargs.items())
            },
        },
        sort_keys=True,
        default=str,
    )
    digest = hashlib.sha1(key.encode()).hexdigest()[:12]
    path = Path(cache_dir) if cache_dir is not None else plut_cache_dir()
    f = path / f"plut_{s.name}_v{PLUT_FORMAT_VERSION}_{digest}.npz"
    if f.exists():
        try:
            return load_plut(f, expected_soil=s, expected_wheel=w)
        except ValueError:
            pass  # stale or foreign file under our name: regenerate
    table = generate_plut(s, w, progress=progress, **generate_kwargs)
    save_plut(f, table)
    return table
