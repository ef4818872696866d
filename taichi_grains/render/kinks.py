"""Kink maps: the f_d/n phase of every compartment over time, with the tracked fronts.

``render_kink_map`` draws a ``analysis.KinkResult`` (docs/kinks.md) as a time-space plot in the
convention of ``time_space`` (Fig. 5): x = time [s], y = compartment position x [mm] (or the
index j). The colour is the phase phi_j mod 2 pi on the cyclic 'twilight' map, so regions one
collision cycle apart (2 pi/n) have clearly different colours and a phase that wraps does not
jump; cells with no significant f_d/n component are grey. The persistent fronts are lines
(solid: traveling, dashed: standing), broken where they cross the periodic boundary. A lower
panel shows the number of fronts per window.

Helpers for other figures:

* ``draw_fronts(ax, result)``: the fronts as lines on any time-space axes (Fig. 5 panels);
* ``draw_region_labels(ax, result, time)``: "I", "II", ... at the centres of the regions that
  collide in different cycles, on a snapshot's x axis (Fig. 1), from
  ``analysis.region_labels``.
"""

from __future__ import annotations

import math
import os
from fractions import Fraction

import numpy as np
from matplotlib import colormaps
from matplotlib import patheffects as pe
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..analysis.kinks import KinkResult, region_labels
from .metadata import new_figure, save_figure

NO_PHASE_COLOR = "#9a9a9a"
FRONT_COLOR = "black"
ROMAN = ("I", "II", "III", "IV", "V", "VI", "VII", "VIII")
POSITION_UNITS = ("mm", "m", "compartment")


def _position_scale(result: KinkResult, units: str) -> tuple[float, str]:
    if units == "mm":
        return 1e3, "x [mm]"
    if units == "m":
        return 1.0, "x [m]"
    if units == "compartment":
        return result.n_compartments / result.width, "compartment j"
    raise ValueError(f"units = {units!r} is invalid: it must be one of {POSITION_UNITS}.")


def _check_result(result) -> KinkResult:
    if not isinstance(result, KinkResult):
        raise TypeError(f"result is a {type(result).__name__}: expected the KinkResult of"
                        " analysis.detect_kinks(...) or detect_kinks_of(traj).")
    return result


def _segments(times, positions, width):
    """Split a periodic track where it wraps, so no line crosses the whole plot."""
    cut = np.flatnonzero(np.abs(np.diff(positions)) > 0.5 * width) + 1
    return zip(np.split(times, cut), np.split(positions, cut))


def draw_fronts(ax, result: KinkResult, *, units: str = "mm", time_axis: str = "x",
                color=FRONT_COLOR, linewidth: float = 1.6, outline: bool = True,
                markers: bool = True) -> list:
    """Draw the persistent fronts of ``result`` on a time-space ``Axes``; return the lines.

    Parameters
    ----------
    ax : matplotlib Axes
        Time in seconds on ``time_axis`` ("x", as in ``render_time_space``, or "y"), position
        on the other in ``units`` ("mm", "m" or "compartment" index units).
    color, linewidth : line style; traveling fronts are solid, standing ones dashed.
    outline : bool
        A thin white outline, so the lines show on dark and light backgrounds.
    markers : bool
        Small dots at the windows where the kink was detected (not at bridged gaps).
    """
    result = _check_result(result)
    if time_axis not in ("x", "y"):
        raise ValueError(f"time_axis = {time_axis!r} is invalid: it must be 'x' or 'y'.")
    scale, _ = _position_scale(result, units)
    effects = [pe.Stroke(linewidth=linewidth + 1.6, foreground="white"), pe.Normal()] \
        if outline else None
    lines = []
    for front in result.fronts:
        style = "-" if front.traveling else "--"
        for t, x in _segments(front.times, front.positions, result.width):
            a, b = (t, x * scale) if time_axis == "x" else (x * scale, t)
            (line,) = ax.plot(a, b, linestyle=style, color=color, linewidth=linewidth,
                              path_effects=effects, zorder=4)
            lines.append(line)
        if markers:
            t, x = front.times[front.detected], front.positions[front.detected] * scale
            a, b = (t, x) if time_axis == "x" else (x, t)
            (dots,) = ax.plot(a, b, linestyle="none", marker="o", markersize=2.2, color=color,
                              zorder=5)
            lines.append(dots)
    return lines


def _region_runs(labels) -> list:
    """(label, first, length) of each run of one label around the ring of compartments.

    Compartments with no phase (-1, often the one at a front) do not split a run; a run may
    wrap through j = 0 (then first + length > N_c).
    """
    n = labels.shape[0]
    runs = []
    for j in np.flatnonzero(labels >= 0):
        if runs and runs[-1][0] == labels[j]:
            runs[-1][2] = int(j)
        else:
            runs.append([int(labels[j]), int(j), int(j)])
    if len(runs) > 1 and runs[0][0] == runs[-1][0]:
        last = runs.pop()
        runs[0] = [last[0], last[1], runs[0][2] + n]
    return [(label, first, last - first + 1) for label, first, last in runs]


def draw_region_labels(ax, result: KinkResult, time: float, *, units: str = "mm",
                       y: float = 1.0, min_width: int = 3, fontsize="medium",
                       color="black") -> list:
    """Write "I", "II", ... over the regions of different collision cycle at ``time`` [s].

    The x axis of ``ax`` is the position in ``units`` (a snapshot, Fig. 1); the labels sit at
    height ``y`` in axes fractions (default 1: just above the panel, clear of the grains and the
    lid; 0.9 puts them inside). Region I is the majority cycle (label 0 of
    ``analysis.region_labels``), II collides one drive cycle later, III two (modulo n).
    Contiguous runs of one label narrower than ``min_width`` compartments are not labelled.
    Returns the Text objects.
    """
    result = _check_result(result)
    scale, _ = _position_scale(result, units)
    labels = region_labels(result, time)
    n = labels.shape[0]
    runs = _region_runs(labels)
    # A run narrower than min_width (a flicker inside a region) is dropped, and the runs on
    # both sides of it, if of one label, become one region.
    short = [r for r in runs if r[2] < min_width]
    if short:
        labels = labels.copy()
        for _, first, length in short:
            labels[np.arange(first, first + length) % n] = -1
        runs = _region_runs(labels)
    transform = ax.get_xaxis_transform()
    dx = result.width / n
    texts = []
    for label, first, length in runs:
        centre = np.mod((first + 0.5 * length) * dx, result.width) * scale
        name = ROMAN[label] if label < len(ROMAN) else str(label + 1)
        texts.append(ax.text(centre, y, name, transform=transform, ha="center",
                             va="bottom" if y >= 1.0 else "center", clip_on=False,
                             fontsize=fontsize, color=color, fontweight="bold",
                             path_effects=[pe.withStroke(linewidth=2.5, foreground="white")]))
    return texts


def _phase_ticks(period: int):
    """Ticks at k 2 pi/n, labelled as reduced fractions of pi (0, 2π/3, 4π/3, 2π)."""
    ticks, names = [], []
    for k in range(period + 1):
        ratio = Fraction(2 * k, period)
        top = "" if ratio.numerator == 1 else str(ratio.numerator)
        if ratio == 0:
            name = "0"
        elif ratio.denominator == 1:
            name = f"{top}π"
        else:
            name = f"{top}π/{ratio.denominator}"
        ticks.append(2 * math.pi * k / period)
        names.append(name)
    return ticks, names


def render_kink_map(result: KinkResult, path: str | os.PathLike, *, title: str | None = None,
                    sources=None, labels=None, units: str = "mm",
                    show_candidates: bool = False, show_count: bool = True,
                    cmap: str = "twilight", figsize: tuple[float, float] | None = None,
                    dpi: float = 150) -> str:
    """Time-space map of the f_d/n phase with the fronts drawn on it; returns ``path``.

    Parameters
    ----------
    result : KinkResult
        From ``analysis.detect_kinks`` or ``detect_kinks_of``.
    path : str or PathLike
        Output file (.png, .pdf, .svg); provenance embedded and in ``<name>.json``.
    title : str, optional
        Figure title (default: the front count, speed and the period).
    sources : Trajectory, SimulationConfig, or a sequence of them, optional
        Recorded as provenance (``metadata.save_figure``); ``labels`` names them.
    units : {"mm", "m", "compartment"}
        Position axis.
    show_candidates : bool
        Also mark every single-window kink (small crosses), persistent or not.
    show_count : bool
        A lower panel with the number of fronts per window.
    """
    result = _check_result(result)
    scale, y_label = _position_scale(result, units)
    if figsize is None:
        figsize = (9.0, 5.6 if show_count else 4.4)
    fig = new_figure(figsize=figsize, dpi=dpi)
    if show_count:
        ax, ax_count = fig.subplots(2, 1, sharex=True, height_ratios=[3.2, 1.0])
    else:
        ax, ax_count = fig.add_subplot(), None
    t = result.window_time
    n_win = result.n_windows
    hop = result.hop if n_win > 1 else result.window_duration
    extent = [t[0] - 0.5 * hop, t[-1] + 0.5 * hop, 0.0, result.width * scale] if n_win \
        else [0.0, 1.0, 0.0, result.width * scale]
    colours = colormaps[cmap].with_extremes(bad=NO_PHASE_COLOR)
    norm = Normalize(vmin=0.0, vmax=2 * math.pi)
    image = ax.imshow(np.ma.masked_invalid(np.mod(result.phase.T, 2 * math.pi)), origin="lower",
                      aspect="auto", extent=extent, cmap=colours, norm=norm,
                      interpolation="nearest")
    if show_candidates:
        for w, xs in enumerate(result.candidates):
            if len(xs):
                ax.plot(np.full(len(xs), t[w]), np.asarray(xs) * scale, linestyle="none",
                        marker="x", markersize=3, color="white", markeredgewidth=0.8, zorder=3)
    draw_fronts(ax, result, units=units)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_ylabel(y_label)
    handles = [Line2D([], [], color=FRONT_COLOR, linestyle="-", label="traveling front"),
               Line2D([], [], color=FRONT_COLOR, linestyle="--", label="standing front"),
               Patch(facecolor=NO_PHASE_COLOR, label=f"no significant f_d/{result.period}")]
    if show_candidates:
        handles.append(Line2D([], [], color="white", marker="x", linestyle="none",
                              markeredgecolor="black", label="kink in one window"))
    fig.legend(handles=handles, loc="outside lower center", ncols=len(handles),
               fontsize="small", frameon=False)
    ticks, names = _phase_ticks(result.period)
    bar = fig.colorbar(image, ax=[a for a in (ax, ax_count) if a is not None], ticks=ticks,
                       label=f"phase of the f_d/{result.period} component [rad]")
    bar.ax.set_yticklabels(names)
    if not result.has_period:
        ax.text(0.5, 0.5, f"no period-{result.period} component", transform=ax.transAxes,
                ha="center", va="center", fontsize="large",
                bbox=dict(facecolor="white", alpha=0.85, edgecolor="none"))
    if ax_count is not None:
        ax_count.step(t, result.count, where="mid", color="black", linewidth=1.0)
        ax_count.set_ylabel("fronts")
        top = int(result.count.max()) if result.count.size else 0
        ax_count.set_ylim(-0.3, max(top, 1) + 0.5)
        ax_count.yaxis.get_major_locator().set_params(integer=True)
        ax_count.set_xlabel("t [s]")
    else:
        ax.set_xlabel("t [s]")
    if title is None and not result.has_period:
        title = (f"f_d/{result.period} phase, N_c = {result.n_compartments}: no"
                 f" period-{result.period} component ({result.coverage:.1%} of the cells"
                 " significant)")
    elif title is None:
        speed = result.front_speed
        speed_text = f", mean |v| = {speed * 1e3:.3g} mm/s" if math.isfinite(speed) else ""
        title = (f"f_d/{result.period} phase, N_c = {result.n_compartments}: {result.n_fronts}"
                 f" fronts ({len(result.traveling_fronts)} traveling), mean count"
                 f" {result.mean_count:.2g}{speed_text}")
    if title:
        ax.set_title(title, loc="left", fontsize="medium")
    extra = {"kind": "kink_map", "period": result.period,
             "drive_frequency": result.drive_frequency, "has_period": result.has_period,
             "coverage": result.coverage, "n_fronts": result.n_fronts,
             "n_traveling": len(result.traveling_fronts), "mean_count": result.mean_count,
             "front_speed": result.front_speed if math.isfinite(result.front_speed) else None,
             "parameters": result.parameters, "colour": "phase mod 2 pi [rad]"}
    return save_figure(fig, path, sources, labels=labels, extra=extra)
