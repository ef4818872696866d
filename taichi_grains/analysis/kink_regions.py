"""Regions of one collision cycle (the paper's regions I and II, Fig. 1) from a kink analysis.

In a period-n state the parts of the layer that collide in different drive cycles have f_d/n
phases 2 pi/n apart (docs/kinks.md). ``region_labels`` numbers each compartment by its cycle
relative to the majority of the layer.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .kink_phase import TWO_PI

if TYPE_CHECKING:
    from .kink_result import KinkResult


def region_labels(result: KinkResult, time: float) -> np.ndarray:
    """Collision cycle of each compartment at ``time`` [s], relative to the majority.

    Label k in 0..n-1 means the compartment's f_d/n phase lags the majority's by k 2 pi/n, i.e.
    it collides k drive cycles later (modulo n); -1 marks a compartment with no significant
    phase. Uses the window nearest to ``time``. In the paper's Fig. 1 the majority is region I
    (label 0) and region II has label 1 or 2.
    """
    w = result.window_index(time)
    phi = result.phase[w]
    n = result.period
    labels = np.full(phi.shape, -1, dtype=np.int64)
    ok = np.isfinite(phi)
    if not ok.any():
        return labels
    # The n-fold circular mean puts every region on one reference level.
    ref = np.angle(np.mean(np.exp(1j * n * phi[ok]))) / n
    level = np.mod(np.round(-(phi[ok] - ref) / (TWO_PI / n)), n).astype(np.int64)
    majority = int(np.argmax(np.bincount(level, minlength=n)))
    labels[ok] = np.mod(level - majority, n)
    return labels
