"""The compiled iteration of Algorithm alg:tube_rrtstar_cn: sample, steer, admit, NearConnect, ChooseParent, Rewire.

`search` runs up to n iterations in place on the tree, the sampler posteriors and the
counters, and returns early when the goal first joins the tree or the tree needs room; the
Python side (`tube_rrt.TubeRRTStar`) keeps the clock, the budget and the progress display.
Every piece it calls is the one implementation of its equation (sampling.py, extension.py,
certify.py, cost.py, tree.py); this module only sequences them.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cable_lift_common.clearance_kernel import ClearanceTables, point_clearance
from cable_lift_common.compiled import njit, njit_no_arrays
from cable_lift_common.so3 import Array
from cable_lift_common.vec_kernels import dist2_3, dist3

from .certify import ChainWork, chain_balls, chain_work
from .cost import CostModel
from .extension import ExtensionParams, Superquadric, extend
from .node_grid import NodeGrid, grid_insert, grid_nearest, grid_within
from .sampling import SamplerState, draw_sample, region_index, update_posterior
from .tree import NO_PARENT, TreeArrays, add_node, edge_cost_from, is_ancestor, reparent

DUPLICATE_TOLERANCE_M = 1e-9  # a new centre within this distance of a node repeats it

# indices into the int64 counters array
QUERIES, REWIRES, ADDED, SAMPLES_ADDED, GOAL, ITERATIONS, FIRST_ITERATION = range(7)
COUNTERS = 7

# return codes of `search`
DONE, FOUND_GOAL, NEED_ROOM = 0, 1, 2


class SearchConstants(NamedTuple):
    """Tube core and NearConnect constants, and the goal ball."""

    r_min: float
    r_max: float
    step: float  # eps_0
    gamma: float
    rho: float  # eq:rho_lower
    rho_mean: float  # mean subregion obstacle density
    min_step_fraction: float
    pullback_tries: int
    certify_depth: int
    adaptive: bool  # Algorithm alg:adaptive_expand, else eq:standard_rrt_expand
    goal: Array
    goal_radius: float
    goal_clearance: float


class Field(NamedTuple):
    """What steering needs beyond the tree: the extension constants, the potential and the density lattice."""

    params: ExtensionParams
    potential: Superquadric
    region_lower: Array
    region_cell: Array
    region_counts: Array
    density: Array


_SCALARS = {"float": float, "int": int, "bool": bool}


def typed(cls: type, **fields: object) -> tuple:
    """cls(**fields) with its float / int / bool fields converted, so the kernel always sees one signature
    (an int where a float belongs, e.g. r_max = 5 set from Python, would recompile it inside the clock)."""
    kinds = {k: getattr(a, "__forward_arg__", a) for k, a in cls.__annotations__.items()}  # NamedTuple keeps ForwardRefs
    return cls(**{k: _SCALARS[kinds[k]](v) if kinds[k] in _SCALARS else v for k, v in fields.items()})


@njit_no_arrays
def room_per_iteration(depth: int) -> int:
    """Most nodes one iteration adds: a chain of 2^depth balls and the goal."""
    return 2**depth + 1


@njit_no_arrays
def near_radius(k: SearchConstants, n: int) -> float:
    """r_n of eq:rn_cn: min((gamma log n / (rho n))^(1/3), 3 eps_0); 0 for a one-node tree."""
    if n <= 1:
        return 0.0
    if k.rho <= 0.0:  # no uniform component (epsilon_u = 0 or p_g = 1): eq:rn_cn's radius is unbounded
        return 3.0 * k.step
    return min((k.gamma * math.log(n) / (k.rho * n)) ** (1.0 / 3.0), 3.0 * k.step)


@njit_no_arrays
def steer(k: SearchConstants, f: Field, t: TreeArrays, stream: Array, i_near: int, target: Array, probe: Array,
          out: Array) -> None:
    """The new point from node i_near toward target into out (Algorithm alg:adaptive_expand or
    eq:standard_rrt_expand); `probe` (3,) is scratch. Never farther than target (standard Steer)."""
    near = t.pos[i_near]
    dist = dist3(target, near)
    if not k.adaptive:
        step = min(k.step, dist)
        for a in range(3):
            out[a] = near[a] + step * (target[a] - near[a]) / dist if dist > 0.0 else near[a]
        return
    parent = t.parent[i_near]
    rho_k = f.density[region_index(f.region_lower, f.region_cell, f.region_counts, near)]
    extend(f.params, f.potential, k.goal, stream, near, parent != NO_PARENT, t.pos[max(parent, 0)],
           max(t.clearance[i_near] - k.r_min, 0.0), target, k.rho_mean, rho_k, probe, out)
    step = dist3(out, near)
    if step > dist:
        for a in range(3):
            out[a] = near[a] + dist * (out[a] - near[a]) / step


class Scratch(NamedTuple):
    """Work arrays of a planner, allocated once, so no iteration allocates: the tube core's ray and the ball chain."""

    ray: Array  # (pullback_tries + 1, 3) candidate centres
    ray_clearance: Array  # (pullback_tries + 1,)
    known_t: Array  # (pullback_tries,) ray fractions already queried
    chain_p: Array  # (2^certify_depth, 3) the chain's centres
    chain_c: Array  # (2^certify_depth,) their clearances
    chain: ChainWork


def scratch(k: SearchConstants) -> Scratch:
    """Work arrays for the constants k."""
    rays, balls = k.pullback_tries + 1, 2**k.certify_depth
    return Scratch(np.empty((rays, 3)), np.empty(rays), np.empty(k.pullback_tries), np.empty((balls, 3)),
                   np.empty(balls), chain_work(k.certify_depth))


@njit_no_arrays
def admit(k: SearchConstants, tables: ClearanceTables, t: TreeArrays, i_near: int, x: Array, work: Scratch,
          counters: Array) -> int:
    """Tube core: the chain of balls from node i_near to x into work.chain_p / work.chain_c; returns its length, 0 if none.

    The new centre needs r > r_min (Remark 2). A centre that is blocked, or whose segment
    cannot be certified, is pulled halfway back toward node i_near, at most `pullback_tries`
    times and never below min_step_fraction * eps_0. All candidate centres of the ray are
    queried; the shorter ones then serve as the first links of the farther ones' ball chains
    (they sit at fractions 2^-(j - i) of candidate i's ray, exactly where bisection looks).
    """
    near = t.pos[i_near]
    length = dist3(x, near)
    if length == 0.0:
        return 0
    shortest = k.min_step_fraction * k.step
    n_ray = 1
    while n_ray <= k.pullback_tries and length / 2.0**n_ray >= shortest:
        n_ray += 1
    ray, clr = work.ray, work.ray_clearance
    first = 0
    for j in range(n_ray):
        fraction = length / 2.0**j
        for a in range(3):
            ray[j, a] = near[a] + fraction * ((x[a] - near[a]) / length)
        clr[j] = point_clearance(tables, ray[j, 0], ray[j, 1], ray[j, 2])
        if not clr[j] > k.r_min:
            first = j + 1  # candidates beyond a blocked point are refuted
    counters[QUERIES] += n_ray
    for i in range(first, n_ray):
        for j in range(i + 1, n_ray):
            work.known_t[j - i - 1] = 2.0 ** (i - j)
        n = chain_balls(tables, k.r_min, k.r_max, near, t.clearance[i_near], ray[i], clr[i], k.certify_depth,
                        work.known_t[:n_ray - 1 - i], ray[i + 1:n_ray], clr[i + 1:n_ray], work.chain_p,
                        work.chain_c, counters[QUERIES:QUERIES + 1], work.chain)
        if n > 0:
            return n
    return 0


@njit_no_arrays
def certified_neighbours(k: SearchConstants, t: TreeArrays, x: Array, r: float, out: Array) -> int:
    """Nodes whose balls overlap the ball (x, r) by the edge rule, within the near radius r_n, in index
    order; returns the count. A scan: the ball is a sizeable part of the workspace, so grid cells would
    visit about as many nodes."""
    reach = min(r, k.r_max) + k.r_max - 2.0 * k.r_min
    rn = near_radius(k, t.size[0])
    limit = min(rn, reach) if rn > 0.0 else reach
    limit2 = limit * limit
    m = 0
    for i in range(t.size[0]):
        d2 = dist2_3(t.pos[i], x)
        if d2 <= limit2:  # the square root only for the nodes inside the near ball
            d = math.sqrt(d2)
            if d <= limit and d <= t.radius[i] + r - 2.0 * k.r_min:
                out[m] = i
                m += 1
    return m


@njit_no_arrays
def _add(t: TreeArrays, g: NodeGrid, x: Array, r: float, c: float, parent: int, cost: float) -> int:
    """add_node, filed in the node grid."""
    i = add_node(t, x, r, c, parent, cost)
    grid_insert(g, t, i)
    return i


@njit_no_arrays
def _with(idx: Array, m: int, node: int) -> int:
    """Append node to idx[:m] unless present; returns the new count."""
    for q in range(m):
        if idx[q] == node:
            return m
    idx[m] = node
    return m + 1


class NodeBuffers(NamedTuple):
    """Work arrays as long as the tree's capacity, allocated once per `search` call."""

    idx: Array  # int64: neighbour lists
    stack: Array  # int64: the subtree walk of `reparent`
    via: Array  # float: rewire costs through the new node
    was: Array  # float: the candidates' costs before rewiring


@njit_no_arrays
def rewire(w: CostModel, t: TreeArrays, new: int, cand: Array, skip: int, b: NodeBuffers, counters: Array) -> None:
    """Re-parent each candidate (but `skip`) through `new` where that lowers its cost; subtrees are recomputed."""
    m = cand.shape[0]
    via, was, stack = b.via, b.was, b.stack
    for q in range(m):
        via[q] = t.cost[new] + edge_cost_from(w, t, new, t.pos[cand[q]])
        was[q] = t.cost[cand[q]]
    for q in range(m):
        j = cand[q]
        # cheaper than before any rewire, and still cheaper now (an earlier rewire may have changed cost[j])
        if j == skip or not via[q] < was[q] or not via[q] < t.cost[j]:
            continue
        if not is_ancestor(t, j, new):
            reparent(w, t, j, new, stack)
            counters[REWIRES] += 1


@njit_no_arrays
def insert(k: SearchConstants, w: CostModel, t: TreeArrays, g: NodeGrid, x: Array, r: float, c: float,
           idx: Array, b: NodeBuffers, counters: Array) -> int:
    """ChooseParent among the certified neighbours idx, add the node, Rewire (Algorithm alg:tube_rrtstar_cn)."""
    best, best_cost = -1, np.inf
    for q in range(idx.shape[0]):
        cost = t.cost[idx[q]] + edge_cost_from(w, t, idx[q], x)
        if cost < best_cost:
            best, best_cost = idx[q], cost
    new = _add(t, g, x, r, c, best, best_cost)
    rewire(w, t, new, idx, best, b, counters)
    return new


@njit_no_arrays
def connect_goal(k: SearchConstants, w: CostModel, t: TreeArrays, g: NodeGrid, new: int, b: NodeBuffers,
                 counters: Array) -> None:
    """Goal rule: the goal joins the tree once a node's ball certifiably overlaps the goal's ball."""
    d = dist3(t.pos[new], k.goal)
    if d < DUPLICATE_TOLERANCE_M:
        counters[GOAL] = new
        return
    if d > t.radius[new] + k.goal_radius - 2.0 * k.r_min:
        return
    idx = b.idx
    m = _with(idx, certified_neighbours(k, t, k.goal, k.goal_radius, idx), new)
    counters[GOAL] = insert(k, w, t, g, k.goal, k.goal_radius, k.goal_clearance, idx[:m], b, counters)


@njit_no_arrays
def _repeats_a_node(t: TreeArrays, g: NodeGrid, chain_p: Array, n: int, buf: Array) -> bool:
    """True when a chain centre coincides with a tree node: a repeated sample (the goal bias draws the same
    point again) steers from the same node to the same centre, which would add a zero-length edge."""
    for q in range(n):
        if grid_within(g, t, chain_p[q], DUPLICATE_TOLERANCE_M, buf) > 0:
            return True
    return False


@njit(cache=True)
def search(k: SearchConstants, w: CostModel, f: Field, tables: ClearanceTables, s: SamplerState,
           stream: Array, t: TreeArrays, g: NodeGrid, work: Scratch, counters: Array, n: int) -> int:
    """Run up to n iterations; FOUND_GOAL right after the goal first joins, NEED_ROOM before the tree fills."""
    cap = t.radius.shape[0]
    room = room_per_iteration(k.certify_depth)
    b = NodeBuffers(np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64), np.empty(cap), np.empty(cap))
    idx = b.idx
    chain_p, chain_c = work.chain_p, work.chain_c
    sample, probe, x_new = np.empty(3), np.empty(3), np.empty(3)
    for _ in range(n):
        if t.size[0] + room > cap:
            return NEED_ROOM
        counters[ITERATIONS] += 1
        region = draw_sample(s, stream, sample)
        i_near, gap = grid_nearest(g, t, sample)
        ok = False
        if gap > 0.0:
            steer(k, f, t, stream, i_near, sample, probe, x_new)
            m = admit(k, tables, t, i_near, x_new, work, counters)
            if m > 0 and not _repeats_a_node(t, g, chain_p, m, idx):
                prev = i_near
                for q in range(m):
                    x, c = chain_p[q], chain_c[q]
                    r = min(c, k.r_max)
                    if q < m - 1:  # certification balls hang on the chain
                        prev = _add(t, g, x, r, c, prev, t.cost[prev] + edge_cost_from(w, t, prev, x))
                    else:  # the new node: NearConnect, ChooseParent, Rewire
                        cnt = _with(idx, certified_neighbours(k, t, x, r, idx), prev)
                        prev = insert(k, w, t, g, x, r, c, idx[:cnt], b, counters)
                    counters[ADDED] += 1
                    if counters[GOAL] == NO_PARENT:
                        connect_goal(k, w, t, g, prev, b, counters)
                        if counters[GOAL] != NO_PARENT:
                            counters[FIRST_ITERATION] = counters[ITERATIONS]
                ok = True
                counters[SAMPLES_ADDED] += 1
        update_posterior(s, region, ok)
        if counters[FIRST_ITERATION] == counters[ITERATIONS]:
            return FOUND_GOAL
    return DONE
