"""The one place where the project's frames meet MAVLink's.

Everything inside the project is ENU world / FLU body (z up). MAVLink speaks
NED world / FRD body (z down). Both maps are their own inverse (involutions),
so the same matrix converts in either direction.
"""

from __future__ import annotations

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


def attitude_target_to_mavlink(r_enu_flu: ArrayLike, thrust_n: float, max_thrust_n: float) -> tuple[Array, float]:
    """SET_ATTITUDE_TARGET payload from a controller command: NED/FRD quaternion (w, x, y, z), thrust in [0, 1].

    The collective thrust is normalized linearly by the vehicle's maximum thrust and clipped to [0, 1].
    """
    q = rot_to_quat_wxyz(rot_enu_flu_to_ned_frd(r_enu_flu))
    return q, float(np.clip(thrust_n / max_thrust_n, 0.0, 1.0))


def attitude_target_from_mavlink(q_ned_frd_wxyz: ArrayLike, thrust_normalized: float,
                                 max_thrust_n: float) -> tuple[Array, float]:
    """Inverse of attitude_target_to_mavlink: (R FLU -> ENU, collective thrust in N)."""
    return rot_ned_frd_to_enu_flu(quat_wxyz_to_rot(q_ned_frd_wxyz)), float(thrust_normalized) * max_thrust_n
