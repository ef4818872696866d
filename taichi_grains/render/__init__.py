"""Headless figures, videos and exports of trajectories: matplotlib (Agg canvas), imageio, NumPy.

No Taichi, no display, no pyplot: figures are ``matplotlib.figure.Figure`` objects on an Agg canvas.
Every render function accepts NumPy arrays (and a Trajectory for convenience), embeds the configs
that produced the figure (PNG text chunk and a ``<name>.json`` sidecar, see ``metadata``), writes
atomically and returns the path written.

* ``render_snapshot`` / ``render_snapshots_stack``: disks, container and compartment c.m. (Fig. 1);
* ``render_spectra``: log P(f) for several Gamma with the f_d/3 fit inset (Fig. 2);
* ``render_time_space``: compartment c.m. heights over time, full run and zoom (Fig. 5);
* ``render_temperature``: T~(t) with dashed means (Fig. 6);
* ``render_kink_map``: the f_d/n phase per compartment over time with the tracked kink wave
  fronts; ``draw_fronts`` / ``draw_region_labels`` mark fronts and regions I, II on other panels;
* ``render_video``: MP4 (GIF fallback) from a fast NumPy disk rasteriser;
* ``export_gsd``: GSD file for HOOMD/OVITO/freud (optional ``gsd`` package).
"""

from .gsd_export import export_gsd
from .kinks import draw_fronts, draw_region_labels, render_kink_map
from .metadata import new_figure, provenance, read_png_metadata, save_figure, sidecar_path
from .snapshot import draw_snapshot, render_snapshot, render_snapshots_stack
from .spectra import render_spectra, render_spectra_of
from .temperature import render_temperature, render_temperature_of
from .time_space import render_time_space, render_time_space_of
from .top_view import draw_phase_map, draw_top_view
from .video import DiskRasterizer, render_video

__all__ = [
    "draw_phase_map",
    "draw_top_view",
    "DiskRasterizer",
    "draw_fronts",
    "draw_region_labels",
    "draw_snapshot",
    "export_gsd",
    "new_figure",
    "provenance",
    "read_png_metadata",
    "render_kink_map",
    "render_snapshot",
    "render_snapshots_stack",
    "render_spectra",
    "render_spectra_of",
    "render_temperature",
    "render_temperature_of",
    "render_time_space",
    "render_time_space_of",
    "render_video",
    "save_figure",
    "sidecar_path",
]
