"""Time-space plots of the compartment c.m. heights (paper, Fig. 5).

For each run a column of two panels: the whole run on top (Fig. 5 a, c), and a zoom of a few
cycles below (b, d), whose time window is marked by a dashed black box in the top panel.
x = time [s], y = compartment position x_j [mm] (or the index j), and the colour is the local c.m.
height z_j [mm]. All panels share one colour scale ("same color code is used for all
subplots"). By default it spans the 0.5-99.5 percentiles of all the heights, so that a few
stray particles do not wash out the contrast.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.patches import Rectangle

from ..analysis.compartments import compartment_com_height_of
from .metadata import new_figure, save_figure


def _extent(time, n_compartments, width, scale):
    dt = time[1] - time[0] if time.shape[0] > 1 else 1.0
    y_top = width * scale if width is not None else n_compartments
    return [time[0] - 0.5 * dt, time[-1] + 0.5 * dt, 0.0, y_top]


def render_time_space(heights: Sequence[np.ndarray], time, path: str | os.PathLike,
                      labels: Sequence[str] | None = ("wet", "dry"), *,
                      zoom: tuple[float, float] | None = None,
                      drive_frequency: float | None = None, zoom_cycles: float = 6.0,
                      width: float | None = None, vmin: float | None = None,
                      vmax: float | None = None, cmap: str = "viridis", sources=None,
                      title: str | None = None, figsize: tuple[float, float] | None = None,
                      dpi: float = 150, kinks: Sequence | None = None) -> str:
    """Time-space plots of compartment c.m. heights, full run and zoom, shared colours.

    Parameters
    ----------
    heights : sequence of (F, N_c) arrays
        z_j(t) per run [m] (``analysis.compartment_com_height``; NaN = empty compartment).
    time : (F,) array or a sequence of them
        Frame times [s].
    labels : sequence of str
        Column titles (Fig. 5: wet, dry).
    zoom : (t0, t1), optional
        Zoom window [s]. By default ``zoom_cycles`` cycles of ``drive_frequency`` [Hz] from the
        middle of the run, or the middle 5 % of the run when no frequency is given.
    width : float, optional
        L_x [m]: label y as x [mm]; otherwise y is the compartment index.
    vmin, vmax : float, optional
        Colour limits [m]; default the 0.5 and 99.5 percentiles of all the heights.
    sources : Trajectories or SimulationConfigs, optional
        Recorded as provenance.
    kinks : sequence of ``analysis.KinkResult`` (or None), optional
        One per run: its tracked kink fronts are drawn on both panels of that run (solid:
        traveling, dashed: standing; ``render.draw_fronts``). Needs ``width``.
    """
    heights = [np.asarray(h, dtype=np.float64) for h in heights]
    if not heights:
        raise ValueError("heights is empty: give at least one (F, N_c) array.")
    times = list(time) if isinstance(time, (list, tuple)) else [time] * len(heights)
    times = [np.asarray(t, dtype=np.float64) for t in times]
    for h, t in zip(heights, times, strict=True):
        if h.ndim != 2 or h.shape[0] != t.shape[0]:
            raise ValueError(f"heights {h.shape} must be (F, N_c) with F = len(time) = "
                             f"{t.shape[0]}.")
    labels = [None] * len(heights) if labels is None else list(labels)
    if len(labels) != len(heights):
        raise ValueError(f"{len(labels)} labels for {len(heights)} runs.")
    every = np.concatenate([h[np.isfinite(h)] for h in heights])
    if every.size == 0:
        raise ValueError("every compartment is empty (all heights are NaN).")
    lo, hi = np.percentile(every, [0.5, 99.5])
    vmin = lo if vmin is None else vmin
    vmax = hi if vmax is None else vmax
    norm = Normalize(vmin=vmin * 1e3, vmax=vmax * 1e3)
    if zoom is None:
        t = times[0]
        t_mid = 0.5 * (t[0] + t[-1])
        span = zoom_cycles / drive_frequency if drive_frequency else 0.05 * (t[-1] - t[0])
        zoom = (t_mid, min(t_mid + span, t[-1]))
    t0, t1 = zoom
    if figsize is None:
        figsize = (5.0 * len(heights) + 1.2, 6.0)
    fig = new_figure(figsize=figsize, dpi=dpi)
    axes = fig.subplots(2, len(heights), squeeze=False)
    scale = 1e3
    y_label = "x [mm]" if width is not None else "compartment j"
    image = None
    for col, (h, t, label) in enumerate(zip(heights, times, labels, strict=True)):
        extent = _extent(t, h.shape[1], width, scale)
        data = np.ma.masked_invalid(h.T * scale)
        full, zoomed = axes[0, col], axes[1, col]
        image = full.imshow(data, origin="lower", aspect="auto", extent=extent, norm=norm,
                            cmap=cmap, interpolation="antialiased")
        full.add_patch(Rectangle((t0, extent[2]), t1 - t0, extent[3] - extent[2], fill=False,
                                 edgecolor="black", linestyle="--", linewidth=1.2,
                                 clip_on=False))
        inside = (t >= t0) & (t <= t1)
        if np.count_nonzero(inside) >= 1:
            zoomed.imshow(data[:, inside], origin="lower", aspect="auto",
                          extent=_extent(t[inside], h.shape[1], width, scale), norm=norm,
                          cmap=cmap, interpolation="nearest")
        if kinks is not None and kinks[col] is not None:
            if width is None:
                raise ValueError("kinks need width= (the fronts are drawn at x [mm]).")
            from .kinks import draw_fronts

            for ax, (lo, hi) in ((full, (t[0], t[-1])), (zoomed, (t0, t1))):
                draw_fronts(ax, kinks[col], units="mm", markers=ax is zoomed)
                ax.set_xlim(lo, hi)
                ax.set_ylim(extent[2], extent[3])
        letter_full, letter_zoom = chr(ord("a") + 2 * col), chr(ord("b") + 2 * col)
        name = f" {label}" if label else ""
        full.set_title(f"({letter_full}){name}", loc="left", fontsize="medium")
        zoomed.set_title(f"({letter_zoom}){name}, {t0:.3f}-{t1:.3f} s", loc="left",
                         fontsize="medium")
        for ax in (full, zoomed):
            ax.set_xlabel("t [s]")
            ax.set_ylabel(y_label)
    fig.colorbar(image, ax=axes.ravel().tolist(), label="compartment c.m. height z_j [mm]")
    if title:
        fig.suptitle(title)
    extra = {"kind": "time_space", "zoom": [float(t0), float(t1)], "labels": labels,
             "vmin": float(vmin), "vmax": float(vmax), "colour": "z_j [mm]"}
    return save_figure(fig, path, sources, labels=labels if sources is not None else None,
                       extra=extra)


def render_time_space_of(trajectories: Sequence, path: str | os.PathLike,
                         labels: Sequence[str] | None = ("wet", "dry"),
                         frame: str = "lab", n_compartments: int = 50, **options) -> str:
    """``render_time_space`` of Trajectories (compartment c.m. heights in ``frame``)."""
    trajectories = list(trajectories)
    heights = [compartment_com_height_of(t, n_compartments, frame) for t in trajectories]
    c = trajectories[0].config
    options.setdefault("drive_frequency", c.frequency)
    options.setdefault("width", c.width)
    options.setdefault("title", f"N = {c.n_particles}, f = {c.frequency:g} Hz,"
                                f" Γ = {c.gamma:g}, N_c = {n_compartments}, {frame} frame")
    return render_time_space(heights, [t.time for t in trajectories], path, labels,
                             sources=trajectories, **options)
