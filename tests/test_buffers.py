"""Frame buffers (taichi_grains/buffers.py): shape, type, zeros and independence, both paths."""

import numpy as np
import pytest
from taichi_grains.buffers import MAP_THRESHOLD_BYTES, frame_buffer


@pytest.mark.parametrize("frames", [3, MAP_THRESHOLD_BYTES // (700 * 2 * 4) + 10])
def test_a_frame_buffer_is_a_writeable_contiguous_array_of_its_shape(frames):
    a = frame_buffer((frames, 700, 2), np.float32)
    assert a.shape == (frames, 700, 2) and a.dtype == np.float32
    assert a.flags.c_contiguous and a.flags.writeable
    a[:] = 1.5
    a[-1, -1, -1] = 7.0
    assert a.sum(dtype=np.float64) == pytest.approx(1.5 * (a.size - 1) + 7.0)


@pytest.mark.parametrize("n", [10, MAP_THRESHOLD_BYTES // 8 + 1])
def test_zeros_are_zeros_and_two_buffers_do_not_share_memory(n):
    a = frame_buffer((n,), np.float64, zeros=True)
    b = frame_buffer((n,), np.float64, zeros=True)
    assert not np.any(a) and not np.any(b)
    a[:] = 3.0
    assert not np.any(b)
    assert not np.shares_memory(a, b)


def test_large_buffers_are_memory_maps_and_small_ones_are_not():
    big = frame_buffer((MAP_THRESHOLD_BYTES // 4,), np.float32)
    small = frame_buffer((16,), np.float32)
    assert big.base is not None and small.base is None


def _resident_bytes() -> int:
    with open("/proc/self/smaps_rollup") as f:
        for line in f:
            if line.startswith("Rss:"):
                return int(line.split()[1]) * 1024
    raise AssertionError("no Rss line in /proc/self/smaps_rollup")


@pytest.mark.skipif(not hasattr(__import__("mmap"), "MAP_POPULATE"),
                    reason="MAP_POPULATE is Linux-only")
def test_a_large_buffer_is_resident_before_it_is_written():
    # Populated when made (one call), not page by page as the frames arrive.
    nbytes = 64 * 1024 * 1024
    before = _resident_bytes()
    a = frame_buffer((nbytes // 4,), np.float32)
    grown = _resident_bytes() - before
    assert grown >= 0.9 * nbytes, f"only {grown / 2**20:.1f} MiB of 64 MiB resident"
    assert not np.any(a[:: 1024])


def test_without_map_populate_the_buffer_is_a_default_anonymous_map(monkeypatch):
    # Where mmap has no MAP_POPULATE (Windows, macOS), no Unix-only flag is passed.
    import taichi_grains.buffers as buffers

    monkeypatch.setattr(buffers, "MAP_OPTIONS", {})
    a = buffers.frame_buffer((MAP_THRESHOLD_BYTES // 4,), np.float32, zeros=True)
    assert a.base is not None and not np.any(a)
    a[:] = 2.0
    assert a.sum(dtype=np.float64) == 2.0 * a.size
