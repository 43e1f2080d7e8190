"""Closed-form unconstrained minimum-derivative trajectory: the initialization r_k^(0) (eq:F0_guess_cn) and the floor.

With waypoints and continuity built into the knot parameterization (hermite.py), minimizing
J_traj = 1/2 ||L (G U + P_fixed)||^2 (eq:Jtraj_cn) is the reduced KKT system
(G' Q G) U = -G' Q P_fixed, sparse and SPD, solved for all three axes at once after a symmetric
Jacobi scaling (Q scales as T_s^(1-2r)). Pinned knots (hermite.pinned_rows) have all their derivatives
fixed, a given tangent or a stop: the problem then splits into independent blocks between them.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from cable_lift_common.so3 import Array
from cable_lift_common.trajectory_file import PiecewisePolynomial

from .basis import cost_matrix
from .hermite import KnotParameterization, knot_parameterization, pinned_rows


def min_derivative_trajectory(knots: Array, durations: Array, degree: int, r: int,
                              pinned: Mapping[int, float] | None = None) -> PiecewisePolynomial:
    """The piecewise polynomial through the knots minimizing 1/2 int |d^r xi/dt^r|^2 dt, rest to rest
    (and pinned at the knots `pinned`: knot -> tangent fraction, 0 a stop)."""
    knots = np.asarray(knots, float)
    par = knot_parameterization(knots, np.asarray(durations, float), degree, r)
    return par.polynomial(min_derivative_free_rows(par, r, pinned_rows(knots, pinned or {}, r, par.free_rows)))


def min_derivative_free_rows(par: KnotParameterization, r: int, fixed: tuple[Array, Array] | None = None) -> Array:
    """(V, 3) free rows U of the unconstrained minimizer for this parameterization, with the rows `fixed`
    (mask, values: hermite.pinned_rows) held at their values."""
    durations, degree = par.durations, par.degree
    u = np.zeros((par.free_rows, 3))
    held = np.zeros(par.free_rows, dtype=bool)
    if fixed is not None:
        held, values = fixed
        u[held] = values[held]
    free = ~held
    if not free.any():
        return u
    g = par.G[:, free]
    q = cost_matrix(durations, degree, r)
    offset = par.fixed + par.G[:, held] @ u[held]
    h = (g.T @ q @ g).tocsc()
    rhs = -(g.T @ (q @ offset))
    scale = 1.0 / np.sqrt(np.maximum(h.diagonal(), 1e-300))
    d = sp.diags(scale)
    y = spla.splu((d @ h @ d).tocsc()).solve(scale[:, None] * rhs)
    u[free] = scale[:, None] * y
    return u
