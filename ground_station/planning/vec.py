"""Row-wise vector helpers for the path metrics."""

from __future__ import annotations

import numpy as np

from cable_lift_common.so3 import Array


def row_norms(a: Array) -> Array:
    """Norms of the rows of an (M, 3) array."""
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def row_units(a: Array) -> Array:
    """Row-wise unit vectors of an (M, 3) array; zero rows stay zero."""
    n = row_norms(a)[:, None]
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0.0)
