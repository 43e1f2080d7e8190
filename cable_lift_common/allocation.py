"""The cable-force allocation matrix P shared by the reference builders and the controller."""

from __future__ import annotations

import numpy as np

from .so3 import Array, hat


def allocation_matrix(attach_points: Array) -> Array:
    """P (6 x 3n) = [I ... I; hat(rho_1) ... hat(rho_n)]: body-frame cable forces -> [force; moment]."""
    return np.vstack([np.hstack([np.eye(3)] * len(attach_points)), np.hstack([hat(r) for r in attach_points])])


def allocation_pinv(attach_points: Array) -> Array:
    """P^+ = P^T (P P^T)^-1 (3n x 6): the minimum-norm body-frame cable forces of a wrench."""
    p = allocation_matrix(attach_points)
    return p.T @ np.linalg.inv(p @ p.T)
