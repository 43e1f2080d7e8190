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
        q = np.abs(self._local(p)) - self.half_sizes[None, :, :]
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=2)
        inside = np.minimum(q.max(axis=2), 0.0)
        return outside + inside

    def obstacle_clearance(self, points: ArrayLike) -> Array:
        """Signed distance to the nearest obstacle for each point (M,); +inf with no obstacles."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        if self.num_obstacles == 0:
            return np.full(p.shape[0], np.inf)
        return self.obstacle_distances(p).min(axis=1)

    def boundary_clearance(self, points: ArrayLike) -> Array:
        """Signed distance to the workspace boundary (M,): positive inside, negative outside."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        inside = np.minimum(p - self.lower, self.upper - p).min(axis=1)
        # Outside the box the true distance is the Euclidean one to the box, negated.
        excess = np.maximum(np.maximum(self.lower - p, p - self.upper), 0.0)
        outside = -np.linalg.norm(excess, axis=1)
        return np.where(inside >= 0.0, inside, outside)

    def clearance(self, points: ArrayLike) -> Array:
        """Signed clearance (M,): min of obstacle and workspace-boundary distances."""
        return np.minimum(self.obstacle_clearance(points), self.boundary_clearance(points))

    def clearance_at(self, point: ArrayLike) -> float:
        """Signed clearance of a single point, as a float."""
        return float(self.clearance(np.asarray(point, dtype=float).reshape(1, 3))[0])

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
        q = np.abs(local) - self.half_sizes
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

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
