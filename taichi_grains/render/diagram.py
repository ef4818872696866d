"""Stability diagram (paper Fig. 3) and threshold panels (paper Fig. 4) from sweep results.

Full-grid sweeps: ``stability_diagram`` and ``threshold_panels``. Adaptive sweeps
(``tg.adaptive_sweep``): ``adaptive_points`` reads the points actually run and their role from an
``AdaptiveResult``; ``adaptive_stability_diagram`` and ``adaptive_threshold_panels`` draw them
with the band edges of ``adaptive.band_edges``.

Matplotlib ``Figure`` objects on an Agg canvas (``metadata.new_figure``); no pyplot, no Taichi.
Save them with ``metadata.save_figure`` so the configs travel with the PNG.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.patches import Patch, Rectangle

from .metadata import new_figure

PERIOD_COLOURS = {2: "#4caf50", 3: "#e53935", 4: "#8e24aa"}
"""Shading per detected period: doubling green, tripling red (the paper's colours), 4 purple."""

FAILED_COLOUR = "#9e9e9e"


def _cell_edges(values: Sequence[float]) -> np.ndarray:
    v = np.asarray(sorted(values), dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


# A kink present in at least half of the analysis windows is "persistent" (as in the closure study).
KINK_PRESENT = 0.5


def stability_diagram(rows: Sequence[Mapping], x: str = "frequency", y: str = "gamma",
                      model: Mapping | None = None, lid_touch: Mapping | None = None,
                      title: str | None = None, figsize=(9.0, 5.0), dpi: float = 150,
                      kink_fraction: float = KINK_PRESENT):
    """Shade each (x, y) grid cell by its detected period; mark the period-2/3 thresholds.

    Parameters
    ----------
    rows : sequence of mappings
        ``SweepResult.rows`` (needs columns ``x``, ``y``, ``period``, ``status``).
    model : mapping or None
        Single-particle comparison: ``{"frequency": (K,), "gamma": (L,), "period": (K, L)}``
        (period 0 where none was found); its period-2 and period-3 points are overlaid.
    lid_touch : mapping or None
        ``{"frequency": (K,), "gamma": (K,)}``: the estimated first lid contact, drawn as a line.
    kink_fraction : float
        Points whose sweep row has kinks (column ``kink_fraction``, analysis.detect_kinks) in at
        least this fraction of the analysis windows are ringed: where kink wave fronts live.
        Rows without the column (older tables) are not marked.

    Returns
    -------
    matplotlib Figure.
    """
    fig = new_figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    xs = sorted({r[x] for r in rows})
    ys = sorted({r[y] for r in rows})
    xe, ye = _cell_edges(xs), _cell_edges(ys)
    for r in rows:
        i, j = xs.index(r[x]), ys.index(r[y])
        colour = FAILED_COLOUR if r["status"] != 0 else PERIOD_COLOURS.get(r["period"])
        if colour is None:
            continue
        ax.add_patch(Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j],
                               facecolor=colour, alpha=0.45, edgecolor="none",
                               hatch="xx" if r["status"] != 0 else None))
    ax.scatter([r[x] for r in rows], [r[y] for r in rows], s=6, c="k", marker=".",
               label="simulated point")
    _ring_kinked(ax, [r for r in rows if r["status"] == 0], x, y, kink_fraction)
    for period, marker in ((2, "o"), (3, "^")):
        tx, ty = [], []
        for xv in xs:
            hits = [r[y] for r in rows if r[x] == xv and r["period"] == period
                    and r["status"] == 0]
            tx.append(xv)
            ty.append(min(hits) if hits else np.nan)  # NaN breaks the line where none is found
        if np.isfinite(ty).any():
            ax.plot(tx, ty, marker=marker, ls="-", color=PERIOD_COLOURS[period], mec="k",
                    ms=7, label=f"period-{period} threshold (lowest $\\Gamma$)")
    _draw_single_particle(ax, model, lid_touch)
    _finish_diagram(ax, xe, ye, x, y, title)
    return fig


def _ring_kinked(ax, points: Sequence[Mapping], x: str, y: str, threshold: float) -> None:
    """Ring the points whose ``kink_fraction`` (fraction of the analysis windows with a kink,
    analysis.detect_kinks) is at least ``threshold``; points without the value are not ringed."""
    kinked = [p for p in points if np.nan_to_num(p.get("kink_fraction", np.nan)) >= threshold]
    if kinked:
        ax.scatter([p[x] for p in kinked], [p[y] for p in kinked], s=70, facecolors="none",
                   edgecolors="k", linewidths=1.0,
                   label=f"kinks in $\\geq$ {100 * threshold:.0f} % of the windows")


def _draw_single_particle(ax, model: Mapping | None, lid_touch: Mapping | None,
                          shift: float = 0.0) -> None:
    """The single-particle periods 2 and 3 (+, x), ``shift`` along x, and the lid-touch
    estimate (dashed)."""
    if model is not None:
        mf = np.asarray(model["frequency"], float) + shift
        mg = np.asarray(model["gamma"], float)
        mp = np.asarray(model["period"])
        for period, marker in ((2, "+"), (3, "x")):
            fi, gi = np.nonzero(mp == period)
            if fi.size:
                ax.scatter(mf[fi], mg[gi], marker=marker, s=14, lw=0.8,
                           color=PERIOD_COLOURS[period], alpha=0.9,
                           label=f"single particle, period {period}")
    if lid_touch is not None:
        ax.plot(lid_touch["frequency"], lid_touch["gamma"], "k--", lw=1,
                label="lid touch estimate $2\\pi f\\sqrt{2h/g} - 1$")


def _finish_diagram(ax, xe, ye, x: str, y: str, title: str | None,
                    periods: Sequence[int] = (2, 3, 4)) -> None:
    """Limits, labels, the shading legend of ``periods`` beside the axes and the title."""
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel("f [Hz]" if x == "frequency" else x)
    ax.set_ylabel("$\\Gamma$" if y == "gamma" else y)
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color=PERIOD_COLOURS[p], alpha=0.45) for p in periods]
    labels += [f"period {p} (sim.)" for p in periods]
    # Beside the axes: inside, the legend would hide the top-left points.
    ax.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
              frameon=False)
    if title:
        ax.set_title(title, fontsize=9)


def threshold_panels(panels: Sequence[Mapping], ncols: int = 2, figsize=(9.0, 7.0),
                     dpi: float = 150, ylim: tuple[float, float] | None = None):
    """One axis per panel: the period-tripling band [lower, upper] of Gamma against a parameter.

    Each panel is ``{"title": str, "xlabel": str, "series": [{"label", "x", "lower", "upper",
    "step"}, ...]}``; ``lower``/``upper`` are NaN where no point had period 3, ``step`` is the
    Gamma grid step (drawn as the error bar: the true edge lies within half a step below).
    ``ylim`` is the simulated Gamma range; parameter values without period 3 are marked with an
    x at its bottom. A series label has the same colour and marker in every panel, and one
    legend below the panels names them (a legend inside a panel covered its points).
    """
    n = len(panels)
    nrows = max(1, math.ceil(n / ncols))
    fig = new_figure(figsize=figsize, dpi=dpi)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    markers = "so^Dv"
    order = list(dict.fromkeys(s["label"] for panel in panels for s in panel["series"]))
    for ax, panel in zip(axes, panels):
        for k, s in enumerate(panel["series"]):
            xv = np.asarray(s["x"], float)
            lo = np.asarray(s["lower"], float)
            hi = np.asarray(s["upper"], float)
            err = 0.5 * float(s.get("step", 0.0) or 0.0)
            shift = (k - 0.5 * (len(panel["series"]) - 1)) * 0.01 * (np.ptp(xv) or 1.0)
            # The same colour for a law in every panel (dry orange, wet blue).
            marker = markers[order.index(s["label"]) % len(markers)]
            line = ax.errorbar(xv + shift, lo, yerr=err, marker=marker,
                               ls="-", capsize=2, label=f"{s['label']} lower",
                               color=SERIES_COLOURS.get(s["label"], f"C{k}"))
            ax.errorbar(xv + shift, hi, yerr=err, marker=marker, ls=":",
                        mfc="none", capsize=2, color=line[0].get_color(),
                        label=f"{s['label']} upper")
            ok = np.isfinite(lo) & np.isfinite(hi)
            if np.any(ok):
                ax.fill_between(xv[ok], lo[ok], hi[ok], color=line[0].get_color(), alpha=0.12)
            missing = ~np.isfinite(lo)
            if np.any(missing):
                bottom = ylim[0] if ylim is not None else np.nanmin(np.r_[lo, hi, np.inf])
                bottom = 0.0 if not np.isfinite(bottom) else bottom
                ax.plot(xv[missing] + shift, np.full(missing.sum(), bottom), "x",
                        color=line[0].get_color(), label=f"{s['label']}: no period 3")
        if ylim is not None:
            pad = 0.05 * (ylim[1] - ylim[0] or 1.0)
            ax.set_ylim(ylim[0] - pad, ylim[1] + pad)
        ax.set_title(panel["title"], fontsize=9)
        ax.set_xlabel(panel["xlabel"])
        ax.set_ylabel("$\\Gamma$ of period 3")
    for ax in axes[n:]:
        ax.set_visible(False)
    entries: dict = {}
    for ax in axes[:n]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    # One column per law (matplotlib fills legend columns first): its lower and upper edge,
    # then its values without period 3.
    wanted = [f"{lab}{end}" for lab in order for end in (" lower", " upper", ": no period 3")]
    labels = [lab for lab in wanted if lab in entries]
    if labels:
        fig.legend([entries[lab] for lab in labels], labels, loc="outside lower center",
                   ncol=len(order), fontsize=7, frameon=False)
    return fig


# ----------------------------------------------------------------------------- adaptive sweeps
ROLE_MARKERS = {"coarse": ("o", "coarse grid"), "refine": ("s", "bisection"),
                "hint": ("D", "neighbouring line's band (hint)"),
                "end": ("^", "deferred upper range end (staggered)"),
                "flicker": ("*", "flickered: extra seeds, majority")}
"""Marker and legend text per ``adaptive_role`` of a point (``adaptive_points``)."""

ROLES = tuple(ROLE_MARKERS)


def adaptive_points(result) -> list[dict]:
    """The finished lattice points of an ``AdaptiveResult``, each with the role it ran in.

    Returns ``AdaptiveResult.points()`` entries (line values, the swept value, ``"class"`` =
    majority class, ``"flicker"``, ``"indices"``, ...) with ``"role"`` added: ``"flicker"``
    where extra seeds ran, else the ``adaptive_role`` of the primary seed's run (``"coarse"``,
    ``"refine"``, ``"hint"`` or ``"end"``: the upper range end a staggered line ran late); and
    ``"kink_fraction"``: the mean over the point's successful runs of their fraction of analysis
    windows with a kink (NaN where no run has the column, e.g. a table of a fake runner).
    """
    points = getattr(result, "points", None)
    if not callable(points) or not hasattr(result, "rows"):
        raise TypeError(f"adaptive_points(result={type(result).__name__}) is invalid: give the"
                        " AdaptiveResult of tg.adaptive_sweep (or AdaptiveResult.load(path)).")
    rows = {r["index"]: r for r in result.rows}
    out = []
    for p in points():
        first = rows[p["indices"][0]]
        role = "flicker" if p["flicker"] else first.get("adaptive_role", "coarse")
        kinks = [rows[i].get("kink_fraction", np.nan) for i in p["indices"]
                 if rows[i]["status"] == 0]
        kinks = [float(k) for k in kinks if np.isfinite(k)]
        out.append(dict(p, role=role, kink_fraction=float(np.mean(kinks)) if kinks else np.nan))
    return out


def _check_roles(points: Sequence[Mapping]) -> None:
    bad = sorted({str(p.get("role")) for p in points} - set(ROLES))
    if bad:
        raise ValueError(f"points have role(s) {bad}: each point's 'role' must be one of"
                         f" {ROLES} (adaptive_points(result) sets it).")


def _class_colour(cls: int) -> str | None:
    """Cell colour of a majority class: the period's, gray for a failed run (class 0)."""
    return FAILED_COLOUR if cls == 0 else PERIOD_COLOURS.get(cls)


def _shade_points(ax, points, x, y, xs, ys, xe, ye) -> None:
    """One shaded cell per point run, coloured by its majority class (as the full grid's)."""
    for p in points:
        i, j = _lattice_position(xs, p[x], x), _lattice_position(ys, p[y], y)
        colour = _class_colour(int(p["class"]))
        if colour is not None:
            ax.add_patch(Rectangle((xe[i], ye[j]), xe[i + 1] - xe[i], ye[j + 1] - ye[j],
                                   facecolor=colour, alpha=0.45, edgecolor="none",
                                   hatch="xx" if p["class"] == 0 else None))


def _lattice_position(values: Sequence[float], value: float, name: str) -> int:
    for k, v in enumerate(values):
        if math.isclose(v, value, rel_tol=1e-9, abs_tol=1e-12):
            return k
    raise ValueError(f"a point has {name} = {value!r}, which is not on the lattice {list(values)}:"
                     " give the lattice the sweep ran on (AdaptiveResult.grid).")


def _draw_lattice(ax, points, x, y, xs, ys) -> None:
    """Faint dots at the lattice points the refinement never ran; role markers at the others."""
    run = {(_lattice_position(xs, p[x], x), _lattice_position(ys, p[y], y)) for p in points}
    empty = [(xv, yv) for i, xv in enumerate(xs) for j, yv in enumerate(ys) if (i, j) not in run]
    if empty:
        ex, ey = zip(*empty)
        ax.scatter(ex, ey, s=5, c="#bdbdbd", marker=".", label="lattice point, not run")
    for role, (marker, text) in ROLE_MARKERS.items():
        mine = [p for p in points if p["role"] == role]
        if mine:
            ax.scatter([p[x] for p in mine], [p[y] for p in mine], s=40 if role == "flicker"
                       else 16, marker=marker, facecolors="k" if role == "coarse" else "none",
                       edgecolors="k", linewidths=0.7, label=f"run: {text}")


def _draw_edges(ax, edges: Mapping, shift: float) -> None:
    """Per period, the reported lower and upper band edges of each line with their errors.

    Period 2 is drawn ``shift`` left of each line, period 3 ``shift`` right, so neither bar
    hides the run markers at the line itself. No line joins the lines: the edges are measured
    per line, and a line between them would read as an interpolation.
    """
    for period, per_line in sorted(edges.items()):
        colour = PERIOD_COLOURS.get(period, "k")
        offset = -shift if period == 2 else shift
        keys = sorted(per_line)
        xv = np.array(keys * 2, float) + offset
        yv = np.array([per_line[k][f"{side}_edge"] for side in ("lower", "upper")
                       for k in keys], float)
        err = np.array([per_line[k][f"{side}_error"] for side in ("lower", "upper")
                        for k in keys], float)
        if not np.isfinite(yv).any():
            continue
        ax.errorbar(xv, yv, yerr=np.nan_to_num(err), ls="none", color=colour, marker="_",
                    ms=9, mew=1.5, capsize=2, lw=1.2,
                    label=f"period-{period} band edges $\\pm$ error")


def adaptive_stability_diagram(points: Sequence[Mapping], lattice: Mapping[str, Sequence[float]],
                               edges: Mapping[int, Mapping] | None = None, x: str = "frequency",
                               y: str = "gamma", model: Mapping | None = None,
                               lid_touch: Mapping | None = None, title: str | None = None,
                               figsize=(9.0, 5.0), dpi: float = 150,
                               kink_fraction: float = KINK_PRESENT):
    """The stability diagram of an adaptive sweep: the points run, the lattice left out, edges.

    Parameters
    ----------
    points : sequence of mappings
        ``adaptive_points(result)``: per point run, ``x``, ``y``, ``"class"`` (majority period,
        0 failed, -1 other) and ``"role"`` (coarse, refine, hint or flicker). Each is shaded by
        its class as ``stability_diagram`` shades a grid cell and marked by its role (filled
        circle coarse, square bisection, diamond hint, star flicker).
    lattice : mapping
        ``{x: values, y: values}``, the full lattice (``AdaptiveResult.grid``); lattice points
        not run are faint dots.
    edges : mapping or None
        ``{period: band_edges(result, x, period)}``; the ``lower_edge``/``upper_edge`` of each
        line with ``lower_error``/``upper_error`` as error bars (in units of ``y``).
    model, lid_touch, title, figsize, dpi, kink_fraction
        As for ``stability_diagram``: points whose ``kink_fraction`` (``adaptive_points``) is at
        least ``kink_fraction`` are ringed.

    Returns
    -------
    matplotlib Figure.
    """
    _check_roles(points)
    for key in (x, y):
        if key not in lattice or not len(lattice[key]):
            raise ValueError(f"lattice = {{{', '.join(map(repr, lattice))}}} has no values for"
                             f" {key!r}: give the sweep's grid, e.g. AdaptiveResult.grid.")
    xs, ys = sorted(float(v) for v in lattice[x]), sorted(float(v) for v in lattice[y])
    xe, ye = _cell_edges(xs), _cell_edges(ys)
    fig = new_figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot(1, 1, 1)
    _shade_points(ax, points, x, y, xs, ys, xe, ye)
    _draw_lattice(ax, points, x, y, xs, ys)
    _ring_kinked(ax, points, x, y, kink_fraction)
    cell = float(np.min(np.diff(xs))) if len(xs) > 1 else 1.0
    # Edges at +-0.3 cell and the single particle at -0.14 cell: apart from the run markers.
    _draw_edges(ax, edges or {}, 0.3 * cell)
    _draw_single_particle(ax, model, lid_touch, shift=-0.14 * cell)
    # Only the periods that occur among the runs get a shading legend entry.
    present = sorted({int(p["class"]) for p in points if int(p["class"]) in PERIOD_COLOURS})
    _finish_diagram(ax, xe, ye, x, y, title, periods=present)
    return fig


def adaptive_threshold_panels(panels: Sequence[Mapping], ncols: int = 2, figsize=(9.0, 7.5),
                              dpi: float = 150, ylim: tuple[float, float] | None = None,
                              period: int = 3):
    """One axis per panel: the period-``period`` band of Gamma of adaptive sweeps against a
    parameter, with the Gamma values actually run.

    Each panel is ``{"title", "xlabel", "series": [{"label", "x", "lower", "upper",
    "lower_error", "upper_error", "runs"}, ...]}``: per parameter value ``x``, the reported edges
    (``band_edges``' ``lower_edge``/``upper_edge``, NaN where no point had the period) with their
    errors as error bars, and ``runs`` = ``[[(gamma, class), ...] per x]`` (small markers:
    filled where the class is ``period``, hollow otherwise). ``ylim`` is the Gamma range of the
    lattice; values without the period get an x at its bottom. One legend below the panels.
    """
    for panel in panels:
        for s in panel["series"]:
            sizes = {k: len(s[k]) for k in ("x", "lower", "upper", "lower_error",
                                             "upper_error", "runs")}
            if len(set(sizes.values())) != 1:
                raise ValueError(f"series {s.get('label')!r} of panel {panel.get('title')!r}"
                                 f" has lists of lengths {sizes}: give one entry per x value.")
    n = len(panels)
    nrows = max(1, math.ceil(n / ncols))
    fig = new_figure(figsize=figsize, dpi=dpi)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, panel in zip(axes, panels):
        for k, s in enumerate(panel["series"]):
            _draw_adaptive_series(ax, s, k, len(panel["series"]), ylim, period)
        if ylim is not None:
            pad = 0.06 * (ylim[1] - ylim[0] or 1.0)
            ax.set_ylim(ylim[0] - pad, ylim[1] + pad)
        ax.set_title(panel["title"], fontsize=9)
        ax.set_xlabel(panel["xlabel"])
        ax.set_ylabel(f"$\\Gamma$ of period {period}")
    for ax in axes[n:]:
        ax.set_visible(False)
    _legend_below(fig, axes[:n], period)
    return fig


SERIES_MARKERS = "os^Dv"
SERIES_COLOURS = {"dry": "#ef6c00", "wet": "#1565c0"}
"""Series colour by label, the same in every panel (others: matplotlib's cycle)."""


def _draw_adaptive_series(ax, s: Mapping, k: int, n_series: int, ylim, period: int) -> None:
    """One series: shaded band, edges with error bars, and the Gamma values run (small dots)."""
    xv = np.asarray(s["x"], float)
    lo, hi = np.asarray(s["lower"], float), np.asarray(s["upper"], float)
    # Series side by side at one x, so their error bars and run dots stay apart.
    shift = (k - 0.5 * (n_series - 1)) * 0.04 * (np.ptp(xv) or 1.0)
    marker = SERIES_MARKERS[k % len(SERIES_MARKERS)]
    colour = SERIES_COLOURS.get(s["label"], f"C{k}")
    ok = np.isfinite(lo) & np.isfinite(hi)
    # No legend entry for an edge that is nowhere found (it draws nothing).
    ax.errorbar(xv + shift, lo, yerr=np.nan_to_num(np.asarray(s["lower_error"], float)),
                marker=marker, ls="-", capsize=2, ms=5, color=colour,
                label=f"{s['label']}: lower edge" if ok.any() else None)
    ax.errorbar(xv + shift, hi, yerr=np.nan_to_num(np.asarray(s["upper_error"], float)),
                marker=marker, ls=":", mfc="none", capsize=2, ms=5, color=colour,
                label=f"{s['label']}: upper edge" if ok.any() else None)
    if np.any(ok):
        ax.fill_between(xv[ok] + shift, lo[ok], hi[ok], color=colour, alpha=0.12)
    # The runs sit beside the edges' markers, on the outer side of a series, so both stay
    # visible and two series' dots never mix.
    dx = (-1.0 if shift < 0 else 1.0) * 0.025 * (np.ptp(xv) or 1.0)
    for xi, runs in zip(xv + shift + dx, s["runs"]):
        hit = [g for g, c in runs if c == period]
        miss = [g for g, c in runs if c != period]
        ax.plot([xi] * len(hit), hit, ".", ms=3.5, color=colour)
        ax.plot([xi] * len(miss), miss, ".", ms=3.5, mfc="none", mec="#757575", mew=0.6)
    missing = ~np.isfinite(lo)
    if np.any(missing):
        # Just below the lattice, in the axes' bottom margin: clear of the lowest run dot.
        bottom = ylim[0] - 0.035 * (ylim[1] - ylim[0] or 1.0) if ylim is not None else 0.0
        ax.plot(xv[missing] + shift, np.full(missing.sum(), bottom), "x", color=colour,
                label=f"{s['label']}: no period {period}")


def _legend_below(fig, axes, period: int) -> None:
    """One legend for all panels below them (labels merged), plus the run-marker key."""
    from matplotlib.lines import Line2D

    seen: dict = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(label, h)
    handles, labels = list(seen.values()), list(seen)
    handles += [Line2D([], [], ls="none", marker=".", ms=6, color="k"),
                Line2D([], [], ls="none", marker=".", ms=6, mfc="none", mec="#757575")]
    labels += [f"$\\Gamma$ run, period {period}", "$\\Gamma$ run, other class"]
    # "outside": constrained layout shrinks the panels to make room, so nothing overlaps.
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)),
               fontsize=7, frameon=False)
