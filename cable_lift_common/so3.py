"""SO(3) and S^2 maths shared by planner, smoother, controller and simulator.

Conventions (docs/design.md, "Frames and signs"): rotation matrices map body
coordinates to world coordinates (v_world = R @ v_body); quaternions are
always ordered (w, x, y, z) with w >= 0 returned by conversions.
"""

from __future__ import annotations

import math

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
    """Unit quaternion (w, x, y, z), w >= 0, of rotation matrix R (Shepperd's method; scalar code, called per tick)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(r, dtype=float).tolist()
    tr = r00 + r11 + r22
    best = max(tr, r00, r11, r22)
    if best == tr:
        w = math.sqrt(1.0 + tr) / 2.0
        q = (w, (r21 - r12) / (4 * w), (r02 - r20) / (4 * w), (r10 - r01) / (4 * w))
    elif best == r00:
        x = math.sqrt(1.0 + 2 * r00 - tr) / 2.0
        q = ((r21 - r12) / (4 * x), x, (r01 + r10) / (4 * x), (r02 + r20) / (4 * x))
    elif best == r11:
        y = math.sqrt(1.0 + 2 * r11 - tr) / 2.0
        q = ((r02 - r20) / (4 * y), (r01 + r10) / (4 * y), y, (r12 + r21) / (4 * y))
    else:
        z = math.sqrt(1.0 + 2 * r22 - tr) / 2.0
        q = ((r10 - r01) / (4 * z), (r02 + r20) / (4 * z), (r12 + r21) / (4 * z), z)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    sign = -1.0 if q[0] < 0 else 1.0
    return np.array([sign * c / norm for c in q])


def quat_wxyz_to_rot(q: ArrayLike) -> Array:
    """Rotation matrix of quaternion (w, x, y, z); the quaternion is normalized first."""
    w, x, y, z = (float(c) for c in np.asarray(q, dtype=float).reshape(4))
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(n) or n < 1e-12:
        raise ValueError("quaternion (w, x, y, z) must be non-zero and finite")
    w, x, y, z = w / n, x / n, y / n, z / n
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
