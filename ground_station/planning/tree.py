"""The search tree of Tube-RRT*: nodes are balls (centre, tube radius) with parent links and costs.

Storage is preallocated numpy arrays (`TreeArrays`, grown by the Python side when full) that
the compiled search edits in place; children are linked lists (first child, next sibling).
Costs follow eq:total_cost_taes, whose turning term needs each node's grandparent: when a
node is re-parented, `reparent` recomputes its whole subtree so every stored cost equals the
cost recomputed from the root.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cable_lift_common.compiled import njit_no_arrays
from cable_lift_common.so3 import Array

from .cost import CostModel, edge_increment
from .node_grid import grid_insert, node_grid, with_capacity

NO_PARENT = -1


class TreeArrays(NamedTuple):
    """Node storage; `size[0]` nodes are in use."""

    pos: Array  # (cap, 3) centres
    radius: Array  # (cap,) tube radius: clearance capped at r_max
    clearance: Array  # (cap,)
    parent: Array  # (cap,) int64, NO_PARENT at the root
    cost: Array  # (cap,) J from the root
    first_child: Array  # (cap,) int64, -1 when none
    next_sibling: Array  # (cap,) int64, -1 when last
    size: Array  # (1,) int64


def empty_tree(capacity: int) -> TreeArrays:
    """Storage for `capacity` nodes, none in use."""
    links = np.full(capacity, -1, dtype=np.int64)
    return TreeArrays(np.zeros((capacity, 3)), np.zeros(capacity), np.zeros(capacity), links.copy(),
                      np.zeros(capacity), links.copy(), links.copy(), np.zeros(1, dtype=np.int64))


def grown(t: TreeArrays, capacity: int) -> TreeArrays:
    """A copy of t with room for `capacity` nodes."""
    out = empty_tree(capacity)
    n = int(t.size[0])
    for old, new in zip(t[:-1], out[:-1]):
        new[:n] = old[:n]
    out.size[0] = n
    return out


@njit_no_arrays
def edge_cost_from(w: CostModel, t: TreeArrays, i: int, x: Array) -> float:
    """Cost increment of the edge node i -> x (its turning term uses i's parent)."""
    pp = t.parent[i]
    return edge_increment(w, pp != NO_PARENT, t.pos[max(pp, 0)], t.pos[i], x)


@njit_no_arrays
def add_node(t: TreeArrays, x: Array, r: float, c: float, parent: int, cost: float) -> int:
    """Append a node (the caller keeps capacity) and link it under `parent`; returns its index."""
    i = t.size[0]
    t.pos[i, 0], t.pos[i, 1], t.pos[i, 2] = x[0], x[1], x[2]
    t.radius[i], t.clearance[i], t.parent[i], t.cost[i] = r, c, parent, cost
    t.first_child[i] = -1
    t.next_sibling[i] = -1
    if parent != NO_PARENT:
        t.next_sibling[i] = t.first_child[parent]
        t.first_child[parent] = i
    t.size[0] = i + 1
    return i


@njit_no_arrays
def is_ancestor(t: TreeArrays, a: int, i: int) -> bool:
    """True when node a lies on the root path of node i (or is i)."""
    while i != NO_PARENT:
        if i == a:
            return True
        i = t.parent[i]
    return False


@njit_no_arrays
def reparent(w: CostModel, t: TreeArrays, j: int, new_parent: int, stack: Array) -> None:
    """Make new_parent the parent of j and recompute the costs of j's subtree (parents before children)."""
    old = t.parent[j]
    if t.first_child[old] == j:
        t.first_child[old] = t.next_sibling[j]
    else:
        k = t.first_child[old]
        while t.next_sibling[k] != j:
            k = t.next_sibling[k]
        t.next_sibling[k] = t.next_sibling[j]
    t.parent[j] = new_parent
    t.next_sibling[j] = t.first_child[new_parent]
    t.first_child[new_parent] = j
    top = 0
    stack[0] = j
    while top >= 0:
        n = stack[top]
        top -= 1
        p = t.parent[n]
        t.cost[n] = t.cost[p] + edge_cost_from(w, t, p, t.pos[n])
        c = t.first_child[n]
        while c != -1:
            top += 1
            stack[top] = c
            c = t.next_sibling[c]


class Tree:
    """The planner's tree: `TreeArrays` and its node grid, plus growth, root paths and an independent cost check."""

    def __init__(self, root: Array, radius: float, clearance: float, cost: CostModel, lower: Array, upper: Array,
                 cell: float, capacity: int = 1024) -> None:
        self.cost_model = cost
        self.arrays = empty_tree(capacity)
        self.grid = node_grid(lower, upper, cell, capacity)
        grid_insert(self.grid, self.arrays, add_node(self.arrays, np.asarray(root, float), radius, clearance,
                                                      NO_PARENT, 0.0))

    @property
    def size(self) -> int:
        """Nodes in use."""
        return int(self.arrays.size[0])

    @property
    def pos(self) -> Array:
        return self.arrays.pos

    @property
    def radius(self) -> Array:
        return self.arrays.radius

    @property
    def parent(self) -> Array:
        return self.arrays.parent

    @property
    def cost(self) -> Array:
        return self.arrays.cost

    def reserve(self, room: int) -> None:
        """Make room for `room` more nodes (doubling)."""
        cap = len(self.arrays.radius)
        if self.size + room > cap:
            self.arrays = grown(self.arrays, max(2 * cap, self.size + room))
            self.grid = with_capacity(self.grid, len(self.arrays.radius))

    def path_to_root(self, i: int) -> list[int]:
        """Node indices from the root to node i."""
        out = [i]
        while self.parent[out[-1]] != NO_PARENT:
            out.append(int(self.parent[out[-1]]))
        return out[::-1]

    def recomputed_costs(self) -> Array:
        """Every node's cost recomputed from the root along its parent pointers (for checks)."""
        out = np.full(self.size, np.nan)
        out[0] = 0.0
        for i in range(1, self.size):
            chain = [i]
            while np.isnan(out[chain[-1]]):
                chain.append(int(self.parent[chain[-1]]))
            for c in reversed(chain[:-1]):
                p = int(self.parent[c])
                out[c] = out[p] + edge_cost_from(self.cost_model, self.arrays, p, self.pos[c])
        return out
