"""analysis.layer_map and render.top_view: column heights against a plain loop, and a kink line
put across a synthetic wide layer, found in every strip at its place by the paper's detector, and
drawn in the phase map where it was put."""

from __future__ import annotations

import math

import numpy as np
import pytest

from taichi_grains import analysis as an
from taichi_grains.render import draw_phase_map, draw_top_view, new_figure

F_D = 70.0
M = 50
WIDTH, DEPTH = 0.16, 0.032
NX, NY = 50, 8


def test_column_heights_are_the_mean_height_over_each_column():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 1, (4, 500, 3)) * [WIDTH, DEPTH, 0.01]
    pos[..., 0] += WIDTH * rng.integers(-1, 2, (4, 500))  # not yet wrapped in x
    h = an.column_com_height(pos, WIDTH, DEPTH, NX, NY)
    assert h.shape == (4, NX, NY)
    expected = np.full((4, NX, NY), np.nan)
    for f in range(4):
        cells: dict = {}
        for x, y, z in pos[f]:
            j = int((x % WIDTH) // (WIDTH / NX))
            k = int((y % DEPTH) // (DEPTH / NY))
            cells.setdefault((j, k), []).append(z)
        for (j, k), zs in cells.items():
            expected[f, j, k] = np.mean(zs)
    np.testing.assert_allclose(h, expected, rtol=1e-12, equal_nan=True)
    container = np.linspace(0.0, 1e-3, 4)
    shifted = an.column_com_height(pos, WIDTH, DEPTH, NX, NY, container, frame="container")
    np.testing.assert_allclose(shifted, h - container[:, None, None], rtol=1e-12,
                               equal_nan=True)
    with pytest.raises(ValueError, match=r"expected \(F, N, 3\)"):
        an.column_com_height(pos[..., :2], WIDTH, DEPTH, NX, NY)


def test_a_kink_line_across_the_layer_is_found_in_every_strip_and_mapped():
    """Columns left of a line x = x0(y) (slanted across the layer) oscillate at f_d/3 a third
    of a cycle ahead of those right of it: each strip has its kink at x0(y) (and one at the
    periodic seam), and the phase map jumps by 2 pi/3 there."""
    t = np.arange(int(round(1.5 * M * F_D)) + 1) / (M * F_D)
    xc = (np.arange(NX) + 0.5) * WIDTH / NX
    yc = (np.arange(NY) + 0.5) * DEPTH / NY
    line = 0.05 + 0.4 * yc  # x0(y) [m]
    ahead = xc[:, None] < line[None, :]
    phi = np.where(ahead, 2 * math.pi / 3, 0.0)
    z = 5e-3 + 2e-3 * np.cos(2 * math.pi * F_D * t[:, None, None] / 3 + phi[None])
    z = z + 1e-3 * np.cos(2 * math.pi * F_D * t[:, None, None])
    strips = an.kinks_by_strip(z, t, F_D, WIDTH, period=3)
    assert len(strips) == NY and all(s.has_period for s in strips)
    for k, s in enumerate(strips):
        places = sorted(float(np.median(f.positions)) for f in s.fronts)
        assert len(places) == 2
        assert min(abs(p - line[k]) for p in places) < 1.5 * WIDTH / NX
    summary = an.kink_line_summary(strips)
    assert summary["strips_with_period"] == NY and summary["fronts"] == 2 * NY
    assert summary["traveling"] == 0
    phase = an.phase_map(strips)
    assert phase.shape == (strips[0].window_time.size, NX, NY)
    jump = an.kink_phase.wrap_phase(phase[-1][ahead] - phase[-1][~ahead].mean())
    np.testing.assert_allclose(np.abs(jump), 2 * math.pi / 3, atol=1e-6)


def test_top_view_and_phase_map_draw_what_they_are_given():
    fig = new_figure(figsize=(6, 3))
    top, bottom = fig.subplots(2, 1)
    pos = np.array([[0.01, 0.005, 0.002], [0.05, 0.02, 0.004]])
    dots = draw_top_view(top, pos, WIDTH, DEPTH, 8e-4)
    np.testing.assert_allclose(dots.get_offsets(), pos[[0, 1], :2] / 8e-4)
    np.testing.assert_allclose(dots.get_array(), pos[:, 2] / 8e-4)
    phase = np.linspace(-3, 3, NX * NY).reshape(NX, NY)
    image = draw_phase_map(bottom, phase, WIDTH, DEPTH, 8e-4)
    np.testing.assert_array_equal(image.get_array(), phase.T)
    assert image.get_extent() == [0, WIDTH / 8e-4, 0, DEPTH / 8e-4]
