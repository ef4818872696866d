"""Parameter studies: resumable sweeps over grids (``sweep``), adaptive refinement of band edges
(``adaptive_sweep``), reuse of runs between tables (``reuse``), and the table format they share
(``table``, ``csv_table``, ``values``, ``table_format``); runs are reduced on the fly
(``reduce``) and cut into engine batches (``batches``).
"""

from .adaptive import AdaptiveResult, adaptive_sweep, band_edges
from .sweep import SweepResult, period_bands, sweep

__all__ = ["AdaptiveResult", "SweepResult", "adaptive_sweep", "band_edges", "period_bands",
           "sweep"]
