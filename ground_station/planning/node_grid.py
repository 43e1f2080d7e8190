"""A uniform bucket grid over the tree's nodes, for exact nearest-node and radius queries.

Each cell keeps a linked list of the nodes whose centres lie in it (`head` per cell, `next`
per node). Queries return exactly what a scan of every node returns, ties included (the
lowest node index wins; radius results are the same set, in cell order), so the search is the
same draw for draw; they only visit the cells that can hold an answer. Small trees are scanned.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from cable_lift_common.compiled import njit_no_arrays
from cable_lift_common.so3 import Array
from cable_lift_common.vec_kernels import dist2_3

if TYPE_CHECKING:  # tree.py builds its grid from this module
    from .tree import TreeArrays

SCAN_BELOW = 256  # nodes: below this a plain scan is as fast
MAX_CELLS = 32_768  # the grid never has more cells than this, whatever the step


def node_cell_size(lower: Array, upper: Array, step: float) -> float:
    """Cell side: the extension step eps_0 (about the node spacing), but at least the side that keeps
    the grid within MAX_CELLS cells (a tiny step would otherwise make millions of empty cells)."""
    volume = float(np.prod(np.asarray(upper, float) - np.asarray(lower, float)))
    return max(float(step), (volume / MAX_CELLS) ** (1.0 / 3.0))


class NodeGrid(NamedTuple):
    """Buckets of node indices over the workspace."""

    lower: Array  # (3,)
    cell: float
    shape: Array  # (3,) int64
    head: Array  # (cells,) int64: first node of each cell, -1 when empty
    next: Array  # (node capacity,) int64: next node in the same cell, -1 at the end


def node_grid(lower: Array, upper: Array, cell: float, capacity: int) -> NodeGrid:
    """An empty grid of cubic cells of side `cell` covering [lower, upper]."""
    shape = np.maximum(np.ceil((np.asarray(upper) - np.asarray(lower)) / cell).astype(np.int64), 1)
    return NodeGrid(np.asarray(lower, float), float(cell), shape, np.full(int(np.prod(shape)), -1, dtype=np.int64),
                    np.full(capacity, -1, dtype=np.int64))


def with_capacity(g: NodeGrid, capacity: int) -> NodeGrid:
    """g with room for `capacity` nodes."""
    nxt = np.full(capacity, -1, dtype=np.int64)
    nxt[: len(g.next)] = g.next
    return g._replace(next=nxt)


@njit_no_arrays
def _cell_of(g: NodeGrid, x: float, axis: int) -> int:
    """Cell index of coordinate x along an axis, clamped to the grid."""
    return min(max(int(math.floor((x - g.lower[axis]) / g.cell)), 0), g.shape[axis] - 1)


@njit_no_arrays
def _flat(g: NodeGrid, i: int, j: int, k: int) -> int:
    return (i * g.shape[1] + j) * g.shape[2] + k


@njit_no_arrays
def grid_insert(g: NodeGrid, t: TreeArrays, node: int) -> None:
    """File node into the cell of its centre."""
    c = _flat(g, _cell_of(g, t.pos[node, 0], 0), _cell_of(g, t.pos[node, 1], 1), _cell_of(g, t.pos[node, 2], 2))
    g.next[node] = g.head[c]
    g.head[c] = node


@njit_no_arrays
def _scan_nearest(t: TreeArrays, x: Array) -> tuple[int, float]:
    """The nearest node by a scan of all nodes (lowest index among equals)."""
    best, best_d2 = 0, np.inf
    for i in range(t.size[0]):
        d2 = dist2_3(t.pos[i], x)
        if d2 < best_d2:
            best, best_d2 = i, d2
    return best, math.sqrt(best_d2)


@njit_no_arrays
def grid_nearest(g: NodeGrid, t: TreeArrays, x: Array) -> tuple[int, float]:
    """The node nearest to x (lowest index among equals) and its distance.

    Cells are visited in shells of growing Chebyshev radius s around x's cell (clamped to the
    grid). An unvisited node lies beyond one of the shell's faces that still has cells behind
    it, so its distance is at least x's distance to the nearest such face; the search stops once
    the best distance is below that bound. Once the shells have visited more cells than there
    are nodes, a scan finishes the query.
    """
    n = t.size[0]
    if n < SCAN_BELOW:
        return _scan_nearest(t, x)
    best, best_d2 = 0, np.inf
    ci, cj, ck = _cell_of(g, x[0], 0), _cell_of(g, x[1], 1), _cell_of(g, x[2], 2)
    s_max = max(g.shape[0], max(g.shape[1], g.shape[2]))
    visited = 0
    for s in range(s_max + 1):
        if visited > n:  # the shells cost more than a scan would (a query far from a sparse tree)
            return _scan_nearest(t, x)
        for i in range(max(ci - s, 0), min(ci + s, g.shape[0] - 1) + 1):
            for j in range(max(cj - s, 0), min(cj + s, g.shape[1] - 1) + 1):
                edge = abs(i - ci) == s or abs(j - cj) == s
                k = max(ck - s, 0)
                while k <= min(ck + s, g.shape[2] - 1):
                    visited += 1
                    node = g.head[_flat(g, i, j, k)]
                    while node != -1:
                        d2 = dist2_3(t.pos[node], x)
                        if d2 < best_d2 or (d2 == best_d2 and node < best):
                            best, best_d2 = node, d2
                        node = g.next[node]
                    # inside the shell only its two k faces are new
                    k = k + 1 if edge or k == ck + s else max(ck + s, k + 1)
        bound = _unvisited_distance(g, x, ci, cj, ck, s)
        if best_d2 < bound * bound or bound == np.inf:  # strict: an unvisited node cannot even tie
            break
    return best, math.sqrt(best_d2)


@njit_no_arrays
def _unvisited_distance(g: NodeGrid, x: Array, ci: int, cj: int, ck: int, s: int) -> float:
    """Lower bound on the distance from x to any cell outside shell s around (ci, cj, ck): the distance
    to the nearest face of the shell with grid cells beyond it (+inf when the shell covers the grid)."""
    bound = np.inf
    for a, c in ((0, ci), (1, cj), (2, ck)):
        if c - s > 0:
            bound = min(bound, x[a] - (g.lower[a] + (c - s) * g.cell))
        if c + s < g.shape[a] - 1:
            bound = min(bound, g.lower[a] + (c + s + 1) * g.cell - x[a])
    return max(bound, 0.0)  # x outside the grid is beyond no face that has cells behind it; kept safe anyway


@njit_no_arrays
def grid_within(g: NodeGrid, t: TreeArrays, x: Array, radius: float, out: Array) -> int:
    """Nodes within `radius` of x into out, cell by cell (not sorted); returns the count."""
    m = 0
    r2 = radius * radius
    for i in range(_cell_of(g, x[0] - radius, 0), _cell_of(g, x[0] + radius, 0) + 1):
        for j in range(_cell_of(g, x[1] - radius, 1), _cell_of(g, x[1] + radius, 1) + 1):
            for k in range(_cell_of(g, x[2] - radius, 2), _cell_of(g, x[2] + radius, 2) + 1):
                node = g.head[_flat(g, i, j, k)]
                while node != -1:
                    if dist2_3(t.pos[node], x) <= r2:
                        out[m] = node
                        m += 1
                    node = g.next[node]
    return m
