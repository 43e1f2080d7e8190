"""Which payload reference the closed loop flies: a Stage II trajectory file, or the analytic default."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cable_lift_common.analytic_reference import AnalyticReference, Arc, Line, straight_toward
from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadReference
from ground_station.errors import UserError

#: longest straight leg of the default reference, m
DEFAULT_LEG_MAX_M = 20.0
#: radius and sweep of the default reference's turn
DEFAULT_TURN_RADIUS_M = 4.0
DEFAULT_TURN_SWEEP_RAD = np.pi / 2


def load_reference(path: str | Path, mission: Mission) -> PayloadReference:
    """A Stage II trajectory file as a PayloadReference (hook: the file format does not exist yet)."""
    raise UserError(f"cannot read reference file {path}: Stage II trajectory files are not supported yet "
                    "(cable_lift_common/trajectory_file.py is missing); run without --reference to fly the "
                    "analytic default reference")


def default_reference(mission: Mission) -> AnalyticReference:
    """The documented analytic reference: a collision-free straight leg toward the goal, then a left turn.

    The straight leg starts at the tracking start and is the longest collision-free part
    (segment clearance >= r_min) of the line to the goal, at most DEFAULT_LEG_MAX_M. The turn
    (a horizontal 90 deg arc of radius DEFAULT_TURN_RADIUS_M, turning left) is appended only when
    its samples keep clearance r_min; each leg is rest-to-rest within v_max and a_max.
    """
    line = straight_toward(mission.tracking_start, mission.goal, mission.world, mission.r_min, DEFAULT_LEG_MAX_M)
    legs: list[Line | Arc] = [line]
    d = line.end - line.start
    heading = np.arctan2(d[1], d[0]) if np.linalg.norm(d[:2]) > 1e-9 else 0.0
    # turning left: the centre lies to the left of the heading
    center = line.end + DEFAULT_TURN_RADIUS_M * np.array([-np.sin(heading), np.cos(heading), 0.0])
    arc = Arc(center, DEFAULT_TURN_RADIUS_M, heading - np.pi / 2, DEFAULT_TURN_SWEEP_RAD)
    samples = np.array([arc.derivs(s)[0] for s in np.linspace(0.0, 1.0, 50)])
    if np.min(mission.world.clearance(samples)) >= mission.r_min:
        legs.append(arc)
    return AnalyticReference(legs, mission.system, mission.limits.v_max, mission.limits.a_max)


def choose_reference(mission: Mission, path: str | Path | None) -> PayloadReference:
    """The reference file when given, else the analytic default."""
    return default_reference(mission) if path is None else load_reference(path, mission)
