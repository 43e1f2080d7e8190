"""Stage I: Enhanced Tube-RRT* and its ablations (see README.md in this folder).

Public entry: `plan_path(mission, params=None, seed=None, budget=None, progress=None) -> PlanResult`.
"""

from __future__ import annotations

import dataclasses

from cable_lift_common.errors import NoSolutionError, UserError
from cable_lift_common.mission import Mission
from cable_lift_common.params.planner import VARIANTS, PlannerParams

from .result import PlanResult, TreeSnapshot
from .tube_rrt import VARIANT_PARTS, Progress, StartGoalError, TubeRRTStar, warm_up

__all__ = ["VARIANTS", "VARIANT_PARTS", "PlanResult", "TreeSnapshot", "TubeRRTStar", "plan_path", "make_planner", "warm_up"]


def make_planner(mission: Mission, params: PlannerParams | None = None, seed: int | None = None,
                 variant: str | None = None) -> TubeRRTStar:
    """A planner for the mission (params default to the mission's [planner]); UserError (exit 2) on a bad start/goal."""
    p = params if params is not None else mission.spec.planner
    if variant is not None:
        p = dataclasses.replace(p, variant=variant)
    try:
        return TubeRRTStar(mission.world, mission.start, mission.goal, mission.r_min, p, seed=seed)
    except StartGoalError as exc:
        raise UserError(str(exc)) from None


def plan_path(mission: Mission, params: PlannerParams | None = None, seed: int | None = None,
              budget: int | None = None, progress: Progress | None = None) -> PlanResult:
    """Run Stage I on a mission; raises NoSolutionError (exit 3) with the statistics if no path is found."""
    result = make_planner(mission, params, seed).run(budget, progress)
    if not result.success:
        m = result.metrics
        raise NoSolutionError(
            f"{m['variant']} found no path from {mission.start.tolist()} to {mission.goal.tolist()} in "
            f"{m['iterations']} iterations ({m['time_s']:.2f} s, seed {m['seed']}): {m['nodes']} nodes, "
            f"{m['collision_checks']} clearance queries, effective sampling ratio "
            f"{m['effective_sampling_ratio']:.3f}. Raise --budget or the [planner] time_limit_s, or check that "
            f"a corridor of radius r_min = {mission.r_min:.3f} m joins start and goal.")
    return result
