"""Rescaled granular temperature against time (paper, Fig. 6).

T~(t) = T_bar(t) / v0^2 for each run, with its steady-state mean as a dashed line of the same
colour (the paper: T~_dry = 0.061, T~_wet = 0.039 at f = 70 Hz, Gamma = 30).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from ..analysis.compartments import rescaled_temperature_of
from ..analysis.steady import default_transient, steady_state_start
from .metadata import new_figure, save_figure


def render_temperature(time, series: Sequence[np.ndarray], path: str | os.PathLike,
                       labels: Sequence[str] | None = ("dry", "wet"), *,
                       transient: float | None = 0.0, sources=None, title: str | None = None,
                       figsize: tuple[float, float] = (7.0, 3.5), dpi: float = 150) -> str:
    """Plot T~(t) per run with dashed lines at the means; returns ``path``.

    Parameters
    ----------
    time : (F,) array or a sequence of them
        Frame times [s].
    series : sequence of (F,) arrays
        T~ per frame [-] (``analysis.rescaled_temperature``).
    labels : sequence of str
        Legend names; the legend also gives each mean.
    transient : float or None
        Frames with t < transient [s] are left out of the plot and of the means (None: the
        default max(0.5 s, 35 cycles) needs a frequency, so None means 0.5 s here).
    sources : Trajectories or SimulationConfigs, optional
        Recorded as provenance.
    """
    series = [np.asarray(s, dtype=np.float64) for s in series]
    if not series:
        raise ValueError("series is empty: give at least one T~ array.")
    times = list(time) if isinstance(time, (list, tuple)) else [time] * len(series)
    labels = [f"run {k}" for k in range(len(series))] if labels is None else list(labels)
    if len(labels) != len(series) or len(times) != len(series):
        raise ValueError(f"{len(series)} series need as many labels and time arrays.")
    fig = new_figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot()
    means = {}
    top = 0.0
    for k, (t, s, label) in enumerate(zip(times, series, labels, strict=True)):
        t = np.asarray(t, dtype=np.float64)
        start = steady_state_start(t, transient)
        t, s = t[start:], s[start:]
        colour = f"C{k % 10}"
        mean = float(np.nanmean(s))
        std = float(np.nanstd(s))
        means[str(label)] = {"mean": mean, "std": std}
        top = max(top, float(np.nanmax(s)) if np.any(np.isfinite(s)) else 0.0)
        ax.plot(t, s, lw=0.6, color=colour, label=f"{label}: mean {mean:.3f}, std {std:.3f}")
        ax.axhline(mean, color=colour, ls="--", lw=1.4, zorder=5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\tilde T = \bar T / v_0^2$ [-]")
    ax.set_ylim(0, 1.4 * top if top > 0 else 1.0)  # room for the legend above the data
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(title or "Rescaled granular temperature", fontsize="medium")
    extra = {"kind": "temperature", "transient": transient, "means": means}
    return save_figure(fig, path, sources, labels=labels if sources is not None else None,
                       extra=extra)


def render_temperature_of(trajectories: Sequence, path: str | os.PathLike,
                          labels: Sequence[str] | None = ("dry", "wet"),
                          transient: float | None = None, n_compartments: int = 50,
                          min_count: int = 2, **options) -> str:
    """``render_temperature`` of Trajectories; ``transient`` None: max(0.5 s, 35 cycles)."""
    trajectories = list(trajectories)
    c = trajectories[0].config
    if transient is None:
        transient = default_transient(c.frequency)
    series = [rescaled_temperature_of(t, n_compartments, min_count) for t in trajectories]
    options.setdefault("title", f"Rescaled granular temperature, N = {c.n_particles},"
                                f" f = {c.frequency:g} Hz, Γ = {c.gamma:g}, N_c = {n_compartments}")
    return render_temperature([t.time for t in trajectories], series, path, labels,
                              transient=transient, sources=trajectories, **options)
