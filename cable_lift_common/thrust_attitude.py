"""A UAV's attitude from its thrust vector: body z along the thrust, body x toward a heading (yaw 0 = east).

Shared by the controller (desired attitudes) and the simulator (hover initial state), so both
build the same rotation from the same thrust.
"""

from __future__ import annotations

import numpy as np

from .so3 import Array
from .vec_kernels import attitude_from_thrust_kernel

HEADING = np.array([1.0, 0.0, 0.0])  # every UAV's desired body x points east (yaw 0)


def attitude_from_thrust(u: Array, heading: Array = HEADING) -> tuple[Array, Array]:
    """(n, 3, 3) attitudes with body z along each thrust vector u (n, 3) and x toward `heading`; thrusts |u|."""
    u = np.ascontiguousarray(u, dtype=float).reshape(-1, 3)
    rot = np.empty((len(u), 3, 3))
    thrust = np.array([attitude_from_thrust_kernel(ui, heading, rot[i]) for i, ui in enumerate(u)])
    return rot, thrust
