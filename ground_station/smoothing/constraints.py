"""Waypoint, continuity and rest-to-rest equalities A_eq P = B_eq (eq:waypoint_continuity_cn).

Rows: xi_s(t_{s-1}) = w_{s-1} and xi_s(t_s) = w_s for every segment; derivatives 1 .. r-1 equal
across every interior knot; derivatives 1 .. r-1 zero at both ends (rest to rest). Every row is
scaled to unit Euclidean norm: derivative rows reach n!/(n-q)! and would otherwise give A_eq a
condition number near 1e7 (Clarabel then stops with NumericalError); normalized, it is near 5e2.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import derivative_rows


def equality_constraints(waypoints: Array, durations: Array, degree: int, r: int) -> tuple[sp.csr_matrix, Array]:
    """(A_eq, B_eq) with A_eq of shape (E, S (n+1)) and B_eq (E, 3)."""
    s_count = len(durations)
    width = degree + 1
    rows: list[Array] = []
    rhs: list[Array] = []
    zero = np.zeros(3)
    d0 = [derivative_rows(0.0, degree, q)[0] for q in range(r)]
    d1 = [derivative_rows(1.0, degree, q)[0] for q in range(r)]

    def add(*terms: tuple[int, Array], b: Array = zero) -> None:
        row = np.zeros(s_count * width)
        for seg, vals in terms:
            row[seg * width:(seg + 1) * width] += vals
        rows.append(row)
        rhs.append(b)

    for s in range(s_count):
        add((s, d0[0]), b=waypoints[s])
        add((s, d1[0]), b=waypoints[s + 1])
    for s in range(1, s_count):
        for q in range(1, r):
            add((s - 1, d1[q] / durations[s - 1] ** q), (s, -d0[q] / durations[s] ** q))
    for q in range(1, r):
        add((0, d0[q]))
        add((s_count - 1, d1[q]))
    a, b = np.array(rows), np.array(rhs)
    norms = np.linalg.norm(a, axis=1)
    return sp.csr_matrix(a / norms[:, None]), b / norms[:, None]
