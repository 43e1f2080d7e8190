"""Distribute the payload's desired wrench over the cables (P mu = [R_0^T F_d; M_d])."""

from __future__ import annotations

import numpy as np

from cable_lift_common.allocation import allocation_matrix, allocation_pinv
from cable_lift_common.so3 import Array


class Allocation:
    """Minimum-norm allocation plus an internal (null-space) part taken from the planned forces."""

    def __init__(self, attach_points: Array) -> None:
        self.p = allocation_matrix(attach_points)
        self.n = len(attach_points)
        self.p_pinv = allocation_pinv(attach_points)
        self.null_projector = np.eye(3 * self.n) - self.p_pinv @ self.p

    def body_forces(self, wrench_body: Array, internal_body: Array | None = None) -> Array:
        """(n, 3) body-frame forces f with P f = wrench; f's null-space part equals internal_body's."""
        f = self.p_pinv @ wrench_body
        if internal_body is not None:
            f = f + self.null_projector @ internal_body.reshape(-1)
        return f.reshape(self.n, 3)
