"""Centre-of-mass height of the whole layer (docs/model.md#observables; paper, section 3, Fig. 2).

z_cm(t) = (1/N) sum_i z_i(t), sampled at every recorded frame (M = 50 per cycle). The paper does
not say in which frame; the lab frame is the default (the f_d/3 criterion does not depend on it),
and the container frame z_i - z_c(t), z_c(t) = A sin(2 pi f t), is offered too.
"""

from __future__ import annotations

import numpy as np

FRAMES = ("lab", "container")


def check_frame(frame: str) -> None:
    if frame not in FRAMES:
        raise ValueError(f"frame = {frame!r} is invalid: it must be one of {FRAMES}.")


def _z_of(position) -> np.ndarray:
    """z coordinates from a (F, N) array of heights, or the last component of a (F, N, 2)
    array of (x, z) or a (F, N, 3) array of (x, y, z) positions."""
    position = np.asarray(position)
    if position.ndim == 3:
        if position.shape[2] not in (2, 3):
            raise ValueError(f"position has shape {position.shape}: expected (F, N, 2) or"
                             " (F, N, 3).")
        return position[..., -1]
    if position.ndim != 2:
        raise ValueError(f"position_z has shape {position.shape}: expected (F, N) heights or"
                         " (F, N, 2) or (F, N, 3) positions.")
    return position


def com_height(position_z, container_z=None, frame: str = "lab") -> np.ndarray:
    """Centre-of-mass height per frame, z_cm = (1/N) sum_i z_i [m].

    Parameters
    ----------
    position_z : (F, N) or (F, N, 2) array
        Particle heights z_i [m] (or full (x, z) positions), lab frame.
    container_z : (F,) array or None
        Height of the container bottom z_c(t) [m]; needed for ``frame="container"``.
    frame : {"lab", "container"}
        ``"lab"``: z_cm as recorded; ``"container"``: z_cm - z_c(t), height above the bottom.

    Returns
    -------
    (F,) float64 array [m].
    """
    check_frame(frame)
    z = _z_of(position_z)
    zcm = np.mean(z, axis=1, dtype=np.float64)
    if frame == "container":
        if container_z is None:
            raise ValueError("frame = 'container' needs container_z (the bottom height per frame).")
        container_z = np.asarray(container_z, dtype=np.float64)
        if container_z.shape != zcm.shape:
            raise ValueError(f"container_z has shape {container_z.shape}, expected {zcm.shape}.")
        zcm = zcm - container_z
    return zcm


def com_height_of(traj, frame: str = "lab") -> np.ndarray:
    """``com_height`` of a ``Trajectory`` [m], per frame."""
    return com_height(traj.position, traj.container_z, frame=frame)
