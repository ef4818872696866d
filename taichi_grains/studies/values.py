"""Grid values of a sweep: checked, encoded to JSON and back, and shown in the table.

A grid maps ``SimulationConfig`` field names to 1-D lists of values: numbers, strings, None,
bools, or law objects (restitution laws, ``CoulombFriction``), which are stored as their dicts.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping

import numpy as np

from ..config import SimulationConfig
from ..errors import ConfigError
from ..laws import LAW_CLASSES, law_from_dict, law_to_dict

CONFIG_FIELDS = tuple(f.name for f in dataclasses.fields(SimulationConfig))


def row_from_json(row: Mapping) -> dict:
    """A table row as stored (null for a non-finite float) -> with NaN. No row column holds a
    legitimate None (a None grid value is shown as "")."""
    return {k: (math.nan if v is None else v) for k, v in row.items()}

def python_scalar(value):
    """NumPy scalars (np.int64, np.float32, np.bool_, np.str_) as the Python type."""
    if isinstance(value, np.generic):
        return value.item()
    return value

def encode_value(value):
    """JSON form of a grid value (numbers, strings, None, bools, law objects)."""
    if type(value).__name__ in LAW_CLASSES:
        return {"law": law_to_dict(value)}
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ConfigError(f"grid value {value!r} ({type(value).__name__}) cannot be swept: use"
                      " numbers, strings, None or law objects (restitution laws,"
                      " CoulombFriction).")

def decode_value(value):
    if isinstance(value, dict) and "law" in value:
        return law_from_dict(value["law"])
    return value

def column_value(value):
    """What a grid value looks like in the table: numbers as numbers, laws as text."""
    if type(value).__name__ in LAW_CLASSES:
        return value.describe()
    return "" if value is None else value

def grid_values(key: str, values) -> list:
    """A 1-D array-like (list, tuple, range, NumPy array, ...) as a list of Python values."""
    shape = None
    # Strings are not lists of letters; sets and mappings have no order to index points by.
    if not isinstance(values, (str, bytes, Mapping, set, frozenset)):
        try:
            if not isinstance(values, np.ndarray):
                values = list(values)
            shape = np.shape(np.array(values, dtype=object))
        except (TypeError, ValueError):  # not iterable
            shape = None
    if shape is None or len(shape) == 0:
        raise ConfigError(f"sweep grid {key}={values!r} is invalid: give a list of values"
                          f" (a 1-D list, tuple, range or NumPy array), e.g. {key}=[...].")
    if len(shape) != 1:
        raise ConfigError(f"sweep grid {key} has shape {tuple(shape)}: give a 1-D list of values"
                          " (flatten it, or sweep each axis as its own grid key).")
    return [python_scalar(v) for v in values]

def check_grid(base: SimulationConfig, grid: Mapping) -> dict:
    if not isinstance(base, SimulationConfig):
        raise ConfigError(f"base_config = {base!r} is invalid: it must be a SimulationConfig.")
    if not grid:
        raise ConfigError("sweep() got no grid: give at least one SimulationConfig field with a"
                          " list of values, e.g. gamma=[10.0, 20.0].")
    checked = {}
    for key, values in grid.items():
        if key not in CONFIG_FIELDS:
            raise ConfigError(f"sweep grid key {key!r} is not a SimulationConfig field: use one"
                              f" of {list(CONFIG_FIELDS)}.")
        values = grid_values(key, values)
        if not values:
            raise ConfigError(f"sweep grid {key}=[] is empty: give at least one value.")
        encoded = [json.dumps(encode_value(v), sort_keys=True) for v in values]
        if len(set(encoded)) != len(encoded):
            raise ConfigError(f"sweep grid {key} has repeated values {values!r}: give each once.")
        checked[key] = values
    return checked

def point_values(grid: Mapping, index: int) -> dict:
    sizes = [len(v) for v in grid.values()]
    values = {}
    for (key, vals), place in zip(grid.items(), np.unravel_index(index, sizes)):
        values[key] = decode_value(vals[int(place)])
    return values
