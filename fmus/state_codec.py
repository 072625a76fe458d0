"""Exact, safe (de)serialisation of FMU states (``fmi2SerializeFMUstate``).

The state is a tree of dicts/lists/tuples of floats, ints, bools, strings, ``None`` and
numpy arrays.  It is written as UTF-8 JSON: Python writes floats with ``repr`` (shortest
round-trip form), so every float64 comes back bit-identical; non-finite floats use JSON's
``NaN``/``Infinity`` extension; numpy arrays and tuples are tagged so their dtype, shape and
type survive.  Unlike pickle, decoding never executes code from the byte string.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

_ARRAY_TAG = "__ndarray__"
_TUPLE_TAG = "__tuple__"


def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return {_ARRAY_TAG: _encode(obj.tolist()), "dtype": obj.dtype.str, "shape": list(obj.shape)}
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, dict):
        out = {}
        for key, value in obj.items():
            if not isinstance(key, str):
                raise TypeError(f"FMU state keys must be strings, got {key!r}")
            out[key] = _encode(value)
        return out
    if isinstance(obj, tuple):
        return {_TUPLE_TAG: [_encode(v) for v in obj]}
    if isinstance(obj, list):
        return [_encode(v) for v in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"FMU state holds an unserialisable {type(obj).__name__}: {obj!r}")


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if _ARRAY_TAG in obj:
            data = _decode(obj[_ARRAY_TAG])
            return np.array(data, dtype=np.dtype(obj["dtype"])).reshape(obj["shape"])
        if _TUPLE_TAG in obj:
            return tuple(_decode(v) for v in obj[_TUPLE_TAG])
        return {key: _decode(value) for key, value in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


_IMMUTABLE = (float, int, str, bool, type(None))
_NUMERIC_KINDS = frozenset("biuf")


def copy_state(state: Any) -> Any:
    """A deep copy equal to a round trip through the codec (so a saved state never aliases live
    arrays): numpy scalars become Python scalars, arrays are copied with their dtype and shape,
    and anything the codec cannot serialise raises the same ``TypeError``.

    Fast path of ``_decode(_encode(state))`` (called on every fmi2GetFMUstate/SetFMUstate of
    the iterative master, so it is on the hot loop): plain scalars are shared (immutable), only
    containers and arrays are rebuilt.
    """
    t = type(state)
    if t in _IMMUTABLE:
        return state
    if t is dict:
        out = {}
        for key, value in state.items():
            if type(key) is not str:
                raise TypeError(f"FMU state keys must be strings, got {key!r}")
            out[key] = value if type(value) in _IMMUTABLE else copy_state(value)
        return out
    if t is list:
        return [v if type(v) in _IMMUTABLE else copy_state(v) for v in state]
    if t is tuple:
        return tuple(v if type(v) in _IMMUTABLE else copy_state(v) for v in state)
    if t is np.ndarray and state.dtype.kind in _NUMERIC_KINDS and state.dtype.byteorder in "=|":
        return state.copy()
    return _decode(_encode(state))


def state_to_bytes(state: Any) -> bytes:
    """Serialise an FMU state tree to bytes (bit-exact for float64)."""
    return json.dumps(_encode(state), allow_nan=True, separators=(",", ":")).encode("utf-8")


def state_from_bytes(data: bytes) -> Any:
    """Inverse of :func:`state_to_bytes`."""
    return _decode(json.loads(bytes(data).decode("utf-8")))
