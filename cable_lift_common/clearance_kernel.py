"""Compiled exact clearance: the world's boxes and candidate grid as flat arrays, queried by numba.

`ClearanceTables` holds everything a query needs; `point_clearance` is the one signed-clearance
formula used by `World.clearance`, `World.clearance_at` and Stage I's compiled search, so the
planners and the OMPL peers' validity checker query exactly the same function. The grid's
candidate lists are exact (see `grid_candidates`): a query compares the point with the few
boxes that can be nearest inside its cell, or with all boxes outside the grid.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import numpy as np

from .compiled import njit, njit_no_arrays
from .so3 import Array


class ClearanceTables(NamedTuple):
    """Workspace, boxes and candidate grid in the form the compiled queries take."""

    lower: Array  # (3,) workspace lower corner
    upper: Array  # (3,) workspace upper corner
    cell: Array  # (3,) grid cell size; the grid spans the workspace
    shape: Array  # (3,) int64 cells per axis
    starts: Array  # (cells + 1,) int64: cell c's candidates are candidates[starts[c]:starts[c + 1]]
    candidates: Array  # (total,) int32 box indices, cell after cell (compact: the table stays in cache)
    centers: Array  # (N, 3)
    half_sizes: Array  # (N, 3)
    rotations: Array  # (N, 3, 3) box -> world
    axis_aligned: bool  # all rotations are the identity


@njit_no_arrays
def box_distance(t: ClearanceTables, b: int, x: float, y: float, z: float) -> float:
    """Signed distance from (x, y, z) to box b: |max(q, 0)| + min(max_k q_k, 0), q = |R^T (p - c)| - h."""
    dx, dy, dz = x - t.centers[b, 0], y - t.centers[b, 1], z - t.centers[b, 2]
    if t.axis_aligned:
        lx, ly, lz = dx, dy, dz
    else:
        r = t.rotations[b]
        lx = r[0, 0] * dx + r[1, 0] * dy + r[2, 0] * dz
        ly = r[0, 1] * dx + r[1, 1] * dy + r[2, 1] * dz
        lz = r[0, 2] * dx + r[1, 2] * dy + r[2, 2] * dz
    qx, qy, qz = abs(lx) - t.half_sizes[b, 0], abs(ly) - t.half_sizes[b, 1], abs(lz) - t.half_sizes[b, 2]
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@njit_no_arrays
def boundary_distance(t: ClearanceTables, x: float, y: float, z: float) -> float:
    """Signed distance to the workspace boundary: positive inside, minus the Euclidean distance outside."""
    inside = min(min(x - t.lower[0], y - t.lower[1]), min(z - t.lower[2], t.upper[0] - x))
    inside = min(inside, min(t.upper[1] - y, t.upper[2] - z))
    if inside >= 0.0:
        return inside
    ex = max(max(t.lower[0] - x, x - t.upper[0]), 0.0)
    ey = max(max(t.lower[1] - y, y - t.upper[1]), 0.0)
    ez = max(max(t.lower[2] - z, z - t.upper[2]), 0.0)
    return -math.sqrt(ex * ex + ey * ey + ez * ez)


@njit_no_arrays
def obstacle_distance(t: ClearanceTables, x: float, y: float, z: float) -> float:
    """Signed distance to the nearest box (+inf without boxes): the cell's candidates, or all boxes off-grid."""
    i = math.floor((x - t.lower[0]) / t.cell[0])
    j = math.floor((y - t.lower[1]) / t.cell[1])
    k = math.floor((z - t.lower[2]) / t.cell[2])
    best = np.inf
    if 0 <= i < t.shape[0] and 0 <= j < t.shape[1] and 0 <= k < t.shape[2]:
        c = (int(i) * t.shape[1] + int(j)) * t.shape[2] + int(k)
        for m in range(t.starts[c], t.starts[c + 1]):
            best = min(best, box_distance(t, t.candidates[m], x, y, z))
    else:
        for b in range(t.centers.shape[0]):
            best = min(best, box_distance(t, b, x, y, z))
    return best


@njit_no_arrays
def point_clearance(t: ClearanceTables, x: float, y: float, z: float) -> float:
    """Signed clearance of one point: min of the obstacle and workspace-boundary distances."""
    return min(obstacle_distance(t, x, y, z), boundary_distance(t, x, y, z))


def bind_point_clearance(tables: ClearanceTables) -> Callable[[float, float, float], float]:
    """`point_clearance` compiled with these tables as constants, so a Python caller passes three floats only."""

    @njit
    def clearance(x: float, y: float, z: float) -> float:
        return point_clearance(tables, x, y, z)

    clearance(float(tables.lower[0]), float(tables.lower[1]), float(tables.lower[2]))  # compile now
    return clearance


@njit(cache=True)
def points_clearance(t: ClearanceTables, points: Array, boundary: bool) -> Array:
    """Signed clearance of points (M, 3); with boundary=False, the obstacle distance only."""
    out = np.empty(points.shape[0])
    for m in range(points.shape[0]):
        x, y, z = points[m, 0], points[m, 1], points[m, 2]
        out[m] = point_clearance(t, x, y, z) if boundary else obstacle_distance(t, x, y, z)
    return out


@njit(cache=True)
def grid_candidates(t: ClearanceTables, centres: Array, slack: float, owner: Array, pool_starts: Array,
                    pool: Array) -> tuple[Array, Array]:
    """Per cell centre, the boxes within `slack` of the nearest one, as (starts, candidates) (see ClearanceTables),
    searched among the boxes of its pool: pool[pool_starts[owner[c]]:pool_starts[owner[c] + 1]].

    With slack = twice the cell's half-diagonal the lists are exact: the signed distance to a box
    is 1-Lipschitz, so a box farther than that at the centre is beaten everywhere in the cell. A
    pool must hold every box such a list can need (world.build_tables: a coarser cell's list).
    One pass with one row of distances; the candidate array doubles when full.
    """
    n_cells = centres.shape[0]
    dist = np.empty(pool.size)
    starts = np.zeros(n_cells + 1, dtype=np.int64)
    candidates = np.empty(max(16, 4 * n_cells), dtype=np.int32)
    m = 0
    for c in range(n_cells):
        lo, hi = pool_starts[owner[c]], pool_starts[owner[c] + 1]
        nearest = np.inf
        for j in range(lo, hi):
            dist[j - lo] = box_distance(t, pool[j], centres[c, 0], centres[c, 1], centres[c, 2])
            nearest = min(nearest, dist[j - lo])
        limit = nearest + slack
        for j in range(lo, hi):
            if dist[j - lo] <= limit:
                if m == candidates.size:
                    grown = np.empty(2 * candidates.size, dtype=np.int32)
                    grown[:m] = candidates[:m]
                    candidates = grown
                candidates[m] = pool[j]
                m += 1
        starts[c + 1] = m
    return starts, candidates[:m].copy()
