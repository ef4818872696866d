"""Stability diagram (paper Fig. 3) and threshold panels (paper Fig. 4) from sweep results.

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
    kinked = [r for r in rows if r["status"] == 0
              and np.nan_to_num(r.get("kink_fraction", np.nan)) >= kink_fraction]
    if kinked:
        ax.scatter([r[x] for r in kinked], [r[y] for r in kinked], s=70, facecolors="none",
                   edgecolors="k", linewidths=1.0,
                   label=f"kinks in $\\geq$ {100 * kink_fraction:.0f} % of the windows")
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
    if model is not None:
        mf = np.asarray(model["frequency"], float)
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
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_xlabel("f [Hz]" if x == "frequency" else x)
    ax.set_ylabel("$\\Gamma$" if y == "gamma" else y)
    handles, labels = ax.get_legend_handles_labels()
    handles += [Patch(color=PERIOD_COLOURS[p], alpha=0.45) for p in (2, 3, 4)]
    labels += ["period 2 (sim.)", "period 3 (sim.)", "period 4 (sim.)"]
    # Beside the axes: inside, the legend would hide the top-left points.
    ax.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0),
              frameon=False)
    if title:
        ax.set_title(title, fontsize=9)
    return fig


def threshold_panels(panels: Sequence[Mapping], ncols: int = 2, figsize=(9.0, 7.0),
                     dpi: float = 150, ylim: tuple[float, float] | None = None):
    """One axis per panel: the period-tripling band [lower, upper] of Gamma against a parameter.

    Each panel is ``{"title": str, "xlabel": str, "series": [{"label", "x", "lower", "upper",
    "step"}, ...]}``; ``lower``/``upper`` are NaN where no point had period 3, ``step`` is the
    Gamma grid step (drawn as the error bar: the true edge lies within half a step below).
    ``ylim`` is the simulated Gamma range; parameter values without period 3 are marked with an
    x at its bottom.
    """
    n = len(panels)
    nrows = max(1, math.ceil(n / ncols))
    fig = new_figure(figsize=figsize, dpi=dpi)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    markers = "os^Dv"
    for ax, panel in zip(axes, panels):
        for k, s in enumerate(panel["series"]):
            xv = np.asarray(s["x"], float)
            lo = np.asarray(s["lower"], float)
            hi = np.asarray(s["upper"], float)
            err = 0.5 * float(s.get("step", 0.0) or 0.0)
            shift = (k - 0.5 * (len(panel["series"]) - 1)) * 0.01 * (np.ptp(xv) or 1.0)
            line = ax.errorbar(xv + shift, lo, yerr=err, marker=markers[k % len(markers)],
                               ls="-", capsize=2, label=f"{s['label']} lower")
            ax.errorbar(xv + shift, hi, yerr=err, marker=markers[k % len(markers)], ls=":",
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
        ax.legend(fontsize=6)
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig
