"""The node grid answers exactly what a scan of every node answers (Stage I's nearest and radius queries)."""

from __future__ import annotations

import numpy as np
import pytest

from ground_station.planning.node_grid import SCAN_BELOW, grid_insert, grid_nearest, grid_within, node_grid
from ground_station.planning.tree import NO_PARENT, add_node, empty_tree


def _tree_and_grid(points: np.ndarray, cell: float):
    lower, upper = np.zeros(3), np.array([50.0, 40.0, 15.0])
    t = empty_tree(len(points))
    g = node_grid(lower, upper, cell, len(points))
    for p in points:
        grid_insert(g, t, add_node(t, p, 1.0, 1.0, NO_PARENT, 0.0))
    return t, g


@pytest.mark.parametrize("cell", [0.7, 3.0, 60.0])
def test_nearest_and_within_equal_a_full_scan(cell: float) -> None:
    rng = np.random.default_rng(7)
    points = rng.uniform([0, 0, 0], [50, 40, 15], (3 * SCAN_BELOW, 3))
    points[10] = points[20]  # an exact tie: the lower index must win, as in a scan
    t, g = _tree_and_grid(points, cell)
    queries = np.concatenate([rng.uniform([-5, -5, -5], [55, 45, 20], (400, 3)),  # some outside the grid
                              points[[20, 10, 3]], points[:50] + rng.normal(0, 0.3, (50, 3))])
    out = np.empty(len(points), dtype=np.int64)
    for x in queries:
        d = np.linalg.norm(points - x, axis=1)
        i, dist = grid_nearest(g, t, x)
        assert i == int(np.argmin(d)) and dist == pytest.approx(d.min(), abs=1e-12)
        for radius in (1e-9, 2.5, 7.0):
            m = grid_within(g, t, x, radius, out)
            assert sorted(out[:m].tolist()) == np.nonzero(d * d <= radius * radius)[0].tolist()


def test_cell_size_keeps_the_grid_bounded_for_tiny_steps() -> None:
    from ground_station.planning.node_grid import MAX_CELLS, node_cell_size

    lower, upper = np.zeros(3), np.array([50.0, 50.0, 15.0])
    assert node_cell_size(lower, upper, 3.0) == 3.0  # the step when that is coarse enough
    cell = node_cell_size(lower, upper, 0.1)
    assert np.prod(np.ceil((upper - lower) / cell)) <= 1.1 * MAX_CELLS
