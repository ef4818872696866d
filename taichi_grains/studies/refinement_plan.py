"""What an adaptive sweep's refinement knows: its lines, its lattice and the class of a run.

Every combination of the values of the line keys (``frequency=[30.0, 50.0]``, ...) is one
*line* along the swept axis ``along``; the lines are the product of the line keys' values, last
key fastest. Along a line the points are the lattice ``lo + k * resolution``, k = 0 .. K, and
each point runs the primary ``seeds`` and, where the class flickers, the ``flicker_seeds``. A
run is numbered as in the full lattice grid ``{line keys..., along: lattice, "seed": seeds +
flicker_seeds}`` (``RefinementPlan.index``), so an adaptive table is a ``tg.sweep`` table of
that grid holding only the runs the refinement asked for.

The class of a run is its ``period`` (``classify_period``), 0 where the run failed (status !=
0); with ``classes=(2, 3)`` only those periods are told apart and every other outcome is one
class, ``OTHER`` (-1), so only the edges of the period-2 and period-3 regions are refined.

Two lines are neighbours when they are one value apart in one line key (the others equal):
the next value up or down for a numeric key, whatever the order of its list (``line_orders``),
the next list position for any other key. The continued strategies look for a neighbouring
line's bands along the ``neighbour_keys`` only (default: all line keys).
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Mapping, Sequence

__all__ = ["CONTINUED", "OTHER", "STRATEGIES", "RefinementPlan", "line_orders", "majority"]

STRATEGIES = ("continuation", "staggered", "bisect")
"""``strategy=`` values: continuation (the default), staggered (continuation with the upper
range end dropped from the coarse grid of every other line) or plain per-line bisection."""

CONTINUED = ("staggered", "continuation")
"""The strategies that continue bands from line to line (hints, tolerance)."""

OTHER = -1
"""Class of every run whose period is not in ``classes=`` (when that option is given)."""


@dataclasses.dataclass(frozen=True)
class RefinementPlan:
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


def line_orders(lines: Mapping) -> tuple:
    """Per line key, its list positions by ascending value when every value is a finite
    number (not a bool), else in list order: the order in which lines are neighbours."""
    out = []
    for values in lines.values():
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool)
                      and math.isfinite(v) for v in values)
        positions = range(len(values))
        out.append(tuple(sorted(positions, key=lambda i: values[i]) if numeric else positions))
    return tuple(out)


def majority(votes: Sequence[int]) -> int:
    """Most frequent class of ``votes`` (in seed order); ties go to the earliest seed's class."""
    counts = Counter(votes)
    best = max(counts.values())
    return next(v for v in votes if counts[v] == best)
