"""Energy and momenta of the whole system: what the conservation tests check."""

from __future__ import annotations

import numpy as np

from cable_lift_common.so3 import Array
from cable_lift_common.system_model import SystemParams

from .layout import SystemState


def kinetic_energy(s: SystemState, system: SystemParams) -> float:
    """Translational and rotational kinetic energy of payload and UAVs, J."""
    v = s.uav_velocities(system.attach_points, system.cable_lengths)
    e = 0.5 * system.payload_mass * s.payload_velocity @ s.payload_velocity
    e += 0.5 * s.payload_omega @ system.payload_inertia @ s.payload_omega
    for i, uav in enumerate(system.uavs):
        e += 0.5 * uav.mass * v[i] @ v[i] + 0.5 * s.uav_omegas[i] @ uav.inertia @ s.uav_omegas[i]
    return float(e)


def potential_energy(s: SystemState, system: SystemParams, gravity: float) -> float:
    """Gravitational potential energy (ENU, z up), J."""
    x = s.uav_positions(system.attach_points, system.cable_lengths)
    return float(gravity * (system.payload_mass * s.payload_position[2] + system.uav_masses @ x[:, 2]))


def linear_momentum(s: SystemState, system: SystemParams) -> Array:
    """Total linear momentum, kg m/s."""
    v = s.uav_velocities(system.attach_points, system.cable_lengths)
    return system.payload_mass * s.payload_velocity + system.uav_masses @ v


def angular_momentum(s: SystemState, system: SystemParams) -> Array:
    """Total angular momentum about the world origin, kg m^2/s."""
    x = s.uav_positions(system.attach_points, system.cable_lengths)
    v = s.uav_velocities(system.attach_points, system.cable_lengths)
    h = system.payload_mass * np.cross(s.payload_position, s.payload_velocity)
    h += s.payload_rotation @ system.payload_inertia @ s.payload_omega
    for i, uav in enumerate(system.uavs):
        h += uav.mass * np.cross(x[i], v[i]) + s.uav_rotations[i] @ uav.inertia @ s.uav_omegas[i]
    return h
