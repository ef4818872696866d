"""Snapshots of the layer (paper, Fig. 1): disks to scale, the container, compartment c.m.s.

Each panel shows one frame in the lab frame: every particle as a disk of its true diameter (an
``EllipseCollection`` in data units on equal axes, with periodic images across x = 0 and L_x), the
container bottom z_c(t) and lid z_c(t) + L_z as lines, and the local c.m. height of each of the
N_c = 50 compartments as a gray cross (``analysis.compartment_com_height``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.collections import EllipseCollection

from ..analysis.compartments import N_COMPARTMENTS, compartment_centres, compartment_com_height
from ..io.trajectory import Trajectory
from ._common import Scene, length_scale, scene_of
from .metadata import new_figure, save_figure, title_parameters

PARTICLE_COLOR = "#1f77b4"
WALL_COLOR = "#333333"
CROSS_COLOR = "#808080"


def draw_snapshot(ax, position, container_z: float, width: float, height: float,
                  diameter: float, *, amplitude: float = 0.0, units: str = "mm",
                  n_compartments: int | None = N_COMPARTMENTS,
                  particle_color=PARTICLE_COLOR, wall_color=WALL_COLOR,
                  cross_color=CROSS_COLOR, label: str | None = None) -> None:
    """Draw one frame onto a matplotlib ``Axes``.

    Parameters
    ----------
    ax : matplotlib Axes
    position : (N, 2) array
        Centres (x, z), lab frame [m].
    container_z : float
        Bottom height z_c at this frame [m]; the lid is at z_c + ``height``.
    width, height, diameter : float
        L_x, L_z and d [m].
    amplitude : float
        Driving amplitude A [m]; the z range shown is [-A, L_z + A] plus half a diameter.
    units : {"mm", "d", "m"}
        Axis units.
    n_compartments : int or None
        Compartments for the gray c.m. crosses; None or 0 draws none.
    """
    scale, unit = length_scale(units, diameter)
    position = np.asarray(position, dtype=np.float64)
    x = np.mod(position[:, 0], width)
    z = position[:, 1]
    r = 0.5 * diameter
    left, right = x < r, x > width - r
    xs = np.concatenate([x, x[left] + width, x[right] - width])
    zs = np.concatenate([z, z[left], z[right]])
    offsets = np.column_stack([xs, zs]) * scale
    disks = EllipseCollection(widths=diameter * scale, heights=diameter * scale, angles=0.0,
                              units="xy", offsets=offsets, offset_transform=ax.transData,
                              facecolors=particle_color, edgecolors="none", linewidths=0)
    ax.add_collection(disks)
    for wall in (container_z, container_z + height):
        ax.plot([0, width * scale], [wall * scale] * 2, color=wall_color, lw=1.5,
                solid_capstyle="butt")
    if n_compartments:
        zj = compartment_com_height(position[None], width, n_compartments=n_compartments)[0]
        xj = compartment_centres(width, n_compartments)
        ok = np.isfinite(zj)
        ax.plot(xj[ok] * scale, zj[ok] * scale, linestyle="none", marker="x",
                color=cross_color, markersize=4, markeredgewidth=1.0, zorder=3)
    margin = 0.5 * diameter
    ax.set_xlim(0, width * scale)
    ax.set_ylim((-amplitude - margin) * scale, (height + amplitude + margin) * scale)
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [{unit}]")
    ax.set_ylabel(f"z [{unit}]")
    if label:
        ax.set_title(label, loc="left", fontsize="medium")


def _panel_title(scene: Scene, k: int, label: str | None) -> str:
    parts = [label] if label else []
    if scene.time is not None:
        parts.append(f"t = {scene.time[k]:.4f} s")
    params = title_parameters(scene.config)
    if params:
        parts.append(params)
    return "   ".join(parts)


def render_snapshots_stack(sources: Sequence, frame: int, path: str | os.PathLike,
                           labels: Sequence[str] | None = ("dry", "wet"), *,
                           container_z: Sequence | None = None, config=None,
                           width: float | None = None, height: float | None = None,
                           diameter: float | None = None, units: str = "mm",
                           n_compartments: int | None = N_COMPARTMENTS,
                           particle_color=PARTICLE_COLOR, title: str | None = None,
                           figsize: tuple[float, float] | None = None, dpi: float = 150,
                           kinks: Sequence | None = None, kink_time: float | None = None) -> str:
    """Panels of several runs at one frame, stacked top to bottom (Fig. 1: dry above wet).

    ``sources`` are Trajectories or position arrays ((N, 2) or (F, N, 2) [m]); for arrays give
    ``container_z`` (one entry per source) and the geometry through ``config`` or
    ``width``/``height``/``diameter`` [m]. ``labels`` head each panel. ``kinks`` (one
    ``analysis.KinkResult`` or None per panel) labels the regions of different collision cycle
    I, II, ... at ``kink_time`` [s] in the strip below the bottom wall, as the paper's Fig. 1
    caption does
    (``render.draw_region_labels``). Returns ``path``.
    """
    sources = list(sources)
    if not sources:
        raise ValueError("sources is empty: give at least one Trajectory or position array.")
    if labels is None or len(labels) != len(sources):
        labels = [None] * len(sources) if labels is None else list(labels)
        if len(labels) != len(sources):
            raise ValueError(f"{len(labels)} labels for {len(sources)} sources.")
    czs = list(container_z) if container_z is not None else [None] * len(sources)
    scenes = [scene_of(s, cz, config=config, width=width, height=height, diameter=diameter)
              for s, cz in zip(sources, czs, strict=True)]
    if figsize is None:
        figsize = (12.0, 0.6 + 1.5 * len(scenes))
    fig = new_figure(figsize=figsize, dpi=dpi)
    axes = fig.subplots(len(scenes), 1, sharex=True, squeeze=False)[:, 0]
    indices = []
    for ax, scene, label in zip(axes, scenes, labels, strict=True):
        k = scene.frame_index(frame)
        indices.append(k)
        draw_snapshot(ax, scene.position[k], scene.container_z[k], scene.width, scene.height,
                      scene.diameter, amplitude=scene.amplitude, units=units,
                      n_compartments=n_compartments, particle_color=particle_color,
                      label=_panel_title(scene, k, label))
    if kinks is not None:
        from .kinks import draw_region_labels

        for ax, result in zip(axes, kinks, strict=True):
            if result is not None and result.has_period:
                # In the strip below the bottom wall, clear of the grains and the title.
                draw_region_labels(ax, result, kink_time, units=units, y=0.08)
    for ax in axes[:-1]:
        ax.set_xlabel("")
    if title:
        fig.suptitle(title)
    extra = {"kind": "snapshot", "frames": indices, "units": units,
             "n_compartments": n_compartments}
    configs = [s if isinstance(s, Trajectory) else sc.config
               for s, sc in zip(sources, scenes, strict=True)]
    return save_figure(fig, path, configs, labels=[str(lab) for lab in labels], extra=extra)


def render_snapshot(source, frame: int, path: str | os.PathLike, *, container_z=None,
                    time=None, config=None, width: float | None = None,
                    height: float | None = None, diameter: float | None = None,
                    units: str = "mm", n_compartments: int | None = N_COMPARTMENTS,
                    particle_color=PARTICLE_COLOR, label: str | None = None,
                    title: str | None = None, figsize: tuple[float, float] = (12.0, 2.2),
                    dpi: float = 150) -> str:
    """One frame of a run as a PNG (or any matplotlib format); returns ``path``.

    Parameters
    ----------
    source : Trajectory, or (N, 2) / (F, N, 2) array of centres (x, z) [m]
    frame : int
        Frame index (negative counts from the end).
    path : str or PathLike
        Output file; the provenance sidecar ``<name>.json`` is written next to it.
    container_z : float or (F,) array, optional
        Bottom height [m] for array input (default 0).
    time : (F,) array, optional
        Frame times [s] for array input (shown in the title).
    config : SimulationConfig, optional
        Geometry and provenance for array input.
    width, height, diameter : float, optional
        L_x, L_z, d [m] for array input without a config.
    units : {"mm", "d", "m"}
        Axis units.
    n_compartments : int or None
        Compartments for the gray c.m. crosses (paper: 50); None draws none.
    figsize, dpi : size in inches and resolution; the image is figsize x dpi pixels.
    """
    scene = scene_of(source, container_z, time, config, width, height, diameter)
    k = scene.frame_index(frame)
    fig = new_figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot()
    draw_snapshot(ax, scene.position[k], scene.container_z[k], scene.width, scene.height,
                  scene.diameter, amplitude=scene.amplitude, units=units,
                  n_compartments=n_compartments, particle_color=particle_color,
                  label=_panel_title(scene, k, label))
    if title:
        fig.suptitle(title)
    extra = {"kind": "snapshot", "frames": [k], "units": units,
             "n_compartments": n_compartments}
    src = source if isinstance(source, Trajectory) else scene.config
    return save_figure(fig, path, src, labels=[label or ""] if src is not None else None,
                       extra=extra)
