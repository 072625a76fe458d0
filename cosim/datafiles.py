"""Data-file I/O for the shipped data (cosim/data/) and user-supplied files.

components/ never touches files; the loaders here turn files into the plain objects the
components accept.
"""
from __future__ import annotations

# --------------------------------------------------------------------- damper tables
# (damper engineer) JSON damper-table files, format "mr-cosim-damper-tables" version 1:
#   {"format", "format_version", "damper", "units", "sign_convention", "provenance"...,
#    "models": {model: {"model", "frequency_Hz", "current_A", "params": {name: [..]},
#                       "units", "status", "provenance", "fit_rmse_N" (fitted models)}}}
import json
import math
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

DAMPER_DATA_DIR: Path = Path(__file__).resolve().parent / "data"
#: Default damper data file (LORD RD-8041, thesis Appendix B; see components/damper_defaults.py).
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
    """Write a damper-table document (as built by ``components.damper_defaults``) as JSON."""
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
            f"{p}: field 'format_version' must be one of {DAMPER_FORMAT_VERSIONS}, "
            f"got {doc.get('format_version')!r}"
        )
    if not isinstance(doc.get("models"), dict) or not doc["models"]:
        raise ValueError(f"{p}: field 'models' must be a non-empty object")
    return doc


def damper_tables_from_doc(doc: Mapping[str, Any]) -> dict[str, Any]:
    """``{model: components.damper_table.DamperTable}`` from a loaded document (validated)."""
    from components.damper_table import DamperTable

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
    """Shipped default ``DamperTable`` of ``model`` (from ``cosim/data/damper_rd8041.json``)."""
    tables = _default_tables(str(Path(path).resolve()))
    if model not in tables:
        raise ValueError(f"model: {path} has tables for {sorted(tables)}, got {model!r}")
    return tables[model]


def default_mr_damper(model: str = "modNVEP", path: str | Path = DEFAULT_DAMPER_FILE,
                      **kwargs: Any) -> Any:
    """``components.mr_damper.MRDamper(model, default_damper_table(model), **kwargs)``."""
    from components.mr_damper import MRDamper

    return MRDamper(model, default_damper_table(model, path), **kwargs)
