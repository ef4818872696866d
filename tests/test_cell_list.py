"""engine/cell_list.py: the cell list finds exactly the pairs a KD-tree finds (scipy, an
independent search), in 2D and 3D, across periodic seams and next to walls, and reports
overflow instead of losing pairs."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

ti = pytest.importorskip("taichi")

from taichi_grains.engine import init  # noqa: E402

init()

from taichi_grains.engine.cell_list import CellList, cells_along  # noqa: E402

D = 0.8e-3  # [m]


def kd_pairs(pos, lengths, periodic, reach):
    """Pairs closer than reach by scipy's KD-tree (a wall axis: a box far larger than the
    layer, so nothing wraps)."""
    box = [L if p else 1e6 for L, p in zip(lengths, periodic)]
    return cKDTree(pos, boxsize=box).query_pairs(reach)


def random_layer(rng, n, lengths, periodic):
    pos = rng.uniform(0.0, 1.0, (n, len(lengths))) * np.array(lengths)
    for a, p in enumerate(periodic):
        if p:
            pos[:, a] %= lengths[a]
    return pos


CASES = {
    "3D cell, periodic x": ((40 * D, 1.25 * D, 14 * D), (True, False, False), 400),
    "3D wide layer, periodic x and y": ((30 * D, 20 * D, 6 * D), (True, True, False), 3000),
    "3D periodic box": ((10 * D, 10 * D, 10 * D), (True, True, True), 800),
    "2D strip": ((100 * D, 14 * D), (True, False), 700),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_cell_list_finds_exactly_the_kd_tree_pairs(name):
    lengths, periodic, n = CASES[name]
    reach = 1.5 * D
    rng = np.random.default_rng(len(name))
    cells = CellList(n, lengths, periodic, reach)
    for _ in range(3):
        pos = random_layer(rng, n, lengths, periodic)
        assert cells.build(pos) == 0
        listed = cells.pairs()
        assert (listed[:, 0] < listed[:, 1]).all()
        found = {tuple(p) for p in listed.tolist()}
        assert len(found) == len(listed)  # no pair twice
        expected = kd_pairs(pos, lengths, periodic, reach)
        assert found == expected, (len(found), len(expected))
        assert len(expected) > n / 10  # the case does test pairs


def test_pairs_across_the_periodic_seam_and_at_the_walls():
    lengths, periodic = (12 * D, 3 * D, 6 * D), (True, False, False)
    pos = np.array([[0.1 * D, 1.5 * D, 3 * D],  # across the seam in x from the next one
                    [11.5 * D, 1.5 * D, 3 * D],
                    [5 * D, 0.0, 0.0],  # on the front wall and the bottom
                    [5 * D, 1.0 * D, 0.5 * D],
                    [5 * D, 3 * D, 6 * D]])  # on the back wall and the lid
    cells = CellList(5, lengths, periodic, 1.5 * D)
    assert cells.build(pos) == 0
    assert {tuple(p) for p in cells.pairs().tolist()} == {(0, 1), (2, 3)}


def test_a_crowded_cell_loses_nothing_and_a_full_list_is_reported():
    """The sort has no per-cell capacity: five particles in one cell give all 10 pairs; a list
    with room for 4 keeps the first 4 of them, in order, and reports the 6 it could not
    hold."""
    lengths, periodic = (10 * D, 10 * D, 10 * D), (True, True, False)
    crowd = np.full((5, 3), 5 * D) + np.arange(5)[:, None] * 1e-3 * D
    cells = CellList(5, lengths, periodic, 1.5 * D)
    assert cells.build(crowd) == 0
    every = cells.pairs()
    assert {tuple(p) for p in every.tolist()} == {(i, j) for i in range(5) for j in range(i + 1, 5)}
    small = CellList(5, lengths, periodic, 1.5 * D, max_pairs=4)
    assert small.build(crowd) == 10 - 4  # 10 pairs, room for 4
    assert np.array_equal(small.pairs(), every[:4])


def test_the_order_of_the_pairs_is_deterministic():
    lengths, periodic, n = CASES["3D wide layer, periodic x and y"]
    pos = random_layer(np.random.default_rng(5), n, lengths, periodic)
    cells = CellList(n, lengths, periodic, 1.5 * D)
    cells.build(pos)
    first = cells.pairs()
    cells.build(pos[::-1].copy())
    cells.build(pos)
    assert np.array_equal(first, cells.pairs())


def test_narrow_periodic_axes_and_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="needs 3 or more"):
        cells_along(2.5 * D, 1.0 * D, periodic=True)
    assert cells_along(2.5 * D, 1.0 * D, periodic=False) == 2
    with pytest.raises(ValueError, match="2 or 3 entries"):
        CellList(4, (1.0,), (True,), 0.1)
    cells = CellList(4, (10 * D, 10 * D), (True, False), 1.5 * D)
    with pytest.raises(ValueError, match="must be \\(n, 2\\)"):
        cells.build(np.zeros((4, 3)))


ONE_CELL_AXES = {  # boxes where an axis other than y spans one or two cells (reach 1.5 d)
    "3D, one cell along z (a shallow layer)": ((30 * D, 1.2 * D, 2.0 * D), (True, False, False)),
    "3D, one cell along y and z": ((12 * D, 2.0 * D, 2.0 * D), (True, False, False)),
    "3D, one cell along x (walls)": ((2.0 * D, 4.5 * D, 3.2 * D), (False, True, False)),
    "3D, 3 x 2 x 1 cells": ((4.5 * D, 3.2 * D, 2.0 * D), (True, False, False)),
    "2D, one cell along z": ((8 * D, 2.0 * D), (False, False)),
}


@pytest.mark.parametrize("name", list(ONE_CELL_AXES))
def test_axes_one_or_two_cells_long_lose_no_pair(name):
    """The half shell keeps each offset on its own axis whichever axes span a single cell (it
    once swapped x and z, and lost every pair across an x cell boundary of a shallow box)."""
    lengths, periodic = ONE_CELL_AXES[name]
    n = 60
    rng = np.random.default_rng(7)
    cells = CellList(n, lengths, periodic, 1.5 * D, max_pairs=n * n // 2)  # small, dense boxes
    for _ in range(3):
        pos = random_layer(rng, n, lengths, periodic)
        assert cells.build(pos) == 0
        found = {tuple(p) for p in cells.pairs().tolist()}
        assert found == kd_pairs(pos, lengths, periodic, 1.5 * D)
    assert len(found) > 5


def test_a_position_rounded_up_to_the_period_keeps_its_neighbours():
    """An f32 x just below L is stored as L: it is binned in the last cell, next to which the
    run table lays out the periodic images, and so meets its neighbours across the seam."""
    lengths, periodic = (12 * D, 1.25 * D, 6 * D), (True, False, False)
    x_max = float(np.float32(np.nextafter(12 * D, 0.0)))
    assert x_max >= 12 * D  # the rounding this test is about
    pos = np.array([[x_max, 0.6 * D, 3 * D], [0.5 * D, 0.6 * D, 3 * D],
                    [11.4 * D, 0.6 * D, 3 * D], [-1e-12 * D, 0.6 * D, 1 * D],
                    [11.8 * D, 0.6 * D, 1 * D]])
    cells = CellList(5, lengths, periodic, 1.5 * D)
    assert cells.build(pos) == 0
    assert {tuple(p) for p in cells.pairs().tolist()} == {(0, 1), (0, 2), (1, 2), (3, 4)}
