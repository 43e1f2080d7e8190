"""SO(3) and S^2 maths shared by planner, smoother, controller and simulator.

Conventions (docs/design.md, "Frames and signs"): rotation matrices map body
coordinates to world coordinates (v_world = R @ v_body); quaternions are
always ordered (w, x, y, z) with w >= 0 returned by conversions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

_SMALL_ANGLE = 1e-8


def hat(v: ArrayLike) -> Array:
    """Skew-symmetric matrix with hat(v) @ y == cross(v, y); works on (..., 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def vee(m: ArrayLike) -> Array:
    """Inverse of hat: the vector of a skew-symmetric matrix (antisymmetric part used)."""
    m = np.asarray(m, dtype=float)
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def exp_so3(w: ArrayLike) -> Array:
    """Rodrigues' formula: rotation by angle |w| about w / |w|; (..., 3) -> (..., 3, 3)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w, axis=-1)[..., None, None]
    k = hat(w)
    k2 = k @ k
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * k2


def log_so3(r: ArrayLike) -> Array:
    """Rotation vector of R (angle in [0, pi]); inverse of exp_so3 for one matrix.

    The angle comes from atan2(|vee(R)|, (tr R - 1) / 2), accurate over the whole range;
    near pi the axis comes from the symmetric part (R + R^T) / 4 + I / 2 = a a^T cos^2-free.
    """
    r = np.asarray(r, dtype=float)
    v = vee(r)  # sin(theta) * axis
    s_theta = float(np.linalg.norm(v))
    c_theta = (float(np.trace(r)) - 1.0) / 2.0
    theta = float(np.arctan2(s_theta, c_theta))
    if theta < _SMALL_ANGLE:
        return v  # theta / sin(theta) -> 1
    if c_theta > -0.99:
        return theta / s_theta * v
    # Near pi: (R + R^T)/2 = cos(theta) I + (1 - cos(theta)) a a^T, so a a^T is read off it.
    m = ((r + r.T) / 2.0 - c_theta * np.eye(3)) / (1.0 - c_theta)
    col = int(np.argmax(np.diag(m)))
    axis = m[:, col] / np.sqrt(max(m[col, col], 1e-300))
    axis /= np.linalg.norm(axis)
    if np.dot(axis, v) < 0.0:  # the antisymmetric part fixes the sign while it is informative
        axis = -axis
    return theta * axis


def project_to_so3(m: ArrayLike) -> Array:
    """Closest rotation matrix in the Frobenius norm (SVD, determinant forced to +1)."""
    u, _, vt = np.linalg.svd(np.asarray(m, dtype=float))
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0, 1.0, d)
    s = np.ones(np.shape(m)[:-1])
    s[..., -1] = d
    return (u * s[..., None, :]) @ vt


def rot_to_quat_wxyz(r: ArrayLike) -> Array:
    """Unit quaternion (w, x, y, z), w >= 0, of rotation matrix R (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    cands = np.array([tr, r[0, 0], r[1, 1], r[2, 2]])
    i = int(np.argmax(cands))
    if i == 0:
        w = np.sqrt(1.0 + tr) / 2.0
        q = np.array([w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)])
    elif i == 1:
        x = np.sqrt(1.0 + 2 * r[0, 0] - tr) / 2.0
        q = np.array([(r[2, 1] - r[1, 2]) / (4 * x), x, (r[0, 1] + r[1, 0]) / (4 * x), (r[0, 2] + r[2, 0]) / (4 * x)])
    elif i == 2:
        y = np.sqrt(1.0 + 2 * r[1, 1] - tr) / 2.0
        q = np.array([(r[0, 2] - r[2, 0]) / (4 * y), (r[0, 1] + r[1, 0]) / (4 * y), y, (r[1, 2] + r[2, 1]) / (4 * y)])
    else:
        z = np.sqrt(1.0 + 2 * r[2, 2] - tr) / 2.0
        q = np.array([(r[1, 0] - r[0, 1]) / (4 * z), (r[0, 2] + r[2, 0]) / (4 * z), (r[1, 2] + r[2, 1]) / (4 * z), z])
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_wxyz_to_rot(q: ArrayLike) -> Array:
    """Rotation matrix of quaternion (w, x, y, z); the quaternion is normalized first."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n < 1e-12:
        raise ValueError("quaternion (w, x, y, z) must be non-zero and finite")
    w, x, y, z = q / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_z(yaw: float) -> Array:
    """Rotation about the world z axis by yaw radians (counter-clockwise seen from +z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_error_angle(r_a: ArrayLike, r_b: ArrayLike) -> float:
    """Angle in radians of the relative rotation R_a^T R_b (geodesic distance on SO(3))."""
    rel = np.asarray(r_a).T @ np.asarray(r_b)
    return float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))


def config_error_so3(r: ArrayLike, r_d: ArrayLike) -> float:
    """Lee's attitude configuration error Psi = tr(I - R_d^T R) / 2, in [0, 2]."""
    return float(0.5 * np.trace(np.eye(3) - np.asarray(r_d).T @ np.asarray(r)))


def normalize(v: ArrayLike) -> Array:
    """Project a non-zero vector (or rows of vectors) onto the unit sphere S^2."""
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def config_error_s2(q: ArrayLike, q_d: ArrayLike) -> float:
    """Lee's cable-direction configuration error Psi_q = 1 - q_d . q, in [0, 2]."""
    return float(1.0 - np.dot(np.asarray(q_d), np.asarray(q)))


def tangent_projector(q: ArrayLike) -> Array:
    """Projector I - q q^T onto the tangent plane of S^2 at q (equals -hat(q)^2 for unit q)."""
    q = np.asarray(q, dtype=float)
    return np.eye(3) - np.outer(q, q)


def cross(a: ArrayLike, b: ArrayLike) -> Array:
    """Cross product of (..., 3) arrays, broadcasting; several times faster than np.cross on small arrays."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
