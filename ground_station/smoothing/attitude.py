"""Reference payload attitude R_ref, Omega_ref, dOmega_ref and the desired moment M_ref (eq:Md_ref_def).

Lee's method (the paper's ref. 7843619) takes the payload's desired attitude R_0d(t) as a free,
smooth design input. We choose it level with a constant yaw: the payload then stays within the
payload tilt assumed by r_min, and no yaw moment is asked of nearly vertical cables. With that
choice Omega_ref = dOmega_ref = 0 and M_ref = 0; the functions below stay general (any R_ref
samples with rates) so a different attitude profile plugs in unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cable_lift_common.so3 import Array, hat, rot_z


@dataclass(frozen=True)
class AttitudeReference:
    """R_ref (N, 3, 3) body -> world, Omega_ref and dOmega_ref (N, 3) in the body frame."""

    rotations: Array
    angular_velocity: Array
    angular_acceleration: Array


def level_reference(times: Array, yaw_rad: float) -> AttitudeReference:
    """Level payload at a constant yaw at every time (fixed-reference strategy of Section IV)."""
    n = len(times)
    return AttitudeReference(np.broadcast_to(rot_z(yaw_rad), (n, 3, 3)).copy(), np.zeros((n, 3)), np.zeros((n, 3)))


def moment_reference(att: AttitudeReference, inertia: Array) -> Array:
    """(N, 3) M_ref = J0 dOmega + Omega^ J0 Omega (eq:Md_ref_def)."""
    jw = att.angular_velocity @ inertia.T
    return att.angular_acceleration @ inertia.T + np.einsum("nij,nj->ni", hat(att.angular_velocity), jw)


def moment_map(att: AttitudeReference, attach_points: Array) -> Array:
    """(N, n_C, 3, 3) blocks with M_k = sum_i blocks[k, i] F_k,i = sum_i rho_i^ R_ref,k' F_k,i (eq:M_k_def)."""
    rt = np.transpose(att.rotations, (0, 2, 1))
    return np.einsum("iab,nbc->niac", hat(attach_points), rt)


def payload_tilt(att: AttitudeReference) -> Array:
    """(N,) angle between the payload's body z axis and e3, rad."""
    return np.arccos(np.clip(att.rotations[:, 2, 2], -1.0, 1.0))
