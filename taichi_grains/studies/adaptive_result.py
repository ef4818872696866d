"""An adaptive sweep's result: its table, its finished points and its band edges.

``AdaptiveResult`` is the ``tg.SweepResult`` of the full lattice grid that holds only the runs
the refinement asked for, with the adaptive options stored in the table's options
(``"adaptive"``); it replays the refinement on its rows to say whether the sweep is complete and
which runs the current round still needs, and groups its runs by lattice point with their
majority class (``points``).

``band_edges(result, "frequency", period=3)`` gives, per line, the lowest and highest ``along``
value whose majority class is ``period``, the brackets around them, the reported edges with
their errors and the runs the line used. ``grid_runs`` counts the runs a full grid of the same
lattice would take, to compare.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence

from ..errors import ConfigError
from .adaptive_arguments import plan_from_options
from .refinement_plan import RefinementPlan, majority
from .refinement_rules import plan_rounds
from .table import SweepResult
from .values import column_value

__all__ = ["AdaptiveResult", "band_edges", "grid_runs"]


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
    def _plan(self) -> RefinementPlan:
        return plan_from_options(self.grid, self.adaptive)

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
            entry["class"] = majority(labels)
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
    line_key, where = _check_band_query(result, line_key, period, where)
    along = result.along
    lattice = result.grid[along]
    resolution = result.adaptive["resolution"]
    points = [p for p in result.points() if all(p[k] == v for k, v in where.items())]
    line_values = ([column_value(v) for v in result.grid[line_key]] if line_key else [None])
    out = {}
    for lv in line_values:
        pts = [p for p in points if line_key is None or p[line_key] == lv]
        pts.sort(key=lambda p: p[along])
        out[lv] = _line_edges(pts, along, period, lattice, resolution)
    return out


def _check_band_query(result, line_key, period, where) -> tuple[str | None, dict]:
    """``(line_key, where)`` of a ``band_edges`` call, the line key resolved, or ConfigError."""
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
    return line_key, where


def _line_edges(pts: Sequence[Mapping], along: str, period: int, lattice: Sequence,
                resolution) -> dict:
    """One line's ``band_edges`` entry from its finished points (``points()``, by ``along``)."""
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
    return entry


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


def grid_runs(result: AdaptiveResult) -> int:
    """Runs a full grid of the same lattice would take with the primary seeds [-]."""
    plan = result._plan
    return plan.n_lines * plan.n_k * len(plan.seeds)
