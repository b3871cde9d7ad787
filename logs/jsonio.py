"""Strict JSON (RFC 8259) for every JSON file and line the project writes.

Python's ``json`` writes ``NaN`` and ``Infinity`` by default, which strict readers (``jq``, browsers,
most other languages) refuse. Here a value that is not a finite number is written as ``null``, NumPy
scalars and arrays become numbers and lists, tuples lists and paths strings; anything else that JSON
cannot hold is a ``TypeError`` naming its type. Files are written to a temporary name and renamed, so a
reader never sees half a file.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path, PurePath
from typing import Any

import numpy as np


def strict(x: Any) -> Any:
    """``x`` as plain JSON data: non-finite floats → None, NumPy → Python, tuples → lists."""
    if isinstance(x, dict):
        return {str(k): strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [strict(v) for v in x]
    if isinstance(x, np.ndarray):
        return strict(x.tolist())
    if isinstance(x, np.generic):
        return strict(x.item())
    if isinstance(x, bool) or x is None or isinstance(x, (int, str)):
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, PurePath):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def dumps(payload: Any, indent: int | None = 2) -> str:
    """Strict JSON text of ``payload`` (see :func:`strict`)."""
    return json.dumps(strict(payload), indent=indent, allow_nan=False, ensure_ascii=False)


def write_json(path: str | os.PathLike[str], payload: Any, indent: int | None = 2) -> None:
    """Write ``payload`` as strict JSON to ``path`` via a temporary file and an atomic rename."""
    path = Path(path)
    text = dumps(payload, indent) + "\n"
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def loads_strict(text: str) -> Any:
    """Parse JSON, refusing ``NaN``/``Infinity`` (for tests and readers that want the RFC)."""
    def refuse(name: str) -> Any:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)
