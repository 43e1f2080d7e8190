"""Obstacle world: oriented boxes inside an axis-aligned workspace, with exact clearance.

Clearance is the signed Euclidean distance from a point to the nearest obstacle
surface (negative inside an obstacle), combined with the signed distance to the
workspace boundary (negative outside it). Every query is vectorized over points
because the planner asks it for thousands of points per second.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .so3 import Array

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
_GRID_MIN_BOXES = 24  # below this many boxes, brute force is as fast as the grid
_GRID_AFTER = 5_000  # queried points before the candidate grid pays for its build
_GRID_CELLS = 20_000  # target number of grid cells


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
        self._grid: _CandidateGrid | None = None
        self._queried = 0
        self._lower_t = tuple(float(v) for v in self.lower)
        self._upper_t = tuple(float(v) for v in self.upper)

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
        """Signed distance to the nearest obstacle for each point (M,); +inf with no obstacles.

        Exact. After `_GRID_AFTER` queried points a candidate grid is built once
        (`_CandidateGrid`), so each later point is compared with a few boxes only.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        if self.num_obstacles == 0:
            return np.full(p.shape[0], np.inf)
        if self._grid is None and self.num_obstacles > _GRID_MIN_BOXES:
            self._queried += p.shape[0]
            if self._queried > _GRID_AFTER:
                self.prepare_queries()
        if self._grid is not None:
            return self._grid.clearance(p)
        return self.obstacle_distances(p).min(axis=1)

    def boundary_clearance(self, points: ArrayLike) -> Array:
        """Signed distance to the workspace boundary (M,): positive inside, negative outside."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.minimum(p - self.lower, self.upper - p).min(axis=1)
        # Outside the box the true distance is the Euclidean one to the box, negated.
        excess = np.maximum(np.maximum(self.lower - p, p - self.upper), 0.0)
        outside = -np.linalg.norm(excess, axis=1)
        return np.where(inside >= 0.0, inside, outside)

    def prepare_queries(self) -> None:
        """Build the candidate grid now rather than after _GRID_AFTER queries (benchmarks call this before
        timing, so no planner pays for the build and the ones that run later get it for free)."""
        if self._grid is None and self.num_obstacles > _GRID_MIN_BOXES:
            self._grid = _CandidateGrid(self)

    def clearance(self, points: ArrayLike) -> Array:
        """Signed clearance (M,): min of obstacle and workspace-boundary distances."""
        if self._grid is not None and np.ndim(points) == 2 and np.shape(points)[0] == 1:
            return np.array([self.clearance_at(points[0])])  # scalar path: less numpy overhead
        return np.minimum(self.obstacle_clearance(points), self.boundary_clearance(points))

    def clearance_at(self, point: ArrayLike) -> float:
        """Signed clearance of a single point, as a float.

        Same value as clearance(); with the candidate grid built, a scalar path over the
        cell's few boxes avoids numpy's per-call overhead (planners call this per sample).
        """
        x, y, z = (float(v) for v in np.asarray(point, dtype=float).reshape(3))
        lx, ly, lz = self._lower_t
        ux, uy, uz = self._upper_t
        boundary = min(x - lx, y - ly, z - lz, ux - x, uy - y, uz - z)
        if self._grid is None or boundary < 0.0:
            p = np.array([[x, y, z]])
            return float(min(self.obstacle_clearance(p)[0], self.boundary_clearance(p)[0]))
        return min(boundary, self._grid.clearance_scalar(x, y, z))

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


def _signed_distances(local: Array, half_sizes: Array) -> Array:
    """Signed distance of points already in box coordinates (..., 3) to boxes of half sizes (..., 3).

    The one box-SDF formula: |max(q, 0)| + min(max_k q_k, 0) with q = |local| - half_sizes.
    """
    q = np.abs(local) - half_sizes
    return np.sqrt((np.maximum(q, 0.0) ** 2).sum(axis=-1)) + np.minimum(q.max(axis=-1), 0.0)


class _CandidateGrid:
    """Uniform grid over the workspace; each cell lists the boxes that can be nearest inside it.

    The signed distance to a box is 1-Lipschitz, so for any point p of a cell with centre c
    and half-diagonal h, |sdf_b(p) - sdf_b(c)| <= h. A box b can then be the nearest one at
    p only if sdf_b(c) <= min_b' sdf_b'(c) + 2 h. Keeping exactly those boxes makes the
    per-cell minimum exact for every point in the cell; points outside the grid fall back
    to all boxes.
    """

    def __init__(self, world: World) -> None:
        self.world = world
        extent = world.upper - world.lower
        # Cubic cells of about volume / _GRID_CELLS; an axis thinner than a cell gets one layer
        # and the cell size is recomputed over the other axes, so the total stays near _GRID_CELLS.
        shape = np.ones(3, dtype=int)
        free = np.ones(3, dtype=bool)
        cell = 1.0
        while free.any():
            cell = float((np.prod(extent[free]) / _GRID_CELLS) ** (1.0 / free.sum()))
            thin = free & (extent < cell)
            if not thin.any():
                break
            free &= ~thin
        shape[free] = np.maximum(np.ceil(extent[free] / cell).astype(int), 1)
        self.shape = shape
        self.cell = extent / self.shape
        half_diag = float(np.linalg.norm(self.cell) / 2.0)
        axes = [world.lower[i] + (np.arange(self.shape[i]) + 0.5) * self.cell[i] for i in range(3)]
        centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        lists = []
        per_chunk = max(1, 400_000 // world.num_obstacles)  # bounds the (chunk, N, 3) temporaries
        for chunk in np.array_split(centres, max(1, len(centres) // per_chunk)):
            d = world.obstacle_distances(chunk)
            keep = d <= d.min(axis=1, keepdims=True) + 2.0 * half_diag
            lists.extend(np.nonzero(row)[0] for row in keep)
        width = max(len(c) for c in lists)
        self.candidates = np.full((len(lists), width), -1, dtype=np.int64)
        for i, c in enumerate(lists):
            self.candidates[i, : len(c)] = c
            self.candidates[i, len(c):] = c[0]  # pad with a real candidate: min is unchanged
        self.mean_candidates = float(np.mean([len(c) for c in lists]))
        # Plain-float copies for the scalar path: per cell, (centre, half size, R rows) per box.
        boxes = [(tuple(map(float, world.centers[b])), tuple(map(float, world.half_sizes[b])),
                  tuple(tuple(map(float, row)) for row in world.rotations[b].T)) for b in range(world.num_obstacles)]
        self._cell_boxes = [[boxes[b] for b in c] for c in lists]
        self._scalar = (tuple(float(v) for v in world.lower), tuple(float(v) for v in self.cell),
                        tuple(int(v) for v in self.shape))

    def clearance(self, points: Array) -> Array:
        """Exact signed obstacle clearance of points (M, 3)."""
        w = self.world
        idx = np.floor((points - w.lower) / self.cell).astype(np.int64)
        inside = np.all((idx >= 0) & (idx < self.shape), axis=1)
        out = np.empty(points.shape[0])
        if not np.all(inside):
            out[~inside] = w.obstacle_distances(points[~inside]).min(axis=1)
        if np.any(inside):
            p = points[inside]
            i = idx[inside]
            flat = (i[:, 0] * self.shape[1] + i[:, 1]) * self.shape[2] + i[:, 2]
            cand = self.candidates[flat]  # (M, K)
            d = p[:, None, :] - w.centers[cand]
            local = d if w.axis_aligned else np.einsum("mkj,mkji->mki", d, w.rotations[cand])
            out[inside] = _signed_distances(local, w.half_sizes[cand]).min(axis=1)
        return out

    def clearance_scalar(self, x: float, y: float, z: float) -> float:
        """Exact signed obstacle clearance of one point inside the workspace, plain floats."""
        (lx, ly, lz), (cx, cy, cz), (nx, ny, nz) = self._scalar
        i, j, k = min(int((x - lx) / cx), nx - 1), min(int((y - ly) / cy), ny - 1), min(int((z - lz) / cz), nz - 1)
        best = np.inf
        for (bx, by, bz), (hx, hy, hz), (r0, r1, r2) in self._cell_boxes[(i * ny + j) * nz + k]:
            dx, dy, dz = x - bx, y - by, z - bz
            # local = R^T d: the rows of R^T are the columns of R
            qx = abs(r0[0] * dx + r0[1] * dy + r0[2] * dz) - hx
            qy = abs(r1[0] * dx + r1[1] * dy + r1[2] * dz) - hy
            qz = abs(r2[0] * dx + r2[1] * dy + r2[2] * dz) - hz
            ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
            d = (ox * ox + oy * oy + oz * oz) ** 0.5 + min(max(qx, qy, qz), 0.0)
            if d < best:
                best = d
        return best
