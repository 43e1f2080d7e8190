"""Where a flight starts: hovering on the reference's first setpoint, plus the mission's initial errors."""

from __future__ import annotations

import numpy as np

from cable_lift_common.mission import Mission
from cable_lift_common.reference import PayloadSetpoint
from cable_lift_common.so3 import exp_so3, normalize
from cable_lift_common.system_model import E3, GRAVITY
from cable_lift_common.thrust_attitude import attitude_from_thrust

from .dynamics import SystemState


def initial_state(mission: Mission, first: PayloadSetpoint) -> SystemState:
    """Hover on `first` (position, velocity, attitude, planned cable forces) plus [simulation] errors.

    Each cable starts along its planned force, tilted by initial_cable_error_deg about a horizontal
    axis whose azimuth is spread evenly over the cables; each UAV's attitude points its thrust along
    m_i g e3 + T_i q_i with heading east (the controller's hover command).
    """
    sysp, sim = mission.system, mission.spec.simulation
    s = SystemState.zeros(sysp.n)
    s.payload_position[:] = first.position + np.array(sim.initial_position_error)
    s.payload_velocity[:] = first.velocity
    s.payload_rotation[:] = first.rotation
    q = normalize(first.cable_forces)
    tilt = np.deg2rad(sim.initial_cable_error_deg)
    for i in range(sysp.n):
        az = 2.0 * np.pi * i / sysp.n
        axis = np.cross(q[i], [np.cos(az), np.sin(az), 0.0])
        axis = axis / np.linalg.norm(axis) if np.linalg.norm(axis) > 1e-9 else np.array([1.0, 0.0, 0.0])
        q[i] = exp_so3(tilt * axis) @ q[i]
    s.cable_directions[:] = q
    thrust = sysp.uav_masses[:, None] * GRAVITY * E3 + np.linalg.norm(first.cable_forces, axis=1)[:, None] * q
    s.uav_rotations[:] = attitude_from_thrust(thrust)[0]
    return s
