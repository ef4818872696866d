"""Strict JSON for every file the library writes (tables, sidecars, trajectory metadata).

No bare NaN or Infinity (they are not JSON): non-finite floats become null, NumPy scalars and
arrays become Python numbers and lists, tuples lists, mapping keys strings, and any other object
its ``str``. Readers turn null back into NaN where they expect a float.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

import numpy as np

__all__ = ["dumps", "jsonable"]


def jsonable(value):
    """``value`` as plain, strict-JSON data (see the module docstring)."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    return str(value)


def dumps(value, **kwargs) -> str:
    """Strict JSON text of ``value`` (``json.dumps`` keywords pass through)."""
    return json.dumps(jsonable(value), allow_nan=False, **kwargs)
