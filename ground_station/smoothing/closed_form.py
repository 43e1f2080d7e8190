"""Closed-form unconstrained minimum-derivative trajectory: the initialization r_k^(0) (eq:F0_guess_cn) and the floor.

With waypoints and continuity built into the knot parameterization (hermite.py), minimizing
J_traj = 1/2 ||L (G U + P_fixed)||^2 (eq:Jtraj_cn) is the reduced KKT system
(G' Q G) U = -G' Q P_fixed, sparse and SPD, solved for all three axes at once after a symmetric
Jacobi scaling (Q scales as T_s^(1-2r)).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .basis import cost_matrix
from .hermite import KnotParameterization, knot_parameterization


def min_derivative_trajectory(knots: Array, durations: Array, degree: int, r: int) -> PiecewisePolynomial:
    """The piecewise polynomial through the knots minimizing 1/2 int |d^r xi/dt^r|^2 dt, rest to rest."""
    par = knot_parameterization(np.asarray(knots, float), np.asarray(durations, float), degree, r)
    return par.polynomial(min_derivative_free_rows(par, r))


def min_derivative_free_rows(par: KnotParameterization, r: int) -> Array:
    """(V, 3) free rows U of the unconstrained minimizer for this parameterization."""
    durations, degree = par.durations, par.degree
    if par.free_rows == 0:
        return np.zeros((0, 3))
    q = cost_matrix(durations, degree, r)
    h = (par.G.T @ q @ par.G).tocsc()
    rhs = -(par.G.T @ (q @ par.fixed))
    scale = 1.0 / np.sqrt(np.maximum(h.diagonal(), 1e-300))
    d = sp.diags(scale)
    y = spla.splu((d @ h @ d).tocsc()).solve(scale[:, None] * rhs)
    return scale[:, None] * y
