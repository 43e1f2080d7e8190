"""The ControlOutput message of one tick (wire.messages), from the controller: what the onboard publishes and
the in-process loop logs, built in one place so both logs hold the same fields."""

from __future__ import annotations

import numpy as np

from cable_lift_common.flight.metrics import cable_config_errors_of, swing_angles_rad, uav_config_errors_of
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import rot_to_quat_wxyz, rotation_error_angle
from cable_lift_common.vec_kernels import quats_of_rots
from cable_lift_common.wire.messages import encode

from .controller import SystemEstimate
from .controller.geometric import ControlOutput


def control_output(t: float, tick: int, mission_time: float, state: str, setpoint: PayloadSetpoint,
                   out: ControlOutput, position_error_integral: np.ndarray, est: SystemEstimate) -> bytes:
    """ControlOutput at t_k: the sequence state, the setpoint the controller tracked, what it commanded, and the
    tracking errors it saw (from its estimate: the series of the paper's Figs. 4 to 8, plottable live)."""
    q, q_d = out.cable_directions, out.cable_directions_desired
    return encode(
        "ControlOutput", t=t, tick=tick, mission_time=mission_time, state=state,
        setpoint_position=np.asarray(setpoint.position).tolist(),
        setpoint_velocity=np.asarray(setpoint.velocity).tolist(),
        setpoint_quaternion_wxyz=rot_to_quat_wxyz(setpoint.rotation).tolist(),
        cable_directions_desired=out.cable_directions_desired.ravel().tolist(),
        cable_forces_desired=out.cable_forces_desired.ravel().tolist(),
        cable_directions=out.cable_directions.ravel().tolist(),
        uav_quaternions_desired_wxyz=quats_of_rots(out.rotations).ravel().tolist(),
        thrusts=out.thrusts.tolist(), force=out.force.tolist(), moment=out.moment.tolist(),
        position_error_integral=np.asarray(position_error_integral).tolist(),
        position_error=float(np.linalg.norm(est.payload_position - np.asarray(setpoint.position))),
        attitude_error_deg=float(np.degrees(rotation_error_angle(est.payload_rotation, setpoint.rotation))),
        swing_deg=np.degrees(swing_angles_rad(q)).tolist(),
        cable_config_errors=cable_config_errors_of(q[None], q_d[None])[0].tolist(),
        uav_config_errors=uav_config_errors_of(est.uav_rotations[None], out.rotations[None])[0].tolist())
