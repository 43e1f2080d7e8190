"""Result types of Stage I: the tree snapshot (for plots and checks) and the plan result."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cable_lift_common.so3 import Array


@dataclass(frozen=True)
class TreeSnapshot:
    """The final tree: node centres (N, 3), tube radii (N,), parent indices (N,; -1 at the root)."""

    positions: Array
    radii: Array
    parents: Array

    def edges(self) -> Array:
        """(E, 2) (parent, child) pairs."""
        child = np.nonzero(self.parents >= 0)[0]
        return np.stack([self.parents[child], child], axis=1)


@dataclass
class PlanResult:
    """Stage I output: waypoints (K, 3) start..goal, their tube radii (K,), the tree and the metrics."""

    variant: str
    seed: int
    success: bool
    waypoints: Array
    radii: Array
    tree: TreeSnapshot
    metrics: dict[str, Any] = field(default_factory=dict)

    def path_json(self, mission_name: str) -> dict[str, Any]:
        """The path.json object Stage II reads: waypoints, radii, mission, planner, seed."""
        return {"waypoints": self.waypoints.tolist(), "radii": self.radii.tolist(), "mission": mission_name,
                "planner": self.variant, "seed": self.seed}
