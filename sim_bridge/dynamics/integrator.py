"""Geometric integrator: classical RK4 in the embedding, then exact re-projection onto SO(3) and S^2.

RK4 leaves R and q off their manifolds by O(dt^5) per step; the projection
(q <- q / |q|, omega <- tangent part, R <- polar factor by Newton-Schulz) removes
that drift to round-off without lowering the order: tests/test_dynamics_integrator.py
measures order 4 against DOP853 and |q| - 1, R^T R - I below 1e-10 after 1e5 steps.
Inputs (thrust, moments, disturbances) are held constant over each call (zero-order hold).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .layout import CABLE_SIZE, PAYLOAD_SIZE
from .model import derivative


@njit(cache=True)
def _orthonormalize(y, o):
    """Replace the 3x3 block at y[o:o+9] by its polar factor (two Newton-Schulz steps, X (3I - X^T X) / 2)."""
    x = y[o:o + 9].copy().reshape(3, 3)
    for _ in range(2):
        x = 0.5 * x @ (3.0 * np.eye(3) - x.T @ x)
    y[o:o + 9] = x.reshape(9)


@njit(cache=True)
def project(y):
    """Put every rotation back on SO(3), every q_i on S^2 and omega_i in its tangent plane."""
    _orthonormalize(y, 6)
    n = (y.shape[0] - PAYLOAD_SIZE) // CABLE_SIZE
    for i in range(n):
        o = PAYLOAD_SIZE + CABLE_SIZE * i
        nq = np.sqrt(y[o] ** 2 + y[o + 1] ** 2 + y[o + 2] ** 2)
        for r in range(3):
            y[o + r] /= nq
        d = y[o] * y[o + 3] + y[o + 1] * y[o + 4] + y[o + 2] * y[o + 5]
        for r in range(3):
            y[o + 3 + r] -= d * y[o + r]
        _orthonormalize(y, o + 6)


@njit(cache=True)
def advance(y, dt, steps, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri, t_min, t_max, t_last):
    """Take `steps` RK4 steps of size dt in place; track per-cable min/max tension at each step start.

    t_min/t_max are updated (not reset) so one call can extend a running record;
    t_last receives the tensions at the final state.
    """
    size = y.shape[0]
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    tmp = np.empty(size)
    ten = np.empty(m.shape[0])
    junk = np.empty(m.shape[0])
    for _ in range(steps):
        derivative(y, k1, ten, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for i in range(ten.shape[0]):
            t_min[i] = min(t_min[i], ten[i])
            t_max[i] = max(t_max[i], ten[i])
        for k in range(size):
            tmp[k] = y[k] + 0.5 * dt * k1[k]
        derivative(tmp, k2, junk, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for k in range(size):
            tmp[k] = y[k] + 0.5 * dt * k2[k]
        derivative(tmp, k3, junk, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for k in range(size):
            tmp[k] = y[k] + dt * k3[k]
        derivative(tmp, k4, junk, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
        for k in range(size):
            y[k] += dt / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
        project(y)
    derivative(y, k1, t_last, m0, j0, rho, m, l, j, jinv, g, f, moments, d0, dr0, dxi, dri)
    for i in range(t_last.shape[0]):
        t_min[i] = min(t_min[i], t_last[i])
        t_max[i] = max(t_max[i], t_last[i])
