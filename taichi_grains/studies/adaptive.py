"""Adaptive sweeps: find where the period class changes along one axis instead of gridding it.

``adaptive_sweep(base, out, along="gamma", lo=5.0, hi=40.0, resolution=2.5, frequency=[...])``
treats every combination of the other keys (``frequency=[30.0, 50.0]``, ...) as one *line* along
``along`` and, per line:

1. runs a **coarse grid**: the lattice points ``lo + k * resolution`` with k = 0, m, 2m, ... and
   the last point ``hi`` (m = coarse_step / resolution);
2. **bisects** every pair of neighbouring finished points whose classes differ: the lattice point
   halfway between them (k = (a + b) // 2) runs next, until every pair of neighbours of different
   classes is one ``resolution`` apart. An edge inside a coarse interval of m lattice steps costs
   at most ceil(log2 m) runs, so a line with E class changes, all seen by the coarse grid, costs
   about ceil(K / m) + 1 + E * ceil(log2 m) runs (K + 1 lattice points), plus the flicker seeds;
3. where the class **flickers**, runs ``flicker_seeds`` at the point and uses the majority class
   (ties: the class of the earliest seed among the tied ones, ``seeds`` before
   ``flicker_seeds``). A point flickers when (a) both lattice neighbours are finished and its class
   differs from both (an isolated point at the finest resolution), or (b) it sits at a class change
   inside a coarse interval whose refined class sequence is not monotone (a class comes back after
   another one, e.g. 1 2 1 3: only possible with three or more classes). Majority classes can open
   new brackets; steps 2-3 repeat until nothing is left to run.

``strategy="continuation"`` (the default) changes steps 1-2: the coarse grid is only the two
range ends and the middle (``coarse_step=None``: ceil(K / 2) lattice steps); a bracket of
neighbouring finished points of different classes is bisected only while it is wider than
``2 * w + 1`` lattice steps (w = tolerance / resolution; tolerance: one ``resolution`` by
default, so brackets of up to 3 steps are final), and ``band_edges`` reports the bracket's
middle lattice point (``lower_edge``/``upper_edge``), within ``lower_error``/``upper_error`` <=
tolerance of the lattice's edge as long as the class changes once inside the bracket; and every
band of a non-background class on a neighbouring line (one value away in one line key: the next
value up or down for a numeric key, whatever the order of its list; the next list position for
any other key) is looked for: shifted as it moved from the line beyond (shifts up to half a
coarse interval), interpolated when both sides have it, and every unrun lattice point of the
prediction is run (role ``"hint"``) unless a finished point within the tolerance already has
that class.
Replayed on the full-grid Fig. 3 tables (``benchmarks/adaptive_vs_grid.py``, no flicker
seeds): stated model 38 / 105 runs (0.36), closure 39 / 105 (0.37), all 14 / 14 period-2/3
edges within one grid step each; the issue's 1/3 (35 runs) is NOT met. Known gap: a narrow band
missed by every coarse point and moving by 1-2 lattice steps per line is lost. Only flicker
rule (a) applies to continuation.
``strategy="staggered"`` is continuation with the upper range end left out of the coarse grid
on the lines of odd parity (sum of their value ranks along the neighbour axes), run later
(role ``"end"``) where the line's highest finished point is not of the background class (a
band reaches it, so its upper edge needs a point above), where a neighbour's upper end has
another class than the line's highest finished point, or where no neighbour has run it; and
with a band on both sides of a line interpolated only (not also extrapolated). Where the upper
end is left out, the stretch above the highest finished point is taken to be background; a
band reaching it would be reported by ``band_edges`` as an open bracket up to the range end
(its middle, with the error to either end). Replayed: stated 35 / 105 (0.33), closure 37 / 105
(0.35), 14 / 14 each, so it is NOT the default: the rule that keeps a middle band's upper edge
bracketed costs the closure table 2 runs; without it (34 / 35 runs) a band through the middle
point of a line without the upper end was reported as reaching the range end.
``neighbour_keys=`` names the line keys whose neighbours the hints follow (default: all).
``strategy="bisect"`` is the algorithm above, unchanged.

The class of a run is its ``period`` (``classify_period``), 0 where the run failed (status != 0);
with ``classes=(2, 3)`` only those periods are told apart and every other outcome is one class,
-1 ("other"), so only the edges of the period-2 and period-3 regions are refined.

Every point is on the lattice, so its values equal the full grid's (``lo + k * resolution``, the
form ``scenes/fig3_stability_diagram.py`` uses) and the results compare point by point with a
``tg.sweep`` over the same lattice.

Runs happen in **rounds**: a round holds all points the finished ones call for, on all lines
together, cut into batches of at most ``batch_size`` systems per engine, of nearly equal size
(as ``tg.sweep`` does), so every core has work. The rounds are a deterministic function of the
finished points: the schedule is replayed from round 0 on the stored results, and the first
round with missing points is the one that runs. A killed and restarted adaptive sweep
therefore runs exactly the points an uninterrupted one would have, loses none and recomputes
none.

Output is a ``tg.sweep`` table (``taichi_grains.sweep.SWEEP_KIND``; ``<out>.npz``, ``<out>.csv``,
``<out>.points/``, ``<out>.lock``, strict JSON, atomic rewrites after every batch) of the full
lattice grid ``{line keys..., along: lattice, "seed": seeds + flicker_seeds}`` that holds only the
runs the refinement asked for: ``tg.SweepResult.load`` reads it, ``SweepResult.series``/``config``
work by point index. The adaptive options are stored in the table's options (``"adaptive"``), so
``tg.sweep`` refuses to resume into an adaptive table and ``adaptive_sweep`` into a full-grid one.
Rows carry two extra columns: ``adaptive_round`` (the round that ran the point) and
``adaptive_role``: ``"coarse"`` (step 1), ``"refine"`` (a bisection midpoint), ``"hint"`` (a
neighbouring line's band looked for), ``"end"`` (the deferred upper range end of a staggered
line) or ``"flicker"`` (an extra seed).

``band_edges(result, "frequency", period=3)`` gives, per line, the lowest and highest ``along``
value whose majority class is ``period``, the brackets around them, the reported edges with
their errors and the runs the line used.

This module imports no Taichi (the default runner, ``sweep.run_batch``, imports it when it runs).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections import Counter
from collections.abc import Callable, Mapping, Sequence

from ..config import SimulationConfig
from ..errors import ConfigError
from ..jsonutil import dumps
from ..progress import progress_bar
from .batches import default_batch_size, geometry_batches, run_batches
from .reduce import run_batch
from .table import (
    SweepResult,
    meta_hash,
    resumed_rows,
    table_lock,
    table_meta,
    table_stem,
    write_series,
    write_tables,
)
from .values import check_grid, column_value, point_values, python_scalar

__all__ = ["ADAPTIVE_VERSION", "DEFAULT_COARSE_FACTOR", "AdaptiveResult", "adaptive_sweep",
           "band_edges", "grid_runs"]

ADAPTIVE_VERSION = 3
"""Version of the refinement rules, stored with the table: a change of the rules changes the
points a sweep asks for, so a table of another version is not resumed. 3: neighbouring lines
by ascending value of a numeric line key (2: by list position); staggered runs the upper end
under a non-background class, with role "end" (2: "hint")."""

DEFAULT_COARSE_FACTOR = 2
"""Default ``coarse_step`` in units of ``resolution``: every band at least two lattice points wide
holds a coarse point, so it is found. Replayed on a table with the classes of the committed Fig. 3
(``benchmarks/adaptive_vs_grid.py --synthetic``; period-3 bands 1-3 points wide), 2 found every
band of two or more points with 0.63 of the grid's runs; 3 and more missed the 2-point tripling
bands at 70 and 80 Hz. No coarse step met the issue's target there (same edges with <= 1/3 of the
runs): single-point bands are only seen by running every point. Used by ``strategy="bisect"``
only; continuation and staggered default to the range ends and middle (coarse_step None)."""

STRATEGIES = ("continuation", "staggered", "bisect")
"""``strategy=`` values: continuation (the default), staggered (continuation with the upper
range end dropped from the coarse grid of every other line) or plain per-line bisection."""

CONTINUED = ("staggered", "continuation")
"""The strategies that continue bands from line to line (hints, tolerance)."""

OTHER = -1
"""Class of every run whose period is not in ``classes=`` (when that option is given)."""

_FIELDS = tuple(f.name for f in dataclasses.fields(SimulationConfig))


# ----------------------------------------------------------------------------- the plan
@dataclasses.dataclass(frozen=True)
class _Plan:
    """What the refinement needs to know, and the point numbering of the full lattice grid."""

    along: str
    lattice: tuple            # along values, lattice point k -> lo + k * resolution
    step: int                 # coarse step in lattice points (m)
    seeds: tuple              # primary seeds (run at every point)
    flicker_seeds: tuple      # extra seeds at flickering points
    classes: tuple | None     # periods told apart (None: all)
    n_lines: int
    strategy: str = "bisect"  # one of STRATEGIES
    slack: int = 0            # edge tolerance in lattice steps (w)
    line_shape: tuple = ()    # values per line key (the lines are their product, last fastest)
    neighbour_axes: tuple | None = None  # line-key axes the hints follow (None: all)
    line_orders: tuple | None = None  # per line key: list positions by ascending value (None:
    #                                   list order for every key)

    @property
    def n_k(self) -> int:
        return len(self.lattice)

    @property
    def all_seeds(self) -> tuple:
        return self.seeds + self.flicker_seeds

    @property
    def final_width(self) -> int:
        """Widest bracket (lattice steps) that needs no run: its middle is within ``slack``."""
        return 2 * self.slack + 1

    def index(self, line: int, k: int, s: int) -> int:
        """Cartesian index (line keys, then along, then seed; last fastest) of a run."""
        return (line * self.n_k + k) * len(self.all_seeds) + s

    def split(self, index: int) -> tuple[int, int, int]:
        """``(line, k, seed position)`` of a cartesian index."""
        ns = len(self.all_seeds)
        line, rest = divmod(index, self.n_k * ns)
        k, s = divmod(rest, ns)
        return line, k, s

    @property
    def axes(self) -> tuple:
        """Indices of the line keys along which bands are continued."""
        if self.neighbour_axes is None:
            return tuple(range(len(self.line_shape)))
        return self.neighbour_axes

    def _order(self, axis: int) -> tuple:
        """List positions of line key ``axis`` by rank (ascending value for a numeric key)."""
        if self.line_orders is None:
            return tuple(range(self.line_shape[axis]))
        return self.line_orders[axis]

    def ranks(self, line: int) -> tuple:
        """Rank of ``line``'s value along every line key (its list position for a key that is
        not numeric)."""
        position = _unravel(line, self.line_shape)
        return tuple(self._order(a).index(p) for a, p in enumerate(position))

    def coarse(self, line: int | None = None) -> list[int]:
        """The coarse lattice points (of ``line``: staggered drops the upper range end on the
        lines of odd parity, the sum of their ranks along the neighbour axes)."""
        last = self.n_k - 1
        ks = list(range(0, last + 1, self.step))
        if ks[-1] != last:
            ks.append(last)
        if (self.strategy == "staggered" and line is not None and self.axes and len(ks) > 2
                and sum(self.ranks(line)[a] for a in self.axes) % 2):
            ks.pop()
        return ks

    def neighbours(self, line: int) -> list[tuple[int, int | None]]:
        """``(neighbour, next one beyond it)`` for every line one value away in one line key
        (the others equal): the lines along which edges are continued. None: no line beyond.
        "One value away" is by ascending value for a numeric line key (whatever the order of
        its list) and by list position for any other key."""
        if not self.line_shape:
            return []
        position = list(_unravel(line, self.line_shape))
        out = []
        for axis, size in enumerate(self.line_shape):
            if axis not in self.axes:
                continue
            order = self._order(axis)
            rank = order.index(position[axis])
            for d in (-1, 1):
                near, far = rank + d, rank + 2 * d
                if not 0 <= near < size:
                    continue
                out.append((_ravel(position, axis, order[near], self.line_shape),
                            _ravel(position, axis, order[far], self.line_shape)
                            if 0 <= far < size else None))
        return out

    def label(self, row: Mapping) -> int:
        """Class of one run: its period, 0 if it failed, ``OTHER`` if not in ``classes``."""
        period = int(row["period"]) if int(row.get("status", 0)) == 0 else 0
        if self.classes is not None and period not in self.classes:
            return OTHER
        return period


def _unravel(line: int, shape: tuple) -> tuple:
    position = []
    for size in reversed(shape):
        line, p = divmod(line, size)
        position.append(p)
    return tuple(reversed(position))


def _ravel(position: Sequence[int], axis: int, value: int, shape: tuple) -> int:
    line = 0
    for a, size in enumerate(shape):
        line = line * size + (value if a == axis else position[a])
    return line


def _majority(votes: Sequence[int]) -> int:
    """Most frequent class of ``votes`` (in seed order); ties go to the earliest seed's class."""
    counts = Counter(votes)
    best = max(counts.values())
    return next(v for v in votes if counts[v] == best)


def _classes_of(state: Mapping[int, Mapping[int, int]]) -> dict[int, int]:
    """Lattice point k -> majority class of its finished runs."""
    return {k: _majority([state[k][s] for s in sorted(state[k])]) for k in sorted(state)}


def _splits(plan: _Plan, cls: Mapping[int, int]) -> set[int]:
    """Midpoints of the brackets still too wide: neighbouring finished points of different
    classes more than ``final_width`` lattice steps apart."""
    ks = sorted(cls)
    return {(a + b) // 2 for a, b in zip(ks, ks[1:])
            if cls[a] != cls[b] and b - a > plan.final_width}


def _flicker_runs(plan: _Plan, state, cls, mids) -> list[tuple]:
    """Flicker seeds still missing at the flickering points of one line (module docstring)."""
    if not plan.flicker_seeds:
        return []
    ks = sorted(cls)
    flicker = set()
    # (a) isolated at the finest resolution: both lattice neighbours finished, both differ.
    for k in ks:
        if k - 1 in cls and k + 1 in cls and cls[k - 1] != cls[k] != cls[k + 1]:
            flicker.add(k)
    # (b) a non-monotone class sequence inside a coarse interval whose bisection is done.
    # Continuation's coarse intervals span whole bands by design, so only (a) applies there.
    coarse = plan.coarse() if plan.strategy == "bisect" else []
    for lo_k, hi_k in zip(coarse, coarse[1:]):
        if any(lo_k < m < hi_k for m in mids):
            continue
        inside = [k for k in ks if lo_k <= k <= hi_k]
        runs = [cls[k] for i, k in enumerate(inside) if i == 0 or cls[k] != cls[inside[i - 1]]]
        if len(set(runs)) < len(runs):
            for a, b in zip(inside, inside[1:]):
                if cls[a] != cls[b]:
                    flicker.update((a, b))
    n_primary = len(plan.seeds)
    new = []
    for k in sorted(flicker):
        missing = [s for s in range(n_primary, len(plan.all_seeds)) if s not in state[k]]
        new += [(k, s, "flicker") for s in missing]
    return new


def _line_decision(plan: _Plan, state: Mapping[int, Mapping[int, int]],
                   hints: Sequence[int] = (), ends: Sequence[int] = ()) -> list[tuple]:
    """Next runs of one line: ``[(k, seed position, role), ...]``.

    ``state`` maps lattice point k -> {seed position: class} of its finished runs (every point in
    it has all primary seeds); ``hints`` are the points the neighbouring lines ask for, ``ends``
    the deferred upper range end of a staggered line (role ``"end"``, also when a hint asks for
    it too).
    """
    cls = _classes_of(state)
    mids = _splits(plan, cls)
    n_primary = len(plan.seeds)
    ends = set(ends) - mids - set(cls)
    new = [(m, s, "refine") for m in sorted(mids) for s in range(n_primary)]
    new += [(k, s, "hint") for k in sorted(set(hints) - mids - ends - set(cls))
            for s in range(n_primary)]
    new += [(k, s, "end") for k in sorted(ends) for s in range(n_primary)]
    return new + _flicker_runs(plan, state, cls, mids)


def _bands(cls: Mapping[int, int]) -> list[tuple[int, int, int]]:
    """Maximal runs ``(class, first k, last k)`` of equal class among a line's finished points."""
    out = []
    for k in sorted(cls):
        if out and out[-1][0] == cls[k]:
            out[-1] = (cls[k], out[-1][1], k)
        else:
            out.append((cls[k], k, k))
    return out


def _background(classes: Sequence[Mapping[int, int]]) -> int | None:
    """The most common class over all finished points (ties: the smallest class): the class
    the bands are cut out of, which is not continued from line to line."""
    counts = Counter(c for cls in classes for c in cls.values())
    if not counts:
        return None
    best = max(counts.values())
    return min(c for c, n in counts.items() if n == best)


def _nearest_band(bands, c: int, lo: int, hi: int):
    """The band of class ``c`` in ``bands`` whose centre is nearest to ``(lo + hi) / 2``."""
    same = [b for b in bands if b[0] == c]
    if not same:
        return None
    return min(same, key=lambda b: (abs(b[1] + b[2] - lo - hi), b[1]))


def _predictions(plan: _Plan, line: int, bands: Sequence) -> list[tuple[int, float, float]]:
    """Where the neighbouring lines' bands should lie on ``line``: ``(class, lo, hi)`` in
    lattice units. A band of a neighbour moves as it moved from the line beyond (same shift
    per line, edge by edge), or stays where it is without one; a band on both sides is also
    interpolated between them."""
    out = []
    near = plan.neighbours(line)
    if plan.strategy == "staggered":
        return _predictions_staggered(plan, line, bands, near)
    for neighbour, beyond in near:
        for c, lo, hi in bands[neighbour]:
            far = _nearest_band(bands[beyond], c, lo, hi) if beyond is not None else None
            if far is not None and max(abs(lo - far[1]), abs(hi - far[2])) <= _max_shift(plan):
                out.append((c, 2 * lo - far[1], 2 * hi - far[2]))
            else:
                out.append((c, lo, hi))
    for i, (below, _) in enumerate(near):
        for above, _ in near[i + 1:]:
            if _opposite(plan, line, below, above):
                for c, lo, hi in bands[below]:
                    other = _nearest_band(bands[above], c, lo, hi)
                    if other is not None:
                        out.append((c, 0.5 * (lo + other[1]), 0.5 * (hi + other[2])))
    return out


def _predictions_staggered(plan: _Plan, line: int, bands: Sequence, near) -> list[tuple]:
    """``_predictions`` of ``strategy="staggered"``: a neighbour's band that the line on the
    opposite side also has (centres within a coarse interval) is only interpolated between the
    two, not extrapolated from either as well; every other band is continued as in
    ``_predictions``. (Interpolated and extrapolated predictions of one band differ by a step
    or two, and probing both cost 1-3 runs per band on the Fig. 3 tables.)"""
    out = []
    reach = 2 * _max_shift(plan)
    for neighbour, beyond in near:
        opposite = [a for a, _ in near if a != neighbour and _opposite(plan, line, neighbour, a)]
        for c, lo, hi in bands[neighbour]:
            both = False
            for other_line in opposite:
                other = _nearest_band(bands[other_line], c, lo, hi)
                if other is not None and max(abs(lo - other[1]), abs(hi - other[2])) <= reach:
                    out.append((c, 0.5 * (lo + other[1]), 0.5 * (hi + other[2])))
                    both = True
            if both:
                continue
            far = _nearest_band(bands[beyond], c, lo, hi) if beyond is not None else None
            if far is not None and max(abs(lo - far[1]), abs(hi - far[2])) <= _max_shift(plan):
                out.append((c, 2 * lo - far[1], 2 * hi - far[2]))
            else:
                out.append((c, lo, hi))
    return out


def _max_shift(plan: _Plan) -> int:
    """Largest shift per line (lattice steps) of a band that is still taken for the same band
    on the next line: half a coarse interval, rounded up."""
    return max(1, math.ceil(plan.step / 2))


def _opposite(plan: _Plan, line: int, a: int, b: int) -> bool:
    """True when lines ``a`` and ``b`` lie on opposite sides of ``line`` along one key (one
    rank below and one above)."""
    pa, pb, p = (plan.ranks(x) for x in (a, b, line))
    diff = [i for i in range(len(p)) if pa[i] != p[i] or pb[i] != p[i]]
    return len(diff) == 1 and pa[diff[0]] + pb[diff[0]] == 2 * p[diff[0]]


def _hints(plan: _Plan, line: int, cls: Mapping[int, int], bands, background) -> set[int]:
    """Points to probe on ``line`` so that every band a neighbour predicts there is looked for:
    a prediction of class c over [lo, hi] (clipped to the lattice) is met when a finished point
    of ``line`` within ``slack`` of it has class c; otherwise every lattice point of [lo, hi]
    not finished yet is probed (a one-point band is found only where it is run). Probing the
    whole window instead found more bands but cost 0.49-0.53 of the Fig. 3 grid's runs."""
    last = plan.n_k - 1
    out = set()
    for c, lo, hi in _predictions(plan, line, bands):
        if c == background:
            continue
        lo_k = min(max(math.floor(min(lo, hi)), 0), last)
        hi_k = min(max(math.ceil(max(lo, hi)), 0), last)
        window = range(max(lo_k - plan.slack, 0), min(hi_k + plan.slack, last) + 1)
        if any(cls.get(k) == c for k in window):
            continue
        out.update(range(lo_k, hi_k + 1))
    return out


def _round_decision(plan: _Plan, states: Sequence[Mapping]) -> list[list[tuple]]:
    """Next runs of every line (``_line_decision`` per line, with the continuation hints)."""
    if plan.strategy == "bisect":
        return [_line_decision(plan, state) for state in states]
    classes = [_classes_of(state) for state in states]
    bands = [_bands(cls) for cls in classes]
    background = _background(classes)
    return [_line_decision(plan, states[line],
                           _hints(plan, line, classes[line], bands, background),
                           _top_end(plan, line, classes, background))
            for line in range(plan.n_lines)]


def _top_end(plan: _Plan, line: int, classes: Sequence[Mapping[int, int]],
             background: int | None = None) -> set[int]:
    """The upper range end of a staggered line without it, unless it is vouched for: it is
    run when the line's highest finished class is not the background class (a band reaches
    the highest finished point: its upper edge needs a point above to be bracketed), differs
    from the upper-end class of a neighbour, or no neighbour has finished its upper end. Left
    out, the stretch above the highest finished point is taken to be background; ``band_edges``
    reports an unrun stretch up to the range end as an open bracket."""
    last = plan.n_k - 1
    cls = classes[line]
    if plan.strategy != "staggered" or last in cls or not cls:
        return set()
    top = cls[max(cls)]
    if top != background:
        return {last}
    ends = [classes[n][last] for n, _ in plan.neighbours(line) if last in classes[n]]
    return {last} if not ends or any(c != top for c in ends) else set()


def plan_rounds(plan: _Plan, finished: Mapping[int, int]) -> tuple[list[list[tuple]], bool]:
    """Replay the refinement on ``finished`` (cartesian index -> class).

    Returns ``(rounds, done)``: ``rounds[r]`` lists the runs ``(index, role)`` of round r, for
    every round up to the first one with runs missing from ``finished`` (the one to run now);
    ``done`` is True when the refinement needs nothing more (every listed run is finished and the
    finished ones call for no more).
    """
    state: list[dict] = [{} for _ in range(plan.n_lines)]
    current = [(plan.index(line, k, s), "coarse") for line in range(plan.n_lines)
               for k in plan.coarse(line) for s in range(len(plan.seeds))]
    rounds = []
    while current:
        rounds.append(current)
        if any(i not in finished for i, _ in current):
            return rounds, False
        for i, _ in current:
            line, k, s = plan.split(i)
            state[line].setdefault(k, {})[s] = finished[i]
        decisions = _round_decision(plan, state)
        current = [(plan.index(line, k, s), role) for line in range(plan.n_lines)
                   for k, s, role in decisions[line]]
    return rounds, True


# ----------------------------------------------------------------------------- arguments
def _fail(name: str, value, rule: str, fix: str) -> ConfigError:
    return ConfigError(f"adaptive_sweep({name}={value!r}) is invalid: {rule}; {fix}.")


def _number(name: str, value) -> float | int:
    value = python_scalar(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(name, value, "it must be a finite number", f"give e.g. {name}=2.5")
    return value


def _multiple(x: float, unit: float) -> int | None:
    """``x / unit`` if it is (to rounding) a whole number, else None."""
    ratio = x / unit
    whole = round(ratio)
    return int(whole) if abs(ratio - whole) <= 1e-9 * max(1.0, abs(ratio)) else None


def _seed_tuple(name: str, value, allow_empty: bool) -> tuple:
    try:
        seeds = tuple(python_scalar(s) for s in value)
    except TypeError:
        raise _fail(name, value, "it must be a tuple of integer seeds",
                    f"give e.g. {name}=(1,)") from None
    if not seeds and not allow_empty:
        raise _fail(name, value, "it needs at least one seed", f"give e.g. {name}=(1,)")
    if any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in seeds):
        raise _fail(name, value, "every seed must be an integer >= 0", f"give e.g. {name}=(1,)")
    if len(set(seeds)) != len(seeds):
        raise _fail(name, value, "a seed is repeated", "give each seed once")
    return seeds


def _lattice(lo, hi, resolution) -> tuple:
    n = _multiple(hi - lo, resolution)
    integral = all(isinstance(v, int) for v in (lo, hi, resolution))
    values = []
    for k in range(n + 1):
        v = lo + k * resolution
        values.append(int(v) if integral else round(float(v), 12))
    return tuple(values)


def _check_arguments(base, along, lo, hi, coarse_step, resolution, seeds, flicker_seeds,
                     classes, lines, strategy="continuation",
                     tolerance=None, neighbour_keys=None) -> tuple[_Plan, dict, dict]:
    if not isinstance(base, SimulationConfig):
        raise ConfigError(f"adaptive_sweep(base_config={base!r}) is invalid: it must be a"
                          " SimulationConfig; give e.g. tg.SimulationConfig().")
    if along not in _FIELDS or along == "seed":
        raise _fail("along", along, "it must be a numeric SimulationConfig field other than"
                    " seed", "give e.g. along='gamma'")
    for key in lines:
        if key == along:
            raise ConfigError(f"adaptive_sweep got {key}=... as a line key and along={along!r}:"
                              f" the along axis is set by lo, hi and resolution; remove"
                              f" {key}=... (or choose another along).")
        if key == "seed":
            raise ConfigError("adaptive_sweep got seed=... as a line key: seeds are set by"
                              " seeds=(...) (run at every point) and flicker_seeds=(...) (extra"
                              " seeds where the class flickers); remove seed=....")
        if key not in _FIELDS:
            raise ConfigError(f"adaptive_sweep got unknown key {key}={lines[key]!r}: it is"
                              " neither an adaptive_sweep option nor a SimulationConfig field;"
                              " use one of"
                              f" {[f for f in _FIELDS if f not in (along, 'seed')]} with a list"
                              " of values (one line per combination).")
    lo, hi = _number("lo", lo), _number("hi", hi)
    resolution = _number("resolution", resolution)
    if resolution <= 0:
        raise _fail("resolution", resolution, "it must be > 0 (the finest step along"
                    f" {along})", "give e.g. resolution=2.5")
    if lo >= hi:
        raise ConfigError(f"adaptive_sweep(lo={lo!r}, hi={hi!r}) is invalid: lo must be below"
                          f" hi (the range of {along}); swap them or widen the range.")
    n = _multiple(hi - lo, resolution)
    if n is None:
        below = lo + math.floor((hi - lo) / resolution) * resolution
        raise _fail("hi", hi, f"hi - lo = {hi - lo:g} must be a whole number of resolution ="
                    f" {resolution:g} steps, so the lattice lo + k * resolution ends at hi",
                    f"use hi = {below:g} or {below + resolution:g}, or another resolution")
    if strategy not in STRATEGIES:
        raise _fail("strategy", strategy, f"it must be one of {STRATEGIES}",
                    "give strategy='continuation' (the default), 'staggered' or 'bisect'")
    if coarse_step is None:
        coarse_step = _default_coarse_step(strategy, n, resolution)
    coarse_step = _number("coarse_step", coarse_step)
    m = _multiple(coarse_step, resolution) if coarse_step > 0 else None
    if m is None or m < 1:
        lower = max(1, math.floor(coarse_step / resolution)) * resolution
        raise _fail("coarse_step", coarse_step, f"it must be a positive whole multiple of"
                    f" resolution = {resolution:g}, so the coarse points lie on the lattice"
                    f" lo + k * resolution", f"use e.g. coarse_step={lower:g}"
                    f" or {lower + resolution:g}")
    slack = _slack(strategy, tolerance, resolution)
    seeds = _seed_tuple("seeds", seeds, allow_empty=False)
    flicker_seeds = _seed_tuple("flicker_seeds", flicker_seeds, allow_empty=True)
    common = sorted(set(seeds) & set(flicker_seeds))
    if common:
        raise _fail("flicker_seeds", flicker_seeds, f"seed(s) {common} are already in seeds ="
                    f" {seeds}", "give flicker seeds that are not in seeds")
    if classes is not None:
        try:
            classes = tuple(sorted({int(python_scalar(c)) for c in classes}))
            ok = classes and all(not isinstance(c, bool) and c >= 1 for c in classes)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise _fail("classes", classes, "it must be None (every period its own class) or a"
                        " non-empty tuple of periods >= 1", "give e.g. classes=(2, 3)")
    lines = check_grid(base, lines) if lines else {}
    lattice = _lattice(lo, hi, resolution)
    grid = dict(lines)
    grid[along] = list(lattice)
    grid["seed"] = list(seeds + flicker_seeds)
    n_lines = math.prod(len(v) for v in lines.values()) if lines else 1
    shape = tuple(len(v) for v in lines.values())
    if strategy == "bisect" and neighbour_keys is not None:
        raise _fail("neighbour_keys", neighbour_keys, "it has no effect with strategy='bisect'"
                    " (every line is bisected on its own, no band is continued from its"
                    " neighbours)", "leave neighbour_keys=None, or use strategy='continuation'"
                    " or 'staggered'")
    axes = _neighbour_axes(neighbour_keys, list(lines))
    plan = _Plan(along, lattice, m, seeds, flicker_seeds, classes, n_lines, strategy, slack,
                 shape, axes, _line_orders(lines))
    adaptive = {"version": ADAPTIVE_VERSION, "strategy": strategy, "along": along, "lo": lo,
                "hi": hi, "resolution": resolution, "coarse_step": coarse_step,
                "tolerance": slack * resolution, "seeds": list(seeds),
                "flicker_seeds": list(flicker_seeds),
                "classes": None if classes is None else list(classes),
                "line_keys": list(lines)}
    if axes is not None:
        # Stored only when given, so tables of the default (all line keys) keep their options.
        adaptive["neighbour_keys"] = [list(lines)[a] for a in axes]
    return plan, grid, adaptive


def _neighbour_axes(neighbour_keys, line_keys: list) -> tuple | None:
    """``neighbour_keys`` as line-key axis indices (None: all line keys)."""
    if neighbour_keys is None:
        return None
    if isinstance(neighbour_keys, str):
        neighbour_keys = (neighbour_keys,)
    try:
        keys = list(neighbour_keys)
    except TypeError:
        keys = None
    fix = (f"give None (all line keys) or some of {line_keys}, e.g."
           f" neighbour_keys={line_keys[:1]!r}" if line_keys else
           "give None: this sweep has a single line, so there are no neighbours")
    if keys is None or not all(isinstance(k, str) for k in keys):
        raise _fail("neighbour_keys", neighbour_keys, "it must be None or a sequence of line"
                    " key names", fix)
    unknown = [k for k in keys if k not in line_keys]
    if unknown:
        raise _fail("neighbour_keys", neighbour_keys, f"{unknown} is not a line key (the"
                    f" lines of this sweep have keys {line_keys})", fix)
    if len(set(keys)) != len(keys):
        raise _fail("neighbour_keys", neighbour_keys, "a key is repeated", "give each key once")
    return tuple(sorted(line_keys.index(k) for k in keys))


def _default_coarse_step(strategy: str, n_steps: int, resolution):
    """``coarse_step`` when none is given: the range ends and its middle for continuation
    (the neighbouring lines' bands say where else to look), ``DEFAULT_COARSE_FACTOR`` lattice
    steps for bisection."""
    if strategy in CONTINUED:
        return max(1, math.ceil(n_steps / 2)) * resolution
    return DEFAULT_COARSE_FACTOR * resolution


def _slack(strategy: str, tolerance, resolution) -> int:
    """``tolerance`` in lattice steps (None: one step for continuation, 0 for bisection)."""
    if tolerance is None:
        return 1 if strategy in CONTINUED else 0
    tolerance = _number("tolerance", tolerance)
    w = _multiple(tolerance, resolution) if tolerance >= 0 else None
    if w is None:
        raise _fail("tolerance", tolerance, "it must be 0 or a positive whole multiple of"
                    f" resolution = {resolution:g} (how far a reported edge may lie from the"
                    " lattice's edge)", f"use e.g. tolerance={resolution:g} or 0")
    return w


def _plan_from_options(grid: Mapping, adaptive: Mapping) -> _Plan:
    along = adaptive["along"]
    lines = [k for k in grid if k not in (along, "seed")]
    classes = adaptive.get("classes")
    m = _multiple(adaptive["coarse_step"], adaptive["resolution"])
    # Version-1 tables predate continuation and tolerance: plain bisection to one step.
    slack = _multiple(adaptive.get("tolerance", 0), adaptive["resolution"])
    neighbours = adaptive.get("neighbour_keys")
    return _Plan(along, tuple(grid[along]), m, tuple(adaptive["seeds"]),
                 tuple(adaptive["flicker_seeds"]),
                 None if classes is None else tuple(classes),
                 math.prod(len(grid[k]) for k in lines) if lines else 1,
                 adaptive.get("strategy", "bisect"), slack,
                 tuple(len(grid[k]) for k in lines),
                 None if neighbours is None else tuple(lines.index(k) for k in neighbours),
                 _line_orders({k: grid[k] for k in lines}))


def _line_orders(lines: Mapping) -> tuple:
    """Per line key, its list positions by ascending value when every value is a finite
    number (not a bool), else in list order: the order in which lines are neighbours."""
    out = []
    for values in lines.values():
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool)
                      and math.isfinite(v) for v in values)
        positions = range(len(values))
        out.append(tuple(sorted(positions, key=lambda i: values[i]) if numeric else positions))
    return tuple(out)


# ----------------------------------------------------------------------------- results
@dataclasses.dataclass
class AdaptiveResult(SweepResult):
    """An adaptive sweep's table (a ``SweepResult`` of the full lattice grid holding only the
    runs the refinement asked for) with the per-point majority classes.

    ``rows`` has one row per run (point and seed): the line values, the ``along`` value,
    ``seed``, ``index``, ``period``, ``T_mean``, the f_d/n fits, ..., ``adaptive_round`` and
    ``adaptive_role``. ``grid`` is the full lattice grid; ``options["adaptive"]`` the adaptive
    options.
    """

    @property
    def adaptive(self) -> dict:
        """The adaptive options (along, lo, hi, resolution, coarse_step, seeds, ...)."""
        return self.options["adaptive"]

    @property
    def along(self) -> str:
        return self.adaptive["along"]

    @property
    def line_keys(self) -> list[str]:
        return [k for k in self.grid if k not in (self.along, "seed")]

    @property
    def n_runs(self) -> int:
        """Simulations run (rows: one per point and seed) [-]."""
        return len(self.rows)

    @property
    def _plan(self) -> _Plan:
        return _plan_from_options(self.grid, self.adaptive)

    def _finished(self) -> dict:
        plan = self._plan
        return {r["index"]: plan.label(r) for r in self.rows}

    @property
    def complete(self) -> bool:
        """True when the refinement asks for no more runs (not: every lattice point ran)."""
        return plan_rounds(self._plan, self._finished())[1]

    @property
    def pending(self) -> list[int]:
        """Indices of the runs the current round still needs (empty when ``complete``)."""
        finished = self._finished()
        rounds, done = plan_rounds(self._plan, finished)
        return [] if done else [i for i, _ in rounds[-1] if i not in finished]

    def points(self) -> list[dict]:
        """One entry per finished lattice point of every line, by line then ``along``.

        Each is ``{line keys..., along: value, "class": majority class, "seed_classes":
        {seed: class}, "seed_periods": {seed: period}, "indices": [run index, ...],
        "flicker": True where extra seeds ran}``. Classes: the period, 0 for a failed run,
        -1 for a period not in ``classes=``.
        """
        plan = self._plan
        groups: dict = {}
        for r in self.rows:
            line, k, s = plan.split(r["index"])
            groups.setdefault((line, k), []).append((s, r))
        out = []
        for _key, runs in sorted(groups.items(), key=lambda item: item[0]):
            runs.sort(key=lambda t: t[0])
            first = runs[0][1]
            entry = {key: first[key] for key in self.line_keys}
            entry[self.along] = first[self.along]
            labels = [plan.label(r) for _, r in runs]
            entry["class"] = _majority(labels)
            entry["seed_classes"] = {r["seed"]: lab for (_, r), lab in zip(runs, labels)}
            entry["seed_periods"] = {r["seed"]: int(r["period"]) for _, r in runs}
            entry["indices"] = [r["index"] for _, r in runs]
            entry["flicker"] = any(s >= len(plan.seeds) for s, _ in runs)
            out.append(entry)
        return out

    @classmethod
    def load(cls, path: str | os.PathLike) -> AdaptiveResult:
        """Read an adaptive sweep's table (``ConfigError`` for a full-grid or any other file)."""
        table = SweepResult.load(path)
        if "adaptive" not in table.options:
            raise ConfigError(f"{table.path}.npz is a full-grid tg.sweep table, not an adaptive"
                              " sweep's (its options have no 'adaptive' entry): read it with"
                              " tg.SweepResult.load.")
        return cls(table.path, table.base_config, table.grid, table.options, table.rows)


def band_edges(result: AdaptiveResult, line_key: str | None = None, period: int = 3,
               where: Mapping | None = None) -> dict:
    """Per line, where the majority class is ``period`` along the swept axis.

    Parameters
    ----------
    result : AdaptiveResult
    line_key : str or None
        The line key that labels the lines (e.g. "frequency"); None: the only line key (or a
        single line, labelled None).
    period : int
        The class of the band (2: doubling, 3: tripling, ...).
    where : mapping or None
        Fixed values (as in the table, laws as text) of the other line keys, required when
        there are line keys besides ``line_key``.

    Returns
    -------
    ``{line value: {"lower", "upper": lowest / highest finished along value of class ``period``
    (NaN if none), "bands": [(low, high), ...] the separate runs of that class along the line,
    "lower_below": the finished point below ``lower`` (NaN if none: at the range end, or the
    stretch below is unrun), "upper_above": the one above ``upper``, "lower_edge",
    "upper_edge": the reported edges, the middle lattice point of the bracket (lower_below,
    lower] / [upper, upper_above) (NaN if no band), "lower_error", "upper_error": how far
    (along units) the lattice's edge can be from them, half the bracket's lattice points
    (0 where the band's outermost point is finished next to a point of another class or is
    the range end; without a finished point beyond, the bracket is open up to the range end
    and counts the unrun lattice points up to it), provided the class changes once inside,
    "resolution": lattice step, "runs": runs of the line, "points": finished points}}``.
    """
    if not isinstance(result, AdaptiveResult):
        raise ConfigError(f"band_edges(result={type(result).__name__}) is invalid: give the"
                          " AdaptiveResult of adaptive_sweep (or AdaptiveResult.load(path)).")
    keys = result.line_keys
    if line_key is None:
        if len(keys) > 1:
            raise ConfigError(f"band_edges(line_key=None) is ambiguous: the lines have keys"
                              f" {keys}; give line_key= one of them (and where= for the rest).")
        line_key = keys[0] if keys else None
    elif line_key not in keys:
        raise ConfigError(f"band_edges(line_key={line_key!r}) is invalid: the lines of this"
                          f" sweep have keys {keys}; give one of them.")
    where = dict(where or {})
    rest = [k for k in keys if k != line_key]
    unknown = sorted(set(where) - set(rest))
    missing = [k for k in rest if k not in where]
    if unknown or missing:
        raise ConfigError(f"band_edges(where={where!r}) is invalid: it must fix every line key"
                          f" except line_key={line_key!r}, i.e. {rest}"
                          + (f" (missing {missing})" if missing else "")
                          + (f" (not line keys: {unknown})" if unknown else "") + ".")
    classes = result.adaptive.get("classes")
    if classes is not None and period not in classes:
        raise ConfigError(f"band_edges(period={period!r}) is invalid: this sweep ran with"
                          f" classes={tuple(classes)}, which lumps period {period} into"
                          f" 'other', so its edges were not refined; give one of {classes}.")
    along = result.along
    lattice = result.grid[along]
    resolution = result.adaptive["resolution"]
    points = [p for p in result.points() if all(p[k] == v for k, v in where.items())]
    line_values = ([column_value(v) for v in result.grid[line_key]] if line_key else [None])
    out = {}
    for lv in line_values:
        pts = [p for p in points if line_key is None or p[line_key] == lv]
        pts.sort(key=lambda p: p[along])
        xs = [p[along] for p in pts]
        hit = [p["class"] == period for p in pts]
        bands = []
        for i, h in enumerate(hit):
            if h and (i == 0 or not hit[i - 1]):
                start = i
            if h and (i == len(hit) - 1 or not hit[i + 1]):
                bands.append((xs[start], xs[i]))
        runs = sum(len(p["indices"]) for p in pts)
        entry = {"lower": math.nan, "upper": math.nan, "bands": bands,
                 "lower_below": math.nan, "upper_above": math.nan,
                 "lower_edge": math.nan, "upper_edge": math.nan,
                 "lower_error": math.nan, "upper_error": math.nan,
                 "resolution": resolution, "runs": runs, "points": len(pts)}
        if bands:
            first = xs.index(bands[0][0])
            last = xs.index(bands[-1][1])
            below = xs[first - 1] if first > 0 else None
            above = xs[last + 1] if last + 1 < len(xs) else None
            lower, lower_error = _edge_estimate(lattice, bands[0][0], below, -1)
            upper, upper_error = _edge_estimate(lattice, bands[-1][1], above, 1)
            entry.update(lower=bands[0][0], upper=bands[-1][1],
                         lower_below=math.nan if below is None else below,
                         upper_above=math.nan if above is None else above,
                         lower_edge=lower, upper_edge=upper,
                         lower_error=lower_error * resolution,
                         upper_error=upper_error * resolution)
        out[lv] = entry
    return out


def _edge_estimate(lattice: Sequence, inside, outside, toward: int) -> tuple[float, int]:
    """The lattice point in the middle of a bracket, and how far the edge can be from it.

    ``inside`` is the outermost finished point of the band's class, ``outside`` the next
    finished point beyond it in direction ``toward`` (+1: up, -1: down), None if there is none.
    The edge, the outermost lattice point of the class, is one of the n = |outside - inside|
    lattice points from ``inside`` towards ``outside`` (``outside`` itself excluded) provided
    the class does not come back in between; the middle one (towards ``inside`` for even n) is
    at most n // 2 lattice steps from any of them. Returns ``(value, n // 2)``. Without a
    finished point beyond, the bracket is open up to the range end: the edge is one of the
    lattice points from ``inside`` to the range end (the end included, as if ``outside`` were
    one step past it), so ``inside`` is exact (error 0) only when it is the range end itself
    (a staggered line whose upper end never ran has an open upper bracket).
    """
    k_in = _lattice_index(lattice, inside)
    if outside is None:
        k_out = len(lattice) if toward > 0 else -1
    else:
        k_out = _lattice_index(lattice, outside)
    n = abs(k_out - k_in)
    toward = 1 if k_out > k_in else -1
    return lattice[k_in + toward * ((n - 1) // 2)], n // 2


def _lattice_index(lattice: Sequence, value) -> int:
    return min(range(len(lattice)), key=lambda k: abs(lattice[k] - value))


# ----------------------------------------------------------------------------- the sweep
def adaptive_sweep(base_config: SimulationConfig, out: str | os.PathLike, *,
                   along: str = "gamma", lo: float = 5.0, hi: float = 40.0,
                   coarse_step: float | None = None, resolution: float = 2.5,
                   seeds: Sequence[int] = (1,), flicker_seeds: Sequence[int] = (2, 3),
                   classes: Sequence[int] | None = None, strategy: str = "continuation",
                   tolerance: float | None = None,
                   neighbour_keys: str | Sequence[str] | None = None, batch_size: int | None = None,
                   progress: bool | Callable | None = None, executor=None,
                   runner: Callable | None = None, transient: float | None = None,
                   criterion: Mapping | None = None, height_stride: int | None = None,
                   n_compartments: int = 50, reuse=None, **lines) -> AdaptiveResult:
    """Find where the period class changes along ``along`` on every line; resumable.

    Parameters
    ----------
    base_config : SimulationConfig
        Every field not swept (``duration`` included).
    out : path
        Output stem (``<out>.npz``, ``.csv``, ``.points/``, ``.lock``), as for ``tg.sweep``. An
        adaptive sweep there with the same arguments is resumed.
    along : str
        The swept SimulationConfig field (default "gamma").
    lo, hi : float
        Range of ``along``; ``hi - lo`` must be a whole number of ``resolution`` steps.
    coarse_step : float or None
        Step of the first, coarse grid, a whole multiple of ``resolution``; None: per strategy,
        ceil(K / 2) * resolution for continuation and staggered (the range ends and the middle;
        K = (hi - lo) / resolution) and ``DEFAULT_COARSE_FACTOR * resolution`` for bisect. A
        band narrower than the coarse step can fall between two coarse points of the same
        class and go unseen (continuation looks for it where the neighbouring lines have it).
    resolution : float
        The lattice step: the refinement stops when neighbours of different classes are this far
        apart; every point is ``lo + k * resolution``.
    seeds : tuple of int
        Seeds run at every point (majority class over them).
    flicker_seeds : tuple of int
        Extra seeds run where the class flickers (see the module docstring); () to switch off.
    classes : tuple of int or None
        None: every period (and 0 for a failed run) is its own class. A tuple of periods, e.g.
        (2, 3): only those are told apart, every other outcome is one class (-1).
    strategy : str
        "continuation" (default): coarse grid of the range ends and middle (coarse_step None),
        a bracket is bisected while wider than 2 * tolerance / resolution + 1 lattice steps,
        neighbouring lines' bands probed ("hint" runs). "staggered": the same with the upper
        end dropped from the coarse grid of every other line (run later, role "end", under a
        band or where the neighbours do not vouch for its class);
        replayed on Fig. 3: 35 / 37 runs of 105 (stated / closure) vs 38 / 39, 14 / 14 edges.
        "bisect": per-line bisection to one step on a ``DEFAULT_COARSE_FACTOR`` coarse grid.
        Failure mode of the continued strategies: a narrow band missed by every coarse point
        and moving 1-2 lattice steps per line can be lost.
    tolerance : float or None
        How far a reported edge (``band_edges`` lower_edge / upper_edge) may lie from the
        lattice's edge, a whole multiple of resolution; None: one resolution for continuation
        and staggered, 0 (exact bracket) for bisect. Holds when the class changes once in the
        final bracket.
    neighbour_keys : str, sequence of str or None
        The line keys along which bands are continued from line to line (hints, and the
        staggered parity); None (default): all line keys; () none (each line alone). A name
        that is not a line key, a repeat or a non-string is a ConfigError, and so is any
        value but None with strategy="bisect" (it has no effect there). Neighbours along a
        numeric key are the next values up and down (its list need not be sorted); along any
        other key (laws, text, None) the next list positions. Stored in the table only when
        given.
    batch_size, progress, executor, transient, criterion, height_stride, n_compartments
        As for ``tg.sweep``. A progress callable gets ``(done, total, elapsed_s, eta_s)`` with
        ``total`` = the runs known so far (it grows with every round).
    runner : callable or None
        ``runner(configs, transient=, criterion=, height_stride=, n_compartments=)`` returning
        one ``{"row": {...}, "series": {...}}`` per config, as ``sweep.run_batch`` (the
        default) does; ``row`` needs at least ``status`` and ``period`` (integers; a record
        without them is a ConfigError naming this contract). With an executor it is submitted
        with the configs as dicts. Tests and replays inject a fake one.
    reuse : path, sequence of paths or None
        As for ``tg.sweep``: a point already run in another sweep table (same config, analysis
        options and engine revision) is copied instead of run. The rounds are the same (a copy
        is the same run); only the runs made here are fewer.
    **lines
        The other SimulationConfig fields, each a 1-D list of values (every combination is one
        line), e.g. ``frequency=[30.0, 50.0, 70.0]``.

    Returns
    -------
    AdaptiveResult (also ``AdaptiveResult.load(out)``); ``band_edges(result, ...)`` reads the
    band edges from it.

    Raises
    ------
    ConfigError
        Invalid arguments (naming the parameter, its value, the rule and a fix); a different
        sweep (or a full-grid sweep) already in ``out``; another sweep running into ``out``.
    """
    plan, grid, adaptive = _check_arguments(base_config, along, lo, hi, coarse_step,
                                            resolution, seeds, flicker_seeds, classes, lines,
                                            strategy, tolerance, neighbour_keys)
    criterion = {k: python_scalar(v) for k, v in dict(criterion or {}).items()}
    criterion.setdefault("max_period", 4)
    for key, value in criterion.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise _fail("criterion", {key: value}, "the table stores its options as strict"
                        " JSON, which has no NaN or infinity", "give a finite number")
    if transient is not None and (isinstance(transient, bool)
                                  or not isinstance(transient, (int, float)) or transient < 0):
        raise _fail("transient", transient, "it must be None or a time >= 0 [s]",
                    "give e.g. transient=0.5")
    if batch_size is None:
        batch_size = default_batch_size(executor)
    if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
        raise _fail("batch_size", batch_size, "it must be an integer >= 1 (systems per engine)",
                    "give e.g. batch_size=2, or None for sweep.default_batch_size()")
    if height_stride is not None and (not isinstance(height_stride, int) or height_stride < 1):
        raise _fail("height_stride", height_stride, "it must be None or an integer >= 1",
                    "give e.g. height_stride=25")
    if runner is not None and not callable(runner):
        raise _fail("runner", runner, "it must be a callable like sweep.run_batch",
                    "give a function, or None for sweep.run_batch")
    task_options = {"transient": transient, "criterion": criterion,
                    "height_stride": height_stride, "n_compartments": int(n_compartments)}
    options = dict(task_options, adaptive=adaptive)
    stem = table_stem(out)
    meta = json.loads(dumps(table_meta(base_config, grid, options)))
    digest = meta_hash(meta)

    # Build (and so validate) the config of every lattice point before anything runs.
    from ..analysis.steady import default_transient

    configs: dict[int, SimulationConfig] = {}
    n_seeds = len(plan.all_seeds)
    for line in range(plan.n_lines):
        for k in range(plan.n_k):
            for s in range(n_seeds):
                index = plan.index(line, k, s)
                values = point_values(grid, index)
                try:
                    c = base_config.replace(**values)
                except ConfigError as err:
                    raise ConfigError(f"adaptive_sweep point {index} ({values}): {err}") from None
                skip = default_transient(c.frequency) if transient is None else transient
                if skip >= c.duration:
                    raise ConfigError(f"adaptive_sweep point {index} ({values}): transient"
                                      f" {skip:g} s is not shorter than duration"
                                      f" {c.duration:g} s, so nothing is left to analyse. Use a"
                                      " longer duration or pass a shorter transient=.")
                configs[index] = c

    from .reuse import reuse_index

    sources = reuse_index(reuse, task_options, exclude=stem)
    lock = table_lock(stem)
    try:
        return _run_locked(stem, meta, digest, grid, plan, configs, batch_size, progress,
                           executor, runner or run_batch, task_options, sources)
    finally:
        lock.release()


def _run_locked(stem, meta, digest, grid, plan, configs, batch_size, progress, executor,
                runner, task_options, sources=None) -> AdaptiveResult:
    """The body of ``adaptive_sweep`` once it holds ``<stem>.lock``."""

    def adaptive_only(old):
        if "adaptive" not in old.get("options", {}):
            raise ConfigError(f"adaptive_sweep(out={stem!r}): {stem}.npz holds a full-grid"
                              " tg.sweep table, and resuming would mix it with adaptive runs."
                              " Use another out path for the adaptive sweep.")

    exists, rows = resumed_rows(stem, meta, "adaptive_sweep", adaptive_only)
    if not exists:
        write_tables(stem, meta, digest, rows)
    finished = {r["index"]: plan.label(r) for r in rows}

    from .reuse import copy_finished

    while True:
        rounds, done = plan_rounds(plan, finished)
        if done:
            break
        number = len(rounds) - 1
        pending = [(i, role) for i, role in rounds[-1] if i not in finished]
        known = len(finished) + len(pending)
        with progress_bar(known, progress, unit="run", desc=f"adaptive round {number}",
                          initial=len(finished)) as bar:
            bar.update_to(len(finished))

            def finish(batch, records, number=number, bar=bar):
                if len(records) != len(batch):
                    raise ConfigError(f"adaptive_sweep: the runner returned {len(records)}"
                                      f" records for {len(batch)} configs; it must return one"
                                      " per config, in order.")
                for (i, _), rec in zip(batch, records):
                    _check_record(i, point_values(grid, i), rec)
                for (i, role), rec in zip(batch, records):
                    write_series(stem, i, configs[i], rec.get("series", {}))
                    row = {"index": i}
                    row.update({k: column_value(v) for k, v in point_values(grid, i).items()})
                    row.update(rec["row"])
                    row.update(adaptive_round=number, adaptive_role=role)
                    rows.append(row)
                    finished[i] = plan.label(row)
                write_tables(stem, meta, digest, rows)
                bar.update_to(len(finished))

            # Points other tables ran (reuse=) are copied; the rest run, in batches.
            left = copy_finished(sources, pending, lambda item: configs[item[0]], batch_size,
                                 finish)
            batches = geometry_batches(left, lambda item: configs[item[0]], batch_size)
            run_batches(batches, lambda batch: [configs[i] for i, _ in batch], runner,
                        task_options, executor, finish)
    return AdaptiveResult.load(stem)


RUNNER_CONTRACT = ("runner(configs, transient=, criterion=, height_stride=, n_compartments=)"
                   " must return one {'row': {'status': int (0: ok), 'period': int, ...},"
                   " 'series': {name: array}} per config, in order, as sweep.run_batch does")


def _check_record(index: int, values: Mapping, record) -> None:
    """Refuse a runner record without the row columns the refinement reads."""
    row = record.get("row") if isinstance(record, Mapping) else None
    if not isinstance(row, Mapping):
        what = ("no 'row' mapping" if not isinstance(record, Mapping) or "row" not in record
                else f"a 'row' that is a {type(row).__name__}, not a mapping")
        raise ConfigError(f"adaptive_sweep: the runner's record for point {index}"
                          f" ({values}) has {what}; the runner"
                          f" contract: {RUNNER_CONTRACT}.")
    missing = [k for k in ("status", "period") if k not in row]
    if missing:
        raise ConfigError(f"adaptive_sweep: the runner's row for point {index} ({values}) has no"
                          f" {missing} (it has {sorted(row)}); the runner contract:"
                          f" {RUNNER_CONTRACT}.")
    for key in ("status", "period"):
        value = python_scalar(row[key])
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"adaptive_sweep: the runner's row for point {index} has"
                              f" {key}={row[key]!r}, not an integer; the runner contract:"
                              f" {RUNNER_CONTRACT}.")


def grid_runs(result: AdaptiveResult) -> int:
    """Runs a full grid of the same lattice would take with the primary seeds [-]."""
    plan = result._plan
    return plan.n_lines * plan.n_k * len(plan.seeds)

