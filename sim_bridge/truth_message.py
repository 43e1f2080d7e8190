"""The GroundTruth message of one tick (wire.messages), from the plant: what the sim bridge publishes and the
in-process loop logs, built in one place so both logs hold the same fields."""

from __future__ import annotations

import numpy as np

from cable_lift_common.wire.messages import encode

from .dynamics import SystemState
from .plant import PeriodReport


def ground_truth(t: float, tick: int, released: bool, state: SystemState, positions: np.ndarray,
                 velocities: np.ndarray, quaternions: np.ndarray, tensions: np.ndarray, thrusts: np.ndarray,
                 report: PeriodReport | None, slack_events: int, saturated_ticks: int) -> bytes:
    """GroundTruth at t_k. positions, velocities, quaternions (wxyz): the n UAVs' rows, then the payload's
    (layout.body_states); tensions under this tick's commands; report: the plant's PeriodReport of the period
    that ended at t_k (None before the first), its slack, saturation and tension extremes."""
    n = len(tensions)
    zeros = np.zeros(n)
    return encode(
        "GroundTruth", t=t, tick=tick, released=released,
        payload_position=state.payload_position.tolist(), payload_velocity=state.payload_velocity.tolist(),
        payload_quaternion_wxyz=quaternions[-1].tolist(),
        payload_omega=state.payload_omega.tolist(), cable_directions=state.cable_directions.ravel().tolist(),
        cable_omegas=state.cable_omegas.ravel().tolist(), tensions=tensions.tolist(),
        uav_positions=positions[:-1].ravel().tolist(), uav_velocities=velocities[:-1].ravel().tolist(),
        uav_quaternions_wxyz=quaternions[:-1].ravel().tolist(),
        uav_omegas=state.uav_omegas.ravel().tolist(), thrusts=thrusts.tolist(),
        slack=(report.slack if report else zeros.astype(bool)).tolist(),
        saturated=(report.saturated if report else zeros.astype(bool)).tolist(),
        step_min_tensions=(report.min_tensions if report else zeros).tolist(),
        step_max_tensions=(report.max_tensions if report else zeros).tolist(),
        slack_events=slack_events, saturated_ticks=saturated_ticks)
