"""JSON output that is always valid JSON: NaN and infinities become ``null``.

``json.dumps`` writes bare ``NaN`` and ``Infinity`` by default, which no strict JSON reader
accepts; every JSON file the toolkit writes goes through :func:`dumps`.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["jsonable", "dumps", "write_json"]


def jsonable(obj):
    """``obj`` as plain JSON types: numpy scalars and arrays to Python, tuples to lists,
    non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def dumps(obj, indent=2) -> str:
    """Strict JSON text of ``obj`` (see :func:`jsonable`)."""
    import json

    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)


def write_json(path, obj, indent=2):
    """Write :func:`dumps` of ``obj`` and a newline to ``path`` (UTF-8)."""
    Path(path).write_text(dumps(obj, indent) + "\n", encoding="utf-8")
