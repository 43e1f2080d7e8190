"""The search tree of Tube-RRT*: nodes are balls (centre, tube radius) with parent links and costs.

Storage is a set of preallocated numpy arrays (grown by doubling) so nearest-neighbour
and radius queries are one vectorized pass over the node positions. Costs follow
eq:total_cost_taes, whose turning term needs each node's grandparent: when a node is
re-parented, `reparent` recomputes the costs of its whole subtree so every stored cost
equals the cost recomputed from the root.
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.so3 import Array

from .cost import CostModel
from .vec import row_norms

NO_PARENT = -1


class Tree:
    """Ball tree rooted at the start: positions, radii, clearances, parents, children and costs."""

    def __init__(self, root: Array, radius: float, clearance: float, cost: CostModel, capacity: int = 1024) -> None:
        self.cost_model = cost
        self.pos = np.zeros((capacity, 3))
        self.radius = np.zeros(capacity)
        self.clearance = np.zeros(capacity)
        self.parent = np.full(capacity, NO_PARENT, dtype=np.int64)
        self.cost = np.zeros(capacity)
        self.children: list[list[int]] = []
        self.size = 0
        self.add(root, radius, clearance, NO_PARENT, 0.0)

    # ----------------------------------------------------------- building
    def add(self, pos: Array, radius: float, clearance: float, parent: int, cost: float) -> int:
        """Append a node and link it to its parent; returns its index."""
        if self.size == len(self.radius):
            self._grow()
        i = self.size
        self.pos[i] = pos
        self.radius[i] = radius
        self.clearance[i] = clearance
        self.parent[i] = parent
        self.cost[i] = cost
        self.children.append([])
        if parent != NO_PARENT:
            self.children[parent].append(i)
        self.size += 1
        return i

    def _grow(self) -> None:
        n = 2 * len(self.radius)
        for name in ("pos", "radius", "clearance", "cost"):
            old = getattr(self, name)
            new = np.zeros((n,) + old.shape[1:])
            new[: self.size] = old[: self.size]
            setattr(self, name, new)
        parent = np.full(n, NO_PARENT, dtype=np.int64)
        parent[: self.size] = self.parent[: self.size]
        self.parent = parent

    # ------------------------------------------------------------ queries
    def nearest(self, x: Array) -> int:
        """Index of the node nearest to x (one vectorized pass)."""
        d = self.pos[: self.size] - x
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def within(self, x: Array, r: float) -> tuple[Array, Array]:
        """Indices of nodes within distance r of x, and their distances."""
        d = row_norms(self.pos[: self.size] - x)
        idx = np.nonzero(d <= r)[0]
        return idx, d[idx]

    def costs_via(self, parents: Array, x: Array) -> Array:
        """Cost of x if attached to each candidate parent (eq:total_cost_taes, incremental)."""
        pp = self.parent[parents]
        has_pp = pp != NO_PARENT
        pp_pos = self.pos[np.where(has_pp, pp, 0)]
        return self.cost[parents] + self.cost_model.edge_cost(pp_pos, self.pos[parents], x, has_pp)

    def costs_to(self, i: int, targets: Array) -> Array:
        """Cost each target node would have with node i as its parent."""
        pp = self.parent[i]
        pp_pos = self.pos[pp if pp != NO_PARENT else 0]
        return self.cost[i] + self.cost_model.edge_cost(pp_pos, self.pos[i], self.pos[targets], pp != NO_PARENT)

    def path_to_root(self, i: int) -> list[int]:
        """Node indices from the root to node i."""
        out = [i]
        while self.parent[out[-1]] != NO_PARENT:
            out.append(int(self.parent[out[-1]]))
        return out[::-1]

    def is_ancestor(self, a: int, i: int) -> bool:
        """True when node a lies on the root path of node i (or is i)."""
        while i != NO_PARENT:
            if i == a:
                return True
            i = int(self.parent[i])
        return False

    # ------------------------------------------------------------- rewire
    def reparent(self, j: int, new_parent: int) -> None:
        """Make new_parent the parent of j and recompute the costs of j's subtree, level by level."""
        old = int(self.parent[j])
        if old != NO_PARENT:
            self.children[old].remove(j)
        self.parent[j] = new_parent
        self.children[new_parent].append(j)
        level = np.array([j])
        while level.size:
            p = self.parent[level]
            self.cost[level] = self._edge_costs(p, level) + self.cost[p]
            level = np.array([c for i in level for c in self.children[i]], dtype=np.int64)

    def _edge_costs(self, p: Array, nodes: Array) -> Array:
        """Cost increments of edges parent -> node for arrays of (non-root) nodes."""
        pp = self.parent[p]
        has_pp = pp != NO_PARENT
        return self.cost_model.edge_cost(self.pos[np.where(has_pp, pp, 0)], self.pos[p], self.pos[nodes], has_pp)

    def recomputed_costs(self) -> Array:
        """Every node's cost recomputed from the root along its parent chain (for checks)."""
        out = np.zeros(self.size)
        level = np.array([0])
        while level.size:
            nxt = np.array([c for i in level for c in self.children[i]], dtype=np.int64)
            if nxt.size:
                p = self.parent[nxt]
                out[nxt] = out[p] + self._edge_costs(p, nxt)
            level = nxt
        return out
