"""What a flight leaves for its metrics and plots, whichever loop flew it (in-process or SITL)."""

from __future__ import annotations

from dataclasses import dataclass

from ..so3 import Array


@dataclass
class FlightLog:
    """Samples at the controller rate, plus tension extremes over every physics step."""

    t: Array  # (K,)
    position: Array  # (K, 3)
    rotation: Array  # (K, 3, 3)
    ref_position: Array  # (K, 3)
    ref_rotation: Array  # (K, 3, 3)
    cable_directions: Array  # (K, n, 3)
    cable_directions_desired: Array  # (K, n, 3)
    uav_rotations: Array  # (K, n, 3, 3)
    uav_rotations_desired: Array  # (K, n, 3, 3)
    uav_positions: Array  # (K, n, 3)
    tensions: Array  # (K, n) at the sample instants, under the thrust commanded there
    min_tensions: Array  # (n,) over every physics step
    max_tensions: Array  # (n,)
    slack_events: int
    saturated_ticks: int  # autopilot ticks in which some thrust was clipped
    wall_time_s: float
