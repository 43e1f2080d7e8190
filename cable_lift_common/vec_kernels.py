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


@njit_no_arrays
def quat_of_rot(r, q):
    """Write the unit quaternion (w, x, y, z), w >= 0, of rotation matrix r into q (Shepperd's method, as
    so3.rot_to_quat_wxyz)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    best = max(tr, r[0, 0], r[1, 1], r[2, 2])
    if best == tr:
        s = math.sqrt(1.0 + tr) / 2.0
        q[0], q[1], q[2], q[3] = s, (r[2, 1] - r[1, 2]) / (4 * s), (r[0, 2] - r[2, 0]) / (4 * s), \
            (r[1, 0] - r[0, 1]) / (4 * s)
    elif best == r[0, 0]:
        s = math.sqrt(1.0 + 2 * r[0, 0] - tr) / 2.0
        q[0], q[1], q[2], q[3] = (r[2, 1] - r[1, 2]) / (4 * s), s, (r[0, 1] + r[1, 0]) / (4 * s), \
            (r[0, 2] + r[2, 0]) / (4 * s)
    elif best == r[1, 1]:
        s = math.sqrt(1.0 + 2 * r[1, 1] - tr) / 2.0
        q[0], q[1], q[2], q[3] = (r[0, 2] - r[2, 0]) / (4 * s), (r[0, 1] + r[1, 0]) / (4 * s), s, \
            (r[1, 2] + r[2, 1]) / (4 * s)
    else:
        s = math.sqrt(1.0 + 2 * r[2, 2] - tr) / 2.0
        q[0], q[1], q[2], q[3] = (r[1, 0] - r[0, 1]) / (4 * s), (r[0, 2] + r[2, 0]) / (4 * s), \
            (r[1, 2] + r[2, 1]) / (4 * s), s
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    scale = (-1.0 if q[0] < 0 else 1.0) / norm
    for k in range(4):
        q[k] *= scale


@njit_no_arrays
def rot_of_quat(q, r):
    """Write the rotation matrix of quaternion q (w, x, y, z), normalized first, into r (as so3.quat_wxyz_to_rot)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@njit(cache=True)
def quats_of_rots(r):
    """(m, 4) unit quaternions (w, x, y, z), w >= 0, of rotation matrices r (m, 3, 3)."""
    out = np.empty((r.shape[0], 4))
    for i in range(r.shape[0]):
        quat_of_rot(r[i], out[i])
    return out


@njit(cache=True)
def rots_of_quats(q):
    """(m, 3, 3) rotation matrices of quaternions q (m, 4) (w, x, y, z), each normalized first (rot_of_quat)."""
    out = np.empty((q.shape[0], 3, 3))
    for i in range(q.shape[0]):
        rot_of_quat(q[i], out[i])
    return out
