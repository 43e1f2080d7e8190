"""Certified shortcutting of a Stage I path before Stage II (not part of the paper's planner).

The tube's first solution zigzags in tight corridors (many short certified links), which
Stage II must follow slowly. Greedily, from each kept waypoint, the farthest later waypoint
whose ball chain certifies by the edge rule (`certify_chain`, bisected up to `depth` levels)
replaces the links between them; the bisection balls join the path, so the result is again a
chain of overlapping obstacle-free balls: every point of it keeps clearance >= r_min.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cable_lift_common.params.planner import PlannerParams
from cable_lift_common.so3 import Array
from cable_lift_common.world import World

from ..farthest_reach import greedy_walk
from .certify import certify_chain
from .cost import path_length, turning_angle_sum
from .result import PlanResult


def shortcut_path(world: World, waypoints: Array, r_min: float, r_max: float,
                  depth: int) -> tuple[Array, Array, Array]:
    """(waypoints, tube radii, clearances) of the shortcut ball chain from start to goal.

    The farthest certifiable waypoint is found by `greedy_walk` (doubling then bisection over the
    index; certifiability is not monotone in it, so this is greedy, not optimal). The link to the
    next waypoint is an edge of the input chain and is kept as planned when this depth does not
    re-certify it.
    """
    clear = world.clearance(waypoints)
    count = len(waypoints)

    chains: dict[tuple[int, int], list[tuple[Array, float]] | None] = {}

    def chain(i: int, j: int) -> list[tuple[Array, float]] | None:
        if (i, j) not in chains:
            chains[(i, j)] = certify_chain(world, r_min, r_max, waypoints[i], float(clear[i]), waypoints[j],
                                           float(clear[j]), depth)
        return chains[(i, j)]

    kept = greedy_walk(count, lambda i, j: chain(i, j) is not None)
    points, clearances = [waypoints[0]], [float(clear[0])]
    for i, j in zip(kept[:-1], kept[1:]):
        # j == i + 1 may fail at this depth when the planner certified it with its own chain balls
        # (they are waypoints themselves); then the input link is kept as planned.
        for x, c in chain(i, j) or [(waypoints[j], float(clear[j]))]:
            points.append(x)
            clearances.append(c)
    pts, clr = np.array(points), np.array(clearances)
    return pts, np.minimum(clr, r_max), clr


def shortcut_result(result: PlanResult, world: World, r_min: float, params: PlannerParams) -> PlanResult:
    """The plan with its path shortcut; metrics keep the planner's figures and gain a "shortcut" object."""
    points, radii, _ = shortcut_path(world, result.waypoints, r_min, params.r_max, params.certify_depth)
    metrics = dict(result.metrics)
    metrics["shortcut"] = {"waypoints": int(len(points)), "path_length_m": path_length(points),
                           "path_length_ratio": path_length(points) / float(np.linalg.norm(points[-1] - points[0])),
                           "turning_angle_sum_rad": turning_angle_sum(points)}
    return dataclasses.replace(result, waypoints=points, radii=radii, metrics=metrics)
