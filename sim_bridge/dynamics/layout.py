"""Flat state-vector layout of the cascaded system and named views into it.

The integrator works on one float64 vector so the numba kernels stay simple;
`SystemState` gives every part a name (numpy views, no copies).
Layout: payload x0 (3), v0 (3), R0 (9, row-major), Omega0 (3); then for each
UAV i: q_i (3), omega_i (3), R_i (9), Omega_i (3). ENU world, FLU bodies.
"""

from __future__ import annotations

import numpy as np

from cable_lift_common.compiled import njit
from cable_lift_common.so3 import Array

PAYLOAD_SIZE = 18
CABLE_SIZE = 18
#: offsets inside the payload block
X0, V0, R0, W0 = 0, 3, 6, 15
#: offsets inside one cable/UAV block
Q, W, R, OM = 0, 3, 6, 15


def state_size(n: int) -> int:
    """Length of the state vector for n UAV-cable pairs."""
    return PAYLOAD_SIZE + CABLE_SIZE * n


class SystemState:
    """Named views into a flat state vector y (edits through a view change y)."""

    def __init__(self, y: Array) -> None:
        self.y = y
        n = (len(y) - PAYLOAD_SIZE) // CABLE_SIZE
        self.n = n
        blocks = y[PAYLOAD_SIZE:].reshape(n, CABLE_SIZE)
        self.payload_position = y[X0:X0 + 3]
        self.payload_velocity = y[V0:V0 + 3]
        self.payload_rotation = y[R0:R0 + 9].reshape(3, 3)
        self.payload_omega = y[W0:W0 + 3]
        self.cable_directions = blocks[:, Q:Q + 3]
        self.cable_omegas = blocks[:, W:W + 3]
        self.uav_rotations = blocks[:, R:R + 9].reshape(n, 3, 3)
        self.uav_omegas = blocks[:, OM:OM + 3]

    @staticmethod
    def zeros(n: int) -> "SystemState":
        """A state with identity rotations, vertical cables (q_i = e3) and everything at rest at the origin."""
        s = SystemState(np.zeros(state_size(n)))
        s.payload_rotation[:] = np.eye(3)
        s.uav_rotations[:] = np.eye(3)
        s.cable_directions[:, 2] = 1.0
        return s

    def copy(self) -> "SystemState":
        """An independent copy."""
        return SystemState(self.y.copy())

    def uav_positions(self, attach_points: Array, cable_lengths: Array) -> Array:
        """(n, 3) UAV positions xi_i = xi_0 + R_0 rho_i + l_i q_i (body_states)."""
        return self.bodies(attach_points, cable_lengths)[0][:-1]

    def uav_velocities(self, attach_points: Array, cable_lengths: Array) -> Array:
        """(n, 3) UAV velocities v_0 + R_0 (Omega_0 x rho_i) + l_i (omega_i x q_i) (body_states)."""
        return self.bodies(attach_points, cable_lengths)[1][:-1]

    def bodies(self, attach_points: Array, cable_lengths: Array) -> tuple[Array, Array, Array, Array]:
        """Every body's (p, v, R, omega), the n UAVs then the payload, in one compiled call (body_states)."""
        return body_states(self.y, np.ascontiguousarray(attach_points, dtype=float),
                           np.ascontiguousarray(cable_lengths, dtype=float))


@njit(cache=True)
def body_states(y, rho, lengths):
    """Each body's (position, velocity, attitude FLU -> ENU, body rates), the n UAVs then the payload (n + 1 rows),
    in one call per tick: xi_i = xi_0 + R_0 rho_i + l_i q_i, v_i = v_0 + R_0 (Omega_0 x rho_i) + l_i (omega_i x q_i)."""
    n = (y.shape[0] - PAYLOAD_SIZE) // CABLE_SIZE
    p, v, w = np.empty((n + 1, 3)), np.empty((n + 1, 3)), np.empty((n + 1, 3))
    r = np.empty((n + 1, 3, 3))
    r0 = y[R0:R0 + 9].reshape(3, 3)
    w0 = y[W0:W0 + 3]
    for i in range(n):
        o = PAYLOAD_SIZE + CABLE_SIZE * i
        arm = np.array([w0[1] * rho[i, 2] - w0[2] * rho[i, 1], w0[2] * rho[i, 0] - w0[0] * rho[i, 2],
                        w0[0] * rho[i, 1] - w0[1] * rho[i, 0]])  # Omega_0 x rho_i
        q, om = y[o + Q:o + Q + 3], y[o + W:o + W + 3]
        dq = np.array([om[1] * q[2] - om[2] * q[1], om[2] * q[0] - om[0] * q[2], om[0] * q[1] - om[1] * q[0]])
        for a in range(3):
            p[i, a] = y[X0 + a] + r0[a, 0] * rho[i, 0] + r0[a, 1] * rho[i, 1] + r0[a, 2] * rho[i, 2] + lengths[i] * q[a]
            v[i, a] = y[V0 + a] + r0[a, 0] * arm[0] + r0[a, 1] * arm[1] + r0[a, 2] * arm[2] + lengths[i] * dq[a]
            w[i, a] = y[o + OM + a]
            for b in range(3):
                r[i, a, b] = y[o + R + 3 * a + b]
    for a in range(3):
        p[n, a], v[n, a], w[n, a] = y[X0 + a], y[V0 + a], w0[a]
        for b in range(3):
            r[n, a, b] = r0[a, b]
    return p, v, r, w
