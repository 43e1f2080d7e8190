"""Clearance queries that count themselves: the planners' "collision checks" metric.

One query is one point passed to `World.clearance` (the function is vectorized, so a
call with M points counts M); OMPL's validity checker makes one query per call.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from cable_lift_common.so3 import Array
from cable_lift_common.world import World


class ClearanceProbe:
    """`World.clearance` with a running count of the points asked."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.queries = 0

    def __call__(self, points: ArrayLike) -> Array:
        """Signed clearance of each point (M,), counting M queries."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        self.queries += p.shape[0]
        return self.world.clearance(p)

    def at(self, point: Array) -> float:
        """Signed clearance of one point, one query."""
        return float(self(point.reshape(1, 3))[0])
