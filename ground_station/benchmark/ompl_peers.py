"""OMPL peers for the study: RRTstar, InformedRRTstar, BITstar, RRTConnect on the mission's world.

Validity of a state is `clearance(state) >= r_min`, one state per call, through the same
compiled clearance function our planners query (`World.point_query`, bound to the world's
tables so one call costs ~0.4 us from Python), counted the same way. Optimizing planners stop
at their first exact solution (cost threshold = infinite cost). OMPL seeds its global RNG
only once per process before any planner exists, so one worker process serves one seed.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from cable_lift_common.mission import Mission

from ..planning.cost import path_length, turning_angle_sum

PEERS = ("RRTstar", "InformedRRTstar", "BITstar", "RRTConnect")


def run_peers(mission: Mission, seed: int, time_limit_s: float, peers: tuple[str, ...] = PEERS) -> list[dict[str, Any]]:
    """Run every peer once with OMPL seeded by `seed` (call once per fresh process)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    ou.RNG.setSeed(int(seed) + 1)  # OMPL refuses seed 0
    world, r_min = mission.world, mission.r_min
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, float(world.lower[i]))
        bounds.setHigh(i, float(world.upper[i]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    calls = [0]
    clearance = world.point_query()

    def valid(state: Any) -> bool:
        calls[0] += 1
        return clearance(state[0], state[1], state[2]) >= r_min

    si.setStateValidityChecker(valid)
    si.setup()
    start, goal = space.allocState(), space.allocState()
    for i in range(3):
        start[i] = float(mission.start[i])
        goal[i] = float(mission.goal[i])
    runs = []
    for name in peers:
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(start, goal)
        objective = ob.PathLengthOptimizationObjective(si)
        objective.setCostThreshold(objective.infiniteCost())  # stop at the first exact solution
        pdef.setOptimizationObjective(objective)
        planner = getattr(og, name)(si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        calls[0] = 0
        t0 = time.perf_counter()
        planner.solve(time_limit_s)
        elapsed = time.perf_counter() - t0
        ok = bool(pdef.hasExactSolution())
        run: dict[str, Any] = {"planner": name, "seed": seed, "success": ok, "t_first_s": elapsed if ok else None,
                               "time_s": elapsed, "collision_checks": calls[0], "effective_sampling_ratio": None,
                               "path_length_m": None, "turning_angle_sum_rad": None}
        if ok:
            path = pdef.getSolutionPath()
            pts = np.array([[path.getState(i)[j] for j in range(3)] for i in range(path.getStateCount())])
            run.update(path_length_m=path_length(pts), turning_angle_sum_rad=turning_angle_sum(pts),
                       waypoints=pts)
        runs.append(run)
    return runs
