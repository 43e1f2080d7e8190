"""Which payload reference the closed loop flies: a Stage II trajectory file, or the analytic default."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_lift_common.analytic_reference import AnalyticReference, Line, straight_toward
from cable_lift_common.errors import UserError
from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadReference
from cable_lift_common.trajectory_file import load_for_mission

#: longest and shortest straight leg of the default reference, m, and the most legs
DEFAULT_LEG_MAX_M = 15.0
DEFAULT_LEG_MIN_M = 2.0
DEFAULT_LEGS = 4


def load_reference(path: str | Path, mission: Mission) -> PayloadReference:
    """A Stage II trajectory file (cable_lift_common/trajectory_file.py) as a PayloadReference."""
    return load_for_mission(path, mission, "reference file")


def free_tour(mission: Mission, legs: int = DEFAULT_LEGS) -> list[Line]:
    """Horizontal collision-free straight legs from the tracking start: a stand-in route, not a planner.

    Each leg takes, among 16 headings (every 22.5 deg, first toward the goal) that turn at
    least 45 deg and at most 135 deg from the previous leg, the longest part of the ray with
    segment clearance >= r_min (at most DEFAULT_LEG_MAX_M); legs shorter than
    DEFAULT_LEG_MIN_M end the tour.
    """
    p = mission.tracking_start.astype(float)
    to_goal = mission.goal - p
    base = float(np.arctan2(to_goal[1], to_goal[0]))
    route: list[Line] = []
    previous: float | None = None
    for _ in range(legs):
        best: Line | None = None
        for k in range(16):
            heading = base + k * np.pi / 8
            if previous is not None:
                turn = abs((heading - previous + np.pi) % (2 * np.pi) - np.pi)
                if not np.pi / 4 - 1e-9 <= turn <= 3 * np.pi / 4 + 1e-9:
                    continue
            target = p + DEFAULT_LEG_MAX_M * np.array([np.cos(heading), np.sin(heading), 0.0])
            leg = straight_toward(p, target, mission.world, mission.r_min, DEFAULT_LEG_MAX_M)
            if best is None or leg.length > best.length + 1e-6:
                best, best_heading = leg, heading
        if best is None or best.length < DEFAULT_LEG_MIN_M:
            break
        route.append(best)
        p, previous = best.end, best_heading
    return route


def default_reference(mission: Mission) -> AnalyticReference:
    """The documented analytic reference: free_tour's legs, each rest-to-rest within v_max and a_max."""
    legs = free_tour(mission)
    if not legs:
        raise UserError(f"no collision-free straight leg of at least {DEFAULT_LEG_MIN_M} m leaves the tracking "
                        f"start {mission.tracking_start.tolist()} (clearance r_min = {mission.r_min:.3f} m)")
    return AnalyticReference(legs, mission.system, mission.limits.v_max, mission.limits.a_max)


def choose_reference(mission: Mission, path: str | Path | None) -> PayloadReference:
    """The reference file when given, else the analytic default."""
    return default_reference(mission) if path is None else load_reference(path, mission)
