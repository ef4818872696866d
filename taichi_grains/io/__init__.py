"""Trajectories and their files: the ``Trajectory`` class, the ``.npz`` and HDF5 formats, the
streaming ``TrajectoryWriter``, atomic writes and frame buffers. NumPy and h5py only; no Taichi.

The formats return the fields of a trajectory as a dict and know no class; ``Trajectory``
builds itself from them (``Trajectory.load``) and hands them over (``Trajectory.save``).
"""

from .atomic import atomic_path, atomic_write
from .files import file_format, file_info
from .format import (
    STATUS_FAILED,
    STATUS_INCOMPLETE,
    STATUS_INTERRUPTED,
    STATUS_RUNNING,
    TRAJECTORY_KIND,
)
from .hdf5 import TrajectoryWriter
from .recorder import FrameRecorder
from .trajectory import Trajectory

__all__ = ["STATUS_FAILED", "STATUS_INCOMPLETE", "STATUS_INTERRUPTED", "STATUS_RUNNING",
           "TRAJECTORY_KIND", "FrameRecorder", "Trajectory", "TrajectoryWriter", "atomic_path",
           "atomic_write", "file_format", "file_info"]
