"""The one place where the project's frames meet MAVLink's.

Everything inside the project is ENU world / FLU body (z up). MAVLink speaks
NED world / FRD body (z down). Both maps are their own inverse (involutions),
so the same matrix converts in either direction.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .so3 import Array, quat_wxyz_to_rot, rot_to_quat_wxyz

#: Maps ENU coordinates to NED coordinates (and back): (e, n, u) -> (n, e, -u).
ENU_TO_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: Maps FLU body coordinates to FRD body coordinates (and back): (f, l, u) -> (f, -l, -u).
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def enu_to_ned(v: ArrayLike) -> Array:
    """World vector(s) (..., 3) from ENU to NED."""
    return np.asarray(v, dtype=float) @ ENU_TO_NED.T


def ned_to_enu(v: ArrayLike) -> Array:
    """World vector(s) (..., 3) from NED to ENU."""
    return np.asarray(v, dtype=float) @ ENU_TO_NED.T


def flu_to_frd(v: ArrayLike) -> Array:
    """Body vector(s) (..., 3) from FLU to FRD (e.g. body rates)."""
    return np.asarray(v, dtype=float) @ FLU_TO_FRD.T


def frd_to_flu(v: ArrayLike) -> Array:
    """Body vector(s) (..., 3) from FRD to FLU."""
    return np.asarray(v, dtype=float) @ FLU_TO_FRD.T


def rot_enu_flu_to_ned_frd(r_enu_flu: ArrayLike) -> Array:
    """Attitude R (FLU body -> ENU world) as the MAVLink attitude (FRD body -> NED world)."""
    return ENU_TO_NED @ np.asarray(r_enu_flu, dtype=float) @ FLU_TO_FRD


def rot_ned_frd_to_enu_flu(r_ned_frd: ArrayLike) -> Array:
    """MAVLink attitude (FRD body -> NED world) as the project's attitude (FLU -> ENU)."""
    return ENU_TO_NED @ np.asarray(r_ned_frd, dtype=float) @ FLU_TO_FRD


def quat_enu_flu_to_ned_frd(q_wxyz: ArrayLike) -> Array:
    """Quaternion (w, x, y, z) of an ENU/FLU attitude as the NED/FRD quaternion MAVLink wants."""
    return rot_to_quat_wxyz(rot_enu_flu_to_ned_frd(quat_wxyz_to_rot(q_wxyz)))


def quat_ned_frd_to_enu_flu(q_wxyz: ArrayLike) -> Array:
    """Quaternion (w, x, y, z) from MAVLink's NED/FRD attitude to the project's ENU/FLU."""
    return rot_to_quat_wxyz(rot_ned_frd_to_enu_flu(quat_wxyz_to_rot(q_wxyz)))


# Scalar forms of the same maps, for the per-tick MAVLink conversions (numpy costs ~1 us per tiny call).
# ENU_TO_NED is the rotation by pi about (1, 1, 0) / sqrt(2), FLU_TO_FRD the rotation by pi about x.
_H = math.sqrt(0.5)
Q_ENU_TO_NED = (0.0, _H, _H, 0.0)
Q_FLU_TO_FRD = (0.0, 1.0, 0.0, 0.0)


def quat_multiply(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """Hamilton product a * b of quaternions (w, x, y, z): the rotation R_a R_b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def _positive(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def quat_swap_frames(q_wxyz: Sequence[float]) -> tuple[float, float, float, float]:
    """ENU/FLU attitude quaternion <-> NED/FRD (w >= 0): q' = q_A q q_B, the quaternion form of A R B (involution)."""
    return _positive(quat_multiply(quat_multiply(Q_ENU_TO_NED, q_wxyz), Q_FLU_TO_FRD))


def vec_enu_to_ned(v: Sequence[float]) -> list[float]:
    """One world vector ENU -> NED (and back): (e, n, u) -> (n, e, -u)."""
    return [float(v[1]), float(v[0]), -float(v[2])]


def vec_flu_to_frd(v: Sequence[float]) -> list[float]:
    """One body vector FLU -> FRD (and back): (f, l, u) -> (f, -l, -u)."""
    return [float(v[0]), -float(v[1]), -float(v[2])]


def quat_rotate(q_wxyz: Sequence[float], v: Sequence[float], inverse: bool = False) -> list[float]:
    """R(q) v, or R(q)^T v with inverse, for a unit quaternion (w, x, y, z)."""
    w, x, y, z = q_wxyz
    if inverse:
        x, y, z = -x, -y, -z
    vx, vy, vz = v
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)  # t = 2 q_v x v
    return [vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx)]


def attitude_target_to_mavlink(r_enu_flu: ArrayLike, thrust_n: float, max_thrust_n: float) -> tuple[Array, float]:
    """SET_ATTITUDE_TARGET payload from a controller command: NED/FRD quaternion (w, x, y, z), thrust in [0, 1].

    The collective thrust is normalized linearly by the vehicle's maximum thrust and clipped to [0, 1].
    """
    q = quat_swap_frames(rot_to_quat_wxyz(r_enu_flu))
    return np.array(q), min(max(float(thrust_n) / max_thrust_n, 0.0), 1.0)


def attitude_target_from_mavlink(q_ned_frd_wxyz: Sequence[float], thrust_normalized: float,
                                 max_thrust_n: float) -> tuple[Array, float]:
    """Inverse of attitude_target_to_mavlink: (R FLU -> ENU, collective thrust in N); q is normalized first."""
    w, x, y, z = (float(c) for c in q_ned_frd_wxyz)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return quat_wxyz_to_rot(quat_swap_frames((w / norm, x / norm, y / norm, z / norm))), \
        float(thrust_normalized) * max_thrust_n
