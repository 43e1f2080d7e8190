"""The ControlOutput message of one tick (wire.messages), from the controller: what the onboard publishes and
the in-process loop logs, built in one place so both logs hold the same fields."""

from __future__ import annotations

import numpy as np

from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import rot_to_quat_wxyz
from cable_lift_common.vec_kernels import quats_of_rots
from cable_lift_common.wire.messages import encode

from .controller.geometric import ControlOutput


def control_output(t: float, tick: int, mission_time: float, state: str, setpoint: PayloadSetpoint,
                   out: ControlOutput, position_error_integral: np.ndarray) -> bytes:
    """ControlOutput at t_k: the sequence state, the setpoint the controller tracked and what it commanded."""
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
        position_error_integral=np.asarray(position_error_integral).tolist())
