"""The constants of the sweep table format: version, kind tags, the columns that are timings.

Shared by ``studies/table.py`` (the ``.npz`` and the point files) and ``studies/csv_table.py``.
"""

from __future__ import annotations

from ..errors import ConfigError
from ..io.format import SWEEP_KIND, TRAJECTORY_KIND

__all__ = ["EXPECTED_TABLE", "FORMAT_VERSION", "READABLE_VERSIONS", "STALE_TMP_SECONDS",
           "SWEEP_KIND", "TIMING_COLUMNS", "TRAJECTORY_KIND", "MissingTable"]

# Version 2: the ``kind`` tag and strict JSON (null for non-finite floats). Version 1 tables
# (no tag, bare NaN in rows_json) are still read.
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)


STALE_TMP_SECONDS = 600.0
"""Age [s] after which a ``.tmp-*.npz``/``.csv`` next to the stem counts as left by a killed
write and is removed when a sweep starts."""

# Columns that depend on the machine and the batching, not on the physics: excluded when two
# sweeps are compared for equality.
TIMING_COLUMNS = ("wall_seconds",)


# ----------------------------------------------------------------------------- results


class MissingTable(ConfigError, FileNotFoundError):
    """No sweep table at the path (a ``ConfigError`` that is also a ``FileNotFoundError``)."""

EXPECTED_TABLE = f"a sweep table written by tg.sweep (an .npz with kind {SWEEP_KIND!r})"
