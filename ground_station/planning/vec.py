"""Small-vector helpers for the hot path: np.linalg.norm costs microseconds per call on 3-vectors."""

from __future__ import annotations

import math

import numpy as np

from cable_lift_common.so3 import Array


def norm3(v: Array) -> float:
    """Euclidean norm of one 3-vector."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def unit3(v: Array) -> Array:
    """v / |v| for one vector; the zero vector stays zero."""
    n = norm3(v)
    return v / n if n > 0.0 else v


def row_norms(a: Array) -> Array:
    """Norms of the rows of an (M, 3) array."""
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def row_units(a: Array) -> Array:
    """Row-wise unit vectors of an (M, 3) array; zero rows stay zero."""
    n = row_norms(a)[:, None]
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0.0)
