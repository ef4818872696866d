"""Videos of a run, rasterised in NumPy (no matplotlib per frame) and written with imageio.

A run at the paper's settings has 24 500 frames, far too many to draw with matplotlib, so
``DiskRasterizer`` paints the disks directly into an RGB array. The image spans exactly x in
[0, L_x) horizontally, so x-periodic images wrap around. Vertically it spans z in
[-A - d/2, L_z + A + d/2] (lab frame) and is padded to a multiple of 16 pixels for the video
codec. A pixel belongs to a disk when its centre lies within d/2 of the particle centre, so a
disk of radius r pixels covers about pi r^2 pixels. The container bottom and lid are drawn as
2-pixel lines just outside the container, so they never hide a particle.

``render_video`` writes MP4 (H.264 through imageio-ffmpeg). If the ffmpeg writer fails, or the
path ends in ``.gif``, it writes a GIF instead (all frames are then held in memory, so use GIF for
short clips only). The provenance goes into the ``<name>.json`` sidecar and, for MP4, the
container's ``comment`` tag.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from ..io.atomic import atomic_path
from ..io.trajectory import Trajectory
from ._common import scene_of
from .metadata import provenance, provenance_json, write_sidecar

PARTICLE_RGB = (31, 119, 180)
WALL_RGB = (40, 40, 40)
BACKGROUND_RGB = (255, 255, 255)
MACRO_BLOCK = 16


class DiskRasterizer:
    """Paint frames of equal disks into (H, W, 3) uint8 images.

    Parameters
    ----------
    width, height, diameter : float
        L_x, L_z, d [m].
    amplitude : float
        Driving amplitude A [m] (sets the vertical range).
    width_px : int
        Image width W [pixel]; the scale is W / L_x pixels per metre. Rounded up to a multiple
        of 16.
    """

    def __init__(self, width: float, height: float, diameter: float, amplitude: float = 0.0,
                 width_px: int = 1280, particle_rgb=PARTICLE_RGB, wall_rgb=WALL_RGB,
                 background_rgb=BACKGROUND_RGB):
        self.width_px = int(math.ceil(int(width_px) / MACRO_BLOCK) * MACRO_BLOCK)
        self.scale = self.width_px / width
        self.width, self.height, self.diameter = float(width), float(height), float(diameter)
        margin = 0.5 * diameter + 2.0 / self.scale
        self.z_top = height + amplitude + margin
        span = (height + 2 * amplitude + 2 * margin) * self.scale
        self.height_px = int(math.ceil(span / MACRO_BLOCK) * MACRO_BLOCK)
        self.radius_px = 0.5 * diameter * self.scale
        reach = math.ceil(self.radius_px) + 1
        dy, dx = np.mgrid[-reach:reach + 1, -reach:reach + 1]
        self._dx, self._dy = dx.ravel(), dy.ravel()
        self.particle_rgb = np.asarray(particle_rgb, dtype=np.uint8)
        self.wall_rgb = np.asarray(wall_rgb, dtype=np.uint8)
        self.background_rgb = np.asarray(background_rgb, dtype=np.uint8)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.height_px, self.width_px, 3)

    def to_pixel(self, x, z):
        """Continuous pixel coordinates (column, row) of lab points (x, z) [m]."""
        return (np.mod(x, self.width) * self.scale, (self.z_top - np.asarray(z)) * self.scale)

    def __call__(self, position, container_z: float = 0.0, colors=None) -> np.ndarray:
        """One frame: ``position`` (N, 2) [m], bottom height ``container_z`` [m].

        ``colors`` is an optional (N, 3) uint8 array of per-particle colours.
        """
        h, w = self.height_px, self.width_px
        image = np.empty(self.shape, dtype=np.uint8)
        image[...] = self.background_rgb
        position = np.asarray(position, dtype=np.float64)
        col, row = self.to_pixel(position[:, 0], position[:, 1])
        base_c, base_r = np.floor(col).astype(np.int64), np.floor(row).astype(np.int64)
        cc = base_c[:, None] + self._dx[None, :]
        rr = base_r[:, None] + self._dy[None, :]
        inside = ((cc + 0.5 - col[:, None]) ** 2 + (rr + 0.5 - row[:, None]) ** 2
                  <= self.radius_px**2) & (rr >= 0) & (rr < h)
        owner = np.broadcast_to(np.arange(position.shape[0])[:, None], cc.shape)[inside]
        rr, cc = rr[inside], np.mod(cc[inside], w)
        if colors is None:
            image[rr, cc] = self.particle_rgb
        else:
            image[rr, cc] = np.asarray(colors, dtype=np.uint8)[owner]
        for wall, side in ((container_z, 0), (container_z + self.height, -2)):
            r0 = math.floor((self.z_top - wall) * self.scale) + side
            r0, r1 = max(r0, 0), min(r0 + 2, h)
            if r1 > r0:
                image[r0:r1] = self.wall_rgb
        return image


def _write_mp4(path, frames, fps, comment):
    import imageio.v2 as imageio

    writer = imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                macro_block_size=MACRO_BLOCK, ffmpeg_log_level="error",
                                output_params=["-metadata", f"comment={comment}"])
    try:
        for image in frames:
            writer.append_data(image)
    finally:
        writer.close()


def _write_gif(path, frames, fps):
    import imageio.v3 as iio

    stack = np.stack(list(frames))
    iio.imwrite(path, stack, extension=".gif", duration=1000.0 / fps, loop=0)


def render_video(source, path: str | os.PathLike, fps: float = 30.0, every: int = 1, *,
                 start: int = 0, stop: int | None = None, width_px: int = 1280,
                 container_z=None, config=None, width: float | None = None,
                 height: float | None = None, diameter: float | None = None,
                 particle_rgb=PARTICLE_RGB) -> str:
    """Write frames ``start:stop:every`` of a run as a video; returns the path written.

    Parameters
    ----------
    source : Trajectory or (F, N, 2) array of centres (x, z) [m]
    path : str or PathLike
        ``.mp4`` (default codec H.264) or ``.gif``. If MP4 writing fails, a GIF is written
        next to it (``<name>.gif``, with a warning) and that path is returned.
    fps : float
        Frames per second of the video [1/s]. At fps = M f / every the video plays in real time.
    every : int
        Keep every ``every``-th recorded frame [-].
    width_px : int
        Image width [pixel] (rounded up to a multiple of 16); the height follows the container.
    container_z, config, width, height, diameter :
        For array input: bottom heights [m] and geometry [m] (see ``render_snapshot``).
    """
    scene = scene_of(source, container_z, None, config, width, height, diameter)
    if int(every) < 1:
        raise ValueError(f"every = {every!r} is invalid: it must be an integer >= 1.")
    if not fps > 0:
        raise ValueError(f"fps = {fps!r} is invalid: it must be > 0.")
    indices = range(*slice(start, stop, int(every)).indices(scene.n_frames))
    if len(indices) == 0:
        raise ValueError(f"frames {start}:{stop}:{every} of {scene.n_frames} select nothing.")
    raster = DiskRasterizer(scene.width, scene.height, scene.diameter, scene.amplitude,
                            width_px=width_px, particle_rgb=particle_rgb)

    def frames():
        for k in indices:
            yield raster(scene.position[k], scene.container_z[k])

    path = os.fspath(path)
    src = source if isinstance(source, Trajectory) else scene.config
    doc = provenance(src, extra={
        "kind": "video", "fps": fps, "every": int(every), "start": indices.start,
        "stop": indices.stop, "n_video_frames": len(indices),
        "image_size": [raster.width_px, raster.height_px]})
    root, suffix = os.path.splitext(path)
    written = path
    if suffix.lower() != ".gif":
        try:
            with atomic_path(path, suffix=suffix or ".mp4") as tmp:
                _write_mp4(tmp, frames(), fps, provenance_json({"configs": doc["configs"]}))
        except (OSError, RuntimeError, ValueError, ImportError) as exc:  # ffmpeg failed
            written = root + ".gif"
            warnings.warn(f"writing {path} with ffmpeg failed ({exc}); writing {written}"
                          " instead.", RuntimeWarning, stacklevel=2)
    if written.lower().endswith(".gif"):
        with atomic_path(written) as tmp:
            _write_gif(tmp, frames(), fps)
    write_sidecar(written, doc)
    return written
