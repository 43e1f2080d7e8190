"""Obstacle world: oriented boxes inside an axis-aligned workspace, with exact clearance.

Clearance is the signed Euclidean distance from a point to the nearest obstacle
surface (negative inside an obstacle), combined with the signed distance to the
workspace boundary (negative outside it). Every query is vectorized over points
because the planner asks it for thousands of points per second.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from numpy.typing import ArrayLike

from .clearance_kernel import (ClearanceTables, bind_point_clearance, grid_candidates, point_clearance,
                               points_clearance)
from .so3 import Array

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
_GRID_MIN_BOXES = 24  # below this many boxes, brute force is as fast as the grid
_GRID_CELLS = 20_000  # target number of grid cells
_BLOCK = 4  # cells per axis of the coarse level of the candidate grid's build


@dataclass(frozen=True)
class Box:
    """One oriented box obstacle: centre, full size along its own axes, rotation (box -> world)."""

    center: Array
    size: Array
    rotation: Array = field(default_factory=lambda: np.eye(3))


@dataclass(frozen=True)
class NearestObstacle:
    """Result of a nearest-obstacle lookup for one point."""

    index: int
    signed_distance: float
    closest_point: Array  # on the obstacle surface, world frame


class World:
    """Workspace bounds plus a list of oriented boxes, with exact signed clearance queries."""

    def __init__(self, lower: ArrayLike, upper: ArrayLike, boxes: list[Box] | tuple[Box, ...] = ()) -> None:
        self.lower = np.asarray(lower, dtype=float).reshape(3)
        self.upper = np.asarray(upper, dtype=float).reshape(3)
        self.boxes = tuple(boxes)
        n = len(self.boxes)
        self.centers = np.array([b.center for b in self.boxes], dtype=float).reshape(n, 3)
        self.half_sizes = np.array([b.size for b in self.boxes], dtype=float).reshape(n, 3) / 2.0
        self.rotations = np.array([b.rotation for b in self.boxes], dtype=float).reshape(n, 3, 3)
        self.axis_aligned = bool(n == 0 or np.allclose(self.rotations, np.eye(3), atol=0.0))
        # Bounding-sphere radius of each box, for cheap pruning in segment queries.
        self.bounding_radii = np.linalg.norm(self.half_sizes, axis=1)
        self._tables: ClearanceTables | None = None
        self._point_query: Callable[[float, float, float], float] | None = None

    # ------------------------------------------------------------------ points
    @property
    def num_obstacles(self) -> int:
        """Number of box obstacles."""
        return len(self.boxes)

    def _local(self, points: Array) -> Array:
        """Points (M, 3) expressed in every box frame: (M, N, 3)."""
        d = points[:, None, :] - self.centers[None, :, :]
        if self.axis_aligned:
            return d
        # local = R^T (p - c)  ->  d @ R  (row-vector form)
        return np.einsum("mnj,nji->mni", d, self.rotations)

    def obstacle_distances(self, points: ArrayLike) -> Array:
        """Signed distance from each point to each box: (M, N), negative inside."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        return _signed_distances(self._local(p), self.half_sizes[None, :, :])

    def obstacle_clearance(self, points: ArrayLike) -> Array:
        """Signed distance to the nearest obstacle for each point (M,); +inf with no obstacles (exact)."""
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        return points_clearance(self.clearance_tables, p, False)

    def boundary_clearance(self, points: ArrayLike) -> Array:
        """Signed distance to the workspace boundary (M,): positive inside, negative outside."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.minimum(p - self.lower, self.upper - p).min(axis=1)
        # Outside the box the true distance is the Euclidean one to the box, negated.
        excess = np.maximum(np.maximum(self.lower - p, p - self.upper), 0.0)
        outside = -np.linalg.norm(excess, axis=1)
        return np.where(inside >= 0.0, inside, outside)

    @property
    def clearance_tables(self) -> ClearanceTables:
        """The compiled queries' view of this world, built on first use (the candidate grid takes ~0.1 s)."""
        if self._tables is None:
            self._tables = build_tables(self)
        return self._tables

    def prepare_queries(self) -> None:
        """Build the query tables now (benchmarks call this before timing, so no planner pays for it)."""
        _ = self.clearance_tables

    def clearance(self, points: ArrayLike) -> Array:
        """Signed clearance (M,): min of obstacle and workspace-boundary distances (`points_clearance`)."""
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        return points_clearance(self.clearance_tables, p, True)

    def point_query(self) -> Callable[[float, float, float], float]:
        """A compiled `clearance(x, y, z)` with this world's tables bound in: ~0.4 us a call from Python
        against ~3.5 us for `clearance_at`, which unboxes the tables each call. Compiling takes ~0.25 s,
        once per world; the OMPL peers' validity checker uses it."""
        if self._point_query is None:
            self._point_query = bind_point_clearance(self.clearance_tables)
        return self._point_query

    def clearance_at(self, point: ArrayLike) -> float:
        """Signed clearance of a single point, as a float (same value as clearance())."""
        x, y, z = point
        return point_clearance(self.clearance_tables, float(x), float(y), float(z))

    def nearest_obstacle(self, point: ArrayLike) -> NearestObstacle | None:
        """The box nearest to one point, its signed distance and the closest surface point."""
        if self.num_obstacles == 0:
            return None
        p = np.asarray(point, dtype=float).reshape(1, 3)
        d = self.obstacle_distances(p)[0]
        i = int(np.argmin(d))
        local = self._local(p)[0, i]
        h = self.half_sizes[i]
        closest_local = np.clip(local, -h, h)
        if d[i] < 0.0:  # inside: push out through the nearest face
            axis = int(np.argmax(np.abs(local) - h))
            closest_local[axis] = np.copysign(h[axis], local[axis] if local[axis] != 0 else 1.0)
        closest = self.centers[i] + self.rotations[i] @ closest_local
        return NearestObstacle(index=i, signed_distance=float(d[i]), closest_point=closest)

    # --------------------------------------------------------------- segments
    def segment_clearance(self, a: ArrayLike, b: ArrayLike, tol: float = 1e-9) -> float:
        """Exact minimum signed clearance along the segment a-b (to within tol metres).

        The signed distance of a convex box is a convex function, so along a line
        it has one minimum per box: a golden-section search finds each exactly.
        The boundary term is concave along a line, so its minimum is at an end.
        """
        a = np.asarray(a, dtype=float).reshape(3)
        b = np.asarray(b, dtype=float).reshape(3)
        ends = self.boundary_clearance(np.stack([a, b])).min()
        if self.num_obstacles == 0:
            return float(ends)
        length = float(np.linalg.norm(b - a))
        # Prune: boxes whose bounding sphere is farther than the best endpoint value.
        end_d = self.obstacle_distances(np.stack([a, b]))  # (2, N)
        best = float(min(end_d.min(), ends))
        mid = (a + b) / 2.0
        sphere_gap = np.linalg.norm(self.centers - mid, axis=1) - self.bounding_radii - length / 2.0
        candidates = np.nonzero(sphere_gap < best)[0]
        if candidates.size == 0 or length == 0.0:
            return best
        sub = World(self.lower, self.upper, [self.boxes[i] for i in candidates])
        lo = np.zeros(candidates.size)
        hi = np.ones(candidates.size)
        iters = int(np.ceil(np.log(tol / max(length, tol)) / np.log(_GOLDEN))) + 1
        direction = b - a
        for _ in range(max(iters, 1)):
            t1 = hi - _GOLDEN * (hi - lo)
            t2 = lo + _GOLDEN * (hi - lo)
            f1 = sub._distances_each(a + t1[:, None] * direction)
            f2 = sub._distances_each(a + t2[:, None] * direction)
            left = f1 <= f2
            hi = np.where(left, t2, hi)
            lo = np.where(left, lo, t1)
        t = (lo + hi) / 2.0
        inner = sub._distances_each(a + t[:, None] * direction).min()
        return float(min(best, inner))

    def _distances_each(self, points: Array) -> Array:
        """Signed distance from point k to box k (K,), for the per-box line searches."""
        d = points - self.centers
        local = d if self.axis_aligned else np.einsum("nj,nji->ni", d, self.rotations)
        return _signed_distances(local, self.half_sizes)

    # ------------------------------------------------------------------ stats
    def occupied_volume_fraction(self, samples: int = 200_000, seed: int = 0) -> float:
        """Fraction of the workspace volume inside obstacles (Monte Carlo, seeded)."""
        if self.num_obstacles == 0:
            return 0.0
        rng = np.random.default_rng(seed)
        total = 0
        chunk = 20_000
        done = 0
        while done < samples:
            n = min(chunk, samples - done)
            pts = rng.uniform(self.lower, self.upper, size=(n, 3))
            total += int(np.count_nonzero(self.obstacle_clearance(pts) <= 0.0))
            done += n
        return total / samples


def box_clearance(points: Array, box: Box) -> Array:
    """Signed distance of points (M, 3) to one box, without building a World (the forest generator's test)."""
    local = (np.asarray(points, dtype=float) - box.center) @ box.rotation  # R^T (p - c), row by row
    return _signed_distances(local, np.asarray(box.size, dtype=float) / 2.0)


def _signed_distances(local: Array, half_sizes: Array) -> Array:
    """Signed distance of points already in box coordinates (..., 3) to boxes of half sizes (..., 3).

    The one box-SDF formula: |max(q, 0)| + min(max_k q_k, 0) with q = |local| - half_sizes.
    """
    q = np.abs(local) - half_sizes
    return np.sqrt((np.maximum(q, 0.0) ** 2).sum(axis=-1)) + np.minimum(q.max(axis=-1), 0.0)


def grid_shape(lower: Array, upper: Array) -> Array:
    """Cells per axis of the candidate grid: cubic cells of about volume / _GRID_CELLS.

    An axis thinner than a cell gets one layer and the cell size is recomputed over the
    other axes, so the total stays near _GRID_CELLS.
    """
    extent = upper - lower
    shape = np.ones(3, dtype=np.int64)
    free = np.ones(3, dtype=bool)
    while free.any():  # runs at least once: every axis starts free
        cell = float((np.prod(extent[free]) / _GRID_CELLS) ** (1.0 / free.sum()))
        thin = free & (extent < cell)
        if not thin.any():
            break
        free &= ~thin
    shape[free] = np.maximum(np.ceil(extent[free] / cell).astype(np.int64), 1)
    return shape


def _cell_indices(shape: Array) -> Array:
    """(prod(shape), 3) integer (i, j, k) of every cell of a grid, in C order (the last axis fastest)."""
    return np.stack(np.meshgrid(*[np.arange(k) for k in shape], indexing="ij"), axis=-1).reshape(-1, 3)


def build_tables(world: World) -> ClearanceTables:
    """The world as `ClearanceTables`: one cell listing every box, or (many boxes) the exact candidate grid."""
    n = world.num_obstacles
    one_cell = ClearanceTables(world.lower, world.upper, world.upper - world.lower, np.ones(3, dtype=np.int64),
                               np.array([0, n], dtype=np.int64), np.arange(n, dtype=np.int32),
                               world.centers, world.half_sizes, world.rotations, world.axis_aligned)
    if n <= _GRID_MIN_BOXES:
        return one_cell
    shape = grid_shape(world.lower, world.upper)
    cell = (world.upper - world.lower) / shape
    index = _cell_indices(shape)
    centres = world.lower + (index + 0.5) * cell
    # Two levels: blocks of up to _BLOCK^3 cells first, over every box, then each cell over its block's list.
    # Exact: a box in a cell's list (within nearest + 2 r_cell at its centre) is, by the 1-Lipschitz
    # distance and |c_cell - c_block| <= r_block - r_cell, within nearest + 2 r_block at the block's centre.
    # 10 000 boxes: 0.1 s instead of 2.5 s.
    blocks = np.minimum(shape, _BLOCK)
    block_shape = -(-shape // blocks)
    block_index = index // blocks
    block_centres = world.lower + (_cell_indices(block_shape) + 0.5) * blocks * cell
    everything = np.array([0, n], dtype=np.int64)
    pool_starts, pool = grid_candidates(one_cell, block_centres, float(np.linalg.norm(blocks * cell)),
                                        np.zeros(len(block_centres), dtype=np.int64), everything,
                                        np.arange(n, dtype=np.int32))
    owner = np.ravel_multi_index(block_index.T, block_shape).astype(np.int64)
    starts, candidates = grid_candidates(one_cell, centres, float(np.linalg.norm(cell)), owner, pool_starts, pool)
    return one_cell._replace(cell=cell, shape=shape, starts=starts, candidates=candidates)
