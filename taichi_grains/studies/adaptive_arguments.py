"""The arguments of ``adaptive_sweep``, checked, and the lattice and plan they give.

Every point is on the lattice ``lo + k * resolution``, k = 0 .. K with K = (hi - lo) /
resolution (``hi - lo`` must be a whole number of steps), so its values equal the full grid's
(the form ``scenes/fig3_stability_diagram.py`` uses) and the results compare point by point with
a ``tg.sweep`` over the same lattice. The coarse step and the edge tolerance are whole multiples
of ``resolution`` too; without them, each strategy has its defaults: the range ends and middle
for continuation and staggered, ``DEFAULT_COARSE_FACTOR`` steps for bisect; a tolerance of one
step for the continued strategies, 0 for bisect.

``check_arguments`` turns the arguments into the ``RefinementPlan``, the full lattice grid and
the adaptive options stored in the table; ``plan_from_options`` reads the plan back from a
stored table. A bad argument is a ``ConfigError`` naming the parameter, its value, the rule and
a fix.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ..config import SimulationConfig
from ..errors import ConfigError
from .batches import default_batch_size
from .refinement_plan import CONTINUED, STRATEGIES, RefinementPlan, line_orders
from .refinement_rules import ADAPTIVE_VERSION
from .values import CONFIG_FIELDS, check_grid, python_scalar

__all__ = ["DEFAULT_COARSE_FACTOR", "check_arguments", "check_run_options", "plan_from_options"]

DEFAULT_COARSE_FACTOR = 2
"""Default ``coarse_step`` in units of ``resolution``: every band at least two lattice points wide
holds a coarse point, so it is found. Replayed on a table with the classes of the committed Fig. 3
(``benchmarks/adaptive_vs_grid.py --synthetic``; period-3 bands 1-3 points wide), 2 found every
band of two or more points with 0.63 of the grid's runs; 3 and more missed the 2-point tripling
bands at 70 and 80 Hz. No coarse step met the issue's target there (same edges with <= 1/3 of the
runs): single-point bands are only seen by running every point. Used by ``strategy="bisect"``
only; continuation and staggered default to the range ends and middle (coarse_step None)."""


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


def check_arguments(base, along, lo, hi, coarse_step, resolution, seeds, flicker_seeds,
                    classes, lines, strategy="continuation",
                    tolerance=None, neighbour_keys=None) -> tuple[RefinementPlan, dict, dict]:
    """``(plan, full lattice grid, adaptive options)`` of ``adaptive_sweep``'s arguments."""
    _check_keys(base, along, lines)
    lo, hi, resolution, n = _check_range(along, lo, hi, resolution)
    if strategy not in STRATEGIES:
        raise _fail("strategy", strategy, f"it must be one of {STRATEGIES}",
                    "give strategy='continuation' (the default), 'staggered' or 'bisect'")
    coarse_step, m = _check_coarse_step(strategy, coarse_step, n, resolution)
    slack = _slack(strategy, tolerance, resolution)
    seeds = _seed_tuple("seeds", seeds, allow_empty=False)
    flicker_seeds = _seed_tuple("flicker_seeds", flicker_seeds, allow_empty=True)
    common = sorted(set(seeds) & set(flicker_seeds))
    if common:
        raise _fail("flicker_seeds", flicker_seeds, f"seed(s) {common} are already in seeds ="
                    f" {seeds}", "give flicker seeds that are not in seeds")
    classes = _check_classes(classes)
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
    plan = RefinementPlan(along, lattice, m, seeds, flicker_seeds, classes, n_lines, strategy,
                          slack, shape, axes, line_orders(lines))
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


def _check_keys(base, along, lines: Mapping) -> None:
    """The base config, the swept field and the line keys (fields other than along and seed)."""
    if not isinstance(base, SimulationConfig):
        raise ConfigError(f"adaptive_sweep(base_config={base!r}) is invalid: it must be a"
                          " SimulationConfig; give e.g. tg.SimulationConfig().")
    if along not in CONFIG_FIELDS or along == "seed":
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
        if key not in CONFIG_FIELDS:
            raise ConfigError(f"adaptive_sweep got unknown key {key}={lines[key]!r}: it is"
                              " neither an adaptive_sweep option nor a SimulationConfig field;"
                              " use one of"
                              f" {[f for f in CONFIG_FIELDS if f not in (along, 'seed')]} with a"
                              " list of values (one line per combination).")


def _check_range(along: str, lo, hi, resolution) -> tuple:
    """``(lo, hi, resolution, K)``: a range of K whole lattice steps."""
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
    return lo, hi, resolution, n


def _check_coarse_step(strategy: str, coarse_step, n_steps: int, resolution) -> tuple:
    """``(coarse_step, m)``: the coarse step (default per strategy), m lattice steps."""
    if coarse_step is None:
        coarse_step = _default_coarse_step(strategy, n_steps, resolution)
    coarse_step = _number("coarse_step", coarse_step)
    m = _multiple(coarse_step, resolution) if coarse_step > 0 else None
    if m is None or m < 1:
        lower = max(1, math.floor(coarse_step / resolution)) * resolution
        raise _fail("coarse_step", coarse_step, f"it must be a positive whole multiple of"
                    f" resolution = {resolution:g}, so the coarse points lie on the lattice"
                    f" lo + k * resolution", f"use e.g. coarse_step={lower:g}"
                    f" or {lower + resolution:g}")
    return coarse_step, m


def _check_classes(classes) -> tuple | None:
    """``classes`` as a sorted tuple of periods >= 1 (None: every period its own class)."""
    if classes is None:
        return None
    try:
        classes = tuple(sorted({int(python_scalar(c)) for c in classes}))
        ok = classes and all(not isinstance(c, bool) and c >= 1 for c in classes)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise _fail("classes", classes, "it must be None (every period its own class) or a"
                    " non-empty tuple of periods >= 1", "give e.g. classes=(2, 3)")
    return classes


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


def plan_from_options(grid: Mapping, adaptive: Mapping) -> RefinementPlan:
    """The plan of a stored adaptive table (its grid and its options' ``"adaptive"`` entry)."""
    along = adaptive["along"]
    lines = [k for k in grid if k not in (along, "seed")]
    classes = adaptive.get("classes")
    m = _multiple(adaptive["coarse_step"], adaptive["resolution"])
    # Version-1 tables predate continuation and tolerance: plain bisection to one step.
    slack = _multiple(adaptive.get("tolerance", 0), adaptive["resolution"])
    neighbours = adaptive.get("neighbour_keys")
    return RefinementPlan(along, tuple(grid[along]), m, tuple(adaptive["seeds"]),
                          tuple(adaptive["flicker_seeds"]),
                          None if classes is None else tuple(classes),
                          math.prod(len(grid[k]) for k in lines) if lines else 1,
                          adaptive.get("strategy", "bisect"), slack,
                          tuple(len(grid[k]) for k in lines),
                          None if neighbours is None else tuple(lines.index(k)
                                                                for k in neighbours),
                          line_orders({k: grid[k] for k in lines}))


def check_run_options(criterion, transient, batch_size, executor, height_stride, runner,
                      n_compartments) -> tuple[dict, int]:
    """``(task options, batch size)``: the run and analysis options, as ``tg.sweep`` has them."""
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
    return task_options, batch_size
