"""The one place where the project's frames meet MAVLink's.

Everything inside the project is ENU world / FLU body (z up). MAVLink speaks
NED world / FRD body (z down). Both maps are their own inverse (involutions),
so the same matrix converts in either direction.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .compiled import njit, njit_no_arrays
from .so3 import Array, quat_wxyz_to_rot, rot_to_quat_wxyz
from .vec_kernels import quat_of_rot, rot_of_quat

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


# Compiled forms of the same maps for the per-tick MAVLink conversions, a whole tick's bodies per call (numpy
# costs about 1 us per tiny call). A R B with A = ENU_TO_NED, B = FLU_TO_FRD swaps rows 0 and 1, negates row 2
# and negates columns 1 and 2.
@njit_no_arrays
def _swap_rot(r, out):
    """out = ENU_TO_NED r FLU_TO_FRD: an attitude from ENU/FLU to NED/FRD or back (an involution)."""
    for j in range(3):
        sign = 1.0 if j == 0 else -1.0
        out[0, j] = sign * r[1, j]
        out[1, j] = sign * r[0, j]
        out[2, j] = -sign * r[2, j]


WIRE_ROW = 16  # p_ned (3), v_ned (3), v_frd (3), q_ned_frd (w, x, y, z), rates_frd (3)


@njit(cache=True)
def wire_rows(p, v, r, w):
    """(m, WIRE_ROW) MAVLink quantities of m bodies given in ENU/FLU: positions p, velocities v (m, 3),
    attitudes r (m, 3, 3) FLU -> ENU and body rates w (m, 3) FLU. v_frd = R_ned^T v_ned; q has w >= 0."""
    m = p.shape[0]
    out = np.empty((m, WIRE_ROW))
    rn = np.empty((3, 3))
    for i in range(m):
        o = out[i]
        o[0], o[1], o[2] = p[i, 1], p[i, 0], -p[i, 2]
        o[3], o[4], o[5] = v[i, 1], v[i, 0], -v[i, 2]
        _swap_rot(r[i], rn)
        for a in range(3):
            o[6 + a] = rn[0, a] * o[3] + rn[1, a] * o[4] + rn[2, a] * o[5]
        quat_of_rot(rn, o[9:13])
        o[13], o[14], o[15] = w[i, 0], -w[i, 1], -w[i, 2]
    return out


ODOMETRY_ROW = 13  # x, y, z (NED), q (w, x, y, z; FRD -> NED), vx, vy, vz (FRD), rollspeed, pitchspeed, yawspeed


@njit(cache=True)
def enu_from_odometry_rows(rows):
    """Inverse of wire_rows for ODOMETRY's fields (m, ODOMETRY_ROW): (p, R FLU -> ENU, v, omega FLU) in ENU/FLU;
    each quaternion is normalized first (ODOMETRY carries float32)."""
    m = rows.shape[0]
    p, v, w = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    r = np.empty((m, 3, 3))
    rn = np.empty((3, 3))
    for i in range(m):
        x = rows[i]
        rot_of_quat(x[3:7], rn)
        vn = (rn[0, 0] * x[7] + rn[0, 1] * x[8] + rn[0, 2] * x[9], rn[1, 0] * x[7] + rn[1, 1] * x[8]
              + rn[1, 2] * x[9], rn[2, 0] * x[7] + rn[2, 1] * x[8] + rn[2, 2] * x[9])
        p[i, 0], p[i, 1], p[i, 2] = x[1], x[0], -x[2]
        v[i, 0], v[i, 1], v[i, 2] = vn[1], vn[0], -vn[2]
        w[i, 0], w[i, 1], w[i, 2] = x[10], -x[11], -x[12]
        _swap_rot(rn, r[i])
    return p, r, v, w


@njit(cache=True)
def wire_quats_of_rots(r):
    """(m, 4) NED/FRD quaternions (w, x, y, z), w >= 0, of attitudes r (m, 3, 3) FLU -> ENU."""
    out = np.empty((r.shape[0], 4))
    rn = np.empty((3, 3))
    for i in range(r.shape[0]):
        _swap_rot(r[i], rn)
        quat_of_rot(rn, out[i])
    return out


@njit(cache=True)
def rot_of_wire_quat(q):
    """The attitude FLU -> ENU of a NED/FRD quaternion q (w, x, y, z), normalized first."""
    rn, out = np.empty((3, 3)), np.empty((3, 3))
    rot_of_quat(q, rn)
    _swap_rot(rn, out)
    return out


def normalized_thrust(thrust_n: float, max_thrust_n: float) -> float:
    """Collective thrust as SET_ATTITUDE_TARGET carries it: linear in max_thrust, clipped to [0, 1]."""
    return min(max(float(thrust_n) / max_thrust_n, 0.0), 1.0)


def attitude_target_to_mavlink(r_enu_flu: ArrayLike, thrust_n: float, max_thrust_n: float) -> tuple[Array, float]:
    """SET_ATTITUDE_TARGET payload from a controller command: NED/FRD quaternion (w, x, y, z), thrust in [0, 1]."""
    return wire_quats_of_rots(np.asarray(r_enu_flu, dtype=float).reshape(1, 3, 3))[0], \
        normalized_thrust(thrust_n, max_thrust_n)


def attitude_target_from_mavlink(q_ned_frd_wxyz: Sequence[float], thrust_normalized: float,
                                 max_thrust_n: float) -> tuple[Array, float]:
    """Inverse of attitude_target_to_mavlink: (R FLU -> ENU, collective thrust in N); q is normalized first."""
    return rot_of_wire_quat(np.asarray(q_ned_frd_wxyz, dtype=float).reshape(4)), \
        float(thrust_normalized) * max_thrust_n
