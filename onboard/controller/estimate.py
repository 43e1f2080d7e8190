"""What the onboard computer knows each tick, and the cable states it infers from it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array

from .law import cable_states_kernel


@dataclass(frozen=True)
class SystemEstimate:
    """Estimated payload pose and twist and each UAV's position, velocity, attitude and body rates (ENU/FLU)."""

    payload_position: Array  # (3,)
    payload_velocity: Array  # (3,)
    payload_rotation: Array  # (3, 3) body -> world
    payload_omega: Array  # (3,) body
    uav_positions: Array  # (n, 3)
    uav_velocities: Array  # (n, 3)
    uav_rotations: Array  # (n, 3, 3)
    uav_omegas: Array  # (n, 3) body


def cable_states(est: SystemEstimate, attach_points: Array) -> tuple[Array, Array]:
    """Cable directions q_i and rates omega_i (with dq_i = omega_i x q_i) from UAV and payload states.

    q_i = (xi_i - xi_0 - R_0 rho_i) / |.|; omega_i = q_i x (tangent part of the relative
    velocity / chord length), so omega_i is perpendicular to q_i.
    """
    n = len(attach_points)
    q, omega = np.empty((n, 3)), np.empty((n, 3))
    cable_states_kernel(est.payload_position, est.payload_velocity, est.payload_rotation, est.payload_omega,
                        est.uav_positions, est.uav_velocities, np.ascontiguousarray(attach_points, float), q, omega)
    return q, omega
