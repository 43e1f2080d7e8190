"""Algorithm alg:tube_rrtstar_cn: Tube-RRT* with switchable sampling, extension and cost.

One planner, four variants (`VARIANT_PARTS`): `tube` (uniform + goal bias, fixed step,
length cost), `stube` (active mixed sampling), `aetube` (adaptive extension) and
`enhanced` (both, plus the composite cost eq:total_cost_taes).

Tube core (all variants): a node is a ball centred at its position with radius equal to
its clearance capped at r_max, kept only if the radius exceeds r_min (Remark 2). Two
nodes may be joined only if their centres are d <= r_i + r_j - 2 r_min apart: every point
of the segment then has clearance >= (r_i + r_j - d) / 2 >= r_min (clearance is
1-Lipschitz), so the edge is certified with no further check.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cable_lift_common.params.planner import PlannerParams
from cable_lift_common.so3 import Array
from cable_lift_common.world import World

from .certify import certify_chain
from .cost import CostModel, path_length, turning_angle_sum
from .extension import AdaptiveExtender, ExtensionParams, Superquadric
from .probe import ClearanceProbe
from .result import PlanResult, TreeSnapshot
from .sampling import ActiveSampler, Regions, UniformSampler
from .tree import NO_PARENT, Tree
from .vec import norm3, unit3


@dataclass(frozen=True)
class Parts:
    """Which of the paper's three additions a variant uses."""

    mixed_sampling: bool
    adaptive_extension: bool
    composite_cost: bool


VARIANT_PARTS: dict[str, Parts] = {
    "tube": Parts(False, False, False),
    "stube": Parts(True, False, False),
    "aetube": Parts(False, True, False),
    "enhanced": Parts(True, True, True),
}

Progress = Callable[[int, int], None]  # (iterations done, budget)
DUPLICATE_TOLERANCE_M = 1e-9  # a new centre this close to a node repeats it


class StartGoalError(ValueError):
    """Start or goal has no clearance r_min (the CLI turns it into exit 2)."""


class TubeRRTStar:
    """Anytime Tube-RRT* on one world; `run()` returns a PlanResult (success or not)."""

    def __init__(self, world: World, start: Array, goal: Array, r_min: float, params: PlannerParams,
                 variant: str | None = None, seed: int | None = None) -> None:
        self.world = world
        self.start = np.asarray(start, float)
        self.goal = np.asarray(goal, float)
        self.r_min = float(r_min)
        self.params = params
        self.variant = variant or params.variant
        self.parts = VARIANT_PARTS[self.variant]
        self.seed = params.seed if seed is None else int(seed)
        setup_start = time.perf_counter()
        ss = np.random.SeedSequence(self.seed)
        search_seq, density_seq = ss.spawn(2)
        self.rng = np.random.default_rng(search_seq)
        self.probe = ClearanceProbe(world)
        for name, p in (("start", self.start), ("goal", self.goal)):
            c = world.clearance_at(p)
            if not c > self.r_min:
                raise StartGoalError(f"{name} {p.tolist()} has clearance {c:.3f} m, not above the system radius "
                                     f"r_min = {self.r_min:.3f} m: move it away from obstacles and walls")
        # Setup: the partition and its Monte Carlo densities (queries counted apart, time counted in T_first).
        self.regions = Regions(world.lower, world.upper, params.regions)
        setup = ClearanceProbe(world)
        self.regions.estimate_density(lambda x: setup(x) <= 0.0, params.density_samples,
                                      np.random.default_rng(density_seq))
        self.setup_queries = setup.queries
        self.cost_model = CostModel(w_l=params.w_l, w_a=params.w_a if self.parts.composite_cost else 0.0,
                                    d_ref=params.d_ref, v_ref=params.v_ref, dt=params.dt)
        c0 = self.probe.at(self.start)
        self.tree = Tree(self.start, min(c0, params.r_max), c0, self.cost_model)
        cg = self.probe.at(self.goal)
        self.goal_radius, self.goal_clearance = min(cg, params.r_max), cg
        if self.parts.mixed_sampling:
            self.sampler: ActiveSampler | UniformSampler = ActiveSampler(
                self.regions, self.goal, params.epsilon_u, params.p_goal, params.kappa_p, self.rng)
            uniform_weight = params.epsilon_u
        else:
            self.sampler = UniformSampler(world.lower, world.upper, self.goal, params.p_goal, self.rng)
            uniform_weight = 1.0 - params.p_goal
        self.rho_mean = self.regions.mean_density
        free_volume = float(np.prod(world.upper - world.lower)) * (1.0 - self.rho_mean)
        self.rho = uniform_weight * params.p_l / max(free_volume, 1e-9)  # eq:rho_lower
        self.extender: AdaptiveExtender | None = None
        if self.parts.adaptive_extension:
            field = Superquadric(world.centers, world.rotations, world.half_sizes + self.r_min, params.sq_a,
                                 params.sq_eta, params.sq_shape_a, params.sq_shape_b, params.sq_c_floor,
                                 world.axis_aligned) \
                if world.num_obstacles else None
            ep = ExtensionParams(eps0=params.step, tau=params.turn_tau, beta=params.turn_beta,
                                 softmin_alpha=params.softmin_alpha, d0=params.d0, p_e=params.p_e,
                                 k_rep=params.k_rep, k_att=params.k_att, k_line=params.k_line, f0=params.f0,
                                 k_lambda=params.k_lambda, s_lambda_max=params.s_lambda_max)
            self.extender = AdaptiveExtender(field, self.goal, ep, self.rng)
        self.goal_index: int | None = None
        self.rewires = 0
        self._near_cache = (0, 0.0)
        self.setup_s = time.perf_counter() - setup_start  # counted in T_first

    # ------------------------------------------------------------ pieces
    def near_radius(self) -> float:
        """r_n of eq:rn_cn: min((gamma log n / (rho n))^(1/3), 3 eps_0)."""
        n = self.tree.size
        if n != self._near_cache[0]:
            r = (self.params.gamma * math.log(n) / (self.rho * n)) ** (1.0 / 3.0) if n > 1 else 0.0
            self._near_cache = (n, min(r, 3.0 * self.params.step))
        return self._near_cache[1]

    def steer(self, i_near: int, target: Array) -> Array:
        """The new point from node i_near toward target (Algorithm alg:adaptive_expand or eq:standard_rrt_expand)."""
        tree, p = self.tree, self.params
        near = tree.pos[i_near]
        dist = norm3(target - near)
        if self.extender is None:
            return near + min(p.step, dist) * unit3(target - near)
        parent = tree.parent[i_near]
        x = self.extender.extend(near, tree.pos[parent] if parent != NO_PARENT else None,
                                 max(tree.clearance[i_near] - self.r_min, 0.0), target,
                                 self.rho_mean, float(self.regions.density[self.regions.index_of(near)]))
        step = norm3(x - near)
        return near + min(step, dist) * unit3(x - near) if step > dist else x

    def admit(self, i_near: int, x: Array) -> list[tuple[Array, float]] | None:
        """Tube core: the chain of balls (centre, clearance) from node i_near to x, or None.

        The new centre needs r > r_min (Remark 2). A centre that is blocked, or whose segment
        cannot be certified, is pulled halfway back toward node i_near, at most
        `pullback_tries` times and never below min_step_fraction * eps_0. All candidate
        centres of the ray are queried in one vectorized call (each point counts); the
        shorter candidates then serve as the first links of the farther ones' ball chains.
        """
        tree, p = self.tree, self.params
        near = tree.pos[i_near]
        length = norm3(x - near)
        if length == 0.0:
            return None
        shortest = p.min_step_fraction * p.step
        halvings = [k for k in range(p.pullback_tries + 1) if k == 0 or length / 2.0**k >= shortest]
        lengths = length / 2.0 ** np.array(halvings)
        ray = near + lengths[:, None] * ((x - near) / length)
        clr = self.probe(ray)
        free = clr > self.r_min
        blocked = np.nonzero(~free)[0]
        first = int(blocked.max()) + 1 if blocked.size else 0  # candidates beyond a blocked point are refuted
        for k in range(first, len(ray)):
            # the shorter candidates sit at fractions 2^-(j - k) of this ray: bisection reuses them
            known = {2.0 ** (k - j): (ray[j], float(clr[j])) for j in range(k + 1, len(ray))}
            chain = self.certify(near, float(tree.clearance[i_near]), ray[k], float(clr[k]), p.certify_depth, known)
            if chain is not None:
                return chain
        return None

    def certify(self, a: Array, ca: float, b: Array, cb: float, depth: int,
                known: dict[float, tuple[Array, float]]) -> list[tuple[Array, float]] | None:
        """The ball chain from a to b by the edge rule (see `certify_chain`), or None."""
        return certify_chain(self.probe, self.r_min, self.params.r_max, a, ca, b, cb, depth, known)

    def certified_neighbours(self, x: Array, r: float) -> Array:
        """Tree nodes whose balls overlap the ball (x, r) by the edge rule (within the near radius r_n)."""
        tree = self.tree
        reach = min(r, self.params.r_max) + self.params.r_max - 2.0 * self.r_min
        rn = self.near_radius()
        idx, dist = tree.within(x, min(rn, reach) if rn > 0.0 else reach)
        return idx[dist <= tree.radius[idx] + r - 2.0 * self.r_min]

    def repeats_a_node(self, chain: list[tuple[Array, float]]) -> bool:
        """True when a chain centre coincides with a tree node: a repeated sample (the goal bias draws the
        same point again) steers from the same node to the same centre, which would add a zero-length edge."""
        tree = self.tree
        return any(norm3(x - tree.pos[tree.nearest(x)]) < DUPLICATE_TOLERANCE_M for x, _ in chain)

    def insert(self, x: Array, r: float, c: float, idx: Array) -> int:
        """ChooseParent among the certified neighbours idx, add the node, Rewire (Algorithm alg:tube_rrtstar_cn)."""
        tree = self.tree
        costs = tree.costs_via(idx, x)
        best = int(np.argmin(costs))
        new = tree.add(x, r, c, int(idx[best]), float(costs[best]))
        self.rewire(new, idx[idx != idx[best]])
        return new

    def rewire(self, new: int, candidates: Array) -> None:
        """Re-parent candidates through `new` where that lowers their cost; subtree costs are recomputed."""
        tree = self.tree
        if candidates.size == 0:
            return
        via = tree.costs_to(new, candidates)
        better = np.nonzero(via < tree.cost[candidates])[0]
        for k, pos in enumerate(better):
            j = int(candidates[pos])
            if k > 0 and not via[pos] < tree.cost[j]:  # an earlier rewire may have lowered cost[j]
                continue
            if not tree.is_ancestor(j, new):
                tree.reparent(j, new)
                self.rewires += 1

    def connect_goal(self, new: int) -> None:
        """Goal rule: the goal joins the tree once a node's ball certifiably overlaps the goal's ball."""
        tree = self.tree
        d = norm3(tree.pos[new] - self.goal)
        if d < 1e-9:
            self.goal_index = new
            return
        r = self.goal_radius
        if d > tree.radius[new] + r - 2.0 * self.r_min:
            return
        idx = self.certified_neighbours(self.goal, r)
        self.goal_index = self.insert(self.goal, r, self.goal_clearance, idx if new in idx else np.append(idx, new))

    # --------------------------------------------------------------- run
    def run(self, budget: int | None = None, progress: Progress | None = None) -> PlanResult:
        """Iterate to the budget (or the first solution when stop_at_first); returns the best path."""
        p = self.params
        budget = p.max_iterations if budget is None else int(budget)
        tree = self.tree
        t0 = time.perf_counter()
        first: dict[str, float] = {}
        added = samples_added = iterations = 0
        for iterations in range(1, budget + 1):
            if time.perf_counter() - t0 > p.time_limit_s:
                iterations -= 1
                break
            sample = self.sampler.sample()
            i_near = tree.nearest(sample.point)
            ok = False
            if norm3(sample.point - tree.pos[i_near]) > 0.0:
                chain = self.admit(i_near, self.steer(i_near, sample.point))
                if chain is not None and self.repeats_a_node(chain):
                    chain = None
                if chain is not None:
                    prev = i_near
                    for k, (x, c) in enumerate(chain):
                        r = min(c, self.params.r_max)
                        if k < len(chain) - 1:  # certification balls hang on the chain
                            prev = tree.add(x, r, c, prev, float(tree.costs_via(np.array([prev]), x)[0]))
                        else:  # the new node: NearConnect, ChooseParent, Rewire
                            idx = self.certified_neighbours(x, r)
                            prev = self.insert(x, r, c, idx if prev in idx else np.append(idx, prev))
                        added += 1
                        if self.goal_index is None:
                            self.connect_goal(prev)
                            if self.goal_index is not None:
                                first = self._first_solution(self.setup_s + time.perf_counter() - t0,
                                                             iterations)
                    ok = True
                    samples_added += 1
            self.sampler.update(sample, ok)
            if progress is not None and iterations % 100 == 0:
                progress(iterations, budget)
            if first and p.stop_at_first:
                break
        elapsed = time.perf_counter() - t0
        return self._result(iterations, added, samples_added, elapsed, first)

    def _first_solution(self, t: float, iteration: int) -> dict[str, float]:
        pts = self.tree.pos[self.tree.path_to_root(self.goal_index)]
        return {"t_first_s": t, "iteration_first": iteration, "first_path_length_m": path_length(pts),
                "first_turning_angle_sum_rad": turning_angle_sum(pts),
                "first_cost": float(self.tree.cost[self.goal_index])}

    def _result(self, iterations: int, added: int, samples_added: int, elapsed: float, first: dict[str, float]) -> PlanResult:
        tree = self.tree
        n = tree.size
        snapshot = TreeSnapshot(tree.pos[:n].copy(), tree.radius[:n].copy(), tree.parent[:n].copy())
        straight = norm3(self.goal - self.start)
        metrics: dict[str, object] = {
            "variant": self.variant, "seed": self.seed, "success": self.goal_index is not None,
            "iterations": iterations, "samples": iterations, "collision_checks": self.probe.queries,
            "setup_collision_checks": self.setup_queries, "nodes": n,
            "rewires": self.rewires, "nodes_added": added, "samples_added": samples_added,
            "effective_sampling_ratio": samples_added / iterations if iterations else 0.0,
            "time_s": elapsed, "setup_s": self.setup_s, "iterations_per_s": iterations / elapsed if elapsed > 0 else 0.0,
            "straight_line_m": straight, "r_min_m": self.r_min,
            "t_first_s": None, "iteration_first": None, "first_path_length_m": None,
            "first_turning_angle_sum_rad": None, "first_cost": None,
            "path_length_m": None, "path_length_ratio": None, "turning_angle_sum_rad": None, "final_cost": None,
        }
        metrics.update(first)
        if self.goal_index is None:
            return PlanResult(self.variant, self.seed, False, np.zeros((0, 3)), np.zeros(0), snapshot, metrics)
        nodes = tree.path_to_root(self.goal_index)
        pts = tree.pos[nodes].copy()
        length = path_length(pts)
        metrics.update({"path_length_m": length, "path_length_ratio": length / straight,
                        "turning_angle_sum_rad": turning_angle_sum(pts),
                        "final_cost": float(tree.cost[self.goal_index])})
        return PlanResult(self.variant, self.seed, True, pts, tree.radius[nodes].copy(), snapshot, metrics)
