"""Step 3 of the kink detector (docs/kinks.md): the kinks of one analysis window.

Around the periodic ring of compartments, between consecutive significant compartments (at most
``max_bridge`` insignificant ones between them) the wrapped phase difference Delta [rad] is
taken. ``|Delta| <= flat_tolerance`` (in units of 2 pi/n) is continuous; runs of consecutive larger
steps spanning at most ``max_spread`` compartment widths are summed, and a run whose sum S lies
within ``jump_tolerance`` of m 2 pi/n, m != 0, is one kink of charge m at the
``|Delta|``-weighted centre of the run. A jump spread over two or three compartments is one
kink; a one-compartment outlier (+Delta then -Delta) sums to 0 and is none. These are the
"candidates"; step 4 (``kink_tracking``) keeps those that persist.
"""

from __future__ import annotations

import numpy as np

from .kink_parameters import KinkOptions
from .kink_phase import TWO_PI, wrap_phase


def _canonical_charge(m: int, period: int) -> int:
    """m modulo n in (-n/2, n/2]: jumps of m and m + n are the same change of cycle."""
    r = int(m) % period
    return r - period if r > period / 2 else r


def kinks_in_window(phase, valid, period, flat_tol, jump_tol, max_spread, max_bridge):
    """Kinks on one ring of compartments: (positions in compartment units, charges).

    ``phase`` (N_c,) [rad] counts only where ``valid``; ``flat_tol`` and ``jump_tol`` are in
    radians, ``max_spread`` and ``max_bridge`` in compartments.
    """
    n = phase.shape[0]
    idx = np.flatnonzero(valid)
    if idx.size < 2:
        return [], []
    step = TWO_PI / period
    nxt = np.roll(idx, -1)
    gap = np.mod(nxt - idx, n)
    gap[gap == 0] = n
    delta = wrap_phase(phase[nxt] - phase[idx])
    linked = gap <= max_bridge + 1
    flat = np.abs(delta) <= flat_tol
    is_step = linked & ~flat
    n_links = idx.size
    if is_step.all():
        return [], []  # no continuous stretch anywhere: no regions to separate
    # Start the scan just after a link that is not a step, so no run wraps around the list.
    first = int(np.flatnonzero(~is_step)[0]) + 1
    order = (np.arange(n_links) + first) % n_links
    positions, charges = [], []
    run: list[int] = []

    def close(run):
        if not run:
            return
        total = float(np.sum(delta[run]))
        span = int(np.sum(gap[run]))
        m = int(round(total / step))
        if m == 0 or span > max_spread or abs(total - m * step) > jump_tol:
            return
        m = _canonical_charge(m, period)
        if m == 0:
            return  # a full 2 pi winding: the same collision cycle on both sides
        # |Delta|-weighted centre of the run's link midpoints, in compartments from idx[run[0]].
        offsets = np.cumsum(np.concatenate([[0], gap[run][:-1]])) + 0.5 * gap[run]
        weights = np.abs(delta[run])
        centre = idx[run[0]] + float(np.sum(offsets * weights) / np.sum(weights))
        positions.append(centre + 0.5)
        charges.append(m)

    for k in order:
        if is_step[k]:
            run.append(int(k))
        else:
            close(run)
            run = []
    close(run)
    positions = [float(np.mod(p, n)) for p in positions]
    return positions, charges


def empty_candidates(n_windows: int):
    """No kink in any of ``n_windows`` windows: (positions, charges), one empty array each."""
    return ([np.zeros(0) for _ in range(n_windows)],
            [np.zeros(0, dtype=np.int64) for _ in range(n_windows)])


def find_candidates(phase, significant, compartment_width, options: KinkOptions):
    """Kinks of every window of ``phase`` (W, N_c) [rad]: (positions x [m], charges [-]).

    Each is a list of W arrays; ``compartment_width`` L_x/N_c [m] converts the positions.
    """
    candidates, charges = empty_candidates(phase.shape[0])
    step = TWO_PI / options.period
    for w in range(phase.shape[0]):
        pos, qs = kinks_in_window(phase[w], significant[w], options.period,
                                  options.flat_tolerance * step, options.jump_tolerance * step,
                                  options.max_spread, options.max_bridge)
        candidates[w] = np.asarray(pos, dtype=np.float64) * compartment_width
        charges[w] = np.asarray(qs, dtype=np.int64)
    return candidates, charges
