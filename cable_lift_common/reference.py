"""The payload reference that Stage II produces and the controller tracks.

A `PayloadSetpoint` is what the ground station streams and the onboard controller
consumes at one instant: payload position and its derivatives up to snap, the
reference attitude R_ref with Omega_ref and dOmega_ref (body frame), and the
planned cable forces F_i (world frame, on the payload, pointing from payload to UAV).
ENU world, FLU body, SI units.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .so3 import Array


@dataclass(frozen=True)
class PayloadSetpoint:
    """The payload reference at time t (seconds from the start of the trajectory)."""

    t: float
    position: Array  # (3,)
    velocity: Array  # (3,)
    acceleration: Array  # (3,)
    jerk: Array  # (3,)
    snap: Array  # (3,)
    rotation: Array  # (3, 3) R_ref, payload body -> world
    angular_velocity: Array  # (3,) Omega_ref, body frame
    angular_acceleration: Array  # (3,) dOmega_ref, body frame
    cable_forces: Array  # (n, 3) planned tension vectors F_i, world frame

    @staticmethod
    def hover(position: Array, weight_share: Array) -> "PayloadSetpoint":
        """A still setpoint at `position` with vertical planned forces `weight_share` (n,) N."""
        z = np.zeros(3)
        forces = np.zeros((len(weight_share), 3))
        forces[:, 2] = weight_share
        return PayloadSetpoint(0.0, np.asarray(position, float), z, z, z, z, np.eye(3), z, z, forces)


class PayloadReference(Protocol):
    """Anything the controller can track: a trajectory sampled at any time in [0, duration]."""

    @property
    def duration(self) -> float:
        """Length of the reference, s; sample() holds the final state after it."""
        ...

    def sample(self, t: float) -> PayloadSetpoint:
        """The setpoint at time t (clamped to [0, duration])."""
        ...
