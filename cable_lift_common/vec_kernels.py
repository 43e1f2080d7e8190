"""Small 3-vector helpers for numba kernels (scalar code: numba would send 3 x 3 products to BLAS)."""

from __future__ import annotations

import math

import numpy as np

from .compiled import njit, njit_no_arrays


@njit_no_arrays
def dist2_3(a, b):
    """|a - b|^2 for 3-vectors."""
    dx, dy, dz = a[0] - b[0], a[1] - b[1], a[2] - b[2]
    return dx * dx + dy * dy + dz * dz


@njit_no_arrays
def dist3(a, b):
    """|a - b| for 3-vectors."""
    return math.sqrt(dist2_3(a, b))


@njit(cache=True)
def cross3(a, b):
    """a x b for 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def mat_vec3(a, v):
    """a @ v for a 3 x 3 matrix a."""
    return np.array([a[0, 0] * v[0] + a[0, 1] * v[1] + a[0, 2] * v[2],
                     a[1, 0] * v[0] + a[1, 1] * v[1] + a[1, 2] * v[2],
                     a[2, 0] * v[0] + a[2, 1] * v[1] + a[2, 2] * v[2]])


@njit(cache=True)
def attitude_from_thrust_kernel(u, heading, rot_out):
    """Write the attitude with body z along u and body x toward heading into rot_out; return |u|."""
    f = np.sqrt(u @ u)
    b3 = u / f
    b2 = cross3(b3, heading)
    b2 = b2 / np.sqrt(b2 @ b2)
    b1 = cross3(b2, b3)
    for r in range(3):
        rot_out[r, 0] = b1[r]
        rot_out[r, 1] = b2[r]
        rot_out[r, 2] = b3[r]
    return f
