"""Large frame buffers that fill fast: anonymous memory maps instead of ``np.empty``.

A whole paper run keeps ~200 MB of frames (17 500 frames x 700 particles x position and
velocity, float32). NumPy asks the kernel for transparent huge pages on every allocation of
4 MB or more (``madvise(MADV_HUGEPAGE)``); where the system's THP defrag policy is
``madvise`` (a common default, and that of the project's development machines), each first
touch of such a 2 MB page can stall in synchronous memory compaction. Measured on the
development machine (``/sys/kernel/mm/transparent_hugepage/defrag = madvise``): filling
90 MB of fresh ``np.empty`` frames took 0.25-0.33 s, the same 90 MB in an anonymous map
0.035 s (5 runs each; ``benchmarks/engine_speed.py`` times whole runs with this in place).
A plain anonymous map follows the system default (ordinary pages unless THP is ``always``),
so it never asks for that compaction. Small arrays keep NumPy's allocator.

The map is also populated when it is made (``MAP_POPULATE``, Linux): the kernel backs every
page in one call instead of taking one page fault per 4 KB page as the frames arrive. A run
writes every frame, so no memory is committed that the run would not touch anyway. Measured
on the development machine (a virtual machine, 2026-12-18, 5 runs each): making and filling
137 MB (a 7 s paper run's positions) took 0.19-0.21 s in a plain map and 0.10-0.11 s in a
populated one (0.08-0.09 s to make it, 0.02 s to fill it).

Imports no Taichi.
"""

from __future__ import annotations

import mmap

import numpy as np

# Below this size NumPy does not madvise either, and its allocator is the better choice.
MAP_THRESHOLD_BYTES = 4 * 1024 * 1024
# Back every page when the map is made (Linux). Elsewhere the default anonymous map: the
# MAP_* constants exist on Unix only, and a Windows mmap takes no flags.
MAP_OPTIONS = ({"flags": mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | mmap.MAP_POPULATE}
               if hasattr(mmap, "MAP_POPULATE") else {})


def frame_buffer(shape, dtype, zeros: bool = False) -> np.ndarray:
    """A writeable C-contiguous array of ``shape`` and ``dtype``, uninitialised unless ``zeros``.

    Arrays of ``MAP_THRESHOLD_BYTES`` or more live in an anonymous memory map (zero-filled and
    populated by the kernel, freed when the last view is gone); smaller ones come from
    ``np.empty`` (or ``np.zeros`` with ``zeros=True``).
    """
    dtype = np.dtype(dtype)
    shape = tuple(int(s) for s in shape) if isinstance(shape, (tuple, list)) else (int(shape),)
    nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if nbytes < MAP_THRESHOLD_BYTES:
        return np.zeros(shape, dtype) if zeros else np.empty(shape, dtype)
    return np.frombuffer(mmap.mmap(-1, nbytes, **MAP_OPTIONS), dtype=dtype).reshape(shape)
