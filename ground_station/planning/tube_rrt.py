"""Algorithm alg:tube_rrtstar_cn: Tube-RRT* with switchable sampling, extension and cost.

One planner, four variants (`VARIANT_PARTS`): `tube` (uniform + goal bias, fixed step,
length cost), `stube` (active mixed sampling), `aetube` (adaptive extension) and
`enhanced` (both, plus the composite cost eq:total_cost_taes).

Tube core (all variants): a node is a ball centred at its position with radius equal to
its clearance capped at r_max, kept only if the radius exceeds r_min (Remark 2). Two
nodes may be joined only if their centres are d <= r_i + r_j - 2 r_min apart: every point
of the segment then has clearance >= (r_i + r_j - d) / 2 >= r_min (clearance is
1-Lipschitz), so the edge is certified with no further check.

This class sets the problem up and keeps the clock; the iterations run compiled in
`search.search`, in chunks of `CHUNK` between which the time cap and progress are checked.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cable_lift_common.params.planner import PlannerParams
from cable_lift_common.so3 import Array
from cable_lift_common.world import World

from . import search as kernel
from .cost import CostModel, path_length, turning_angle_sum
from .extension import ExtensionParams, Superquadric
from .node_grid import node_cell_size
from .pcg64 import new_stream
from .result import PlanResult, TreeSnapshot
from .sampling import ActiveSampler, Regions, UniformSampler, world_densities
from .tree import NO_PARENT, Tree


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
CHUNK = 100  # iterations per compiled call: the time cap and progress are checked between calls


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
        # One-time work outside T_first, shared with any other planner on this world or process:
        # the clearance tables (the OMPL peers query them too) and loading the compiled kernel.
        world.prepare_queries()
        warm_up()
        setup_start = time.perf_counter()
        search_seq, _ = np.random.SeedSequence(self.seed).spawn(2)  # the second child drew the densities once
        self.stream = new_stream(search_seq)  # the search's PCG64, drawn inline by the kernel
        clear = [world.clearance_at(self.start), world.clearance_at(self.goal)]
        for name, p, c in (("start", self.start, clear[0]), ("goal", self.goal, clear[1])):
            if not c > self.r_min:
                raise StartGoalError(f"{name} {p.tolist()} has clearance {c:.3f} m, not above the system radius "
                                     f"r_min = {self.r_min:.3f} m: move it away from obstacles and walls")
        # Setup: the partition and its Monte Carlo densities, the world's own (drawn once per world and process
        # from a fixed stream, sampling.world_densities; queries counted apart, time counted in T_first).
        self.regions = Regions(world.lower, world.upper, params.regions)
        self.regions.density = world_densities(world, self.regions, params.density_samples)
        self.setup_queries = self.regions.k * params.density_samples
        self.cost_model = kernel.typed(CostModel, w_l=params.w_l, w_a=params.w_a if self.parts.composite_cost else 0.0,
                                       d_ref=params.d_ref, v_ref=params.v_ref, dt=params.dt)
        self.tree = Tree(self.start, float(min(clear[0], params.r_max)), clear[0], self.cost_model, world.lower,
                         world.upper, cell=node_cell_size(world.lower, world.upper, params.step))
        if self.parts.mixed_sampling:
            self.sampler: ActiveSampler | UniformSampler = ActiveSampler(
                self.regions, self.goal, params.epsilon_u, params.p_goal, params.kappa_p, self.stream)
            uniform_weight = params.epsilon_u
        else:
            self.sampler = UniformSampler(world.lower, world.upper, self.goal, params.p_goal, self.stream)
            uniform_weight = 1.0 - params.p_goal
        rho_mean = self.regions.mean_density
        free_volume = float(np.prod(world.upper - world.lower)) * (1.0 - rho_mean)
        self.constants = kernel.typed(
            kernel.SearchConstants, r_min=self.r_min, r_max=params.r_max, step=params.step, gamma=params.gamma,
            rho=uniform_weight * params.p_l / max(free_volume, 1e-9),  # eq:rho_lower
            rho_mean=rho_mean, min_step_fraction=params.min_step_fraction, pullback_tries=params.pullback_tries,
            certify_depth=params.certify_depth, adaptive=self.parts.adaptive_extension, goal=self.goal,
            goal_radius=min(clear[1], params.r_max), goal_clearance=clear[1])
        self.field = kernel.Field(
            kernel.typed(ExtensionParams, eps0=params.step, tau=params.turn_tau, beta=params.turn_beta,
                         softmin_alpha=params.softmin_alpha, d0=params.d0, p_e=params.p_e, k_rep=params.k_rep,
                         k_att=params.k_att, k_line=params.k_line, f0=params.f0, k_lambda=params.k_lambda,
                         s_lambda_max=params.s_lambda_max),
            Superquadric.of(world.centers, world.rotations, world.half_sizes + self.r_min, params.sq_a, params.sq_eta,
                            params.sq_shape_a, params.sq_shape_b, params.sq_c_floor, world.axis_aligned),
            self.regions.lower, self.regions.cell, self.regions.counts, self.regions.density)
        self.work = kernel.scratch(self.constants)
        self.room = kernel.room_per_iteration(params.certify_depth)  # nodes one iteration may add
        self.counters = np.zeros(kernel.COUNTERS, dtype=np.int64)
        self.counters[[kernel.GOAL, kernel.FIRST_ITERATION]] = -1
        self.counters[kernel.QUERIES] = 2  # start and goal
        self.setup_s = time.perf_counter() - setup_start  # counted in T_first

    @property
    def goal_index(self) -> int | None:
        """The goal's node, once it has joined the tree."""
        g = int(self.counters[kernel.GOAL])
        return None if g == NO_PARENT else g

    @property
    def rewires(self) -> int:
        """Re-parentings so far."""
        return int(self.counters[kernel.REWIRES])

    # --------------------------------------------------------------- run
    def run(self, budget: int | None = None, progress: Progress | None = None) -> PlanResult:
        """Iterate to the budget (or the first solution when stop_at_first); returns the best path."""
        p = self.params
        budget = p.max_iterations if budget is None else int(budget)
        c = self.counters
        t0 = time.perf_counter()
        first: dict[str, float] = {}
        while c[kernel.ITERATIONS] < budget:
            done = int(c[kernel.ITERATIONS])
            status = kernel.search(self.constants, self.cost_model, self.field, self.world.clearance_tables,
                                   self.sampler.state, self.stream, self.tree.arrays, self.tree.grid, self.work, c,
                                   min(CHUNK - done % CHUNK, budget - done))  # chunks end on multiples of CHUNK
            if status == kernel.NEED_ROOM:
                self.tree.reserve(self.room)
            elif status == kernel.FOUND_GOAL:
                first = self._first_solution(self.setup_s + time.perf_counter() - t0)
            if progress is not None and c[kernel.ITERATIONS] % CHUNK == 0 and c[kernel.ITERATIONS] > done:
                progress(int(c[kernel.ITERATIONS]), budget)
            if (first and p.stop_at_first) or time.perf_counter() - t0 > p.time_limit_s:
                break  # the cap is checked after each chunk, so at least one chunk runs
        return self._result(time.perf_counter() - t0, first)

    def _first_solution(self, t: float) -> dict[str, float]:
        pts = self.tree.pos[self.tree.path_to_root(self.goal_index)]
        return {"t_first_s": t, "iteration_first": int(self.counters[kernel.FIRST_ITERATION]),
                "first_path_length_m": path_length(pts), "first_turning_angle_sum_rad": turning_angle_sum(pts),
                "first_cost": float(self.tree.cost[self.goal_index])}

    def _result(self, elapsed: float, first: dict[str, float]) -> PlanResult:
        tree, c = self.tree, self.counters
        n = tree.size
        iterations, samples_added = int(c[kernel.ITERATIONS]), int(c[kernel.SAMPLES_ADDED])
        snapshot = TreeSnapshot(tree.pos[:n].copy(), tree.radius[:n].copy(), tree.parent[:n].copy())
        straight = float(np.linalg.norm(self.goal - self.start))
        metrics: dict[str, object] = {
            "variant": self.variant, "seed": self.seed, "success": self.goal_index is not None,
            "iterations": iterations, "samples": iterations, "collision_checks": int(c[kernel.QUERIES]),
            "setup_collision_checks": self.setup_queries, "nodes": n,
            "rewires": self.rewires, "nodes_added": int(c[kernel.ADDED]), "samples_added": samples_added,
            "effective_sampling_ratio": samples_added / iterations if iterations else 0.0,
            "time_s": elapsed, "setup_s": self.setup_s,
            "iterations_per_s": iterations / elapsed if elapsed > 0 else 0.0,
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


_warm = False


def warm_up() -> None:
    """Compile (or load from numba's cache) the search kernel once per process, on a two-box world.

    So T_first measures planning, not compilation, as OMPL's measures planning, not its C++ build.
    """
    global _warm
    if _warm:
        return
    _warm = True
    from cable_lift_common.world import Box

    world = World([0, 0, 0], [10, 10, 10], [Box(np.array([5.0, 5.0, 5.0]), np.ones(3))])
    TubeRRTStar(world, np.array([2.0, 2.0, 5.0]), np.array([8.0, 8.0, 5.0]), 0.5, PlannerParams(),
                variant="enhanced").run(budget=50)
