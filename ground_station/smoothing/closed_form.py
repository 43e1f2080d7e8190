"""Closed-form unconstrained minimum-derivative trajectory (sparse KKT): the initialization and the floor.

Minimizes J_traj (eq:Jtraj_cn) subject only to A_eq P = B_eq (eq:waypoint_continuity_cn) by one
sparse LU solve of [[Q, A'], [A, 0]] [P; Lambda] = [0; B] for all three axes at once; the KKT
matrix is equilibrated symmetrically first because Q scales as T_s^(1-2r).
This is the trajectory r_k^(0) of eq:F0_guess_cn.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .basis import cost_matrix
from .constraints import equality_constraints


def min_derivative_trajectory(waypoints: Array, durations: Array, degree: int, r: int) -> PiecewisePolynomial:
    """The piecewise polynomial through the waypoints minimizing 1/2 int |d^r xi/dt^r|^2 dt, rest to rest."""
    waypoints = np.asarray(waypoints, dtype=float)
    durations = np.asarray(durations, dtype=float)
    q = cost_matrix(durations, degree, r)
    a, b = equality_constraints(waypoints, durations, degree, r)
    m, e = q.shape[0], a.shape[0]
    kkt = sp.bmat([[q, a.T], [a, None]], format="csc")
    scale = 1.0 / np.sqrt(np.maximum(abs(kkt).max(axis=1).toarray().ravel(), 1e-300))
    d = sp.diags(scale)
    rhs = np.vstack([np.zeros((m, 3)), b])
    y = spla.splu((d @ kkt @ d).tocsc()).solve(scale[:, None] * rhs)
    p = (scale[:, None] * y)[:m]
    return PiecewisePolynomial(p.reshape(len(durations), degree + 1, 3), durations)
