"""The refinement rules of an adaptive sweep: which runs the finished ones call for, round by round.

Per line (``refinement_plan``: the lines, the lattice, the class of a run):

1. a **coarse grid**: the lattice points ``lo + k * resolution`` with k = 0, m, 2m, ... and
   the last point ``hi`` (m = coarse_step / resolution);
2. **bisection** of every pair of neighbouring finished points whose classes differ: the lattice
   point halfway between them (k = (a + b) // 2) runs next, until every pair of neighbours of
   different classes is one ``resolution`` apart. An edge inside a coarse interval of m lattice
   steps costs at most ceil(log2 m) runs, so a line with E class changes, all seen by the coarse
   grid, costs about ceil(K / m) + 1 + E * ceil(log2 m) runs (K + 1 lattice points), plus the
   flicker seeds;
3. where the class **flickers**, the ``flicker_seeds`` run at the point and its class is the
   majority class (ties: the class of the earliest seed among the tied ones, ``seeds`` before
   ``flicker_seeds``). A point flickers when (a) both lattice neighbours are finished and its
   class differs from both (an isolated point at the finest resolution), or (b) it sits at a
   class change inside a coarse interval whose refined class sequence is not monotone (a class
   comes back after another one, e.g. 1 2 1 3: only possible with three or more classes).
   Majority classes can open new brackets; steps 2-3 repeat until nothing is left to run.

``strategy="continuation"`` (the default) changes steps 1-2: the coarse grid is only the two
range ends and the middle (``coarse_step=None``: ceil(K / 2) lattice steps); a bracket of
neighbouring finished points of different classes is bisected only while it is wider than
``2 * w + 1`` lattice steps (w = tolerance / resolution; tolerance: one ``resolution`` by
default, so brackets of up to 3 steps are final), and ``band_edges`` reports the bracket's
middle lattice point (``lower_edge``/``upper_edge``), within ``lower_error``/``upper_error`` <=
tolerance of the lattice's edge as long as the class changes once inside the bracket; and every
band of a non-background class on a neighbouring line (``RefinementPlan.neighbours``) is looked
for: shifted as it moved from the line beyond (shifts up to half a coarse interval),
interpolated when both sides have it, and every unrun lattice point of the prediction is run
(role ``"hint"``) unless a finished point within the tolerance already has that class.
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

``strategy="bisect"`` is steps 1-3 unchanged.

Runs happen in **rounds**: a round holds all points the finished ones call for, on all lines
together. The rounds are a deterministic function of the finished points (``plan_rounds``):
the schedule is replayed from round 0 on the stored results, and the first round with missing
points is the one that runs. A killed and restarted adaptive sweep therefore runs exactly the
points an uninterrupted one would have, loses none and recomputes none.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence

from .refinement_plan import RefinementPlan, majority

__all__ = ["ADAPTIVE_VERSION", "plan_rounds"]

ADAPTIVE_VERSION = 3
"""Version of the refinement rules, stored with the table: a change of the rules changes the
points a sweep asks for, so a table of another version is not resumed. 3: neighbouring lines
by ascending value of a numeric line key (2: by list position); staggered runs the upper end
under a non-background class, with role "end" (2: "hint")."""


def _classes_of(state: Mapping[int, Mapping[int, int]]) -> dict[int, int]:
    """Lattice point k -> majority class of its finished runs."""
    return {k: majority([state[k][s] for s in sorted(state[k])]) for k in sorted(state)}


def _splits(plan: RefinementPlan, cls: Mapping[int, int]) -> set[int]:
    """Midpoints of the brackets still too wide: neighbouring finished points of different
    classes more than ``final_width`` lattice steps apart."""
    ks = sorted(cls)
    return {(a + b) // 2 for a, b in zip(ks, ks[1:])
            if cls[a] != cls[b] and b - a > plan.final_width}


def _flicker_runs(plan: RefinementPlan, state, cls, mids) -> list[tuple]:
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


def _line_decision(plan: RefinementPlan, state: Mapping[int, Mapping[int, int]],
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


def _predictions(plan: RefinementPlan, line: int,
                 bands: Sequence) -> list[tuple[int, float, float]]:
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


def _predictions_staggered(plan: RefinementPlan, line: int, bands: Sequence,
                           near) -> list[tuple]:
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


def _max_shift(plan: RefinementPlan) -> int:
    """Largest shift per line (lattice steps) of a band that is still taken for the same band
    on the next line: half a coarse interval, rounded up."""
    return max(1, math.ceil(plan.step / 2))


def _opposite(plan: RefinementPlan, line: int, a: int, b: int) -> bool:
    """True when lines ``a`` and ``b`` lie on opposite sides of ``line`` along one key (one
    rank below and one above)."""
    pa, pb, p = (plan.ranks(x) for x in (a, b, line))
    diff = [i for i in range(len(p)) if pa[i] != p[i] or pb[i] != p[i]]
    return len(diff) == 1 and pa[diff[0]] + pb[diff[0]] == 2 * p[diff[0]]


def _hints(plan: RefinementPlan, line: int, cls: Mapping[int, int], bands,
           background) -> set[int]:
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


def _round_decision(plan: RefinementPlan, states: Sequence[Mapping]) -> list[list[tuple]]:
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


def _top_end(plan: RefinementPlan, line: int, classes: Sequence[Mapping[int, int]],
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


def plan_rounds(plan: RefinementPlan,
                finished: Mapping[int, int]) -> tuple[list[list[tuple]], bool]:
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

